//! Stage 1 on small budgets: the problem's genes, failure handling, and recovering a known
//! fuzzy passive model from a trial it generated.

use crate::common::StopAfter;

use std::path::Path;

use fesknee::engine::{LegModel, Stepping};
use fesknee::formats::trial::Trial;
use fesknee::identify::stage1::{self, Candidate, Optimizer, PassiveProblem, Stage1Settings};
use fesknee::identify::validate::validate_passive;
use fesknee::identify::{Evaluator, TrialSeries};
use fesknee::model::moments::fuzzy::{MfShape, PassiveModel};
use fesknee::model::moments::passive::Passive;
use fesknee::model::subject::{BodyParams, Subject};
use fesknee::optim::{GenerationStats, LeastSquares};
use fesknee::sim::Backend;

fn subject() -> Subject {
    Subject::load(Path::new("scenes/subjects/s1.toml")).unwrap()
}

fn leg() -> LegModel {
    LegModel::load(Path::new("urdf/leg.urdf")).unwrap()
}

const STEP: Stepping = Stepping {
    dt: 0.002,
    substeps: 1,
};

/// A known passive model, off the start's grid: skewed weights and terms, S3 = 6.5 Nm.
fn known() -> PassiveModel {
    let mut m = PassiveModel::regular(MfShape::Tri, 1.0 / 70.0, 1.0 / 300.0, 6.5, 0.8);
    for (i, w) in m.weights.iter_mut().enumerate() {
        *w = 0.5 + 0.4 * ((i * 7) % 5) as f64 / 4.0;
    }
    m.angle_terms[3] = fesknee::fuzzy::Mf::Trimf {
        a: 0.1,
        b: 0.45,
        c: 1.1,
    };
    m
}

fn truth_body() -> BodyParams {
    BodyParams {
        m1: 3.5,
        m2: 1.0,
        i1: 0.36,
        r1: 0.22,
        r2: 0.085,
        q2: 0.4256,
    }
}

/// A noise-free 5 s, 20 Hz swing from 70° simulated by the rigid body with the known model.
fn known_trial() -> TrialSeries {
    let times: Vec<f64> = (0..=100).map(|i| i as f64 * 0.05).collect();
    let placeholder = TrialSeries {
        time_s: times.clone(),
        angle_deg: vec![70.0; times.len()],
    };
    let eval = Evaluator::new(placeholder, &subject(), leg(), Backend::Rigid, STEP).unwrap();
    let angles = eval
        .predict(stage1::pendulum_leg(&truth_body(), &Passive::uncorrected(known()), 70.0).unwrap())
        .unwrap();
    TrialSeries {
        time_s: times,
        angle_deg: angles,
    }
}

#[test]
fn genes_are_inertia_passive_and_release_angle() {
    let s = subject();
    let p =
        PassiveProblem::new(known_trial(), &s, leg(), MfShape::Tri, Backend::Rigid, STEP).unwrap();
    assert_eq!(p.genes().len(), 5 + 73 + 1);
    let g = MfShape::Gauss;
    assert_eq!(
        PassiveProblem::new(known_trial(), &s, leg(), g, Backend::Rigid, STEP)
            .unwrap()
            .genes()
            .len(),
        5 + 58 + 1
    );
    // The inertia genes span the subject's ranges, the release gene ±3° around the first sample.
    assert_eq!((p.genes()[0].lo(), p.genes()[0].hi()), (3.19, 3.65));
    assert_eq!((p.genes()[78].lo(), p.genes()[78].hi()), (67.0, 73.0));
    let c = Candidate {
        body: truth_body(),
        passive: known(),
        friction: None,
        release_deg: 70.0,
    };
    let x = p.encode(&c);
    assert_eq!(p.decode(&x), c);
    // The generating model reproduces its own trial exactly.
    assert!(p.mse(&x) < 1e-20, "{}", p.mse(&x));
}

/// Each gene of `x` moved as a Levenberg–Marquardt Jacobian moves it (1e-3 of its range).
fn jacobian_moves(p: &PassiveProblem, x: &[f64]) -> Vec<Vec<f64>> {
    (0..x.len())
        .map(|j| {
            let g = &p.genes()[j];
            let mut v = x.to_vec();
            v[j] += 1e-3 * (g.hi() - g.lo());
            v
        })
        .collect()
}

