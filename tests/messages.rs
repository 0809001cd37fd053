//! Messages a person acts on (issue 14): each names what is wrong, where, and the allowed values
//! or the nearest one; a validation outside tolerance exits 1 and says which case, metric and
//! README; each cause of an error is printed once.

use crate::common;

use crate::common::sweep::{ok, prsm, run_cpu, setup, text, SPEC};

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

#[test]
fn a_tiny_frequency_is_blamed_on_the_frequency_not_the_step() {
    let (dir, _) = setup("scenario = \"harmonic\"\n[harmonic]\nfrequency = 1e-320\n");
    let (code, err) = fails(dir.path(), &["simulate", "spec.toml"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("harmonic.frequency = 1e-320: a load period lasts inf s")
            && err.contains("raise the frequency"),
        "{err}"
    );
    assert!(!err.contains("solver.dt"), "{err}");
}

#[test]
fn an_integer_key_takes_integers_in_a_scalar_and_in_a_list_alike() {
    for (body, key) in [
        ("[model]\nrollers = 2.0\n", "model.rollers = 2.0"),
        (
            "[harmonic]\nsettle_cycles = 2.0\n",
            "harmonic.settle_cycles = 2.0",
        ),
        (
            "[sweep.axes]\nrollers = [1, 2.0]\n",
            "sweep.axes.rollers = 2.0",
        ),
    ] {
        let (dir, _) = setup(&format!("scenario = \"harmonic\"\n{body}"));
        let (code, err) = fails(dir.path(), &["run", "spec.toml", "--backend", "cpu"]);
        assert_eq!(code, Some(2), "{body}: {err}");
        assert!(
            err.contains(&format!("{key}: must be an integer, found float")),
            "{body}: the same words everywhere: {err}"
        );
    }
    // Integers are taken in both forms.
    let (dir, _) = setup("scenario = \"harmonic\"\n[model]\nrollers = 2\n[harmonic]\nsettle_cycles = 2\nmeasure_cycles = 1\n[sweep.axes]\nthreads = [3, 4]\n");
    ok(&run_cpu(dir.path(), "r", &[]));
}

#[test]
fn merge_writes_one_line_end_whatever_a_shard_was_saved_with() {
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    for k in 0..2 {
        ok(&run_cpu(
            d,
            &format!("s{k}"),
            &["--shard", &format!("{k}/2")],
        ));
    }
    let p = d.join("s1/instances.csv");
    let crlf = text(&std::fs::read(&p).unwrap()).replace('\n', "\r\n");
    std::fs::write(&p, crlf).unwrap();
    // Not what prsm wrote: refused, unless the user says the edit was deliberate.
    let (code, err) = fails(d, &["merge", "s0", "s1", "--out", "m"]);
    assert_eq!(code, Some(1), "{err}");
    ok(&prsm(
        d,
        &["merge", "s0", "s1", "--out", "m", "--unverified"],
    ));
    let merged = std::fs::read(d.join("m/instances.csv")).unwrap();
    assert!(!merged.contains(&b'\r'), "no CR is kept");
    ok(&prsm(d, &["stats", "m"]));
}

/// The status `prsm simulate` prints for the spec `body` on the cpu backend.
fn status_of(body: &str) -> String {
    let (dir, _) = setup(body);
    let o = prsm(dir.path(), &["simulate", "spec.toml", "--backend", "cpu"]);
    ok(&o);
    let out = text(&o.stdout);
    let line = out.lines().find(|l| l.trim_start().starts_with("status"));
    line.unwrap_or_else(|| panic!("no status line: {out}"))
        .split_whitespace()
        .nth(1)
        .unwrap_or_default()
        .to_string()
}

#[test]
fn a_meaningless_result_is_implausible_not_ok() {
    // 20 m meant as 20 µm, let through on purpose: the flanks never touch, the nut swings
    // further than a thread pitch.
    let run = "[harmonic]\nsettle_cycles = 2\nmeasure_cycles = 1\n";
    assert_eq!(
        status_of(&format!(
            "allow_implausible = true\nscenario = \"harmonic\"\n[model]\nclearance = 20\n{run}"
        )),
        "implausible"
    );
    // The same model with its clearance in the unit meant is ok.
    assert_eq!(
        status_of(&format!(
            "scenario = \"harmonic\"\n[model]\nclearance = \"20 um\"\n{run}"
        )),
        "ok"
    );
}

#[test]
fn generated_text_has_no_placeholder_or_misnamed_file() {
    // An unknown key is wrong whatever its value: no `= (given)`.
    let (dir, _) = setup("scenario = \"harmonic\"\n[model]\nclearence = 1e-5\n");
    let (code, err) = fails(dir.path(), &["simulate", "spec.toml"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("model.clearence: unknown key; did you mean `clearance`?"),
        "{err}"
    );
    assert!(!err.contains("(given)"), "{err}");
    // A run directory that is not there is named, not its manifest.
    let (code, err) = fails(dir.path(), &["stats", "nothere"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("nothere: no such run directory"), "{err}");
    assert!(!err.contains("manifest.json"), "{err}");
    // Stopped before any batch: nothing kept, said so (not "after 0 of 18 … all written").
    let (dir, _) = setup(SPEC);
    let o = run_cpu(dir.path(), "r", &["--max-batches", "0"]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(
        err.contains("interrupted before any of the 18 instances finished: nothing kept in r"),
        "{err}"
    );
    // Stopped with every finished instance in id order: one count, the file named.
    // (The first batches hold the cells' error checks: a few are needed before rows finish.)
    let o = run_cpu(
        dir.path(),
        "q",
        &["--max-batches", "4", "--batch-size", "3"],
    );
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(
        err.contains("interrupted after")
            && (err.contains(" of 18 instances, all in q/instances.csv")
                || err.contains("held in pending.csv")),
        "{err}"
    );
}

/// `prsm info --adapters` names the backend `--backend auto` runs on, by the same rule: the
/// lanes' note where the run falls back to the CPU, the GPU engine where it does not.
#[test]
fn info_names_the_backend_auto_runs_on() {
    let (dir, _) = setup(SPEC);
    let run = prsm(
        dir.path(),
        &[
            "run",
            "spec.toml",
            "--backend",
            "auto",
            "--quiet",
            "--out",
            "a",
        ],
    );
    ok(&run);
    let info = prsm(dir.path(), &["info", "--adapters"]);
    ok(&info);
    let out = text(&info.stdout);
    let line = out
        .lines()
        .skip_while(|l| !l.contains("--backend auto takes"))
        .take(2)
        .collect::<Vec<_>>()
        .join("\n");
    let err = text(&run.stderr);
    let fallback = err.lines().find_map(|l| {
        l.strip_prefix("note: ")
            .filter(|n| n.starts_with("using the "))
    });
    match fallback {
        Some(note) => assert!(line.contains(note), "run said `{note}`, info said\n{line}"),
        None => assert!(
            line.contains("GPU RK4"),
            "run took the GPU ({err}), info said\n{line}"
        ),
    }
}
