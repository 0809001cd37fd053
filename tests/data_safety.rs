//! What prsm writes stays where it belongs and stays usable: a spec's name cannot lead out of
//! the output folder, a corrupt shard fails `merge` before anything is written, a killed run
//! resumes to byte-identical files, and `--force` removes exactly what prsm wrote before.

use crate::common::sweep::{edit_field, ok, prsm, read, run_cpu, setup, text, unseal, SPEC};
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

/// Runs the two shards of [`SPEC`] into `s0` and `s1` under `d`.
fn two_shards(d: &Path) {
    for k in 0..2 {
        ok(&run_cpu(
            d,
            &format!("s{k}"),
            &["--shard", &format!("{k}/2"), "--batch-size", "4"],
        ));
    }
}

#[test]
fn a_corrupt_shard_fails_merge_naming_its_file_and_line_and_nothing_is_written() {
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    two_shards(d);
    // Cut the last row of shard 1 in the middle and append a line of garbage.
    let path = d.join("s1/instances.csv");
    let good = read(&path);
    let rows = text(&good).lines().count(); // the header and 9 rows
    let fields = text(&good).lines().next().unwrap().split(',').count();
    let last_start = good[..good.len() - 1]
        .iter()
        .rposition(|&b| b == b'\n')
        .unwrap()
        + 1;
    let cut = last_start + (good.len() - last_start) / 2;
    let mut bad = good[..cut].to_vec();
    bad.extend_from_slice(b"\nthis is not a row\n");
    std::fs::write(&path, &bad).unwrap();
    // Into a new directory, and with --force into one that holds an earlier run and a user file.
    std::fs::create_dir(d.join("old")).unwrap();
    std::fs::write(d.join("old/instances.csv"), "earlier").unwrap();
    std::fs::write(d.join("old/notes.txt"), "mine").unwrap();
    for (out, force) in [("new/merged", false), ("old", true)] {
        let mut args = vec!["merge", "s0", "s1", "--out", out];
        if force {
            args.push("--force");
        }
        let o = prsm(d, &args);
        let err = text(&o.stderr);
        // Exit 1: a damaged file prsm wrote is not fixed by changing the command line.
        assert_eq!(o.status.code(), Some(1), "{err}");
        let at = format!("s1/instances.csv: line {rows}: ");
        assert!(
            err.contains(&at) && err.contains(&format!("fields where the header has {fields}")),
            "names the shard's file, the line and what is wrong: {err}"
        );
        assert_eq!(err.matches(&at).count(), 1, "said once: {err}");
        assert!(err.contains("--resume"), "says how to repair it: {err}");
        assert!(!err.contains(out), "does not blame the output: {err}");
    }
    assert!(
        !d.join("new").exists(),
        "a failed merge creates no directory"
    );
    assert_eq!(entries(&d.join("old")), ["instances.csv", "notes.txt"]);
    assert_eq!(read(d.join("old/instances.csv")), b"earlier");
    // A shard cut at a row boundary has fewer rows than its manifest says.
    std::fs::write(&path, &good[..last_start]).unwrap();
    let o = prsm(d, &["merge", "s0", "s1", "--out", "m"]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("s1/instances.csv: holds 8 rows where its manifest.json says 9"),
        "{err}"
    );
    assert!(!d.join("m").exists());
    // Repaired by --resume, the shard merges.
    std::fs::write(&path, &bad).unwrap();
    let o = run_cpu(d, "s1", &["--shard", "1/2", "--resume"]);
    ok(&o);
    assert_eq!(read(&path), good, "--resume repairs the shard");
    ok(&prsm(d, &["merge", "s0", "s1", "--out", "new/merged"]));
    assert!(!d.join("new/merged/.prsm-merge.partial").exists());
}

