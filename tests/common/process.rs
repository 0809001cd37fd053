//! Helpers of the tests that run `prsm` as a child and interrupt it: waiting (bounded) for its
//! first row or a stderr line, sending signals, and the CSV files of a run directory.

use super::sweep::read;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Polls (bounded by `patience`) until `path` holds a header and at least one data row; fails if
/// the run ends first (the spec would be too small to interrupt).
pub fn wait_for_a_row(child: &mut Child, path: &Path, patience: Duration) {
    let t0 = Instant::now();
    loop {
        let lines = std::fs::read(path).map_or(0, |b| b.iter().filter(|&&c| c == b'\n').count());
        if lines >= 2 {
            return;
        }
        if let Some(s) = child.try_wait().unwrap() {
            panic!("the run ended ({s}) before a row was written");
        }
        assert!(t0.elapsed() < patience, "no row in {}", path.display());
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Sends `sig` (`-INT`, `-TERM`, …) to `child` with kill(1).
pub fn signal(child: &Child, sig: &str) {
    let s = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(s.success(), "kill {sig} failed");
}

/// The lines of a child's stderr, read on a thread.
pub fn stderr_lines(child: &mut Child) -> (mpsc::Receiver<String>, std::thread::JoinHandle<()>) {
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines() {
            if tx.send(line.unwrap()).is_err() {
                break;
            }
        }
    });
    (rx, reader)
}

/// Waits (bounded by `bound`) until a line containing `what` arrives; returns what was read.
pub fn wait_for_line(rx: &mpsc::Receiver<String>, what: &str, bound: Duration) -> String {
    let t0 = Instant::now();
    let mut err = String::new();
    while !err.contains(what) {
        let left = bound.saturating_sub(t0.elapsed());
        match rx.recv_timeout(left) {
            Ok(l) => err += &(l + "\n"),
            Err(e) => panic!("no line with {what:?} ({e}); got: {err}"),
        }
    }
    err
}

/// Every CSV file of `dir`, by name.
pub fn csv_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".csv"))
        .map(|n| {
            let b = read(dir.join(&n));
            (n, b)
        })
        .collect();
    v.sort();
    v
}

/// Asserts that `dir` (named `out` in messages) holds exactly the CSV files of `full`, byte for
/// byte: a resumed run against the uninterrupted one.
pub fn assert_same_csv_files(dir: &Path, out: &str, full: &[(String, Vec<u8>)]) {
    let got = csv_files(dir);
    let names = |v: &[(String, Vec<u8>)]| v.iter().map(|f| f.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(&got), names(full), "{out}: the same CSV files");
    for ((name, a), (_, b)) in got.iter().zip(full) {
        assert!(a == b, "{out}/{name} differs from the uninterrupted run's");
    }
}
