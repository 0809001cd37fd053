//! `prsm report`: the page is one self-contained HTML document (no script, no network, every
//! tag closed), holds the sections and inline SVG plots a run calls for, and renders in
//! headless Chromium without console errors, not blank, and without horizontal scrolling at a
//! laptop's width. It opens with a summary (verdicts, yields, the tolerance answer in display
//! units), its tables are whole and print, its spec is TOML that reads back as the spec run,
//! and `prsm stats` refreshes it.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common::sweep::{ok, prsm, setup, text, SPEC};

/// Elements without a closing tag in HTML.
const VOID: [&str; 6] = ["meta", "br", "hr", "img", "input", "link"];

/// A laptop's screen width, CSS px.
const LAPTOP_WIDTH: u32 = 1366;

/// A PNG of a page with text, tables and plots is far larger than a blank one of the same size
/// (a white 1366×900 PNG compresses to a few KiB).
const MIN_SCREENSHOT_BYTES: u64 = 40_000;

/// Runs the shared 18-instance sweep (frequency × error_sd) with `--report`.
fn report_dir() -> (tempfile::TempDir, PathBuf) {
    let spec = format!("{SPEC}\n[requirements]\ndyn_stiffness = \">= 1e7\"\n");
    let (dir, path) = setup(&spec);
    let out = dir.path().join("run");
    ok(&prsm(
        dir.path(),
        &[
            "run",
            path.to_str().unwrap(),
            "--backend",
            "cpu",
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--report",
        ],
    ));
    (dir, out)
}

/// Checks the tags of `html` balance (void elements aside; inline SVG's self-closed ones
/// too) and returns the element names met.
fn balanced(html: &str) -> Vec<String> {
    let mut stack: Vec<String> = vec![];
    let mut seen = vec![];
    let mut rest = html;
    while let Some(i) = rest.find('<') {
        let j = rest[i..].find('>').expect("every tag closes") + i;
        let tag = &rest[i + 1..j];
        rest = &rest[j + 1..];
        if tag.starts_with('!') || tag.starts_with('?') || tag.ends_with('/') {
            continue;
        }
        let name: String = tag
            .trim_start_matches('/')
            .chars()
            .take_while(|c| c.is_alphanumeric())
            .collect::<String>()
            .to_lowercase();
        if VOID.contains(&name.as_str()) {
            continue;
        }
        if tag.starts_with('/') {
            assert_eq!(
                stack.pop().as_deref(),
                Some(name.as_str()),
                "unbalanced </{name}>"
            );
        } else {
            seen.push(name.clone());
            stack.push(name);
        }
    }
    assert!(stack.is_empty(), "unclosed: {stack:?}");
    seen
}

#[test]
fn report_is_one_self_contained_html_page() {
    let (_d, out) = report_dir();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>"));
    let tags = balanced(&html);
    for t in ["html", "head", "title", "body", "table", "svg", "figure"] {
        assert!(tags.iter().any(|x| x == t), "no <{t}>");
    }
    // Nothing fetched: no script, no stylesheet link, no external source or URL.
    for bad in [
        "<script",
        "<link",
        "src=\"http",
        "href=\"http",
        "url(",
        "@import",
    ] {
        assert!(!html.contains(bad), "{bad}");
    }
    for id in [
        "summary",
        "run",
        "status",
        "numerical",
        "yield",
        "statistics",
        "plots",
        "spec",
    ] {
        assert!(
            html.contains(&format!("<section id=\"{id}\">")),
            "section {id}"
        );
    }
    // The run's error check measured every cell (docs/accuracy.md): the page gives the verdict.
    assert!(
        html.contains("measured: the largest numerical_error") && !html.contains("not measured"),
        "numerical-error verdict"
    );
    // Two grid axes: a map and a curve plot per metric.
    let svgs = html.matches("<svg").count();
    assert!(svgs >= 10, "{svgs} plots");
    // Requirements of the spec give the yield table.
    assert!(out.join("yield.csv").exists());
    assert!(
        html.contains("dyn_stiffness ≥ 10 N/µm"),
        "requirement in display units"
    );
}

/// The text of the section `id` (up to its end).
fn section<'a>(html: &'a str, id: &str) -> &'a str {
    let start = html
        .find(&format!("<section id=\"{id}\">"))
        .unwrap_or_else(|| panic!("no section {id}"));
    let len = html[start..].find("</section>").expect("section closes");
    &html[start..start + len]
}

/// `s` with the HTML escapes of the page undone.
fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&#39;", "'")
        .replace("&amp;", "&")
}

