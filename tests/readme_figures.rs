//! The README's figures of the committed paper run are the committed data's: every number of the
//! "Reproducing the paper" table (instances, backend, wall time, instance-steps/s per case and
//! the total), of its "In short" summary and of the Quick start's run time is recomputed here
//! from `results/*/report.json`, `results/*/manifest.json` and the CSV files under `results/`, at
//! the README's rounding. A regenerated `results/` with a README left stale fails here.
//!
//! Each check builds the text the README must hold from the data and looks for it in the
//! README with its whitespace collapsed (the README wraps its lines anywhere), so a failure
//! prints the fragment as it should read.
//!
//! Not checkable from `results/`, and so not checked: the machine's CPU model (lscpu) and the
//! timings of earlier binaries (commit 51c31bc's 120.2 s and the 27.3 s before the converged
//! step), measured in an earlier session on another machine and kept nowhere in `results/`.

use prsm::reproduce::{CaseReport, Verdict, CASES};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The repository root.
const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn results() -> PathBuf {
    Path::new(ROOT).join("results")
}

/// The README with every run of whitespace collapsed to one space.
fn readme() -> String {
    let text = std::fs::read_to_string(Path::new(ROOT).join("README.md")).expect("README.md");
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The section of the (collapsed) README that starts at `heading` and ends at the next one.
fn section<'a>(readme: &'a str, heading: &str) -> &'a str {
    let start = readme
        .find(heading)
        .unwrap_or_else(|| panic!("README has no `{heading}`"));
    let rest = &readme[start + heading.len()..];
    &rest[..rest.find(" ## ").unwrap_or(rest.len())]
}

/// Every committed case's report and manifest, in report order.
fn cases() -> Vec<(CaseReport, Value)> {
    CASES
        .iter()
        .map(|c| {
            let dir = results().join(c.name());
            let report = CaseReport::read(&dir).unwrap_or_else(|e| panic!("{}: {e}", c.name()));
            let text = std::fs::read_to_string(dir.join("manifest.json")).expect("manifest.json");
            let manifest: Value = serde_json::from_str(&text).expect("manifest.json parses");
            (report, manifest)
        })
        .collect()
}

fn number(v: &Value, path: &[&str]) -> f64 {
    path.iter()
        .fold(v, |v, k| &v[*k])
        .as_f64()
        .unwrap_or_else(|| panic!("manifest.json has no number at {path:?}"))
}

/// The README's name of a backend and its adapter: `gpu (lavapipe)` for Mesa's Vulkan
/// llvmpipe, the backend alone otherwise.
fn backend_cell(r: &CaseReport) -> String {
    if r.backend == "gpu" && r.adapter.contains("llvmpipe") && r.adapter.contains("Vulkan") {
        "gpu (lavapipe)".into()
    } else {
        r.backend.clone()
    }
}

/// Checks that `text` holds every fragment; lists those it lacks.
fn assert_holds(what: &str, text: &str, fragments: &[String]) {
    let missing: Vec<&String> = fragments.iter().filter(|f| !text.contains(*f)).collect();
    assert!(
        missing.is_empty(),
        "{what} does not state what results/ holds; it should read:\n{}",
        missing
            .iter()
            .map(|f| format!("  {f}"))
            .collect::<Vec<_>>()
            .join("\n")
    );
}

/// fig12's error-free instances: how many, and in how many distinct runs (instances whose
/// metric columns are equal are one run, copied to every draw of its cell).
fn error_free_runs() -> (usize, usize) {
    let path = results().join("fig12").join("instances.csv");
    let mut r = csv::Reader::from_path(&path).expect("fig12/instances.csv");
    let header = r.headers().expect("header").clone();
    let col = |name: &str| header.iter().position(|h| h == name).expect(name);
    let (sd, inst, draw) = (col("error_sd"), col("instance"), col("draw"));
    let mut runs: BTreeMap<Vec<String>, usize> = BTreeMap::new();
    let mut n = 0;
    for row in r.records() {
        let row = row.expect("row");
        if row[sd].parse::<f64>().expect("error_sd") != 0.0 {
            continue;
        }
        n += 1;
        let key: Vec<String> = row
            .iter()
            .enumerate()
            .filter(|(k, _)| *k != inst && *k != draw)
            .map(|(_, v)| v.to_string())
            .collect();
        *runs.entry(key).or_default() += 1;
    }
    (n, runs.len())
}

