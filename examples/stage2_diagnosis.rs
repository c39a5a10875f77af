//! Where stage 2's validation error comes from (issue 10): the reference plant's own active
//! moment (SPEC §4.2) on each combination of body (truth or identified) and passive model
//! (truth or identified), simulated on the default FES trials from that combination's rest.
//! Whatever the combination's MSE, no active model on that body and passive part can do
//! better by much. `M_max` is scaled by the best factor in 0.6–1.6, which absorbs the scale
//! the pendulum cannot identify (SPEC §2.1). Then the identified passive moment beside the
//! truth's, at rest and moving.
//!
//! Run after the pipeline: `cargo run --release -- pipeline`, then
//! `cargo run --release --example stage2_diagnosis [OUT_DIR]` (default `out`; about a minute).

use std::path::Path;

use anyhow::{Context, Result};
use fesknee::engine::{LegModel, LegSetup};
use fesknee::formats::stimulation::PulseTrain;
use fesknee::formats::trial::Trial;
use fesknee::identify::TrialSeries;
use fesknee::identify::stage2::ActiveProblem;
use fesknee::model::ModelFile;
use fesknee::model::moments::{KneeMoment, KneeState, MomentSet};
use fesknee::model::subject::{BodyParams, Subject};

/// A passive knee moment, made afresh for each simulation.
type PassiveMaker<'a> = &'a dyn Fn() -> Box<dyn KneeMoment>;

/// MSE (deg²) of the truth's active moment, `M_max` scaled by `gain`, on `body` and `passive`.
fn mse(
    problem: &ActiveProblem,
    (body, passive): (BodyParams, PassiveMaker),
    truth: &Subject,
    gain: f64,
) -> Option<f64> {
    let mut active = truth.active_reference?;
    active.max_moment_nm *= gain;
    let p = passive();
    let at_rest = |theta: f64| {
        p.moment(&KneeState {
            t: 0.0,
            theta,
            omega: 0.0,
            pulsewidth_us: 0.0,
        })
    };
    let near = problem.evaluator.trial.angle_deg[0].to_radians();
    let rest = fesknee::dynamics::RigidShankFoot::new(body).rest_angle(at_rest, near)?;
    let leg = LegSetup {
        body,
        moments: MomentSet::new(vec![passive(), Box::new(active.plant())]),
        theta0: rest,
        omega0: 0.0,
    };
    let predicted = problem.evaluator.predict(leg)?;
    let measured = &problem.evaluator.trial.angle_deg;
    let sum: f64 = predicted
        .iter()
        .zip(measured)
        .map(|(p, m)| (p - m).powi(2))
        .sum();
    Some(sum / measured.len() as f64)
}

fn main() -> Result<()> {
    let out = std::env::args().nth(1).unwrap_or("out".into());
    let at = |name: &str| Path::new(&out).join(name);
    let model = ModelFile::load(&at("model.json"))
        .with_context(|| "run `cargo run --release -- pipeline` first")?;
    let subject = Subject::load(Path::new("scenes/subjects/s1.toml"))?;
    let truth = Subject::load(Path::new("scenes/subjects/s1-truth.toml"))?;
    let leg = LegModel::load(Path::new("urdf/leg.urdf"))?;
    let (Some(body), Some(passive)) = (model.body, model.passive.clone()) else {
        anyhow::bail!("{}: no stage-1 part", at("model.json").display());
    };
    let fuzzy = passive.moment()?;
    let reference = truth
        .passive_reference
        .context("the truth subject has no passive_reference")?;
    let truth_passive = || Box::new(reference) as Box<dyn KneeMoment>;
    let fitted_passive = || Box::new(fuzzy.clone()) as Box<dyn KneeMoment>;
    let combinations: [(&str, BodyParams, PassiveMaker); 4] = [
        ("truth | truth", truth.body(), &truth_passive),
        ("identified | truth", body, &truth_passive),
        ("truth | identified", truth.body(), &fitted_passive),
        ("identified | identified", body, &fitted_passive),
    ];
    println!("The truth's active moment on each body and passive model (MSE, deg²):\n");
    println!("| body | passive | FES training | FES validation |");
    println!("|---|---|---|---|");
    let problems: Vec<ActiveProblem> = ["fes-train", "fes-validation"]
        .iter()
        .map(|name| -> Result<ActiveProblem> {
            let trial = Trial::load(&at(&format!("{name}.csv")))?;
            let programme = PulseTrain::load_csv(&at(&format!("{name}-programme.csv")))?;
            Ok(ActiveProblem::for_model(
                TrialSeries::of(&trial),
                programme,
                &subject,
                leg.clone(),
                &model,
            )?)
        })
        .collect::<Result<_>>()?;
    for (label, body, passive) in combinations {
        let best: Vec<String> = problems
            .iter()
            .map(|p| {
                let (gain, mse) = (0..=40)
                    .map(|k| 0.6 + 0.025 * k as f64)
                    .filter_map(|g| Some((g, mse(p, (body, passive), &truth, g)?)))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap_or((f64::NAN, f64::NAN));
                format!("{mse:.2} (M_max ×{gain:.3})")
            })
            .collect();
        println!("| {label} | {} | {} |", best[0], best[1]);
    }
    println!("\nPassive moment (Nm), truth / identified:\n");
    let velocities = [-40.0, 0.0, 40.0];
    println!("| angle (°) | −40°/s | 0°/s | +40°/s |");
    println!("|---|---|---|---|");
    for angle in [0.0f64, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0] {
        let cells: Vec<String> = velocities
            .iter()
            .map(|&w: &f64| {
                format!(
                    "{:.2} / {:.2}",
                    reference.total(angle.to_radians(), w.to_radians()),
                    fuzzy.eval_deg(angle, w)
                )
            })
            .collect();
        println!("| {angle} | {} |", cells.join(" | "));
    }
    Ok(())
}
