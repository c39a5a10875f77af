//! Trials from the files labs have, each read by a well-kept crate or a small reader of our
//! own: OpenSim motion files ([`mot`]: `.mot`, `.sto`), MATLAB files ([`mat`]: `.mat`, level
//! 5) and C3D motion capture ([`c3d`], read from the format description: the one Rust
//! reader, `c3dio` 0.8, panics on about 2 % of damaged files). Every import ends in a trial
//! of SPEC §6: the knee angle from the hanging vertical with extension positive (SPEC §1),
//! and the trial reader's checks (time increasing, angles within ±180°, an hour at most).
//! Samples are kept as the file has them, to the file's precision: a trial need not be
//! uniform, so nothing is resampled, and nothing is rounded. A stimulator's log in a `.mat`
//! file ([`load_log`]) becomes a programme (`formats::stimulation::Log`).

pub mod c3d;
pub mod mat;
pub mod mot;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub use mot::{KNEE_COORDINATES, load_mot, read_mot, to_mot};

use serde::{Deserialize, Serialize};

use crate::formats::stimulation::{Log, LogColumn};
use crate::formats::trial::Trial;

#[derive(Debug, thiserror::Error)]
pub enum ImportError {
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
    /// A binary file whose content is not what was asked for (a variable or channel missing,
    /// not numeric, of the wrong shape) or cannot be read as its format.
    #[error("{path}: {reason}")]
    Content { path: PathBuf, reason: String },
    #[error("{path}: {option} does not apply to {kind} files ({reason})")]
    Option {
        path: PathBuf,
        option: &'static str,
        kind: &'static str,
        reason: &'static str,
    },
    #[error(transparent)]
    Csv(#[from] crate::formats::trial::TrialError),
}

/// Where the knee angle of a `.mat` or `.c3d` file is measured from.
#[cfg_attr(feature = "tool", derive(clap::ValueEnum))]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum AngleFrom {
    /// 0° with the shank hanging (SPEC §1).
    #[default]
    Vertical,
    /// 0° with the shank horizontal (full extension when seated): `θ = q + 90°`.
    Horizontal,
}

/// How to read a lab file into a trial. `angle`, `time` and `pulsewidth` name the source of
/// each column in the file's own terms: an OpenSim coordinate (`angle` only); a `.mat`
/// variable (a vector), a column `VAR:K` of a matrix, or a column `K` of the file's only
/// matrix; a C3D point `POINT[:AXIS]` (`angle`) or analog channel (`analog`, `pulsewidth`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ImportOptions {
    pub angle: Option<String>,
    /// A C3D analog channel holding the knee angle (instead of a point's `angle`).
    pub analog: Option<String>,
    pub time: Option<String>,
    pub pulsewidth: Option<String>,
    pub angle_from: AngleFrom,
    /// The file's angle grows with flexion (ours grows with extension).
    pub flexion_positive: bool,
    /// The file's angle is in radians.
    pub radians: bool,
}

impl ImportOptions {
    /// The knee angle of SPEC §1 (deg) from the file's angle `q` (deg, or rad with
    /// `radians`).
    pub fn knee_angle_deg(&self, q: f64) -> f64 {
        let q = if self.radians { q.to_degrees() } else { q };
        let sign = if self.flexion_positive { -1.0 } else { 1.0 };
        let offset = match self.angle_from {
            AngleFrom::Vertical => 0.0,
            AngleFrom::Horizontal => 90.0,
        };
        sign * q + offset
    }

    /// The convention as metadata (`angle_from=…`, `flexion_positive=…`, `angle_unit=…`).
    fn convention(&self) -> [String; 3] {
        [
            format!(
                "angle_from={}",
                match self.angle_from {
                    AngleFrom::Vertical => "vertical",
                    AngleFrom::Horizontal => "horizontal",
                }
            ),
            format!("flexion_positive={}", self.flexion_positive),
            format!("angle_unit={}", if self.radians { "rad" } else { "deg" }),
        ]
    }

