//! `prsm bench` as a user runs it: `--json` keeps its keys and adds the measured peaks, the
//! percent of peak per backend, the square-root bound of the lane engines and the
//! heterogeneous workload; `--no-peak` leaves the percents out; a bad `--peak-seconds` is a
//! user error. Speed is never asserted.

use std::process::{Command, Output};

/// Relative tolerance of a figure recomputed from others of the JSON: the float round trip.
const JSON_ROUND_TRIP: f64 = 1e-9;

fn prsm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_prsm"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run prsm")
}

fn json(args: &[&str]) -> serde_json::Value {
    let o = prsm(args);
    let (out, err) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert!(o.status.success(), "prsm {args:?}: {err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("not JSON ({e}): {out}"))
}

fn positive(v: &serde_json::Value, what: &str) -> f64 {
    let x = v
        .as_f64()
        .unwrap_or_else(|| panic!("{what} is not a number: {v}"));
    assert!(x.is_finite() && x > 0.0, "{what} = {x}");
    x
}

#[test]
fn bench_json_has_the_peaks_and_the_percent_of_peak() {
    let doc = json(&["bench", "--instances", "8", "--steps", "200", "--json"]);
    // The keys of before.
    for k in ["workload", "results", "ratios"] {
        assert!(doc.get(k).is_some(), "key {k}: {doc}");
    }
    assert!(doc["workload"]["nominal_flops_per_step"].as_u64() == Some(7315));
    // The peaks.
    for p in ["cpu_f32", "cpu_f64"] {
        positive(&doc["peaks"][p]["gflops"], p);
        assert_eq!(doc["peaks"][p]["check"]["ok"], true, "{p}");
    }
    for p in ["sqrt_f32", "sqrt_f64"] {
        positive(&doc["peaks"][p]["gsqrt_per_s"], p);
        positive(&doc["peaks"][p]["lanes"], p);
        assert_eq!(doc["peaks"][p]["check"]["ok"], true, "{p}");
    }
    // The flank evaluations of one instance-step, per workload: 4 stages x 2 interfaces x
    // rollers x threads.
    let flanks = |name: &serde_json::Value| {
        let w = doc["workloads"]
            .as_array()
            .expect("workloads")
            .iter()
            .find(|w| &w["name"] == name)
            .unwrap_or_else(|| panic!("no workload {name}"));
        8.0 * positive(&w["rollers"], "rollers") * positive(&w["threads"], "threads")
    };
    let results = doc["results"].as_array().expect("results");
    assert!(!results.is_empty());
    let backends: Vec<&str> = results
        .iter()
        .map(|r| r["backend"].as_str().unwrap())
        .collect();
    if std::env::var("PRSM_REQUIRE_GPU").as_deref() == Ok("1") {
        assert!(backends.contains(&"gpu"), "a gpu row: {backends:?}");
    }
    if backends.contains(&"gpu") {
        positive(&doc["peaks"]["gpu"]["gflops"], "gpu peak");
    }
    for r in results {
        let b = r["backend"].as_str().unwrap();
        for k in [
            "hardware",
            "instances",
            "steps_per_instance",
            "wall_s",
            "instance_steps_per_s",
            "flank_evaluations_per_s",
            "nominal_gflops",
            "ok",
            "workload",
        ] {
            assert!(r.get(k).is_some(), "{b}: key {k}");
        }
        positive(&r["instance_steps_per_s"], "instance-steps/s");
        // Spare rungs exist only where the sweep's stream runs ladders.
        let (started, used) = (&r["spare_runs"], &r["spare_runs_used"]);
        if r["workload"] == "heterogeneous" {
            let (Some(s), Some(u)) = (started.as_u64(), used.as_u64()) else {
                panic!("{b}: spare runs {started}, used {used}: not counts");
            };
            assert!(u <= s, "{b}: {u} spare runs used of {s} started");
        } else {
            assert!(started.is_null() && used.is_null(), "{b}: {r}");
        }
        let gflops = positive(&r["gflops"], "gflops");
        let peak = positive(&r["peak_gflops"], "peak_gflops");
        let pct = positive(&r["percent_of_peak"], "percent_of_peak");
        // Tolerance of the JSON's float round trip.
        assert!(
            (pct - 100.0 * gflops / peak).abs() <= JSON_ROUND_TRIP * pct,
            "{b}"
        );
        let expected_peak = match b {
            "gpu" => "gpu-f32",
            "cpu-simd-f32" => "cpu-f32",
            _ => "cpu-f64",
        };
        assert_eq!(r["peak"], expected_peak, "{b}");
        // The gpu path on a software adapter is also held against the CPU it runs on.
        let software = r["hardware"].as_str().unwrap().contains("llvmpipe");
        if b == "gpu" && software {
            assert!(r["software_adapter"].is_string(), "{b}: {r}");
            let cpu = positive(&r["cpu_f32_peak_gflops"], "cpu_f32_peak_gflops");
            assert_eq!(r["cpu_f32_peak_gflops"], doc["peaks"]["cpu_f32"]["gflops"]);
            let share = positive(&r["percent_of_cpu_f32_peak"], "percent_of_cpu_f32_peak");
            assert!(
                (share - 100.0 * gflops / cpu).abs() <= JSON_ROUND_TRIP * share,
                "{b}"
            );
        } else {
            assert!(
                r["software_adapter"].is_null() && r["percent_of_cpu_f32_peak"].is_null(),
                "{b}"
            );
        }
        // The engines that take a square root per flank on the CPU's vectors are held against
        // the measured square roots; the others have no such bound.
        let sqrt_peak = match b {
            "cpu-simd-f32" => Some("sqrt_f32"),
            "cpu-simd" => Some("sqrt_f64"),
            "gpu" if software => Some("sqrt_f32"),
            _ => None,
        };
        if let Some(p) = sqrt_peak {
            let bound = positive(&r["sqrt_bound_instance_steps_per_s"], "sqrt bound");
            let roots = positive(&doc["peaks"][p]["gsqrt_per_s"], p) * 1e9;
            let flanks = flanks(&r["workload"]);
            assert!(
                (bound - roots / flanks).abs() <= JSON_ROUND_TRIP * bound,
                "{b}: {bound}"
            );
            let pct = positive(&r["percent_of_sqrt_bound"], "percent_of_sqrt_bound");
            let rate = positive(&r["instance_steps_per_s"], "rate");
            assert!(
                (pct - 100.0 * rate / bound).abs() <= JSON_ROUND_TRIP * pct,
                "{b}"
            );
        } else {
            assert!(
                r["sqrt_bound_instance_steps_per_s"].is_null()
                    && r["percent_of_sqrt_bound"].is_null(),
                "{b}: {r}"
            );
        }
    }
}

#[test]
fn bench_no_peak_leaves_the_percent_out() {
    let doc = json(&[
        "bench",
        "--instances",
        "2",
        "--steps",
        "200",
        "--backend",
        "cpu",
        "--no-peak",
        "--json",
    ]);
    let r = &doc["results"][0];
    assert!(
        r["percent_of_peak"].is_null() && r["peak_gflops"].is_null(),
        "{r}"
    );
    assert!(
        r["sqrt_bound_instance_steps_per_s"].is_null() && r["percent_of_sqrt_bound"].is_null(),
        "{r}"
    );
    assert!(doc["peaks"]["sqrt_f32"].is_null(), "{doc}");
    assert!(doc["peaks"]["cpu_f64"].is_null());
    positive(&r["gflops"], "gflops");
}

#[test]
fn bench_text_names_the_peak_and_percent() {
    let o = prsm(&[
        "bench",
        "--instances",
        "2",
        "--steps",
        "200",
        "--backend",
        "cpu",
        "--backend",
        "cpu-simd-f32",
        "--workload",
        "uniform",
        "--peak-seconds",
        "0.02",
    ]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        out.contains("f64") && out.contains("% peak") && out.contains("[peak cpu-f64]"),
        "{out}"
    );
    // The lane engine's line under its row; the scalar engine has none.
    assert!(out.contains("square roots: f32"), "{out}");
    assert!(
        out.contains("cpu-simd-f32: ") && out.contains("% of the square-root bound"),
        "{out}"
    );
    assert!(!out.contains("  cpu: "), "{out}");
}

#[test]
fn bench_rejects_a_peak_time_out_of_range() {
    let o = prsm(&["bench", "--peak-seconds", "0", "--backend", "cpu"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--peak-seconds") && err.contains("0.01"),
        "{err}"
    );
}

#[test]
fn bench_runs_the_heterogeneous_workload_through_the_scheduler() {
    let doc = json(&[
        "bench",
        "--instances",
        "6",
        "--steps",
        "200",
        "--backend",
        "cpu",
        "--no-peak",
        "--json",
    ]);
    let names: Vec<&str> = doc["workloads"]
        .as_array()
        .expect("workloads")
        .iter()
        .map(|w| w["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["uniform", "heterogeneous"]);
    let het = doc["results"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["workload"] == "heterogeneous")
        .expect("a heterogeneous row");
    assert_eq!(het["instances"], 6, "{het}");
    // The Monte Carlo preset's lengths differ: the longest is well above the uniform 200.
    assert!(het["steps_per_instance"].as_u64().unwrap() > 1000, "{het}");
    // Every run's steps count, the error check's included: more than one run per instance.
    let steps = het["instance_steps"].as_u64().unwrap();
    assert!(steps > 6 * 1000, "{het}");
    positive(
        &doc["workload_ratios"]["cpu"]["heterogeneous/uniform"],
        "heterogeneous/uniform",
    );

    // One workload alone.
    let doc = json(&[
        "bench",
        "--instances",
        "2",
        "--steps",
        "200",
        "--backend",
        "cpu",
        "--no-peak",
        "--workload",
        "uniform",
        "--json",
    ]);
    assert_eq!(doc["results"].as_array().unwrap().len(), 1);
}

/// `PRSM_SIMD_ISA` as a user sets it: `baseline` runs the portable lanes (the engine says so in
/// its description), and a value that keys no instruction set exits 2 naming it, before any
/// result is printed and before any peak is measured.
#[test]
fn bench_takes_the_simd_instruction_set_cap_and_refuses_a_bad_one() {
    // `peak`: the peak arguments (`--no-peak`, or the seconds per peak).
    let run = |isa: &str, peak: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_prsm"))
            .args([
                "bench",
                "--backend",
                "cpu-simd-f32",
                "--workload",
                "uniform",
            ])
            .args(["--instances", "8", "--steps", "200"])
            .args(peak)
            .env("PRSM_SIMD_ISA", isa)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .expect("run prsm")
    };
    let o = run("baseline", &["--no-peak", "--json"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.contains("lanes (baseline)"), "{out}");
    let o = run("avx9", &["--no-peak", "--json"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("PRSM_SIMD_ISA") && err.contains("avx9") && err.contains("avx512"),
        "{err}"
    );
    assert!(
        o.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    // The bad value fails before the peaks are measured: with 60 s per peak, measuring them
    // first would take minutes (CPU f32, f64 and the square roots), checking first a moment.
    let start = std::time::Instant::now();
    let o = run("avx9", &["--peak-seconds", "60"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("avx9"), "{err}");
    assert!(
        start.elapsed().as_secs() < 60,
        "the bad PRSM_SIMD_ISA was found only after the peaks: {:?}",
        start.elapsed()
    );
}
