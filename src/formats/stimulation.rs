//! FES pulsewidth programmes (SPEC §4.4): piecewise constant at the 25 Hz pulse rate,
//! 0 or 20–500 µs in 1 µs steps, as the HASOMED stimulator delivers them (002 Table I).

use crate::formats::csv_table::{CsvTable, LineError};
use crate::formats::trial::MAX_DURATION_S;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// A pulsewidth programme file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum StimulationError {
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
    #[error(
        "{path}: a programme file is a CSV (time_s, pulsewidth_us); a stimulator log in a .mat \
         file becomes one with `fesknee import {path} --programme-time VAR:K \
         --programme-pulsewidth VAR:K [--programme-current VAR:K] --out programme.csv` (a \
         session reads the .mat itself, with programme_import)"
    )]
    MatLog { path: PathBuf },
    #[error("{path}:{line}: {reason}")]
    Invalid {
        path: PathBuf,
        line: usize,
        reason: String,
    },
}

/// Pulse rate (Hz).
pub const PULSE_RATE_HZ: f64 = 25.0;
/// Smallest non-zero pulsewidth the stimulator delivers (µs).
pub const MIN_PULSEWIDTH_US: f64 = 20.0;
/// Largest pulsewidth (µs).
pub const MAX_PULSEWIDTH_US: f64 = 500.0;

/// One pulsewidth per pulse; zero before the first and after the last pulse.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct PulseTrain {
    pub pulsewidths_us: Vec<f64>,
}

/// A stimulator's log of one channel, as a lab file holds it ([`PulseTrain::from_log`]):
/// the pulsewidth (µs) at each time (s), and the current (mA) where it is logged.
#[derive(Debug, Clone, Copy)]
pub struct Log<'a> {
    pub times: &'a [f64],
    pub pulsewidths_us: &'a [f64],
    pub currents: Option<&'a [f64]>,
}

/// The column of a [`Log`] an error is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogColumn {
    Time,
    Pulsewidth,
    Current,
}

impl LogColumn {
    /// Its name, as a session's `programme_import` names it.
    pub fn name(self) -> &'static str {
        match self {
            LogColumn::Time => "time",
            LogColumn::Pulsewidth => "pulsewidth",
            LogColumn::Current => "current",
        }
    }
}

impl Log<'_> {
    /// The pulsewidths the log delivered, at increasing times on its clock: each held until
    /// the next sample, and zero where the logged current is not above 0 (a channel switched
    /// off with its pulsewidth still set). A log's times may repeat (the later sample holds,
    /// so the earlier is dropped), not go back. Errors name the column and the sample (from 1).
    pub fn delivered(&self) -> Result<(Vec<f64>, Vec<f64>), (LogColumn, String)> {
        let n = self.times.len();
        if n == 0 {
            return Err((LogColumn::Time, "no samples".into()));
        }
        for (column, len) in [
            (LogColumn::Pulsewidth, Some(self.pulsewidths_us.len())),
            (LogColumn::Current, self.currents.map(<[f64]>::len)),
        ] {
            if let Some(len) = len.filter(|&len| len != n) {
                return Err((column, format!("{len} samples, the time has {n}")));
            }
        }
        let sample = |i: usize| format!("sample {} (time {} s)", i + 1, self.times[i]);
        for (i, &t) in self.times.iter().enumerate() {
            if !t.is_finite() {
                return Err((
                    LogColumn::Time,
                    format!("sample {}: {t} is not finite", i + 1),
                ));
            }
            if i > 0 && t < self.times[i - 1] {
                return Err((
                    LogColumn::Time,
                    format!(
                        "{} is before sample {i} ({} s): a log's times may repeat, not go back",
                        sample(i),
                        self.times[i - 1]
                    ),
                ));
            }
        }
        if let Some(i) =
            (self.pulsewidths_us.iter()).position(|pw| !(0.0..=MAX_PULSEWIDTH_US).contains(pw))
        {
            return Err((
                LogColumn::Pulsewidth,
                format!(
                    "{}: {} µs is outside 0–500 µs",
                    sample(i),
                    self.pulsewidths_us[i]
                ),
            ));
        }
        if let Some(currents) = self.currents
            && let Some(i) = currents.iter().position(|c| !(c.is_finite() && *c >= 0.0))
        {
            return Err((
                LogColumn::Current,
                format!(
                    "{}: {} is not a current (finite, 0 or more; a pulse counts where it is above 0)",
                    sample(i),
                    currents[i]
                ),
            ));
        }
        let (mut times, mut values) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for i in 0..n {
            let on = self.currents.is_none_or(|c| c[i] > 0.0);
            let pw = if on { self.pulsewidths_us[i] } else { 0.0 };
            if times.last() == Some(&self.times[i]) {
                *values.last_mut().expect("a value beside each time") = pw;
            } else {
                times.push(self.times[i]);
                values.push(pw);
            }
        }
        Ok((times, values))
    }

    /// [`Log::delivered`] as a programme CSV on the log's own clock (`time_s,pulsewidth_us`,
    /// every value exact), which [`PulseTrain::load_csv_from`] reads back to the same pulses
    /// as [`PulseTrain::from_log`] on any trial's clock.
    pub fn to_csv(&self, source: &str) -> Result<String, (LogColumn, String)> {
        let (times, values) = self.delivered()?;
        let mut s = format!(
            "# fesknee pulsewidth programme from a stimulator log: {source}\ntime_s,pulsewidth_us\n"
        );
        for (t, pw) in times.iter().zip(&values) {
            s.push_str(&format!("{t},{pw}\n"));
        }
        Ok(s)
    }
}