    /// Refuses the options a file kind has no use for, naming them and saying why.
    fn only(
        &self,
        path: &Path,
        (kind, reason): (&'static str, &'static str),
        allowed: &[&'static str],
    ) -> Result<(), ImportError> {
        let given = [
            ("option `angle`", self.angle.is_some()),
            ("option `analog`", self.analog.is_some()),
            ("option `time`", self.time.is_some()),
            ("option `pulsewidth`", self.pulsewidth.is_some()),
            (
                "option `angle_from`",
                self.angle_from != AngleFrom::Vertical,
            ),
            ("option `flexion_positive`", self.flexion_positive),
            ("option `radians`", self.radians),
        ];
        match given
            .iter()
            .find(|(name, on)| *on && !allowed.contains(name))
        {
            Some(&(option, _)) => Err(ImportError::Option {
                path: path.to_path_buf(),
                option,
                kind,
                reason,
            }),
            None => Ok(()),
        }
    }
}

/// The kinds of file a trial is read from, by extension (any case).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    TrialCsv,
    Motion,
    Matlab,
    C3d,
}

impl FileKind {
    pub fn of(path: &Path) -> Self {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_lowercase())
            .unwrap_or_default();
        match ext.as_str() {
            "mot" | "sto" => FileKind::Motion,
            "mat" => FileKind::Matlab,
            "c3d" => FileKind::C3d,
            _ => FileKind::TrialCsv,
        }
    }
}

/// Whether `path` names an OpenSim motion file (`.mot`, `.sto`, any case).
pub fn is_motion_file(path: &Path) -> bool {
    FileKind::of(path) == FileKind::Motion
}

/// A trial from a trial CSV or, by its extension, a lab file read with `options`.
pub fn load_trial(path: &Path, options: &ImportOptions) -> Result<Trial, ImportError> {
    match FileKind::of(path) {
        FileKind::TrialCsv => {
            options.only(path, ("trial CSV", "it is already a trial"), &[])?;
            Ok(Trial::load(path)?)
        }
        FileKind::Motion => {
            options.only(
                path,
                (
                    "OpenSim motion",
                    "it holds time and coordinates by name, in OpenSim's convention; option `angle` \
                     names the coordinate",
                ),
                &["option `angle`"],
            )?;
            load_mot(path, options.angle.as_deref())
        }
        FileKind::Matlab => {
            options.only(
                path,
                (
                    "MATLAB",
                    "it holds variables, not channels; option `angle` names the variable or column",
                ),
                &[
                    "option `angle`",
                    "option `time`",
                    "option `pulsewidth`",
                    "option `angle_from`",
                    "option `flexion_positive`",
                    "option `radians`",
                ],
            )?;
            mat::read_mat(&read_bytes(path)?, path, options)
        }
        FileKind::C3d => {
            options.only(
                path,
                (
                    "C3D",
                    "its time comes from the file's point and analog rates",
                ),
                &[
                    "option `angle`",
                    "option `analog`",
                    "option `pulsewidth`",
                    "option `angle_from`",
                    "option `flexion_positive`",
                    "option `radians`",
                ],
            )?;
            c3d::read_c3d(&read_bytes(path)?, path, options)
        }
    }
}

