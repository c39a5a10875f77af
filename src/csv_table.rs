//! The one reading path of the CSV data files (trials, pulsewidth programmes, fuzzy cases):
//! `#` comment lines (`#` first on the line), a header row, then rows of fields, as the `csv` crate reads them, so
//! quoted fields and CRLF line endings work; a UTF-8 BOM (as spreadsheet programs write it) and
//! spaces around fields are accepted. Each file type then checks its own columns and values.

/// A CSV file's comments (without `#`), header and data rows, each row with its line number.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CsvTable {
    pub comments: Vec<String>,
    pub header: Vec<String>,
    /// The header's line number (1-based).
    pub header_line: usize,
    pub rows: Vec<Row>,
    /// The file's line count, for errors about what is missing at the end.
    pub last_line: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub line: usize,
    pub fields: Vec<String>,
}

/// A reading error: the line (1-based) and the reason.
pub type LineError = (usize, String);

impl CsvTable {
    /// Splits `text` into comments, header and rows. Fails on a line that is not CSV or a
    /// file without a header row.
    pub fn parse(text: &str) -> Result<Self, LineError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut table = CsvTable {
            last_line: text.lines().count().max(1),
            ..Self::default()
        };
        let mut header = None;
        // Line by line (the reader's own positions count comments and CRLF unevenly), each
        // line one record: data files have no line breaks inside quotes.
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            if let Some(comment) = raw.strip_prefix('#') {
                table.comments.push(comment.trim().to_string());
                continue;
            }
            let fields = record(raw).map_err(|e| (line, format!("not readable as CSV: {e}")))?;
            // A blank line, or one of spaces and commas only.
            if fields.iter().all(String::is_empty) {
                continue;
            }
            if header.is_none() {
                header = Some(line);
                table.header = fields;
            } else {
                table.rows.push(Row { line, fields });
            }
        }
        table.header_line = header.ok_or((table.last_line, "no header row".to_string()))?;
        Ok(table)
    }

    /// The index of column `name` in the header, if present once; an error if it appears twice.
    pub fn column(&self, name: &str) -> Result<Option<usize>, LineError> {
        let mut found = self.header.iter().enumerate().filter(|(_, h)| *h == name);
        match (found.next(), found.next()) {
            (Some((i, _)), None) => Ok(Some(i)),
            (Some(_), Some(_)) => Err((self.header_line, format!("column `{name}` appears twice"))),
            _ => Ok(None),
        }
    }

    /// The index of column `name`, which must be present.
    pub fn required(&self, name: &str) -> Result<usize, LineError> {
        self.column(name)?
            .ok_or_else(|| (self.header_line, format!("missing column `{name}`")))
    }
}

impl Row {
    /// Field `col` as written (for messages: `1e308`, not its 309 digits).
    pub fn text(&self, col: usize) -> &str {
        self.fields.get(col).map_or("", String::as_str)
    }

    /// Field `col`, which must hold a finite number; `name` labels the error.
    pub fn number(&self, col: usize, name: &str) -> Result<f64, LineError> {
        let field = self.fields.get(col).map_or("", String::as_str);
        match field.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            Ok(v) => Err((self.line, format!("{name}: {v} is not finite"))),
            Err(_) if field.is_empty() => Err((self.line, format!("{name}: no value"))),
            Err(_) => Err((self.line, format!("{name}: `{field}` is not a number"))),
        }
    }
}

/// The fields of one line, unquoted and trimmed.
fn record(line: &str) -> Result<Vec<String>, csv::Error> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(line.as_bytes());
    match reader.records().next() {
        Some(r) => Ok(r?.iter().map(String::from).collect()),
        None => Ok(Vec::new()),
    }
}