#[test]
fn a_move_the_swing_never_feels_is_answered_without_simulating_and_as_the_simulation_would() {
    for backend in [Backend::Rigid, Backend::Rapier] {
        let s = subject();
        let p = PassiveProblem::new(known_trial(), &s, leg(), MfShape::Tri, backend, STEP)
            .unwrap()
            .with_friction();
        let x = p.encode(&Candidate {
            body: truth_body(),
            passive: known(),
            friction: Some(fesknee::model::moments::friction::Friction { coulomb_nm: 0.2 }),
            release_deg: 70.0,
        });
        let base_r = p
            .residuals(std::slice::from_ref(&x))
            .pop()
            .flatten()
            .unwrap();
        let xs = jacobian_moves(&p, &x);
        let inert = p.inert((&x, &base_r), &xs);
        let simulated = p.residuals(&xs);
        let before = p.evaluator.simulations();
        let moved = p.moved((&x, &base_r), &xs);
        // It simulates the base once (taped) and the moves the swing feels, no more.
        let felt = inert.iter().filter(|&&i| !i).count();
        assert_eq!(p.evaluator.simulations() - before, 1 + felt, "{backend:?}");
        // The truth: every column's own simulation, bit for bit.
        for (j, (m, r)) in moved.iter().zip(&simulated).enumerate() {
            let (m, r) = (m.as_ref().unwrap(), r.as_ref().unwrap());
            assert!(
                m.iter().zip(r).all(|(a, b)| a.to_bits() == b.to_bits()),
                "{backend:?}: gene {j}"
            );
            if inert[j] {
                assert!(
                    r.iter()
                        .zip(&base_r)
                        .all(|(a, b)| a.to_bits() == b.to_bits())
                );
            }
        }
        // The body, the friction and the release always move the swing; rules whose angle and
        // velocity never meet on a 70° swing (extended and fast) do not.
        let n = xs.len();
        assert!(!inert[..5].iter().any(|&i| i) && !inert[n - 2] && !inert[n - 1]);
        let skipped = inert.iter().filter(|&&i| i).count();
        assert!(
            (5..n - 7).contains(&skipped),
            "{backend:?}: {skipped} of {n}"
        );
        // A move of a gene the swing feels is simulated: S3 (the output scale) scales every
        // moment.
        assert!(!inert[n - 3]);
    }
}

#[test]
fn a_taped_run_is_the_run_itself_and_replays_only_for_moments_that_answer_it_the_same() {
    use fesknee::engine::LegSetup;
    use fesknee::model::moments::tape::Call;
    use fesknee::model::moments::{MomentSet, SpringDamper};
    let spring = |stiffness| -> MomentSet {
        MomentSet::new(vec![Box::new(SpringDamper {
            stiffness,
            damping: 0.4,
            rest_angle: 0.3,
        })])
    };
    let leg = |moments| LegSetup {
        body: truth_body(),
        moments,
        theta0: 1.2,
        omega0: 0.0,
    };
    let eval = Evaluator::new(
        known_trial(),
        &subject(),
        self::leg(),
        Backend::Rapier,
        STEP,
    )
    .unwrap();
    let plain = eval.predict(leg(spring(8.0))).unwrap();
    let (taped, calls) = eval.predict_taped(leg(spring(8.0))).unwrap();
    assert!(
        plain
            .iter()
            .zip(&taped)
            .all(|(a, b)| a.to_bits() == b.to_bits())
    );
    // One moment and one advance per step of the 5 s trial at 2 ms.
    let moments = calls
        .iter()
        .filter(|c| matches!(c, Call::Moment(..)))
        .count();
    assert_eq!(moments, calls.len() - moments);
    assert!((2500..=2502).contains(&moments), "{moments}");
    assert!(spring(8.0).replays(&calls));
    assert!(!spring(8.0 + 1e-12).replays(&calls));
}

