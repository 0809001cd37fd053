//! A run stopped the hard way (SIGKILL, or a second Ctrl-C that quits at once) leaves files that
//! `--resume` continues from, and the resumed files are byte-identical to an uninterrupted run's.

use crate::common;

use crate::common::process::{
    assert_same_csv_files, csv_files, signal, stderr_lines, wait_for_a_row,
};
use crate::common::sweep::{ok, read, run_cpu, setup, text, BIN};
use prsm::output::csv::{instance_header, scan_and_truncate, Appender};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// 400 harmonic instances of 120 cycles: about 2 s on one thread, 8 batches of 50, so a batch
/// is in flight for a good tenth of a second after the first one is on disk.
const SPEC: &str = r#"
name = "kill"
scenario = "harmonic"
seed = 3
[model]
threads = 4
rollers = 2
[harmonic]
settle_cycles = 100
measure_cycles = 20
[output]
probes = ["nut_displacement"]
probe_samples = 3
[sweep]
mode = "grid"
draws = 40
[sweep.axes]
frequency = [1000.0, 1500.0, 2100.0, 2500.0, 3000.0]
error_sd = [0.0, 1.1e-6]
"#;

/// Batch size of the killed run (and of its resume command).
const BATCH: &str = "50";

/// Batch sizes of the twice-interrupted attempts. The second Ctrl-C must land while a batch is
/// in flight; on a loaded machine the batch may end first (the run then stops after it, the
/// way a single Ctrl-C does), so each further attempt has longer batches.
const SECOND_SIGINT_BATCHES: [&str; 3] = ["100", "200", "200"];

/// The longest any wait of these tests may take before it counts as a failure.
const PATIENCE: Duration = Duration::from_secs(60);

/// Starts `prsm run` on one thread into `out` under `d` with batches of `batch`, stderr piped.
fn spawn_run(d: &Path, out: &str, batch: &str) -> Child {
    Command::new(BIN)
        .args([
            "run",
            "spec.toml",
            "--backend",
            "cpu",
            "--quiet",
            "--threads",
            "1",
        ])
        .args(["--batch-size", batch, "--out", out])
        .current_dir(d)
        .stderr(Stdio::piped())
        .spawn()
        .expect("prsm starts")
}

/// Resumes `out` (batches of `batch`) and checks its CSV files against the uninterrupted run in
/// `full`.
fn resume_equals(d: &Path, out: &str, batch: &str, full: &[(String, Vec<u8>)]) {
    ok(&run_cpu(d, out, &["--resume", "--batch-size", batch]));
    assert_same_csv_files(&d.join(out), out, full);
}

#[test]
fn a_killed_or_twice_interrupted_run_resumes_to_identical_files() {
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    ok(&run_cpu(d, "full", &[]));
    let full = csv_files(&d.join("full"));
    assert!(full.iter().any(|f| f.0 == "probes.csv"));

    // SIGKILL as soon as a row is on disk.
    let mut child = spawn_run(d, "k", BATCH);
    wait_for_a_row(&mut child, &d.join("k/instances.csv"), PATIENCE);
    child.kill().unwrap();
    child.wait().unwrap();
    resume_equals(d, "k", BATCH, &full);

    // Ctrl-C, and a second one once the first was seen: quits at once, saying what it kept.
    let quit_seen = SECOND_SIGINT_BATCHES
        .iter()
        .enumerate()
        .any(|(n, batch)| twice_interrupted(d, &format!("i{n}"), batch, &full));
    assert!(
        quit_seen,
        "no attempt's second Ctrl-C arrived while a batch was in flight"
    );
}

