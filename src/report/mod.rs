//! `prsm report`: one self-contained HTML page per run directory (inline SVG, no script, no
//! network), which a person opens, or prints, instead of the CSV files. From the top: a summary
//! (what was run, the verdicts, the requirement yields and the tolerance answer), the yield per
//! cell, the plots (the required metrics and the map first, with requirement lines), the
//! statistics per cell, the numerical error per metric with its verdict, the status counts, the
//! sensitivity table, the run's details and the spec as TOML; every number in the display unit
//! of the tables and the terminal (`crate::format`), every table whole, with its CSV files linked.
//!
//! `prsm stats` and `prsm sensitivity` write new tables into a run directory: they call
//! [`refresh`], so a page that exists never goes stale.

mod answers;
mod html;
mod plots;
mod spec_toml;
mod summary;
mod tables;
pub mod verdict;

use crate::error::Result;
use crate::output::Manifest;
use html::escape;
use std::path::{Path, PathBuf};

/// File name of the page in a run directory.
pub const REPORT_FILE: &str = "report.html";

/// The page of run directory `dir`.
pub fn render(dir: &Path) -> Result<String> {
    let m = Manifest::read(dir)?;
    let answers = answers::of(dir, &m)?;
    let mut body = String::new();
    body += &format!("<h1>{}</h1>\n", escape(&m.name));
    body += &summary::section(dir, &m, answers.as_ref())?;
    if let Some(a) = &answers {
        body += &tables::yield_section(dir, a);
    }
    body += &plots::section(dir, &m, answers.as_ref().map_or(&[], |a| &a.reqs))?;
    body += &tables::statistics_section(dir, &m)?;
    body += &tables::numerical_section(dir, &m)?;
    body += &tables::status_section(&m);
    body += &tables::csv_section(dir, "sensitivity.csv", "Sensitivity")?;
    body += &tables::run_section(dir, &m);
    body += &spec_section(dir, &m);
    Ok(html::page(&format!("prsm report: {}", m.name), &body))
}

/// Writes DIR/report.html whole or not at all; returns its path.
pub fn write(dir: &Path) -> Result<PathBuf> {
    let page = render(dir)?;
    let path = dir.join(REPORT_FILE);
    crate::output::atomic::write(&path, page)?;
    Ok(path)
}

/// Writes DIR/report.html again when it exists (a command that changed the tables it shows
/// calls this); returns its path then, `None` when there was no page.
pub fn refresh(dir: &Path) -> Result<Option<PathBuf>> {
    if dir.join(REPORT_FILE).exists() {
        write(dir).map(Some)
    } else {
        Ok(None)
    }
}

fn spec_section(dir: &Path, m: &Manifest) -> String {
    let text = match std::fs::read_to_string(dir.join("spec.toml")) {
        Ok(t) => format!(
            "<p>spec.toml of the run directory:</p>\n<pre class=\"spec\">{}</pre>\n",
            escape(&t)
        ),
        Err(_) => format!(
            "<p>The spec as prsm read it, every value in SI with its defaults (a spec file that runs the same study; keys the model derives are left out):</p>\n<pre class=\"spec\">{}</pre>\n",
            escape(&spec_toml::render(m))
        ),
    };
    format!("<section id=\"spec\"><h2>Spec as run</h2>\n{text}</section>\n")
}
