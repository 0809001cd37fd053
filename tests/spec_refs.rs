//! Section references: every section reference written in the sources, tests and docs names a
//! numbered heading of docs/model.md, the model's specification; and nothing in them points at
//! the out-of-tree contract the specification replaced.
//!
//! Headings read like `## §3 State vector` (any level; a subsection adds `.M` to the number).
//! References are the section sign followed by a number, e.g. `§4` (a subsection adds `.M`),
//! ranges `§4–§6` or `§4–6` (en dash, em dash or hyphen; every section in between must exist
//! too) and lists `§1, §2` (each item with its own sign). A sign not followed by a number is
//! reported as malformed, so a typo cannot slip through as "no reference".
//!
//! Outside this header the file writes the section sign only as the escape `\u{a7}`, so its
//! synthetic test texts do not scan as references themselves.

use std::collections::BTreeSet;
use std::fmt;
use std::path::{Path, PathBuf};

/// The section sign.
const SIGN: char = '\u{a7}';
/// The specification whose headings define the valid sections, relative to the crate root.
const SPEC: &str = "docs/model.md";
/// Trees and files scanned for references, relative to the crate root. `results/` is left out:
/// it is the output of `prsm reproduce`, regenerated, not written by hand.
const SCANNED: &[&str] = &[
    "src",
    "shaders",
    "tests",
    "docs",
    "benches",
    "sweeps",
    "README.md",
    // What `prsm reproduce all --out results` wrote: its text cites the spec too.
    "results",
];
/// Sections the specification must have: the numbering every reference was written against.
const REQUIRED_SECTIONS: std::ops::RangeInclusive<u32> = 1..=12;

/// Text that must not appear in any scanned file: the former contract's file name and the
/// out-of-tree folder that held it (split here so this file does not contain them).
fn forbidden() -> [String; 2] {
    [
        concat!("MODEL", ".md").to_string(),
        concat!("shared", "/").to_string(),
    ]
}

/// A section number: the section and, for a subsection, its number within it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct Section {
    major: u32,
    minor: Option<u32>,
}

impl fmt::Display for Section {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.minor {
            Some(m) => write!(f, "{SIGN}{}.{m}", self.major),
            None => write!(f, "{SIGN}{}", self.major),
        }
    }
}

/// One finding of the reference scanner on a line (1-based).
#[derive(Debug, Clone, PartialEq, Eq)]
enum Found {
    /// A reference to a section.
    Ref(Section),
    /// A section sign that is not a well-formed reference, with the reason.
    Malformed(String),
}

#[derive(Debug, Clone, PartialEq, Eq)]
struct Hit {
    line: usize,
    found: Found,
}

/// Parses the decimal number at the start of `s`: (value, bytes used), or `None`.
fn number(s: &str) -> Option<(u32, usize)> {
    let len = s.bytes().take_while(u8::is_ascii_digit).count();
    if len == 0 {
        return None;
    }
    s[..len].parse().ok().map(|v| (v, len))
}

/// Parses `N` or `N.M` at the start of `s` (a `.` not followed by a digit ends the number, as
/// in "see §1."): (section, bytes used).
fn section_number(s: &str) -> Option<(Section, usize)> {
    let (major, mut used) = number(s)?;
    let mut minor = None;
    if let Some(rest) = s[used..].strip_prefix('.') {
        if let Some((m, len)) = number(rest) {
            minor = Some(m);
            used += 1 + len;
        }
    }
    Some((Section { major, minor }, used))
}

/// Range dashes accepted between two section numbers.
const DASHES: [char; 3] = ['\u{2013}', '\u{2014}', '-'];