fn read_bytes(path: &Path) -> Result<Vec<u8>, ImportError> {
    std::fs::read(path).map_err(|source| ImportError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Columns read from a binary lab file, before the trial's checks.
pub(crate) struct Columns {
    /// `key=value` metadata: where each column came from.
    pub comments: Vec<String>,
    pub time_s: Vec<f64>,
    /// Where the angle came from (for messages).
    pub angle_source: String,
    /// In the file's convention.
    pub angle: Vec<f64>,
    pub pulsewidth_us: Option<Vec<f64>>,
}

impl Columns {
    /// The trial of SPEC §6, with the trial reader's checks; a failing sample is named by
    /// its index and time.
    pub(crate) fn into_trial(
        self,
        path: &Path,
        options: &ImportOptions,
    ) -> Result<Trial, ImportError> {
        let content = |reason: String| ImportError::Content {
            path: path.to_path_buf(),
            reason,
        };
        let n = self.time_s.len();
        if self.angle.len() != n || self.pulsewidth_us.as_ref().is_some_and(|p| p.len() != n) {
            return Err(content(format!(
                "the columns differ in length (time {n}, angle {}{})",
                self.angle.len(),
                self.pulsewidth_us
                    .as_ref()
                    .map_or(String::new(), |p| format!(", pulsewidth {}", p.len()))
            )));
        }
        let mut csv = String::new();
        let _ = writeln!(csv, "# source={}", path.display());
        for c in self.comments.iter().chain(&options.convention()) {
            let _ = writeln!(csv, "# {c}");
        }
        let header_lines = csv.lines().count() + 1;
        csv.push_str("time_s,knee_angle_deg");
        csv.push_str(if self.pulsewidth_us.is_some() {
            ",pulsewidth_us\n"
        } else {
            "\n"
        });
        for i in 0..n {
            let _ = write!(
                csv,
                "{},{}",
                self.time_s[i],
                options.knee_angle_deg(self.angle[i])
            );
            if let Some(pw) = &self.pulsewidth_us {
                let _ = write!(csv, ",{}", pw[i]);
            }
            csv.push('\n');
        }
        let angle = format!("the knee angle from `{}`", self.angle_source);
        Trial::parse(&csv, path).map_err(|e| match e {
            crate::formats::trial::TrialError::Invalid { line, reason, .. }
                if line > header_lines =>
            {
                let reason = reason.replace(crate::formats::trial::ANGLE, &angle);
                let i = line - header_lines - 1;
                content(format!(
                    "sample {} (time {}): {reason}",
                    i + 1,
                    self.time_s.get(i).copied().unwrap_or(f64::NAN)
                ))
            }
            crate::formats::trial::TrialError::Invalid { reason, .. } => content(reason),
            other => ImportError::Csv(other),
        })
    }
}

/// Where a stimulator's log is in a `.mat` file: the columns of its times (s), pulsewidths
/// (µs) and, optionally, its current (mA; a pulse counts where it is above 0), each named as
/// [`ImportOptions`] names a `.mat` column (a vector `VAR`, column `VAR:K` of a matrix, or
/// column `K` of the file's only matrix). A session's `programme_import`, `import
/// --programme-time … --programme-pulsewidth … [--programme-current …]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogColumns {
    pub time: String,
    pub pulsewidth: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub current: Option<String>,
}

/// A stimulator's log read from a lab file: each column's values and where they came from
/// (`VAR:K`), in [`LogColumn`] order.
#[derive(Debug, Clone)]
pub struct LogFile {
    path: PathBuf,
    /// What the caller calls each column, for errors.
    options: [String; 3],
    columns: Vec<(String, Vec<f64>)>,
}

impl LogFile {
    /// The log, for [`crate::formats::stimulation::PulseTrain::from_log`].
    pub fn log(&self) -> Log<'_> {
        Log {
            times: &self.columns[0].1,
            pulsewidths_us: &self.columns[1].1,
            currents: self.columns.get(2).map(|(_, c)| c.as_slice()),
        }
    }

    /// Where `column` came from in the file (`VAR:K`).
    pub fn source(&self, column: LogColumn) -> &str {
        self.columns
            .get(column as usize)
            .map_or("", |(name, _)| name)
    }

    /// The programme the log delivered as a CSV on its own clock ([`Log::to_csv`]), its
    /// source the file and the columns it came from.
    pub fn programme_csv(&self) -> Result<String, ImportError> {
        let sources: Vec<String> = [LogColumn::Time, LogColumn::Pulsewidth, LogColumn::Current]
            .into_iter()
            .filter(|&c| !self.source(c).is_empty())
            .map(|c| format!("{}={}", c.name(), self.source(c)))
            .collect();
        let source = format!("{} ({})", self.path.display(), sources.join(", "));
        self.log().to_csv(&source).map_err(|e| self.refused(e))
    }

    /// The log refused for `reason` about `column`, naming the file, the column as the caller
    /// calls it and where it came from: `FILE: --programme-time `stim:5`: sample 4 …`.
    pub fn refused(&self, (column, reason): (LogColumn, String)) -> ImportError {
        ImportError::Content {
            path: self.path.clone(),
            reason: format!(
                "{} `{}`: {reason}",
                self.options[column as usize],
                self.source(column)
            ),
        }
    }
}

/// The stimulator log that `columns` name in the `.mat` file at `path`; `options` name the
/// three columns (time, pulsewidth, current) in errors, as the caller calls them.
pub fn load_log(
    path: &Path,
    columns: &LogColumns,
    options: [&str; 3],
) -> Result<LogFile, ImportError> {
    if FileKind::of(path) != FileKind::Matlab {
        return Err(ImportError::Content {
            path: path.to_path_buf(),
            reason: "a stimulator log is read from a MATLAB .mat file (a programme CSV is \
                     read as it is: time_s, pulsewidth_us)"
                .into(),
        });
    }
    let mut requests = vec![
        (options[0], columns.time.as_str()),
        (options[1], columns.pulsewidth.as_str()),
    ];
    if let Some(current) = &columns.current {
        requests.push((options[2], current.as_str()));
    }
    let columns = mat::read_columns(&read_bytes(path)?, path, &requests)?;
    Ok(LogFile {
        path: path.to_path_buf(),
        options: options.map(String::from),
        columns,
    })
}
