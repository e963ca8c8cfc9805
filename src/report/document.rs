//! A small document model for reports, rendered to Markdown and to self-contained HTML.
//!
//! A [`Document`] is a list of [`Block`]s (headings, paragraphs, lists, tables, figures,
//! code). [`Document::to_markdown`] writes plain GitHub-flavoured Markdown with figures as
//! relative image links; [`Document::to_html`] writes one HTML file whose figures are
//! embedded as base64 `data:` URIs ([`base64_encode`], RFC 4648), so the file can be mailed
//! or opened anywhere on its own.
//!
//! Inline markup understood in text (both renderers): `` `code` `` and `**bold**`.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::{Error, Result};

/// One block of a [`Document`].
#[derive(Debug, Clone, PartialEq)]
pub enum Block {
    /// A heading of level 1–4.
    Heading(u8, String),
    /// A paragraph of text (inline markup allowed).
    Paragraph(String),
    /// A bulleted list.
    List(Vec<String>),
    /// A table with a header row; `align_right[c]` right-aligns column c (numbers).
    Table {
        /// Column titles.
        header: Vec<String>,
        /// Rows of cells (each as long as the header).
        rows: Vec<Vec<String>>,
        /// Right-align flags, one per column.
        align_right: Vec<bool>,
    },
    /// An image file (path relative to the report's folder) with its caption.
    Figure {
        /// Relative path of the PNG.
        path: String,
        /// Caption shown under the figure.
        caption: String,
    },
    /// Preformatted text (e.g. a command line).
    Code(String),
}

/// A report: a title and its blocks, in reading order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Document {
    /// Title (the level-1 heading).
    pub title: String,
    /// The blocks after the title.
    pub blocks: Vec<Block>,
    figures: usize,
    tables: usize,
}

impl Document {
    /// An empty document with a title.
    pub fn new(title: impl Into<String>) -> Self {
        Document {
            title: title.into(),
            ..Default::default()
        }
    }

    /// Appends a heading (level 2–4 inside the document).
    pub fn heading(&mut self, level: u8, text: impl Into<String>) -> &mut Self {
        self.blocks
            .push(Block::Heading(level.clamp(1, 4), text.into()));
        self
    }

    /// Appends a paragraph.
    pub fn paragraph(&mut self, text: impl Into<String>) -> &mut Self {
        self.blocks.push(Block::Paragraph(text.into()));
        self
    }

