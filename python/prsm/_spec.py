"""`prsm.Spec`: a spec from a path, a TOML string or a dict, checked as `prsm run` checks it."""

from __future__ import annotations

import json
import os
from typing import Any, List, Mapping, Optional, Union

from . import _prsm

SpecLike = Union["Spec", str, "os.PathLike[str]", Mapping[str, Any]]


def _plain(x: Any) -> Any:
    """numpy scalars and arrays as the JSON numbers and lists a dict spec means."""
    if hasattr(x, "tolist"):
        return x.tolist()
    raise TypeError(f"{type(x).__name__} is not a spec value")


class Spec:
    """A prsm spec: a scenario, its model (docs/model.md), an optional ``[sweep]`` (docs/sweeps.md).

    ``Spec(source)`` takes a path (``str`` or ``os.PathLike``) to a TOML file, TOML text (a
    ``str`` holding a newline or ``=``), or a dict of the same tables. It is checked at once, as
    ``prsm run`` checks a spec before it starts: a bad key or value raises
    :class:`prsm.SpecError` naming it. Relative paths in the spec (``clearances_file``) start
    from the file's directory, or from ``base_dir`` (default: the current directory) for text
    and dicts.

    Attributes: ``name``, ``scenario`` (``"speed"`` or ``"harmonic"``), ``mode`` (the sweep's),
    ``axes`` (its axis keys, in expansion order), ``instances`` (how many it runs), ``draws``
    (machining-error draws per point), ``seed``, ``notices`` (what ``prsm run`` would print as
    notes about the spec's choices), ``toml`` (the spec's text).
    """

    def __init__(self, source: SpecLike, *, base_dir: "Optional[os.PathLike[str] | str]" = None):
        base = None if base_dir is None else os.fspath(base_dir)
        if isinstance(source, Spec):
            self.__dict__.update(source.__dict__)
            return
        # A str is a path when it names a file, or when it cannot be TOML (no line break, no
        # `=`: a missing file's name, which the library's error then names).
        if isinstance(source, os.PathLike) or (
            isinstance(source, str)
            and (os.path.isfile(source) or ("\n" not in source and "=" not in source))
        ):
            kind, value = "path", os.fspath(source)
        elif isinstance(source, str):
            kind, value = "toml", source
        elif isinstance(source, Mapping):
            kind, value = "json", json.dumps(dict(source), default=_plain)
        else:
            raise TypeError(
                f"Spec takes a path, TOML text or a dict, not {type(source).__name__}"
            )
        text, default_name, base_dir_used, info = _prsm.load_spec(kind, value, base)
        self._load(text, default_name, base_dir_used, info)

    @classmethod
    def _from_text(cls, text: str, default_name: str, base_dir: str) -> "Spec":
        """A spec from TOML text that keeps another spec's file name and directory."""
        spec = cls.__new__(cls)
        spec._load(*_prsm.load_spec("toml", text, base_dir, default_name))
        return spec

    def _load(self, text: str, default_name: str, base_dir: str, info: str) -> None:
        self.toml: str = text
        self._default_name: str = default_name
        self.base_dir: str = base_dir
        described = json.loads(info)
        self.name: str = described["name"]
        self.scenario: str = described["scenario"]
        self.mode: str = described["mode"]
        self.axes: List[str] = described["axes"]
        self.instances: int = described["instances"]
        self.draws: int = described["draws"]
        self.seed: int = described["seed"]
        self.notices: List[str] = described["notices"]

    def __repr__(self) -> str:
        return (
            f"Spec(name={self.name!r}, scenario={self.scenario!r}, mode={self.mode!r}, "
            f"axes={self.axes!r}, instances={self.instances})"
        )


def as_spec(spec: SpecLike) -> Spec:
    return spec if isinstance(spec, Spec) else Spec(spec)

