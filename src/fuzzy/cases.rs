//! Input cases for batch evaluation (`fesknee fis eval`): a CSV with a header row, one column
//! per input, one row per case.

use super::{Fis, FisError};

/// Parses the cases; the header must name as many columns as the system has inputs.
pub fn parse_cases(text: &str, path: &str, fis: &Fis) -> Result<Vec<Vec<f64>>, FisError> {
    let err = |line: usize, message: String| FisError::File {
        path: path.to_string(),
        line,
        message,
    };
    let n = fis.inputs().len();
    let mut rows = Vec::new();
    let mut header = false;
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let t = raw.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = t.split(',').map(str::trim).collect();
        if fields.len() != n {
            return Err(err(
                line,
                format!("{} columns, but the system has {n} inputs", fields.len()),
            ));
        }
        if !header {
            header = true;
            continue;
        }
        let row = fields
            .iter()
            .zip(fis.inputs())
            .map(|(f, v)| match f.parse::<f64>() {
                Ok(x) if x.is_finite() => Ok(x),
                _ => Err(err(
                    line,
                    format!("input `{}`: `{f}` is not a finite number", v.name),
                )),
            })
            .collect::<Result<Vec<_>, _>>()?;
        rows.push(row);
    }
    if !header {
        return Err(err(1, "no header row".into()));
    }
    Ok(rows)
}