#[test]
fn force_removes_every_file_prsm_wrote_and_nothing_else() {
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    ok(&run_cpu(d, "r", &[]));
    let fresh = entries(&d.join("r"));
    ok(&prsm(
        d,
        &["plot", "r", "--x", "frequency", "--y", "dyn_stiffness"],
    ));
    ok(&prsm(
        d,
        &["plot", "r", "--x", "t", "--y", "nut_displacement"],
    ));
    ok(&prsm(d, &["stats", "r", "--by", "frequency"]));
    ok(&prsm(d, &["stats", "r", "--by", ""]));
    let mine = [
        "notes.txt",
        "my_plot.svg",
        "summary_by_me.csv",
        "cats_vs_dogs.svg",
    ];
    for f in mine {
        std::fs::write(d.join("r").join(f), "mine").unwrap();
    }
    let stale = [
        "dyn_stiffness_vs_frequency.svg",
        "nut_displacement_vs_t.svg",
        "summary_by_frequency.csv",
        "summary_by_all.csv",
    ];
    for f in stale {
        assert!(d.join("r").join(f).exists(), "{f} was written");
    }
    let mut expected: Vec<String> = fresh
        .iter()
        .cloned()
        .chain(mine.map(String::from))
        .collect();
    expected.sort();
    ok(&run_cpu(d, "r", &["--force"]));
    assert_eq!(entries(&d.join("r")), expected, "run --force");
    // The same for merge --force.
    two_shards(d);
    for f in stale {
        std::fs::write(d.join("r").join(f), "stale").unwrap();
    }
    ok(&prsm(d, &["merge", "s0", "s1", "--out", "r", "--force"]));
    assert_eq!(entries(&d.join("r")), expected, "merge --force");
}

/// `--threads 100000` started that many OS threads before any work (issue 22, item 11): every
/// command taking it refuses a count above the cap, naming the cap, before it starts anything.
#[test]
fn threads_above_the_cap_are_refused_naming_the_cap() {
    let (dir, _) = setup(SPEC);
    let o = run_cpu(dir.path(), "r", &["--threads", "100000"]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--threads = 100000") && err.contains("between 1 and 1024"),
        "the message names the value and the cap: {err}"
    );
    assert!(!dir.path().join("r").exists(), "nothing is written");
    ok(&run_cpu(dir.path(), "r", &["--threads", "2"]));
}

/// A full disk exited 2, the code for bad input, which tells a scheduler that the job itself
/// is wrong (issue 22, item 11). Writing to /dev/full fails with ENOSPC: exit 74 (EX_IOERR),
/// while a path that cannot exist stays a user error (2).
#[test]
fn a_full_disk_exits_74_and_a_bad_path_exits_2() {
    let (dir, _) = setup(SPEC);
    let o = prsm(
        dir.path(),
        &["simulate", "spec.toml", "--probes", "/dev/full"],
    );
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(74), "{err}");
    assert!(
        err.contains("/dev/full"),
        "the message names the file: {err}"
    );
    let o = prsm(
        dir.path(),
        &["simulate", "spec.toml", "--probes", "no/such/dir/p.csv"],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
}

