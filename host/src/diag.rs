//! Errors that point into a config file: `file:line:column: message`.

use std::fmt;
use std::ops::Range;

/// One problem at one place in one file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Diagnostic {
    pub file: String,
    pub line: usize,
    pub column: usize,
    pub message: String,
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}: {}", self.file, self.line, self.column, self.message)
    }
}

/// Every problem found in a config, in file order. Validation reports all it finds, not just
/// the first, so a user fixes a config in one pass.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Diagnostics(pub Vec<Diagnostic>);

impl fmt::Display for Diagnostics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, d) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{d}")?;
        }
        Ok(())
    }
}

impl std::error::Error for Diagnostics {}

/// A config's text and name, to turn byte offsets into lines and columns.
#[derive(Debug, Clone)]
pub struct Source {
    pub name: String,
    pub text: String,
    line_starts: Vec<usize>,
}

impl Source {
    pub fn new(name: impl Into<String>, text: impl Into<String>) -> Source {
        let text = text.into();
        let line_starts = std::iter::once(0).chain(text.match_indices('\n').map(|(i, _)| i + 1)).collect();
        Source { name: name.into(), text, line_starts }
    }

    /// A config read as bytes: its text, or where its first byte that is not UTF-8 is (TOML is
    /// UTF-8 throughout).
    pub fn from_bytes(name: impl Into<String>, bytes: Vec<u8>) -> Result<Source, Diagnostic> {
        let name = name.into();
        match String::from_utf8(bytes) {
            Ok(text) => Ok(Source::new(name, text)),
            Err(e) => {
                let valid = e.utf8_error().valid_up_to();
                let bytes = e.into_bytes();
                let prefix = Source::new(name, String::from_utf8_lossy(&bytes[..valid]).into_owned());
                let message = format!("byte 0x{:02x} is not UTF-8 (a config is UTF-8 text)", bytes[valid]);
                Err(prefix.at(valid..valid, message))
            }
        }
    }

    /// 1-based line and column (in characters) of byte offset `at`.
    pub fn line_column(&self, at: usize) -> (usize, usize) {
        let at = at.min(self.text.len());
        let line = self.line_starts.partition_point(|&s| s <= at) - 1;
        let start = self.line_starts[line];
        let column = self.text[start..at].chars().count() + 1;
        (line + 1, column)
    }

    pub fn at(&self, span: Range<usize>, message: impl Into<String>) -> Diagnostic {
        let (line, column) = self.line_column(span.start);
        Diagnostic { file: self.name.clone(), line, column, message: message.into() }
    }
}

/// Collects diagnostics against one source.
pub struct Reporter<'a> {
    pub source: &'a Source,
    pub found: Vec<Diagnostic>,
}

impl<'a> Reporter<'a> {
    pub fn new(source: &'a Source) -> Reporter<'a> {
        Reporter { source, found: Vec::new() }
    }

    pub fn error(&mut self, span: Range<usize>, message: impl Into<String>) {
        self.found.push(self.source.at(span, message));
    }

    /// `Err` with everything found, sorted by place, or `Ok(value)` when nothing was.
    pub fn finish<T>(mut self, value: T) -> Result<T, Diagnostics> {
        if self.found.is_empty() {
            Ok(value)
        } else {
            self.found.sort_by_key(|d| (d.line, d.column));
            self.found.dedup();
            Err(Diagnostics(self.found))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_map_to_one_based_lines_and_columns() {
        let s = Source::new("x.toml", "a = 1\nbé = 2\n");
        assert_eq!(s.line_column(0), (1, 1));
        assert_eq!(s.line_column(6), (2, 1));
        // 'é' is two bytes but one column.
        assert_eq!(s.line_column(9), (2, 3));
    }

    #[test]
    fn a_byte_that_is_not_utf8_is_placed_by_line_and_column() {
        let d = Source::from_bytes("x.toml", b"a = 1\nb\xc3\xa9 = \"\xff\"\n".to_vec()).unwrap_err();
        assert_eq!(d.to_string(), "x.toml:2:7: byte 0xff is not UTF-8 (a config is UTF-8 text)");
        let d = Source::from_bytes("x.toml", b"\xe9t\xe9".to_vec()).unwrap_err();
        assert_eq!((d.line, d.column), (1, 1));
        assert_eq!(Source::from_bytes("x.toml", b"ok = 1".to_vec()).unwrap().text, "ok = 1");
    }
}