/// A programme file's checked rows, and the line of the last.
struct Rows {
    times: Vec<f64>,
    values: Vec<f64>,
    last_line: usize,
}

/// What the stimulator can deliver for a requested pulsewidth: whole µs, below 20 → 0, ≤ 500.
pub fn deliverable(pw_us: f64) -> f64 {
    let pw = pw_us.round().clamp(0.0, MAX_PULSEWIDTH_US);
    if pw < MIN_PULSEWIDTH_US { 0.0 } else { pw }
}

impl PulseTrain {
    /// Samples `f(t)` at each pulse time `k / 25 Hz` over `duration_s`, made deliverable.
    pub fn from_fn(duration_s: f64, f: impl Fn(f64) -> f64) -> Self {
        let n = (duration_s * PULSE_RATE_HZ).round() as usize;
        Self {
            pulsewidths_us: (0..n)
                .map(|k| deliverable(f(k as f64 / PULSE_RATE_HZ)))
                .collect(),
        }
    }

    /// After 1 s of rest, one trapezoid per peak (µs): ramp up, hold, ramp down, rest (s).
    fn trapezoids(peaks: &[f64], [up, hold, down, rest]: [f64; 4]) -> Self {
        let rest0 = 1.0;
        let period = up + hold + down + rest;
        let duration = rest0 + period * peaks.len() as f64;
        Self::from_fn(duration, |t| {
            let t = t - rest0;
            if t < 0.0 {
                return 0.0;
            }
            let k = (t / period).floor() as usize;
            let Some(&peak) = peaks.get(k) else {
                return 0.0;
            };
            let u = t - k as f64 * period;
            if u < up {
                peak * u / up
            } else if u < up + hold {
                peak
            } else if u < up + hold + down {
                peak * (1.0 - (u - up - hold) / down)
            } else {
                0.0
            }
        })
    }

    /// The default training input (SPEC §4.4): 1 s rest, then four trapezoids peaking at
    /// 200, 250, 300, 250 µs × `scale` (ramp up 1 s, hold 2 s, ramp down 1 s, rest 3 s).
    pub fn default_training(scale: f64) -> Self {
        let peaks = [200.0, 250.0, 300.0, 250.0].map(|p| p * scale);
        Self::trapezoids(&peaks, [1.0, 2.0, 1.0, 3.0])
    }

    /// [`PulseTrain::default_training`], its 300 µs peak × `scale` within the stimulator's
    /// 500 µs (else the allowed range).
    pub fn checked_training(scale: f64) -> Result<Self, String> {
        let max = MAX_PULSEWIDTH_US / 300.0;
        if !(scale > 0.0 && scale <= max) {
            return Err(format!(
                "scale must be in (0, {max:.3}] (the 300 µs peak within 500 µs), got {scale}"
            ));
        }
        Ok(Self::default_training(scale))
    }

    /// The recruitment curve of SPEC §4.5: after 1 s rest, ten trapezoids peaking at 50, 100,
    /// …, 500 µs (ramp up 1 s, hold 1 s, ramp down 1 s, rest 3 s).
    pub fn recruitment_curve() -> Self {
        let peaks: Vec<f64> = (1..=10).map(|k| 50.0 * k as f64).collect();
        Self::trapezoids(&peaks, [1.0, 1.0, 1.0, 3.0])
    }

