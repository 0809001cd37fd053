//! Messages a person acts on (issue 14): each names what is wrong, where, and the allowed values
//! or the nearest one; a validation outside tolerance exits 1 and says which case, metric and
//! README; each cause of an error is printed once.

mod common;

use common::sweep::{ok, prsm, run_cpu, setup, text, SPEC};

/// Runs `prsm` in `dir`; returns (exit code, stderr).
fn fails(dir: &std::path::Path, args: &[&str]) -> (Option<i32>, String) {
    let o = prsm(dir, args);
    (o.status.code(), text(&o.stderr))
}

#[test]
fn a_missing_file_is_named_once() {
    let (dir, _) = setup(SPEC);
    let (code, err) = fails(dir.path(), &["run", "nothere.toml"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("nothere.toml"), "{err}");
    assert_eq!(
        err.matches("No such file or directory").count(),
        1,
        "the cause once: {err}"
    );
}

#[test]
fn scenario_typo_suggests_the_scenario() {
    let (dir, _) = setup("scenario = \"harmonc\"\n");
    let (code, err) = fails(dir.path(), &["simulate", "spec.toml"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("harmonc"), "{err}");
    assert!(err.contains("did you mean `harmonic`?"), "{err}");
}

#[test]
fn stats_by_plot_columns_and_merge_name_what_to_fix() {
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    ok(&run_cpu(d, "a", &[]));

    let (code, err) = fails(d, &["stats", "a", "--by", "freq"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--by = freq"), "names the option: {err}");
    assert!(err.contains("did you mean `frequency`?"), "{err}");
    assert!(
        err.contains("one of: error_sd, frequency"),
        "lists the axes: {err}"
    );

    let (code, err) = fails(d, &["stats", "a", "--metric", "dyn_stifness"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("did you mean `dyn_stiffness`?"), "{err}");

    for (opt, args) in [
        ("--x", vec!["--x", "freq", "--y", "dyn_stiffness"]),
        ("--y", vec!["--x", "frequency", "--y", "dyn_stifness"]),
        (
            "--group",
            vec!["--x", "frequency", "--y", "dyn_stiffness", "--group", "err"],
        ),
        (
            "--band",
            vec![
                "--x",
                "frequency",
                "--y",
                "dyn_stiffness",
                "--band",
                "p05,p96",
            ],
        ),
    ] {
        let mut all = vec!["plot", "a"];
        all.extend(args);
        let (code, err) = fails(d, &all);
        assert_eq!(code, Some(2), "{opt}: {err}");
        assert!(
            err.contains(&format!("error: {opt} = ")),
            "names {opt}: {err}"
        );
        assert!(err.contains("did you mean `"), "suggests for {opt}: {err}");
        assert!(
            err.contains("one of: "),
            "lists the columns for {opt}: {err}"
        );
    }

    ok(&run_cpu(d, "s0", &["--shard", "0/2"]));
    let (code, err) = fails(d, &["merge", "s0", "--out", "m"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("the directory of shard 1/2 is missing"),
        "says which shard in plain words: {err}"
    );
    assert!(err.contains("--shard 1/2"), "says how to make it: {err}");
    assert!(!d.join("m").exists());
}

/// A tolerance of 0 cannot be met by RK4 against the RKF45 reference: the run must say so.
#[test]
fn validation_outside_tolerance_exits_1_and_names_case_metric_and_readme() {
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    let o = prsm(
        d,
        &[
            "reproduce",
            "adams",
            "--quick",
            "--backend",
            "cpu",
            "--out",
            "r",
            "--quiet",
            "--tolerance",
            "0",
        ],
    );
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(d.join("r/README.md").exists(), "everything written first");
    assert!(err.contains("adams"), "names the case: {err}");
    assert!(err.contains("> tolerance 0 %"), "size and tolerance: {err}");
    assert!(
        err.contains(&d.join("r").join("README.md").display().to_string())
            || err.contains("r/README.md"),
        "names the README: {err}"
    );

    let o = prsm(
        d,
        &[
            "validate",
            "spec.toml",
            "--backend",
            "cpu",
            "--sample",
            "2",
            "--tolerance",
            "0",
        ],
    );
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("largest relative difference"), "{err}");
    assert!(err.contains("> tolerance 0 %"), "{err}");
}

/// No library's complaint about a missing desktop session reaches the user (Mesa's Vulkan
/// device-select layer reaching libwayland without XDG_RUNTIME_DIR printed `error: …` twice).
#[test]
fn gpu_commands_print_no_window_system_noise() {
    let (dir, _) = setup(SPEC);
    for args in [
        vec!["info", "--adapters"],
        vec![
            "run",
            "spec.toml",
            "--backend",
            "auto",
            "--quiet",
            "--out",
            "g",
        ],
    ] {
        let o = std::process::Command::new(common::sweep::BIN)
            .args(&args)
            .current_dir(dir.path())
            .env_remove("XDG_RUNTIME_DIR")
            .env_remove("WAYLAND_DISPLAY")
            .env_remove("NODEVICE_SELECT")
            .output()
            .expect("prsm runs");
        let err = text(&o.stderr);
        assert!(o.status.success(), "{args:?}: {err}");
        assert!(!err.contains("XDG_RUNTIME_DIR"), "{args:?}: {err}");
    }
}

#[test]
fn resume_with_force_says_they_exclude_each_other_and_what_each_does() {
    let (dir, _) = setup(SPEC);
    let (code, err) = fails(
        dir.path(),
        &["run", "spec.toml", "--out", "o", "--resume", "--force"],
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--resume and --force") && err.contains("exclude each other"),
        "{err}"
    );
    assert!(
        err.contains("--resume continues") && err.contains("--force replaces"),
        "{err}"
    );
    assert!(!dir.path().join("o").exists(), "nothing written");
}

/// A plot of a metric against one axis of a two-axis sweep averages the other axis into every
/// point: `prsm plot` says which axis and which values, and says nothing once it is grouped.
#[test]
fn plot_names_an_axis_it_pools() {
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    ok(&run_cpu(d, "a", &[]));
    let o = prsm(
        d,
        &[
            "plot",
            "a",
            "--x",
            "frequency",
            "--y",
            "dyn_stiffness",
            "--out",
            "p.svg",
        ],
    );
    ok(&o);
    let err = text(&o.stderr);
    assert!(
        err.contains("note: each point pools error_sd = ") && err.contains("--group error_sd"),
        "{err}"
    );
    assert!(
        err.contains("µm"),
        "the pooled values with their unit: {err}"
    );
    let o = prsm(
        d,
        &[
            "plot",
            "a",
            "--x",
            "frequency",
            "--y",
            "dyn_stiffness",
            "--group",
            "error_sd",
            "--out",
            "q.svg",
        ],
    );
    ok(&o);
    assert!(!text(&o.stderr).contains("pools"), "{}", text(&o.stderr));
}

/// `prsm info --model | head -1`: a reader that goes away must not make prsm panic ("failed
/// printing to stdout"); it ends quietly, as a command-line tool should.
#[test]
fn a_closed_stdout_pipe_ends_prsm_without_a_panic() {
    use std::process::{Command, Stdio};
    let mut child = Command::new(common::sweep::BIN)
        .args(["info", "--model", "--modes"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("prsm starts");
    // Close the read end before prsm prints (it computes the modes first).
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("prsm ends");
    let err = text(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(!err.contains("Broken pipe"), "{err}");
}
