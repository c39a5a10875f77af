//! Designs every controller on the default pipeline's identified model and tries it on S1's
//! truth plant (issue 13): for each controller (PID, fuzzy PD, inverse-model feedforward + PID)
//! and task (step, sine, chirp, hold), the gains are tuned on the model only (CMA-ES, 60
//! generations × 8, over 3 noise realisations, seeded), then run on the model, on the truth
//! plant, and on the truth plant with muscle fatigue. Prints the model-vs-plant table.
//!
//! Run after the pipeline: `cargo run --release -- pipeline`, then
//! `cargo run --release --example control_design [MODEL.json]` (default `out/model.json`;
//! about 17 minutes on 2 cores).

use std::path::Path;

use anyhow::{Context, Result};
use fesknee::control::{self, ControllerKind, Design, OnlineGoniometer, Score, Task, Tuning};
use fesknee::engine::LegModel;
use fesknee::model::ModelFile;
use fesknee::model::subject::Subject;

const TASKS: [(&str, f64); 4] = [
    ("step:45", 10.0),
    ("sine:0.2:20:60", 20.0),
    ("chirp:0.13:0.4:20:60", 40.0),
    ("hold:60", 20.0),
];
const NOISE: (f64, u64) = (1.0, 1);

fn main() -> Result<()> {
    let path = std::env::args().nth(1).unwrap_or("out/model.json".into());
    let model = ModelFile::load(Path::new(&path))
        .with_context(|| "run `cargo run --release -- pipeline` first")?;
    let leg = LegModel::load(Path::new("urdf/leg.urdf"))?;
    let truth = Subject::load(Path::new("scenes/subjects/s1-truth.toml"))?;
    let mut tired = truth.clone();
    control::with_fatigue(&mut tired).map_err(anyhow::Error::msg)?;
    let stepping = fesknee::sim::truth::STEPPING;
    println!(
        "| controller | task | model RMS ° | truth RMS ° | truth max ° | overshoot % | settling s | lag s | mean PW µs | truth + fatigue RMS ° |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for kind in ControllerKind::ALL {
        for (text, duration) in TASKS {
            let model_rest = control::model_plant(&model, &leg, stepping)?.rest_deg;
            let design_task = Task::parse(text, model_rest, duration)?;
            let tuning = Tuning::new(
                &model,
                &leg,
                stepping,
                design_task,
                duration,
                NOISE,
                Design::default_for(kind),
            );
            let quiet = &mut |_: &fesknee::optim::GenerationStats| {};
            let design = tuning.tune(60, 1, quiet)?;
            let on_model = tuning.rms(design)?;
            let evaluate = |subject: &Subject| -> Result<Score> {
                let mut plant = control::truth_plant(subject, &leg, stepping)?;
                let task = Task::parse(text, plant.rest_deg, duration)?;
                let run = control::run(
                    &mut plant.leg,
                    &mut plant.moments,
                    design.stimulator(&model, task)?.as_mut(),
                    &task,
                    &mut OnlineGoniometer::new(NOISE.0, NOISE.1),
                    duration,
                )?;
                Ok(Score::of(&run, &task))
            };
            let (s, f) = (evaluate(&truth)?, evaluate(&tired)?);
            let opt = |v: Option<f64>, digits: usize| {
                v.map_or("–".to_string(), |x| format!("{x:.digits$}"))
            };
            println!(
                "| {} | {text} | {on_model:.2} | {:.2} | {:.2} | {} | {} | {} | {:.0} | {:.2} |",
                kind.name(),
                s.rms_deg,
                s.max_error_deg,
                opt(s.overshoot_pct, 1),
                match s.settling_s {
                    Some(t) if t.is_infinite() => "not settled".to_string(),
                    t => opt(t, 2),
                },
                opt(s.lag_s, 2),
                s.mean_pulsewidth_us,
                f.rms_deg
            );
        }
    }
    Ok(())
}
