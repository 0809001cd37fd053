"""Progress of a run: a tqdm bar when tqdm is installed and progress is asked for, else
nothing."""

from __future__ import annotations

from typing import Callable, Optional


def bar(enabled: bool, desc: str) -> Optional[Callable[[int, int, str], None]]:
    """A callback ``(done, total, message)`` drawing a tqdm bar, or None (quiet)."""
    if not enabled:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    state = {"bar": None}

    def update(done: int, total: int, message: str) -> None:
        b = state["bar"]
        if b is None:
            if total == 0:
                return
            b = state["bar"] = tqdm(total=total, desc=desc, unit="instance")
        b.n = done
        if message:
            b.set_postfix_str(message, refresh=False)
        b.refresh()

    def close() -> None:
        if state["bar"] is not None:
            state["bar"].close()

    update.close = close  # type: ignore[attr-defined]
    return update