/// Edits field `col` of line `line` (1-based, the header is 1) of `path` to `value`.
#[test]
fn stats_report_plot_and_merge_refuse_damaged_rows_naming_the_line() {
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    ok(&run_cpu(d, "good", &["--batch-size", "4"]));
    let csv = |r: &str| d.join(r).join("instances.csv");
    let first_data = text(&read(csv("good"))).lines().nth(1).unwrap().to_string();
    type Damage = (&'static str, Box<dyn Fn(&Path)>, &'static str);
    let damages: Vec<Damage> = vec![
        (
            "a deleted row",
            Box::new(|p: &Path| {
                let t = text(&read(p));
                let mut l: Vec<&str> = t.lines().collect();
                l.remove(4);
                std::fs::write(p, l.join("\n") + "\n").unwrap();
            }),
            "line 5: instance 3 is missing (instance 4 follows)",
        ),
        (
            "a duplicated row",
            Box::new(move |p: &Path| {
                let t = text(&read(p));
                let mut l: Vec<&str> = t.lines().collect();
                l.insert(2, &first_data);
                std::fs::write(p, l.join("\n") + "\n").unwrap();
            }),
            "line 3: instance 0 comes again or out of order (instance 1 is due)",
        ),
        (
            "a clearance moved to a phantom cell",
            Box::new(|p: &Path| edit_field(p, 2, "frequency", "1.5e3")),
            "line 2: instance 0 has frequency = 1.5e3 where its cell has 1e3",
        ),
        (
            "a row moved to another cell",
            Box::new(|p: &Path| edit_field(p, 2, "frequency", "3e3")),
            "line 2: instance 0 has frequency = 3e3 where its cell has 1e3",
        ),
        (
            "a bogus status",
            Box::new(|p: &Path| edit_field(p, 2, "status", "bogus")),
            "line 2: `status` is `bogus`, not a status prsm writes",
        ),
        (
            "a value that is no number",
            Box::new(|p: &Path| edit_field(p, 3, "x_amp", "abc")),
            "line 3: `x_amp` is `abc`, not a number",
        ),
        (
            "a status changed to another one prsm writes",
            Box::new(|p: &Path| edit_field(p, 2, "status", "failed")),
            "holds 1 failed, 11 ok, 6 step_limited where manifest.json counts 12 ok, 6 step_limited",
        ),
    ];
    for (what, damage, found) in &damages {
        for sealed in [true, false] {
            let r = format!("r{}", sealed as u8);
            let rd = d.join(&r);
            let _ = std::fs::remove_dir_all(&rd);
            std::process::Command::new("cp")
                .args(["-r", "good", &r])
                .current_dir(d)
                .status()
                .unwrap();
            damage(&csv(&r));
            if !sealed {
                unseal(&rd);
            }
            let summary = read(rd.join("summary.csv"));
            for cmd in [
                vec!["stats", &r],
                vec!["report", &r],
                vec!["plot", &r, "--x", "frequency", "--y", "dyn_stiffness"],
            ] {
                let o = prsm(d, &cmd);
                let err = text(&o.stderr);
                assert_eq!(o.status.code(), Some(1), "{what}, {cmd:?}: {err}");
                // Sealed or not, the rows are read for the precise fault.
                let named = format!("{r}/instances.csv: {found}");
                assert!(
                    err.contains(&named),
                    "{what}, {cmd:?}, sealed {sealed}: names the file, the line and the fault: {err}"
                );
                assert!(err.contains("--unverified"), "names the opt-out: {err}");
            }
            assert_eq!(
                read(rd.join("summary.csv")),
                summary,
                "{what}: summary.csv kept"
            );
            assert!(
                !rd.join("report.html").exists(),
                "{what}: no report written"
            );
            assert!(
                !rd.join("dyn_stiffness_vs_frequency.svg").exists(),
                "{what}: no plot"
            );
        }
        // The user who edited on purpose says so, and gets the statistics of the file as it is.
        let o = prsm(d, &["stats", "r1", "--unverified"]);
        ok(&o);
        assert!(text(&o.stderr).contains("not checked against its manifest (--unverified)"));
    }
    // A damaged shard is refused by merge in the same way.
    two_shards(d);
    edit_field(&csv("s1"), 2, "error_sd", "5e-7");
    let o = prsm(d, &["merge", "s0", "s1", "--out", "m"]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("s1/instances.csv: line 2: instance 1 has error_sd = 5e-7"),
        "{err}"
    );
    assert!(!d.join("m").exists());
    ok(&prsm(
        d,
        &["merge", "s0", "s1", "--out", "m", "--unverified"],
    ));
    // The merged directory is sealed: an edit there is found as well.
    edit_field(&d.join("m/instances.csv"), 4, "steps", "1");
    let o = prsm(d, &["stats", "m"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("m/instances.csv: line "),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn resume_runs_again_what_was_changed_after_it_was_committed() {
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    ok(&run_cpu(d, "whole", &["--batch-size", "4"]));
    let o = run_cpu(d, "r", &["--batch-size", "4", "--max-batches", "3"]);
    assert_eq!(o.status.code(), Some(130), "{}", text(&o.stderr));
    // A committed row of the interrupted run changed: its span must run again, not be kept.
    edit_field(&d.join("r/instances.csv"), 3, "x_amp", "1e0");
    let o = run_cpu(d, "r", &["--batch-size", "4", "--resume"]);
    ok(&o);
    let err = text(&o.stderr);
    assert!(
        err.contains("r/instances.csv: holds") && err.contains("runs the rest again"),
        "says what it dropped: {err}"
    );
    assert_eq!(
        read(d.join("r/instances.csv")),
        read(d.join("whole/instances.csv")),
        "the resumed run equals an uninterrupted one"
    );
    ok(&prsm(d, &["stats", "r"]));
}

/// A seeded stream of numbers for the corpus tests below (the library's own mixer: the same
/// cases on every machine, and a failing case is named by its seed).
struct Rng(u64);

impl Rng {
    fn below(&mut self, n: usize) -> usize {
        self.0 = prsm::hash::splitmix(self.0);
        (self.0 % n.max(1) as u64) as usize
    }
}

/// Damages `bytes` in one of the ways a file breaks: a byte changed, a cut, a line deleted,
/// repeated or swapped, bytes inserted, line ends changed.
fn damage(bytes: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut b = bytes.to_vec();
    let lines: Vec<&[u8]> = bytes.split_inclusive(|&c| c == b'\n').collect();
    let join = |l: Vec<&[u8]>| l.concat();
    match rng.below(7) {
        0 => {
            let i = rng.below(b.len());
            b[i] = b"0123456789,.-eNa\n\"x"[rng.below(19)];
        }
        1 => b.truncate(rng.below(b.len())),
        2 => {
            let mut l = lines.clone();
            l.remove(rng.below(l.len()));
            b = join(l);
        }
        3 => {
            let mut l = lines.clone();
            let i = rng.below(l.len());
            l.insert(rng.below(l.len()), lines[i]);
            b = join(l);
        }
        4 => {
            let mut l = lines.clone();
            let (i, j) = (rng.below(l.len()), rng.below(l.len()));
            l.swap(i, j);
            b = join(l);
        }
        5 => {
            let at = rng.below(b.len());
            b.splice(at..at, b",1e9,".iter().copied());
        }
        _ => b = text(&b).replace('\n', "\r\n").into_bytes(),
    }
    b
}

/// Every file under `dir` with its bytes, for a before/after comparison.
fn snapshot(dir: &Path) -> std::collections::BTreeMap<std::path::PathBuf, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(p.clone(), read(&p));
            }
        }
    }
    out
}

