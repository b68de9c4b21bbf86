//! One self-contained HTML page of experiments: for each, how it was made (data, seeds, parameters, method), its
//! headline numbers, every table in full and every chart as inline SVG. No external file, script or font.

use super::Experiment;
use crate::plot::{self, PlotError};
use std::fmt::Write as _;

/// Escapes text for HTML content and attribute values.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1040px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}\
h1{font-size:1.7em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2.2em}h3{font-size:1.05em}\
table{border-collapse:collapse;font-size:.85em;margin:.5em 0}td,th{border:1px solid #ddd;padding:.2em .5em;text-align:right}\
th{background:#f3f3f3;position:sticky;top:0}td.t,th.t{text-align:left}.scroll{max-height:420px;overflow-y:auto;display:inline-block}\
.meta td{text-align:left}figure{margin:1em 0}figure svg{max-width:100%;height:auto}code{background:#f3f3f3;padding:0 .2em}";

/// The page: a heading, `intro` (a line on how the report was made), a contents list and one section per
/// experiment.
pub fn html(title: &str, intro: &str, experiments: &[Experiment]) -> Result<String, PlotError> {
    let mut s = String::new();
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{}</h1>\n<p>{}</p>\n<ol>\n",
        escape(title),
        escape(title),
        escape(intro)
    );
    for e in experiments {
        let _ = writeln!(s, "<li><a href=\"#{}\">{}</a></li>", escape(&e.id), escape(&e.title));
    }
    s.push_str("</ol>\n");
    for e in experiments {
        let _ = writeln!(s, "<section id=\"{}\">\n<h2>{}</h2>", escape(&e.id), escape(&e.title));
        let _ = writeln!(s, "<p><b>Paper:</b> {}.<br><b>Data:</b> {}</p>", escape(&e.paper), escape(&e.data));
        let _ = writeln!(s, "<p><b>How it was made:</b> {}</p>", escape(&e.method));
        s.push_str("<details><summary>Parameters</summary>\n<table class=\"meta\">\n");
        for p in &e.parameters {
            let _ = writeln!(s, "<tr><td>{}</td><td>{}</td></tr>", escape(&p.name), escape(&p.value));
        }
        s.push_str("</table>\n</details>\n");
        if !e.findings.is_empty() {
            s.push_str("<ul>\n");
            for f in &e.findings {
                let _ = writeln!(s, "<li>{}</li>", escape(f));
            }
            s.push_str("</ul>\n");
        }
        for c in &e.charts {
            let svg = plot::render_svg(c, plot::DEFAULT_SIZE)?;
            let _ = writeln!(s, "<figure>\n{svg}\n<figcaption>{}</figcaption>\n</figure>", escape(&c.title));
        }
        for t in &e.tables {
            let _ = writeln!(
                s,
                "<h3>{}</h3>\n<p>{} rows; also in <code>{}/{}.csv</code>.</p>\n<div class=\"scroll\"><table>\n<tr>",
                escape(&t.title),
                t.rows.len(),
                escape(&e.id),
                escape(&t.name)
            );
            for c in &t.columns {
                let _ = write!(s, "<th>{}</th>", escape(c));
            }
            s.push_str("</tr>\n");
            for r in &t.rows {
                s.push_str("<tr>");
                for c in r {
                    let class = if matches!(c, super::Cell::Text(_)) { " class=\"t\"" } else { "" };
                    let _ = write!(s, "<td{class}>{}</td>", escape(&c.display()));
                }
                s.push_str("</tr>\n");
            }
            s.push_str("</table></div>\n");
        }
        s.push_str("</section>\n");
    }
    s.push_str("</body>\n</html>\n");
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup() {
        assert_eq!(escape("a<b & \"c\" 'd'>"), "a&lt;b &amp; &quot;c&quot; &#39;d&#39;&gt;");
    }
}
