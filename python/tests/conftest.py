"""Shared specs and paths of the Python tests. They run against the installed package (`pip
install .` from the repository root) and, where they compare with the command line, against the
release binary that `cargo build --release` (or `cargo test --release`) leaves in target/."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

#: A 12-instance harmonic grid, cheap on the CPU lanes: 3 clearances × 2 frequencies × 2
#: machining-error draws, 3 periods settled (fixed, not the automatic settling) and 2 measured.
GRID = """
name = "pygrid"
scenario = "harmonic"
seed = 7
[model]
error_sd = 0.44e-6
[harmonic]
load_amplitude = 8000.0
settle_cycles = 3
measure_cycles = 2
[sweep]
draws = 2
[sweep.axes]
clearance = [1e-5, 2e-5, 3e-5]
frequency = [500.0, 1000.0]
"""

#: A deterministic engine, so that two runs of a spec agree bit for bit.
BACKEND = "cpu-simd-f32"


@pytest.fixture(scope="session")
def prsm_bin() -> Path:
    """The CLI binary, built by cargo before pytest runs (`.ci/run` builds it)."""
    path = Path(os.environ.get("PRSM_BIN", REPO / "target" / "release" / "prsm"))
    assert path.is_file(), f"{path} is missing: run `cargo build --release` first"
    return path


@pytest.fixture()
def grid_spec(tmp_path: Path) -> Path:
    p = tmp_path / "pygrid.toml"
    p.write_text(GRID)
    return p
