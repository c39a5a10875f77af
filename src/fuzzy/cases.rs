//! Input cases for batch evaluation (`fesknee fis eval`): a CSV with a header row, one column
//! per input, one row per case.

use super::{Fis, FisError};
use crate::formats::csv_table::{CsvTable, LineError};

/// Parses the cases; the header must name as many columns as the system has inputs.
pub fn parse_cases(text: &str, path: &str, fis: &Fis) -> Result<Vec<Vec<f64>>, FisError> {
    let err = |(line, message): LineError| FisError::File {
        path: path.to_string(),
        line,
        message,
    };
    let table = CsvTable::parse(text).map_err(err)?;
    let n = fis.inputs().len();
    let width = |line: usize, found: usize| {
        (found != n).then(|| {
            err((
                line,
                format!("{found} columns, but the system has {n} inputs"),
            ))
        })
    };
    if let Some(e) = width(table.header_line, table.header.len()) {
        return Err(e);
    }
    table
        .rows
        .iter()
        .map(|row| {
            if let Some(e) = width(row.line, row.fields.len()) {
                return Err(e);
            }
            fis.inputs()
                .iter()
                .enumerate()
                .map(|(i, v)| row.number(i, &format!("input `{}`", v.name)).map_err(err))
                .collect()
        })
        .collect()
}
