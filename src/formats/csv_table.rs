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
    /// Splits `text` into comments, header and rows, each with its line as an editor numbers
    /// it. Fails on text that is not CSV or a file without a header row.
    pub fn parse(text: &str) -> Result<Self, LineError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        // LF only (CRLF, and the lone CR of old Mac exports): the reader's record positions
        // are exact for LF files. A comment may be indented.
        let text: String = text
            .replace("\r\n", "\n")
            .replace('\r', "\n")
            .split('\n')
            .map(|l| match l.trim_start() {
                c if c.starts_with('#') => c,
                _ => l,
            })
            .collect::<Vec<_>>()
            .join("\n");
        let lines: Vec<&str> = text.lines().collect();
        let line_starts: Vec<usize> = std::iter::once(0)
            .chain(text.match_indices('\n').map(|(i, _)| i + 1))
            .collect();
        let mut table = CsvTable {
            last_line: lines.len().max(1),
            comments: lines
                .iter()
                .filter_map(|l| l.strip_prefix('#'))
                .map(|c| c.trim().to_string())
                .collect(),
            ..Self::default()
        };
        // A record's line: the reader starts a record at the blank and comment lines before it.
        let bytes = text.as_bytes();
        let line_of = |p: Option<&csv::Position>| {
            p.map_or(table.last_line, |p| {
                let mut b = p.byte() as usize;
                loop {
                    let at_line_start = b == 0 || bytes.get(b - 1) == Some(&b'\n');
                    match bytes.get(b) {
                        Some(b'\n') => b += 1,
                        Some(b'#') if at_line_start => {
                            b = line_starts[line_starts
                                .partition_point(|&s| s <= b)
                                .min(line_starts.len() - 1)]
                            .max(b + 1);
                        }
                        _ => break,
                    }
                }
                line_starts.partition_point(|&s| s <= b)
            })
        };
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .from_reader(bytes);
        let mut header = None;
        for record in reader.records() {
            let record =
                record.map_err(|e| (line_of(e.position()), format!("not readable as CSV: {e}")))?;
            let line = line_of(record.position());
            // A line of spaces and commas only.
            if record.iter().all(str::is_empty) {
                continue;
            }
            let fields: Vec<String> = record.iter().map(String::from).collect();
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
