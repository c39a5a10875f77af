//! MATLAB `.mat` files (level 5, as MATLAB's `save` writes them by default, compressed or not),
//! read with the `matfile` crate. Each column comes from a numeric variable: a vector, or one
//! column of a matrix (an `N×k` matrix holds k columns; a `k×N` one with k < N, as `[t; q]`
//! saves it, holds k rows, read the same way). With no `--time`/`--angle`, a file holding one
//! matrix of two or more columns reads time from column 1 and the angle from column 2.

use std::path::Path;

use super::{Columns, ImportError, ImportOptions};
use crate::formats::trial::Trial;

/// Where one column of the trial comes from.
#[derive(Debug, Clone, PartialEq)]
enum Source<'a> {
    /// A vector variable.
    Variable(&'a str),
    /// Column `k` (from 1) of the named matrix, or of the file's only matrix.
    Column(Option<&'a str>, usize),
}

fn parse_source<'a>(option: &str, text: &'a str) -> Result<Source<'a>, String> {
    let column = |k: &str| match k.parse::<usize>() {
        Ok(k) if k >= 1 => Ok(k),
        _ => Err(format!(
            "{option} `{text}`: the column must be a whole number from 1, got `{k}`"
        )),
    };
    if let Some((name, k)) = text.rsplit_once(':') {
        Ok(Source::Column(Some(name), column(k)?))
    } else if !text.is_empty() && text.bytes().all(|b| b.is_ascii_digit()) {
        Ok(Source::Column(None, column(text)?))
    } else if text.is_empty() {
        Err(format!("{option}: empty variable name"))
    } else {
        Ok(Source::Variable(text))
    }
}

/// A numeric variable as channels of samples.
struct Variable {
    name: String,
    shape: String,
    /// `channels[c][i]`: sample `i` of channel `c`.
    channels: Vec<Vec<f64>>,
}

fn real_values(a: &matfile::Array) -> Result<Vec<f64>, String> {
    use matfile::NumericData as N;
    fn f<T: Copy + Into<f64>>(real: &[T], imag: &Option<Vec<T>>) -> Result<Vec<f64>, String> {
        match imag {
            Some(_) => Err("is complex".into()),
            None => Ok(real.iter().map(|&v| v.into()).collect()),
        }
    }
    match a.data() {
        N::Double { real, imag } => f(real, imag),
        N::Single { real, imag } => f(real, imag),
        N::Int8 { real, imag } => f(real, imag),
        N::UInt8 { real, imag } => f(real, imag),
        N::Int16 { real, imag } => f(real, imag),
        N::UInt16 { real, imag } => f(real, imag),
        N::Int32 { real, imag } => f(real, imag),
        N::UInt32 { real, imag } => f(real, imag),
        N::Int64 { .. } | N::UInt64 { .. } => Err("holds 64-bit integers".into()),
    }
}

impl Variable {
    fn of(a: &matfile::Array) -> Result<Self, String> {
        let size = a.size();
        let shape = size
            .iter()
            .map(|d| d.to_string())
            .collect::<Vec<_>>()
            .join("×");
        let values = real_values(a).map_err(|e| format!("variable `{}` {e}", a.name()))?;
        let (rows, cols) = match size.as_slice() {
            [r, c] => (*r, *c),
            _ => {
                return Err(format!(
                    "variable `{}` is {shape}: only vectors and matrices hold columns",
                    a.name()
                ));
            }
        };
        if values.is_empty() {
            return Err(format!("variable `{}` ({shape}) is empty", a.name()));
        }
        if rows.checked_mul(cols) != Some(values.len()) {
            return Err(format!(
                "variable `{}` is {shape} but holds {} values",
                a.name(),
                values.len()
            ));
        }
        // Column-major: element (r, c) at r + c·rows.
        let column = |c: usize| values[c * rows..(c + 1) * rows].to_vec();
        let row = |r: usize| (0..cols).map(|c| values[r + c * rows]).collect();
        let channels = if rows >= cols {
            (0..cols).map(column).collect()
        } else {
            (0..rows).map(row).collect()
        };
        Ok(Self {
            name: a.name().to_string(),
            shape,
            channels,
        })
    }
}

/// `miCOMPRESSED`: a zlib-compressed element, not padded.
const MI_COMPRESSED: u32 = 15;

