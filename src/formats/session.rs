//! Session files (TOML; SPEC §4.5, project extension): one subject's trials in time order,
//! minutes apart, so that a fit can carry the muscle's fatigue from one trial to the next.
//!
//! ```toml
//! subject = "S1"                    # optional, for the record
//! [[trial]]
//! name = "pendulum"                 # optional: the file's stem
//! kind = "pendulum"                 # pendulum | fes
//! role = "fit"                      # fit | validate | history (stimulation, not scored)
//! file = "pendulum-train.csv"       # any format `fesknee import` reads; relative to this file
//! start_s = 0.0                     # seconds into the session, or start_clock = "10:32:05.5"
//! [[trial]]
//! kind = "fes"
//! role = "fit"
//! file = "recruitment.mat"
//! programme = "recruitment-programme.csv"   # default: the trial's pulsewidth_us column;
//!                                           # its times on the trial file's clock (a history
//!                                           # entry's from its first row)
//! start_s = 60.0
//! import = { angle = "imu:2", time = "imu:1", pulsewidth = "pw", angle_from = "horizontal" }
//! # or the stimulator's log in the trial's own .mat file (a pulse counts where the current
//! # is above 0): programme = "recruitment.mat" and
//! # programme_import = { time = "stim:5", pulsewidth = "stim:3", current = "stim:1" }
//! # a C3D trial: import = { angle = "LKneeAngles:X", angle_from = "horizontal", flexion_positive = true }
//! ```
//!
//! Checked field by field on load, each error naming the file and `trial[i].field`: every
//! trial file and programme exists and reads; trials are in time order and do not overlap
//! (a trial lasts from its start to its last sample, a history entry as long as its
//! programme); a history entry is stimulation only (a programme, no file needed); a pendulum
//! test has no programme; an FES trial's programme file delivers a pulse while the trial runs
//! (both on the trial file's clock, whose first sample is the trial's zero).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::formats::import::{
    AngleFrom, FileKind, ImportError, ImportOptions, LogColumns, load_log, load_trial,
};
use crate::formats::stimulation::{LogColumn, PulseTrain, StimulationError};
use crate::formats::trial::Trial;
pub use crate::formats::trial::{Kind, Role};

/// A session file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: cannot write: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a session file: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: {field}: {reason}")]
    Field {
        path: PathBuf,
        field: String,
        reason: String,
    },
    #[error("{path}: {field}: {source}")]
    Trial {
        path: PathBuf,
        field: String,
        source: ImportError,
    },
    #[error("{path}: {field}: {source}")]
    Programme {
        path: PathBuf,
        field: String,
        source: StimulationError,
    },
}

/// The import options of one trial, as the CLI names them.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImportEntry {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pulsewidth: Option<String>,
    /// A C3D analog channel holding the angle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub analog: Option<String>,
    /// `vertical` (default) or `horizontal`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_from: Option<String>,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub flexion_positive: bool,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub radians: bool,
}

/// One `[[trial]]` of the file, as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialEntry {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    pub kind: Kind,
    pub role: Role,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<PathBuf>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub programme: Option<PathBuf>,
    /// The columns of a `.mat` programme.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub programme_import: Option<LogColumns>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start_clock: Option<String>,
    #[serde(default, skip_serializing_if = "is_default")]
    pub import: ImportEntry,
}

fn is_default(i: &ImportEntry) -> bool {
    *i == ImportEntry::default()
}

/// The file as written.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub subject: Option<String>,
    #[serde(default)]
    pub trial: Vec<TrialEntry>,
}

/// One trial of a loaded session.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionTrial {
    pub name: String,
    pub kind: Kind,
    pub role: Role,
    /// Seconds from the session's start (the first trial's clock time with `start_clock`).
    pub start_s: f64,
    /// The measured trial (a history entry may have none).
    pub trial: Option<Trial>,
    /// The delivered programme of an FES trial: the file's, or the trial's column held.
    pub programme: Option<PulseTrain>,
    /// Where the trial and programme came from, for records.
    pub source: String,
}

impl SessionTrial {
    /// How long the trial lasts (s): to its last sample, or its programme's end.
    pub fn duration_s(&self) -> f64 {
        match &self.trial {
            Some(t) => t.time_s.last().copied().unwrap_or(0.0) - t.time_s[0],
            None => self.programme.as_ref().map_or(0.0, PulseTrain::duration),
        }
    }

