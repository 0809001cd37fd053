//! Layers point one way: no cycle between the top-level modules of `src/`.
//!
//! A top-level module is the first path segment below `src/` (`src/foo.rs` and `src/foo/` are
//! the same module `foo`); files inside one module use each other freely. The binary
//! (`main.rs`, `cli/`) sits above everything and is not scanned. A module may use only those
//! below it; bottom first (modules named together do not use each other):
//!
//! 1. `error`, `hash`, `progress`, `stats`, `unit`; then `input` and `suggest`; then `model`;
//! 2. `scenario`; then `metric` (the registry); then `format`, `modes`, `solver`; then `observe`; then `simulate`; then `batch`
//!    (the [`Engine`] trait and the CPU engines);
//! 3. `accuracy` (the small types of the error check: `ErrorCheck`, `compare`, `refine`),
//!    `peak`, `simd`; then `gpu` and `output`; then `analysis`, `backend`, `plot`,
//!    `sensitivity`; then `report` and `spec`;
//! 4. `sweep`; then `reproduce` (the paper's cases); then `convergence` (the study that samples
//!    those cases).
//!
//! `error` and `peak` hold the GPU's errors boxed, so `gpu` converts its own errors into theirs;
//! the hashes that results depend on live in `hash`, below every user of them; `ScenarioKind`
//! lives in `scenario` and the metric names in the registry `metric`, below `output`, `spec` and
//! `accuracy`, which all name them.
//!
//! An edge is any path that reaches another top-level module: `crate::m::…` and `super::…`
//! resolved to the module it names, in `use` items (grouped `use crate::{a, b::c}` forms
//! included) and in code alike. Comments, string literals and `#[cfg(test)]` items are removed
//! first: a test may reach across layers. On failure the test prints each cycle as
//! `a -> b -> … -> a` with one `file:line` per edge, the place to cut it.
//!
//! [`Engine`]: prsm::batch::Engine

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::fmt::Write as _;
use std::path::Path;

/// One reference from a file of module `from` into module `to`.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Edge {
    from: String,
    to: String,
    /// The file, relative to `src/`.
    file: String,
    line: usize,
    /// The path below the crate root, `to::…` (a glob or `self` element ends it).
    path: String,
}

/// A token of the stripped source: an identifier (keywords included) or one punctuation
/// character, with `::` as one token.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Tok {
    Ident(String),
    PathSep,
    Punct(char),
}

