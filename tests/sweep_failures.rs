//! How a sweep reports failures: an engine error stops the run as itself (never a `diverged`
//! status), an instance rejected for a non-numerical reason is `failed` and not re-run, the dt/2
//! re-run follows the engine's `fixed_step()` capability, and malformed run directories are
//! data errors that keep their path.

use crate::common::sweep::{ok, prsm, read, run_cpu, setup, text, SPEC};
use prsm::batch::CpuEngine;
use prsm::spec::Spec;
use prsm::sweep::{run_ids, Plan};
use std::path::Path;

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
    fn run_batch_until(
        &self,
        batch: &[prsm::simulate::Instance],
        _: prsm::batch::Progress<'_>,
        _: &std::sync::atomic::AtomicBool,
    ) -> prsm::Result<prsm::batch::BatchRun> {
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
        Ok(prsm::batch::BatchRun::Complete(
            batch
                .iter()
                .map(|inst| prsm::batch::failed(inst, &e))
                .collect(),
        ))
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
    assert!(!prsm::stats::counts_in_statistics("failed"));

    let rejecting = Scripted {
        status: Some(prsm::observe::Status::Failed),
        fixed_step: true,
    };
    let fin = run_ids(&plan, &rejecting, &[0, 1], &|_| {}).unwrap();
    for f in &fin {
        assert_eq!(f.outcome.metrics.status.name(), "failed");
        assert_eq!(
            f.halvings, 0,
            "instance {} must not be re-run at dt/2",
            f.id
        );
        assert!(f.error.is_none(), "instance {}: nothing to compare", f.id);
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
            assert_eq!(f.halvings > 0, fixed_step, "fixed_step = {fixed_step}");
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
