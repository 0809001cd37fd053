//! The README and `docs/*.md` are tested: every `console` code block runs, and its output is
//! compared with the lines shown under each `$ prsm …` line.
//!
//! After a change of output format (messages, number formatting), refresh the expected outputs in
//! place, then review the diff and keep `...` / `[..]` where numbers legitimately vary:
//!
//! ```sh
//! TRYCMD=overwrite cargo test --release --test docs
//! ```
//!
//! How it works: each Markdown file with a `console` block is copied into a scratch folder
//! (`target/tmp/docs/`, kept after a failure for a look) next to a working directory that holds a
//! copy of `sweeps/` and the files of its `toml file=NAME` blocks; trycmd runs the blocks there,
//! in order, with the `prsm` cargo built for the tests. Failures name the copy, whose line
//! numbers are those of the original. With `TRYCMD=overwrite` the rewritten copies are copied
//! back over the originals.
//!
//! The other tests: every code block is either run or of a language that says it is not
//! (`sh`, `toml`, `text`, `yaml`); the README's command table lists exactly the options of each
//! `prsm <command> --help`; `.ci/run` runs the README's test command; the README's Layout block
//! names exactly the top-level modules of `src/`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// The repository root.
const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The prsm binary cargo built for the tests.
const PRSM: &str = env!("CARGO_BIN_EXE_prsm");

/// Languages of code blocks that are shown, not run: shell lines that install or need a cluster,
/// the full (minute-long) main job, spec files, formulas, Kubernetes manifests.
const NOT_RUN: &[&str] = &["sh", "toml", "text", "yaml"];

/// The language of the code blocks that python/tests/test_docs.py runs (docs/python.md's
/// examples, through the installed Python package): run, but not by this test.
const RUN_BY_PYTEST: &str = "python";

/// Longest one documented command may take. The slowest, `prsm validate` of docs/cluster.md, takes
/// about 7 s on 2 cores with lavapipe; the margin covers a CI machine shared with other builds.
const COMMAND_TIMEOUT: Duration = Duration::from_secs(180);

/// One fenced code block of a Markdown file.
struct Fence {
    /// The info string's first word (`console`, `sh`, …); empty for a bare fence.
    lang: String,
    /// The rest of the info string (`file=study.toml`, `ignore`, …).
    attrs: Vec<String>,
    /// The block's lines, each with its newline.
    body: String,
    /// 1-based line of the opening fence.
    line: usize,
}

impl Fence {
    /// The file a `toml file=NAME` block is written to before the commands run.
    fn file(&self) -> Option<&str> {
        self.attrs.iter().find_map(|a| a.strip_prefix("file="))
    }
}

