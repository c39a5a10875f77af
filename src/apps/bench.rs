//! Timings for `fesknee bench` (measured, never asserted in tests).

use std::time::Instant;

use crate::apps::experiment::{ExperimentError, Goniometer, Pendulum};
use crate::engine::{EngineLeg, LegBatch, LegModel, LegSetup, Stepping, UrdfError};
use crate::identify::TrialSeries;
use crate::identify::stage1::{self, Optimizer, PassiveProblem, Stage1Settings};
use crate::model::moments::MomentSet;
use crate::model::subject::{BodyParams, Subject};
use crate::optim::GenerationStats;
use crate::sim::scene::{Scene, SceneError};
use crate::sim::{Backend, Unstimulated, run, simulate_angles};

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
    use crate::model::moments::fuzzy::{MfShape, PassiveModel};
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
            let _ = run(&mut batch, &mut Unstimulated, &mut (), steps);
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
    use crate::model::moments::fuzzy::{ActiveModel, MfShape, PassiveModel, RuleBase};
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
    use crate::formats::trial::Trial;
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

/// A programme of `seconds` s: ten trapezoid bursts peaking at 140…500 µs, each ramping up
/// for 1 s after 1 s of rest, holding 2 s, ramping down 1 s, then resting (a recruitment
/// curve stretched over the trial).
fn bursts(seconds: f64) -> crate::formats::stimulation::PulseTrain {
    let period = seconds / 10.0;
    crate::formats::stimulation::PulseTrain::from_fn(seconds, |t| {
        let k = (t / period).floor().min(9.0);
        let peak = 140.0 + 40.0 * k;
        match t - k * period {
            u if u < 1.0 => 0.0,
            u if u < 2.0 => peak * (u - 1.0),
            u if u < 4.0 => peak,
            u if u < 5.0 => peak * (5.0 - u),
            _ => 0.0,
        }
    })
}

/// The session of the speed figures, written to `dir` from `truth` (its muscle tiring) at a
/// 200 Hz goniometer: a pendulum test and 90 s of bursts to fit on, then three minutes of
/// validation trials 10, 15 and 20 min in.
fn speed_session(
    truth: &Subject,
    leg: &LegModel,
    dir: &std::path::Path,
) -> Result<std::path::PathBuf, ExperimentError> {
    use crate::apps::experiment::{Fes, PlannedTrial, SessionPlan, SessionTest};
    use crate::formats::session::Role;
    let fes = |programme| SessionTest::Fes(Fes { programme });
    let trial = |name: &str, test, start_s, role| PlannedTrial {
        name: name.into(),
        test,
        start_s,
        role,
    };
    let mut trials = vec![
        trial(
            "pendulum",
            SessionTest::Pendulum(Pendulum::default()),
            0.0,
            Role::Fit,
        ),
        trial("bursts-90s", fes(bursts(90.0)), 60.0, Role::Fit),
    ];
    for (i, minutes) in [10.0, 15.0, 20.0].into_iter().enumerate() {
        trials.push(trial(
            &format!("validation-{}", i + 1),
            fes(bursts(60.0)),
            60.0 * minutes,
            Role::Validate,
        ));
    }
    let goniometer = Goniometer {
        rate_hz: 200.0,
        ..Default::default()
    };
    Ok(SessionPlan { trials }
        .write(truth, leg, &goniometer, dir)?
        .0)
}

