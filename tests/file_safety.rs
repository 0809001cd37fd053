//! Files prsm writes are whole or absent, and nothing it writes lands on a run's raw results or
//! outside the directory given: outputs replace a file by a rename (never rewrite it in place,
//! never write through a planted symlink), a run's raw files are refused as outputs, input files
//! are read only when they are regular and small enough, `--force` deletes only after every
//! check, and a killed merge is finished by running it again.

use crate::common::process::{assert_same_csv_files, csv_files};
use crate::common::sweep::{ok, prsm, read, run_cpu, setup, text, BIN, SPEC};
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Every file of `dir` with its bytes (directories as an empty marker), sorted by name.
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| {
            let e = e.unwrap();
            let name = e.file_name().to_string_lossy().into_owned();
            let bytes = if e.file_type().unwrap().is_dir() {
                vec![]
            } else {
                read(e.path())
            };
            (name, bytes)
        })
        .collect();
    v.sort();
    v
}

fn names(dir: &Path) -> Vec<String> {
    snapshot(dir).into_iter().map(|f| f.0).collect()
}

/// No temporary file of the atomic writer is left in `dir`.
fn no_temporaries(dir: &Path) {
    for n in names(dir) {
        assert!(
            prsm::output::atomic::temporary_of(&n).is_none(),
            "{}: temporary file {n} left behind",
            dir.display()
        );
    }
}

fn exit_2_naming(o: &Output, what: &str) -> String {
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{what}: {err}");
    assert!(!err.contains("panicked"), "{what}: {err}");
    err
}

#[test]
fn stats_plot_and_simulate_replace_their_files_instead_of_rewriting_them_in_place() {
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    ok(&run_cpu(d, "r", &[]));
    // A hard link shares the inode: a file rewritten in place changes it, a file replaced by a
    // rename leaves it alone (what a reader holding the old file, or a kill mid-write, relies on).
    let outside = d.join("outside");
    std::fs::create_dir(&outside).unwrap();
    let cases: [(&str, &[&str]); 4] = [
        ("r/summary.csv", &["stats", "r"]),
        (
            "r/p.svg",
            &[
                "plot",
                "r",
                "--x",
                "frequency",
                "--y",
                "delta_max",
                "--out",
                "r/p.svg",
            ],
        ),
        (
            "p.csv",
            &[
                "simulate",
                "spec.toml",
                "--backend",
                "cpu",
                "--probes",
                "p.csv",
            ],
        ),
        (
            "e.csv",
            &[
                "simulate",
                "spec.toml",
                "--backend",
                "cpu",
                "--errors",
                "e.csv",
            ],
        ),
    ];
    for (k, (file, args)) in cases.iter().enumerate() {
        std::fs::write(d.join(file), "old\n").unwrap();
        let link = outside.join(format!("link{k}"));
        std::fs::hard_link(d.join(file), &link).unwrap();
        ok(&prsm(d, args));
        assert_eq!(read(&link), b"old\n", "{file} was rewritten in place");
        assert_ne!(read(d.join(file)), b"old\n", "{file} was not written");
    }
    no_temporaries(&d.join("r"));
    no_temporaries(d);
}

#[test]
fn a_failed_write_leaves_neither_a_partial_nor_an_empty_file() {
    let d = tempfile::tempdir().unwrap();
    let path = d.path().join("summary.csv");
    let err = prsm::output::atomic::write_csv(&path, |w| {
        w.write_record(["a", "b"])?;
        // A record of another length fails the writer half way, as a full disk would.
        w.write_record(["1"])
    });
    assert!(err.is_err(), "the unequal record must fail");
    assert_eq!(
        names(d.path()),
        Vec::<String>::new(),
        "a failed write leaves nothing"
    );
}