#[test]
fn the_page_opens_with_a_summary_of_verdicts_and_yields() {
    let (_d, out) = report_dir();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let first = html.find("<section").unwrap();
    assert_eq!(
        Some(first),
        html.find("<section id=\"summary\">"),
        "summary first"
    );
    let s = section(&html, "summary");
    for verdict in [
        "status: ",
        "numerical error: ",
        "validation: ",
        "steady state: ",
    ] {
        assert!(s.contains(verdict), "{verdict}");
    }
    // What was run, with the axes in display units.
    assert!(s.contains("error_sd (2 values, 0 µm – 1.1 µm)"), "{s}");
    assert!(s.contains("18 of 18 instances"), "{s}");
    // The requirement and its yield.
    assert!(
        s.contains("dyn_stiffness ≥ 10 N/µm") && s.contains("of 18"),
        "{s}"
    );
    // No tolerance asked for yet: the page says how.
    assert!(s.contains("--target"), "{s}");
}

/// `prsm run --report` then `prsm stats --target`: the page is written again and its summary
/// gives the answer the terminal printed, in the same words (`≥ 1.1 µm …`, not `1.1e-6`).
#[test]
fn stats_with_a_target_refreshes_the_page_with_the_answer_in_display_units() {
    let (_d, out) = report_dir();
    let page = || std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(!section(&page(), "summary").contains("allowed error_sd"));
    // 3 draws, all passing: the Wilson lower bound 43.9 % meets a 40 % target at every S_d.
    let o = prsm(
        out.parent().unwrap(),
        &["stats", out.to_str().unwrap(), "--target", "0.4"],
    );
    ok(&o);
    let stdout = text(&o.stdout);
    assert!(
        stdout.contains("report.html"),
        "stats says it wrote the page"
    );
    let answer = stdout
        .lines()
        .find(|l| l.contains("µm") && l.contains("every grid value meets"))
        .unwrap_or_else(|| panic!("no answer in µm:\n{stdout}"));
    // The last `≥`: the requirement column before it reads `dyn_stiffness ≥ 10 N/µm` too.
    let answer = answer[answer.rfind("≥ ").unwrap()..].trim();
    assert!(answer.starts_with("≥ 1.1 µm"), "{answer}");
    let html = page();
    let s = unescape(section(&html, "summary"));
    assert!(s.contains("allowed error_sd"), "{s}");
    assert!(
        s.contains(answer),
        "the page's answer is the terminal's: {answer}"
    );
    assert!(!s.contains("1.1e-6"), "raw SI in the summary");
}

/// Every table is whole on the page and on paper: no scrolling box, a print style, and every
/// row of yield.csv in the yield table, with the CSV linked.
#[test]
fn tables_are_whole_and_print() {
    let (_d, out) = report_dir();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    for bad in [
        "overflow:auto",
        "overflow-x",
        "overflow-y",
        "max-height:32em",
        "class=\"scroll\"",
    ] {
        assert!(!html.contains(bad), "{bad}");
    }
    assert!(html.contains("@media print"));
    let y = section(&html, "yield");
    let csv = std::fs::read_to_string(out.join("yield.csv")).unwrap();
    let rows = csv.lines().count() - 1;
    assert_eq!(
        y.matches("<tr>").count(),
        rows + 1,
        "every row and the header"
    );
    assert!(y.contains("<a href=\"yield.csv\">"));
    assert!(section(&html, "statistics").contains("<a href=\"summary.csv\">"));
}