#[test]
fn an_exploding_model_scores_worst() {
    let s = subject();
    let p =
        PassiveProblem::new(known_trial(), &s, leg(), MfShape::Tri, Backend::Rigid, STEP).unwrap();
    // A passive "moment" that pushes the leg the way it moves (negative damping, 50 Nm).
    let mut m = PassiveModel::regular(MfShape::Tri, 1.0 / 70.0, 1.0 / 300.0, 50.0, 1.0);
    m.moment_terms.reverse();
    let x = p.encode(&Candidate {
        body: truth_body(),
        passive: m,
        friction: None,
        release_deg: 70.0,
    });
    let f = p.mse(&x);
    assert!(f.is_infinite() || f > 1e3, "{f}");
}

#[test]
fn recovers_a_known_passive_model_on_a_small_budget() {
    let s = subject();
    let p =
        PassiveProblem::new(known_trial(), &s, leg(), MfShape::Tri, Backend::Rigid, STEP).unwrap();
    // The default optimiser on a small budget: 50 CMA-ES generations and the polish.
    let settings = Stage1Settings {
        dynamics: Backend::Rigid,
        dt_s: STEP.dt,
        search_dt_s: STEP.dt,
        generations: 50,
        lm_iterations: 15,
        ..Stage1Settings::defaults(Optimizer::CmaesLm, 1)
    };
    let start = p.mse(&p.start(&s));
    let (c, out) = stage1::fit(&p, &s, &settings, None, &mut |_: &GenerationStats| {}).unwrap();
    println!(
        "start MSE {start:.2}, fitted {:.4} after {} evaluations",
        out.best_f, out.evaluations
    );
    // Noise-free data: about 2 000 evaluations take away at least 90 % of the start's error.
    assert!(start > 10.0);
    assert!(out.best_f < 0.1 * start, "{}", out.best_f);
    // The identified model predicts a swing it was not fitted on (release 55°) closely too.
    let times: Vec<f64> = (0..=100).map(|i| i as f64 * 0.05).collect();
    let placeholder = TrialSeries {
        time_s: times.clone(),
        angle_deg: vec![55.0; times.len()],
    };
    let eval = Evaluator::new(placeholder, &s, leg(), Backend::Rigid, STEP).unwrap();
    let truth55 = eval
        .predict(stage1::pendulum_leg(&truth_body(), &Passive::uncorrected(known()), 55.0).unwrap())
        .unwrap();
    let eval = Evaluator::new(
        TrialSeries {
            time_s: times,
            angle_deg: truth55,
        },
        &s,
        leg(),
        Backend::Rigid,
        STEP,
    )
    .unwrap();
    let v = validate_passive(&eval, &c.body, &Passive::uncorrected(c.passive.clone())).unwrap();
    println!(
        "validation on 55°: MSE {:.3}, max error {:.2}°",
        v.mse, v.max_error_deg
    );
    assert!(v.mse < 5.0, "{v:?}");
}

#[test]
fn ga_at_the_papers_settings_runs_on_the_problem() {
    let s = subject();
    let p =
        PassiveProblem::new(known_trial(), &s, leg(), MfShape::Tri, Backend::Rigid, STEP).unwrap();
    let settings = Stage1Settings {
        dynamics: Backend::Rigid,
        dt_s: STEP.dt,
        population: 50,
        generations: 5,
        ..Stage1Settings::defaults(Optimizer::Ga, 3)
    };
    let (_, out) = stage1::fit(&p, &s, &settings, None, &mut |_: &GenerationStats| {}).unwrap();
    assert_eq!(out.evaluations, 50 + 5 * 45);
    assert!(out.best_f.is_finite());
    // Elitism: the population's best never gets worse between generations.
    assert!(out.history.windows(2).all(|w| w[1].best <= w[0].best));
    assert_eq!(out.history.last().unwrap().best, out.best_f);
}

