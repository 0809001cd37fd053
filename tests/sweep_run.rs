//! `prsm run`, `merge`, `stats` and `validate` end to end on the cpu backend: byte-identical
//! output for any thread count, batch size and sharding; resume after a stop; the step check's
//! dt/2 re-run; and every bad input exits with code 2, names the key and writes nothing.

use crate::common::sweep::{ok, prsm, read, run_cpu, setup, text, SPEC};
use prsm::batch::CpuEngine;
use prsm::spec::Spec;
use prsm::sweep::{run_ids, Plan};
use std::path::Path;
#[test]
fn cpu_output_is_identical_for_threads_batches_and_shards() {
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    ok(&run_cpu(d, "a", &["--threads", "1", "--batch-size", "5"]));
    ok(&run_cpu(d, "b", &["--threads", "2", "--batch-size", "7"]));
    for k in 0..3 {
        ok(&run_cpu(
            d,
            &format!("s{k}"),
            &["--shard", &format!("{k}/3"), "--batch-size", "2"],
        ));
    }
    ok(&prsm(
        d,
        &["merge", "s0", "s2", "s1", "--out", "m", "--quiet"],
    ));
    let a = read(d.join("a/instances.csv"));
    assert_eq!(text(&a).lines().count(), 1 + 18);
    assert_eq!(
        a,
        read(d.join("b/instances.csv")),
        "1 vs 2 threads, batch 5 vs 7"
    );
    assert_eq!(
        a,
        read(d.join("m/instances.csv")),
        "3 shards merged vs no sharding"
    );
    assert_ne!(a, read(d.join("s1/instances.csv")));
    assert_eq!(read(d.join("a/probes.csv")), read(d.join("m/probes.csv")));
    assert_eq!(read(d.join("a/summary.csv")), read(d.join("m/summary.csv")));
    assert_eq!(
        read(d.join("a/error_ratio.csv")),
        read(d.join("b/error_ratio.csv"))
    );
    assert!(d.join("a/turning_points.csv").exists());
    let m: serde_json::Value = serde_json::from_slice(&read(d.join("m/manifest.json"))).unwrap();
    assert_eq!(m["state"], "complete");
    assert_eq!(m["completed"], 18);
    assert_eq!(m["merged_from"].as_array().unwrap().len(), 3);

    // A merge that lacks a shard is refused.
    let o = prsm(d, &["merge", "s0", "s1", "--out", "m2"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("2/3"), "{}", text(&o.stderr));
    assert!(!d.join("m2").exists());
}

#[test]
fn resume_after_a_stop_equals_an_uninterrupted_run() {
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    ok(&run_cpu(d, "full", &["--batch-size", "4"]));
    let o = run_cpu(d, "part", &["--batch-size", "4", "--max-batches", "2"]);
    assert_eq!(o.status.code(), Some(130), "{}", text(&o.stderr));
    // Two batches of 4 runs: the cells' checks and the first runs they allow; the rows kept
    // are the instances that completed the prefix (fewer than the runs), all of them on disk.
    let err = text(&o.stderr);
    let part = text(&read(d.join("part/instances.csv")));
    let kept = part.lines().count() - 1;
    assert!(kept > 0 && kept < 18, "{kept} rows kept");
    assert!(
        err.contains("--resume") && err.contains(&format!("after {kept} of 18")),
        "{err}"
    );
    let m: serde_json::Value = serde_json::from_slice(&read(d.join("part/manifest.json"))).unwrap();
    assert_eq!(m["state"], "interrupted");
    // A row cut short by a kill mid-write is dropped and run again.
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(d.join("part/instances.csv"))
        .unwrap();
    std::io::Write::write_all(&mut f, b"8,2,0e0,1e3,o").unwrap();
    drop(f);
    // Without --resume (or --force) a non-empty directory is refused and left alone.
    let o = run_cpu(d, "part", &["--batch-size", "4"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("--resume"));
    // Resume with another batch size: rows do not depend on it.
    ok(&run_cpu(d, "part", &["--batch-size", "3", "--resume"]));
    assert_eq!(
        read(d.join("full/instances.csv")),
        read(d.join("part/instances.csv"))
    );
    assert_eq!(
        read(d.join("full/probes.csv")),
        read(d.join("part/probes.csv"))
    );
    assert_eq!(
        read(d.join("full/summary.csv")),
        read(d.join("part/summary.csv"))
    );
    // --force replaces.
    ok(&run_cpu(d, "part", &["--force"]));
    assert_eq!(
        read(d.join("full/instances.csv")),
        read(d.join("part/instances.csv"))
    );
    // Resuming a directory of another sweep is refused.
    std::fs::write(d.join("spec.toml"), SPEC.replace("seed = 3", "seed = 4")).unwrap();
    let o = run_cpu(d, "part", &["--resume"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("another sweep"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn step_limited_instances_are_refined_until_half_the_step_agrees() {
    let spec = Spec::parse(SPEC, "det", Path::new(".")).unwrap();
    let plan = Plan::new(&spec).unwrap();
    // error_sd = 0, frequency = 2100 Hz (cell 1), draw 0 is instance 3.
    assert_eq!(plan.values(3), vec![0.0, 2100.0]);
    let base = plan.instance(3).unwrap().grid().unwrap().dt;
    let fin = run_ids(&plan, &CpuEngine::default(), &[0, 3], &|_| {}).unwrap();
    for f in &fin {
        // Both are their cell's check instance: compared with half the step, and reported at
        // the coarsest step that agreed with the next finer one within the target.
        let e = f.error.as_ref().expect("a check instance is compared");
        let grid_dt = plan.instance(f.id).unwrap().grid().unwrap().dt;
        assert!(f.halvings <= prsm::accuracy::MAX_HALVINGS);
        assert!(
            (f.outcome.metrics.dt - grid_dt / f64::from(1u32 << f.halvings)).abs() < 1e-6 * grid_dt,
            "instance {}: dt {} after {} halvings of {grid_dt}",
            f.id,
            f.outcome.metrics.dt,
            f.halvings
        );
        if f.halvings < prsm::accuracy::MAX_HALVINGS {
            assert!(e.within(prsm::accuracy::ACCURACY_TARGET), "{e:?}");
        }
    }
    assert_eq!(
        fin[1].outcome.metrics.status.name(),
        "step_limited",
        "the 2100 Hz instance must trip the step check"
    );
    assert!(fin[1].outcome.metrics.dt <= base);
}

/// A settled speed run has velocity_error and friction_overshoot near 1e-13: validation compares
/// them through the ratios they come from (1 + x), so a correct backend passes.
#[test]
fn validate_passes_settled_speed_runs() {
    let spec = r#"
name = "val-speed"
scenario = "speed"
[model]
threads = 4
rollers = 2
clearance = 0.0
[speed]
profile = "step"
load = 1600.0
duration = 0.05
[sweep]
[sweep.axes]
omega = [40.0, 62.8]
"#;
    let (dir, _) = setup(spec);
    let o = prsm(
        dir.path(),
        &["validate", "spec.toml", "--sample", "2", "--backend", "cpu"],
    );
    let out = text(&o.stdout);
    assert!(
        out.contains("velocity_error") && out.contains("result: pass"),
        "{out}\n{}",
        text(&o.stderr)
    );
    ok(&o);
}

#[test]
fn validate_and_stats() {
    let spec = r#"
name = "val"
scenario = "harmonic"
[model]
threads = 4
rollers = 2
error_sd = 0.44e-6
[harmonic]
settle_cycles = 1
measure_cycles = 1
[sweep]
draws = 2
[sweep.axes]
frequency = [300.0, 600.0, 1200.0]
"#;
    let (dir, _) = setup(spec);
    let d = dir.path();
    let o = prsm(
        d,
        &["validate", "spec.toml", "--sample", "3", "--backend", "cpu"],
    );
    ok(&o);
    let out = text(&o.stdout);
    assert!(
        out.contains("dyn_stiffness") && out.contains("result: pass"),
        "{out}"
    );
    // Exit 1 when a difference exceeds the tolerance.
    let o = prsm(
        d,
        &[
            "validate",
            "spec.toml",
            "--sample",
            "2",
            "--backend",
            "cpu",
            "--tolerance",
            "0",
        ],
    );
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stdout));
    assert!(text(&o.stdout).contains("FAIL"));

    ok(&run_cpu(d, "r", &["--validate", "2"]));
    let m: serde_json::Value = serde_json::from_slice(&read(d.join("r/manifest.json"))).unwrap();
    assert_eq!(m["validation"]["instances"].as_array().unwrap().len(), 2);
    assert!(m["peak_rss_kib"].as_u64().unwrap() > 0);

    let o = prsm(
        d,
        &[
            "stats",
            "r",
            "--metric",
            "dyn_stiffness",
            "--by",
            "frequency",
        ],
    );
    ok(&o);
    assert!(text(&o.stdout).contains("dyn_stiffness"));
    let by = text(&read(d.join("r/summary_by_frequency.csv")));
    assert_eq!(by.lines().count(), 1 + 3);
    assert!(
        by.lines().nth(1).unwrap().contains(",dyn_stiffness,2,0,"),
        "{by}"
    );
    ok(&prsm(d, &["stats", "r"]));
    let o = prsm(d, &["stats", "r", "--metric", "dyn_stifness"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("did you mean `dyn_stiffness`"),
        "{}",
        text(&o.stderr)
    );
    let o = prsm(d, &["stats", "r", "--by", "frequncy"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("--by"));
}

/// Runs `prsm run` on `spec` in a fresh directory; asserts exit code 2, that stderr names
/// `key`, and that nothing but the spec (and any pre-existing `keep` file) is left there.
fn bad(spec: &str, extra: &[&str], key: &str) {
    let (dir, _) = setup(spec);
    let d = dir.path();
    std::fs::write(d.join("a-file"), "x").unwrap();
    let mut args = vec!["run", "spec.toml", "--backend", "cpu"];
    args.extend_from_slice(extra);
    let o = prsm(d, &args);
    let err = text(&o.stderr);
    assert_eq!(
        o.status.code(),
        Some(2),
        "case `{key}`: exit {:?}, stderr {err}",
        o.status.code()
    );
    assert!(
        err.contains(key),
        "case `{key}`: stderr does not name it: {err}"
    );
    let mut left: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(
        left,
        vec!["a-file", "spec.toml"],
        "case `{key}`: files were created"
    );
}

const OK_HEAD: &str =
    "name = \"bad\"\nscenario = \"harmonic\"\n[harmonic]\nsettle_cycles = 1\nmeasure_cycles = 1\n";

#[test]
fn bad_input_exits_2_names_the_key_and_writes_nothing() {
    bad(
        "scenario = \"harmonic\"\n[model]\nclearance = = 1\n",
        &[],
        "line 3, column",
    );
    bad(
        &format!("{OK_HEAD}[model]\nclearence = 1e-5\n"),
        &[],
        "did you mean `clearance`",
    );
    bad(
        &format!("{OK_HEAD}[model]\nclearance = \"big\"\n"),
        &[],
        "model.clearance",
    );
    bad(
        &format!("{OK_HEAD}[model]\nclearance = -1e-5\n"),
        &[],
        "model.clearance",
    );
    bad(
        &format!("{OK_HEAD}[sweep.axes]\nclearance = []\n"),
        &[],
        "sweep.axes.clearance",
    );
    bad(
        &format!("{OK_HEAD}[sweep.axes]\nfrequency = {{ log = [5000.0, 50.0], n = 4 }}\n"),
        &[],
        "sweep.axes.frequency",
    );
    bad(
        &format!("{OK_HEAD}[sweep.axes]\nfrequency = {{ linear = [50.0, 500.0], n = 1 }}\n"),
        &[],
        "sweep.axes.frequency.n",
    );
    bad(
        &format!("{OK_HEAD}[sweep.axes]\nclearence = [1e-5]\n"),
        &[],
        "did you mean `clearance`",
    );
    bad(
        &format!("{OK_HEAD}[sweep.axes]\nclearance = \"wide\"\n"),
        &[],
        "sweep.axes.clearance",
    );
    bad(
        &format!("{OK_HEAD}[sweep.axes]\nclearance = [1e-5, -1e-5]\n"),
        &[],
        "model.clearance",
    );
    bad(
        &format!("{OK_HEAD}[sweep]\nmode = \"lhs\"\nsamples = 0\n"),
        &[],
        "sweep.samples",
    );
    bad(
        &format!("{OK_HEAD}[sweep]\nmode = \"montecarlo\"\n"),
        &[],
        "sweep.mode",
    );
    bad(
        &format!("{OK_HEAD}[sweep]\ndraws = 1.5\n"),
        &[],
        "sweep.draws",
    );
    bad(
        &format!("{OK_HEAD}[sweep]\nmode = \"monte-carlo\"\nsamples = 1000000000000000\n[sweep.axes]\nclearance = {{ uniform = [1e-5, 2e-5] }}\n"),
        &[],
        "too large for memory",
    );
    bad(
        &format!("{OK_HEAD}[sweep]\nmode = \"monte-carlo\"\nsamples = 100\n[sweep.axes]\nerror_sd = {{ normal = [0.0, 1e-6] }}\n"),
        &[],
        "model.error_sd",
    );
    bad(OK_HEAD, &["--out", "a-file/sub"], "--out");
    bad(OK_HEAD, &["--shard", "3/3"], "--shard");
    bad(OK_HEAD, &["--shard", "auto"], "--shard auto");
    // A non-empty output directory without --resume or --force.
    let (dir, _) = setup(OK_HEAD);
    std::fs::create_dir(dir.path().join("out")).unwrap();
    std::fs::write(dir.path().join("out/notes.txt"), "mine").unwrap();
    let o = prsm(
        dir.path(),
        &["run", "spec.toml", "--backend", "cpu", "--out", "out"],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("--out"));
    assert_eq!(
        std::fs::read_dir(dir.path().join("out")).unwrap().count(),
        1
    );
}

/// The same draw reaches every backend as the same error pattern: per draw, the backends agree
/// on δ_max far more closely than the draws differ from each other.
#[test]
fn common_random_numbers_on_every_backend() {
    use prsm::backend::{open, BackendKind};
    use prsm::batch::ReferenceEngine;
    let spec = r#"
scenario = "harmonic"
[model]
error_sd = 1.1e-6
[harmonic]
settle_cycles = 2
measure_cycles = 1
[sweep]
draws = 4
"#;
    let plan = Plan::new(&Spec::parse(spec, "crn", Path::new(".")).unwrap()).unwrap();
    let ids: Vec<u64> = (0..4).collect();
    let delta = |e: &dyn prsm::batch::Engine| -> Vec<f64> {
        run_ids(&plan, e, &ids, &|_| {})
            .unwrap()
            .iter()
            .map(|f| f.outcome.metrics.harmonic.unwrap().delta_max)
            .collect()
    };
    let cpu = delta(&CpuEngine::default());
    let mut others = vec![("reference", delta(&ReferenceEngine))];
    match open(BackendKind::Gpu, None) {
        Ok(gpu) => others.push(("gpu", delta(gpu.engine.as_ref()))),
        Err(e) if std::env::var("PRSM_REQUIRE_GPU").is_ok_and(|v| v == "1") => {
            panic!("PRSM_REQUIRE_GPU=1: {e}")
        }
        Err(e) => eprintln!("skipping the gpu backend: {e}"),
    }
    // Backends agree on δ_max to 0.1 % here (observed: reference 5e-4, f32 GPU 2e-6), while the
    // draws differ by 0.2 % to 4.5 %: a draw's pattern that changed on its way would show.
    const BACKEND_TOL: f64 = 1e-3;
    let spread = cpu.iter().cloned().fold(f64::MIN, f64::max)
        / cpu.iter().cloned().fold(f64::MAX, f64::min)
        - 1.0;
    assert!(spread > 10.0 * BACKEND_TOL, "draws should differ: {cpu:?}");
    for (name, v) in others {
        eprintln!("δ_max per draw: cpu {cpu:?}, {name} {v:?}");
        for d in 0..4 {
            let rel = (v[d] / cpu[d] - 1.0).abs();
            assert!(
                rel < BACKEND_TOL,
                "{name}, draw {d}: δ_max {} vs cpu {} ({rel:e})",
                v[d],
                cpu[d]
            );
        }
    }
}

/// Draws of an error-free point (S_d = 0) are one instance run once and copied: every copied
/// row must equal that instance run on its own, also when the draws of a point straddle a
/// batch boundary, and rows with S_d > 0 keep their own draws.
#[test]
fn error_free_draws_are_run_once_and_copied_faithfully() {
    let spec = r#"
name = "dedupe"
scenario = "harmonic"
[model]
threads = 4
rollers = 2
[harmonic]
settle_cycles = 1
measure_cycles = 1
[sweep]
draws = 3
[sweep.axes]
error_sd = [0.0, 0.5e-6]
frequency = [300.0, 600.0]
"#;
    let plan = Plan::new(&Spec::parse(spec, "dedupe", Path::new(".")).unwrap()).unwrap();
    let ids: Vec<u64> = (0..12).collect();
    let engine = CpuEngine::default();
    // Batches of 5 split the points' draws (3 per point) across batch boundaries.
    let fin: Vec<_> = ids
        .chunks(5)
        .flat_map(|c| run_ids(&plan, &engine, c, &|_| {}).unwrap())
        .collect();
    let mut distinct_errored = std::collections::BTreeSet::new();
    for f in &fin {
        let inst = plan.instance(f.id).unwrap();
        let alone = prsm::simulate::run_rk4::<f64>(&inst).unwrap();
        assert_eq!(f.outcome.metrics, alone.metrics, "instance {}", f.id);
        if inst.params.error_sd > 0.0 {
            let h = f.outcome.metrics.harmonic.unwrap();
            distinct_errored.insert(h.delta_max.to_bits());
        }
    }
    assert_eq!(
        distinct_errored.len(),
        6,
        "each errored draw is its own pattern"
    );
}

/// The issue's probe study: 100 instances × 8 channels × 65,536 samples (about 3.5 GB of
/// probes.csv by the estimate).
const PROBE_STUDY: &str = r#"
name = "probes"
scenario = "harmonic"
[harmonic]
settle_cycles = 1
measure_cycles = 1
[output]
probes = ["nut_displacement", "nut_velocity", "friction_force", "screw_speed", "input_torque", "contact_force_sr", "contact_force_rn", "energy_residual"]
probe_samples = 65536
[sweep]
draws = 100
"#;

#[test]
fn probe_output_past_its_limit_was_written_without_asking() {
    // Refused before anything is written, naming the estimate and the limit.
    bad(PROBE_STUDY, &[], "output.probes");
    let (dir, _) = setup(PROBE_STUDY);
    let o = run_cpu(dir.path(), "r", &[]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("above the limit of 2.00 GiB") && err.contains("--probe-limit"),
        "{err}"
    );
    // A shard of a tenth fits under the limit: only the instances run count.
    let o = run_cpu(dir.path(), "s", &["--shard", "0/10", "--max-batches", "0"]);
    assert_ne!(o.status.code(), Some(2), "{}", text(&o.stderr));
    // A limit below a small run's probes refuses it; raising it lets it run.
    let small = PROBE_STUDY
        .replace("probe_samples = 65536", "probe_samples = 200")
        .replace("draws = 100", "draws = 4");
    let (dir, _) = setup(&small);
    let o = run_cpu(dir.path(), "r", &["--probe-limit", "0.00001"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    ok(&run_cpu(dir.path(), "r", &["--probe-limit", "1"]));
    let o = run_cpu(dir.path(), "x", &["--probe-limit", "0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("--probe-limit 0"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn a_shard_of_a_huge_sweep_was_refused_for_the_memory_of_the_whole() {
    // 1e9 instances, of which this shard runs 10: the estimate is the shard's.
    let (dir, _) = setup(&format!(
        "{OK_HEAD}[model]\nthreads = 2\nrollers = 1\n[sweep]\ndraws = 1000000000\n"
    ));
    let o = run_cpu(dir.path(), "r", &["--shard", "0/100000000"]);
    ok(&o);
    let m: serde_json::Value =
        serde_json::from_slice(&read(dir.path().join("r/manifest.json"))).unwrap();
    let est = m["memory_estimate_bytes"].as_u64().unwrap();
    assert!(est < 1 << 30, "a 10-instance shard estimated {est} bytes");
    assert_eq!(m["completed"].as_u64(), Some(10));
}

#[test]
fn error_free_copies_with_probes_overran_the_batch_so_ctrl_c_waited() {
    // S_d = 0: every draw copies the first run's outcome. The copies, with their probe rows,
    // count toward the batch, so two batches of 2 commit at most 4 instances, not all 20.
    let (dir, _) = setup(&format!(
        "{OK_HEAD}[model]\nthreads = 2\nrollers = 1\n[output]\nprobes = [\"nut_displacement\"]\nprobe_samples = 3\n[sweep]\ndraws = 20\n"
    ));
    let o = run_cpu(
        dir.path(),
        "r",
        &["--batch-size", "2", "--max-batches", "2"],
    );
    assert_eq!(o.status.code(), Some(130), "{}", text(&o.stderr));
    let rows = text(&read(dir.path().join("r/instances.csv")))
        .lines()
        .count();
    assert!((1 + 1..=1 + 4).contains(&rows), "{rows} lines");
    // And the resumed run equals one uninterrupted.
    ok(&run_cpu(
        dir.path(),
        "r",
        &["--batch-size", "2", "--resume"],
    ));
    ok(&run_cpu(dir.path(), "whole", &[]));
    for f in ["instances.csv", "probes.csv"] {
        assert_eq!(
            read(dir.path().join("r").join(f)),
            read(dir.path().join("whole").join(f)),
            "{f}"
        );
    }
}