    /// This programme, then `next` straight after it.
    pub fn then(mut self, next: &Self) -> Self {
        self.pulsewidths_us.extend(&next.pulsewidths_us);
        self
    }

    /// Reads a programme from a CSV with columns `time_s` and `pulsewidth_us` (others, such as
    /// a trial's `knee_angle_deg`, are ignored): each value holds until the next row; pulses
    /// sample it at 25 Hz up to the last row's time.
    pub fn load_csv(path: &Path) -> Result<Self, StimulationError> {
        Self::load_csv_from(path, 0.0)
    }

    /// [`PulseTrain::load_csv`] on a trial's clock: the file's times are those of the trial
    /// file it was logged with, whose first sample `t0` (s) is the trial's zero, so pulse `k`
    /// is the file's pulsewidth at `t0 + k / 25 Hz`.
    pub fn load_csv_from(path: &Path, t0: f64) -> Result<Self, StimulationError> {
        Self::held(path, Self::read(path)?, t0)
    }

    /// The programme file at `path`, when one is given, on `trial`'s clock.
    pub fn load_for(
        path: Option<&Path>,
        trial: &crate::formats::trial::Trial,
    ) -> Result<Option<Self>, StimulationError> {
        path.map(|p| Self::load_csv_from(p, trial.start_s()))
            .transpose()
    }

    /// A stimulator log with no trial beside it (a session's history entry): its first row is
    /// its zero, whatever clock it was logged on.
    pub fn load_log(path: &Path) -> Result<Self, StimulationError> {
        let rows = Self::read(path)?;
        let t0 = rows.times[0];
        Self::held(path, rows, t0)
    }

