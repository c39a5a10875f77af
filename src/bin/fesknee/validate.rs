//! `fesknee validate`: a model's score on one trial, calibrated on its start (`--calibrate`),
//! or on every scored trial of a session (`--session`, as `fit session` scores them).

use crate::args::LegFiles;
use anyhow::{Context, Result};
use fesknee::engine::LegModel;
use fesknee::formats::stimulation::PulseTrain;
use fesknee::model::ModelFile;
use fesknee::model::subject::Subject;
use std::path::Path;

pub fn cmd_validate(
    model: &Path,
    (data, options): (&Path, &fesknee::formats::import::ImportOptions),
    stimulation: Option<&Path>,
    files: &LegFiles,
    json: bool,
) -> Result<()> {
    use fesknee::identify::validate::{Protocol, validate_model};
    let (file, trial, programme, subject, leg) =
        validation_inputs(model, (data, options), stimulation, files)?;
    let v = validate_model(&file, &trial, programme, &subject, leg)
        .with_context(|| format!("validating {} on {}", model.display(), data.display()))?;
    if json {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        let start = match v.protocol {
            Protocol::Pendulum => "release",
            Protocol::Fes => "from rest at",
        };
        println!(
            "{} on {}: {}, max error {:.3}°, {start} {:.2}°",
            model.display(),
            data.display(),
            v.mse_text(),
            v.max_error_deg,
            v.start_deg
        );
    }
    Ok(())
}

/// What `validate` reads: the model, the trial, its programme (if given), subject and leg.
fn validation_inputs(
    model: &Path,
    (data, options): (&Path, &fesknee::formats::import::ImportOptions),
    stimulation: Option<&Path>,
    files: &LegFiles,
) -> Result<(
    ModelFile,
    fesknee::formats::trial::Trial,
    Option<PulseTrain>,
    Subject,
    LegModel,
)> {
    let file = ModelFile::load(model)?;
    let trial = fesknee::formats::import::load_trial(data, options)?;
    let programme = PulseTrain::load_for(stimulation, &trial)?;
    Ok((
        file,
        trial,
        programme,
        Subject::load(&files.subject)?,
        LegModel::load(&files.urdf)?,
    ))
}

pub fn cmd_calibrate(
    model: &Path,
    (data, options): (&Path, &fesknee::formats::import::ImportOptions),
    stimulation: Option<&Path>,
    probe_s: f64,
    files: &LegFiles,
    json: bool,
) -> Result<()> {
    let (file, trial, programme, subject, leg) =
        validation_inputs(model, (data, options), stimulation, files)?;
    let c =
        fesknee::identify::calibrate::calibrate(&file, &trial, programme, probe_s, &subject, leg)
            .with_context(|| format!("calibrating {} on {}", model.display(), data.display()))?;
    if json {
        println!("{}", serde_json::to_string_pretty(&c)?);
    } else {
        println!("{} on {}, {}", model.display(), data.display(), c.summary());
    }
    if let Some(w) = c.state.bound_warning() {
        eprintln!("warning: {w}");
    }
    Ok(())
}

/// A session's trial scores as a Markdown table.
pub fn print_scores(scores: &[fesknee::model::TrialScore]) {
    println!(
        "| trial | kind | role | start (s) | fitness at start | sensor offset (°) | MSE (deg²) | noise floor (deg²) | max error (°) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for s in scores {
        println!(
            "| {} | {:?} | {:?} | {:.0} | {:.3} | {} | {:.4} | {} | {:.2} |",
            s.name,
            s.kind,
            s.role,
            s.start_s,
            s.fitness_start,
            s.offset_deg.map_or("–".into(), |o| format!("{o:+.2}")),
            s.mse,
            s.noise_floor
                .map_or("–".into(), fesknee::identify::noise_floor::text),
            s.max_error_deg
        );
    }
}

/// `validate --session`: every scored trial of a session under a model, the fitness walked
/// through the session with the model's fatigue; with `calibrate`, its validation FES
/// trials calibrated on their first seconds instead.
pub fn cmd_validate_session(
    model: &Path,
    session: &Path,
    (offsets, calibrate): (bool, Option<f64>),
    files: &LegFiles,
    json: bool,
) -> Result<()> {
    let file = ModelFile::load(model)?;
    let subject = Subject::load(&files.subject)?;
    let leg = LegModel::load(&files.urdf)?;
    let session_file = fesknee::formats::session::Session::load(session)?;
    let context = || format!("scoring {} on {}", model.display(), session.display());
    match calibrate {
        None => {
            let scores =
                fesknee::identify::session::score(&file, &session_file, offsets, &subject, &leg)
                    .with_context(context)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&scores)?);
            } else {
                print_scores(&scores);
            }
        }
        Some(probe_s) => {
            let calibrated = fesknee::identify::session::calibrate(
                &file,
                &session_file,
                probe_s,
                offsets,
                (&subject, &leg),
            )
            .with_context(context)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&calibrated)?);
            } else {
                print_calibrations(&calibrated, probe_s);
            }
            for (t, w) in calibrated
                .iter()
                .filter_map(|t| Some((&t.name, t.calibration.state.bound_warning()?)))
            {
                eprintln!("warning: trial `{t}`: {w}");
            }
        }
    }
    for w in fesknee::identify::session::warnings(&file) {
        eprintln!("warning: {w}");
    }
    Ok(())
}

/// A session's calibrated validation trials as a Markdown table.
fn print_calibrations(calibrated: &[fesknee::identify::session::TrialCalibration], probe_s: f64) {
    println!(
        "| trial | start (s) | fitness: expected → calibrated | sensor offset (°): expected → calibrated | fatigue fitted on the probe | probe MSE (deg²) | rest (t > {probe_s} s) MSE uncalibrated (deg²) | calibrated (deg²) | noise floor (deg²) | max error uncalibrated / calibrated (°) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for t in calibrated {
        let (state, rest) = (&t.calibration.state, &t.calibration.rest);
        let fatigue: Vec<String> = [
            state.min_fitness.map(|f| format!("f_min {f:.3}")),
            state.fatigue_time_s.map(|s| format!("T_fat {s:.1} s")),
        ]
        .into_iter()
        .flatten()
        .collect();
        println!(
            "| {} | {:.0} | {:.3} → {:.3} | {:+.2} → {:+.2} | {} | {:.4} | {:.4} | {:.4} | {} | {:.2} / {:.2} |",
            t.name,
            t.start_s,
            t.expected.fitness,
            state.fitness,
            t.expected.offset_deg,
            state.offset_deg,
            if fatigue.is_empty() {
                "–".to_string()
            } else {
                fatigue.join(", ")
            },
            state.probe_mse,
            t.uncalibrated_rest.mse,
            rest.mse,
            rest.noise_floor
                .map_or("–".into(), fesknee::identify::noise_floor::text),
            t.uncalibrated_rest.max_error_deg,
            rest.max_error_deg
        );
    }
}
