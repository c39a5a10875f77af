//! Timings for `fesknee bench` (measured, never asserted in tests).

use std::time::Instant;

use crate::engine::{EngineLeg, LegBatch, LegModel, LegSetup, Stepping, UrdfError};
use crate::experiment::{ExperimentError, Goniometer, Pendulum};
use crate::identify::TrialSeries;
use crate::identify::stage1::{self, Optimizer, PassiveProblem, Stage1Settings};
use crate::moments::MomentSet;
use crate::optim::GenerationStats;
use crate::scene::{Scene, SceneError};
use crate::sim::{Backend, simulate_angles};
use crate::subject::{BodyParams, Subject};

/// One measured figure: a stable `key` for scripts, a description, the value and its unit.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Timing {
    pub key: String,
    pub what: String,
    pub value: f64,
    pub unit: &'static str,
}

fn timing(what: impl Into<String>, value: f64, unit: &'static str) -> Timing {
    let what = what.into();
    let key = what
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '_'
            }
        })
        .collect::<String>()
        .split('_')
        .filter(|w| !w.is_empty())
        .collect::<Vec<_>>()
        .join("_");
    Timing {
        key,
        what,
        value,
        unit,
    }
}

/// Best of `repeats` wall times of `f` (s).
pub fn best_of(repeats: usize, mut f: impl FnMut()) -> f64 {
    (0..repeats)
        .map(|_| {
            let t0 = Instant::now();
            f();
            t0.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// µs per simulated step of each backend on `scene`, and world construction per evaluation.
pub fn dynamics(scene: &Scene) -> Result<Vec<Timing>, SceneError> {
    let steps = scene.steps();
    let mut out = Vec::new();
    for backend in Backend::ALL {
        // Build once outside the timing to surface errors, then time fresh plants.
        scene.plant(backend)?;
        let seconds = best_of(3, || {
            let mut plant = scene.plant(backend).expect("built above");
            let _ = simulate_angles(plant.as_mut(), &mut scene.moments(), &|_| 0.0, steps);
        });
        out.push(timing(
            format!(
                "{} step (dt {} s, {} substeps)",
                backend.name(),
                scene.file.dt_s,
                scene.file.substeps
            ),
            seconds / steps as f64 * 1e6,
            "µs/step",
        ));
    }
    let body = scene.body;
    let n = 2000;
    let seconds = best_of(3, || {
        for _ in 0..n {
            let leg = EngineLeg::new(&scene.leg, &body, 1.0, 0.0, scene.stepping());
            std::hint::black_box(leg.is_ok());
        }
    });
    out.push(timing(
        "rapier world construction per evaluation",
        seconds / n as f64 * 1e6,
        "µs",
    ));
    Ok(out)
}

/// µs per leg-step of rapier legs driven by the fuzzy passive model at the fit's stepping
/// (dt 1 ms, 1 substep): one leg per world, and `n` legs stepped together in one world.
pub fn leg_steps(leg: &LegModel, body: &BodyParams) -> Vec<Timing> {
    use crate::moments::fuzzy::{MfShape, PassiveModel};
    let passive = PassiveModel::regular(MfShape::Tri, 1.0 / 70.0, 1.0 / 300.0, 10.0, 0.9);
    let stepping = Stepping {
        dt: 0.001,
        substeps: 1,
    };
    let steps = 4000;
    let mut out = Vec::new();
    for n in [1, 4, 10, 16] {
        let legs = || {
            (0..n)
                .map(|i| LegSetup {
                    body: *body,
                    moments: MomentSet::new(vec![Box::new(
                        passive.moment().expect("regular model"),
                    )]),
                    theta0: (60.0 + i as f64).to_radians(),
                    omega0: 0.0,
                })
                .collect()
        };
        let seconds = best_of(5, || {
            let mut batch = LegBatch::new(leg, stepping, legs()).expect("the leg builds");
            for _ in 0..steps {
                batch.step(0.0);
            }
            std::hint::black_box(batch.angle(0));
        });
        out.push(timing(
            format!("rapier leg-step, {n} leg(s) per world (dt 1 ms, 1 substep, fuzzy passive)"),
            seconds / (n * steps) as f64 * 1e6,
            "µs/leg-step",
        ));
    }
    out
}

/// The default pendulum trial (SPEC §4.4: 70°, 12 s, σ = 1°, seed 1) of the truth subject.
pub fn default_trial(truth: &Subject, leg: &LegModel) -> Result<TrialSeries, ExperimentError> {
    let traj = Pendulum::default().simulate(truth, leg)?;
    Ok(TrialSeries::of(
        &Goniometer::default().measure(&traj, false),
    ))
}

/// Evaluations per second of the stage-1 objective on `trial` at dt 1 ms (all threads), a
/// generation of 40 candidates around the start at a time.
pub fn evaluations_per_second(
    trial: &TrialSeries,
    subject: &Subject,
    leg: &LegModel,
) -> Result<Timing, UrdfError> {
    use crate::optim::{MeanSquare, Problem};
    let settings = Stage1Settings::defaults(Optimizer::CmaesLm, 1);
    let problem = PassiveProblem::for_settings(trial.clone(), subject, leg.clone(), &settings)?;
    let start = problem.start_at(subject, 8.0);
    let xs: Vec<Vec<f64>> = (0..40)
        .map(|i| {
            let mut x = start.clone();
            x[5 + i % 70] *= 1.0 + 1e-3 * i as f64;
            x
        })
        .collect();
    let seconds = best_of(3, || {
        std::hint::black_box(MeanSquare(&problem).objectives(&xs));
    });
    Ok(timing(
        format!(
            "stage-1 evaluations on the default 12 s trial at dt 1 ms ({} threads)",
            rayon::current_num_threads()
        ),
        xs.len() as f64 / seconds,
        "evaluations/s",
    ))
}

/// Wall time of the default stage-1 fit on `trial` (seed 1), and its training MSE.
pub fn default_fit(
    trial: &TrialSeries,
    subject: &Subject,
    leg: &LegModel,
) -> Result<[Timing; 2], UrdfError> {
    let settings = Stage1Settings::defaults(Optimizer::CmaesLm, 1);
    let started = Instant::now();
    let problem = PassiveProblem::for_settings(trial.clone(), subject, leg.clone(), &settings)?;
    let (_, outcome) = stage1::fit(
        &problem,
        subject,
        &settings,
        None,
        &mut |_: &GenerationStats| {},
    )
    .expect("no checkpoint, nothing to fail");
    Ok([
        timing(
            "default stage-1 fit (cmaes-lm) on the default trial, wall time",
            started.elapsed().as_secs_f64(),
            "s",
        ),
        timing("default stage-1 fit, training MSE", outcome.best_f, "deg²"),
    ])
}

/// ns per evaluation of the 25-rule passive model and the 125- and 625-rule active models
/// (min/max; 625 rules also with product inference, the default active model's).
pub fn fuzzy() -> Vec<Timing> {
    use crate::fuzzy::Inference;
    use crate::moments::fuzzy::{ActiveModel, MfShape, PassiveModel, RuleBase};
    let n = 200_000;
    let passive = PassiveModel::regular(MfShape::Tri, 1.0 / 70.0, 1.0 / 300.0, 10.0, 0.9)
        .moment()
        .expect("regular model");
    let mut out = vec![];
    let seconds = best_of(7, || {
        for i in 0..n {
            let x = (i % 1000) as f64 * 0.14 - 70.0;
            std::hint::black_box(passive.eval_deg(x, x * 3.0));
        }
    });
    out.push(timing(
        "fuzzy passive, 25 rules, 101-point centroid",
        seconds / n as f64 * 1e9,
        "ns/eval",
    ));
    for (base, inference) in [
        (RuleBase::Grid125, Inference::MinMax),
        (RuleBase::Full625, Inference::MinMax),
        (RuleBase::Full625, Inference::Product),
    ] {
        let mut active = ActiveModel::regular(
            base,
            [1.0 / 400.0, 1.0 / 70.0, 1.0 / 300.0, 20.0],
            0.5,
            |t| t[0],
        );
        active.inference = inference;
        let active = active.moment().expect("regular model");
        let seconds = best_of(7, || {
            for i in 0..n {
                let x = (i % 1000) as f64 * 0.14 - 70.0;
                std::hint::black_box(active.eval_units(300.0 + x, x, x * 3.0));
            }
        });
        let operators = match inference {
            Inference::MinMax => "",
            Inference::Product => ", product inference",
        };
        out.push(timing(
            format!("fuzzy active, {} rules{operators}", base.rule_count()),
            seconds / n as f64 * 1e9,
            "ns/eval",
        ));
    }
    out
}

/// GA overhead per generation: population 50, 700 bits (35 genes × 20 bits), a trivial objective.
pub fn ga_overhead() -> Timing {
    use crate::optim::{GaConfig, Gene, Problem, minimise};
    struct Trivial(Vec<Gene>);
    impl Problem for Trivial {
        fn genes(&self) -> &[Gene] {
            &self.0
        }
        fn objective(&self, x: &[f64]) -> f64 {
            x.iter().map(|v| v * v).sum()
        }
    }
    let problem = Trivial(vec![Gene::real(-1.0, 1.0); 35]);
    let config = GaConfig {
        generations: 200,
        bits_per_real: 20,
        ..Default::default()
    };
    let seconds = best_of(3, || {
        let _ = minimise(
            &problem,
            &config,
            &[],
            None,
            &mut |_: &crate::optim::GenerationStats| {},
        );
    });
    timing(
        "GA overhead, population 50, 700 bits",
        seconds / 200.0 * 1e6,
        "µs/generation",
    )
}

/// Reading a one-hour 20 Hz FES trial (72 001 rows).
pub fn trial_read() -> Timing {
    use crate::trial::Trial;
    let n = 72_001;
    let trial = Trial {
        comments: vec!["protocol=fes".into()],
        time_s: (0..n).map(|i| i as f64 / 20.0).collect(),
        knee_angle_deg: (0..n).map(|i| 30.0 * (i as f64 * 0.01).sin()).collect(),
        pulsewidth_us: Some((0..n).map(|i| (i % 500) as f64).collect()),
    };
    let text = trial.to_csv();
    let path = std::path::Path::new("bench.csv");
    let seconds = best_of(3, || {
        std::hint::black_box(Trial::parse(&text, path).expect("valid trial"));
    });
    timing(
        "read a 1-hour 20 Hz trial (72 001 rows)",
        seconds * 1e3,
        "ms",
    )
}