    /// When it ends (s from the session's start).
    pub fn end_s(&self) -> f64 {
        self.start_s + self.duration_s()
    }
}

/// A loaded, checked session.
#[derive(Debug, Clone, PartialEq)]
pub struct Session {
    pub path: PathBuf,
    pub subject: Option<String>,
    pub trials: Vec<SessionTrial>,
}

/// Longest session (s): a day.
const MAX_SESSION_S: f64 = 86_400.0;

/// `HH:MM:SS[.fff]` as seconds after midnight.
fn clock_seconds(text: &str) -> Option<f64> {
    let parts: Vec<&str> = text.trim().split(':').collect();
    let [h, m, s] = parts.as_slice() else {
        return None;
    };
    let h: u32 = h.parse().ok()?;
    let m: u32 = m.parse().ok()?;
    let s: f64 = s.parse().ok()?;
    (h < 24 && m < 60 && (0.0..60.0).contains(&s)).then(|| f64::from(h * 3600 + m * 60) + s)
}

impl ImportEntry {
    fn options(&self, field: impl Fn(&str) -> String) -> Result<ImportOptions, (String, String)> {
        let angle_from = match self.angle_from.as_deref() {
            None | Some("vertical") => AngleFrom::Vertical,
            Some("horizontal") => AngleFrom::Horizontal,
            Some(other) => {
                return Err((
                    field("import.angle_from"),
                    format!("must be `vertical` or `horizontal`, got `{other}`"),
                ));
            }
        };
        Ok(ImportOptions {
            angle: self.angle.clone(),
            time: self.time.clone(),
            pulsewidth: self.pulsewidth.clone(),
            analog: self.analog.clone(),
            angle_from,
            flexion_positive: self.flexion_positive,
            radians: self.radians,
        })
    }
}

impl TrialEntry {
    /// Seconds from the session's start: `start_s`, or `start_clock` from the first trial's
    /// clock time (`clock_zero`); `clocks`: the session gives clock times.
    fn start_seconds(
        &self,
        field: impl Fn(&str) -> String,
        clocks: bool,
        clock_zero: &mut Option<f64>,
    ) -> Result<f64, (String, String)> {
        match (self.start_s, &self.start_clock) {
            (Some(_), Some(_)) => Err((
                field("start_s"),
                "give start_s or start_clock, not both".into(),
            )),
            (None, None) => Err((
                field("start_s"),
                "missing: the trial's start in the session (start_s = seconds, or start_clock = \"HH:MM:SS\")".into(),
            )),
            (Some(_), None) if clocks => Err((
                field("start_s"),
                "the other trials give start_clock: use one form for every trial".into(),
            )),
            (Some(s), None) if !(s.is_finite() && (0.0..=MAX_SESSION_S).contains(&s)) => Err((
                field("start_s"),
                format!("must be in [0, {MAX_SESSION_S}] s, got {s}"),
            )),
            (Some(s), None) => Ok(s),
            (None, Some(clock)) => {
                let c = clock_seconds(clock).ok_or_else(|| {
                    (
                        field("start_clock"),
                        format!("must be a clock time HH:MM:SS[.fff], got `{clock}`"),
                    )
                })?;
                Ok(c - *clock_zero.get_or_insert(c))
            }
        }
    }

    /// What each kind and role needs: a history is a programme, a fitted or validated trial
    /// its file, a pendulum test no programme.
    fn check_role(&self, field: impl Fn(&str) -> String) -> Result<(), (String, String)> {
        match (self.kind, self.role) {
            (Kind::Pendulum, Role::History) => Err((
                field("role"),
                "a pendulum test is not stimulated: it cannot be history (fit or validate)".into(),
            )),
            (Kind::Pendulum, _) if self.programme.is_some() => Err((
                field("programme"),
                "a pendulum test is not stimulated: remove the programme".into(),
            )),
            (_, Role::History) if self.programme.is_none() => Err((
                field("programme"),
                "missing: a history entry is the stimulation the muscle received".into(),
            )),
            (_, Role::Fit | Role::Validate) if self.file.is_none() => Err((
                field("file"),
                "missing: a trial that is fitted or validated needs its measured file".into(),
            )),
            _ => Ok(()),
        }
    }
}