/// One twice-interrupted run into `out`; checks it resumes to `full`. True when the second
/// Ctrl-C took the quit path (checked: exit 130, the kept count and the resume command), false
/// when the batch in flight ended before it arrived and the run stopped after that batch.
fn twice_interrupted(d: &Path, out: &str, batch: &str, full: &[(String, Vec<u8>)]) -> bool {
    let mut child = spawn_run(d, out, batch);
    let (rx, reader) = stderr_lines(&mut child);
    let csv = d.join(out).join("instances.csv");
    wait_for_a_row(&mut child, &csv, PATIENCE);
    signal(&child, "-INT");
    let t0 = Instant::now();
    let mut err = String::new();
    while !err.contains("stopping: keeping the finished batches") {
        let left = PATIENCE.saturating_sub(t0.elapsed());
        err += &rx
            .recv_timeout(left)
            .expect("the first Ctrl-C is acknowledged");
        err += "\n";
    }
    // The process may already have exited after its batch: then there is nobody to signal.
    let _ = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status();
    let status = child.wait().unwrap();
    reader.join().unwrap();
    err.extend(rx.try_iter().map(|l| l + "\n"));
    assert_eq!(status.code(), Some(130), "{err}");
    let Some(quit) = err.lines().find(|l| l.starts_with("quit: ")) else {
        assert!(
            err.contains("interrupted after"),
            "neither the quit line nor the interrupted summary: {err}"
        );
        resume_equals(d, out, batch, full);
        return false;
    };
    let expected = format!(
        " of 400 instances of finished batches in {out}; resume with: prsm run spec.toml --out {out} --resume --backend cpu --batch-size {batch}"
    );
    assert!(quit.contains(&expected), "{quit}");
    let kept: u64 = quit["quit: kept the ".len()..]
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    // A batch of `batch` runs commits the instances that complete the prefix: fewer rows than
    // runs when some of its runs were a cell's error check or a refinement, never more than
    // the batches run so far hold. The test waited for a row, so at least one was kept, and
    // every kept row is on disk.
    let rows = text(&read(&csv)).lines().count() as u64 - 1;
    assert!(
        kept >= 1 && rows >= kept,
        "kept {kept}, {rows} rows on disk"
    );
    resume_equals(d, out, batch, full);
    true
}

/// What a kill can leave of `instances.csv` before its first rows (nothing, a torn header, the
/// header alone) is resumed from zero, and the header is written again exactly once.
#[test]
fn resume_scan_accepts_an_empty_torn_or_header_only_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("instances.csv");
    let header = instance_header(&["frequency"], &["x_amp"]);
    let line = header.join(",") + "\n";
    for (what, content) in [
        ("empty", String::new()),
        ("torn header", line[..7].to_string()),
        ("header only", line.clone()),
    ] {
        std::fs::write(&path, &content).unwrap();
        let scan = scan_and_truncate(&path, &header).unwrap();
        assert_eq!((scan.rows, scan.last_id), (0, None), "{what}");
        // Forgotten, not dropped: a killed process runs no destructor, so the header must be
        // on disk when open returns.
        std::mem::forget(Appender::open(&path, &header).unwrap());
        assert_eq!(
            text(&read(&path)),
            line,
            "{what}: the header, once, on disk"
        );
    }
}

/// `prsm run --resume` into `out` on one thread with batches of [`BATCH`], waiting `wait`
/// seconds for the directory's lock.
fn resume_cmd(d: &Path, out: &str, wait: &str) -> Command {
    let mut c = Command::new(BIN);
    c.args(["run", "spec.toml", "--backend", "cpu", "--quiet"])
        .args([
            "--threads",
            "1",
            "--batch-size",
            BATCH,
            "--out",
            out,
            "--resume",
        ])
        .env("PRSM_LOCK_WAIT", wait)
        .current_dir(d);
    c
}

