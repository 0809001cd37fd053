"""prsm.run against `prsm run`, its DataFrames' types, and prsm.open."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pandas as pd
import pytest
from pandas.api import types

import prsm
from conftest import BACKEND


def text(column: pd.Series) -> list:
    """A column as the strings of its CSV fields ("" for an empty one)."""
    return ["" if pd.isna(x) else str(x) for x in column]


def cli_run(prsm_bin: Path, spec: Path, out: Path) -> None:
    subprocess.run(
        [str(prsm_bin), "run", str(spec), "--out", str(out), "--backend", BACKEND, "--quiet"],
        check=True,
    )


def test_run_equals_the_cli_csvs(prsm_bin, grid_spec, tmp_path):
    cli = tmp_path / "cli"
    cli_run(prsm_bin, grid_spec, cli)
    run = prsm.run(grid_spec, backend=BACKEND, progress=False)
    assert run.dir is None and run.complete and run.backend == BACKEND
    # Every CSV the CLI wrote, byte for byte (the engine is deterministic), and nothing more.
    csvs = sorted(p.name for p in cli.glob("*.csv"))
    assert csvs == sorted(n for n in run._files if n.endswith(".csv"))
    assert {"instances.csv", "summary.csv"} <= set(csvs)
    for name in csvs:
        assert run._files[name] == (cli / name).read_bytes(), name
    # And the DataFrames hold what the files do.
    assert len(run.instances) == 12
    for name, ours in [("instances", run.instances), ("summary", run.summary)]:
        theirs = pd.read_csv(cli / f"{name}.csv")
        assert list(ours.columns) == list(theirs.columns), name
        assert len(ours) == len(theirs), name
        for c in ours.columns:
            a, b = ours[c], theirs[c]
            if types.is_numeric_dtype(a) and not types.is_bool_dtype(a):
                pd.testing.assert_series_equal(
                    a.astype("float64"), b.astype("float64"), check_names=False, obj=f"{name}.{c}"
                )
            else:
                assert text(a) == text(b), c
    manifest = run.manifest
    assert manifest["completed"] == 12 and manifest["state"] == "complete"


def test_out_none_leaves_nothing_and_out_writes_a_run_directory(grid_spec, tmp_path, monkeypatch):
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setenv("TMPDIR", str(scratch))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)
    run = prsm.run(grid_spec, backend=BACKEND, progress=False)
    assert list(scratch.iterdir()) == [], "out=None must leave nothing on disk"
    assert run.stats(require=["delta_max<=2e-5"])["yield"]["n"].sum() == 12
    assert list(scratch.iterdir()) == []
    out = tmp_path / "run"
    kept = prsm.run(grid_spec, backend=BACKEND, out=out, progress=False)
    assert kept.dir == out and (out / "instances.csv").is_file()
    again = prsm.open(out)
    pd.testing.assert_frame_equal(again.instances, kept.instances)
    pd.testing.assert_frame_equal(again.instances, run.instances)


def test_dtypes(grid_spec):
    run = prsm.run(grid_spec, backend=BACKEND, progress=False)
    df = run.instances
    text = set(prsm._prsm.text_columns())
    assert text == {"status", "response", "poincare"}
    for c in df.columns:
        if c in ("instance", "draw"):
            assert df[c].dtype == "int64", c
        elif c in text:
            assert types.is_string_dtype(df[c]) and df[c].map(type).eq(str).all(), c
        else:
            assert df[c].dtype == "float64", c
    assert set(df["status"]) == {"ok"}
    s = run.summary
    assert s["metric"].map(type).eq(str).all()
    assert s["mean"].dtype == "float64" and s["n"].dtype == "float64"
    assert s["sensitive"].dtype == bool


def test_stats_tolerance_and_report(grid_spec, tmp_path):
    run = prsm.run(grid_spec, backend=BACKEND, out=tmp_path / "r", progress=False)
    t = run.stats(require=["delta_max<=2e-5"], target=0.5, tolerance_axis="clearance", by=["clearance"])
    assert set(t) >= {"summary_by_clearance", "yield", "tolerance"}
    y = t["yield"]
    assert list(y["clearance"]) == [1e-5, 2e-5, 3e-5]
    # The yield counted by hand from the rows: status ok (every one here) and within the limit.
    df = run.instances
    assert set(df["status"]) == {"ok"}
    by_hand = (df["delta_max"] <= 2e-5).groupby(df["clearance"]).mean()
    assert list(y["yield"]) == list(by_hand), (list(y["yield"]), list(by_hand))
    assert list(y["n"]) == [4.0, 4.0, 4.0]
    assert (tmp_path / "r" / "tolerance.csv").is_file()
    page = run.report()
    assert Path(page).name == "report.html" and Path(page).stat().st_size > 1000
    with pytest.raises(prsm.SpecError) as e:
        run.stats(metric=["dyn_stifness"])
    assert e.value.key == "metric" and "dyn_stiffness" in str(e.value)


def test_simulate_matches_the_cli(prsm_bin, grid_spec):
    import json

    spec = grid_spec.parent / "probed.toml"
    spec.write_text(grid_spec.read_text() + '[output]\nprobes = ["nut_velocity", "friction_force"]\nprobe_samples = 50\n')
    metrics, probes = prsm.simulate(spec, draw=1, backend="cpu")
    csv = grid_spec.parent / "probes.csv"
    out = subprocess.run(
        [str(prsm_bin), "simulate", str(spec), "--draw", "1", "--backend", "cpu", "--json",
         "--probes", str(csv)],
        check=True, capture_output=True, text=True,
    ).stdout
    cli = json.loads(out)
    assert metrics.keys() - {"draw"} == cli.keys()
    for k, v in cli.items():
        if k != "wall_s":
            assert metrics[k] == v, k
    theirs = pd.read_csv(csv)
    assert list(probes.columns) == list(theirs.columns) == ["t", "channel", "value"]
    assert len(probes) > 50 and set(probes["channel"]) == {"nut_velocity", "friction_force"}
    pd.testing.assert_frame_equal(probes, theirs, check_dtype=False)


def test_adapters_is_a_list_of_dicts():
    a = prsm.adapters()
    assert isinstance(a, list)
    for ad in a:
        assert {"index", "name", "backend", "device_type"} <= set(ad)


def test_threads_are_per_call_and_do_not_change_the_numbers(grid_spec):
    one = prsm.run(grid_spec, backend=BACKEND, progress=False, threads=1).instances
    two = prsm.run(grid_spec, backend=BACKEND, progress=False, threads=2).instances
    pd.testing.assert_frame_equal(one, two)
