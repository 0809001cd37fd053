//! `prsm run`, `merge`, `stats` and `validate` end to end on the cpu backend: byte-identical
//! output for any thread count, batch size and sharding; resume after a stop; the step check's
//! dt/2 re-run; and every bad input exits with code 2, names the key and writes nothing.

use prsm::batch::CpuEngine;
use prsm::spec::Spec;
use prsm::sweep::{run_ids, Plan};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_prsm");

/// 18 short harmonic instances; 2100 Hz is near the torsional resonance of this small screw,
/// where the step check fires and the instance is re-run at dt/2.
const SPEC: &str = r#"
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

fn prsm(dir: &Path, args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .current_dir(dir)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .expect("prsm runs")
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        text(&o.stdout),
        text(&o.stderr)
    );
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn setup(spec: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("spec.toml");
    std::fs::write(&path, spec).unwrap();
    (dir, path)
}

fn read(p: impl AsRef<Path>) -> Vec<u8> {
    std::fs::read(p.as_ref()).unwrap_or_else(|e| panic!("{}: {e}", p.as_ref().display()))
}

fn run_cpu(dir: &Path, out: &str, extra: &[&str]) -> Output {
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
    let err = text(&o.stderr);
    assert!(
        err.contains("--resume") && err.contains("after 8 of 18"),
        "{err}"
    );
    let part = text(&read(d.join("part/instances.csv")));
    assert_eq!(part.lines().count(), 1 + 8);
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
fn step_limited_instances_are_rerun_at_half_dt() {
    let spec = Spec::parse(SPEC, "det", Path::new(".")).unwrap();
    let plan = Plan::new(&spec).unwrap();
    // error_sd = 0, frequency = 2100 Hz (cell 1), draw 0 is instance 3.
    assert_eq!(plan.values(3), vec![0.0, 2100.0]);
    let base = plan.instance(3).unwrap().grid().unwrap().dt;
    let fin = run_ids(&plan, &CpuEngine::default(), &[0, 3], &|_| {}).unwrap();
    assert!(!fin[0].rerun);
    assert_eq!(
        fin[0].outcome.metrics.dt,
        plan.instance(0).unwrap().grid().unwrap().dt
    );
    assert!(
        fin[1].rerun,
        "the 2100 Hz instance must trip the step check"
    );
    assert_eq!(fin[1].outcome.metrics.dt, base / 2.0);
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

/// A stand-in engine for the run's policy: it reports every instance with `status` (NaN
/// metrics, the instance's own dt), or fails the whole batch with a GPU error.
struct Scripted {
    status: Option<prsm::observe::Status>,
    fixed_step: bool,
}

impl prsm::batch::Engine for Scripted {
    fn name(&self) -> &'static str {
        "scripted"
    }
    fn describe(&self) -> String {
        "test engine".into()
    }
    fn run_batch(
        &self,
        batch: &[prsm::simulate::Instance],
        _: prsm::batch::Progress<'_>,
    ) -> prsm::Result<Vec<prsm::simulate::Outcome>> {
        let Some(status) = self.status else {
            return Err(prsm::gpu::GpuError::Readback("device lost".into()).into());
        };
        let e = match status {
            prsm::observe::Status::Diverged => prsm::PrsmError::StepLimit {
                t: 0.0,
                max_steps: 1,
            },
            _ => prsm::PrsmError::invalid("test", "rejects every instance", 0),
        };
        Ok(batch
            .iter()
            .map(|inst| prsm::batch::failed(inst, &e))
            .collect())
    }
    fn fixed_step(&self) -> bool {
        self.fixed_step
    }
}

/// An error of the engine itself (the GPU) stops the run as that error: it is never turned
/// into a `diverged` status.
#[test]
fn an_engine_error_is_returned_not_reported_as_diverged() {
    let plan = Plan::new(&Spec::parse(SPEC, "det", Path::new(".")).unwrap()).unwrap();
    let broken = Scripted {
        status: None,
        fixed_step: true,
    };
    match run_ids(&plan, &broken, &[0, 1], &|_| {}) {
        Err(prsm::PrsmError::Gpu(e)) => assert!(e.to_string().contains("device lost"), "{e}"),
        Err(e) => panic!("the GPU error must come back as itself, got {e}"),
        Ok(fin) => panic!(
            "a failed batch must not give outcomes: {:?}",
            fin.iter()
                .map(|f| f.outcome.metrics.status.name())
                .collect::<Vec<_>>()
        ),
    }
    let dir = tempfile::tempdir().unwrap();
    let opts = prsm::sweep::RunOptions::new(dir.path().join("out"));
    let p = prsm::sweep::prepare(plan, opts, &broken).unwrap();
    let stop = std::sync::atomic::AtomicBool::new(false);
    let sink = prsm::progress::Silent;
    let err = prsm::sweep::execute(p, &broken, &stop, &sink).unwrap_err();
    assert!(matches!(err, prsm::PrsmError::Gpu(_)), "{err}");
    assert!(!err.is_user_error(), "a GPU failure is not bad input");
}

/// An instance the integrator rejects for a non-numerical reason gets the `failed` status, and
/// the step check does not re-run it: dt/2 cannot cure it.
#[test]
fn a_rejected_instance_is_failed_and_not_rerun() {
    use prsm::batch::Engine;
    let plan = Plan::new(&Spec::parse(SPEC, "det", Path::new(".")).unwrap()).unwrap();
    let mut inst = plan.instance(0).unwrap();
    inst.probe_samples = 1; // below the 2 a probe schedule needs
    let out = CpuEngine::default().run_batch(&[inst], &|_| {}).unwrap();
    assert_eq!(out[0].metrics.status, prsm::observe::Status::Failed);
    assert_eq!(out[0].metrics.status.name(), "failed");
    assert!(!prsm::output::tables::counts_in_statistics("failed"));

    let rejecting = Scripted {
        status: Some(prsm::observe::Status::Failed),
        fixed_step: true,
    };
    let fin = run_ids(&plan, &rejecting, &[0, 1], &|_| {}).unwrap();
    for f in &fin {
        assert_eq!(f.outcome.metrics.status.name(), "failed");
        assert!(!f.rerun, "instance {} must not be re-run at dt/2", f.id);
    }
}

/// The dt/2 re-run of `diverged` instances follows the engine's `fixed_step()` capability,
/// not its name.
#[test]
fn diverged_instances_are_rerun_on_fixed_step_engines_only() {
    let plan = Plan::new(&Spec::parse(SPEC, "det", Path::new(".")).unwrap()).unwrap();
    for fixed_step in [true, false] {
        let e = Scripted {
            status: Some(prsm::observe::Status::Diverged),
            fixed_step,
        };
        let fin = run_ids(&plan, &e, &[0, 1], &|_| {}).unwrap();
        for f in &fin {
            assert_eq!(f.outcome.metrics.status.name(), "diverged");
            assert_eq!(f.rerun, fixed_step, "fixed_step = {fixed_step}");
        }
    }
}

/// A run directory whose instances.csv lacks a column its manifest names is a malformed data
/// file: exit code 1 (not 2, the code for bad input), and the message names file and column.
#[test]
fn a_missing_column_in_a_run_directory_is_a_data_error() {
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    ok(&run_cpu(d, "r", &[]));
    let path = d.join("r/instances.csv");
    let csv = text(&read(&path));
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let drop = header.iter().position(|h| *h == "dyn_stiffness").unwrap();
    let cut: String = csv
        .lines()
        .map(|l| {
            let mut f: Vec<&str> = l.split(',').collect();
            f.remove(drop);
            f.join(",") + "\n"
        })
        .collect();
    std::fs::write(&path, cut).unwrap();
    let o = prsm(d, &["stats", "r"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(
        err.contains("instances.csv") && err.contains("has no column `dyn_stiffness`"),
        "{err}"
    );
    let e = prsm::output::tables::compute(
        &path,
        &["error_sd".into(), "frequency".into()],
        &["frequency".into()],
        &["dyn_stiffness".into()],
    )
    .unwrap_err();
    assert!(matches!(e, prsm::PrsmError::DataFile { .. }), "{e}");
    assert!(!e.is_user_error());
}

/// A CSV file that cannot be parsed is a `Csv` error keeping its path; one that cannot be
/// opened stays an I/O error on the path the user named (exit code 2).
#[test]
fn csv_errors_are_typed_and_keep_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("instances.csv");
    std::fs::write(&bad, "instance,draw,status\n0,0\n").unwrap();
    let e = prsm::plot::Table::read(&bad).unwrap_err();
    assert!(matches!(e, prsm::PrsmError::Csv { .. }), "{e:?}");
    assert!(e.to_string().starts_with(&bad.display().to_string()), "{e}");
    assert!(std::error::Error::source(&e).is_some());
    let missing = dir.path().join("nope.csv");
    let e = prsm::plot::Table::read(&missing).unwrap_err();
    assert!(matches!(e, prsm::PrsmError::Io { .. }), "{e:?}");
    assert!(e.is_user_error());
}