    /// Appends a bulleted list.
    pub fn list<I, S>(&mut self, items: I) -> &mut Self
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        self.blocks
            .push(Block::List(items.into_iter().map(Into::into).collect()));
        self
    }

    /// Appends a numbered table: a caption paragraph "Table n. …" then the table. Columns
    /// whose cells all parse as numbers (or are empty or `–`) are right-aligned.
    ///
    /// Panics if a row's length differs from the header's (a bug of the caller).
    #[track_caller]
    pub fn table(
        &mut self,
        caption: impl AsRef<str>,
        header: Vec<String>,
        rows: Vec<Vec<String>>,
    ) -> &mut Self {
        for r in &rows {
            assert_eq!(
                r.len(),
                header.len(),
                "table row length differs from header"
            );
        }
        self.tables += 1;
        let align_right = (0..header.len())
            .map(|c| {
                rows.iter().all(|r| {
                    let t = r[c].trim().trim_end_matches('%').trim();
                    t.is_empty() || t == "–" || t.parse::<f64>().is_ok()
                })
            })
            .collect();
        self.blocks.push(Block::Paragraph(format!(
            "**Table {}.** {}",
            self.tables,
            caption.as_ref()
        )));
        self.blocks.push(Block::Table {
            header,
            rows,
            align_right,
        });
        self
    }

    /// Appends a numbered figure ("Figure n. caption").
    pub fn figure(&mut self, path: impl Into<String>, caption: impl AsRef<str>) -> &mut Self {
        self.figures += 1;
        self.blocks.push(Block::Figure {
            path: path.into(),
            caption: format!("**Figure {}.** {}", self.figures, caption.as_ref()),
        });
        self
    }

    /// Appends preformatted text.
    pub fn code(&mut self, text: impl Into<String>) -> &mut Self {
        self.blocks.push(Block::Code(text.into()));
        self
    }

    /// The document as Markdown (figures as relative image links).
    pub fn to_markdown(&self) -> String {
        let mut s = format!("# {}\n\n", self.title);
        for b in &self.blocks {
            match b {
                Block::Heading(l, t) => {
                    let _ = writeln!(s, "{} {t}\n", "#".repeat(*l as usize));
                }
                Block::Paragraph(t) => {
                    let _ = writeln!(s, "{t}\n");
                }
                Block::List(items) => {
                    for i in items {
                        let _ = writeln!(s, "- {i}");
                    }
                    s.push('\n');
                }
                Block::Table {
                    header,
                    rows,
                    align_right,
                } => {
                    let cell = |t: &str| t.replace('|', "\\|");
                    let _ = writeln!(
                        s,
                        "| {} |",
                        header
                            .iter()
                            .map(|h| cell(h))
                            .collect::<Vec<_>>()
                            .join(" | ")
                    );
                    let _ = writeln!(
                        s,
                        "|{}|",
                        align_right
                            .iter()
                            .map(|&r| if r { "---:" } else { "---" })
                            .collect::<Vec<_>>()
                            .join("|")
                    );
                    for r in rows {
                        let _ = writeln!(
                            s,
                            "| {} |",
                            r.iter().map(|c| cell(c)).collect::<Vec<_>>().join(" | ")
                        );
                    }
                    s.push('\n');
                }
                Block::Figure { path, caption } => {
                    let _ = writeln!(s, "![{}]({path})\n\n{caption}\n", alt_text(caption));
                }
                Block::Code(t) => {
                    let _ = writeln!(s, "```\n{t}\n```\n");
                }
            }
        }
        s
    }

    /// The document as one HTML page; figures are read from `dir` (the report's folder)
    /// and embedded as base64 PNG data URIs. Errors: a figure that cannot be read.
    pub fn to_html(&self, dir: &Path) -> Result<String> {
        let mut s = String::new();
        let _ = write!(
            s,
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
             <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
             <title>{}</title>\n<style>\n{STYLE}</style>\n</head>\n<body>\n<main>\n<h1>{}</h1>\n",
            escape(&self.title),
            inline_html(&self.title)
        );
        for b in &self.blocks {
            match b {
                Block::Heading(l, t) => {
                    let _ = writeln!(s, "<h{l}>{}</h{l}>", inline_html(t));
                }
                Block::Paragraph(t) => {
                    let _ = writeln!(s, "<p>{}</p>", inline_html(t));
                }
                Block::List(items) => {
                    s.push_str("<ul>\n");
                    for i in items {
                        let _ = writeln!(s, "<li>{}</li>", inline_html(i));
                    }
                    s.push_str("</ul>\n");
                }
                Block::Table {
                    header,
                    rows,
                    align_right,
                } => {
                    s.push_str("<div class=\"table\"><table>\n<thead><tr>");
                    for (h, &r) in header.iter().zip(align_right) {
                        let _ = write!(s, "<th{}>{}</th>", class_num(r), inline_html(h));
                    }
                    s.push_str("</tr></thead>\n<tbody>\n");
                    for row in rows {
                        s.push_str("<tr>");
                        for (c, &r) in row.iter().zip(align_right) {
                            let _ = write!(s, "<td{}>{}</td>", class_num(r), inline_html(c));
                        }
                        s.push_str("</tr>\n");
                    }
                    s.push_str("</tbody></table></div>\n");
                }
                Block::Figure { path, caption } => {
                    let file = dir.join(path);
                    let bytes = std::fs::read(&file).map_err(|e| Error::io(&file, e))?;
                    let _ = writeln!(
                        s,
                        "<figure><img src=\"data:image/png;base64,{}\" alt=\"{}\">\
                         <figcaption>{}</figcaption></figure>",
                        base64_encode(&bytes),
                        escape(&alt_text(caption)),
                        inline_html(caption)
                    );
                }
                Block::Code(t) => {
                    let _ = writeln!(s, "<pre><code>{}</code></pre>", escape(t));
                }
            }
        }
        s.push_str("</main>\n</body>\n</html>\n");
        Ok(s)
    }
}

