//! The metric tables of docs/model.md §9 against the registry (`src/metric.rs`), row by row:
//! a metric added, renamed or re-documented on one side only fails here, and the message prints
//! the row the doc should have.

use prsm::metric::{self, Metric};
use prsm::scenario::ScenarioKind;

const MODEL_DOC: &str = include_str!("../docs/model.md");

/// The §9 section of docs/model.md.
fn section_9() -> &'static str {
    let start = MODEL_DOC
        .find("## §9 Metrics")
        .expect("docs/model.md has §9");
    let rest = &MODEL_DOC[start..];
    let end = rest[3..].find("\n## ").map_or(rest.len(), |e| e + 3);
    &rest[..end]
}

/// The (name, description, unit) rows of every `| CSV name | metric | unit |` table in `text`.
fn metric_rows(text: &str) -> Vec<(String, String, String)> {
    let mut rows = vec![];
    let mut in_table = false;
    for line in text.lines() {
        if line.starts_with("| CSV name | metric | unit |") {
            in_table = true;
            continue;
        }
        if !line.starts_with('|') {
            in_table = false;
            continue;
        }
        if !in_table || line.starts_with("|---") {
            continue;
        }
        // Split on cell bars, not on the escaped `\|` of |X1|.
        let cells: Vec<String> = line
            .replace("\\|", "\u{0}")
            .split('|')
            .map(|c| c.trim().replace('\u{0}', "\\|"))
            .collect();
        assert_eq!(cells.len(), 5, "a metric row has three cells: {line}");
        let name = cells[1].trim_matches('`').to_string();
        rows.push((name, cells[2].clone(), cells[3].clone()));
    }
    rows
}

fn row_of(m: &Metric) -> String {
    format!("| `{}` | {} | {} |", m.name, m.doc, m.unit)
}

#[test]
fn the_doc_tables_are_the_registry() {
    let rows = metric_rows(section_9());
    let declared: Vec<&Metric> = [ScenarioKind::Harmonic, ScenarioKind::Speed]
        .into_iter()
        .flat_map(metric::of)
        .collect();
    let names: Vec<&str> = rows.iter().map(|r| r.0.as_str()).collect();
    let want: Vec<&str> = declared.iter().map(|m| m.name).collect();
    assert_eq!(
        names, want,
        "docs/model.md §9 must list the registry's metrics in its order"
    );
    for (row, m) in rows.iter().zip(&declared) {
        assert_eq!(
            (&row.1[..], &row.2[..]),
            (m.doc, m.unit),
            "docs/model.md §9 row of `{}` differs from src/metric.rs; it should read\n{}",
            m.name,
            row_of(m)
        );
    }
}

#[test]
fn the_always_paragraph_names_every_always_metric() {
    let s = section_9();
    let para = s
        .lines()
        .skip_while(|l| !l.starts_with("Always:"))
        .take_while(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" ");
    for m in metric::ALWAYS {
        assert!(
            para.contains(&format!("`{}`", m.name)),
            "docs/model.md §9's `Always:` paragraph must name `{}`",
            m.name
        );
    }
}

#[test]
fn csv_columns_and_metric_values_follow_the_registry() {
    // The columns of instances.csv are the registry's names, and every metric an outcome
    // carries is declared with a unit the terminal and the plots can print.
    let header =
        prsm::output::csv::instance_header(&["frequency"], metric::names(ScenarioKind::Harmonic));
    for m in metric::HARMONIC {
        assert!(
            header.iter().any(|h| h == m.name),
            "{} not a column",
            m.name
        );
        assert!(header.iter().any(|h| *h == format!("{}_error", m.name)));
    }
    for m in metric::all() {
        assert_eq!(
            prsm::format::display_unit(m.name),
            Some(m.display),
            "format prints {} in its registry unit",
            m.name
        );
        // Plots draw a metric in the unit the tables print it in, and say so on the axis.
        let fig = prsm::plot::Figure::of("", "frequency", m.name);
        let label = if m.display.unit.is_empty() {
            m.name.to_string()
        } else {
            format!("{} ({})", m.name, m.display.unit)
        };
        assert_eq!(
            fig.y_label, label,
            "plot labels {} in its display unit",
            m.name
        );
        assert_eq!(fig.y_factor, m.display.factor, "plot scales {}", m.name);
    }
}

#[test]
fn the_table_parser_sees_a_changed_row() {
    // The check above can fail: a doc row whose unit differs is read as such.
    let text =
        "| CSV name | metric | unit |\n|---|---|---|\n| `x_amp` | amplitude \\|x\\| | mm |\n";
    let rows = metric_rows(text);
    assert_eq!(
        rows,
        vec![("x_amp".into(), "amplitude \\|x\\|".into(), "mm".into())]
    );
    assert_ne!(rows[0].2, metric::HARMONIC[0].unit);
}

#[test]
fn the_readme_lists_the_registry_metrics() {
    let readme = include_str!("../README.md");
    let start = readme
        .find("## Metrics")
        .expect("README has a Metrics section");
    let section = &readme[start..];
    let section = &section[..section[3..].find("\n## ").map_or(section.len(), |e| e + 3)];
    for (label, scenario) in [
        ("harmonic:", ScenarioKind::Harmonic),
        ("speed:", ScenarioKind::Speed),
    ] {
        let at = section
            .find(label)
            .unwrap_or_else(|| panic!("README's Metrics names {label}"));
        let line = &section[at + label.len()..];
        let line = &line[..line.find(';').unwrap_or(line.len())];
        let listed: Vec<&str> = line
            .split(',')
            .map(|w| w.trim().trim_matches('`'))
            .collect();
        assert_eq!(listed, metric::names(scenario), "README's {label} list");
    }
    for m in metric::ALWAYS {
        assert!(
            section.contains(&format!("`{}`", m.name)),
            "README's Metrics names {}",
            m.name
        );
    }
}
