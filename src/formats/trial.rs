//! Trial files (SPEC §6): what a goniometer recorded, generated here or brought from a laboratory.
//!
//! ```text
//! # protocol=pendulum
//! time_s,knee_angle_deg[,pulsewidth_us]
//! 0.00,70.12
//! ```

use crate::formats::csv_table::{CsvTable, LineError};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// A trial file that cannot be used, with the line (1-based) and the reason.
#[derive(Debug, thiserror::Error)]
pub enum TrialError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}:{line}: {reason}")]
    Invalid {
        path: PathBuf,
        line: usize,
        reason: String,
    },
    #[error("{path}: cannot write: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

impl TrialError {
    /// The reason of an [`TrialError::Invalid`] (for tests and messages).
    pub fn reason(&self) -> Option<&str> {
        match self {
            TrialError::Invalid { reason, .. } => Some(reason),
            _ => None,
        }
    }

    pub fn line(&self) -> Option<usize> {
        match self {
            TrialError::Invalid { line, .. } => Some(*line),
            _ => None,
        }
    }
}

pub const TIME: &str = "time_s";
pub const ANGLE: &str = "knee_angle_deg";
pub const PULSEWIDTH: &str = "pulsewidth_us";

/// Which test a trial is (a session's entry, SPEC §4.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    Pendulum,
    Fes,
}

/// What a trial is for in a session.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// Fitted on (jointly with the session's other fitting trials).
    Fit,
    /// Predicted and scored, not fitted.
    Validate,
    /// Stimulation the muscle received, not scored (its fatigue counts).
    History,
}

/// A measured trial: sample times, knee angles and (FES trials) pulsewidths.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trial {
    /// Comment lines without the leading `#`, in file order (`key=value` lines are metadata).
    pub comments: Vec<String>,
    pub time_s: Vec<f64>,
    pub knee_angle_deg: Vec<f64>,
    pub pulsewidth_us: Option<Vec<f64>>,
}

/// Arrays that do not make a trial: the column, the sample (0-based) and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{column}{}: {reason}", .index.map_or(String::new(), |i| format!("[{i}]")))]
pub struct ArrayError {
    /// [`TIME`], [`ANGLE`] or [`PULSEWIDTH`].
    pub column: &'static str,
    pub index: Option<usize>,
    pub reason: String,
}

impl Trial {
    /// A trial from arrays held in memory, checked as a trial file's rows are: the same
    /// length, at least one sample, times finite and increasing over at most
    /// [`MAX_DURATION_S`], angles finite within ±180°, pulsewidths within 0–500 µs.
    pub fn from_arrays(
        time_s: Vec<f64>,
        knee_angle_deg: Vec<f64>,
        pulsewidth_us: Option<Vec<f64>>,
    ) -> Result<Self, ArrayError> {
        let error = |column, index, reason: String| ArrayError {
            column,
            index,
            reason,
        };
        if time_s.is_empty() {
            return Err(error(TIME, None, "no samples".into()));
        }
        for (column, len) in [(ANGLE, knee_angle_deg.len())]
            .into_iter()
            .chain(pulsewidth_us.as_ref().map(|p| (PULSEWIDTH, p.len())))
        {
            if len != time_s.len() {
                let n = time_s.len();
                return Err(error(
                    column,
                    None,
                    format!("{len} samples, {TIME} has {n}"),
                ));
            }
        }
        for (i, &t) in time_s.iter().enumerate() {
            if !t.is_finite() {
                return Err(error(TIME, Some(i), format!("{t} is not a finite time")));
            }
            if i > 0 && t <= time_s[i - 1] {
                let prev = time_s[i - 1];
                return Err(error(
                    TIME,
                    Some(i),
                    format!("{t} does not increase (previous {prev})"),
                ));
            }
            if t - time_s[0] > MAX_DURATION_S {
                let reason = format!("{t} is more than {MAX_DURATION_S} s after the first sample");
                return Err(error(TIME, Some(i), reason));
            }
        }
        if let Some(i) = knee_angle_deg
            .iter()
            .position(|a| !a.is_finite() || a.abs() > 180.0)
        {
            let a = knee_angle_deg[i];
            return Err(error(
                ANGLE,
                Some(i),
                format!("{a} is not a finite angle within ±180°"),
            ));
        }
        if let Some(pw) = &pulsewidth_us
            && let Some(i) = pw.iter().position(|p| !(0.0..=500.0).contains(p))
        {
            let p = pw[i];
            return Err(error(
                PULSEWIDTH,
                Some(i),
                format!("{p} is outside 0–500 µs"),
            ));
        }
        Ok(Self {
            time_s,
            knee_angle_deg,
            pulsewidth_us,
            ..Default::default()
        })
    }
}

