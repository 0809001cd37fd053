"""The exceptions prsm raises. The native module builds them from the library's errors."""

from __future__ import annotations

from typing import Optional


class PrsmError(Exception):
    """Base class of prsm's exceptions."""


class SpecError(PrsmError, ValueError):
    """Bad input: a spec key, a value out of its range, an unknown metric or axis, a file that
    cannot be read. The CLI reports the same errors with exit code 2.

    Attributes:
        key: the spec key or argument at fault (``model.clearance``, ``sweep.axes.frequency``,
            ``threads``), or None.
        value: the value given, as text, or None.
        allowed: the rule the value broke, which says what is allowed
            (``must be between 1 and 1024``), or None.
        path: the file at fault (a spec or clearances file that cannot be read), or None.
    """

    def __init__(
        self,
        message: str,
        key: Optional[str] = None,
        value: Optional[str] = None,
        allowed: Optional[str] = None,
        path: Optional[str] = None,
    ) -> None:
        super().__init__(message)
        self.key = key
        self.value = value
        self.allowed = allowed
        self.path = path


class RunError(PrsmError, RuntimeError):
    """A failure of the engine or of the storage, not of the input: the GPU device lost, a full
    disk, a damaged run directory. The CLI reports these with exit code 1 (74 for storage)."""

    def __init__(self, message: str, path: Optional[str] = None) -> None:
        super().__init__(message)
        self.path = path
