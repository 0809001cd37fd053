//! The `prsm` binary as a user meets it: bad input exits with code 2 and a message that names
//! the key, `simulate --json` prints the metric keys, `--errors` and `clearances_file` round-trip
//! a draw, `bondgraph` prints DOT, and `info` succeeds.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn prsm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_prsm"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run prsm")
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn write(dir: &Path, name: &str, body: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, body).unwrap();
    p
}

/// Runs `simulate` on a spec expected to be rejected; returns stderr after checking exit code 2.
fn rejected(spec: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "bad.toml", spec);
    let o = prsm(&["simulate", p.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(
        o.status.code(),
        Some(2),
        "exit code for bad input; stdout {out}, stderr {err}"
    );
    assert!(out.is_empty(), "no metrics for a rejected spec: {out}");
    err
}

// ---------------------------------------------------------------------------------------------
// Bad input: exit code 2, the message names the key
// ---------------------------------------------------------------------------------------------

#[test]
fn unknown_model_key_suggests_the_nearest_valid_key() {
    let err = rejected("scenario = \"speed\"\n[model]\nclearence = 1e-5\n");
    assert!(err.contains("clearence"), "{err}");
    assert!(
        err.contains("`clearance`"),
        "should suggest `clearance`: {err}"
    );
}

#[test]
fn unknown_keys_in_other_tables_are_named_too() {
    let err = rejected("scenario = \"speed\"\n[speed]\nomgea = 10.0\n");
    assert!(
        err.contains("speed.omgea") && err.contains("`omega`"),
        "{err}"
    );
    let err = rejected("scenario = \"harmonic\"\n[harmonic]\nfrequncy = 10.0\n");
    assert!(err.contains("`frequency`"), "{err}");
    let err = rejected("scenario = \"speed\"\nsolvr = 1\n");
    assert!(err.contains("solvr") && err.contains("`solver`"), "{err}");
}

#[test]
fn malformed_toml_reports_line_and_column() {
    let err = rejected("scenario = \"speed\"\n[model]\nclearance = = 1e-5\n");
    assert!(err.contains("line 3"), "should give the line: {err}");
    assert!(err.contains("column"), "should give the column: {err}");
    assert!(err.contains("bad.toml"), "should name the file: {err}");
}

#[test]
fn a_missing_spec_file_is_bad_input_naming_the_path() {
    let o = prsm(&["simulate", "no/such/spec.toml"]);
    let (_, err) = text(&o);
    assert_eq!(
        o.status.code(),
        Some(2),
        "exit code for a missing spec; stderr {err}"
    );
    assert!(
        err.contains("no/such/spec.toml"),
        "message names the path: {err}"
    );
}

#[test]
fn negative_clearance_is_rejected_naming_the_key() {
    let err = rejected("scenario = \"harmonic\"\n[model]\nclearance = -1e-5\n");
    assert!(err.contains("model.clearance"), "{err}");
    assert!(err.contains(">= 0"), "should state the rule: {err}");
}

#[test]
fn wrong_types_and_values_name_the_key() {
    let err = rejected("scenario = \"speed\"\n[model]\nthreads = \"many\"\n");
    assert!(err.contains("model.threads"), "{err}");
    let err = rejected("scenario = \"speed\"\n[model]\nrollers = 2.5\n");
    assert!(err.contains("model.rollers"), "{err}");
    let err = rejected("scenario = \"spin\"\n");
    assert!(err.contains("scenario"), "{err}");
    let err = rejected("scenario = \"speed\"\n[speed]\nduration = -1.0\n");
    assert!(err.contains("speed.duration"), "{err}");
    let err = rejected("scenario = \"speed\"\n[model]\nfriction_static = 0.1\n");
    assert!(err.contains("model.friction_static"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// simulate --json
// ---------------------------------------------------------------------------------------------

/// The rigid check shortened to 20 ms (keeps the test fast; the physics is in tests/mechanism.rs).
const SHORT_SPEED: &str = r#"
name = "short-speed"
scenario = "speed"
seed = 1
[model]
clearance = 0.0
error_sd = 0.0
[speed]
omega = 62.8
profile = "ramp"
ramp_time = 0.01
load = 16000.0
duration = 0.02
"#;

/// A harmonic case with clearance and machining errors, 1 + 1 cycles at 200 Hz.
const SHORT_HARMONIC: &str = r#"
name = "short-harmonic"
scenario = "harmonic"
seed = 3
[model]
clearance = 0.02e-3
error_sd = 0.44e-6
[harmonic]
load_amplitude = 16000.0
frequency = 200.0
settle_cycles = 1
measure_cycles = 1
"#;

const ALWAYS_KEYS: &[&str] = &["status", "energy_residual", "steps"];
const SPEED_KEYS: &[&str] = &[
    "nut_velocity_ss",
    "velocity_error",
    "friction_ss",
    "torque_ss",
    "response_time",
    "friction_overshoot",
];
const HARMONIC_KEYS: &[&str] = &[
    "x_amp",
    "dyn_stiffness",
    "delta_max_sr",
    "delta_max_rn",
    "delta_max",
    "x_amp_h1",
    "dyn_stiffness_h1",
    "phase_h1",
];

fn simulate_json(spec: &Path, extra: &[&str]) -> serde_json::Map<String, serde_json::Value> {
    let mut args = vec!["simulate", spec.to_str().unwrap(), "--json"];
    args.extend_from_slice(extra);
    let o = prsm(&args);
    let (out, err) = text(&o);
    assert!(o.status.success(), "simulate {args:?} failed: {err}");
    match serde_json::from_str::<serde_json::Value>(&out) {
        Ok(serde_json::Value::Object(m)) => m,
        other => panic!("stdout is not a JSON object: {other:?}\n{out}"),
    }
}

fn assert_keys(m: &serde_json::Map<String, serde_json::Value>, keys: &[&str], absent: &[&str]) {
    for k in ALWAYS_KEYS.iter().chain(keys) {
        let v = m
            .get(*k)
            .unwrap_or_else(|| panic!("missing key `{k}` in {m:?}"));
        if *k == "status" {
            assert_eq!(v.as_str(), Some("ok"), "{m:?}");
        } else {
            assert!(
                v.as_f64().is_some_and(f64::is_finite),
                "`{k}` = {v} is not a finite number"
            );
        }
    }
    for k in absent {
        assert!(
            !m.contains_key(*k),
            "`{k}` does not belong to this scenario: {m:?}"
        );
    }
}

#[test]
fn simulate_json_prints_the_speed_metric_keys_on_every_cpu_backend() {
    let dir = tempfile::tempdir().unwrap();
    let spec = write(dir.path(), "speed.toml", SHORT_SPEED);
    for backend in ["cpu", "cpu-f32", "reference"] {
        let m = simulate_json(&spec, &["--backend", backend]);
        assert_keys(&m, SPEED_KEYS, HARMONIC_KEYS);
        assert_eq!(m.get("scenario").and_then(|v| v.as_str()), Some("speed"));
    }
}

#[test]
fn simulate_json_prints_the_harmonic_metric_keys() {
    let dir = tempfile::tempdir().unwrap();
    let spec = write(dir.path(), "harm.toml", SHORT_HARMONIC);
    let m = simulate_json(&spec, &["--backend", "cpu"]);
    assert_keys(&m, HARMONIC_KEYS, SPEED_KEYS);
    // dyn_stiffness = F_0 / x_amp, as printed.
    let (x, k) = (
        m["x_amp"].as_f64().unwrap(),
        m["dyn_stiffness"].as_f64().unwrap(),
    );
    assert!((k * x / 16000.0 - 1.0).abs() < 1e-12);
}

#[test]
fn simulate_writes_probes() {
    let dir = tempfile::tempdir().unwrap();
    let spec = write(dir.path(), "speed.toml", &format!("{SHORT_SPEED}[output]\nprobes = [\"nut_velocity\", \"energy_residual\"]\nprobe_samples = 11\n"));
    let csv = dir.path().join("p.csv");
    let o = prsm(&[
        "simulate",
        spec.to_str().unwrap(),
        "--backend",
        "cpu",
        "--probes",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o).1);
    let body = std::fs::read_to_string(&csv).unwrap();
    assert!(body.starts_with("t,channel,value"), "{body}");
    assert_eq!(body.lines().count(), 1 + 11 * 2, "{body}");
    assert!(body.contains("nut_velocity") && body.contains("energy_residual"));
}

// ---------------------------------------------------------------------------------------------
// --errors and clearances_file
// ---------------------------------------------------------------------------------------------

#[test]
fn errors_csv_read_back_through_clearances_file_gives_identical_metrics() {
    let dir = tempfile::tempdir().unwrap();
    let spec = write(dir.path(), "harm.toml", SHORT_HARMONIC);
    let csv = dir.path().join("errors.csv");
    let drawn = simulate_json(
        &spec,
        &[
            "--backend",
            "cpu",
            "--draw",
            "2",
            "--errors",
            csv.to_str().unwrap(),
        ],
    );
    let body = std::fs::read_to_string(&csv).unwrap();
    assert!(
        body.starts_with("interface,roller,thread,clearance"),
        "{body}"
    );
    assert_eq!(
        body.lines().count(),
        1 + 2 * 5 * 20,
        "2 interfaces x 5 rollers x 20 threads"
    );
    // The measured-data path: same spec, clearances from the file (relative to the spec).
    let with_file =
        SHORT_HARMONIC.replace("[model]\n", "[model]\nclearances_file = \"errors.csv\"\n");
    let spec2 = write(dir.path(), "harm_file.toml", &with_file);
    let read = simulate_json(&spec2, &["--backend", "cpu"]);
    let mut compared = 0;
    for (k, v) in &drawn {
        if matches!(k.as_str(), "wall_s" | "name") {
            continue;
        }
        assert_eq!(
            read.get(k),
            Some(v),
            "metric `{k}` differs between the draw and its CSV"
        );
        compared += 1;
    }
    assert!(compared >= ALWAYS_KEYS.len() + HARMONIC_KEYS.len());
    // A different draw gives different metrics (the file really replaced the draw).
    let other = simulate_json(&spec, &["--backend", "cpu", "--draw", "5"]);
    assert_ne!(other.get("x_amp"), drawn.get("x_amp"));
}

#[test]
fn clearances_file_of_the_wrong_shape_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let spec = write(dir.path(), "harm.toml", SHORT_HARMONIC);
    let csv = dir.path().join("errors.csv");
    simulate_json(
        &spec,
        &["--backend", "cpu", "--errors", csv.to_str().unwrap()],
    );
    // The file has 5 rollers; this model has 4.
    let four = SHORT_HARMONIC.replace(
        "[model]\n",
        "[model]\nrollers = 4\nclearances_file = \"errors.csv\"\n",
    );
    let spec2 = write(dir.path(), "four.toml", &four);
    let o = prsm(&["simulate", spec2.to_str().unwrap()]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("errors.csv") && err.contains("roller"),
        "{err}"
    );
}

// ---------------------------------------------------------------------------------------------
// bondgraph and info
// ---------------------------------------------------------------------------------------------

#[test]
fn bondgraph_prints_dot_with_zone_clusters_and_state_labels() {
    let o = prsm(&["bondgraph"]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(out.trim_start().starts_with("digraph"), "{out}");
    assert!(out.trim_end().ends_with('}'));
    assert_eq!(
        out.matches('{').count(),
        out.matches('}').count(),
        "braces balance"
    );
    for z in ['a', 'b', 'c', 'd', 'e'] {
        assert!(
            out.contains(&format!("subgraph cluster_{z}")),
            "cluster {z} missing"
        );
        assert!(out.contains(&format!("zone {z}")), "zone {z} label missing");
    }
    // Every storage element labelled with its state (docs/model.md §3), for each of the 5 rollers.
    for s in [
        "state phi",
        "state omega_S",
        "state x_S",
        "state v_S",
        "state v_N",
    ] {
        assert!(out.contains(s), "`{s}` missing");
    }
    for i in 0..5 {
        for s in [
            format!("state z_SR,{i}"),
            format!("state z_RN,{i}"),
            format!("state v_R,{i}"),
            format!("state beta_{i}"),
        ] {
            assert!(out.contains(&s), "`{s}` missing");
        }
    }
    assert!(!out.contains("z_SR,5"), "only 5 rollers");
    // With a spec, the spec's model is drawn.
    let dir = tempfile::tempdir().unwrap();
    let spec = write(
        dir.path(),
        "two.toml",
        "scenario = \"speed\"\n[model]\nrollers = 2\n",
    );
    let (out, _) = text(&prsm(&["bondgraph", spec.to_str().unwrap()]));
    assert!(
        out.contains("state z_SR,1") && !out.contains("state z_SR,2"),
        "{out}"
    );
}

#[test]
fn info_model_prints_derived_quantities_with_units() {
    let o = prsm(&["info", "--model"]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    for s in [
        "K_SR",
        "K_RN",
        "K1",
        "K2",
        "J_eq",
        "N/m^1.5",
        "kg*m^2",
        "clearance",
        "lambda_S",
    ] {
        assert!(out.contains(s), "`{s}` missing from info --model:\n{out}");
    }
    let o = prsm(&["info", "--model", "sweeps/rigid.toml"]);
    assert!(o.status.success(), "{}", text(&o).1);
}

#[test]
fn info_modes_prints_equilibrium_and_frequencies() {
    let o = prsm(&["info", "--modes", "sweeps/rigid.toml"]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(out.contains("equilibrium") && out.contains("Hz"), "{out}");
    assert!(out.contains("screw torsion"), "{out}");
    // 5 + 3 modes for 5 rollers.
    assert_eq!(
        out.lines().filter(|l| l.contains(" Hz")).count(),
        8,
        "{out}"
    );
    let o = prsm(&["info", "--modes"]);
    assert!(o.status.success(), "{}", text(&o).1);
}

// ---------------------------------------------------------------------------------------------
// One backend list: `simulate` and the batch commands name backends from the library's list
// ---------------------------------------------------------------------------------------------

/// `cpu-f32` is on the library's backend list for `simulate`; a batch command refuses it as bad
/// input (exit code 2) with a message that names the backend to use instead, before any work.
#[test]
fn batch_commands_refuse_cpu_f32_naming_cpu_simd_f32() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    for args in [
        vec![
            "run",
            "sweeps/rigid.toml",
            "--backend",
            "cpu-f32",
            "--out",
            out.to_str().unwrap(),
        ],
        vec!["validate", "sweeps/rigid.toml", "--backend", "cpu-f32"],
    ] {
        let o = prsm(&args);
        let (_, err) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains("cpu-f32") && err.contains("cpu-simd-f32"),
            "{args:?}: {err}"
        );
    }
    assert!(!out.exists(), "a refused backend writes nothing");
}

/// `simulate --backend` lists exactly the one-instance integrators, and refuses a batch backend
/// as clap refuses any value not on its list.
#[test]
fn simulate_lists_only_the_one_instance_backends() {
    let (help, _) = text(&prsm(&["simulate", "--help"]));
    for name in ["reference", "cpu", "cpu-f32"] {
        assert!(
            help.lines().any(|l| l
                .trim_start_matches([' ', '-'])
                .starts_with(&format!("{name}:"))),
            "{name} missing from simulate --help:\n{help}"
        );
    }
    assert!(!help.contains("cpu-simd"), "{help}");
    let o = prsm(&["simulate", "sweeps/rigid.toml", "--backend", "gpu"]);
    assert_eq!(o.status.code(), Some(2));
}