/// Why the session figures could not be measured.
#[derive(Debug, thiserror::Error)]
pub enum SessionBenchError {
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    #[error(transparent)]
    Session(#[from] crate::formats::session::SessionError),
    #[error(transparent)]
    Fit(#[from] crate::identify::session::SessionFitError),
    #[error(transparent)]
    Stage1(#[from] crate::identify::FitError),
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    #[error(transparent)]
    Stage2(#[from] crate::identify::stage2::Stage2Error),
    #[error(transparent)]
    Calibrate(#[from] crate::identify::calibrate::CalibrateError),
}

/// Issue 20's speed figures on a session of `truth` (its muscle tiring) written to `dir`:
/// stage 2 alone on a 90 s, 200 Hz FES trial (after an untimed stage 1 on the pendulum), and
/// the whole session fit (pendulum and that trial) with three 60 s validations calibrated on
/// their first 30 s; wall times (the session's also part by part) and MSEs.
pub fn sessions(
    truth: &Subject,
    subject: &Subject,
    leg: &LegModel,
    dir: &std::path::Path,
) -> Result<Vec<Timing>, SessionBenchError> {
    use crate::formats::session::{Role, Session};
    use crate::identify::calibrate::calibrate;
    use crate::identify::session::{self, SessionSettings};
    use crate::identify::stage2::{self, ActiveProblem, PendulumTrial};
    let path = speed_session(truth, leg, dir)?;
    let session = Session::load(&path)?;
    let settings = SessionSettings::defaults(1);
    let measured = |name: &str| {
        let t = session
            .trials
            .iter()
            .find(|t| t.name == name)
            .expect("planned");
        (
            TrialSeries::of(t.trial.as_ref().expect("recorded")),
            t.programme.clone(),
        )
    };

    // Stage 2 alone, as `fit active` runs it, on the stage-1 model of the pendulum.
    let fit_active = crate::model::Stage2Settings::defaults(
        crate::model::ActiveOptimizer::Lm,
        crate::model::ActivationMode::Dynamic,
        1,
    );
    let (pendulum, _) = measured("pendulum");
    let problem = PassiveProblem::for_settings(pendulum, subject, leg.clone(), &settings.stage1)?;
    let result = stage1::fit_runs(
        &problem,
        subject,
        &settings.stage1,
        1,
        "pendulum",
        None,
        &mut |_: &GenerationStats| {},
    )?;
    let stage1_model = result.model(subject);
    let (fes, programme) = measured("bursts-90s");
    let started = Instant::now();
    let fes_problem = ActiveProblem::new(
        fes,
        programme.expect("an FES trial"),
        subject,
        leg.clone(),
        &stage1_model,
        &fit_active,
    )?;
    let pendulum_trial = PendulumTrial {
        evaluator: problem.evaluator.with_stepping(fit_active.stepping()),
        release_deg: result.candidate.release_deg,
    };
    let fit = stage2::fit(
        &fes_problem,
        Some((&pendulum_trial, "pendulum")),
        subject,
        &fit_active,
        ("bursts-90s", "bursts-90s programme"),
        None,
        &mut |_: &GenerationStats| {},
    )?;
    let stage2_seconds = started.elapsed().as_secs_f64();

    // The session, then each validation calibrated.
    // When each part of the fit starts: its progress bar is asked for then.
    let started = Instant::now();
    let mut parts = Vec::new();
    let model = session::fit(&session, subject, leg, &settings, None, &mut |part, _| {
        parts.push((part.to_string(), started.elapsed().as_secs_f64()));
        Box::new(|_: &GenerationStats| {}) as Box<dyn crate::optim::Observer>
    })?;
    let fitted = started.elapsed().as_secs_f64();
    let mut calibrated = Vec::new();
    for t in session.trials.iter().filter(|t| t.role == Role::Validate) {
        let c = calibrate(
            &model,
            t.trial.as_ref().expect("recorded"),
            t.programme.clone(),
            30.0,
            subject,
            leg.clone(),
        )?;
        calibrated.push(c.rest.mse);
    }
    let session_seconds = started.elapsed().as_secs_f64();
    let mean = calibrated.iter().sum::<f64>() / calibrated.len() as f64;
    let mut out = vec![
        timing(
            "stage 2 (lm) on a 90 s, 200 Hz FES trial, wall time",
            stage2_seconds,
            "s",
        ),
        timing("stage 2 on that trial, training MSE", fit.fit.mse, "deg²"),
    ];
    out.extend(fit.fit.pendulum_mse.map(|mse| {
        timing(
            "stage 2 on that trial, the refined model on its pendulum, MSE",
            mse,
            "deg²",
        )
    }));
    out.extend([
        timing(
            "session fit (pendulum + that trial) and three 30 s calibrations, wall time",
            session_seconds,
            "s",
        ),
        timing(
            "the three calibrated validations, mean MSE after the probe",
            mean,
            "deg²",
        ),
    ]);
    // The last part runs to the fit's end: its standard errors and validations too.
    let ends = parts.iter().skip(1).map(|p| p.1).chain([fitted]);
    out.extend(parts.iter().zip(ends).map(|((part, from), to)| {
        timing(format!("of which the session's {part} on"), to - from, "s")
    }));
    out.push(timing(
        "of which the three calibrations",
        session_seconds - fitted,
        "s",
    ));
    Ok(out)
}