/// Two `prsm run --resume` at once both exited 0 and appended every instance twice: 400 rows
/// for 200 ids under a manifest saying `complete 200`, and n = 20 per cell in summary.csv
/// (issue 22, item 1). Now the directory's lock lets one writer in: a second resume that may
/// not wait exits 2 naming the holder's pid, one that may wait runs after it (and finds
/// nothing left), and the files are those of an uninterrupted run.
#[test]
fn two_concurrent_resumes_cannot_both_proceed() {
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    ok(&run_cpu(d, "full", &["--batch-size", BATCH]));
    let full = csv_files(&d.join("full"));
    let o = run_cpu(d, "r", &["--batch-size", BATCH, "--max-batches", "1"]);
    assert_eq!(o.status.code(), Some(130), "{}", text(&o.stderr));

    let mut first = resume_cmd(d, "r", "0")
        .stderr(Stdio::piped())
        .spawn()
        .expect("prsm starts");
    let holder = format!("pid {}", first.id());
    let t0 = Instant::now();
    while !std::fs::read_to_string(d.join("r/.lock")).is_ok_and(|s| s.contains(&holder)) {
        assert!(
            t0.elapsed() < PATIENCE,
            "the first resume never took the lock"
        );
        assert!(
            first.try_wait().unwrap().is_none(),
            "the first resume ended early"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let second = resume_cmd(d, "r", "0").output().unwrap();
    let err = text(&second.stderr);
    assert_eq!(second.status.code(), Some(2), "{err}");
    assert!(
        err.contains("r is in use by") && err.contains(&holder) && err.contains("--resume"),
        "the message names the directory and the holder: {err}"
    );
    assert!(
        first.try_wait().unwrap().is_none(),
        "the second resume was refused while the first ran"
    );
    // Longer than any first resume takes even on a loaded machine.
    let patient = resume_cmd(d, "r", "600").output().unwrap();
    ok(&patient);
    assert!(first.wait().unwrap().success());
    assert_same_csv_files(&d.join("r"), "r", &full);
}

/// Rows of the CSV file `path` after its header, as (id, fields).
fn rows_of(path: &Path) -> Vec<(u64, Vec<String>)> {
    text(&read(path))
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<String> = l.split(',').map(str::to_owned).collect();
            (f[0].parse().unwrap(), f)
        })
        .collect()
}

/// A manifest's number at `timings.<key>`.
fn timing(dir: &Path, key: &str) -> u64 {
    let m: serde_json::Value = serde_json::from_slice(&read(dir.join("manifest.json"))).unwrap();
    m["timings"][key].as_u64().unwrap()
}

/// Rows were released to instances.csv only as a complete prefix of ids, so a Ctrl-C lost
/// every finished instance past the first gap: "interrupted after 0 of 576 instances" with
/// hundreds finished (issue 22, item 0). With `error_check = "all"` every instance is refined
/// on its own and ladders end at different rounds, so instances finish out of order. They are
/// now held in pending.csv; the message counts them; `--resume` does not run them again (its
/// reported instance-steps lack exactly theirs, and it makes fewer runs than a resume that
/// lost them) and ends with files byte-identical to an uninterrupted run's.
#[test]
fn instances_finished_out_of_order_survive_an_interrupt_and_are_not_run_again() {
    let spec = SPEC.replace("[harmonic]", "[solver]\nerror_check = \"all\"\n[harmonic]");
    let (dir, _) = setup(&spec);
    let d = dir.path();
    ok(&run_cpu(d, "full", &["--batch-size", BATCH]));
    let full = csv_files(&d.join("full"));
    // Batches are cut deterministically; with probes on, the error-free copies count toward a
    // batch (the probe budget), and the sixth batch is the first to finish instances beyond the
    // prefix (43 of them), which is what this test needs.
    let o = run_cpu(d, "r", &["--batch-size", BATCH, "--max-batches", "6"]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    let r = d.join("r");
    let written: Vec<u64> = rows_of(&r.join("instances.csv"))
        .iter()
        .map(|x| x.0)
        .collect();
    let header = text(&read(r.join("instances.csv")));
    let steps_col = header
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == "steps")
        .unwrap();
    let held: Vec<(u64, Vec<String>)> = rows_of(&r.join("pending.csv"))
        .into_iter()
        .filter(|x| !written.contains(&x.0))
        .collect();
    assert!(!held.is_empty(), "instances finished out of order: {err}");
    let (k, j) = (written.len(), held.len());
    assert!(
        err.contains(&format!(
            "interrupted after {} of 400 instances: {k} in instances.csv, {j} held in pending.csv",
            k + j
        )),
        "the message counts what was kept: {err}"
    );
    // The same directory without its side file: what the run kept before this change.
    let lost = d.join("lost");
    std::fs::create_dir(&lost).unwrap();
    for (name, bytes) in csv_files(&r) {
        if !name.starts_with("pending") {
            std::fs::write(lost.join(&name), bytes).unwrap();
        }
    }
    std::fs::copy(r.join("manifest.json"), lost.join("manifest.json")).unwrap();

    ok(&run_cpu(d, "r", &["--resume", "--batch-size", BATCH]));
    assert_same_csv_files(&r, "r", &full);
    ok(&run_cpu(d, "lost", &["--resume", "--batch-size", BATCH]));
    assert_same_csv_files(&lost, "lost", &full);
    let held_steps: u64 = held
        .iter()
        .map(|x| x.1[steps_col].parse::<u64>().unwrap())
        .sum();
    assert_eq!(
        timing(&r, "instance_steps") + held_steps,
        timing(&lost, "instance_steps"),
        "the resume reported every instance but the held ones as run"
    );
    assert!(
        timing(&r, "runs") + j as u64 <= timing(&lost, "runs"),
        "each held instance saved at least one run: {} against {}",
        timing(&r, "runs"),
        timing(&lost, "runs")
    );
}

