"""Bad input raises prsm.SpecError naming the key, the value and what is allowed."""

from __future__ import annotations

import pytest

import prsm
from conftest import BACKEND, GRID


def test_unknown_key_names_it_and_suggests():
    with pytest.raises(prsm.SpecError) as e:
        prsm.Spec({"scenario": "harmonic", "model": {"clearence": 2e-5}})
    err = e.value
    assert err.key == "model.clearence"
    assert "did you mean `clearance`" in err.allowed
    assert isinstance(err, ValueError) and isinstance(err, prsm.PrsmError)


def test_value_out_of_range_carries_value_and_rule():
    with pytest.raises(prsm.SpecError) as e:
        prsm.run({"scenario": "harmonic", "model": {"clearance": -1e-5}}, progress=False)
    assert (e.value.key, e.value.value, e.value.allowed) == ("model.clearance", "-0.00001", "must be >= 0")


def test_toml_text_and_its_syntax_errors():
    s = prsm.Spec(GRID)
    assert (s.name, s.scenario, s.mode, s.axes, s.instances) == (
        "pygrid", "harmonic", "grid", ["clearance", "frequency"], 12,
    )
    with pytest.raises(prsm.SpecError) as e:
        prsm.Spec('scenario = "harmonic"\n[model\n')
    assert "line 2" in str(e.value)


def test_arguments_are_checked_like_the_cli_options(grid_spec):
    with pytest.raises(prsm.SpecError) as e:
        prsm.run(grid_spec, threads=0, progress=False, backend=BACKEND)
    assert e.value.key == "threads" and "between 1 and 1024" in e.value.allowed
    with pytest.raises(prsm.SpecError) as e:
        prsm.run(grid_spec, backend="vulkan", progress=False)
    assert e.value.key == "backend" and "cpu-simd-f32" in str(e.value)

def test_evaluate_names_the_points_as_the_caller_wrote_them(grid_spec):
    with pytest.raises(prsm.SpecError) as e:
        prsm.evaluate(grid_spec, {"clearance": [1e-5, 2e-5], "frequency": [100.0]}, backend=BACKEND)
    assert e.value.key == "points['frequency']", e.value.key
    assert "clearance has 2" in str(e.value) and e.value.value == "1 values"
    with pytest.raises(prsm.SpecError) as e:
        prsm.evaluate(grid_spec, {"clearanse": [1e-5]}, backend=BACKEND)
    assert e.value.key == "points['clearanse']", e.value.key
    assert "did you mean `clearance`" in str(e.value)
    with pytest.raises(prsm.SpecError) as e:
        prsm.evaluate(grid_spec, {"clearance": [2e-5, -1e-5]}, backend=BACKEND)
    assert e.value.key == "model.clearance" and e.value.allowed.startswith("must be >= 0")
    assert "at sweep point 1 (clearance = -1e-5)" in e.value.allowed, "the point, by its row"
    with pytest.raises(prsm.SpecError) as e:
        prsm.evaluate(grid_spec, {"clearance": [1e-5]}, backend=BACKEND, draws=0)
    assert e.value.key == "draws" and e.value.allowed == "must be >= 1"


def test_missing_file_is_a_spec_error():
    with pytest.raises(prsm.SpecError) as e:
        prsm.Spec("no/such/spec.toml")
    assert e.value.path == "no/such/spec.toml"
