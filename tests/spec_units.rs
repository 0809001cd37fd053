//! A clearance written as `20` (meant: 20 µm) ran as `ok` with the nut travelling 0.33 m. Now
//! every dimensional value may carry its unit (`"20 um"`), read bit for bit as the SI number, and
//! a value outside the geometry's plausible range is refused with the likely unit named.

use prsm::spec::Spec;
use prsm::sweep::{AxisValues, Plan};
use std::path::Path;
use std::process::Command;

fn parse(text: &str) -> prsm::Result<Spec> {
    Spec::parse(text, "t", Path::new("."))
}

#[test]
fn values_with_units_are_the_si_numbers_bit_for_bit() {
    let with = parse(
        r#"scenario = "harmonic"
[model]
clearance = "20 um"
error_sd = "0.44 um"
pitch = "2 mm"
[harmonic]
load_amplitude = "16 kN"
frequency = "2.3 kHz"
"#,
    )
    .unwrap();
    let plain = parse(
        r#"scenario = "harmonic"
[model]
clearance = 20e-6
error_sd = 0.44e-6
pitch = 2e-3
[harmonic]
load_amplitude = 16000.0
frequency = 2300.0
"#,
    )
    .unwrap();
    assert_eq!(
        with.model.clearance.to_bits(),
        plain.model.clearance.to_bits()
    );
    assert_eq!(
        with.model.error_sd.to_bits(),
        plain.model.error_sd.to_bits()
    );
    assert_eq!(with.model.pitch.to_bits(), plain.model.pitch.to_bits());
    assert_eq!(with.harmonic, plain.harmonic);
    // The manifest's record of the spec is the same too, so runs resume and merge alike.
    assert_eq!(
        serde_json::to_string(&with).unwrap(),
        serde_json::to_string(&plain).unwrap()
    );
}

#[test]
fn axis_values_take_units() {
    let spec = parse(
        r#"scenario = "harmonic"
[sweep]
mode = "grid"
[sweep.axes]
clearance = ["10 um", "0.02 mm", 3e-5]
frequency = { log = ["100 Hz", "1 kHz"], n = 3 }
"#,
    )
    .unwrap();
    let plan = Plan::new(&spec).unwrap();
    let grid = |name: &str| match &plan
        .axes
        .iter()
        .find(|a| a.key.name == name)
        .unwrap()
        .values
    {
        AxisValues::Grid(v) => v.clone(),
        other => panic!("{other:?}"),
    };
    let bits = |v: Vec<f64>| v.into_iter().map(f64::to_bits).collect::<Vec<_>>();
    assert_eq!(bits(grid("clearance")), bits(vec![10e-6, 0.02e-3, 3e-5]));
    assert_eq!(grid("frequency")[0], 100.0);
    assert_eq!(grid("frequency")[2], 1000.0);
}

#[test]
fn a_unit_of_the_wrong_kind_names_the_key_and_its_unit() {
    let e = parse("scenario = \"harmonic\"\n[model]\nclearance = \"16 kN\"\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("model.clearance") && e.contains("is in m"),
        "{e}"
    );
    let e = parse("scenario = \"harmonic\"\n[model]\nthreads = \"20 mm\"\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("model.threads") && e.contains("dimensionless"),
        "{e}"
    );
    // Axes are read when the plan is built.
    let spec = parse("scenario = \"harmonic\"\n[sweep.axes]\nfrequency = [\"2 mm\"]\n").unwrap();
    let e = Plan::new(&spec).unwrap_err().to_string();
    assert!(
        e.contains("sweep.axes.frequency") && e.contains("is in Hz"),
        "{e}"
    );
}

fn simulate(dir: &Path, spec: &str) -> std::process::Output {
    let path = dir.join("s.toml");
    std::fs::write(&path, spec).unwrap();
    Command::new(env!("CARGO_BIN_EXE_prsm"))
        .args(["simulate", path.to_str().unwrap(), "--backend", "cpu"])
        .output()
        .unwrap()
}

#[test]
fn a_clearance_in_the_wrong_unit_is_refused_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let out = simulate(
        dir.path(),
        "scenario = \"harmonic\"\n[model]\nclearance = 20\n[harmonic]\nsettle_cycles = 1\nmeasure_cycles = 1\n",
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("model.clearance") && err.contains("did you mean 20e-6 (20 µm)?"),
        "{err}"
    );

    // The override lets a deliberate extreme run.
    let out = simulate(
        dir.path(),
        "scenario = \"harmonic\"\nallow_implausible = true\n[model]\nclearance = 1e-3\n[harmonic]\nsettle_cycles = 1\nmeasure_cycles = 1\n",
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn every_shipped_preset_is_plausible() {
    // The bounds must admit what the project itself runs (clearance 0 with S_d > 0, 5 kHz).
    let sweeps = Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps");
    let mut checked = 0;
    for entry in std::fs::read_dir(sweeps).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let spec = Spec::from_file(&path).unwrap();
            Plan::new(&spec)
                .and_then(|p| p.check().map(|_| ()))
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            checked += 1;
        }
    }
    assert!(checked >= 10, "only {checked} presets found");
}

#[test]
fn an_implausible_sweep_point_is_refused_before_any_work() {
    // The check the presets pass above is the one that refuses this axis value.
    let spec = parse(
        "scenario = \"harmonic\"\n[sweep]\nmode = \"grid\"\n[sweep.axes]\nclearance = [2e-5, 20.0]\n",
    )
    .unwrap();
    let e = Plan::new(&spec).unwrap().check().unwrap_err().to_string();
    assert!(
        e.contains("did you mean 20e-6 (20 µm)?") && e.contains("sweep point 1"),
        "{e}"
    );
}