#[test]
fn the_reproduce_table_is_the_committed_run() {
    let readme = readme();
    let text = section(&readme, "## Reproducing the paper");
    let mut rows = Vec::new();
    let mut total = 0.0;
    for (r, m) in &cases() {
        assert_eq!(
            number(m, &["completed"]) as u64,
            r.instances,
            "{}: report and manifest",
            r.case
        );
        let steps_per_s = number(m, &["timings", "instance_steps_per_s"]);
        let mut cell = format!("{steps_per_s:.1e}");
        if r.case.name() == "fig12" {
            let (n, runs) = error_free_runs();
            cell.push_str(&format!(
                " (its {n} error-free instances are {runs} runs, copied)"
            ));
        }
        rows.push(format!(
            "| {} | {} | {} | {:.1} s | {cell} |",
            r.case,
            r.instances,
            backend_cell(r),
            r.wall_s
        ));
        total += r.wall_s;
    }
    rows.push(format!("| all | | | {total:.1} s | |"));
    assert_holds("README's \"Reproducing the paper\" table", text, &rows);
}

#[test]
fn the_machine_and_the_verdict_of_the_table_are_the_committed_run() {
    let readme = readme();
    let text = section(&readme, "## Reproducing the paper");
    let cases = cases();
    let mut fragments = Vec::new();
    for (r, m) in &cases {
        let threads = number(m, &["threads"]);
        fragments.push(format!("with {threads} cores"));
        fragments.push(picked(r));
        let v = r
            .validation
            .as_ref()
            .unwrap_or_else(|| panic!("{}", r.case));
        assert!(v.pass, "{}: the README says every case passes", r.case);
        assert!(!r.quick, "{}: the README describes the full run", r.case);
    }
    fragments
        .push("Every case passes its validation against the reference (exit code 0)".to_string());
    fragments.dedup();
    assert_holds(
        "README's description of the committed run",
        text,
        &fragments,
    );
}

/// The README's words for the backend `auto` picked in the case `r`: the gpu path with the
/// adapter it names, or a CPU backend with its description.
fn picked(r: &CaseReport) -> String {
    let adapter = &r.adapter;
    if r.backend != "gpu" {
        return format!("auto picked the `{}` backend ({adapter}):", r.backend);
    }
    // "Mesa 22.3.6 lavapipe ("llvmpipe (LLVM 15.0.6, 256 bits)", Vulkan), f32": the words of the
    // adapter string the README quotes.
    let mesa = adapter
        .split("Mesa ")
        .nth(1)
        .and_then(|v| v.split_whitespace().next())
        .unwrap_or_else(|| panic!("{}: no Mesa version in {adapter}", r.case));
    let device = adapter
        .split(" on ")
        .nth(1)
        .and_then(|v| v.split(" (Vulkan").next())
        .unwrap_or_else(|| panic!("{}: no device in {adapter}", r.case));
    let precision = adapter
        .split(['(', ','])
        .nth(1)
        .unwrap_or_else(|| panic!("{}: no precision in {adapter}", r.case));
    format!("auto picked the `gpu` backend on Mesa {mesa} lavapipe (\"{device}\", Vulkan), {precision}:")
}

/// The Quick start's words for where the committed run ran: lavapipe, or the CPU backend.
fn ran_on(r: &CaseReport) -> String {
    if r.backend == "gpu" {
        "with lavapipe".to_string()
    } else {
        format!("with the `{}` backend", r.backend)
    }
}

/// The finding of `report` whose claim starts with `claim`.
fn finding<'a>(report: &'a CaseReport, claim: &str) -> &'a prsm::reproduce::Finding {
    report
        .findings
        .iter()
        .find(|f| f.claim.starts_with(claim))
        .unwrap_or_else(|| panic!("{}: no finding `{claim}`", report.case))
}

/// The first number in `text` (`falls about 60 %` → 60).
fn first_number(text: &str) -> f64 {
    text.split(|c: char| !(c.is_ascii_digit() || c == '.'))
        .find_map(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("no number in `{text}`"))
}