/// Every reference in `text`, ranges expanded, with its line number.
fn scan(text: &str) -> Vec<Hit> {
    let mut hits = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let line_no = ln + 1;
        let mut pos = 0;
        while let Some(off) = line[pos..].find(SIGN) {
            let start = pos + off + SIGN.len_utf8();
            pos = start;
            let Some((first, used)) = section_number(&line[start..]) else {
                hits.push(Hit {
                    line: line_no,
                    found: Found::Malformed(format!(
                        "`{SIGN}` not followed by a section number: `{}`",
                        excerpt(line, start - SIGN.len_utf8())
                    )),
                });
                continue;
            };
            pos = start + used;
            // A range: a dash, an optional sign, a second number.
            let mut last = None;
            let rest = &line[pos..];
            if let Some(dash) = DASHES.iter().find(|d| rest.starts_with(**d)) {
                let after = &rest[dash.len_utf8()..];
                let (after, sign_len) = match after.strip_prefix(SIGN) {
                    Some(a) => (a, SIGN.len_utf8()),
                    None => (after, 0),
                };
                if let Some((end, used)) = section_number(after) {
                    last = Some(end);
                    pos += dash.len_utf8() + sign_len + used;
                }
            }
            match last {
                None => hits.push(Hit {
                    line: line_no,
                    found: Found::Ref(first),
                }),
                Some(end) if end < first => hits.push(Hit {
                    line: line_no,
                    found: Found::Malformed(format!("backwards range {first}\u{2013}{end}")),
                }),
                Some(end) if first.minor.is_none() && end.minor.is_none() => {
                    hits.extend((first.major..=end.major).map(|major| Hit {
                        line: line_no,
                        found: Found::Ref(Section { major, minor: None }),
                    }))
                }
                // Subsection ranges name their ends; what lies between is not enumerable.
                Some(end) => hits.extend([first, end].map(|s| Hit {
                    line: line_no,
                    found: Found::Ref(s),
                })),
            }
        }
    }
    hits
}

/// Up to 20 characters of `line` from byte `at`, for messages.
fn excerpt(line: &str, at: usize) -> String {
    line[at..].chars().take(20).collect()
}

/// The numbered headings of a specification text (hashes, the sign, the number, the title),
/// outside fenced code blocks.
/// Errors: malformed or duplicate numbered headings, subsections without their section.
fn headings(text: &str) -> Result<BTreeSet<Section>, Vec<String>> {
    let mut sections = BTreeSet::new();
    let mut problems = Vec::new();
    let mut fenced = false;
    for (ln, line) in text.lines().enumerate() {
        let line = line.trim_end();
        if line.starts_with("```") || line.starts_with("~~~") {
            fenced = !fenced;
            continue;
        }
        if fenced {
            continue;
        }
        let hashes = line.bytes().take_while(|&b| b == b'#').count();
        if hashes == 0 || hashes > 6 {
            continue;
        }
        let title = line[hashes..].trim_start();
        if title.len() == line.len() - hashes {
            continue; // `#word`: not a heading
        }
        let Some(rest) = title.strip_prefix(SIGN) else {
            continue; // an unnumbered heading
        };
        let numbered = section_number(rest)
            .filter(|(_, used)| rest[*used..].is_empty() || rest[*used..].starts_with(' '));
        match numbered {
            None => problems.push(format!(
                "line {}: numbered heading `{line}` must read `{SIGN}N Title` or `{SIGN}N.M Title`",
                ln + 1
            )),
            Some((s, _)) => {
                if !sections.insert(s) {
                    problems.push(format!("line {}: duplicate heading {s}", ln + 1));
                }
            }
        }
    }
    for s in &sections {
        let parent = Section {
            major: s.major,
            minor: None,
        };
        if s.minor.is_some() && !sections.contains(&parent) {
            problems.push(format!("subsection {s} has no section {parent}"));
        }
    }
    if problems.is_empty() {
        Ok(sections)
    } else {
        Err(problems)
    }
}