#[test]
fn trial_series_starts_at_zero_and_estimates_velocity() {
    let t = Trial {
        time_s: vec![1.0, 1.05, 1.1, 1.15],
        knee_angle_deg: vec![10.0, 11.0, 13.0, 16.0],
        ..Default::default()
    };
    let s = TrialSeries::of(&t);
    assert_eq!(s.time_s[0], 0.0);
    // Central differences: (13 − 10)/0.1 = 30, (16 − 11)/0.1 = 50 deg/s.
    assert!((s.max_abs_velocity() - 50.0).abs() < 1e-9);
    assert_eq!(s.max_abs_angle(), 16.0);
}

#[test]
fn batched_rapier_legs_equal_legs_alone_bit_for_bit_on_one_two_or_three_threads() {
    let s = subject();
    let times: Vec<f64> = (0..=60).map(|i| i as f64 * 0.05).collect();
    let trial = TrialSeries {
        angle_deg: vec![0.0; times.len()],
        time_s: times,
    };
    let step = Stepping {
        dt: 0.001,
        substeps: 1,
    };
    let eval = Evaluator::new(trial, &s, leg(), Backend::Rapier, step).unwrap();
    // Ten different legs (bodies, models, release angles), the fourth failing at 1 s.
    let legs = || -> Vec<fesknee::engine::LegSetup> {
        (0..10)
            .map(|i| {
                let body = BodyParams {
                    m1: 3.3 + 0.03 * i as f64,
                    i1: 0.33 + 0.01 * i as f64,
                    ..truth_body()
                };
                let mut model = known();
                model.s_moment = 3.0 + i as f64;
                let passive = Passive::uncorrected(model.clone());
                let mut leg = stage1::pendulum_leg(&body, &passive, 40.0 + 3.0 * i as f64).unwrap();
                if i == 3 {
                    leg.moments = fesknee::model::moments::MomentSet::new(vec![Box::new(
                        crate::common::FailsAt(1.0),
                    )]);
                }
                leg
            })
            .collect()
    };
    let alone: Vec<Option<Vec<f64>>> = legs().into_iter().map(|l| eval.predict(l)).collect();
    assert!(alone[3].is_none(), "the failing leg fails");
    assert_eq!(alone.iter().filter(|p| p.is_some()).count(), 9);
    // One world of ten, two of five, or three of four, four and two.
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let batched = pool.install(|| eval.predict_all(legs()));
        for (b, a) in batched.iter().zip(&alone) {
            match (b, a) {
                (Some(b), Some(a)) => {
                    assert!(b.iter().zip(a).all(|(x, y)| x.to_bits() == y.to_bits()))
                }
                (None, None) => {}
                _ => panic!("batched and alone disagree on failure"),
            }
        }
    }
    // A fit's residuals count the failing candidates: the failing leg, and a missing one
    // (an invalid model), at this stepping and at any other of the same evaluator.
    assert_eq!(eval.failures(), 0);
    let mut with_invalid: Vec<Option<_>> = legs().into_iter().map(Some).collect();
    with_invalid.push(None);
    let r = eval.residuals_all(with_invalid);
    assert_eq!(r.iter().filter(|r| r.is_none()).count(), 2);
    assert_eq!(eval.failures(), 2);
    let coarse = eval.with_stepping(Stepping {
        dt: 0.004,
        substeps: 1,
    });
    coarse.residuals_all(vec![None]);
    assert_eq!((eval.failures(), coarse.failures()), (3, 3));
}