#[test]
fn a_run_directorys_raw_files_are_refused_as_outputs() {
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    ok(&run_cpu(d, "r", &[]));
    std::fs::copy(d.join("spec.toml"), d.join("r/spec.toml")).unwrap();
    std::os::unix::fs::symlink(d.join("r"), d.join("alias")).unwrap();
    let before = snapshot(&d.join("r"));
    let plot = |out: &'static str| -> Vec<&'static str> {
        vec![
            "plot",
            "r",
            "--x",
            "frequency",
            "--y",
            "delta_max",
            "--out",
            out,
        ]
    };
    let cases: Vec<(&str, Vec<&str>)> = vec![
        (
            "r/instances.csv",
            vec!["stats", "r", "--out", "r/instances.csv"],
        ),
        ("r/manifest.json", plot("r/manifest.json")),
        (
            "r/instances.csv",
            vec![
                "simulate",
                "spec.toml",
                "--backend",
                "cpu",
                "--probes",
                "r/instances.csv",
            ],
        ),
        (
            "r/../r/probes.csv",
            vec![
                "simulate",
                "spec.toml",
                "--backend",
                "cpu",
                "--errors",
                "r/../r/probes.csv",
            ],
        ),
        (
            "alias/spec.toml",
            vec!["stats", "r", "--out", "alias/spec.toml"],
        ),
    ];
    for (path, args) in &cases {
        let err = exit_2_naming(&prsm(d, args), path);
        assert!(
            err.contains(path) && err.contains("raw file"),
            "{args:?}: the message names the path and why: {err}"
        );
        assert!(snapshot(&d.join("r")) == before, "{args:?} changed r");
    }
    // Outside a run directory the same names are ordinary outputs.
    ok(&prsm(d, &["stats", "r", "--out", "instances.csv"]));
}

#[test]
fn a_symlink_planted_in_a_run_directory_is_replaced_not_written_through() {
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    ok(&run_cpu(d, "r", &[]));
    let precious = d.join("precious.txt");
    std::fs::write(&precious, "precious\n").unwrap();
    for (name, args) in [
        ("summary.csv", vec!["stats", "r"]),
        (
            "delta_max_vs_frequency.svg",
            vec!["plot", "r", "--x", "frequency", "--y", "delta_max"],
        ),
        ("report.html", vec!["report", "r"]),
    ] {
        let planted = d.join("r").join(name);
        let _ = std::fs::remove_file(&planted);
        std::os::unix::fs::symlink(&precious, &planted).unwrap();
        ok(&prsm(d, &args));
        assert_eq!(read(&precious), b"precious\n", "{args:?} wrote through");
        assert!(
            !std::fs::symlink_metadata(&planted)
                .unwrap()
                .file_type()
                .is_symlink(),
            "{name}: the symlink was replaced by the file"
        );
    }
    // The append-only files are opened without following a symlink either: a resume refuses.
    let o = run_cpu(d, "part", &["--batch-size", "4", "--max-batches", "2"]);
    assert_eq!(o.status.code(), Some(130), "{}", text(&o.stderr));
    let copy = d.join("instances_copy.csv");
    std::fs::rename(d.join("part/instances.csv"), &copy).unwrap();
    let kept = read(&copy);
    std::os::unix::fs::symlink(&copy, d.join("part/instances.csv")).unwrap();
    let o = run_cpu(d, "part", &["--batch-size", "4", "--resume"]);
    assert!(!o.status.success(), "a resume through a symlink must fail");
    assert!(read(&copy) == kept, "the resume wrote through the symlink");
}