/// README.md and docs/*.md, relative to the root.
fn doc_files() -> Vec<PathBuf> {
    let mut files = vec![PathBuf::from("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(Path::new(ROOT).join("docs"))
        .expect("docs/ is readable")
        .map(|e| PathBuf::from("docs").join(e.expect("docs/ entry").file_name()))
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    files.extend(docs);
    files
}

fn read(rel: &Path) -> String {
    std::fs::read_to_string(Path::new(ROOT).join(rel))
        .unwrap_or_else(|e| panic!("{}: {e}", rel.display()))
}

/// The fenced blocks of a Markdown text (fences of three or more backticks, as trycmd reads them).
fn fences(text: &str) -> Result<Vec<Fence>, String> {
    let mut out = Vec::new();
    let mut open: Option<(String, Fence)> = None;
    for (i, line) in text.split_inclusive('\n').enumerate() {
        let ticks = line.chars().take_while(|&c| c == '`').count();
        match &mut open {
            Some((pattern, fence)) => {
                if line.starts_with(pattern.as_str()) {
                    out.push(open.take().expect("open fence").1);
                } else {
                    fence.body.push_str(line);
                }
            }
            None if ticks >= 3 => {
                let mut info = line[ticks..].split_whitespace().map(str::to_owned);
                let lang = info.next().unwrap_or_default();
                // trycmd reads `console,ignore` as "skip": keep the flag visible to the check.
                let (lang, flags) = match lang.split_once(',') {
                    Some((l, f)) => (l.to_owned(), vec![f.to_owned()]),
                    None => (lang, Vec::new()),
                };
                let fence = Fence {
                    lang,
                    attrs: flags.into_iter().chain(info).collect(),
                    body: String::new(),
                    line: i + 1,
                };
                open = Some(("`".repeat(ticks), fence));
            }
            None => {}
        }
    }
    match open {
        Some((_, fence)) => Err(format!("the block of line {} is never closed", fence.line)),
        None => Ok(out),
    }
}

#[test]
fn every_code_block_is_run_or_marked_not_run() {
    let mut problems = Vec::new();
    let mut console_blocks = 0;
    for rel in doc_files() {
        let text = read(&rel);
        let blocks = match fences(&text) {
            Ok(b) => b,
            Err(e) => {
                problems.push(format!("{}: {e}", rel.display()));
                continue;
            }
        };
        for b in &blocks {
            let at = format!("{}:{}", rel.display(), b.line);
            if b.lang == "console" {
                console_blocks += 1;
                if !b.attrs.is_empty() {
                    problems.push(format!(
                        "{at}: a console block runs as written; `{}` would change that (use `sh` for a block that is not run)",
                        b.attrs.join(" ")
                    ));
                }
            } else if b.lang == RUN_BY_PYTEST {
                if !read(Path::new("python/tests/test_docs.py"))
                    .contains(&rel.display().to_string())
                {
                    problems.push(format!(
                        "{at}: a `{RUN_BY_PYTEST}` block outside the files python/tests/test_docs.py runs"
                    ));
                }
            } else if !NOT_RUN.contains(&b.lang.as_str()) {
                problems.push(format!(
                    "{at}: block of language `{}`: use `console` (run by this test), `{RUN_BY_PYTEST}` (run by python/tests/test_docs.py) or one of {NOT_RUN:?} (not run)",
                    b.lang
                ));
            } else if b.file().is_some() && b.lang != "toml" {
                problems.push(format!("{at}: file= is for toml blocks"));
            }
        }
        // An indented code block would hide a command from the test.
        for (i, line) in text.lines().enumerate() {
            let t = line.trim_start();
            let indented = line.len() - t.len() >= 4;
            if indented
                && (t.starts_with("$ prsm") || t.starts_with("prsm "))
                && !in_fence(&blocks, i + 1)
            {
                problems.push(format!(
                    "{}:{}: a command in an indented block: put it in a `console` block (run) or an `sh` block (not run)",
                    rel.display(),
                    i + 1
                ));
            }
        }
    }
    assert!(console_blocks > 0, "no console block found");
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// Whether 1-based `line` lies inside one of `blocks`.
fn in_fence(blocks: &[Fence], line: usize) -> bool {
    blocks
        .iter()
        .any(|b| line > b.line && line <= b.line + b.body.lines().count())
}

/// Copies a directory tree (the spec files a doc names).
fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("create the scratch folder");
    for entry in std::fs::read_dir(from).expect("read a folder to copy") {
        let entry = entry.expect("folder entry");
        let target = to.join(entry.file_name());
        if entry.file_type().expect("file type").is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), &target).expect("copy a file");
        }
    }
}

#[test]
fn console_blocks_run_and_match() {
    let scratch = Path::new(env!("CARGO_TARGET_TMPDIR")).join("docs");
    if scratch.exists() {
        std::fs::remove_dir_all(&scratch).expect("clear the scratch folder");
    }
    std::fs::create_dir_all(&scratch).expect("create the scratch folder");

    // (original, copy) of every file that has something to run.
    let mut cases: Vec<(PathBuf, PathBuf)> = Vec::new();
    for rel in doc_files() {
        let text = read(&rel);
        let blocks = fences(&text).expect("well-formed fences (checked by the other test)");
        if !blocks.iter().any(|b| b.lang == "console") {
            continue;
        }
        let copy = scratch.join(rel.to_string_lossy().replace('/', "-"));
        std::fs::write(&copy, &text).expect("copy the doc");
        // trycmd runs the commands of `X.md` in `X.in/`.
        let cwd = copy.with_extension("in");
        copy_dir(&Path::new(ROOT).join("sweeps"), &cwd.join("sweeps"));
        for b in &blocks {
            if let Some(name) = b.file() {
                std::fs::write(cwd.join(name), &b.body).expect("write a file= block");
            }
        }
        cases.push((rel, copy));
    }

    let t = trycmd::TestCases::new();
    t.register_bin("prsm", Path::new(PRSM))
        .timeout(COMMAND_TIMEOUT);
    for (_, copy) in &cases {
        t.case(copy);
    }
    t.run();

    if std::env::var("TRYCMD").is_ok_and(|m| m == "overwrite") {
        for (rel, copy) in &cases {
            let updated = std::fs::read_to_string(copy).expect("read the rewritten copy");
            if updated != read(rel) {
                std::fs::write(Path::new(ROOT).join(rel), updated).expect("write back the doc");
                eprintln!("updated {}", rel.display());
            }
        }
    }
}