/// Problems of one file's text against the valid `sections`, each as `name:line: message`.
fn check_text(name: &str, text: &str, sections: &BTreeSet<Section>) -> Vec<String> {
    let mut problems = Vec::new();
    for hit in scan(text) {
        match hit.found {
            Found::Ref(s) if sections.contains(&s) => {}
            Found::Ref(s) => problems.push(format!(
                "{name}:{}: {s} is not a section of {SPEC}",
                hit.line
            )),
            Found::Malformed(why) => problems.push(format!("{name}:{}: {why}", hit.line)),
        }
    }
    for (ln, line) in text.lines().enumerate() {
        for bad in forbidden() {
            if line.contains(&bad) {
                problems.push(format!(
                    "{name}:{}: mentions `{bad}` (cite {SPEC} instead)",
                    ln + 1
                ));
            }
        }
    }
    problems
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every file under `path` (or `path` itself), sorted.
fn files_under(path: &Path, out: &mut Vec<PathBuf>) {
    if path.is_dir() {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(path)
            .unwrap_or_else(|e| panic!("reading {}: {e}", path.display()))
            .map(|e| e.expect("directory entry").path())
            .collect();
        entries.sort();
        for e in entries {
            files_under(&e, out);
        }
    } else if path.is_file() {
        out.push(path.to_path_buf());
    }
}

/// Name of `path` relative to the crate root, with `/` separators.
fn display(path: &Path) -> String {
    let rel = path.strip_prefix(root()).unwrap_or(path);
    rel.components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join("/")
}

fn spec_sections() -> BTreeSet<Section> {
    let text = std::fs::read_to_string(root().join(SPEC)).expect("docs/model.md is readable");
    headings(&text).unwrap_or_else(|p| panic!("{SPEC} headings:\n{}", p.join("\n")))
}

#[test]
fn spec_has_every_numbered_section() {
    let sections = spec_sections();
    let missing: Vec<String> = REQUIRED_SECTIONS
        .filter(|&major| !sections.contains(&Section { major, minor: None }))
        .map(|major| Section { major, minor: None }.to_string())
        .collect();
    assert!(missing.is_empty(), "{SPEC} lacks {}", missing.join(", "));
}

#[test]
fn every_section_reference_exists() {
    let sections = spec_sections();
    let mut files = Vec::new();
    for p in SCANNED {
        let path = root().join(p);
        assert!(path.exists(), "scanned path {p} does not exist");
        files_under(&path, &mut files);
    }
    let mut problems = Vec::new();
    let mut references = 0;
    for f in &files {
        let bytes = std::fs::read(f).unwrap_or_else(|e| panic!("reading {}: {e}", f.display()));
        let text = String::from_utf8_lossy(&bytes);
        references += scan(&text).len();
        problems.extend(check_text(&display(f), &text, &sections));
    }
    // A scanner that finds nothing would pass vacuously.
    assert!(
        references > 0,
        "no section references found in {} files",
        files.len()
    );
    assert!(
        problems.is_empty(),
        "{} problem(s) with section references:\n{}",
        problems.len(),
        problems.join("\n")
    );
}

// ---------------------------------------------------------------------------------------------
// The scanner itself, on synthetic text (so the checks above are known to be able to fail)
// ---------------------------------------------------------------------------------------------

/// Sections 1 … 12 and a subsection 3.1.
fn sample_sections() -> BTreeSet<Section> {
    let mut s: BTreeSet<Section> = (1..=12)
        .map(|major| Section { major, minor: None })
        .collect();
    s.insert(Section {
        major: 3,
        minor: Some(1),
    });
    s
}

fn sec(major: u32) -> Found {
    Found::Ref(Section { major, minor: None })
}

#[test]
fn bogus_section_is_reported_with_file_and_line() {
    let text = "//! fine (docs/model.md \u{a7}4)\n// broken: docs/model.md \u{a7}99 here\n";
    let problems = check_text("src/x.rs", text, &sample_sections());
    assert_eq!(
        problems,
        vec!["src/x.rs:2: \u{a7}99 is not a section of docs/model.md".to_string()]
    );
}

#[test]
fn ranges_lists_and_punctuation() {
    let refs = |t: &str| -> Vec<Found> { scan(t).into_iter().map(|h| h.found).collect() };
    assert_eq!(
        refs("(\u{a7}4\u{2013}\u{a7}6)"),
        vec![sec(4), sec(5), sec(6)]
    );
    assert_eq!(refs("\u{a7}1\u{2013}2"), vec![sec(1), sec(2)]);
    assert_eq!(refs("\u{a7}7-\u{a7}8"), vec![sec(7), sec(8)]);
    assert_eq!(refs("\u{a7}1, \u{a7}2"), vec![sec(1), sec(2)]);
    assert_eq!(refs("see \u{a7}1."), vec![sec(1)]);
    assert_eq!(refs("\u{a7}11)."), vec![sec(11)]);
    assert_eq!(
        refs("\u{a7}3.1 and \u{a7}3.2"),
        vec![
            Found::Ref(Section {
                major: 3,
                minor: Some(1)
            }),
            Found::Ref(Section {
                major: 3,
                minor: Some(2)
            })
        ]
    );
    // A range is checked in full: a gap inside it is reported.
    let mut gap = sample_sections();
    gap.remove(&Section {
        major: 5,
        minor: None,
    });
    let problems = check_text("a.md", "x\n\u{a7}4\u{2013}\u{a7}6\n", &gap);
    assert_eq!(
        problems,
        vec!["a.md:2: \u{a7}5 is not a section of docs/model.md".to_string()]
    );
    // A subsection that does not exist is reported; one that does passes.
    assert_eq!(
        check_text("b.rs", "\u{a7}3.1 \u{a7}3.2", &sample_sections()),
        vec!["b.rs:1: \u{a7}3.2 is not a section of docs/model.md".to_string()]
    );
}

#[test]
fn malformed_signs_are_reported() {
    let problems = check_text(
        "c.rs",
        "\u{a7} 3\nok \u{a7}2\n\u{a7}6\u{2013}\u{a7}4\n",
        &sample_sections(),
    );
    assert_eq!(problems.len(), 2, "{problems:?}");
    assert!(problems[0].starts_with("c.rs:1: "), "{problems:?}");
    assert!(
        problems[1].starts_with("c.rs:3: backwards range"),
        "{problems:?}"
    );
}

#[test]
fn forbidden_names_are_reported() {
    for bad in forbidden() {
        let text = format!("line one\nsee {bad} for details\n");
        let problems = check_text("README.md", &text, &sample_sections());
        assert_eq!(problems.len(), 1, "{bad}: {problems:?}");
        assert!(problems[0].starts_with("README.md:2: "), "{problems:?}");
    }
}

#[test]
fn headings_are_parsed_outside_code_fences() {
    let spec = "# Title\n\
                ## \u{a7}1 Parameters\n\
                ## \u{a7}2 Derived  \n\
                ### \u{a7}2.1 Hertz\n\
                ```toml\n\
                # \u{a7}7 a comment in a fenced block\n\
                ```\n\
                ## Unnumbered\n\
                #\u{a7}9 not a heading\n";
    let got = headings(spec).expect("valid headings");
    let want: BTreeSet<Section> = [
        Section {
            major: 1,
            minor: None,
        },
        Section {
            major: 2,
            minor: None,
        },
        Section {
            major: 2,
            minor: Some(1),
        },
    ]
    .into();
    assert_eq!(got, want);

    let dup = headings("## \u{a7}1 A\n## \u{a7}1 B\n").expect_err("duplicate");
    assert!(dup[0].contains("duplicate heading"), "{dup:?}");
    let orphan = headings("## \u{a7}4.2 Alone\n").expect_err("orphan subsection");
    assert!(orphan[0].contains("has no section"), "{orphan:?}");
    let bad = headings("## \u{a7}x Oops\n").expect_err("malformed");
    assert!(bad[0].starts_with("line 1: numbered heading"), "{bad:?}");
}
