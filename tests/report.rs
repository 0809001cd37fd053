//! `prsm report`: the page is one self-contained HTML document (no script, no network, every
//! tag closed), holds the sections and inline SVG plots a run calls for, and renders in
//! headless Chromium without console errors, not blank, and without horizontal scrolling at a
//! laptop's width.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::sweep::{ok, prsm, setup, text, SPEC};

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
    assert!(html.contains("dyn_stiffness&gt;=1e7"));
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