/// Kills a stage-1 fit after each of `afters` reports and resumes it from its checkpoint:
/// every resumed fit equals `straight`, the uninterrupted one.
fn resumes_after(
    p: &PassiveProblem,
    settings: &Stage1Settings,
    straight: &fesknee::optim::Outcome,
    afters: &[(&str, usize)],
) {
    use fesknee::identify::FitError;
    use fesknee::optim::checkpoint::CheckpointError;
    let s = subject();
    let quiet = &mut |_: &GenerationStats| {};
    let dir = std::env::temp_dir().join(format!(
        "fesknee-ck-fit-{}-{}",
        std::process::id(),
        settings.friction
    ));
    std::fs::create_dir_all(&dir).unwrap();
    for &(phase, after) in afters {
        let path = dir.join(format!("{phase}.json"));
        let mut stop = StopAfter { seen: 0, after };
        let e = stage1::fit(p, &s, settings, Some(&path), &mut stop).unwrap_err();
        assert!(
            matches!(
                e,
                FitError::Checkpoint(CheckpointError::Interrupted { path: Some(_) })
            ),
            "{phase}: {e}"
        );
        assert!(e.to_string().contains("run the same command again"), "{e}");
        let (_, resumed) = stage1::fit(p, &s, settings, Some(&path), quiet).unwrap();
        assert_eq!(&resumed, straight, "interrupted in {phase}");
        assert_eq!(resumed.best_f.to_bits(), straight.best_f.to_bits());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The known trial's problem (rigid body) and the default optimiser (CMA-ES then LM) on a
/// small budget from `seed`: 5 + 1 CMA reports, then 3 of LM.
fn small_default_fit(seed: u64) -> (PassiveProblem, Stage1Settings) {
    let p = PassiveProblem::new(
        known_trial(),
        &subject(),
        leg(),
        MfShape::Tri,
        Backend::Rigid,
        STEP,
    )
    .unwrap();
    let settings = Stage1Settings {
        dynamics: Backend::Rigid,
        dt_s: STEP.dt,
        search_dt_s: 0.004,
        population: 6,
        generations: 5,
        lm_iterations: 3,
        friction: false,
        ..Stage1Settings::defaults(Optimizer::CmaesLm, seed)
    };
    (p, settings)
}

#[test]
fn the_default_fit_killed_in_either_phase_resumes_to_the_uninterrupted_result() {
    let s = subject();
    let (p, settings) = small_default_fit(2);
    let quiet = &mut |_: &GenerationStats| {};
    let (_, straight) = stage1::fit(&p, &s, &settings, None, quiet).unwrap();
    assert!(straight.history.len() > 6, "the polish ran");
    resumes_after(&p, &settings, &straight, &[("CMA-ES", 3), ("LM", 7)]);

    // With the friction: the papers' fit above, then the friction polished in from 0 at it,
    // then a second search and polish with it a gene from the start; the better of the last
    // two kept, all numbered on one history, each part resumable.
    let with = Stage1Settings {
        friction: true,
        ..settings.clone()
    };
    let pf = p.clone().with_friction();
    let mut reports = Vec::new();
    let (c, both) = stage1::fit(&pf, &s, &with, None, &mut |g: &GenerationStats| {
        reports.push(g.clone())
    })
    .unwrap();
    assert!(c.friction.is_some());
    assert_eq!(
        reports, both.history,
        "the observer saw what the history holds"
    );
    let n = straight.history.len();
    assert_eq!(
        both.history[..n],
        straight.history[..],
        "the papers' fit first"
    );
    let generations: Vec<usize> = both.history.iter().map(|g| g.generation).collect();
    assert!(
        generations.windows(2).all(|w| w[1] > w[0]),
        "one numbering over every part: {generations:?}"
    );
    assert!(
        both.history.len() > n + 7,
        "the polish in, the second search and its polish ran"
    );
    assert_eq!(both.evaluations, both.history.last().unwrap().evaluations);
    assert_eq!(both.generations, both.history.last().unwrap().generation);
    // Levenberg–Marquardt only takes steps that lower the MSE: with the friction the fit is at
    // least as good as with the papers' genes, and the kept fit is the best seen.
    assert!(
        both.best_f <= straight.best_f,
        "{} > {}",
        both.best_f,
        straight.best_f
    );
    assert_eq!(both.best_f, both.history.last().unwrap().best_ever);
    let last = both.history.len();
    resumes_after(
        &pf,
        &with,
        &both,
        &[
            ("CMA-ES", 3),
            ("LM", 7),
            ("polish in", n + 1),
            ("CMA-ES 2", n + 5),
            ("LM 2", last - 1),
        ],
    );
}

#[test]
fn with_friction_the_genes_hold_the_knees_dry_friction_before_the_release_and_recover_it() {
    use fesknee::model::moments::friction::Friction;
    use fesknee::optim::{LmConfig, polish};
    // The known model with 0.1 Nm of dry friction, swinging 5 s from 70° (noise-free).
    let truth = Passive {
        friction: Some(Friction { coulomb_nm: 0.1 }),
        ..Passive::uncorrected(known())
    };
    let placeholder = known_trial();
    let eval =
        Evaluator::new(placeholder.clone(), &subject(), leg(), Backend::Rigid, STEP).unwrap();
    let trial = TrialSeries {
        angle_deg: eval
            .predict(stage1::pendulum_leg(&truth_body(), &truth, 70.0).unwrap())
            .unwrap(),
        ..placeholder
    };
    let p = PassiveProblem::new(trial, &subject(), leg(), MfShape::Tri, Backend::Rigid, STEP)
        .unwrap()
        .with_friction();
    assert_eq!(p.genes().len(), 5 + 73 + 1 + 1);
    assert_eq!((p.genes()[78].lo(), p.genes()[78].hi()), (0.0, 2.0));
    assert_eq!((p.genes()[79].lo(), p.genes()[79].hi()), (67.0, 73.0));
    let c = Candidate {
        body: truth_body(),
        passive: known(),
        friction: truth.friction,
        release_deg: 70.0,
    };
    let x = p.encode(&c);
    assert_eq!(p.decode(&x), c);
    assert!(p.mse(&x) < 1e-20, "{}", p.mse(&x));
    // Without the friction the model misses the swing; the fit, from none, finds 0.1 Nm.
    let mut start = x.clone();
    start[78] = 0.0;
    assert!(p.mse(&start) > 1.0, "{}", p.mse(&start));
    let free: Vec<bool> = (0..x.len()).map(|i| i == 78).collect();
    let out = polish(
        &fesknee::optim::Anchored::new(&p, start.clone(), &free, vec![0.0; x.len()]),
        &LmConfig {
            max_iterations: 20,
            ..Default::default()
        },
        &start,
        (0, 0),
        None,
        &mut |_: &GenerationStats| {},
    )
    .unwrap();
    let found = out.best_x[78];
    assert!((found - 0.1).abs() < 1e-3, "c = {found} Nm");
}

#[test]
fn a_fit_of_several_runs_killed_in_its_second_resumes_to_the_uninterrupted_result() {
    use fesknee::identify::FitError;
    use fesknee::optim::checkpoint::CheckpointError;
    let s = subject();
    // Three seeded runs (4, 5, 6) of the small default fit.
    let (p, settings) = small_default_fit(4);
    let quiet = &mut |_: &GenerationStats| {};
    let runs = |checkpoint: Option<&Path>, observer: &mut dyn fesknee::optim::Observer| {
        stage1::fit_runs(&p, &s, &settings, 3, "known", checkpoint, observer)
    };
    let straight = runs(None, quiet).unwrap();
    let per_run = straight.fit.history.len();
    let dir = std::env::temp_dir().join(format!("fesknee-ck-runs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ck.json");
    // One observer sees every run: the second run's search, after the first run's reports.
    assert_eq!(straight.runs.len(), 3);
    let mut stop = StopAfter {
        seen: 0,
        after: per_run + 3,
    };
    let Err(e) = runs(Some(&path), &mut stop) else {
        panic!("the fit was not interrupted");
    };
    let saved = stage1::run_path(&path, 3, 5);
    assert!(
        matches!(&e, FitError::Checkpoint(CheckpointError::Interrupted { path: Some(p) }) if *p == saved),
        "{e}"
    );
    // Each run keeps its own: the first's finished, the second's begun, no third.
    assert!(stage1::run_path(&path, 3, 4).exists() && saved.exists());
    assert!(!stage1::run_path(&path, 3, 6).exists() && !path.exists());
    let resumed = runs(Some(&path), quiet).unwrap();
    assert_eq!(resumed.candidate, straight.candidate);
    assert_eq!(resumed.fit, straight.fit);
    let scores = |r: &stage1::Stage1Result| -> Vec<(u64, u64, usize)> {
        r.runs
            .iter()
            .map(|r| (r.seed, r.mse.to_bits(), r.evaluations))
            .collect()
    };
    assert_eq!(scores(&resumed), scores(&straight));
    std::fs::remove_dir_all(&dir).ok();
}
