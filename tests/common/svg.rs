//! SVG checks for the plot files: well-formed, and how many legend entries.

use std::path::Path;

/// Checks the file is one `<svg …>…</svg>` element whose tags balance; returns its text.
pub fn valid_svg(path: &Path) -> String {
    let s = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let body = s.trim();
    assert!(
        body.starts_with("<svg"),
        "{}: does not start with <svg",
        path.display()
    );
    assert!(
        body.ends_with("</svg>"),
        "{}: does not end with </svg>",
        path.display()
    );
    let mut stack: Vec<String> = vec![];
    let mut rest = body;
    while let Some(i) = rest.find('<') {
        let j = rest[i..].find('>').expect("every tag closes") + i;
        let tag = &rest[i + 1..j];
        rest = &rest[j + 1..];
        if tag.starts_with('?') || tag.starts_with('!') || tag.ends_with('/') {
            continue;
        }
        let name: String = tag
            .trim_start_matches('/')
            .chars()
            .take_while(|c| c.is_alphanumeric())
            .collect();
        if tag.starts_with('/') {
            assert_eq!(
                stack.pop().as_deref(),
                Some(name.as_str()),
                "{}",
                path.display()
            );
        } else {
            stack.push(name);
        }
    }
    assert!(stack.is_empty(), "{}: unclosed {stack:?}", path.display());
    s
}

/// Legend entries: plotters writes each legend label as the only left-anchored text.
pub fn legend_entries(svg: &str) -> usize {
    svg.matches("text-anchor=\"start\"").count()
}

/// The text of every `<text>` element (tick labels, axis labels, legend, title), unescaped
/// for the few entities plotters writes.
pub fn texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let body = t.split_once('>')?.1;
            let text = body.split("</text>").next()?;
            Some(
                text.replace("&lt;", "<")
                    .replace("&gt;", ">")
                    .replace("&amp;", "&")
                    .trim()
                    .to_string(),
            )
        })
        .collect()
}

/// The numbers among [`texts`]: the tick labels (in plotters' output, engineering notation
/// `150e6` included).
pub fn numbers(svg: &str) -> Vec<f64> {
    texts(svg).iter().filter_map(|t| t.parse().ok()).collect()
}