    /// The checked rows of the programme CSV at `path`.
    fn read(path: &Path) -> Result<Rows, StimulationError> {
        if crate::formats::import::FileKind::of(path) == crate::formats::import::FileKind::Matlab {
            return Err(StimulationError::MatLog {
                path: path.to_path_buf(),
            });
        }
        let text = std::fs::read_to_string(path).map_err(|source| StimulationError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::rows(&text, path)
    }

    pub fn parse_csv(text: &str, path: &Path) -> Result<Self, StimulationError> {
        Self::held(path, Self::rows(text, path)?, 0.0)
    }

    /// [`PulseTrain::hold_from`] on a file's `rows`, its pulses from `t0` on its clock to its
    /// last row, at most [`MAX_DURATION_S`] after `t0`.
    fn held(path: &Path, rows: Rows, t0: f64) -> Result<Self, StimulationError> {
        let last = rows.times[rows.times.len() - 1];
        Self::check_span(last, t0).map_err(|reason| StimulationError::Invalid {
            path: path.to_path_buf(),
            line: rows.last_line,
            reason: format!("time_s: {reason}"),
        })?;
        Ok(Self::hold_from(&rows.times, &rows.values, t0))
    }

    /// That samples ending at `last_s`, held from `t0` (s) on their clock
    /// ([`PulseTrain::hold_from`]), span at most [`MAX_DURATION_S`]; else why not, for an
    /// error naming the field (a file's `time_s`, Python's `time` array).
    pub fn check_span(last_s: f64, t0: f64) -> Result<(), String> {
        if last_s - t0 > MAX_DURATION_S {
            return Err(format!(
                "{last_s} is more than {MAX_DURATION_S} s after {t0} s, where the pulses start (the trial's first sample on the same clock, or 0 for a programme of its own)"
            ));
        }
        Ok(())
    }

    /// The checked `(time_s, pulsewidth_us)` rows of a programme CSV: times increasing and
    /// within [`MAX_DURATION_S`] of the first, on any clock.
    fn rows(text: &str, path: &Path) -> Result<Rows, StimulationError> {
        let invalid = |(line, reason): LineError| StimulationError::Invalid {
            path: path.to_path_buf(),
            line,
            reason,
        };
        let table = CsvTable::parse(text).map_err(invalid)?;
        let tc = table.required("time_s").map_err(invalid)?;
        let pc = table.required("pulsewidth_us").map_err(invalid)?;
        let (mut times, mut values, mut last_line) = (Vec::new(), Vec::new(), 0);
        for row in &table.rows {
            let time = row.number(tc, "time_s").map_err(invalid)?;
            let pw = row.number(pc, "pulsewidth_us").map_err(invalid)?;
            if times.last().is_some_and(|&prev| time <= prev) {
                return Err(invalid((row.line, "time_s does not increase".into())));
            }
            if let Some(&first) = times.first()
                && time - first > MAX_DURATION_S
            {
                return Err(invalid((
                    row.line,
                    format!(
                        "time_s: {} is more than {MAX_DURATION_S} s after the first row ({first})",
                        row.text(tc)
                    ),
                )));
            }
            if !(0.0..=MAX_PULSEWIDTH_US).contains(&pw) {
                return Err(invalid((
                    row.line,
                    format!("pulsewidth_us: {} is outside 0–500 µs", row.text(pc)),
                )));
            }
            times.push(time);
            values.push(pw);
            last_line = row.line;
        }
        if times.is_empty() {
            return Err(invalid((table.last_line, "no data rows".into())));
        }
        Ok(Rows {
            times,
            values,
            last_line,
        })
    }

    /// The programme a stimulator's `log` delivered ([`Log::delivered`]), its pulses from
    /// `t0` on the log's clock (`None`: its first sample) to its last sample.
    pub fn from_log(log: &Log<'_>, t0: Option<f64>) -> Result<Self, (LogColumn, String)> {
        let (times, values) = log.delivered()?;
        let t0 = t0.unwrap_or(times[0]);
        Self::check_span(times[times.len() - 1], t0).map_err(|reason| (LogColumn::Time, reason))?;
        Ok(Self::hold_from(&times, &values, t0))
    }

    /// The programme of samples `values` at increasing `times` (s), each held until the next
    /// (zero-order hold), sampled at the pulses up to the last time; e.g. a trial's 20 Hz
    /// pulsewidth column.
    pub fn hold(times: &[f64], values: &[f64]) -> Self {
        Self::hold_from(times, values, 0.0)
    }

    /// [`PulseTrain::hold`] with pulse 0 at `t0` on the samples' clock.
    pub fn hold_from(times: &[f64], values: &[f64], t0: f64) -> Self {
        let end = times.last().copied().unwrap_or(0.0) - t0;
        Self::from_fn(end.max(0.0), |t| {
            crate::formats::trial::interpolate_step(times, values, t0 + t)
        })
    }

    /// A trial's `pulsewidth_us` column held between samples (zero-order), times from its
    /// first sample; `None` for a trial without the column.
    pub fn of_trial(trial: &crate::formats::trial::Trial) -> Option<Self> {
        let pw = trial.pulsewidth_us.as_ref()?;
        let t0 = trial.time_s.first().copied().unwrap_or(0.0);
        let times: Vec<f64> = trial.time_s.iter().map(|t| t - t0).collect();
        Some(Self::hold(&times, pw))
    }

    /// The programme as CSV (`time_s,pulsewidth_us`, one row per pulse), the format
    /// [`PulseTrain::load_csv`] reads back exactly.
    pub fn to_csv(&self) -> String {
        let mut s = String::from(
            "# fesknee pulsewidth programme, one row per pulse (25 Hz)\ntime_s,pulsewidth_us\n",
        );
        for (k, pw) in self.pulsewidths_us.iter().enumerate() {
            s.push_str(&format!("{},{pw}\n", k as f64 / PULSE_RATE_HZ));
        }
        // The last pulse holds for one period: a closing row keeps the duration on reading.
        s.push_str(&format!("{},0\n", self.duration()));
        s
    }

    pub fn save(&self, path: &Path) -> Result<(), StimulationError> {
        std::fs::write(path, self.to_csv()).map_err(|source| StimulationError::Write {
            path: path.to_path_buf(),
            source,
        })
    }

    /// When the first pulse above 0 µs starts (s), if there is one.
    pub fn first_pulse_s(&self) -> Option<f64> {
        let k = self.pulsewidths_us.iter().position(|&p| p > 0.0)?;
        Some(k as f64 / PULSE_RATE_HZ)
    }

    /// Duration covered by the pulses (s).
    pub fn duration(&self) -> f64 {
        self.pulsewidths_us.len() as f64 / PULSE_RATE_HZ
    }

    /// Pulsewidth in force at time `t` (s): the last pulse's, held until the next.
    pub fn at(&self, t: f64) -> f64 {
        if t < 0.0 {
            return 0.0;
        }
        // The small offset keeps k/25 Hz itself inside pulse k despite rounding.
        let k = (t * PULSE_RATE_HZ + 1e-9).floor() as usize;
        self.pulsewidths_us.get(k).copied().unwrap_or(0.0)
    }
}
