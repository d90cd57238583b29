//! A small HTML writer for the report page: escaping, the page with its inline CSS,
//! sections, figures, tables. No script, no external resource: the page is one file.

use std::fmt::Write as _;

/// `s` with `&`, `<`, `>`, `"` and `'` escaped.
pub fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// The page's style sheet: system fonts (nothing fetched), a card for the verdict,
/// figures that never break across printed pages.
pub const CSS: &str = r#"
:root { --ink: #1d1d1f; --muted: #5f6368; --line: #d0d4d9; --bad: #b3261e; --good: #1e7d32; --warn: #8a5a00; }
* { box-sizing: border-box; }
body { font-family: system-ui, -apple-system, "Segoe UI", "DejaVu Sans", Arial, sans-serif; color: var(--ink);
       margin: 0 auto; max-width: 1040px; padding: 18px 24px 40px; line-height: 1.4; font-size: 15px; background: #fff; }
h1 { font-size: 24px; margin: 4px 0 2px; }
h2 { font-size: 19px; margin: 26px 0 8px; padding-bottom: 3px; border-bottom: 2px solid var(--line); }
h3 { font-size: 16px; margin: 16px 0 6px; }
p.sub { color: var(--muted); margin: 0 0 12px; }
.card { border: 2px solid var(--line); border-radius: 8px; padding: 12px 16px; margin: 10px 0; break-inside: avoid; }
.card.defect { border-color: var(--bad); background: #fdf3f2; }
.card.healthy { border-color: var(--good); background: #f2f9f3; }
.card.unknown { border-color: var(--warn); background: #fdf8ee; }
.verdict { font-size: 22px; font-weight: 700; margin: 0 0 6px; }
.card.defect .verdict { color: var(--bad); }
.card.healthy .verdict { color: var(--good); }
.card.unknown .verdict { color: var(--warn); }
.facts { display: grid; grid-template-columns: repeat(auto-fit, minmax(210px, 1fr)); gap: 6px 18px; margin: 6px 0; }
.fact .k { color: var(--muted); font-size: 13px; }
.fact .v { font-size: 17px; font-weight: 600; }
ul.warn { margin: 6px 0 0; padding-left: 20px; color: var(--warn); }
figure { margin: 10px 0 16px; break-inside: avoid; page-break-inside: avoid; }
figure svg { width: 100%; height: auto; display: block; border: 1px solid #eceff1; }
figcaption { color: var(--muted); font-size: 13.5px; margin-top: 4px; }
table { border-collapse: collapse; margin: 6px 0 14px; font-size: 14px; break-inside: avoid; }
th, td { border: 1px solid var(--line); padding: 3px 8px; text-align: left; vertical-align: top; }
th { background: #f3f5f7; }
td.n { text-align: right; font-variant-numeric: tabular-nums; }
code, .mono { font-family: "DejaVu Sans Mono", Menlo, Consolas, monospace; font-size: 12.5px; word-break: break-all; }
.note { color: var(--muted); font-size: 13.5px; }
@page { size: A4; margin: 12mm; }
@media print { body { max-width: none; padding: 0; font-size: 12px; } h2 { break-after: avoid; } }
"#;

/// A page being written.
#[derive(Debug, Clone, Default)]
pub struct Page {
    title: String,
    body: String,
}

impl Page {
    /// A page titled `title` (escaped).
    pub fn new(title: &str) -> Self {
        Page {
            title: title.to_string(),
            body: String::new(),
        }
    }

    /// Raw HTML (the caller escapes).
    pub fn raw(&mut self, html: &str) {
        self.body.push_str(html);
    }

    /// A heading of level 1–3 (escaped).
    pub fn heading(&mut self, level: u8, text: &str) {
        let l = level.clamp(1, 3);
        let _ = writeln!(self.body, "<h{l}>{}</h{l}>", esc(text));
    }

    /// A paragraph of text (escaped), of `class` if given.
    pub fn para(&mut self, class: Option<&str>, text: &str) {
        match class {
            Some(c) => {
                let _ = writeln!(self.body, "<p class=\"{}\">{}</p>", esc(c), esc(text));
            }
            None => {
                let _ = writeln!(self.body, "<p>{}</p>", esc(text));
            }
        }
    }

    /// A figure: an inline SVG (from [`crate::plot::svg`]) and its caption (escaped).
    pub fn figure(&mut self, svg: &str, caption: &str) {
        let _ = writeln!(
            self.body,
            "<figure>{}<figcaption>{}</figcaption></figure>",
            crate::plot::responsive(svg),
            esc(caption)
        );
    }

    /// A note in place of a figure that could not be drawn.
    pub fn missing(&mut self, what: &str, why: &str) {
        let _ = writeln!(
            self.body,
            "<p class=\"note\">{}: not drawn ({})</p>",
            esc(what),
            esc(why)
        );
    }

    /// A table: a header row and rows of cells (escaped; cells that parse as numbers are
    /// right-aligned).
    pub fn table(&mut self, head: &[&str], rows: &[Vec<String>]) {
        self.body.push_str("<table><thead><tr>");
        for h in head {
            let _ = write!(self.body, "<th>{}</th>", esc(h));
        }
        self.body.push_str("</tr></thead><tbody>\n");
        for r in rows {
            self.body.push_str("<tr>");
            for c in r {
                let numeric = c
                    .trim_end_matches(['%', ' '])
                    .trim_start_matches(['≤', ' '])
                    .parse::<f64>()
                    .is_ok();
                if numeric {
                    let _ = write!(self.body, "<td class=\"n\">{}</td>", esc(c));
                } else {
                    let _ = write!(self.body, "<td>{}</td>", esc(c));
                }
            }
            self.body.push_str("</tr>\n");
        }
        self.body.push_str("</tbody></table>\n");
    }

    /// A two-column table of names and values; values in a monospace font when `mono`.
    pub fn facts_table(&mut self, rows: &[(String, String)], mono: bool) {
        self.body.push_str("<table><tbody>\n");
        for (k, v) in rows {
            if mono {
                let _ = writeln!(
                    self.body,
                    "<tr><th>{}</th><td><span class=\"mono\">{}</span></td></tr>",
                    esc(k),
                    esc(v)
                );
            } else {
                let _ = writeln!(self.body, "<tr><th>{}</th><td>{}</td></tr>", esc(k), esc(v));
            }
        }
        self.body.push_str("</tbody></table>\n");
    }

    /// The verdict card: `kind` is `defect`, `healthy` or `unknown` (its colour), the
    /// verdict line, facts (name, value) and warnings.
    pub fn card(
        &mut self,
        kind: &str,
        verdict: &str,
        facts: &[(String, String)],
        warnings: &[String],
    ) {
        let _ = writeln!(
            self.body,
            "<div class=\"card {}\"><p class=\"verdict\">{}</p><div class=\"facts\">",
            esc(kind),
            esc(verdict)
        );
        for (k, v) in facts {
            let _ = writeln!(
                self.body,
                "<div class=\"fact\"><div class=\"k\">{}</div><div class=\"v\">{}</div></div>",
                esc(k),
                esc(v)
            );
        }
        self.body.push_str("</div>");
        if warnings.is_empty() {
            self.body.push_str("<p class=\"note\">No warnings.</p>");
        } else {
            self.body.push_str("<ul class=\"warn\">");
            for w in warnings {
                let _ = write!(self.body, "<li>{}</li>", esc(w));
            }
            self.body.push_str("</ul>");
        }
        self.body.push_str("</div>\n");
    }

    /// The whole document.
    pub fn finish(self) -> String {
        format!(
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>{}</title>\n<style>{}</style>\n</head>\n<body>\n{}</body>\n</html>\n",
            esc(&self.title),
            CSS,
            self.body
        )
    }
}