/// The spec section is a spec file: TOML that the toml crate parses, with the run's scenario
/// section only, requirements as a spec writes them, and that prsm reads back as the very spec
/// the run recorded.
#[test]
fn the_spec_is_toml_that_reads_back_as_the_spec_run() {
    let (d, out) = report_dir();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let s = section(&html, "spec");
    let start = s.find("<pre class=\"spec\">").expect("spec block") + "<pre class=\"spec\">".len();
    let text = unescape(&s[start..start + s[start..].find("</pre>").unwrap()]);
    assert!(
        !text.contains("\"op\"") && !text.contains("AtLeast"),
        "{text}"
    );
    let t: toml::Table = toml::from_str(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert!(
        t.contains_key("harmonic") && !t.contains_key("speed"),
        "{text}"
    );
    assert_eq!(
        t["requirements"]["dyn_stiffness"].as_str(),
        Some(">= 1e7"),
        "{text}"
    );
    assert!(t["sweep"]["axes"].get("frequency").is_some(), "{text}");
    // Read by prsm, it is the spec the manifest recorded, every value.
    let spec = prsm::spec::Spec::parse(&text, "x", d.path()).unwrap();
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(serde_json::to_value(&spec).unwrap(), m["spec"], "{text}");
}

/// Plots of the required metric come first, with the requirement as a line.
#[test]
fn required_metrics_are_plotted_first_with_their_requirement() {
    let (_d, out) = report_dir();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let p = section(&html, "plots");
    let first = p.find("<figcaption>").expect("a plot");
    let caption = &p[first..first + p[first..].find("</figcaption>").unwrap()];
    assert!(caption.contains("dyn_stiffness"), "{caption}");
    assert!(
        p.contains("requirement dyn_stiffness ≥ 10 N/µm"),
        "a requirement line"
    );
    // Axes in display units, one bracket style.
    assert!(p.contains("dyn_stiffness (N/µm)") && p.contains("frequency (Hz)"));
    assert!(!p.contains("[Hz]") && !p.contains("[N/m]"));
}

#[test]
fn report_of_a_run_with_sensitivity_and_numerical_error_columns() {
    let (_d, out) = report_dir();
    std::fs::write(
        out.join("sensitivity.csv"),
        "cell,metric,factor,S1,ST\n0,dyn_stiffness,clearance,0.61,0.7\n",
    )
    .unwrap();
    // A summary.csv carrying the accuracy issue's columns.
    let s = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let mut lines = s.lines();
    let mut t = format!("{},numerical_error,sensitive\n", lines.next().unwrap());
    for (k, l) in lines.enumerate() {
        t += &format!("{l},{},{}\n", 1e-4 * (k + 1) as f64, k == 0);
    }
    std::fs::write(out.join("summary.csv"), t).unwrap();
    let o = prsm(out.parent().unwrap(), &["report", out.to_str().unwrap()]);
    ok(&o);
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    balanced(&html);
    assert!(html.contains("<section id=\"sensitivity\">") && html.contains("0.61"));
    assert!(!html.contains("not measured") && html.contains("largest numerical_error"));
    assert!(html.contains("flagged sensitive"));
}

fn chromium() -> Option<PathBuf> {
    for name in ["chromium", "chromium-browser", "google-chrome"] {
        let found = Command::new("sh")
            .args(["-c", &format!("command -v {name}")])
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| PathBuf::from(text(&o.stdout).trim()));
        if found.is_some() {
            return found;
        }
    }
    None
}

fn headless(browser: &Path, profile: &Path, args: &[&str]) -> (String, String) {
    let o = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--enable-logging=stderr",
            "--v=0",
            &format!("--user-data-dir={}", profile.display()),
            &format!("--window-size={LAPTOP_WIDTH},900"),
        ])
        .args(args)
        .output()
        .expect("chromium starts");
    assert!(o.status.success(), "chromium: {}", text(&o.stderr));
    (text(&o.stdout), text(&o.stderr))
}

#[test]
fn report_renders_in_headless_chromium() {
    let Some(browser) = chromium() else {
        let required = ["PRSM_REQUIRE_BROWSER", "PRSM_REQUIRE_GPU"]
            .iter()
            .any(|v| std::env::var(v).is_ok_and(|s| s == "1"));
        assert!(
            !required,
            "chromium is missing (apt-get install chromium) and a browser is required"
        );
        eprintln!("skipped: no chromium (set PRSM_REQUIRE_BROWSER=1 to fail instead)");
        return;
    };
    let (d, out) = report_dir();
    let page = out.join("report.html");
    let url = format!("file://{}", page.display());
    let profile = d.path().join("profile");
    let (dom, log) = headless(&browser, &profile, &["--dump-dom", &url]);
    let errors: Vec<&str> = log
        .lines()
        .filter(|l| l.contains("CONSOLE") || l.contains("Uncaught"))
        .collect();
    assert!(errors.is_empty(), "console: {errors:?}");
    let html = std::fs::read_to_string(&page).unwrap();
    assert_eq!(
        dom.matches("<svg").count(),
        html.matches("<svg").count(),
        "every SVG in the DOM"
    );
    // Not blank.
    let shot = d.path().join("shot.png");
    headless(
        &browser,
        &profile,
        &[&format!("--screenshot={}", shot.display()), &url],
    );
    let bytes = std::fs::metadata(&shot).unwrap().len();
    assert!(bytes > MIN_SCREENSHOT_BYTES, "screenshot of {bytes} bytes");
    // Readable at a laptop's width: a copy of the page measures itself (the page has no script).
    let probe = d.path().join("probe.html");
    let measure = "<script>document.body.insertAdjacentHTML('beforeend','<p id=\"w\">'+(document.documentElement.scrollWidth<=window.innerWidth)+'</p>')</script></body>";
    std::fs::write(&probe, html.replace("</body>", measure)).unwrap();
    let (dom, _) = headless(
        &browser,
        &profile,
        &["--dump-dom", &format!("file://{}", probe.display())],
    );
    assert!(
        dom.contains("<p id=\"w\">true</p>"),
        "page wider than {LAPTOP_WIDTH} px"
    );
}