/// Long option names (`--out`, …) in a text, `--help` and `--version` left out.
fn long_options<'a>(words: impl Iterator<Item = &'a str>) -> BTreeSet<String> {
    words
        .filter_map(|w| w.trim_start_matches(['[', '(']).strip_prefix("--"))
        .map(|w| {
            w.chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
                .collect::<String>()
        })
        .filter(|w| !w.is_empty() && w != "help" && w != "version")
        .collect()
}

fn help(args: &[&str]) -> String {
    let out = Command::new(PRSM)
        .args(args)
        .output()
        .expect("run prsm --help");
    assert!(out.status.success(), "prsm {args:?} failed");
    String::from_utf8(out.stdout).expect("help is UTF-8")
}

/// The subcommands `prsm --help` lists, `help` left out.
fn subcommands() -> Vec<String> {
    help(&["--help"])
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_owned)
        .collect()
}

/// The long options `prsm CMD --help` documents: the option lines, at 2 spaces (`-h, --help`) or
/// 6 (`--out <OUT>`); possible values and descriptions are indented further.
fn help_options(cmd: &str) -> BTreeSet<String> {
    let text = help(&[cmd, "--help"]);
    long_options(
        text.lines()
            .filter_map(|l| {
                let t = l.trim_start();
                let indent = l.len() - t.len();
                ((indent == 2 || indent == 6) && t.starts_with('-'))
                    .then(|| t.split_whitespace().take(2))
            })
            .flatten(),
    )
}

/// The README's command table: subcommand → the long options of its rows' first cells.
fn table_options() -> BTreeMap<String, BTreeSet<String>> {
    let mut table: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for line in read(Path::new("README.md")).lines() {
        let Some(rest) = line.strip_prefix("| `prsm ") else {
            continue;
        };
        let cell = rest.split('`').next().unwrap_or_default();
        let cmd = cell
            .split_whitespace()
            .next()
            .unwrap_or_default()
            .to_owned();
        table
            .entry(cmd)
            .or_default()
            .extend(long_options(cell.split_whitespace()));
    }
    table
}