#[test]
fn the_summary_sentence_is_the_committed_run() {
    let readme = readme();
    let text = section(&readme, "## Reproducing the paper");
    let by: BTreeMap<&str, CaseReport> = cases()
        .into_iter()
        .map(|(r, _)| (r.case.name(), r))
        .collect();
    let (adams, fig9, fig10, fig11, fig12) = (
        &by["adams"],
        &by["fig9"],
        &by["fig10"],
        &by["fig11"],
        &by["fig12"],
    );

    // "the rigid check, Figure 9 and the clearance ordering of Figure 11 and the trends of
    // Figure 12 agree"
    for r in [adams, fig9] {
        for f in &r.findings {
            assert_eq!(f.verdict, Verdict::Agrees, "{}: {}", r.case, f.claim);
        }
    }
    assert_eq!(
        finding(fig11, "stiffness against clearance").verdict,
        Verdict::Agrees
    );
    for claim in ["ratio against S_d", "ratio against load"] {
        assert_eq!(finding(fig12, claim).verdict, Verdict::Agrees, "{claim}");
    }

    // "Figure 10's response times fall faster than the seed's"
    for (key, value) in fig10
        .numbers
        .iter()
        .filter(|(k, _)| k.starts_with("response_time_fall@"))
    {
        let (from, to) = key["response_time_fall@".len()..]
            .split_once("->")
            .expect("from->to");
        let f = finding(fig10, &format!("response time, s = {from} → {to}"));
        assert!(
            100.0 * value > first_number(&f.seed),
            "fig10 {key}: ours {value} against the seed's `{}`",
            f.seed
        );
    }

    // "a resonance minimum near 2.9 kHz that hardly moves with clearance (+0.9 %, +1.5 %
    // against the seed's +16.7 %, +35.7 %)"
    // "near": the mean over the clearances (2842 to 2910 Hz in the committed run).
    let hz: Vec<f64> = fig11
        .numbers
        .iter()
        .filter(|(k, _)| k.starts_with("turning_point_hz@"))
        .map(|(_, v)| *v)
        .collect();
    let near_khz = hz.iter().sum::<f64>() / hz.len() as f64 * 1e-3;
    let shift = |from: &str, to: &str| {
        let v = fig11.numbers[&format!("turning_point_shift@{from}->{to}")];
        format!("{:+.1} %", 100.0 * v)
    };
    let seed = |claim: &str| format!("+{} %", first_number(&finding(fig11, claim).seed));
    let kinds = &finding(fig11, "shape of K_d(f)").ours;
    assert!(
        kinds.matches("min at").count() == hz.len() && !kinds.contains("max at"),
        "the turning points are minima: {kinds}"
    );
    let mut fragments = vec![format!(
        "Figure 11's turning point is a resonance minimum near {} kHz that hardly moves with \
         clearance ({}, {} against the seed's {}, {})",
        format!("{near_khz:.1}"),
        shift("0.00003", "0.00002"),
        shift("0.00002", "0.00001"),
        seed("turning-point frequency, b = 0.03 mm"),
        seed("turning-point frequency, b = 0.02 mm"),
    )];

    // "Figure 12's IT7 excess stays at about 22 % at 16 kN (seed: below 5 %)"
    let heavy = fig12
        .findings
        .iter()
        .find(|f| f.claim.starts_with("IT7") && f.claim.ends_with("at heavy load"))
        .expect("fig12: the IT7 heavy-load finding");
    let load = first_number(heavy.ours.rsplit(" at ").next().expect("at LOAD N"));
    fragments.push(format!(
        "Figure 12's IT7 excess stays at about {:.0} % at {} kN (seed: {})",
        100.0 * fig12.numbers["it7_heavy_excess"],
        load * 1e-3,
        heavy.seed
    ));
    assert_holds("README's summary of the committed run", text, &fragments);
}

#[test]
fn the_quick_start_run_time_is_the_committed_run() {
    let readme = readme();
    let text = section(&readme, "## Quick start");
    let cases = cases();
    let total: f64 = cases.iter().map(|(r, _)| r.wall_s).sum();
    let minutes = (total / 60.0).round();
    let threads = number(&cases[0].1, &["threads"]);
    let unit = if minutes == 1.0 { "minute" } else { "minutes" };
    assert_holds(
        "README's Quick start",
        text,
        &[format!(
            "It takes about {minutes} {unit} on {threads} cores {}",
            ran_on(&cases[0].0)
        )],
    );
}
