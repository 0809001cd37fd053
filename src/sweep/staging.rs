//! The last step of `prsm merge` (`super::merge`): moving the complete merged files from the
//! staging directory into `--out`, in an order that a rerun of the same command can finish
//! wherever a kill stopped it.

use super::merge::{io, user};
use super::rundir::is_run_file;
use crate::error::Result;
use crate::output::manifest::Manifest;
use std::fs::File;
use std::path::{Path, PathBuf};

/// Test-only fault hook: aborts the process at `point` when `PRSM_TEST_FAULT` names it, so
/// that tests can kill a merge at a chosen step without timing.
pub(super) fn fault(point: &str) {
    if std::env::var("PRSM_TEST_FAULT").as_deref() == Ok(point) {
        std::process::abort();
    }
}

pub(super) fn sync_dir(dir: &Path) -> Result<()> {
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| io(dir, e))
}

/// The manifest of the files in `ready`: its own while the move is not finished, else the one
/// already moved into `out`.
fn ready_manifest(ready: &Path, out: &Path) -> Option<Manifest> {
    Manifest::read(ready).or_else(|_| Manifest::read(out)).ok()
}

/// True when `ready` holds the merge of `dirs` (the sweep of `first`), the same command again.
pub(super) fn same_merge(ready: &Path, out: &Path, dirs: &[PathBuf], first: &Manifest) -> bool {
    let given: Vec<String> = dirs.iter().map(|d| d.display().to_string()).collect();
    ready_manifest(ready, out)
        .is_some_and(|m| m.fingerprint == first.fingerprint && m.merged_from == given)
}

/// Moves the complete merged files of `ready` into `out`: the old manifest goes first (no
/// manifest claims a mix of old and new files complete), then the old run files the new merge
/// does not replace, then the new files, the manifest last. Every step can be repeated, so a
/// merge killed anywhere in here is finished by running it again.
pub(super) fn finish_swap(out: &Path, ready: &Path) -> Result<Manifest> {
    let m = ready_manifest(ready, out).ok_or_else(|| {
        user(
            "merge",
            format!(
                "{} holds no readable manifest.json: remove it and merge again",
                ready.display()
            ),
            ready.display(),
        )
    })?;
    if ready.join("manifest.json").exists() {
        let old = out.join("manifest.json");
        if old.exists() {
            std::fs::remove_file(&old).map_err(|e| io(&old, e))?;
        }
        for entry in std::fs::read_dir(out).map_err(|e| io(out, e))? {
            let entry = entry.map_err(|e| io(out, e))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            let path = entry.path();
            let kind = entry.file_type().map_err(|e| io(&path, e))?;
            if kind.is_dir() || !is_run_file(&name) || m.outputs.contains(&name) {
                continue;
            }
            std::fs::remove_file(&path).map_err(|e| io(&path, e))?;
        }
        // The manifest's list, and whatever else the staging directory holds: nothing built
        // is dropped with it.
        let mut names: Vec<String> = m.outputs.clone();
        for entry in std::fs::read_dir(ready).map_err(|e| io(ready, e))? {
            let entry = entry.map_err(|e| io(ready, e))?;
            names.push(entry.file_name().to_string_lossy().into_owned());
        }
        names.sort_by_key(|n| (n == "manifest.json", n.clone()));
        names.dedup();
        for (k, name) in names.iter().enumerate() {
            let from = ready.join(name);
            if !from.exists() {
                continue;
            }
            let to = out.join(name);
            std::fs::rename(&from, &to).map_err(|e| io(&to, e))?;
            if k == 0 {
                fault("merge-swap");
            }
        }
        sync_dir(out)?;
    }
    std::fs::remove_dir_all(ready).map_err(|e| io(ready, e))?;
    Ok(m)
}
