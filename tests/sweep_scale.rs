//! A 100,000-instance monte-carlo sweep streams: its peak memory while integrating is that of a
//! 10,000-instance sweep of the same instances (plus noise), not ten times it. Materialising the
//! instances would cost well over 1 kB each (parameters, derived quantities, clearances,
//! outcomes): ≥ 100 MB for 100,000, far above the margin allowed here.

use std::path::Path;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_prsm");

/// Extra peak memory allowed for 10× the instances, KiB: allocator noise and buffer growth,
/// an order of magnitude below what holding the instances would take.
const GROWTH_MARGIN_KIB: u64 = 8 * 1024;

/// Tiny instances: one roller, two threads, a 100 kHz load measured over one period of 4 steps.
/// That load is faster than the model's fastest mode, a deliberate extreme (only memory is
/// measured here), so the spec opts out of the plausibility bounds.
fn spec(samples: u64) -> String {
    format!(
        r#"
name = "mc"
scenario = "harmonic"
allow_implausible = true
[model]
threads = 2
rollers = 1
[harmonic]
frequency = 100000.0
settle_cycles = 0
measure_cycles = 1
[output]
probe_samples = 2
[sweep]
mode = "monte-carlo"
samples = {samples}
[sweep.axes]
clearance = {{ uniform = [1e-5, 3e-5] }}
error_sd = {{ uniform = [0.0, 1.1e-6] }}
"#
    )
}

fn run(dir: &Path, samples: u64) -> serde_json::Value {
    let name = format!("s{samples}.toml");
    std::fs::write(dir.join(&name), spec(samples)).unwrap();
    let out = format!("out{samples}");
    let o = Command::new(BIN)
        .args([
            "run",
            &name,
            "--backend",
            "cpu",
            "--threads",
            "2",
            "--quiet",
            "--out",
            &out,
        ])
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = std::fs::read_to_string(dir.join(&out).join("instances.csv"))
        .unwrap()
        .lines()
        .count() as u64;
    assert_eq!(rows, samples + 1);
    serde_json::from_slice(&std::fs::read(dir.join(&out).join("manifest.json")).unwrap()).unwrap()
}

#[test]
fn hundred_thousand_instances_stream_in_flat_memory() {
    let dir = tempfile::tempdir().unwrap();
    let small = run(dir.path(), 10_000);
    let big = run(dir.path(), 100_000);
    let kib = |m: &serde_json::Value, k: &str| m[k].as_u64().expect("VmHWM recorded (Linux)");
    let (s, b) = (
        kib(&small, "peak_rss_simulation_kib"),
        kib(&big, "peak_rss_simulation_kib"),
    );
    eprintln!(
        "100,000 instances: wall {:.2} s (simulate {:.2} s, statistics {:.2} s), peak RSS {} KiB while \
         integrating, {} KiB in all; 10,000 instances: {} KiB",
        big["timings"]["wall_s"].as_f64().unwrap(),
        big["timings"]["simulate_s"].as_f64().unwrap(),
        big["timings"]["statistics_s"].as_f64().unwrap(),
        b,
        kib(&big, "peak_rss_kib"),
        s
    );
    assert_eq!(big["completed"], 100_000);
    // One cycle at 100 kHz is implausible on purpose (it keeps the run short): the flanks never
    // meet, so most instances are `implausible` (a negative δ_max), none failed or diverged.
    let counts = big["status_counts"].as_object().unwrap();
    let finished: u64 = ["ok", "implausible"]
        .iter()
        .map(|k| counts.get(*k).and_then(|v| v.as_u64()).unwrap_or(0))
        .sum();
    assert_eq!(finished, 100_000, "{counts:?}");
    assert!(
        b < s + GROWTH_MARGIN_KIB,
        "peak RSS grew from {s} KiB to {b} KiB for 10x the instances"
    );
}
