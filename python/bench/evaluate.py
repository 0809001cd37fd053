"""The figures of docs/python.md's "Performance" section, measured back to back in one process:

1. throughput: `prsm.evaluate` on N points (default 4096) against `prsm run` of the same points
   (the same `mode = "points"` spec, written to a file, run by the CLI binary), on one backend:
   the CLI's instance-steps/s from its manifest, evaluate's from its end-to-end wall time (CSV
   reading included) and the same instance-step count;
2. overhead: a one-point `prsm.evaluate`, cold (the first call of the process on that backend:
   it opens the engine) and warm (the median of the next calls), as wall time minus the
   engine's own time for the run (the manifest's `simulate_s`).

Usage, from the repository root after `pip install .` and `cargo build --release`:

    python python/bench/evaluate.py [--points 4096] [--backend auto] [--overhead-backend gpu]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import prsm

REPO = Path(__file__).resolve().parents[2]

#: The design every figure uses: a short window at 1 kHz, a few thousand steps per instance.
SPEC = {
    "name": "bench-evaluate",
    "scenario": "harmonic",
    "seed": 3,
    "model": {"error_sd": 0.44e-6},
    "harmonic": {"frequency": 1000.0, "load_amplitude": 8000.0,
                 "settle_cycles": 3, "measure_cycles": 2},
}


def points(n: int) -> dict:
    rng = np.random.default_rng(1)
    return {"clearance": rng.uniform(1e-5, 3e-5, n), "load_amplitude": rng.uniform(4000.0, 16000.0, n)}


def throughput(n: int, backend: str, binary: Path) -> dict:
    spec = prsm.Spec(SPEC)
    pts = points(n)
    text = prsm._prsm.points_spec(spec.toml, spec._default_name, spec.base_dir, list(pts),
                                  [v.tolist() for v in pts.values()], 1)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp, "points.toml")
        path.write_text(text)
        t = time.monotonic()
        subprocess.run([str(binary), "run", str(path), "--out", str(Path(tmp, "cli")),
                        "--backend", backend, "--quiet"], check=True)
        cli_wall = time.monotonic() - t
        cli = json.loads(Path(tmp, "cli", "manifest.json").read_text())
    t = time.monotonic()
    rows = prsm.evaluate(spec, pts, backend=backend)
    wall = time.monotonic() - t
    steps = cli["timings"]["instance_steps"]
    assert rows.attrs["manifest"]["timings"]["instance_steps"] == steps, "the same instances"
    ours = steps / wall
    return {
        "points": n,
        "backend": rows.attrs["manifest"]["backend"],
        "instance_steps": steps,
        "cli_process_wall_s": cli_wall,
        "cli_instance_steps_per_s": cli["timings"]["instance_steps_per_s"],
        "evaluate_wall_s": wall,
        "evaluate_instance_steps_per_s": ours,
        "ratio": ours / cli["timings"]["instance_steps_per_s"],
    }


def overhead(backend: str, repeats: int = 10) -> dict:
    spec = prsm.Spec(SPEC)
    one = {"clearance": [2e-5], "load_amplitude": [8000.0]}

    def once() -> tuple[float, float]:
        t = time.monotonic()
        rows = prsm.evaluate(spec, one, backend=backend)
        wall = time.monotonic() - t
        return wall, wall - rows.attrs["manifest"]["timings"]["simulate_s"]

    cold_wall, cold = once()
    warm = [once() for _ in range(repeats)]
    return {
        "backend": backend,
        "cold_wall_s": cold_wall,
        "cold_overhead_s": cold,
        "warm_wall_s": statistics.median(w for w, _ in warm),
        "warm_overhead_s": statistics.median(o for _, o in warm),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=4096)
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--overhead-backend", action="append", default=None,
                    help="backends whose one-point overhead to measure [default: the --backend, and gpu]")
    ap.add_argument("--binary", type=Path, default=REPO / "target" / "release" / "prsm")
    a = ap.parse_args()
    out = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "throughput": throughput(a.points, a.backend, a.binary),
        "overhead": [overhead(b) for b in (a.overhead_backend or [a.backend, "gpu"])],
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