/// The file's top-level elements (a tag of type and byte count, then the bytes), as byte
/// ranges: they must tile the file after its 128-byte header. `matfile` stops quietly at a
/// cut-short element, so a file cut short (an interrupted copy) is refused here rather than
/// read without its last variables.
fn elements(bytes: &[u8]) -> Result<Vec<std::ops::Range<usize>>, String> {
    let big_endian = &bytes[126..128] == b"MI";
    let u32_at = |o: usize| {
        let b: [u8; 4] = bytes[o..o + 4].try_into().expect("four bytes");
        if big_endian {
            u32::from_be_bytes(b)
        } else {
            u32::from_le_bytes(b)
        }
    };
    let mut out = Vec::new();
    let mut offset = 128;
    while offset < bytes.len() {
        let left = bytes.len() - offset;
        let k = out.len() + 1;
        let cut = |need: u64| {
            format!(
                "cut short: variable {k} (at byte {offset}) needs {need} bytes, the file has {left}"
            )
        };
        if left < 8 {
            return Err(cut(8));
        }
        let (kind, size) = (u32_at(offset), u64::from(u32_at(offset + 4)));
        let padded = if kind == MI_COMPRESSED {
            size
        } else {
            size.div_ceil(8) * 8
        };
        if 8 + size > left as u64 {
            return Err(cut(8 + padded));
        }
        let end = offset + (8 + padded).min(left as u64) as usize;
        out.push(offset..end);
        offset = end;
    }
    Ok(out)
}

/// The file's variables, each parsed on its own (behind a copy of the header) so that one
/// `matfile` cannot read (a MATLAB object: string, table, datetime…) or that holds no
/// columns (a 3-D array, complex values) only matters when it is asked for. Text, cell and
/// struct variables are skipped by `matfile` and never listed.
/// Unreadable variables: (name when known, why).
type Unreadable = Vec<(Option<String>, String)>;

fn variables(bytes: &[u8]) -> Result<(Vec<Variable>, Unreadable), String> {
    let mut readable = Vec::new();
    let mut unreadable = Vec::new();
    for (k, range) in elements(bytes)?.into_iter().enumerate() {
        let mut one = bytes[..128].to_vec();
        one.extend_from_slice(&bytes[range.clone()]);
        match matfile::MatFile::parse(one.as_slice()) {
            Ok(file) => {
                for a in file.arrays() {
                    match Variable::of(a) {
                        Ok(v) => readable.push(v),
                        Err(reason) => unreadable.push((Some(a.name().to_string()), reason)),
                    }
                }
            }
            Err(e) => unreadable.push((
                None,
                format!(
                    "variable {} (at byte {}) cannot be read ({e}; MATLAB objects such as \
                     string, table or datetime are not read)",
                    k + 1,
                    range.start
                ),
            )),
        }
    }
    Ok((readable, unreadable))
}

/// A file's numeric variables, and those it holds that cannot be read (with why).
struct Contents {
    variables: Vec<Variable>,
    unreadable: Unreadable,
}

impl Contents {
    /// The variables of a level-5 `.mat` file's `bytes`.
    fn of(bytes: &[u8]) -> Result<Self, String> {
        if bytes.len() < 128 || !bytes.starts_with(b"MATLAB 5.0 MAT-file") {
            return Err(
                "not a MATLAB level-5 .mat file (it must start with `MATLAB 5.0 \
                 MAT-file`; MATLAB's -v7.3 HDF5 files are not read: save with -v7)"
                    .into(),
            );
        }
        let (variables, unreadable) = variables(bytes)?;
        Ok(Self {
            variables,
            unreadable,
        })
    }

    /// What the file holds, for messages.
    fn listing(&self) -> String {
        let mut s = if self.variables.is_empty() {
            "it holds no numeric variable".to_string()
        } else {
            let names: Vec<String> = self
                .variables
                .iter()
                .map(|v| format!("{} ({})", v.name, v.shape))
                .collect();
            format!("its numeric variables: {}", names.join(", "))
        };
        if !self.unreadable.is_empty() {
            let why: Vec<&str> = self.unreadable.iter().map(|(_, r)| r.as_str()).collect();
            s += &format!("; not read: {}", why.join("; "));
        }
        s
    }

