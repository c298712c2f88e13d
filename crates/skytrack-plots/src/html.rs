//! One self-contained HTML page: headings, paragraphs, tables and the charts beside it.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::error::PlotError;

/// A table: a header row and rows of cells, all text.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Table {
    /// Shown above the table; empty for none.
    pub caption: String,
    /// Column titles.
    pub header: Vec<String>,
    /// The rows; a row shorter than the header is padded with empty cells.
    pub rows: Vec<Vec<String>>,
}

/// A part of the page under its own heading.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Section {
    /// The heading.
    pub heading: String,
    /// Text before the tables, one paragraph each.
    pub paragraphs: Vec<String>,
    /// Tables, in order.
    pub tables: Vec<Table>,
    /// Charts: file names relative to the page and their alt text.
    pub images: Vec<(String, String)>,
}

/// The page: a title and its sections.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Page {
    /// `<title>` and the top heading.
    pub title: String,
    /// Lines under the title (what was compared, with which options).
    pub intro: Vec<String>,
    /// The sections, in order.
    pub sections: Vec<Section>,
}

/// `text` safe inside HTML text and attribute values.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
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

const STYLE: &str = "body{font-family:sans-serif;margin:2em;max-width:1400px;color:#222}\
table{border-collapse:collapse;margin:0.5em 0 1.5em}\
th,td{border:1px solid #bbb;padding:0.25em 0.6em;text-align:right;font-variant-numeric:tabular-nums}\
th:first-child,td:first-child{text-align:left}th{background:#eee}\
caption{text-align:left;font-weight:bold;padding:0.3em 0}\
img{max-width:100%;border:1px solid #ddd;margin:0.3em}";

impl Page {
    /// The page as HTML text.
    pub fn render(&self) -> String {
        let mut h = String::new();
        let t = escape(&self.title);
        let _ = write!(
            h,
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head><meta charset=\"utf-8\"><title>{t}</title><style>{STYLE}</style></head>\n<body>\n<h1>{t}</h1>\n"
        );
        for line in &self.intro {
            let _ = writeln!(h, "<p>{}</p>", escape(line));
        }
        for s in &self.sections {
            let _ = writeln!(h, "<section>\n<h2>{}</h2>", escape(&s.heading));
            for p in &s.paragraphs {
                let _ = writeln!(h, "<p>{}</p>", escape(p));
            }
            for table in &s.tables {
                render_table(&mut h, table);
            }
            for (file, alt) in &s.images {
                let _ = writeln!(h, "<img src=\"{}\" alt=\"{}\">", escape(file), escape(alt));
            }
            h.push_str("</section>\n");
        }
        h.push_str("</body>\n</html>\n");
        h
    }

    /// Writes [`Page::render`] to `path`.
    pub fn write(&self, path: &Path) -> Result<(), PlotError> {
        std::fs::write(path, self.render()).map_err(|source| PlotError::Write {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// A report folder being filled: the files written so far and the charts the page shows.
#[derive(Debug)]
pub struct ReportDir {
    dir: PathBuf,
    written: Vec<PathBuf>,
    charts: Vec<(String, String)>,
}

impl ReportDir {
    /// Creates `dir` when missing.
    pub fn create(dir: &Path) -> Result<Self, PlotError> {
        std::fs::create_dir_all(dir).map_err(|source| PlotError::Write {
            path: dir.to_path_buf(),
            source,
        })?;
        Ok(Self {
            dir: dir.to_path_buf(),
            written: Vec::new(),
            charts: Vec::new(),
        })
    }

    /// Records the outcome of drawing `file`: a chart with nothing to draw is left out of the
    /// page, not an error; any other failure is returned.
    pub fn chart(
        &mut self,
        file: &str,
        alt: &str,
        result: Result<(), PlotError>,
    ) -> Result<(), PlotError> {
        match result {
            Ok(()) => {
                self.written.push(self.dir.join(file));
                self.charts.push((file.to_owned(), alt.to_owned()));
                Ok(())
            }
            Err(PlotError::Empty { .. }) => Ok(()),
            Err(e) => Err(e),
        }
    }

    /// The charts drawn so far (file, alt text), for the page's images; taken once.
    pub fn take_charts(&mut self) -> Vec<(String, String)> {
        std::mem::take(&mut self.charts)
    }

    /// Writes `page` as `index` in the folder; returns every file written.
    pub fn finish(mut self, page: &Page, index: &str) -> Result<Vec<PathBuf>, PlotError> {
        let path = self.dir.join(index);
        page.write(&path)?;
        self.written.push(path);
        Ok(self.written)
    }
}

fn render_table(h: &mut String, table: &Table) {
    h.push_str("<table>\n");
    if !table.caption.is_empty() {
        let _ = writeln!(h, "<caption>{}</caption>", escape(&table.caption));
    }
    h.push_str("<tr>");
    for c in &table.header {
        let _ = write!(h, "<th>{}</th>", escape(c));
    }
    h.push_str("</tr>\n");
    for row in &table.rows {
        h.push_str("<tr>");
        for k in 0..row.len().max(table.header.len()) {
            let cell = row.get(k).map_or("", String::as_str);
            let _ = write!(h, "<td>{}</td>", escape(cell));
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_escaped_and_rows_padded() {
        let page = Page {
            title: "a <b> & \"c\"".into(),
            intro: vec!["x'y".into()],
            sections: vec![Section {
                heading: "s".into(),
                paragraphs: vec![],
                tables: vec![Table {
                    caption: "t".into(),
                    header: vec!["name".into(), "rmse".into(), "n".into()],
                    rows: vec![vec!["<script>".into(), "0.1".into()]],
                }],
                images: vec![("a\".png".into(), "alt".into())],
            }],
        };
        let h = page.render();
        assert!(
            h.contains("<title>a &lt;b&gt; &amp; &quot;c&quot;</title>"),
            "{h}"
        );
        assert!(h.contains("<p>x&#39;y</p>"));
        assert!(
            h.contains("<td>&lt;script&gt;</td><td>0.1</td><td></td>"),
            "{h}"
        );
        assert!(h.contains("<img src=\"a&quot;.png\""));
        assert!(!h.contains("<script>"));
    }

    #[test]
    fn write_names_the_file() {
        let e = Page::default()
            .write(Path::new("/nonexistent/dir/report.html"))
            .unwrap_err();
        assert!(
            e.to_string().contains("/nonexistent/dir/report.html"),
            "{e}"
        );
    }
}
