//! OpenSim motion files (`.mot`, `.sto`), in and out. A header of
//! `key=value` lines ends at `endheader`; then a tab- (or space-) separated table with a `time`
//! column and one column per coordinate. OpenSim's knee coordinate (`knee_angle_r`/`_l`) is
//! 0 at full extension with flexion negative, so the knee angle of SPEC §1 (from the hanging
//! vertical, extension positive) is `θ = 90° + knee_angle`.

use std::fmt::Write as _;
use std::path::Path;

use super::ImportError;
use crate::formats::trial::Trial;

/// The knee coordinates tried, in order, when none is named.
pub const KNEE_COORDINATES: [&str; 2] = ["knee_angle_r", "knee_angle_l"];

/// Reads an OpenSim motion file into a trial: `coordinate` (or the first of
/// [`KNEE_COORDINATES`] present) converted to the knee angle of SPEC §1, in degrees even when
/// the file says `inDegrees=no`. The header lines are kept as metadata, with `source=`.
pub fn read_mot(text: &str, path: &Path, coordinate: Option<&str>) -> Result<Trial, ImportError> {
    let invalid = |line: usize, reason: String| ImportError::Invalid {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let lines: Vec<&str> = text.lines().collect();
    let end = lines
        .iter()
        .position(|l| l.trim() == "endheader")
        .ok_or_else(|| invalid(lines.len().max(1), "no `endheader` line".into()))?;
    let header = &lines[..end];
    let radians = header.iter().any(|l| {
        l.trim()
            .replace(' ', "")
            .eq_ignore_ascii_case("inDegrees=no")
    });
    // The table: the first non-blank line after `endheader` names the columns.
    let mut rows = lines
        .iter()
        .enumerate()
        .skip(end + 1)
        .filter(|(_, l)| !l.trim().is_empty());
    let (names_line, names) = rows
        .next()
        .map(|(i, l)| (i + 1, l.split_whitespace().collect::<Vec<_>>()))
        .ok_or_else(|| invalid(lines.len(), "no column names after `endheader`".into()))?;
    let column = |name: &str| names.iter().position(|n| *n == name);
    let t_col =
        column("time").ok_or_else(|| invalid(names_line, "missing column `time`".into()))?;
    let (name, a_col) = match coordinate {
        Some(c) => (
            c,
            column(c).ok_or_else(|| invalid(names_line, format!("missing column `{c}`")))?,
        ),
        None => KNEE_COORDINATES
            .iter()
            .find_map(|&c| column(c).map(|i| (c, i)))
            .ok_or_else(|| {
                invalid(
                    names_line,
                    format!(
                        "no knee coordinate ({}); name one with option `angle`",
                        KNEE_COORDINATES.join(", ")
                    ),
                )
            })?,
    };
    // Our trial CSV, then the trial reader's checks (increasing time, ±180°, an hour at most).
    let mut csv = String::new();
    for h in header.iter().filter(|h| !h.trim().is_empty()) {
        let _ = writeln!(csv, "# {}", h.trim());
    }
    let _ = writeln!(csv, "# source={}", path.display());
    let _ = writeln!(csv, "# coordinate={name}");
    csv.push_str("time_s,knee_angle_deg\n");
    // The motion file's line of each line of `csv`, for the trial reader's messages.
    let mut origin: Vec<usize> = vec![names_line; csv.lines().count()];
    for (i, l) in rows {
        let fields: Vec<&str> = l.split_whitespace().collect();
        if fields.len() != names.len() {
            return Err(invalid(
                i + 1,
                format!("expected {} values, found {}", names.len(), fields.len()),
            ));
        }
        let number = |c: usize, what: &str| match fields[c].parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(invalid(
                i + 1,
                format!("{what}: `{}` is not a finite number", fields[c]),
            )),
        };
        let t = number(t_col, "time")?;
        let q = number(a_col, name)?;
        let q_deg = if radians { q.to_degrees() } else { q };
        let _ = writeln!(csv, "{t},{}", 90.0 + q_deg);
        origin.push(i + 1);
    }
    Trial::parse(&csv, path).map_err(|e| match e {
        crate::formats::trial::TrialError::Invalid { line, reason, .. } => invalid(
            origin
                .get(line.saturating_sub(1))
                .copied()
                .unwrap_or(names_line),
            reason.replace("knee_angle_deg", &format!("{name} + 90°")),
        ),
        other => ImportError::Csv(other),
    })
}

/// Reads a motion file from disk (see [`read_mot`]).
pub fn load_mot(path: &Path, coordinate: Option<&str>) -> Result<Trial, ImportError> {
    let text = std::fs::read_to_string(path).map_err(|source| ImportError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_mot(&text, path, coordinate)
}

/// A trial as an OpenSim motion file with one coordinate, `knee_angle_r` (deg, flexion
/// negative), so a trajectory loads in OpenSim beside a gait model.
pub fn to_mot(trial: &Trial, name: &str) -> String {
    let mut s = format!(
        "{name}\nversion=1\nnRows={}\nnColumns=2\ninDegrees=yes\nendheader\ntime\tknee_angle_r\n",
        trial.len()
    );
    for (t, a) in trial.time_s.iter().zip(&trial.knee_angle_deg) {
        let _ = writeln!(s, "{t}\t{}", a - 90.0);
    }
    s
}