    fn only_matrix(&self) -> Result<&Variable, String> {
        let matrices: Vec<&Variable> = self
            .variables
            .iter()
            .filter(|v| v.channels.len() >= 2)
            .collect();
        match matrices.as_slice() {
            [m] => Ok(m),
            [] => Err(format!(
                "no matrix of two or more columns to read by column number; name the \
                 variables with option `time` and option `angle` ({})",
                self.listing()
            )),
            _ => Err(format!(
                "several matrices; name one, e.g. option `angle` {}:2 ({})",
                matrices[0].name,
                self.listing()
            )),
        }
    }

    fn find(&self, option: &str, name: &str) -> Result<&Variable, String> {
        self.variables
            .iter()
            .find(|v| v.name == name)
            .ok_or_else(|| {
                match self
                    .unreadable
                    .iter()
                    .find(|(n, _)| n.as_deref() == Some(name))
                {
                    Some((_, why)) => format!("{option}: {why}"),
                    None => format!(
                        "{option}: no numeric variable `{name}` ({}; text, cell and struct \
                     variables are not read)",
                        self.listing()
                    ),
                }
            })
    }

    /// The column `text` names (see [`Source`]) and where it came from; `option` names it in
    /// errors.
    fn column(&self, option: &str, text: &str) -> Result<(String, Vec<f64>), String> {
        match parse_source(option, text)? {
            Source::Variable(name) => {
                let v = self.find(option, name)?;
                match v.channels.as_slice() {
                    [c] => Ok((name.to_string(), c.clone())),
                    _ => Err(format!(
                        "{option}: variable `{name}` is a {} matrix; name one of its {} \
                         columns, e.g. {option} {name}:1",
                        v.shape,
                        v.channels.len()
                    )),
                }
            }
            Source::Column(name, k) => {
                let v = match name {
                    Some(name) => self.find(option, name)?,
                    None => self.only_matrix().map_err(|e| format!("{option}: {e}"))?,
                };
                v.channels
                    .get(k - 1)
                    .map(|c| (format!("{}:{k}", v.name), c.clone()))
                    .ok_or_else(|| {
                        format!(
                            "{option}: variable `{}` ({}) has {} columns, not {k}",
                            v.name,
                            v.shape,
                            v.channels.len()
                        )
                    })
            }
        }
    }
}

/// The columns of a `.mat` file's `bytes` that `requests` name, each `(option, source)` (a
/// vector `VAR`, a column `VAR:K`, or column `K` of the file's only matrix; `option` names
/// it in errors), with where each came from: e.g. a stimulator's log beside the trial.
pub fn read_columns(
    bytes: &[u8],
    path: &Path,
    requests: &[(&str, &str)],
) -> Result<Vec<(String, Vec<f64>)>, ImportError> {
    let content = |reason: String| ImportError::Content {
        path: path.to_path_buf(),
        reason,
    };
    let contents = Contents::of(bytes).map_err(content)?;
    requests
        .iter()
        .map(|(option, text)| contents.column(option, text).map_err(content))
        .collect()
}

/// Reads a `.mat` file's `bytes` into a trial (see the module docs); `path` names it in errors.
pub fn read_mat(bytes: &[u8], path: &Path, options: &ImportOptions) -> Result<Trial, ImportError> {
    let content = |reason: String| ImportError::Content {
        path: path.to_path_buf(),
        reason,
    };
    let contents = Contents::of(bytes).map_err(content)?;
    let read = |option: &str, text: &str| contents.column(option, text);
    let (time_name, time_s) = read(
        if options.time.is_some() {
            "option `time`"
        } else {
            "option `time` (default 1)"
        },
        options.time.as_deref().unwrap_or("1"),
    )
    .map_err(content)?;
    let (angle_name, angle_deg) = read(
        if options.angle.is_some() {
            "option `angle`"
        } else {
            "option `angle` (default 2)"
        },
        options.angle.as_deref().unwrap_or("2"),
    )
    .map_err(content)?;
    let pulsewidth = options
        .pulsewidth
        .as_deref()
        .map(|p| read("option `pulsewidth`", p))
        .transpose()
        .map_err(content)?;
    let mut comments = vec![format!("time={time_name}"), format!("angle={angle_name}")];
    if let Some((name, _)) = &pulsewidth {
        comments.push(format!("pulsewidth={name}"));
    }
    Columns {
        comments,
        time_s,
        angle_source: angle_name,
        angle: angle_deg,
        pulsewidth_us: pulsewidth.map(|(_, v)| v),
    }
    .into_trial(path, options)
}
