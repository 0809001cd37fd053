"""Type stubs of the native module `prsm._prsm` (python/src/). The public API is `prsm`'s."""

from typing import Callable, List, Optional, Tuple

__version__: str

def load_spec(
    kind: str, value: str, base_dir: Optional[str] = None, name: Optional[str] = None
) -> Tuple[str, str, str, str]:
    """Reads and checks a spec (kind: "path", "toml" or "json"); returns (toml, default name,
    base directory, JSON description)."""

def points_spec(
    text: str, name: str, base_dir: str, keys: List[str], columns: List[List[float]], draws: int
) -> str:  # draws is checked by the sweep's own rule (sweep.draws)
    """The spec's text with `[sweep]` replaced by `mode = "points"` over these columns."""

def run(
    text: str,
    name: str,
    base_dir: str,
    out: str,
    backend: str,
    adapter: Optional[str],
    threads: Optional[int],
    force: bool,
    resume: bool,
    progress: Optional[Callable[[int, int, str], None]],
    max_batches: Optional[int] = None,
) -> str:
    """Runs the spec into `out` with the GIL released; returns JSON (interrupted, backend,
    describe, notices). KeyboardInterrupt stops it on a batch boundary."""

def open_run(dir: str, unverified: bool) -> Tuple[str, List[str]]:
    """The manifest (JSON) of a run directory whose rows were checked, and the check's notes."""

def stats(
    dir: str,
    metrics: List[str],
    by: Optional[List[str]],
    require: List[str],
    target: Optional[float],
    tolerance_axis: Optional[str],
    unverified: bool,
) -> Tuple[List[str], List[str]]:
    """`prsm stats`; returns the paths written and the check's notes."""

def sensitivity(
    dir: str, metrics: List[str], second_order: bool, resamples: int, chart: bool, unverified: bool
) -> Tuple[List[str], List[str]]:
    """`prsm sensitivity`; returns the paths written and the check's notes."""

def report(dir: str, unverified: bool) -> Tuple[str, List[str]]:
    """`prsm report`; returns the page's path and the check's notes."""

def yield_of(instances: str, by: List[str], require: List[str], out: str) -> None:
    """The yield of a CSV of rows grouped by `by`, written to `out` (yield.csv's columns)."""

def simulate(
    text: str, name: str, base_dir: str, draw: int, backend: str
) -> Tuple[str, List[float], List[str], List[List[float]]]:
    """One instance: its metrics (JSON), probe times, channel names, values per channel."""

def adapters() -> str:
    """The GPU adapters (JSON list)."""

def text_columns() -> List[str]:
    """The columns of instances.csv that hold text."""

def lock_files() -> List[str]:
    """The files of a run directory's lock, which are no part of the run."""