/// `src` with comments, string and character literals blanked out (newlines kept, so lines
/// still count).
fn strip(src: &str) -> String {
    let c: Vec<char> = src.chars().collect();
    let mut out = String::with_capacity(src.len());
    let blank = |out: &mut String, s: &[char]| {
        out.extend(s.iter().map(|&ch| if ch == '\n' { '\n' } else { ' ' }));
    };
    let ident = |ch: char| ch.is_alphanumeric() || ch == '_';
    let mut i = 0;
    while i < c.len() {
        let starts_token = i == 0 || !ident(c[i - 1]);
        if c[i] == '/' && c.get(i + 1) == Some(&'/') {
            let end = (i..c.len()).find(|&j| c[j] == '\n').unwrap_or(c.len());
            blank(&mut out, &c[i..end]);
            i = end;
        } else if c[i] == '/' && c.get(i + 1) == Some(&'*') {
            let (mut j, mut depth) = (i + 2, 1);
            while j < c.len() && depth > 0 {
                if c[j] == '/' && c.get(j + 1) == Some(&'*') {
                    depth += 1;
                    j += 2;
                } else if c[j] == '*' && c.get(j + 1) == Some(&'/') {
                    depth -= 1;
                    j += 2;
                } else {
                    j += 1;
                }
            }
            blank(&mut out, &c[i..j]);
            i = j;
        } else if starts_token && raw_string_start(&c, i).is_some() {
            let (open, hashes) = raw_string_start(&c, i).unwrap();
            let mut j = open + 1;
            while j < c.len() && !(c[j] == '"' && (1..=hashes).all(|h| c.get(j + h) == Some(&'#')))
            {
                j += 1;
            }
            let end = (j + 1 + hashes).min(c.len());
            blank(&mut out, &c[i..end]);
            i = end;
        } else if c[i] == '"' {
            let mut j = i + 1;
            while j < c.len() && c[j] != '"' {
                j += if c[j] == '\\' { 2 } else { 1 };
            }
            let end = (j + 1).min(c.len());
            blank(&mut out, &c[i..end]);
            i = end;
        } else if c[i] == '\'' && (c.get(i + 1) == Some(&'\\') || c.get(i + 2) == Some(&'\'')) {
            // A character literal ('x', '\n', '\u{..}'); a lifetime ('a, '_) has no closing quote.
            let mut j = i + 1;
            while j < c.len() && c[j] != '\'' {
                j += if c[j] == '\\' { 2 } else { 1 };
            }
            let end = (j + 1).min(c.len());
            blank(&mut out, &c[i..end]);
            i = end;
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

/// Where a raw (byte) string starting at `i` opens: the index of its `"` and its `#` count.
fn raw_string_start(c: &[char], i: usize) -> Option<(usize, usize)> {
    let mut j = i;
    if c.get(j) == Some(&'b') {
        j += 1;
    }
    if c.get(j) != Some(&'r') {
        return None;
    }
    j += 1;
    let hashes = (j..c.len()).take_while(|&k| c[k] == '#').count();
    (c.get(j + hashes) == Some(&'"')).then_some((j + hashes, hashes))
}

/// The tokens of stripped source, each with its line.
fn tokens(stripped: &str) -> Vec<(Tok, usize)> {
    let c: Vec<char> = stripped.chars().collect();
    let mut out = Vec::new();
    let (mut i, mut line) = (0, 1);
    while i < c.len() {
        let ch = c[i];
        if ch == '\n' {
            line += 1;
            i += 1;
        } else if ch.is_whitespace() {
            i += 1;
        } else if ch.is_alphanumeric() || ch == '_' {
            let j = (i..c.len())
                .find(|&j| !(c[j].is_alphanumeric() || c[j] == '_'))
                .unwrap_or(c.len());
            out.push((Tok::Ident(c[i..j].iter().collect()), line));
            i = j;
        } else if ch == ':' && c.get(i + 1) == Some(&':') {
            out.push((Tok::PathSep, line));
            i += 2;
        } else {
            out.push((Tok::Punct(ch), line));
            i += 1;
        }
    }
    out
}

fn is_ident(t: Option<&(Tok, usize)>, name: &str) -> bool {
    matches!(t, Some((Tok::Ident(s), _)) if s == name)
}

fn is_punct(t: Option<&(Tok, usize)>, ch: char) -> bool {
    matches!(t, Some((Tok::Punct(p), _)) if *p == ch)
}

/// `toks` without the items marked `#[cfg(test)]`, and the names of the file modules so
/// marked (`#[cfg(test)] mod name;`), whose files are then not scanned.
fn without_test_items(toks: &[(Tok, usize)]) -> (Vec<(Tok, usize)>, Vec<String>) {
    let cfg_test = |i: usize| {
        is_punct(toks.get(i), '#')
            && is_punct(toks.get(i + 1), '[')
            && is_ident(toks.get(i + 2), "cfg")
            && is_punct(toks.get(i + 3), '(')
            && is_ident(toks.get(i + 4), "test")
            && is_punct(toks.get(i + 5), ')')
            && is_punct(toks.get(i + 6), ']')
    };
    let (mut out, mut test_files) = (Vec::new(), Vec::new());
    let mut i = 0;
    while i < toks.len() {
        if !cfg_test(i) {
            out.push(toks[i].clone());
            i += 1;
            continue;
        }
        // Skip the item: to its `;` at depth 0, or to the `}` that closes its body.
        let start = i + 7;
        let mut j = start;
        let mut depth = 0i32;
        while j < toks.len() {
            match &toks[j].0 {
                Tok::Punct('(' | '[' | '{') => depth += 1,
                Tok::Punct(')' | ']') => depth -= 1,
                Tok::Punct('}') => {
                    depth -= 1;
                    if depth == 0 {
                        break;
                    }
                }
                Tok::Punct(';') if depth == 0 => {
                    // A file module: `mod name;` after any further attributes and `pub`.
                    let words: Vec<&str> = toks[start..j]
                        .iter()
                        .filter_map(|(t, _)| match t {
                            Tok::Ident(s) => Some(s.as_str()),
                            _ => None,
                        })
                        .collect();
                    if let [.., "mod", name] = words.as_slice() {
                        test_files.push(name.to_string());
                    }
                    break;
                }
                _ => {}
            }
            j += 1;
        }
        i = j + 1;
    }
    (out, test_files)
}

/// The module path of a file below `src/`: `a/b/mod.rs` and `a/b.rs` are both `[a, b]`.
fn module_path(rel: &str) -> Vec<String> {
    let rel = rel.strip_suffix(".rs").unwrap_or(rel);
    let mut parts: Vec<String> = rel.split('/').map(str::to_string).collect();
    if parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    parts
}

/// The paths of a use tree (or a plain path) starting at `toks[i]`, each with the line of its
/// first segment; returns them and the index after the tree.
fn use_tree(toks: &[(Tok, usize)], mut i: usize) -> (Vec<(Vec<String>, usize)>, usize) {
    let mut segs: Vec<String> = Vec::new();
    let mut line = toks.get(i).map_or(0, |t| t.1);
    loop {
        match toks.get(i) {
            Some((Tok::Ident(s), l)) if s != "self" => {
                if segs.is_empty() {
                    line = *l;
                }
                segs.push(s.clone());
                i += 1;
            }
            Some((Tok::Punct('{'), _)) => {
                let mut out = Vec::new();
                i += 1;
                while i < toks.len() && !is_punct(toks.get(i), '}') {
                    if is_punct(toks.get(i), ',') {
                        i += 1;
                        continue;
                    }
                    if is_ident(toks.get(i), "self") {
                        // `m::{self}` names `m` itself.
                        if !segs.is_empty() {
                            out.push((segs.clone(), line));
                        }
                        i += 1;
                    } else {
                        let (inner, next) = use_tree(toks, i);
                        for (p, l) in inner {
                            let mut full = segs.clone();
                            full.extend(p);
                            out.push((full, if segs.is_empty() { l } else { line }));
                        }
                        // A stray token (`*`) must not stall the loop.
                        i = next.max(i + 1);
                    }
                    // An alias renames what was reached; it reaches nothing more.
                    if is_ident(toks.get(i), "as") {
                        i += 2;
                    }
                }
                return (out, i + 1);
            }
            _ => break,
        }
        if matches!(toks.get(i), Some((Tok::PathSep, _))) {
            i += 1;
        } else {
            break;
        }
    }
    let out = if segs.is_empty() {
        vec![]
    } else {
        vec![(segs, line)]
    };
    (out, i)
}

/// Every reference of file `rel` (relative to `src/`) into another top-level module: one of
/// `modules`, or the module of a name `lib.rs` re-exports (`root`: name → module).
fn file_edges(
    rel: &str,
    toks: &[(Tok, usize)],
    modules: &BTreeSet<String>,
    root: &BTreeMap<String, String>,
) -> Vec<Edge> {
    let file_path = module_path(rel);
    let from = file_path[0].clone();
    // Inline modules (`mod name { … }`) shift what `super` reaches: (name, depth inside it).
    let mut inline: Vec<(String, usize)> = Vec::new();
    let mut depth = 0usize;
    let mut edges = Vec::new();
    let mut i = 0;
    while i < toks.len() {
        match &toks[i].0 {
            Tok::Punct('{') => depth += 1,
            Tok::Punct('}') => {
                if inline.last().is_some_and(|(_, d)| *d == depth) {
                    inline.pop();
                }
                depth = depth.saturating_sub(1);
            }
            Tok::Ident(kw) if kw == "mod" => {
                if let (Some((Tok::Ident(name), _)), true) =
                    (toks.get(i + 1), is_punct(toks.get(i + 2), '{'))
                {
                    inline.push((name.clone(), depth + 1));
                }
            }
            Tok::Ident(head) if head == "crate" || head == "super" => {
                let starts_path = i == 0 || toks[i - 1].0 != Tok::PathSep;
                let followed = matches!(toks.get(i + 1), Some((Tok::PathSep, _)));
                if starts_path && followed {
                    let mut here = file_path.clone();
                    here.extend(inline.iter().map(|(n, _)| n.clone()));
                    let mut j = i;
                    let mut ups = 0;
                    while is_ident(toks.get(j), "super")
                        && toks.get(j + 1).map(|t| &t.0) == Some(&Tok::PathSep)
                    {
                        ups += 1;
                        j += 2;
                    }
                    if ups == 0 {
                        j += 2; // `crate ::`
                    }
                    // Only a path that climbs to the crate root can leave the module.
                    if ups == 0 || ups == here.len() {
                        let (paths, next) = use_tree(toks, j);
                        for (p, line) in paths {
                            let to = if modules.contains(&p[0]) {
                                p[0].clone()
                            } else {
                                root.get(&p[0]).cloned().unwrap_or_else(|| {
                                    panic!(
                                        "{rel}:{line}: crate::{} names neither a top-level \
                                         module nor a re-export of lib.rs; teach \
                                         tests/layers.rs where it lives",
                                        p.join("::")
                                    )
                                })
                            };
                            if to != from {
                                edges.push(Edge {
                                    from: from.clone(),
                                    to,
                                    file: rel.to_string(),
                                    line,
                                    path: p.join("::"),
                                });
                            }
                        }
                        i = next;
                        continue;
                    }
                    i = j;
                    continue;
                }
            }
            _ => {}
        }
        i += 1;
    }
    edges
}

/// The edges between the top-level modules of the files `files` ((path relative to `src/`,
/// source) pairs). `lib.rs`, `main.rs` and `cli/` are left out: the crate root and the binary.
fn scan(files: &[(String, String)]) -> Vec<Edge> {
    let scanned: Vec<&(String, String)> = files
        .iter()
        .filter(|(rel, _)| rel != "lib.rs" && rel != "main.rs" && !rel.starts_with("cli/"))
        .collect();
    let modules: BTreeSet<String> = scanned
        .iter()
        .map(|(rel, _)| module_path(rel)[0].clone())
        .collect();
    // `pub use m::{A, b::C};` in lib.rs: `crate::A` and `crate::C` reach `m`.
    let mut root = BTreeMap::new();
    if let Some((_, lib)) = files.iter().find(|(rel, _)| rel == "lib.rs") {
        let toks = tokens(&strip(lib));
        for i in 0..toks.len() {
            if is_ident(toks.get(i), "use") {
                for (p, _) in use_tree(&toks, i + 1).0 {
                    if p.len() > 1 && modules.contains(&p[0]) {
                        root.insert(p[p.len() - 1].clone(), p[0].clone());
                    }
                }
            }
        }
    }
    let mut parsed = Vec::new();
    let mut test_only: Vec<Vec<String>> = Vec::new();
    for (rel, src) in &scanned {
        let (toks, test_files) = without_test_items(&tokens(&strip(src)));
        for name in test_files {
            // `a/b.rs` and `a/b/mod.rs` both keep their children in `a/b/`.
            let mut p = module_path(rel);
            p.push(name);
            test_only.push(p);
        }
        parsed.push((rel.as_str(), toks));
    }
    parsed
        .iter()
        .filter(|(rel, _)| {
            let p = module_path(rel);
            !test_only.iter().any(|t| p.starts_with(t))
        })
        .flat_map(|(rel, toks)| file_edges(rel, toks, &modules, &root))
        .collect()
}

/// A cycle of the module graph: the strongly connected set of modules it lies in, and a
/// shortest cycle through the set's first module, as its edges (one witness each).
#[derive(Debug)]
struct Cycle {
    members: Vec<String>,
    edges: Vec<Edge>,
}

/// The cycles of the module graph of `edges`: one per strongly connected set of two or more
/// modules.
fn cycles(edges: &[Edge]) -> Vec<Cycle> {
    let mut graph: BTreeMap<&str, BTreeMap<&str, &Edge>> = BTreeMap::new();
    for e in edges {
        graph.entry(&e.to).or_default();
        graph.entry(&e.from).or_default().entry(&e.to).or_insert(e);
    }
    let reach = |a: &str| -> BTreeSet<String> {
        let mut seen = BTreeSet::new();
        let mut queue = VecDeque::from([a.to_string()]);
        while let Some(m) = queue.pop_front() {
            for next in graph[m.as_str()].keys() {
                if seen.insert(next.to_string()) {
                    queue.push_back(next.to_string());
                }
            }
        }
        seen
    };
    let reachable: BTreeMap<&str, BTreeSet<String>> =
        graph.keys().map(|&m| (m, reach(m))).collect();
    let mut done = BTreeSet::new();
    let mut out = Vec::new();
    for &m in graph.keys() {
        if done.contains(m) || !reachable[m].contains(m) {
            continue;
        }
        let set: BTreeSet<&str> = graph
            .keys()
            .copied()
            .filter(|&n| reachable[m].contains(n) && reachable[n].contains(m))
            .collect();
        done.extend(set.iter().copied());
        // Breadth-first from m back to m inside the set: the shortest cycle through m.
        let mut back: BTreeMap<&str, &Edge> = BTreeMap::new();
        let mut queue = VecDeque::from([m]);
        'search: while let Some(n) = queue.pop_front() {
            for (&next, &e) in &graph[n] {
                if !set.contains(next) || back.contains_key(next) {
                    continue;
                }
                back.insert(next, e);
                if next == m {
                    break 'search;
                }
                queue.push_back(next);
            }
        }
        let mut cycle = Vec::new();
        let mut at = m;
        loop {
            let e = back[at];
            cycle.push(e.clone());
            at = &e.from;
            if at == m {
                break;
            }
        }
        cycle.reverse();
        out.push(Cycle {
            members: set.iter().map(|m| m.to_string()).collect(),
            edges: cycle,
        });
    }
    out
}

/// `a -> b (file:line: path) -> … -> a`, one edge a line, after the modules of its set.
fn describe(cycle: &Cycle) -> String {
    let mut s = format!(
        "[{}] use each other, e.g.\n{}",
        cycle.members.join(", "),
        cycle.edges[0].from
    );
    for e in &cycle.edges {
        write!(
            s,
            "\n  -> {}   ({}:{}: crate::{})",
            e.to, e.file, e.line, e.path
        )
        .unwrap();
    }
    s
}

/// Every `.rs` file below `dir`, as (path relative to `root`, with `/`, source) pairs.
fn read_tree(root: &Path, dir: &Path, out: &mut Vec<(String, String)>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            read_tree(root, &p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            let rel = p.strip_prefix(root).unwrap();
            let rel = rel
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect::<Vec<_>>()
                .join("/");
            out.push((rel, std::fs::read_to_string(&p).unwrap()));
        }
    }
}

#[test]
fn top_level_modules_form_no_cycle() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    read_tree(&src, &src, &mut files);
    let edges = scan(&files);
    assert!(
        edges.iter().any(|e| e.from == "sweep" && e.to == "batch"),
        "the scan finds no sweep -> batch edge: it has stopped reading src/"
    );
    let found = cycles(&edges);
    let text: Vec<String> = found.iter().map(describe).collect();
    assert!(
        found.is_empty(),
        "{} cycle(s) between top-level modules of src/ (cut one edge of each; the layering is in \
         tests/layers.rs):\n{}",
        found.len(),
        text.join("\n\n")
    );
}