/// Runs prsm with `args` in `dir` and waits at most `bound` (a FIFO would block it forever).
fn prsm_bounded(dir: &Path, args: &[&str], bound: Duration) -> Output {
    let mut child = Command::new(BIN)
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("prsm runs");
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > bound {
            child.kill().unwrap();
            let _ = child.wait();
            panic!("{args:?} still running after {bound:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    child.wait_with_output().unwrap()
}

/// A refusal comes long before anything is simulated; generous for a loaded machine.
const REFUSAL_BOUND: Duration = Duration::from_secs(60);

#[test]
fn a_special_or_huge_spec_or_clearances_file_exits_2_at_once_without_echoing_it() {
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    let fifo = d.join("fifo");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let huge = d.join("huge.toml");
    let f = std::fs::File::create(&huge).unwrap();
    f.set_len(prsm::input::SPEC_MAX_BYTES + 1).unwrap();
    for (spec, rule) in [
        ("fifo", "regular file"),
        ("/dev/zero", "regular file"),
        (".", "regular file"),
        ("huge.toml", "at most"),
    ] {
        let o = prsm_bounded(d, &["simulate", spec, "--backend", "cpu"], REFUSAL_BOUND);
        let err = exit_2_naming(&o, spec);
        assert!(err.contains(spec) && err.contains(rule), "{spec}: {err}");
    }
    for (file, rule) in [
        ("/dev/zero", "regular file"),
        ("fifo", "regular file"),
        ("/etc/passwd", "line 1"),
    ] {
        let body = SPEC.replace(
            "[model]\n",
            &format!("[model]\nclearances_file = {file:?}\n"),
        );
        std::fs::write(d.join("c.toml"), body).unwrap();
        let o = prsm_bounded(
            d,
            &["simulate", "c.toml", "--backend", "cpu"],
            REFUSAL_BOUND,
        );
        let err = exit_2_naming(&o, file);
        assert!(err.contains(file) && err.contains(rule), "{file}: {err}");
        assert!(
            !err.contains("root"),
            "{file}: the message echoes the file's content: {err}"
        );
    }
}

#[test]
fn a_bad_gpu_clearance_layout_with_force_keeps_the_previous_run() {
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    ok(&run_cpu(d, "r", &[]));
    let before = snapshot(&d.join("r"));
    let o = Command::new(BIN)
        .args([
            "run",
            "spec.toml",
            "--backend",
            "gpu",
            "--force",
            "--quiet",
            "--out",
            "r",
        ])
        .current_dir(d)
        .env(prsm::gpu::ClearanceLayout::ENV, "garbage")
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .expect("prsm runs");
    exit_2_naming(&o, "PRSM_GPU_CLEARANCES=garbage");
    assert!(
        snapshot(&d.join("r")) == before,
        "the refused run deleted or changed the previous one: {:?}",
        names(&d.join("r"))
    );
}

/// `prsm merge s0 s1 --out OUT` (with `extra`), killed at `fault` when given.
fn merge(d: &Path, out: &str, extra: &[&str], fault: Option<&str>) -> Output {
    let mut c = Command::new(BIN);
    c.args(["merge", "s0", "s1", "--out", out])
        .args(extra)
        .current_dir(d);
    if let Some(f) = fault {
        c.env("PRSM_TEST_FAULT", f);
    }
    c.output().expect("prsm runs")
}

#[test]
fn a_killed_merge_is_finished_by_running_the_same_command_again() {
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    ok(&run_cpu(d, "s0", &["--shard", "0/2"]));
    ok(&run_cpu(d, "s1", &["--shard", "1/2"]));
    ok(&merge(d, "clean", &[], None));
    let clean = csv_files(&d.join("clean"));
    // An older run of another sweep, which only --force may replace.
    let other = SPEC.replace("3000.0]", "3100.0]");
    std::fs::write(d.join("other.toml"), other).unwrap();
    for (out, force, fault) in [
        ("n1", false, "merge-built"),
        ("n2", false, "merge-swap"),
        ("o1", true, "merge-built"),
        ("o2", true, "merge-swap"),
    ] {
        let extra: &[&str] = if force { &["--force"] } else { &[] };
        let old = if force {
            ok(&prsm(
                d,
                &[
                    "run",
                    "other.toml",
                    "--backend",
                    "cpu",
                    "--quiet",
                    "--out",
                    out,
                ],
            ));
            Some(snapshot(&d.join(out)))
        } else {
            None
        };
        let o = merge(d, out, extra, Some(fault));
        assert!(!o.status.success(), "{out}: the fault hook did not fire");
        let dir_out = d.join(out);
        if fault == "merge-built" {
            // Killed before the swap: the old files are all there, untouched.
            if let Some(old) = &old {
                let now: Vec<_> = snapshot(&dir_out)
                    .into_iter()
                    // The killed merge's staging and its lock file (which holds nothing once
                    // its process is gone) are no run files.
                    .filter(|(n, _)| !n.starts_with(".prsm-merge") && n != ".lock")
                    .collect();
                assert!(&now == old, "{out}: the old run changed before the swap");
            }
        } else {
            // Killed during the swap: no manifest claims a mix of old and new files complete.
            assert!(
                !dir_out.join("manifest.json").exists(),
                "{out}: a manifest during the swap"
            );
        }
        ok(&merge(d, out, extra, None));
        assert_same_csv_files(&dir_out, out, &clean);
        let m = text(&read(dir_out.join("manifest.json")));
        assert!(m.contains("\"complete\""), "{out}: {m}");
        assert!(
            names(&dir_out)
                .iter()
                .all(|n| !n.starts_with(".prsm-merge")),
            "{out}: staging left: {:?}",
            names(&dir_out)
        );
    }
}