impl Session {
    pub fn load(path: &Path) -> Result<Self, SessionError> {
        let text = std::fs::read_to_string(path).map_err(|source| SessionError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses and checks a session file's TOML; its trial files are read relative to `path`'s
    /// folder.
    pub fn parse(text: &str, path: &Path) -> Result<Self, SessionError> {
        let file: SessionFile = toml::from_str(text).map_err(|e| SessionError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let invalid = |(field, reason): (String, String)| SessionError::Field {
            path: path.to_path_buf(),
            field,
            reason,
        };
        if file.trial.is_empty() {
            return Err(invalid((
                "trial".into(),
                "no [[trial]]: a session lists at least one trial".into(),
            )));
        }
        let clocks = file
            .trial
            .iter()
            .filter(|t| t.start_clock.is_some())
            .count();
        let mut clock_zero = None;
        let mut trials: Vec<SessionTrial> = Vec::with_capacity(file.trial.len());
        for (i, entry) in file.trial.iter().enumerate() {
            let field = |name: &str| format!("trial[{i}].{name}");
            let start_s = entry
                .start_seconds(field, clocks > 0, &mut clock_zero)
                .map_err(invalid)?;
            let name = entry
                .name
                .clone()
                .or_else(|| {
                    entry
                        .file
                        .as_ref()
                        .and_then(|f| f.file_stem())
                        .map(|s| s.to_string_lossy().into_owned())
                })
                .unwrap_or_else(|| format!("trial {i}"));
            if name.trim().is_empty() {
                return Err(invalid((field("name"), "must not be empty".into())));
            }
            if let Some(j) = trials.iter().position(|t| t.name == name) {
                return Err(invalid((
                    field("name"),
                    format!("`{name}` is also trial[{j}]'s name: names must be unique"),
                )));
            }
            entry.check_role(field).map_err(invalid)?;
            let options = entry.import.options(field).map_err(invalid)?;
            let trial = match &entry.file {
                Some(f) => {
                    let p = dir.join(f);
                    if !p.is_file() {
                        return Err(invalid((
                            field("file"),
                            format!("{} does not exist", p.display()),
                        )));
                    }
                    Some(
                        load_trial(&p, &options).map_err(|source| SessionError::Trial {
                            path: path.to_path_buf(),
                            field: field("file"),
                            source,
                        })?,
                    )
                }
                None => None,
            };
            let programme = match (&entry.programme, &trial) {
                (Some(f), _) => {
                    let p = dir.join(f);
                    if !p.is_file() {
                        return Err(invalid((
                            field("programme"),
                            format!("{} does not exist", p.display()),
                        )));
                    }
                    let t0 = trial.as_ref().map(Trial::start_s);
                    let programme = match (&entry.programme_import, FileKind::of(&p)) {
                        (Some(columns), FileKind::Matlab) => {
                            read_mat_programme((path, &p), columns, t0, &field)?
                        }
                        (None, FileKind::Matlab) => {
                            return Err(invalid((
                                field("programme_import"),
                                "missing: a .mat programme names its stimulator log's columns, \
                                 programme_import = { time = \"VAR:K\", pulsewidth = \"VAR:K\", \
                                 current = \"VAR:K\" } (current optional)"
                                    .into(),
                            )));
                        }
                        (Some(_), _) => {
                            return Err(invalid((
                                field("programme_import"),
                                "only for a .mat programme: a CSV programme's columns are \
                                 time_s and pulsewidth_us"
                                    .into(),
                            )));
                        }
                        (None, _) => match t0 {
                            Some(t0) => PulseTrain::load_csv_from(&p, t0),
                            None => PulseTrain::load_log(&p),
                        }
                        .map_err(|source| SessionError::Programme {
                            path: path.to_path_buf(),
                            field: field("programme"),
                            source,
                        })?,
                    };
                    if let Some(t) = &trial {
                        check_overlap(&programme, t)
                            .map_err(|m| invalid((field("programme"), m)))?;
                    }
                    Some(programme)
                }
                (None, _) if entry.programme_import.is_some() => {
                    return Err(invalid((
                        field("programme_import"),
                        "there is no programme: give the .mat file it reads, programme = \"….mat\"".into(),
                    )));
                }
                (None, Some(t)) if entry.kind == Kind::Fes => {
                    Some(PulseTrain::of_trial(t).ok_or_else(|| {
                        invalid((
                            field("programme"),
                            "missing: the FES trial has no pulsewidth_us column; give the delivered programme".into(),
                        ))
                    })?)
                }
                _ => None,
            };
            let source = [&entry.file, &entry.programme]
                .iter()
                .filter_map(|f| f.as_ref().map(|f| dir.join(f).display().to_string()))
                .collect::<Vec<_>>()
                .join(" + ");
            let this = SessionTrial {
                name,
                kind: entry.kind,
                role: entry.role,
                start_s,
                trial,
                programme,
                source,
            };
            if let Some((j, prev)) = trials.iter().enumerate().next_back() {
                let what = if entry.start_clock.is_some() {
                    "start_clock"
                } else {
                    "start_s"
                };
                if this.start_s < prev.start_s {
                    return Err(invalid((
                        field(what),
                        format!(
                            "out of time order: starts at {} s, before trial[{j}] (`{}`, {} s); list the trials in the order they ran",
                            this.start_s, prev.name, prev.start_s
                        ),
                    )));
                }
                if this.start_s < prev.end_s() {
                    return Err(invalid((
                        field(what),
                        format!(
                            "overlaps trial[{j}] (`{}`, {} s to {} s): it starts at {} s",
                            prev.name,
                            prev.start_s,
                            prev.end_s(),
                            this.start_s
                        ),
                    )));
                }
            }
            trials.push(this);
        }
        Ok(Self {
            path: path.to_path_buf(),
            subject: file.subject,
            trials,
        })
    }

    /// The trials of one role, in time order, with their index in the session.
    pub fn with_role(&self, role: Role) -> impl Iterator<Item = (usize, &SessionTrial)> {
        self.trials
            .iter()
            .enumerate()
            .filter(move |(_, t)| t.role == role)
    }
}

impl SessionFile {
    pub fn to_toml(&self) -> String {
        format!(
            "# fesknee session (SPEC §4.5): the trials in time order\n{}",
            toml::to_string(self).expect("sessions serialise")
        )
    }

    pub fn save(&self, path: &Path) -> Result<(), SessionError> {
        std::fs::write(path, self.to_toml()).map_err(|source| SessionError::Write {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// The programme of the stimulator log that `columns` name in the `.mat` file `programme`,
/// from `t0` on its clock (`None`: its first sample). A file that cannot be read as asked is
/// refused naming `trial[i].programme`, a log that is not a programme naming
/// `trial[i].programme_import.<column>` (`field`); `session` is the session file.
fn read_mat_programme(
    (session, programme): (&Path, &Path),
    columns: &LogColumns,
    t0: Option<f64>,
    field: &impl Fn(&str) -> String,
) -> Result<PulseTrain, SessionError> {
    let options = [LogColumn::Time, LogColumn::Pulsewidth, LogColumn::Current]
        .map(|c| format!("programme_import.{}", c.name()));
    let file =
        load_log(programme, columns, options.each_ref().map(String::as_str)).map_err(|source| {
            SessionError::Trial {
                path: session.to_path_buf(),
                field: field("programme"),
                source,
            }
        })?;
    PulseTrain::from_log(&file.log(), t0).map_err(|(column, reason)| SessionError::Field {
        path: session.to_path_buf(),
        field: field(&format!("programme_import.{}", column.name())),
        reason: format!(
            "`{}` of {}: {reason}",
            file.source(column),
            programme.display()
        ),
    })
}

/// A programme file and its trial's samples are on one clock: it must deliver a pulse while
/// the trial runs.
fn check_overlap(programme: &PulseTrain, trial: &Trial) -> Result<(), String> {
    let t0 = trial.start_s();
    let end = trial.time_s.last().copied().unwrap_or(t0);
    // On the trial file's clock, to the millisecond.
    let clock = |t: f64| ((t0 + t) * 1e3).round() / 1e3;
    match programme.first_pulse_s() {
        Some(first) if t0 + first <= end => Ok(()),
        first => Err(format!(
            "delivers no pulse while the trial runs ({t0} s to {end} s on the trial file's clock{}): a programme's time_s is read on its trial file's clock",
            first.map_or(String::new(), |f| format!(
                ", its first pulse at {} s",
                clock(f)
            ))
        )),
    }
}
