//! CSV lines built one field at a time, for the files written a row at a time (a trace, a
//! fault log, a sweep's runs): text is quoted by the `csv` crate's writer exactly where RFC 4180
//! needs it (a comma, a double quote or a line break; quotes inside doubled), numbers are
//! appended as the caller formatted them (a number never needs quotes). Files read back go
//! through `csv::Reader`.

use csv_core::{QuoteStyle, WriteResult, Writer, WriterBuilder};

/// One CSV line, its fields appended in order; [`CsvLine::end`] closes it with `\n`.
#[derive(Debug)]
pub struct CsvLine {
    line: Vec<u8>,
    necessary: Writer,
    always: Writer,
}

impl Default for CsvLine {
    fn default() -> Self {
        Self::new()
    }
}

impl CsvLine {
    /// An empty line.
    #[must_use]
    pub fn new() -> Self {
        Self {
            line: Vec::with_capacity(128),
            necessary: WriterBuilder::new()
                .quote_style(QuoteStyle::Necessary)
                .build(),
            always: WriterBuilder::new().quote_style(QuoteStyle::Always).build(),
        }
    }

    /// Starts a new line.
    pub fn clear(&mut self) {
        self.line.clear();
    }

    /// A text field, quoted when it holds a comma, a double quote or a line break.
    pub fn text(&mut self, s: &str) -> &mut Self {
        put(&mut self.necessary, &mut self.line, s.as_bytes());
        self
    }

    /// A text field in quotes whatever it holds (a column a file has always quoted).
    pub fn quoted(&mut self, s: &str) -> &mut Self {
        put(&mut self.always, &mut self.line, s.as_bytes());
        self
    }

    /// A field that never needs quotes, as it is: a formatted number, a `true`/`false`.
    pub fn number(&mut self, s: &str) -> &mut Self {
        debug_assert!(!s.contains([',', '"', '\n', '\r']), "`{s}` is not a number");
        self.line.extend_from_slice(s.as_bytes());
        self.line.push(b',');
        self
    }

    /// Every field of `fields` as [`CsvLine::text`].
    pub fn texts<S: AsRef<str>>(&mut self, fields: impl IntoIterator<Item = S>) -> &mut Self {
        for f in fields {
            self.text(f.as_ref());
        }
        self
    }

    /// The line, closed with `\n` (a line of no field is just `\n`).
    pub fn end(&mut self) -> &[u8] {
        if self.line.last() == Some(&b',') {
            self.line.pop();
        }
        self.line.push(b'\n');
        &self.line
    }

    /// The line closed as [`CsvLine::end`], as text.
    pub fn end_str(&mut self) -> &str {
        // Only ASCII quotes and commas were added to UTF-8 text: still UTF-8.
        std::str::from_utf8(self.end()).unwrap_or_default()
    }
}

/// Writes `input` as one field and its delimiter through `w`, onto `line`.
fn put(w: &mut Writer, line: &mut Vec<u8>, input: &[u8]) {
    let start = line.len();
    // The worst case: every byte a quote, doubled, and the quotes around it, then the comma.
    line.resize(start + 2 * input.len() + 3, 0);
    let (res, nin, n) = w.field(input, &mut line[start..]);
    debug_assert!(matches!(res, WriteResult::InputEmpty) && nin == input.len());
    let (_, d) = w.delimiter(&mut line[start + n..]);
    line.truncate(start + n + d);
}

/// The header line of `columns`, with its newline.
#[must_use]
pub fn header<S: AsRef<str>>(columns: impl IntoIterator<Item = S>) -> String {
    CsvLine::new().texts(columns).end_str().to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_quoted_only_where_it_must_be() {
        let mut l = CsvLine::new();
        l.text("monitoring")
            .text("a, b")
            .text("say \"hi\"")
            .text("")
            .number("1.5")
            .text("two\nlines")
            .quoted("plain")
            .quoted("");
        assert_eq!(
            l.end_str(),
            "monitoring,\"a, b\",\"say \"\"hi\"\"\",,1.5,\"two\nlines\",\"plain\",\"\"\n"
        );
        l.clear();
        assert_eq!(l.end_str(), "\n");
        assert_eq!(header(["t", "y", "x1"]), "t,y,x1\n");
    }

    #[test]
    fn the_csv_reader_reads_back_every_field() {
        let fields = [
            "a,b",
            "\"",
            "",
            "q\"\"q",
            "é, ü",
            "line\r\nbreak",
            " spaced ",
        ];
        let mut l = CsvLine::new();
        l.texts(fields);
        let text = l.end_str().to_string();
        let mut r = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_reader(text.as_bytes());
        let back: Vec<String> = r
            .records()
            .next()
            .unwrap()
            .unwrap()
            .iter()
            .map(String::from)
            .collect();
        assert_eq!(back, fields);
    }
}
