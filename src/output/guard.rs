//! A run directory's raw files are never the output of another command: `prsm stats --out
//! DIR/instances.csv` would replace the results every statistic is computed from.

use crate::error::{PrsmError, Result};
use std::path::{Path, PathBuf};

/// The files of a run directory that only `prsm run` and `prsm merge` write: the results, their
/// manifest and the spec they came from.
pub const RAW_FILES: [&str; 4] = ["instances.csv", "probes.csv", "manifest.json", "spec.toml"];

/// The raw file `path` would replace, if any: the parent is resolved (symlinks, `..`) and is a
/// run directory (it holds a `manifest.json`), and the file name is one of [`RAW_FILES`].
pub fn raw_target(path: &Path) -> Option<PathBuf> {
    let name = path.file_name()?.to_str()?;
    if !RAW_FILES.contains(&name) {
        return None;
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let dir = parent.canonicalize().ok()?;
    dir.join("manifest.json").is_file().then(|| dir.join(name))
}

/// Refuses `path` as the value of output option `option` when it resolves to a run
/// directory's raw file (see [`raw_target`]).
pub fn check_output(option: &str, path: &Path) -> Result<()> {
    match raw_target(path) {
        None => Ok(()),
        Some(raw) => Err(PrsmError::InvalidParameter {
            param: option.to_string(),
            value: path.display().to_string(),
            rule: format!(
                "is {}, a raw file of a run directory ({} are written only by `prsm run` and \
                 `prsm merge`); name a file outside them",
                raw.display(),
                RAW_FILES.join(", ")
            ),
        }),
    }
}
