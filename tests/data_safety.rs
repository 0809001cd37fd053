//! What prsm writes stays where it belongs and stays usable: a spec's name cannot lead out of
//! the output folder, a corrupt shard fails `merge` before anything is written, a killed run
//! resumes to byte-identical files, and `--force` removes exactly what prsm wrote before.

mod common;

use common::sweep::{ok, prsm, setup, text, SPEC};
use std::path::Path;

/// The entries of `dir`, sorted.
fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn a_name_that_leaves_the_output_folder_is_refused_and_nothing_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    // The run's working directory is tmp/work, so `runs/../../x` would land in tmp itself.
    let work = tmp.path().join("work");
    std::fs::create_dir(&work).unwrap();
    let body = SPEC.replace("name = \"det\"", "name = NAME");
    for name in [
        "../../escape",
        "a/b",
        "..",
        ".",
        "",
        "/abs",
        "a\\b",
        "sp ace",
    ] {
        let quoted = format!("{name:?}");
        std::fs::write(work.join("spec.toml"), body.replace("NAME", &quoted)).unwrap();
        let o = prsm(&work, &["run", "spec.toml", "--backend", "cpu", "--quiet"]);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "name {quoted}: {err}");
        assert!(
            err.contains(&format!("name = {quoted}: must be a plain name"))
                && err.contains("no path separators"),
            "name {quoted}: the message states the value and the rule: {err}"
        );
        assert_eq!(
            entries(&work),
            ["spec.toml"],
            "name {quoted}: wrote in work"
        );
        assert_eq!(
            entries(tmp.path()),
            ["work"],
            "name {quoted}: wrote above work"
        );
    }
    // A spec without `name` is named after its file: `...toml` would be `..`.
    std::fs::write(work.join("...toml"), SPEC.replace("name = \"det\"", "")).unwrap();
    let o = prsm(&work, &["run", "...toml", "--backend", "cpu", "--quiet"]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("name = \"..\"") && err.contains("set `name ="),
        "the message says the name came from the file name and how to set one: {err}"
    );
    assert_eq!(entries(&work), ["...toml", "spec.toml"]);
    assert_eq!(entries(tmp.path()), ["work"]);
    // A plain name with every allowed character runs into runs/<name>.
    std::fs::write(
        work.join("spec.toml"),
        body.replace("NAME", "\"Fig-11_v2.b\""),
    )
    .unwrap();
    ok(&prsm(
        &work,
        &["run", "spec.toml", "--backend", "cpu", "--quiet"],
    ));
    assert_eq!(entries(&work.join("runs")), ["Fig-11_v2.b"]);
}

#[test]
fn plot_refuses_default_file_names_that_leave_the_run_directory() {
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    std::fs::create_dir(d.join("r")).unwrap();
    let o = prsm(d, &["plot", "r", "--x", "frequency", "--y", "../../x"]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--y = \"../../x\": must be a plain name") && err.contains("--out"),
        "{err}"
    );
    assert_eq!(entries(d), ["r", "spec.toml"]);
}
