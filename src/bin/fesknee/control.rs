//! `fesknee control`: design a controller on the identified model, run it on a plant.

use anyhow::{Context, Result, bail};
use std::path::Path;

use fesknee::control::{self, ControllerKind, Design, OnlineGoniometer, Score, Task};
use fesknee::dynamics::LegGeometry;
use fesknee::engine::LegModel;
use fesknee::model::ModelFile;
use fesknee::optim::Progress;
use fesknee::subject::Subject;

use crate::args::{ControlArgs, ControllerArg};

/// Generations of `--tune` (8 candidates each).
const TUNE_GENERATIONS: usize = 60;

pub fn cmd_control(a: &ControlArgs) -> Result<()> {
    let (min, max) = (
        1.0 / fesknee::stimulation::PULSE_RATE_HZ,
        fesknee::sim::MAX_DURATION_S,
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
    let kind = match a.controller {
        ControllerArg::Pid => ControllerKind::Pid,
        ControllerArg::Fuzzy => ControllerKind::Fuzzy,
        ControllerArg::Ffpid => ControllerKind::FfPid,
    };
    let leg = LegModel::load(&a.urdf)?;
    let stepping = fesknee::experiment::STEPPING;
    let model = ModelFile::load(&a.model)?;
    let design_plant = control::model_plant(&model, &leg, stepping)?;
    let design_rest = design_plant.rest_deg;
    let mut plant = match &a.truth {
        Some(s) => {
            let mut truth = Subject::load(s)?;
            if a.fatigue {
                control::with_fatigue(&mut truth)
                    .map_err(|e| anyhow::anyhow!("{}: {e}", s.display()))?;
            }
            control::truth_plant(&truth, &leg, stepping)?
        }
        None => design_plant,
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
    let task = Task::parse(&a.task, plant.rest_deg, a.duration)?;
    let run = control::run(
        &mut plant.leg,
        &mut plant.moments,
        design.stimulator(&model, task)?.as_mut(),
        &task,
        &mut OnlineGoniometer::new(a.noise_deg, a.seed),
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
        println!("{}", serde_json::to_string_pretty(&score)?);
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
    let mut rec = fesknee::record::Recorder::create(path)?;
    rec.control_run(run, geometry)?;
    rec.finish()?;
    Ok(())
}

#[cfg(not(feature = "record"))]
fn record(_: &Path, _: &control::ControlRun, _: Option<&LegGeometry>) -> Result<()> {
    bail!("this build has no recordings: rebuild with the `record` feature (on by default)")
}
