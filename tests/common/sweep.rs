//! The 18-instance sweep the `prsm run` tests share, and helpers that run the binary on it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub const BIN: &str = env!("CARGO_BIN_EXE_prsm");

/// 18 short harmonic instances; 2100 Hz is near the torsional resonance of this small screw,
/// where the step check fires and the instance is re-run at dt/2.
pub const SPEC: &str = r#"
name = "det"
scenario = "harmonic"
seed = 3
[model]
threads = 4
rollers = 2
[harmonic]
settle_cycles = 2
measure_cycles = 1
[output]
probes = ["nut_displacement"]
probe_samples = 3
[sweep]
mode = "grid"
draws = 3
[sweep.axes]
frequency = [1000.0, 2100.0, 3000.0]
error_sd = [0.0, 1.1e-6]
"#;

pub fn prsm(dir: &Path, args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .current_dir(dir)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .expect("prsm runs")
}

pub fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        text(&o.stdout),
        text(&o.stderr)
    );
}

pub fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

pub fn setup(spec: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("spec.toml");
    std::fs::write(&path, spec).unwrap();
    (dir, path)
}

pub fn read(p: impl AsRef<Path>) -> Vec<u8> {
    std::fs::read(p.as_ref()).unwrap_or_else(|e| panic!("{}: {e}", p.as_ref().display()))
}

pub fn run_cpu(dir: &Path, out: &str, extra: &[&str]) -> Output {
    let mut args = vec![
        "run",
        "spec.toml",
        "--backend",
        "cpu",
        "--quiet",
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    prsm(dir, &args)
}

/// Sets column `col` of line `line` (1-based, the header is line 1) of a CSV file to `value`.
pub fn edit_field(path: &Path, line: usize, col: &str, value: &str) {
    let t = text(&read(path));
    let mut lines: Vec<String> = t.lines().map(str::to_string).collect();
    let c = lines[0].split(',').position(|h| h == col).unwrap();
    let mut f: Vec<&str> = lines[line - 1].split(',').collect();
    f[c] = value;
    lines[line - 1] = f.join(",");
    std::fs::write(path, lines.join("\n") + "\n").unwrap();
}

/// Removes the seal from `dir`'s manifest, as in a directory written before prsm sealed them:
/// the rows alone must then give the damage away.
pub fn unseal(dir: &Path) {
    let p = dir.join("manifest.json");
    let mut m: serde_json::Value = serde_json::from_slice(&read(&p)).unwrap();
    m.as_object_mut().unwrap().remove("seal");
    std::fs::write(&p, serde_json::to_vec_pretty(&m).unwrap()).unwrap();
}
