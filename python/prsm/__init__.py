"""prsm from Python: the planetary roller screw engine's studies as pandas DataFrames.

A thin layer over the Rust library that the ``prsm`` command line is built on: the same
specs, validation, engines, files and column names (docs/python.md).

    >>> import prsm
    >>> run = prsm.run("sweeps/harmonic.toml")           # doctest: +SKIP
    >>> run.instances[["frequency", "dyn_stiffness"]]   # doctest: +SKIP

Entry points: :class:`Spec`, :func:`run`, :func:`evaluate` (a population of designs in one
batch, for optimisers), :func:`point_yield`, :func:`simulate`, :func:`open`,
:func:`adapters`. Errors: :class:`SpecError` (bad input), :class:`RunError` (the engine).
"""

from __future__ import annotations

import json
from typing import Any, Dict, List, Tuple

import pandas as pd

from . import _prsm
from ._errors import PrsmError, RunError, SpecError
from ._run import Run, evaluate, open, point_yield, run
from ._spec import Spec, SpecLike, as_spec

__version__: str = _prsm.__version__

__all__ = [
    "Spec",
    "Run",
    "run",
    "evaluate",
    "point_yield",
    "simulate",
    "open",
    "adapters",
    "PrsmError",
    "SpecError",
    "RunError",
]


def simulate(spec: SpecLike, draw: int = 0, backend: str = "reference") -> Tuple[Dict[str, Any], pd.DataFrame]:
    """``prsm simulate``: the spec's base instance (its ``[sweep]`` is ignored) with
    machining-error draw ``draw`` on ``backend`` (``reference``, the adaptive f64 RKF45;
    ``cpu``, RK4 in f64; ``cpu-f32``).

    Returns the metrics (``prsm simulate --json``'s object: status, every metric, the
    steady-state window of a harmonic run, evaluations, wall_s) and the probe series the spec
    asks for (``probes = [...]``) as a DataFrame with columns t, channel, value.
    """
    spec = as_spec(spec)
    metrics, times, channels, values = _prsm.simulate(
        spec.toml, spec._default_name, spec.base_dir, int(draw), backend
    )
    n = len(times)
    probes = pd.DataFrame(
        {
            "t": [t for t in times for _ in channels],
            "channel": [c for _ in range(n) for c in channels],
            "value": [values[c][k] for k in range(n) for c in range(len(channels))],
        }
    )
    return json.loads(metrics), probes


def adapters() -> List[Dict[str, Any]]:
    """The GPU adapters wgpu finds (``prsm info --adapters``), in ``adapter=`` index order."""
    return json.loads(_prsm.adapters())