const STYLE: &str =
    "body { font-family: 'DejaVu Sans', Helvetica, Arial, sans-serif; color: #222; \
background: #fafafa; line-height: 1.45; margin: 0; }
main { max-width: 1150px; margin: 0 auto; padding: 1.5em 2em 4em; background: #fff; }
h1 { font-size: 1.9em; border-bottom: 2px solid #444; padding-bottom: .2em; }
h2 { font-size: 1.45em; margin-top: 1.8em; border-bottom: 1px solid #ccc; }
h3 { font-size: 1.15em; margin-top: 1.4em; }
code, pre { font-family: 'DejaVu Sans Mono', Menlo, Consolas, monospace; font-size: .92em; }
code { background: #f0f0f0; padding: 0 .2em; border-radius: 3px; }
pre { background: #f4f4f4; padding: .7em 1em; overflow-x: auto; }
.table { overflow-x: auto; margin: .3em 0 1.2em; }
table { border-collapse: collapse; font-size: .9em; }
th, td { border: 1px solid #ccc; padding: .25em .6em; }
td { white-space: nowrap; }
td:first-child, td:last-child { white-space: normal; }
th { background: #eee; }
td.num, th.num { text-align: right; font-variant-numeric: tabular-nums; }
tbody tr:nth-child(even) { background: #f8f8f8; }
figure { margin: 1.2em 0 1.8em; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: .92em; color: #444; margin-top: .4em; }
";

fn class_num(right: bool) -> &'static str {
    if right {
        " class=\"num\""
    } else {
        ""
    }
}

/// Caption text without inline markup (for `alt`).
fn alt_text(caption: &str) -> String {
    caption.replace("**", "").replace('`', "")
}

/// Escapes `& < > "` for HTML text and attributes.
fn escape(t: &str) -> String {
    let mut s = String::with_capacity(t.len());
    for c in t.chars() {
        match c {
            '&' => s.push_str("&amp;"),
            '<' => s.push_str("&lt;"),
            '>' => s.push_str("&gt;"),
            '"' => s.push_str("&quot;"),
            _ => s.push(c),
        }
    }
    s
}

/// Escaped HTML of a text with `` `code` `` and `**bold**` spans (an unpaired marker is
/// kept as a literal character).
fn inline_html(t: &str) -> String {
    let mut out = String::new();
    let mut rest = t;
    let mut bold = false;
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix('`') {
            if let Some(end) = r.find('`') {
                let _ = write!(out, "<code>{}</code>", escape(&r[..end]));
                rest = &r[end + 1..];
                continue;
            }
        }
        if let Some(r) = rest.strip_prefix("**") {
            if bold || r.contains("**") {
                out.push_str(if bold { "</strong>" } else { "<strong>" });
                bold = !bold;
                rest = r;
                continue;
            }
        }
        let c = rest.chars().next().expect("non-empty");
        out.push_str(&escape(&rest[..c.len_utf8()]));
        rest = &rest[c.len_utf8()..];
    }
    if bold {
        out.push_str("</strong>");
    }
    out
}

/// Standard base64 (RFC 4648 §4, with `=` padding) of `bytes`.
///
/// # Examples
/// ```
/// assert_eq!(sfm_place::report::base64_encode(b"foobar"), "Zm9vYmFy");
/// ```
pub fn base64_encode(bytes: &[u8]) -> String {
    use base64::Engine as _;
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_works() {
        // RFC 4648 §10 test vectors.
        for (i, o) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64_encode(i.as_bytes()), o);
        }
        // All byte values: "+/" appear, the length is 4⌈n/3⌉.
        let all: Vec<u8> = (0..=255).collect();
        let e = base64_encode(&all);
        assert_eq!(e.len(), 344);
        assert!(e.starts_with("AAECAwQFBgcICQoLDA0ODxAREhMUFRYXGBkaGxwdHh8gISIjJCUmJygpKissLS4v"));
        assert!(e.ends_with("+/w=="));
    }

    #[test]
    fn inline_html_works() {
        assert_eq!(
            inline_html("a `x<y` and **b & c** <d>"),
            "a <code>x&lt;y</code> and <strong>b &amp; c</strong> &lt;d&gt;"
        );
        // Unpaired markers stay literal.
        assert_eq!(inline_html("2 ** 3 and `x"), "2 ** 3 and `x");
    }

    #[test]
    fn document_renders_work() {
        let dir = std::env::temp_dir().join(format!("sfm-place-report-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("a.png"), b"foobar").unwrap();
        let mut d = Document::new("Title");
        d.heading(2, "Part")
            .paragraph("Text with `code`.")
            .list(["one", "two"])
            .table(
                "Numbers.",
                vec!["name".into(), "value".into()],
                vec![
                    vec!["a|b".into(), "1.5".into()],
                    vec!["c".into(), "–".into()],
                ],
            )
            .figure("a.png", "A plot.")
            .code("cargo run");
        let md = d.to_markdown();
        assert!(md.starts_with("# Title\n\n## Part\n\nText with `code`.\n\n- one\n- two\n"));
        assert!(md.contains("**Table 1.** Numbers.\n\n| name | value |\n|---|---:|\n| a\\|b | 1.5 |\n| c | – |\n"), "{md}");
        assert!(md.contains("![Figure 1. A plot.](a.png)\n\n**Figure 1.** A plot.\n"));
        assert!(md.contains("```\ncargo run\n```"));
        let html = d.to_html(&dir).unwrap();
        assert!(html.contains("<h2>Part</h2>"));
        assert!(html.contains("<td class=\"num\">1.5</td>"));
        assert!(html.contains("src=\"data:image/png;base64,Zm9vYmFy\""));
        assert!(html.contains("<figcaption><strong>Figure 1.</strong> A plot.</figcaption>"));
        assert!(html.trim_end().ends_with("</html>"));
        // A missing figure is an I/O error naming it.
        d.figure("missing.png", "x");
        match d.to_html(&dir) {
            Err(Error::Io { path, .. }) => assert!(path.ends_with("missing.png")),
            other => panic!("expected an I/O error, got {other:?}"),
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