impl Trial {
    /// The value of metadata comment `key=value`, if present.
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.comments.iter().find_map(|c| {
            let (k, v) = c.split_once('=')?;
            (k.trim() == key).then(|| v.trim())
        })
    }

    /// Adds or replaces metadata `key=value`.
    pub fn set_meta(&mut self, key: &str, value: impl std::fmt::Display) {
        let line = format!("{key}={value}");
        match self
            .comments
            .iter_mut()
            .find(|c| c.split_once('=').is_some_and(|(k, _)| k.trim() == key))
        {
            Some(c) => *c = line,
            None => self.comments.push(line),
        }
    }

    pub fn len(&self) -> usize {
        self.time_s.len()
    }

    /// The time of the first sample (s), the trial's zero (0 without samples); a programme
    /// file logged with the trial is read on this clock.
    pub fn start_s(&self) -> f64 {
        self.time_s.first().copied().unwrap_or(0.0)
    }

    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }

    pub fn load(path: &Path) -> Result<Self, TrialError> {
        let text = std::fs::read_to_string(path).map_err(|source| TrialError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses trial CSV; `path` labels errors. Columns other than time, angle and pulsewidth
    /// (a lab's marker or hip channel) are ignored; their names are kept in a comment.
    pub fn parse(text: &str, path: &Path) -> Result<Self, TrialError> {
        let invalid = |(line, reason): LineError| TrialError::Invalid {
            path: path.to_path_buf(),
            line,
            reason,
        };
        let table = CsvTable::parse(text).map_err(invalid)?;
        let t_col = table.required(TIME).map_err(invalid)?;
        let a_col = table.required(ANGLE).map_err(invalid)?;
        let pw_col = table.column(PULSEWIDTH).map_err(invalid)?;
        let mut trial = Trial {
            comments: table.comments.clone(),
            pulsewidth_us: pw_col.map(|_| Vec::with_capacity(table.rows.len())),
            ..Trial::default()
        };
        let ignored: Vec<&str> = table
            .header
            .iter()
            .filter(|h| ![TIME, ANGLE, PULSEWIDTH].contains(&h.as_str()))
            .map(String::as_str)
            .collect();
        if !ignored.is_empty() {
            trial.set_meta("ignored_columns", ignored.join(" "));
        }
        let width = table.header.len();
        for row in &table.rows {
            if row.fields.len() != width {
                return Err(invalid((
                    row.line,
                    format!("expected {width} values, found {}", row.fields.len()),
                )));
            }
            let t = row.number(t_col, TIME).map_err(invalid)?;
            if let Some(&prev) = trial.time_s.last()
                && t <= prev
            {
                return Err(invalid((
                    row.line,
                    format!("{TIME}: {t} does not increase (previous {prev})"),
                )));
            }
            if let Some(&first) = trial.time_s.first()
                && t - first > MAX_DURATION_S
            {
                return Err(invalid((
                    row.line,
                    format!(
                        "{TIME}: {} is more than {MAX_DURATION_S} s after the first sample ({first})",
                        row.text(t_col)
                    ),
                )));
            }
            let a = row.number(a_col, ANGLE).map_err(invalid)?;
            if a.abs() > 180.0 {
                return Err(invalid((
                    row.line,
                    format!("{ANGLE}: {} is outside ±180°", row.text(a_col)),
                )));
            }
            if let (Some(c), Some(pws)) = (pw_col, trial.pulsewidth_us.as_mut()) {
                let pw = row.number(c, PULSEWIDTH).map_err(invalid)?;
                if !(0.0..=500.0).contains(&pw) {
                    return Err(invalid((
                        row.line,
                        format!("{PULSEWIDTH}: {} is outside 0–500 µs", row.text(c)),
                    )));
                }
                pws.push(pw);
            }
            trial.time_s.push(t);
            trial.knee_angle_deg.push(a);
        }
        if trial.time_s.is_empty() {
            return Err(invalid((table.last_line, "no data rows".into())));
        }
        Ok(trial)
    }

    /// The CSV text: comments, header, rows. Each value is written as it is held (in its
    /// shortest exact form, to 9 decimals at most), so a trial keeps its source's precision: a
    /// goniometer's 0.01° (`experiment`), a lab file's 4 decimals (`import`).
    pub fn to_csv(&self) -> String {
        let mut out = String::with_capacity(24 * (self.len() + 4));
        for c in &self.comments {
            let _ = writeln!(out, "# {c}");
        }
        match &self.pulsewidth_us {
            Some(_) => {
                let _ = writeln!(out, "{TIME},{ANGLE},{PULSEWIDTH}");
            }
            None => {
                let _ = writeln!(out, "{TIME},{ANGLE}");
            }
        }
        for i in 0..self.len() {
            let _ = write!(
                out,
                "{},{}",
                fmt_number(self.time_s[i]),
                fmt_number(self.knee_angle_deg[i])
            );
            if let Some(pw) = &self.pulsewidth_us {
                let _ = write!(out, ",{}", fmt_number(pw[i]));
            }
            out.push('\n');
        }
        out
    }

    pub fn save(&self, path: &Path) -> Result<(), TrialError> {
        std::fs::write(path, self.to_csv()).map_err(|source| TrialError::Write {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// `x` in its shortest exact form (`0.05`, `12`, `77.6544`), or rounded to 9 decimals when
/// that is longer: below any instrument's resolution, it drops the last bits of arithmetic
/// (`90 − 23.4561` is `66.54390000000001` in binary floating point).
fn fmt_number(x: f64) -> String {
    let s = x.to_string();
    match s.split_once('.') {
        Some((_, decimals)) if decimals.len() > 9 => {
            let s = format!("{x:.9}");
            let s = s.trim_end_matches('0').trim_end_matches('.');
            if s == "-0" { "0".into() } else { s.into() }
        }
        _ if x == 0.0 => "0".into(),
        _ => s,
    }
}

/// Longest simulated or measured record (s): an hour, a long laboratory session (3.6 million
/// steps of a 1 ms plant). Experiments, scenes, trials and programmes beyond it are refused.
pub const MAX_DURATION_S: f64 = 3600.0;

/// Linear interpolation of `(xs, ys)` at sorted `at`; `xs` is increasing.
pub fn interpolate(xs: &[f64], ys: &[f64], at: &[f64]) -> Vec<f64> {
    let mut j = 0;
    at.iter()
        .map(|&x| {
            while j + 2 < xs.len() && xs[j + 1] < x {
                j += 1;
            }
            if xs.len() < 2 || x <= xs[0] {
                return ys[0];
            }
            let (x0, x1) = (xs[j], xs[j + 1]);
            if x >= x1 {
                return ys[j + 1];
            }
            let w = (x - x0) / (x1 - x0);
            ys[j] + w * (ys[j + 1] - ys[j])
        })
        .collect()
}

/// Zero-order hold: `ys` at the last `xs` not after `t` (the first value before the record).
pub fn interpolate_step(xs: &[f64], ys: &[f64], t: f64) -> f64 {
    let i = xs.partition_point(|&x| x <= t + 1e-12);
    ys[i.saturating_sub(1)]
}
