"""`prsm.Run`, `prsm.run`, `prsm.open` and `prsm.evaluate`."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any, Dict, Iterator, List, Mapping, Optional, Sequence, Union

import numpy as np
import pandas as pd

from . import _frames, _progress, _prsm
from ._errors import SpecError
from ._spec import Spec, SpecLike, as_spec

PathLike = Union[str, "os.PathLike[str]"]


class Run:
    """A run directory, finished or stopped, as ``prsm run`` leaves it.

    Attributes:
        dir: the directory (a ``pathlib.Path``), or None for a run made with ``out=None``,
            whose files were read into memory and removed.
        manifest: ``manifest.json`` as a dict.
        instances: ``instances.csv`` as a DataFrame, one row per instance in id order.
        summary: ``summary.csv`` as a DataFrame (None when the run wrote none), read on
            first use.
        probes: ``probes.csv`` (columns instance, t, channel, value) when the spec asks for
            probes, else None; read on first use.
        backend: the engine that ran it (``auto`` resolved).
        notices: what the run said the user should know (``auto``'s fallback, a spec choice).
        complete: False for a run stopped early; ``prsm.run(spec, out=dir, resume=True)``
            continues it.
    """

    def __init__(self, dir: PathLike, *, unverified: bool = False, _files: Optional[Dict[str, bytes]] = None,
                 _notices: Sequence[str] = ()):
        self._files = _files
        self._unverified = unverified
        self.dir: Optional[Path] = None if _files is not None else Path(dir)
        manifest, notes = _prsm.open_run(os.fspath(dir), unverified)
        self.manifest: Dict[str, Any] = json.loads(manifest)
        self.notices: List[str] = list(_notices) + list(notes)
        self.backend: str = self.manifest.get("backend", "")
        self.complete: bool = self.manifest.get("state") == "complete"
        self._path = Path(dir)
        self.instances: pd.DataFrame = _frames.instances(self._source("instances.csv"))
        self._tables: Dict[str, Optional[pd.DataFrame]] = {}

    def _source(self, name: str) -> "Optional[_frames.Source]":
        """A file of the run: its bytes when held in memory, else its path; None if absent."""
        if self._files is not None:
            return self._files.get(name)
        p = self._path / name
        return p if p.exists() else None

    def _table(self, name: str) -> Optional[pd.DataFrame]:
        """A table of the run, read on first use."""
        if name not in self._tables:
            src = self._source(name)
            self._tables[name] = None if src is None else _frames.table(src)
        return self._tables[name]

    @property
    def summary(self) -> Optional[pd.DataFrame]:
        """``summary.csv`` (None when the run wrote none)."""
        return self._table("summary.csv")

    @property
    def probes(self) -> Optional[pd.DataFrame]:
        """``probes.csv`` (instance, t, channel, value) when the spec asks for probes."""
        return self._table("probes.csv")

    def _note(self, notes: Sequence[str]) -> None:
        """What a check of the rows said (an unverified file, say): kept in ``notices``."""
        self.notices.extend(n for n in notes if n not in self.notices)

    @contextlib.contextmanager
    def _directory(self) -> Iterator[Path]:
        """The run's directory; for a run held in memory, a temporary copy of it."""
        if self._files is None:
            assert self.dir is not None
            yield self.dir
            return
        with tempfile.TemporaryDirectory(prefix="prsm-") as tmp:
            for name, data in self._files.items():
                Path(tmp, name).write_bytes(data)
            yield Path(tmp)

    def stats(
        self,
        metric: Optional[Sequence[str]] = None,
        by: Optional[Sequence[str]] = None,
        require: Optional[Sequence[str]] = None,
        target: Optional[float] = None,
        tolerance_axis: Optional[str] = None,
    ) -> Dict[str, pd.DataFrame]:
        """``prsm stats``: the summary by ``by`` (default: every grid axis; ``[]`` pools
        everything) of ``metric`` (default: every metric), the yield against ``require``
        (``["delta_max<=2e-5"]``; default: the spec's ``[requirements]``) and, with a
        ``target`` yield, the largest ``tolerance_axis`` value that meets it.

        Returns the tables written, by file stem: ``summary`` (or ``summary_by_<axes>``),
        ``turning_points``, ``error_ratio``, ``responses``, ``yield``, ``tolerance``, as they
        apply. They are written into ``dir`` as the CLI writes them.
        """
        with self._directory() as d:
            written, notes = _prsm.stats(
                os.fspath(d), list(metric or []), None if by is None else list(by),
                list(require or []), target, tolerance_axis, self._unverified,
            )
            self._note(notes)
            return _tables(written)

    def sensitivity(
        self,
        metric: Optional[Sequence[str]] = None,
        second_order: bool = False,
        resamples: int = 1000,
        chart: bool = False,
    ) -> Dict[str, pd.DataFrame]:
        """``prsm sensitivity``: Sobol' indices or Morris statistics of a ``mode = "sobol"``
        or ``"morris"`` run, with ``resamples`` bootstrap resamples per 95 % interval.
        Returns ``sensitivity`` (and ``sensitivity_s2`` with ``second_order``)."""
        with self._directory() as d:
            written, notes = _prsm.sensitivity(
                os.fspath(d), list(metric or []), second_order, resamples, chart,
                self._unverified,
            )
            self._note(notes)
            return _tables(written)

    def report(self) -> Union[Path, str]:
        """``prsm report``: the run as one HTML page. Returns the path of ``report.html``,
        or for a run held in memory the page itself."""
        with self._directory() as d:
            path, notes = _prsm.report(os.fspath(d), self._unverified)
            self._note(notes)
            page = Path(path)
            if self._files is not None:
                return page.read_text()
            return page

    def __repr__(self) -> str:
        where = self.dir if self.dir is not None else "in memory"
        return f"<prsm.Run {self.manifest.get('name')!r}: {len(self.instances)} instances, {where}>"


def _tables(written: Sequence[str]) -> Dict[str, pd.DataFrame]:
    return {Path(p).stem: _frames.table(p) for p in written if p.endswith(".csv")}


def _snapshot(dir: Path) -> Dict[str, bytes]:
    lock = set(_prsm.lock_files())
    return {p.name: p.read_bytes() for p in dir.iterdir() if p.is_file() and p.name not in lock}


def open(dir: PathLike, unverified: bool = False) -> Run:  # noqa: A001 (the CLI's word)
    """Loads a finished (or stopped) run directory. ``instances.csv`` is checked against
    ``manifest.json`` first, as every CLI command that reads a run does; ``unverified=True``
    takes it as it is (a file edited on purpose)."""
    return Run(dir, unverified=unverified)


def run(
    spec: SpecLike,
    backend: str = "auto",
    out: Optional[PathLike] = None,
    progress: bool = True,
    threads: Optional[int] = None,
    adapter: Optional[str] = None,
    *,
    force: bool = False,
    resume: bool = False,
    _max_batches: Optional[int] = None,
) -> Run:
    """Runs ``spec`` as ``prsm run`` does and returns the :class:`Run`.

    Args:
        spec: a :class:`Spec`, or what ``Spec()`` takes (a path, TOML text, a dict).
        backend: ``auto`` (a hardware GPU, else the CPU lanes), ``gpu``, ``cpu-simd-f32``,
            ``cpu-simd``, ``cpu``, ``reference``: the CLI's ``--backend``.
        out: the run directory to write; None writes into a temporary directory, reads it
            into the Run and removes it, leaving nothing on disk.
        progress: a tqdm bar when tqdm is installed.
        threads: worker threads of the CPU engines for this call (default: every core).
        adapter: the GPU adapter (``--adapter``: an index of :func:`adapters`, part of a
            name, or ``all``).
        force: replace an earlier run in ``out``. resume: continue the one there.

    The GIL is released while the engine runs. Ctrl-C (KeyboardInterrupt) stops the run
    within about a second; with ``out`` given it leaves a run directory that
    ``prsm.run(spec, out=out, resume=True)`` (or ``prsm run --resume``) continues.
    """
    spec = as_spec(spec)
    if out is None:
        tmp = Path(tempfile.mkdtemp(prefix="prsm-run-"))
        try:
            info = _execute(spec, tmp, backend, adapter, threads, False, False, progress, _max_batches)
            return Run(tmp, _files=_snapshot(tmp), _notices=info["notices"])
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    out = Path(out)
    try:
        info = _execute(spec, out, backend, adapter, threads, force, resume, progress, _max_batches)
    except KeyboardInterrupt:
        print(
            f"\ninterrupted: the finished batches are in {out}; continue with "
            f"prsm.run(spec, out={os.fspath(out)!r}, resume=True)",
            file=sys.stderr,
        )
        raise
    return Run(out, _notices=info["notices"])


def _execute(spec: Spec, out: Path, backend: str, adapter: Optional[str], threads: Optional[int],
             force: bool, resume: bool, progress: bool, max_batches: Optional[int]) -> Dict[str, Any]:
    bar = _progress.bar(progress, spec.name)
    try:
        return json.loads(_prsm.run(
            spec.toml, spec._default_name, spec.base_dir, os.fspath(out), backend, adapter,
            threads, force, resume, bar, max_batches,
        ))
    finally:
        if bar is not None:
            bar.close()  # type: ignore[attr-defined]


Points = Union[pd.DataFrame, Mapping[str, Sequence[float]]]


def _columns(points: Points) -> Dict[str, np.ndarray]:
    if isinstance(points, pd.DataFrame):
        cols = {str(k): points[k].to_numpy() for k in points.columns}
    elif isinstance(points, Mapping):
        cols = {str(k): np.atleast_1d(np.asarray(v)) for k, v in points.items()}
    else:
        raise TypeError(f"points must be a DataFrame or a dict of arrays, not {type(points).__name__}")
    if not cols:
        raise SpecError("points has no columns: give one per sweep-axis key", key="points")
    out = {}
    for k, v in cols.items():
        try:
            out[k] = np.asarray(v, dtype="float64")
        except (TypeError, ValueError):
            raise SpecError(f"points[{k!r}] must hold numbers", key=f"points[{k!r}]", value=str(v[:3])) from None
    return out


def evaluate(
    spec: SpecLike,
    points: Points,
    backend: str = "auto",
    draws: Optional[int] = None,
    *,
    progress: bool = False,
    threads: Optional[int] = None,
    adapter: Optional[str] = None,
) -> pd.DataFrame:
    """Runs each point of ``points`` as a cell of its own, in one batched run: the call an
    optimiser makes once per generation.

    ``points`` is a DataFrame or a dict of equal-length arrays keyed by sweep-axis keys
    (``clearance``, ``error_sd``, ``frequency``, …). Point ``k`` is run for ``draws``
    machining-error draws (default: the spec's ``[sweep] draws``, else 1) with the spec's
    seed: exactly the instances of the grid cell holding those values, so the numbers are the
    ones ``prsm run`` gives for that cell, draw and backend. The spec's own ``[sweep]`` is
    replaced (``mode = "points"``, docs/sweeps.md).

    Returns one row per point and draw, in order: ``point`` (the row of ``points``), then the
    columns of ``instances.csv``; ``.attrs["manifest"]`` is the run's manifest (its backend and
    timings) and ``.attrs["notices"]`` what it said. :func:`point_yield` gives each point's
    yield.
    """
    spec = as_spec(spec)
    cols = _columns(points)
    d = spec.draws if draws is None else draws
    if not isinstance(d, (int, np.integer)) or isinstance(d, bool):
        raise SpecError(f"draws = {d!r}: must be an integer", key="draws", value=repr(d), allowed="an integer >= 1")
    try:
        text = _prsm.points_spec(
            spec.toml, spec._default_name, spec.base_dir, list(cols),
            [c.tolist() for c in cols.values()], int(d),
        )
        points_spec = Spec._from_text(text, spec._default_name, spec.base_dir)
        done = run(points_spec, backend=backend, progress=progress, threads=threads, adapter=adapter)
    except SpecError as e:
        raise _as_points_error(e, list(cols)) from None
    frame = done.instances
    frame.insert(0, "point", (frame["instance"] // int(d)).astype("int64"))
    frame.attrs["manifest"] = done.manifest
    frame.attrs["notices"] = done.notices
    return frame


def _as_points_error(e: SpecError, keys: List[str]) -> SpecError:
    """An error of the points spec, named as the caller wrote it: `sweep.axes.K` (and the
    `sweep.order` that lists the keys) is `points[K]`, `sweep.draws` is `draws`."""
    key = e.key or ""
    name = None
    if key.startswith("sweep.axes."):
        name = key[len("sweep.axes."):].split(".")[0]
    elif key == "sweep.order" and e.value in keys:
        name = e.value
    if name is not None:
        new_key = f"points[{name!r}]"
        message = str(e).replace(f"sweep.axes.{name}", new_key, 1).replace("sweep.order", new_key, 1)
        return SpecError(message, key=new_key, value=e.value, allowed=e.allowed, path=e.path)
    if key == "sweep.draws":
        return SpecError(str(e).replace("sweep.draws", "draws", 1), key="draws", value=e.value, allowed=e.allowed)
    return e


def point_yield(rows: pd.DataFrame, require: Union[str, Sequence[str]], by: Union[str, Sequence[str]] = "point") -> pd.DataFrame:
    """The yield of each group of ``rows`` (default: each point of :func:`evaluate`'s rows)
    against ``require`` (``"delta_max<=2e-5"``, or a list: then also their ``all`` row), as
    ``yield.csv`` gives it: ``n``, ``n_pass``, ``n_not_ok``, ``yield`` and its Wilson 95 %
    interval ``wilson95_lo``–``wilson95_hi``. An instance passes when its status is ok or
    step_limited and its value meets the requirement (docs/analysis.md)."""
    reqs = [require] if isinstance(require, str) else list(require)
    keys = [by] if isinstance(by, str) else list(by)
    with tempfile.TemporaryDirectory(prefix="prsm-yield-") as tmp:
        src, dst = Path(tmp, "rows.csv"), Path(tmp, "yield.csv")
        rows.to_csv(src, index=False)
        _prsm.yield_of(os.fspath(src), keys, reqs, os.fspath(dst))
        out = _frames.table(dst)
    for k in keys:
        if k in ("point", "instance", "draw"):
            out[k] = out[k].astype("int64")
    return out
