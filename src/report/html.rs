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

/// A table, whole: no scrolling box, so every row is on the page and on paper (long cells wrap
/// instead of widening the page).
pub fn table_html(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut o = String::from("<table>\n");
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
    o += "</tbody></table>\n";
    o
}

/// A paragraph linking the CSV files a table comes from (relative links: the page sits beside
/// them in the run directory).
pub fn csv_links(files: &[&str]) -> String {
    let links: Vec<String> = files
        .iter()
        .map(|f| format!("<a href=\"{0}\">{0}</a>", escape(f)))
        .collect();
    format!("<p class=\"csv\">Every digit: {}.</p>\n", links.join(", "))
}

/// Inline style: readable from a laptop's width up (SVGs and tables never widen the page: cells
/// wrap), and printable (every row and plot on paper, none split across pages).
const STYLE: &str = "body{font-family:sans-serif;max-width:1100px;margin:0 auto;padding:0 16px;color:#222;line-height:1.4}\
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:2px;margin-top:1.6em}\
table{border-collapse:collapse;font-size:0.85em;max-width:100%;margin:0.4em 0}\
th,td{border:1px solid #ddd;padding:2px 6px;text-align:right;overflow-wrap:anywhere}\
th{background:#f3f3f3}td:first-child,th:first-child{text-align:left}\
pre{background:#f7f7f7;padding:8px;white-space:pre-wrap;overflow-wrap:anywhere;font-size:0.85em}\
figure{margin:1em 0}figure svg{max-width:100%;height:auto;display:block}figcaption{font-size:0.9em;color:#555}\
.verdict{font-weight:bold}.csv{font-size:0.9em;color:#555}\
ul.verdicts{list-style:none;padding-left:0}ul.verdicts li{margin:0.2em 0;padding-left:1.4em;text-indent:-1.4em;white-space:pre-line}\
li.pass::before{content:'\\2714\\00a0\\00a0';color:#2a7d2a}li.fail::before{content:'\\2716\\00a0\\00a0';color:#c0392b}\
li.none::before{content:'\\2013\\00a0\\00a0';color:#888}li.fail{color:#c0392b}\
#summary{background:#f8f8f4;border:1px solid #ddd;padding:0 12px 8px}\
@media print{body{max-width:none;padding:0;font-size:10pt}a{color:inherit;text-decoration:none}\
h2,h3{break-after:avoid}tr,figure,pre{break-inside:avoid}thead{display:table-header-group}\
figure svg{max-height:24cm}#summary{background:none}}";

/// The whole page: doctype, head with charset, viewport and style, and `body`.
pub fn page(title: &str, body: &str) -> String {
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n{body}</body>\n</html>\n",
        escape(title)
    )
}