#[test]
fn a_corpus_of_damaged_run_directories_never_panics_nor_changes_the_statistics() {
    const CASES: u64 = 48;
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    ok(&run_cpu(d, "good", &["--batch-size", "4"]));
    let good = read(d.join("good/instances.csv"));
    let summary = read(d.join("good/summary.csv"));
    let (mut refused, mut same) = (0, 0);
    for seed in 0..CASES {
        let mut rng = Rng(seed);
        let r = d.join("r");
        let _ = std::fs::remove_dir_all(&r);
        std::fs::create_dir(&r).unwrap();
        for f in ["instances.csv", "manifest.json", "summary.csv"] {
            std::fs::copy(d.join("good").join(f), r.join(f)).unwrap();
        }
        let bad = damage(&good, &mut rng);
        std::fs::write(r.join("instances.csv"), &bad).unwrap();
        let before = snapshot(d);
        let o = prsm(d, &["stats", "r"]);
        let err = text(&o.stderr);
        assert!(!err.contains("panicked"), "seed {seed}: {err}");
        match o.status.code() {
            Some(1) => {
                refused += 1;
                assert!(
                    err.contains("r/instances.csv: "),
                    "seed {seed}: names the file: {err}"
                );
                assert_eq!(
                    snapshot(d),
                    before,
                    "seed {seed}: a refused command wrote nothing"
                );
            }
            Some(0) => {
                // Only a damage that changed nothing may pass, and it must change nothing.
                same += 1;
                assert_eq!(bad, good, "seed {seed}: exit 0 over a changed file: {err}");
                assert_eq!(read(r.join("summary.csv")), summary, "seed {seed}");
            }
            c => panic!("seed {seed}: exit {c:?}: {err}"),
        }
        // Nothing was written outside the directory given.
        let after = snapshot(d);
        for p in after.keys().filter(|p| !p.starts_with(&r)) {
            assert_eq!(
                after.get(p),
                before.get(p),
                "seed {seed}: {} changed",
                p.display()
            );
        }
    }
    assert!(refused > CASES / 2, "{refused} refused, {same} unchanged");
}

#[test]
fn a_corpus_of_damaged_specs_never_panics() {
    const CASES: u64 = 400;
    let mut failures = Vec::new();
    for seed in 0..CASES {
        let mut rng = Rng(seed ^ 0x5eed);
        let text = String::from_utf8_lossy(&damage(SPEC.as_bytes(), &mut rng)).into_owned();
        let parsed = std::panic::catch_unwind(|| {
            prsm::spec::Spec::parse(&text, "fuzz", Path::new("."))
                .and_then(|s| prsm::sweep::Plan::new(&s).map(|p| p.total))
        });
        match parsed {
            Err(_) => failures.push(format!("seed {seed}: panicked on\n{text}")),
            Ok(Err(e)) => assert!(!e.to_string().is_empty(), "seed {seed}: an empty message"),
            Ok(Ok(_)) => {}
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n---\n"));
}
