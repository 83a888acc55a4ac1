//! A small document model the report is built in once and written twice: as GitHub Markdown and
//! as a self-contained HTML page (images beside it).

/// Text inside a block.
#[derive(Debug, Clone, PartialEq)]
pub enum Inline {
    Text(String),
    Code(String),
    Strong(String),
    Link {
        text: String,
        href: String,
    },
    /// Text with a class, for the HTML page's colours (a verdict); plain in Markdown.
    Tagged {
        class: String,
        text: String,
    },
}

/// A block of the page.
#[derive(Debug, Clone, PartialEq)]
pub enum Block {
    /// Level 1–4, with the anchor it can be linked to.
    Heading {
        level: u8,
        text: String,
        anchor: String,
    },
    Paragraph(Vec<Inline>),
    /// A quotation, in paragraphs, and where it is from.
    Quote {
        paragraphs: Vec<String>,
        source: String,
    },
    Image {
        src: String,
        alt: String,
    },
    Table {
        header: Vec<String>,
        rows: Vec<Vec<Vec<Inline>>>,
    },
    List(Vec<Vec<Inline>>),
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct Document {
    pub title: String,
    pub blocks: Vec<Block>,
}

pub fn text(s: impl Into<String>) -> Inline {
    Inline::Text(s.into())
}

impl Document {
    /// GitHub-flavoured Markdown.
    pub fn markdown(&self) -> String {
        let mut out = format!("# {}\n", self.title);
        for block in &self.blocks {
            out.push('\n');
            match block {
                Block::Heading { level, text, .. } => out += &format!("{} {text}\n", "#".repeat(*level as usize)),
                Block::Paragraph(inlines) => out += &format!("{}\n", md_inlines(inlines)),
                Block::Quote { paragraphs, source } => {
                    let quoted: Vec<String> = paragraphs.iter().map(|p| format!("> {}", md_escape(p))).collect();
                    out += &format!("{}\n>\n> — {}\n", quoted.join("\n>\n"), md_escape(source));
                }
                Block::Image { src, alt } => out += &format!("![{}]({src})\n", md_escape(alt)),
                Block::Table { header, rows } => {
                    out += &format!("| {} |\n", header.iter().map(|h| md_cell(h)).collect::<Vec<_>>().join(" | "));
                    out += &format!("|{}\n", "---|".repeat(header.len()));
                    for row in rows {
                        let cells: Vec<String> = row.iter().map(|c| md_cell(&md_inlines(c))).collect();
                        out += &format!("| {} |\n", cells.join(" | "));
                    }
                }
                Block::List(items) => {
                    for item in items {
                        out += &format!("- {}\n", md_inlines(item));
                    }
                }
            }
        }
        out
    }

