//! `fesknee control`: design a controller on the identified model, run it on a plant.

use anyhow::{Context, Result, bail};
use std::path::Path;

use fesknee::control::{self, ControllerKind, Design, OnlineGoniometer, Score, Task};
use fesknee::dynamics::LegGeometry;
use fesknee::engine::LegModel;
use fesknee::formats::stimulation::PulseTrain;
use fesknee::model::ModelFile;
use fesknee::model::subject::Subject;
use fesknee::optim::Progress;

use crate::args::ControlArgs;

/// Generations of `--tune` (8 candidates each).
const TUNE_GENERATIONS: usize = 60;

pub fn cmd_control(a: &ControlArgs) -> Result<()> {
    let (min, max) = (
        1.0 / fesknee::formats::stimulation::PULSE_RATE_HZ,
        fesknee::formats::trial::MAX_DURATION_S,
    );
    if !(a.duration >= min && a.duration <= max) {
        bail!(
            "--duration must be in [{min}, {max}] s (at least one pulse), got {}",
            a.duration
        );
    }
    if !(0.0..=10.0).contains(&a.noise_deg) {
        bail!("--noise-deg must be in [0, 10]°, got {}", a.noise_deg);
    }
    let kind = a.controller;
    if !(0.05..=1.0).contains(&a.plant_fitness) {
        bail!(
            "--plant-fitness must be in [0.05, 1], got {}",
            a.plant_fitness
        );
    }
    if !(-15.0..=15.0).contains(&a.sensor_offset) {
        bail!(
            "--sensor-offset must be in [-15, 15]°, got {}",
            a.sensor_offset
        );
    }
    if a.truth.is_some() && !a.fatigue && a.plant_fitness != 1.0 {
        bail!(
            "--plant-fitness needs --fatigue on a truth plant: without it its muscle stays fresh"
        );
    }
    let probe = match a.calibrate {
        Some(s) if !(1.0..=600.0).contains(&s) => {
            bail!("--calibrate must be in [1, 600] s, got {s}")
        }
        Some(s) => Some(match &a.probe {
            Some(p) => {
                let file = PulseTrain::load_csv(p)?;
                PulseTrain::from_fn(s, |t| file.at(t))
            }
            None => control::probe_programme(s).with_context(|| {
                format!("--calibrate {s}: the built-in probe needs at least 8 s (one trapezoid); give a longer one or --probe")
            })?,
        }),
        None => None,
    };
    let leg = LegModel::load(&a.files.urdf)?;
    let stepping = fesknee::sim::truth::STEPPING;
    let model = ModelFile::load(&a.model)?;
    let design_rest = control::model_plant(&model, &leg, stepping)?.rest_deg;
    let mut plant = match &a.truth {
        Some(s) => {
            let mut truth = Subject::load(s)?;
            if a.fatigue {
                control::with_fatigue(&mut truth)
                    .map_err(|e| anyhow::anyhow!("{}: {e}", s.display()))?;
            }
            control::truth_plant_at(&truth, &leg, stepping, a.plant_fitness)?
        }
        None => control::model_plant_at(&model, &leg, stepping, a.plant_fitness)?,
    };
    let mut design = match a.gains.as_deref().filter(|p| !a.tune || p.exists()) {
        Some(p) => read_gains(kind, p)?,
        None => Design::default_for(kind),
    };
    if a.tune {
        // Always on the model (a step from the model's own rest): the plant only evaluates.
        let task = Task::parse(&a.task, design_rest, a.duration)?;
        let tuning = control::Tuning::new(
            &model,
            &leg,
            stepping,
            task,
            a.duration,
            (a.noise_deg, a.seed),
            design,
        );
        let before = tuning.cost(design)?;
        let mut progress = Progress::new(TUNE_GENERATIONS, "tuning on the model");
        design = tuning.tune(TUNE_GENERATIONS, a.seed, &mut progress)?;
        progress.finish();
        eprintln!(
            "tuned on the model: {}; cost (RMS °, with a step's penalties) {before:.2} → {:.2}",
            design.describe(),
            tuning.cost(design)?
        );
        if let Some(p) = &a.gains {
            std::fs::write(p, design.to_json())
                .with_context(|| format!("cannot write {}", p.display()))?;
            eprintln!("wrote {}", p.display());
        }
    }
    let mut goniometer = OnlineGoniometer::new(a.noise_deg, a.seed).with_offset(a.sensor_offset);
    let calibration = match probe {
        Some(probe) => {
            let subject = Subject::load(&a.files.subject)?;
            let c =
                control::calibrate(&mut plant, &model, (&subject, &leg), probe, &mut goniometer)
                    .context("calibrating before control")?;
            eprintln!(
                "calibrated on a {} s probe: {} (probe MSE {:.3} deg²); the task runs after it",
                c.probe.duration(),
                c.state.summary(),
                c.state.probe_mse
            );
            if let Some(w) = c.state.bound_warning() {
                eprintln!("warning: {w}");
            }
            Some(c)
        }
        None => None,
    };
    let task = Task::parse(&a.task, plant.rest_deg, a.duration)?;
    let mut stimulator = match &calibration {
        Some(c) => design.calibrated_stimulator(&model, task, c)?,
        None => design.stimulator(&model, task)?,
    };
    let run = control::run(
        &mut plant.leg,
        &mut plant.moments,
        stimulator.as_mut(),
        &task,
        &mut goniometer,
        a.duration,
    )?;
    let score = Score::of(&run, &task);
    if let Some(p) = &a.out {
        std::fs::write(p, run.to_csv()).with_context(|| format!("cannot write {}", p.display()))?;
    }
    if let Some(p) = &a.record {
        // The leg drawn with the plant's segments: the truth subject's, else the model's.
        let geometry = match &a.truth {
            Some(s) => Some(LegGeometry::of(&Subject::load(s)?)),
            None => model.segments.as_ref().map(LegGeometry::of_segments),
        };
        record(p, &run, geometry.as_ref())?;
        eprintln!("recorded {}", p.display());
    }
    if a.json {
        let json = match &calibration {
            Some(c) => serde_json::to_string_pretty(&serde_json::json!({
                "score": score,
                "calibration": c.state,
            }))?,
            None => serde_json::to_string_pretty(&score)?,
        };
        println!("{json}");
    } else {
        println!("{}", score.summary());
    }
    Ok(())
}

fn read_gains(kind: ControllerKind, p: &Path) -> Result<Design> {
    let text =
        std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?;
    Design::from_json(kind, &text)
        .map_err(|e| anyhow::anyhow!("{}: not {} gains: {e}", p.display(), kind.name()))
}

#[cfg(feature = "record")]
fn record(path: &Path, run: &control::ControlRun, geometry: Option<&LegGeometry>) -> Result<()> {
    Ok(fesknee::apps::recordings::control_run(path, run, geometry)?)
}

#[cfg(not(feature = "record"))]
fn record(_: &Path, _: &control::ControlRun, _: Option<&LegGeometry>) -> Result<()> {
    bail!("this build has no recordings: rebuild with the `record` feature (on by default)")
}
