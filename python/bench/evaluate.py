"""The figures of docs/python.md's "Performance" section, measured back to back in one process:

1. throughput: `prsm.evaluate` on N points (default 4096) against `prsm run` of the same points
   (the same `mode = "points"` spec, written to a file, run by the CLI binary), on one backend,
   interleaved four times in alternating order: the CLI's instance-steps/s from its manifest, evaluate's from its
   end-to-end wall time (CSV reading included) and the same instance-step count, and the ratio
   of the best of each;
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


def throughput(n: int, backend: str, binary: Path, rounds: int = 4) -> dict:
    """CLI and evaluate interleaved `rounds` times, in alternating order, the best of each
    compared: the machine's rate drifts by tens of percent between minutes (the same engine in
    two runs a minute apart was seen 10 % apart), and interleaving exposes both to it."""
    spec = prsm.Spec(SPEC)
    pts = points(n)
    text = prsm._prsm.points_spec(spec.toml, spec._default_name, spec.base_dir, list(pts),
                                  [v.tolist() for v in pts.values()], 1)
    cli_rates, ours, engine_rates = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp, "points.toml")
        path.write_text(text)
        def by_cli(r: int) -> int:
            out = Path(tmp, f"cli{r}")
            subprocess.run([str(binary), "run", str(path), "--out", str(out),
                            "--backend", backend, "--quiet"], check=True)
            timings = json.loads(Path(out, "manifest.json").read_text())["timings"]
            cli_rates.append(timings["instance_steps_per_s"])
            return timings["instance_steps"]

        def by_evaluate() -> int:
            t = time.monotonic()
            rows = prsm.evaluate(spec, pts, backend=backend)
            wall = time.monotonic() - t
            timings = rows.attrs["manifest"]["timings"]
            ours.append(timings["instance_steps"] / wall)
            engine_rates.append(timings["instance_steps_per_s"])
            used.append(rows.attrs["manifest"]["backend"])
            return timings["instance_steps"]

        used: list = []
        for r in range(rounds):
            # Alternate which goes first, so that a drift favours neither.
            if r % 2 == 0:
                steps = by_cli(r)
                assert by_evaluate() == steps, "the same instances"
            else:
                steps = by_evaluate()
                assert by_cli(r) == steps, "the same instances"
    return {
        "points": n,
        "backend": used[0],
        "instance_steps": steps,
        "rounds": rounds,
        "cli_instance_steps_per_s": cli_rates,
        "evaluate_instance_steps_per_s": ours,
        "evaluate_engine_instance_steps_per_s": engine_rates,
        "ratio_of_best": max(ours) / max(cli_rates),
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


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=4096)
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--overhead-backend", action="append", default=None,
                    help="backends whose one-point overhead to measure [default: the --backend, and gpu]")
    ap.add_argument("--binary", type=Path, default=REPO / "target" / "release" / "prsm")
    a = ap.parse_args()
    # The overheads first: their cold call must be the process's first on its backend.
    costs = [overhead(b) for b in (a.overhead_backend or [a.backend, "gpu"])]
    out = {
        "machine": f"{cpu_model()}, {os.cpu_count()} cores",
        "overhead": costs,
        "throughput": throughput(a.points, a.backend, a.binary),
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
