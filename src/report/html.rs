//! The HTML of the report page: escaping, tables, the page frame with its inline style.

/// `s` with the five HTML special characters escaped.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

/// A table inside a scrolling box (wide tables scroll instead of widening the page).
pub fn table_html(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut o = String::from("<div class=\"scroll\"><table>\n");
    // A table of name–value pairs has no header row.
    if header.iter().any(|h| !h.is_empty()) {
        o += "<thead><tr>";
        for h in header {
            o += &format!("<th>{}</th>", escape(h));
        }
        o += "</tr></thead>\n";
    }
    o += "<tbody>\n";
    for r in rows {
        o += "<tr>";
        for f in r {
            o += &format!("<td>{}</td>", escape(f));
        }
        o += "</tr>\n";
    }
    o += "</tbody></table></div>\n";
    o
}

/// Inline style: readable from a laptop's width up (SVGs and tables never widen the page).
const STYLE: &str = "body{font-family:sans-serif;max-width:1100px;margin:0 auto;padding:0 16px;color:#222;line-height:1.4}\
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:2px;margin-top:1.6em}\
table{border-collapse:collapse;font-size:0.85em}th,td{border:1px solid #ddd;padding:2px 6px;text-align:right;white-space:nowrap}\
th{background:#f3f3f3}.scroll{overflow-x:auto;max-width:100%;max-height:32em;overflow-y:auto}\
pre{background:#f7f7f7;padding:8px;overflow-x:auto;font-size:0.85em}\
figure{margin:1em 0}figure svg{max-width:100%;height:auto;display:block}figcaption{font-size:0.9em;color:#555}\
.verdict{font-weight:bold}";

/// The whole page: doctype, head with charset, viewport and style, and `body`.
pub fn page(title: &str, body: &str) -> String {
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n{body}</body>\n</html>\n",
        escape(title)
    )
}