    /// A self-contained HTML page.
    pub fn html(&self) -> String {
        let mut out = format!(
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>\n{STYLE}</style>\n</head>\n<body>\n<h1>{}</h1>\n",
            html_escape(&self.title),
            html_escape(&self.title)
        );
        for block in &self.blocks {
            match block {
                Block::Heading { level, text, anchor } => {
                    out += &format!("<h{level} id=\"{}\">{}</h{level}>\n", html_escape(anchor), html_escape(text))
                }
                Block::Paragraph(inlines) => out += &format!("<p>{}</p>\n", html_inlines(inlines)),
                Block::Quote { paragraphs, source } => {
                    out += "<blockquote>\n";
                    for p in paragraphs {
                        out += &format!("<p>{}</p>\n", html_escape(p));
                    }
                    out += &format!("<footer>— {}</footer>\n</blockquote>\n", html_escape(source));
                }
                Block::Image { src, alt } => {
                    out += &format!("<p><img src=\"{}\" alt=\"{}\"></p>\n", html_escape(src), html_escape(alt))
                }
                Block::Table { header, rows } => {
                    out += "<table>\n<thead><tr>";
                    for h in header {
                        out += &format!("<th>{}</th>", html_escape(h));
                    }
                    out += "</tr></thead>\n<tbody>\n";
                    for row in rows {
                        out += "<tr>";
                        for cell in row {
                            out += &format!("<td>{}</td>", html_inlines(cell));
                        }
                        out += "</tr>\n";
                    }
                    out += "</tbody>\n</table>\n";
                }
                Block::List(items) => {
                    out += "<ul>\n";
                    for item in items {
                        out += &format!("<li>{}</li>\n", html_inlines(item));
                    }
                    out += "</ul>\n";
                }
            }
        }
        out + "</body>\n</html>\n"
    }
}

const STYLE: &str = "body { font-family: sans-serif; max-width: 1160px; margin: 2em auto; padding: 0 1em; line-height: 1.45; color: #222; }
img { max-width: 100%; border: 1px solid #ddd; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.92em; }
th, td { border: 1px solid #ccc; padding: 0.3em 0.6em; text-align: left; vertical-align: top; }
th { background: #f3f3f3; }
blockquote { border-left: 4px solid #bbb; margin: 1em 0; padding: 0.2em 1em; color: #444; background: #fafafa; }
blockquote footer { font-size: 0.9em; color: #666; }
code { background: #f3f3f3; padding: 0 0.2em; }
.reproduced { color: #1a7f37; font-weight: bold; }
.differs { color: #9a6700; font-weight: bold; }
.not-reproduced { color: #cf222e; font-weight: bold; }
.measured, .not-built { color: #666; }
";

fn md_inlines(inlines: &[Inline]) -> String {
    inlines
        .iter()
        .map(|i| match i {
            Inline::Text(t) => md_escape(t),
            Inline::Code(c) => format!("`{c}`"),
            Inline::Strong(t) => format!("**{}**", md_escape(t)),
            Inline::Link { text, href } => format!("[{}]({href})", md_escape(text)),
            Inline::Tagged { text, .. } => md_escape(text),
        })
        .collect()
}

/// Markdown's emphasis and HTML characters taken literally.
fn md_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        if matches!(c, '*' | '<' | '>' | '[' | ']' | '`' | '\\') {
            out.push('\\');
        }
        out.push(c);
    }
    out
}

fn md_cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

fn html_inlines(inlines: &[Inline]) -> String {
    inlines
        .iter()
        .map(|i| match i {
            Inline::Text(t) => html_escape(t),
            Inline::Code(c) => format!("<code>{}</code>", html_escape(c)),
            Inline::Strong(t) => format!("<strong>{}</strong>", html_escape(t)),
            Inline::Link { text, href } => format!("<a href=\"{}\">{}</a>", html_escape(href), html_escape(text)),
            Inline::Tagged { class, text } => {
                format!("<span class=\"{}\">{}</span>", html_escape(class), html_escape(text))
            }
        })
        .collect()
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The anchor GitHub gives a heading: lower case, spaces to `-`, punctuation dropped.
pub fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headings_get_githubs_anchors() {
        assert_eq!(
            slug("Fig. 2.8: PI + Smith predictor under delay mismatch"),
            "fig-28-pi--smith-predictor-under-delay-mismatch"
        );
        assert_eq!(slug("Fig. 2.1: \"from ≈4 to ≈7 sampling periods\""), "fig-21-from-4-to-7-sampling-periods");
    }

    #[test]
    fn one_document_becomes_markdown_and_html_with_its_text_escaped() {
        let doc = Document {
            title: "Report".into(),
            blocks: vec![
                Block::Heading { level: 2, text: "Fig. 2.8".into(), anchor: "fig-28".into() },
                Block::Quote { paragraphs: vec!["a < b".into()], source: "section 2.7".into() },
                Block::Table {
                    header: vec!["claim".into(), "verdict".into()],
                    rows: vec![vec![
                        vec![text("y | sp"), Inline::Code("y - sp".into())],
                        vec![Inline::Tagged { class: "reproduced".into(), text: "reproduced".into() }],
                    ]],
                },
                Block::Paragraph(vec![Inline::Link { text: "notes".into(), href: "thesis-notes.md#fig-28".into() }]),
            ],
        };
        let md = doc.markdown();
        assert!(md.starts_with("# Report\n\n## Fig. 2.8\n"), "{md}");
        assert!(md.contains("> a \\< b\n>\n> — section 2.7"), "{md}");
        assert!(md.contains("| claim | verdict |\n|---|---|\n| y \\| sp`y - sp` | reproduced |"), "{md}");
        assert!(md.contains("[notes](thesis-notes.md#fig-28)"));
        let html = doc.html();
        assert!(html.contains("<h2 id=\"fig-28\">Fig. 2.8</h2>"));
        assert!(html.contains("<p>a &lt; b</p>"));
        assert!(
            html.contains("<td>y | sp<code>y - sp</code></td><td><span class=\"reproduced\">reproduced</span></td>")
        );
        assert!(html.contains("<a href=\"thesis-notes.md#fig-28\">notes</a>"));
    }
}