#[test]
fn command_table_lists_every_option_of_help() {
    let table = table_options();
    let cmds = subcommands();
    assert!(cmds.len() >= 10, "prsm --help lists only {cmds:?}");
    let mut problems = Vec::new();
    for cmd in &cmds {
        let Some(documented) = table.get(cmd) else {
            problems.push(format!(
                "`prsm {cmd}` has no row in the README's command table"
            ));
            continue;
        };
        let shown = help_options(cmd);
        for o in shown.difference(documented) {
            problems.push(format!(
                "`prsm {cmd} --help` shows --{o}; the README's table does not"
            ));
        }
        for o in documented.difference(&shown) {
            problems.push(format!(
                "the README's table gives `prsm {cmd} --{o}`; --help does not"
            ));
        }
    }
    for cmd in table.keys() {
        if !cmds.contains(cmd) {
            problems.push(format!(
                "the README's table has `prsm {cmd}`; prsm --help does not"
            ));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn ci_runs_the_readme_test_command() {
    let readme = read(Path::new("README.md"));
    let commands: Vec<String> = fences(&readme)
        .expect("well-formed fences")
        .into_iter()
        .filter(|b| b.lang == "sh" && b.body.starts_with("cargo test"))
        .map(|b| b.body.trim().to_owned())
        .collect();
    assert_eq!(
        commands.len(),
        1,
        "the README gives one test command: {commands:?}"
    );
    let ci = read(Path::new(".ci/run"));
    assert!(
        ci.lines().any(|l| l.trim() == commands[0]),
        ".ci/run does not run the README's test command `{}`",
        commands[0]
    );
}

#[test]
fn the_quick_start_opens_with_the_main_job_and_the_tests_on_plain_rust() {
    let readme = read(Path::new("README.md"));
    let start = readme
        .find("## Quick start")
        .expect("the README has a Quick start");
    let line = readme[..start].lines().count() + 1;
    let first = fences(&readme)
        .expect("well-formed fences")
        .into_iter()
        .find(|b| b.line > line)
        .expect("a code block in the Quick start");
    let commands: Vec<&str> = first
        .body
        .lines()
        .map(|l| l.split('#').next().unwrap_or("").trim())
        .filter(|l| !l.is_empty())
        .collect();
    // Nothing to install first: both work with cargo alone (auto falls back to the CPU).
    assert_eq!(
        commands,
        [
            "cargo run --release -- reproduce all",
            "cargo test --release"
        ],
        "README.md:{}: the Quick start opens with the main job and the tests",
        first.line
    );
    assert_eq!(
        first.lang, "sh",
        "not run by the doc test: the full job takes minutes"
    );
}

/// The top-level modules of `src/`: each `NAME.rs` and each folder `NAME/`, as `NAME` (a module
/// with both, `plot.rs` and `plot/`, once). The crate roots lib.rs and main.rs are not modules.
fn src_modules() -> BTreeSet<String> {
    std::fs::read_dir(Path::new(ROOT).join("src"))
        .expect("src/ is readable")
        .map(|e| e.expect("src/ entry"))
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            if e.file_type().expect("file type").is_dir() {
                Some(name)
            } else {
                name.strip_suffix(".rs").map(str::to_owned)
            }
        })
        .filter(|m| m != "lib" && m != "main")
        .collect()
}

/// Every `src/NAME` path the README's Layout block names, as `NAME` (`src/observe.rs` and
/// `src/observe/` both give `observe`).
fn layout_modules() -> BTreeSet<String> {
    let readme = read(Path::new("README.md"));
    let start = readme
        .find("## Layout")
        .expect("README has a Layout section");
    let block = fences(&readme[start..])
        .expect("well-formed fences")
        .into_iter()
        .next()
        .expect("the Layout section has a code block");
    block
        .body
        .split(|c: char| c.is_whitespace() || c == ',' || c == ';' || c == ':')
        .filter_map(|w| w.strip_prefix("src/"))
        .map(|w| {
            w.split('/')
                .next()
                .unwrap_or_default()
                .trim_end_matches(".rs")
                .to_owned()
        })
        .filter(|m| !m.is_empty() && m != "lib" && m != "main")
        .collect()
}

#[test]
fn layout_names_exactly_the_top_level_modules_of_src() {
    let (src, listed) = (src_modules(), layout_modules());
    assert!(src.len() >= 20, "src/ has only {src:?}");
    let unlisted: Vec<&String> = src.difference(&listed).collect();
    let stale: Vec<&String> = listed.difference(&src).collect();
    assert!(
        unlisted.is_empty() && stale.is_empty(),
        "README's Layout block and src/ disagree:\n  in src/, not in the Layout: {unlisted:?}\n  \
         in the Layout, not in src/: {stale:?}"
    );
}

#[test]
fn layout_names_every_doc_and_every_preset() {
    let readme = read(Path::new("README.md"));
    let layout = readme
        .split("## Layout")
        .nth(1)
        .and_then(|s| s.split("\n## ").next())
        .expect("a Layout section");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut missing = Vec::new();
    for (dir, ext) in [("docs", "md"), ("sweeps", "toml")] {
        for e in std::fs::read_dir(root.join(dir)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == ext) {
                let stem = p.file_stem().unwrap().to_string_lossy().into_owned();
                // Named by file (docs) or by stem (presets); fig9–fig12 names a range.
                let named = layout.contains(&format!("{stem}.{ext}"))
                    || layout.contains(&format!("{stem},"))
                    || layout.contains(&format!("{stem})"))
                    || (stem.starts_with("fig") && layout.contains("fig9–fig12"));
                if !named {
                    missing.push(format!("{dir}/{stem}.{ext}"));
                }
            }
        }
    }
    assert!(
        missing.is_empty(),
        "README.md's Layout does not name {missing:?}"
    );
}
