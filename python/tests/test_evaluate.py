"""prsm.evaluate: each point exactly its grid cell, in one batched run."""

from __future__ import annotations

import numpy as np
import pandas as pd

import prsm
from conftest import BACKEND


def test_evaluate_equals_run_on_the_same_points(grid_spec):
    grid = prsm.run(grid_spec, backend=BACKEND, progress=False).instances
    # Cells out of order, one twice, as an optimiser's population may hold them.
    points = pd.DataFrame({"frequency": [1000.0, 500.0, 1000.0, 500.0], "clearance": [3e-5, 1e-5, 3e-5, 2e-5]})
    got = prsm.evaluate(grid_spec, points, backend=BACKEND)
    assert got["point"].dtype == "int64"
    assert list(got["point"]) == [0, 0, 1, 1, 2, 2, 3, 3]
    assert list(got["draw"]) == [0, 1] * 4
    same = [c for c in grid.columns if c != "instance"]
    for k, row in points.iterrows():
        cell = grid[(grid["frequency"] == row["frequency"]) & (grid["clearance"] == row["clearance"])]
        mine = got[got["point"] == k]
        assert len(cell) == len(mine) == 2
        pd.testing.assert_frame_equal(
            mine[same].reset_index(drop=True), cell[same].reset_index(drop=True), obj=f"point {k}"
        )


def test_draws_and_a_dict_of_arrays(grid_spec):
    got = prsm.evaluate(grid_spec, {"clearance": np.array([1e-5]), "frequency": np.array([500.0])}, backend=BACKEND, draws=3)
    assert list(got["draw"]) == [0, 1, 2] and list(got["point"]) == [0, 0, 0]
    assert got["dyn_stiffness"].nunique() == 3, "three machining-error patterns"


def test_point_yield(grid_spec):
    got = prsm.evaluate(grid_spec, {"clearance": [1e-5, 3e-5], "frequency": [500.0, 500.0]}, backend=BACKEND)
    y = prsm.point_yield(got, "delta_max<=2e-5")
    assert list(y["point"]) == [0, 1]
    assert list(y["n"]) == [2.0, 2.0]
    passes = (got["delta_max"] <= 2e-5).groupby(got["point"]).sum()
    assert list(y["n_pass"]) == list(passes.astype(float))
    assert (y["wilson95_lo"] <= y["yield"]).all() and (y["yield"] <= y["wilson95_hi"]).all()


def test_an_integer_key_takes_whole_floats(grid_spec):
    # numpy hands an optimiser's integer variable over as floats; `rollers` is an integer key.
    got = prsm.evaluate(grid_spec, {"clearance": [1e-5, 1e-5], "frequency": [500.0, 500.0],
                                    "rollers": np.array([3.0, 4.0])}, backend=BACKEND, draws=1)
    assert list(got["rollers"]) == [3.0, 4.0]
    assert got["dyn_stiffness"].iloc[0] != got["dyn_stiffness"].iloc[1]