/// Runs prsm in `dir` as on a filesystem without `flock` (ENOLCK).
fn without_flock(dir: &Path, args: &[&str]) -> std::process::Output {
    Command::new(BIN)
        .args(args)
        .current_dir(dir)
        .env(prsm::output::lock::NO_FLOCK_ENV, "1")
        .env_remove("PRSM_LOCK_WAIT")
        .output()
        .unwrap()
}

#[test]
fn without_flock_a_lease_with_a_heartbeat_keeps_one_writer_and_is_taken_over_when_stale() {
    use prsm::output::lease::LEASE_FILE;
    // The shared 18-instance sweep: this file's own is long on purpose, for interrupts.
    let (dir, _) = setup(common::sweep::SPEC);
    let d = dir.path();
    let o = without_flock(
        d,
        &[
            "run",
            "spec.toml",
            "--backend",
            "cpu",
            "--quiet",
            "--out",
            "r",
        ],
    );
    ok(&o);
    assert!(
        !d.join("r").join(LEASE_FILE).exists(),
        "a finished writer removes its lease"
    );
    let host = {
        let mut b = [0u8; 256];
        // SAFETY: gethostname writes at most b.len() bytes.
        unsafe { libc::gethostname(b.as_mut_ptr().cast(), b.len()) };
        let end = b.iter().position(|&c| c == 0).unwrap();
        String::from_utf8_lossy(&b[..end]).into_owned()
    };
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs();
    let lease = d.join("r").join(LEASE_FILE);
    // A live holder (this test process, heartbeat now): a writer is refused, naming it.
    let live = format!(
        "host {host}\npid {}\ncommand prsm run elsewhere\nheartbeat_unix {now}\n",
        std::process::id()
    );
    std::fs::write(&lease, &live).unwrap();
    let o = without_flock(d, &["stats", "r"]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!(
            "pid {} on {host} (prsm run elsewhere",
            std::process::id()
        )),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(&lease).unwrap(),
        live,
        "the holder's lease is kept"
    );
    // A holder that died (its pid is gone) or stopped its heartbeat: taken over, with a notice.
    let dead = {
        let mut c = Command::new("true").spawn().unwrap();
        let pid = c.id();
        c.wait().unwrap();
        pid
    };
    for (pid, beat, why) in [
        (dead, now, "that process no longer exists"),
        (1, now - 3600, "its last heartbeat was"),
    ] {
        std::fs::write(
            &lease,
            format!("host {host}\npid {pid}\ncommand prsm run gone\nheartbeat_unix {beat}\n"),
        )
        .unwrap();
        let o = without_flock(d, &["stats", "r"]);
        ok(&o);
        let err = text(&o.stderr);
        assert!(
            err.contains("took over the lock of r from") && err.contains(why),
            "{why}: {err}"
        );
        assert!(!lease.exists(), "removed when the command ends");
    }
}