/// The check on a made-up crate: `a` and `c` use each other (through `super::` from a nested
/// file and a grouped `use` with an alias), `b` sits below both (reached through `b::{self}`
/// too), and the references in a comment, a string, a test module, the binary and an inline
/// module's own `super::` make no edge.
#[test]
fn a_synthetic_cycle_is_found_and_printed() {
    let file = |p: &str, s: &str| (p.to_string(), s.to_string());
    let files = vec![
        file("lib.rs", "pub mod a; pub mod b; pub mod c;\npub use b::{B, Other};"),
        file("main.rs", "use prsm::a::x; fn main() { crate::c::y(); }"),
        file("cli/mod.rs", "use crate::c::Y;"),
        file("a/mod.rs", "pub mod deep;\nuse crate::B;\n"),
        file(
            "a/deep.rs",
            "// crate::b::Nothing in a comment\n\
             fn f() -> &'static str { let _ = 'x'; \"crate::c::NotCode\" }\n\
             mod inner { use super::super::Thing; }\n\
             use super::super::c::C;\n",
        ),
        file("b.rs", "pub struct B;\n#[cfg(test)]\nmod tests { use crate::a::x; }\n"),
        file(
            "c/mod.rs",
            "/* block /* nested crate::b */ */\nuse crate::{\n    a::deep::f as g,\n    b::{self},\n};\n",
        ),
    ];
    let edges = scan(&files);
    let mut pairs: Vec<(String, String, String)> = edges
        .iter()
        .map(|e| {
            (
                e.from.clone(),
                e.to.clone(),
                format!("{}:{}", e.file, e.line),
            )
        })
        .collect();
    pairs.sort();
    let expect = |a: &str, b: &str, at: &str| (a.to_string(), b.to_string(), at.to_string());
    assert_eq!(
        pairs,
        vec![
            expect("a", "b", "a/mod.rs:2"),
            expect("a", "c", "a/deep.rs:4"),
            expect("c", "a", "c/mod.rs:3"),
            expect("c", "b", "c/mod.rs:4"),
        ]
    );
    let found = cycles(&edges);
    assert_eq!(found.len(), 1, "{found:?}");
    assert_eq!(
        describe(&found[0]),
        "[a, c] use each other, e.g.\n\
         a\n  \
         -> c   (a/deep.rs:4: crate::c::C)\n  \
         -> a   (c/mod.rs:3: crate::a::deep::f)"
    );
    // Cutting the one edge back leaves a layered graph.
    let cut: Vec<Edge> = edges
        .into_iter()
        .filter(|e| e.from != "c" || e.to != "a")
        .collect();
    assert!(cycles(&cut).is_empty());
}

/// A `crate::` name that is no module and no re-export of lib.rs cannot be placed in a layer:
/// the check says so instead of dropping the edge.
#[test]
#[should_panic(expected = "a.rs:2: crate::Gone names neither a top-level module")]
fn a_root_name_the_check_cannot_place_fails() {
    let files = [
        ("lib.rs".to_string(), "pub mod a;".to_string()),
        ("a.rs".to_string(), "\nuse crate::Gone;\n".to_string()),
    ];
    scan(&files);
}
