//! Stage 2: the FES trial's start at the model's own rest angle, no active moment without
//! recruitment, recovering a known active model, and the papers' MOGA front and pruning.

use std::path::Path;

use fesknee::apps::experiment::Fes;
use fesknee::dynamics::RigidShankFoot;
use fesknee::engine::LegModel;
use fesknee::formats::stimulation::PulseTrain;
use fesknee::fuzzy::Inference;
use fesknee::identify::Evaluator;
use fesknee::identify::TrialSeries;
use fesknee::identify::muscle::{MuscleCandidate, MuscleProblem, PendulumTrial};
use fesknee::identify::stage1::pendulum_leg;
use fesknee::identify::stage2::{self, ActivationMode, ActiveOptimizer, ActiveProblem};
use fesknee::model::moments::fuzzy::{MfShape, PassiveModel, RuleBase};
use fesknee::model::moments::passive::Passive;
use fesknee::model::moments::table::MomentTable;
use fesknee::model::subject::{BodyParams, Subject};
use fesknee::model::{ModelFile, PassiveFit, Stage2Settings};
use fesknee::optim::GenerationStats;
use fesknee::optim::moga::dominates;
use fesknee::sim::Backend;

fn subject() -> Subject {
    Subject::load(Path::new("scenes/subjects/s1.toml")).unwrap()
}

fn leg() -> LegModel {
    LegModel::load(Path::new("urdf/leg.urdf")).unwrap()
}

fn body() -> BodyParams {
    Subject::load(Path::new("scenes/subjects/s1-truth.toml"))
        .unwrap()
        .body()
}

/// A stage-1 model: the true body and a regular fuzzy passive model (3 Nm).
fn stage1() -> ModelFile {
    ModelFile {
        subject: "S1".into(),
        body: Some(body()),
        passive: Some(PassiveModel::regular(
            MfShape::Tri,
            1.0 / 70.0,
            1.0 / 300.0,
            3.0,
            0.9,
        )),
        ..Default::default()
    }
}

/// One 3 s burst at `pw` µs after 1 s of rest, 8 s in all.
fn burst(pw: f64) -> PulseTrain {
    PulseTrain::from_fn(8.0, |t| if (1.0..4.0).contains(&t) { pw } else { 0.0 })
}

/// A placeholder trial at 20 Hz (only its times and first sample matter).
fn times(duration: f64) -> TrialSeries {
    let time_s: Vec<f64> = (0..=(duration * 20.0) as usize)
        .map(|i| i as f64 / 20.0)
        .collect();
    TrialSeries {
        angle_deg: vec![5.0; time_s.len()],
        time_s,
    }
}

/// Fast settings for debug-built tests: a 4 ms step throughout.
fn settings(optimizer: ActiveOptimizer, activation: ActivationMode) -> Stage2Settings {
    Stage2Settings {
        dt_s: 0.004,
        search_dt_s: 0.004,
        ..Stage2Settings::defaults(optimizer, activation, 1)
    }
}

#[test]
fn the_fes_trial_starts_where_gravity_and_the_passive_moment_balance() {
    let model = stage1();
    let s = settings(ActiveOptimizer::Lm, ActivationMode::Dynamic);
    let p = ActiveProblem::new(times(8.0), burst(250.0), &subject(), leg(), &model, &s).unwrap();
    let passive = model.passive.unwrap().moment().unwrap();
    let rigid = RigidShankFoot::new(body());
    let net = |theta: f64| rigid.gravity_moment(theta) + passive.eval_deg(theta.to_degrees(), 0.0);
    // M_g(θ) + M_p(θ, 0) = 0 at the start (SPEC §2.1), and it is stable: the net moment
    // pushes back on either side.
    assert!(net(p.rest).abs() < 1e-9, "net moment {} Nm", net(p.rest));
    assert!(net(p.rest - 0.02) > 0.0 && net(p.rest + 0.02) < 0.0);
    println!("rest angle {:.3}°", p.rest.to_degrees());
}

#[test]
fn stimulation_below_the_threshold_gives_no_active_moment() {
    // The reference plant (threshold 131.4 µs, SPEC §4.2) at 120 µs stays at rest.
    let truth = Subject::load(Path::new("scenes/subjects/s1-truth.toml")).unwrap();
    let traj = Fes {
        programme: burst(120.0),
    }
    .simulate(&truth, &leg())
    .unwrap();
    let k = traj
        .moment_names
        .iter()
        .position(|n| n == "active_reference")
        .unwrap();
    assert!(traj.moments[k].iter().all(|&m| m == 0.0));
    let moved = traj
        .theta
        .iter()
        .map(|t| (t - traj.theta[0]).abs().to_degrees())
        .fold(0.0, f64::max);
    assert!(moved < 0.01, "moved {moved}°");
    // A fuzzy active model behind an activation stage whose threshold is above the
    // programme's pulsewidth: not one step of active moment.
    let s = settings(ActiveOptimizer::Lm, ActivationMode::Dynamic);
    let p = ActiveProblem::new(times(8.0), burst(120.0), &subject(), leg(), &stage1(), &s).unwrap();
    let (form, x) = MuscleProblem::new(&p, None, &subject(), &s);
    let mut start = form.decode(&x);
    start.activation.as_mut().unwrap().threshold_us = 150.0;
    let traj = p
        .trajectory(&start.active, start.activation.as_ref())
        .unwrap();
    let k = traj
        .moment_names
        .iter()
        .position(|n| n == "fuzzy_active")
        .unwrap();
    assert!(traj.moments[k].iter().all(|&m| m == 0.0));
}

/// A known model in the muscle form the default fit searches, under `programme` on an 8 s
/// placeholder trial (returned too): the start's map made stronger, behind a slower, later
/// activation with another recruitment.
fn known_model(
    programme: &PulseTrain,
    subject: &Subject,
    s: &Stage2Settings,
) -> (ActiveProblem, MuscleCandidate) {
    let placeholder =
        ActiveProblem::new(times(8.0), programme.clone(), subject, leg(), &stage1(), s).unwrap();
    let (form, mut x) = MuscleProblem::new(&placeholder, None, subject, s);
    let stage = form.stage_genes();
    assert_eq!(stage.end, x.len());
    for f in &mut x[..stage.start] {
        *f = 1.3 * *f + 0.5;
    }
    // τ, δ, threshold, scale, τ_d: one lag.
    x[stage].copy_from_slice(&[0.25, 0.04, 110.0, 250.0, 0.25]);
    let known = form.decode(&x);
    (placeholder, known)
}

#[test]
fn a_known_active_model_is_recovered_from_its_own_noise_free_trial() {
    let subject = subject();
    let s = Stage2Settings {
        prior_grid: [2, 2, 2, 2],
        generations: 6,
        render_iterations: 1,
        passive: PassiveFit::Held,
        ..settings(ActiveOptimizer::Lm, ActivationMode::Dynamic)
    };
    let programme = PulseTrain::from_fn(8.0, |t| {
        // A ramp up to 300 µs and a hold, then rest.
        if t < 1.0 {
            0.0
        } else if t < 2.0 {
            300.0 * (t - 1.0)
        } else if t < 4.0 {
            300.0
        } else {
            0.0
        }
    });
    let (placeholder, known) = known_model(&programme, &subject, &s);
    assert_eq!(known.active.inference, Inference::Product);
    let truth = placeholder
        .predict(&known.active, known.activation.as_ref())
        .unwrap();
    let mut trial = times(8.0);
    trial.angle_deg = truth;
    let p = ActiveProblem::new(trial, programme, &subject, leg(), &stage1(), &s).unwrap();
    let (form, start) = MuscleProblem::new(&p, None, &subject, &s);
    let c0 = form.decode(&start);
    let start_mse = p.mse(&c0.active, c0.activation.as_ref());
    let result = stage2::fit(
        &p,
        None,
        &subject,
        &s,
        ("known", "burst"),
        None,
        &mut |_: &GenerationStats| {},
    )
    .unwrap();
    println!(
        "known model: start MSE {start_mse:.3}, fitted {:.4} after {} evaluations",
        result.fit.mse, result.fit.evaluations
    );
    assert!(start_mse > 1.0);
    assert!(result.fit.mse < 0.1 * start_mse, "{}", result.fit.mse);
    assert!(result.fit.mse.is_finite() && result.activation.is_some());
    assert!(result.passive.is_none(), "the passive model was held");
}

/// A 6 s pendulum test released at 40° (only its times matter).
fn pendulum_6s(subject: &Subject, s: &Stage2Settings) -> PendulumTrial {
    PendulumTrial {
        evaluator: Evaluator::new(times(6.0), subject, leg(), Backend::Rapier, s.stepping())
            .unwrap(),
        release_deg: 40.0,
    }
}

/// A refined fit on noise-free trials of a plant: the known muscle-form model of the test
/// above on `truth`, a passive model stage 1's fit (`stage1`) did not know all of (an 8 s
/// burst and a 6 s pendulum test released at 40°).
struct RefinedFit {
    result: stage2::Stage2Result,
    /// The start's MSE on the pendulum (stage 1's passive model alone).
    pendulum_start: f64,
    /// The refined passive model's pendulum MSE released where the plant was.
    at_true_release: f64,
}

/// The trials of a refined fit on noise-free plants: an 8 s burst of the known muscle-form
/// model on the passive model `fes_plant`, and a 6 s pendulum test released at 40° swung by
/// `pendulum_plant`, read with `disturbance(t)` (deg) added; the fit's fast settings.
fn refined_trials(
    (fes_plant, pendulum_plant): (&Passive, &Passive),
    disturbance: fn(f64) -> f64,
    stage1: &ModelFile,
) -> (ActiveProblem, PendulumTrial, Stage2Settings) {
    let subject = subject();
    let s = Stage2Settings {
        prior_grid: [2, 2, 2, 2],
        generations: 8,
        render_iterations: 1,
        ..settings(ActiveOptimizer::Lm, ActivationMode::Dynamic)
    };
    assert_eq!(s.passive, PassiveFit::Refined);
    let programme = burst(300.0);
    let (placeholder, known) = known_model(&programme, &subject, &s);
    let fes_truth = placeholder
        .refined(fes_plant)
        .unwrap()
        .predict(&known.active, known.activation.as_ref())
        .unwrap();
    let pendulum_evaluator =
        |trial| Evaluator::new(trial, &subject, leg(), Backend::Rapier, s.stepping()).unwrap();
    let release = 40.0;
    let mut pendulum = times(6.0);
    let swing = pendulum_evaluator(times(6.0))
        .predict(pendulum_leg(&body(), pendulum_plant, release).unwrap())
        .unwrap();
    pendulum.angle_deg = (swing.iter().zip(&pendulum.time_s))
        .map(|(a, &t)| a + disturbance(t))
        .collect();
    let pendulum = PendulumTrial {
        evaluator: pendulum_evaluator(pendulum),
        release_deg: release,
    };
    let mut trial = times(8.0);
    trial.angle_deg = fes_truth;
    let p = ActiveProblem::new(trial, programme, &subject, leg(), stage1, &s).unwrap();
    (p, pendulum, s)
}

/// The pendulum's MSE (deg²) under `passive`, released at 40°.
fn pendulum_mse(pendulum: &PendulumTrial, passive: &Passive) -> f64 {
    let r = pendulum
        .evaluator
        .residuals_all(vec![pendulum_leg(&body(), passive, 40.0)]);
    fesknee::optim::problem::mean_square(r[0].as_deref())
}

fn refined_fit_on(truth: &Passive, stage1: &ModelFile) -> RefinedFit {
    let subject = subject();
    let (p, pendulum, s) = refined_trials((truth, truth), |_| 0.0, stage1);
    // Stage 1's passive model alone misses the pendulum by the correction's swing.
    let uncorrected = stage1.passive_model().unwrap();
    let pendulum_start = pendulum_mse(&pendulum, &uncorrected);
    let (refined_form, start) = MuscleProblem::new(&p, Some(&pendulum), &subject, &s);
    let c0 = refined_form.decode(&start);
    let fes_start = p.mse(&c0.active, c0.activation.as_ref());
    let result = stage2::fit(
        &p,
        Some((&pendulum, "pendulum")),
        &subject,
        &s,
        ("known", "burst"),
        None,
        &mut |_: &GenerationStats| {},
    )
    .unwrap();
    let at_true_release = pendulum_mse(&pendulum, result.passive.as_ref().expect("refined"));
    println!(
        "refined: FES {fes_start:.3} → {:.4}, pendulum {pendulum_start:.3} → {:.4} deg² \
         ({at_true_release:.4} from the true release), {} evaluations",
        result.fit.mse,
        result.fit.pendulum_mse.unwrap(),
        result.fit.evaluations
    );
    assert!(pendulum_start > 1.0 && fes_start > 1.0);
    assert!(result.fit.mse < 0.1 * fes_start, "{}", result.fit.mse);
    let fitted_pendulum = result.fit.pendulum_mse.unwrap();
    assert!(fitted_pendulum < 0.1 * pendulum_start, "{fitted_pendulum}");
    RefinedFit {
        result,
        pendulum_start,
        at_true_release,
    }
}

/// `passive` with −0.3 Nm more (flexing) at every angle and velocity.
fn flexing_0_3(passive: &Passive) -> Passive {
    Passive {
        correction: Some(MomentTable {
            angle_deg: vec![-90.0, 90.0],
            velocity_deg_s: vec![-2000.0, 2000.0],
            moment_nm: vec![-0.3; 4],
        }),
        ..passive.clone()
    }
}

#[test]
fn a_refinement_costs_the_pendulum_at_most_a_tenth_of_its_stage_1_mse_whatever_the_fes_trial_asks()
{
    // Stage 1 knew the pendulum's passive moment exactly, which swings read with a 7.3 Hz
    // ripple of 0.3° (MSE 0.045 deg², none of it the model's). The FES trial's plant has
    // −0.3 Nm more: correcting for it would cost the pendulum far more than 10 %.
    let stage1 = stage1();
    let exact = stage1.passive_model().unwrap();
    let fes_plant = flexing_0_3(&exact);
    let ripple = |t: f64| 0.3 * (2.0 * std::f64::consts::PI * 7.3 * t).sin();
    let (p, pendulum, s) = refined_trials((&fes_plant, &exact), ripple, &stage1);
    let stage1_mse = pendulum_mse(&pendulum, &exact);
    assert!((stage1_mse - 0.045).abs() < 0.005, "{stage1_mse}");
    let asked = pendulum_mse(&pendulum, &fes_plant);
    assert!(asked > 2.0 * stage1_mse, "{asked}");
    let fit = |checkpoint: Option<&Path>, observer: &mut dyn fesknee::optim::Observer| {
        stage2::fit(
            &p,
            Some((&pendulum, "pendulum")),
            &subject(),
            &s,
            ("plant", "burst"),
            checkpoint,
            observer,
        )
    };
    let result = fit(None, &mut |_: &GenerationStats| {}).unwrap();
    let refined = result.fit.pendulum_mse.unwrap();
    println!(
        "pendulum {stage1_mse:.4} → {refined:.4} deg² (the FES plant's {asked:.3}); FES {:.4}",
        result.fit.mse
    );
    assert!(
        refined <= 1.1 * stage1_mse,
        "{refined} against {stage1_mse}"
    );
    // Interrupted in the first polish again (its first iteration), the fit resumes to the
    // same model.
    let dir = std::env::temp_dir().join(format!("fesknee-ck-limited-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("fit.json");
    let after = s.generations + s.render_iterations + 1;
    let mut stop = crate::common::StopAfter { seen: 0, after };
    assert!(fit(Some(&path), &mut stop).is_err());
    let again = &stage2::checkpoint_files(&path)[..fesknee::identify::muscle::EMPHASES];
    assert!(again.iter().any(|f| f.exists()), "in a polish again");
    let resumed = fit(Some(&path), &mut |_: &GenerationStats| {}).unwrap();
    let json = |r: &stage2::Stage2Result| serde_json::to_string(&r.model(&stage1)).unwrap();
    assert!(json(&resumed) == json(&result));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_refinement_that_cannot_keep_the_pendulum_within_its_allowance_keeps_the_polish_whose_trials_score_best()
 {
    use fesknee::identify::muscle::kept_polish;
    // The rule, on hand cases: the lowest mean, the earlier of equals.
    assert_eq!(kept_polish(&[5.04, 4.92, 7.1, 9.34]), 1);
    assert_eq!(kept_polish(&[2.0, 3.0, 2.0]), 0);
    assert_eq!(kept_polish(&[f64::INFINITY, 3.0]), 1);
    // Stage 1 knew the pendulum's passive moment exactly, and the pendulum reads it without
    // noise: its allowance is 10 % of the least MSE taken (1e-4 deg²). The FES trial's plant
    // has −0.3 Nm more, which no correction can give it without costing the pendulum more.
    let stage1 = stage1();
    let exact = stage1.passive_model().unwrap();
    let fes_plant = flexing_0_3(&exact);
    let (p, pendulum, s) = refined_trials((&fes_plant, &exact), |_| 0.0, &stage1);
    let fit = |s: &Stage2Settings| {
        stage2::fit(
            &p,
            Some((&pendulum, "pendulum")),
            &subject(),
            s,
            ("plant", "burst"),
            None,
            &mut |_: &GenerationStats| {},
        )
        .unwrap()
    };
    let refined = fit(&s);
    let held = fit(&Stage2Settings {
        passive: PassiveFit::Held,
        ..s.clone()
    });
    let refined_pendulum = refined.fit.pendulum_mse.unwrap();
    let refined_mean = (refined.fit.mse + refined_pendulum) / 2.0;
    let held_mean = (held.fit.mse + pendulum_mse(&pendulum, &exact)) / 2.0;
    println!(
        "refined: FES {:.4}, pendulum {refined_pendulum:.5} deg²; held: FES {:.4}",
        refined.fit.mse, held.fit.mse
    );
    // Over its allowance even at 64×, and warned of.
    assert!(refined_pendulum > 1.1e-4, "{refined_pendulum}");
    let model = refined.model(&stage1);
    let warning = fesknee::identify::muscle::refinement_warning(&ModelFile {
        stage1: Some(fesknee::model::Stage1Fit {
            settings: fesknee::model::Stage1Settings::defaults(
                fesknee::model::Optimizer::CmaesLm,
                1,
            ),
            data: "pendulum".into(),
            mse: 0.0,
            release_deg: 40.0,
            evaluations: 1,
            history: Vec::new(),
        }),
        ..model
    });
    assert!(warning.is_some_and(|w| w.contains("keeps the polish")));
    // The trade it keeps scores its two trials better than not refining at all, and the FES
    // trial keeps most of what the correction explains (the pendulum weighing 64×, the
    // trials' mean was 0.30 deg², nearly the held model's 0.39).
    assert!(
        refined_mean < 0.5 * held_mean,
        "{refined_mean} against {held_mean}"
    );
    assert!(refined.fit.mse < 0.1 * held.fit.mse, "{}", refined.fit.mse);
}

#[test]
fn a_refined_fit_recovers_a_known_active_model_and_passive_correction_from_both_trials() {
    // A flexing −0.3 Nm everywhere the stage-1 fit did not know of.
    let truth = flexing_0_3(&stage1().passive_model().unwrap());
    let fit = refined_fit_on(&truth, &stage1());
    // The refined passive model released where the plant was (not at its fitted release).
    assert!(
        fit.at_true_release < 0.1 * fit.pendulum_start,
        "{}",
        fit.at_true_release
    );
    // Where both trials hold or pass the leg, the correction is the plant's −0.3 Nm.
    let passive = fit.result.passive.as_ref().unwrap();
    let correction = passive.correction.as_ref().expect("a correction table");
    let at_rest = correction.eval_deg(fit.result.fit.rest_deg, 0.0);
    assert!((at_rest + 0.3).abs() < 0.05, "{at_rest} Nm");
}

#[test]
fn a_refined_fit_recovers_a_known_dry_friction_from_both_trials() {
    use fesknee::model::moments::friction::Friction;
    // Stage 1's passive model with 0.15 Nm of dry friction, where stage 1 found 0.02 Nm: the
    // plant stops the pendulum's last swings and the burst's ringing sooner.
    let truth = Passive {
        friction: Some(Friction { coulomb_nm: 0.15 }),
        ..Passive::uncorrected(stage1().passive.unwrap())
    };
    let found = ModelFile {
        passive_friction: Some(Friction { coulomb_nm: 0.02 }),
        ..stage1()
    };
    let fit = refined_fit_on(&truth, &found);
    let c = fit
        .result
        .passive
        .as_ref()
        .unwrap()
        .friction
        .unwrap()
        .coulomb_nm;
    assert!((c - 0.15).abs() < 0.03, "c = {c} Nm, the plant's 0.15");
}

#[test]
fn candidates_evaluated_together_get_the_residuals_each_has_alone_when_some_share_the_pendulum() {
    use fesknee::optim::problem::LeastSquares;
    let subject = subject();
    let s = Stage2Settings {
        prior_grid: [2, 2, 2, 2],
        ..settings(ActiveOptimizer::Lm, ActivationMode::Dynamic)
    };
    let p = ActiveProblem::new(times(8.0), burst(250.0), &subject, leg(), &stage1(), &s).unwrap();
    let pendulum = pendulum_6s(&subject, &s);
    let (form, start) = MuscleProblem::new(&p, Some(&pendulum), &subject, &s);
    // An active gene moved (the first map node), a passive one (the first correction node).
    let moved = |i: usize| {
        let mut x = start.clone();
        let g = &form.genes()[i];
        x[i] = 0.5 * (x[i] + g.hi());
        x
    };
    let active = moved(0);
    let passive = moved(form.fatigue_genes().end);
    let together = form.residuals(&[
        start.clone(),
        active.clone(),
        passive.clone(),
        start.clone(),
    ]);
    // Each candidate's residuals are those it has alone, to the bit.
    for (x, r) in [&start, &active, &passive, &start]
        .into_iter()
        .zip(&together)
    {
        let alone = form.residuals(std::slice::from_ref(x)).pop().unwrap();
        assert_eq!(r, &alone);
    }
    // The pendulum's residuals (the last 121 samples) move with the passive gene only.
    let tail =
        |r: &Option<Vec<f64>>| r.as_ref().unwrap()[r.as_ref().unwrap().len() - 121..].to_vec();
    assert_eq!(tail(&together[0]), tail(&together[1]));
    assert_ne!(tail(&together[0]), tail(&together[2]));
    assert_ne!(
        together[0], together[1],
        "the active gene moves the FES trial"
    );
}

#[test]
fn a_jacobian_move_a_trial_never_feels_is_not_simulated_and_answered_as_its_simulation() {
    use fesknee::optim::problem::LeastSquares;
    let subject = subject();
    let s = settings(ActiveOptimizer::Lm, ActivationMode::Dynamic);
    let p = ActiveProblem::new(times(8.0), burst(250.0), &subject, leg(), &stage1(), &s).unwrap();
    let pendulum = pendulum_6s(&subject, &s);
    let (form, start) = MuscleProblem::new(&p, Some(&pendulum), &subject, &s);
    let base_r = form
        .residuals(std::slice::from_ref(&start))
        .pop()
        .flatten()
        .unwrap();
    // Every gene moved as Levenberg–Marquardt's Jacobian moves it (1e-3 of its range).
    let xs: Vec<Vec<f64>> = (0..start.len())
        .map(|j| {
            let g = &form.genes()[j];
            let mut x = start.clone();
            x[j] += 1e-3 * (g.hi() - g.lo());
            x
        })
        .collect();
    let inert = form.inert((&start, &base_r), &xs).unwrap().pop().unwrap();
    let moved = form.moved((&start, &base_r), &xs);
    // The truth: each move's own simulation, bit for bit.
    let simulated = form.residuals(&xs);
    assert_eq!(moved, simulated);
    // A single burst at 250 µs reaches a few of the map's nodes: the rest are not simulated;
    // the activation stage (its four genes after the map's) always is.
    let stage = form.stage_genes();
    let skipped = inert.iter().filter(|&&i| i).count();
    assert!(skipped >= xs.len() / 4, "{skipped} of {}", xs.len());
    assert!(!inert[stage].iter().any(|&i| i));
}

#[test]
fn a_refined_passive_model_starts_the_trial_at_its_own_rest_and_needs_the_pendulum() {
    // A correction of +0.5 Nm everywhere moves the rest to where M_g + M_p + 0.5 = 0.
    let model = stage1();
    let s = settings(ActiveOptimizer::Lm, ActivationMode::Dynamic);
    let p = ActiveProblem::new(times(8.0), burst(250.0), &subject(), leg(), &model, &s).unwrap();
    let passive = Passive {
        fuzzy: model.passive.clone().unwrap(),
        correction: Some(MomentTable {
            angle_deg: vec![-90.0, 90.0],
            velocity_deg_s: vec![-500.0, 500.0],
            moment_nm: vec![0.5; 4],
        }),
        friction: None,
    };
    let refined = p.refined(&passive).unwrap();
    let fuzzy = model.passive.unwrap().moment().unwrap();
    let rigid = RigidShankFoot::new(body());
    let net =
        |theta: f64| rigid.gravity_moment(theta) + fuzzy.eval_deg(theta.to_degrees(), 0.0) + 0.5;
    assert!(
        net(refined.rest).abs() < 1e-9,
        "net {} Nm",
        net(refined.rest)
    );
    assert!(
        refined.rest > p.rest,
        "an extending correction raises the rest"
    );
    // The default fit refines the passive model, which needs the pendulum trial.
    assert_eq!(s.passive, PassiveFit::Refined);
    let err = stage2::fit(
        &p,
        None,
        &subject(),
        &s,
        ("x", "y"),
        None,
        &mut |_: &GenerationStats| {},
    )
    .err()
    .unwrap();
    assert!(matches!(err, stage2::Stage2Error::NoPendulum), "{err}");
    // It says what to give, in the library's words (the CLI names its own flags).
    let message = err.to_string();
    assert!(
        message.contains("pendulum trial")
            && message.contains("passive held")
            && !message.contains("--"),
        "{message}"
    );
}

/// The papers' MOGA (static grid125), 8 × 3, on a square 40° lift under a 250 µs burst.
pub(crate) fn small_moga_fit() -> (ActiveProblem, stage2::Stage2Result) {
    let subject = subject();
    let s = Stage2Settings {
        population: 8,
        generations: 3,
        ..settings(ActiveOptimizer::Moga, ActivationMode::Static)
    };
    assert_eq!(s.rule_base, RuleBase::Grid125);
    let mut trial = times(8.0);
    for (a, t) in trial.angle_deg.iter_mut().zip(&trial.time_s) {
        *a = if (1.5..4.5).contains(t) { 40.0 } else { 5.0 };
    }
    let p = ActiveProblem::new(trial, burst(250.0), &subject, leg(), &stage1(), &s).unwrap();
    let result = stage2::fit(
        &p,
        None,
        &subject,
        &s,
        ("steps", "burst"),
        None,
        &mut |_: &GenerationStats| {},
    )
    .unwrap();
    (p, result)
}

#[test]
fn the_papers_moga_keeps_a_non_dominated_front_and_prunes_below_the_mean_weight() {
    let (_, result) = small_moga_fit();
    let front = &result.fit.front;
    assert!(!front.is_empty());
    for a in front {
        for b in front {
            assert!(!dominates(a, b), "{a:?} dominates {b:?} on the front");
        }
    }
    // The chosen solution is the sparsest within 10 % of the front's best MSE.
    let best = front.iter().map(|f| f[0]).fold(f64::INFINITY, f64::min);
    let chosen = stage2::choose_from_front(&front.iter().map(|f| (f[0], f[1])).collect::<Vec<_>>());
    assert!(front[chosen][0] <= 1.1 * best);
    assert!(
        front
            .iter()
            .filter(|f| f[0] <= 1.1 * best)
            .all(|f| f[1] >= front[chosen][1])
    );
    // Pruning kept exactly the rules at or above the mean weight of the chosen 125.
    let pruning = result.fit.pruning.unwrap();
    assert_eq!(pruning.rules_before, 125);
    assert!((pruning.mean_weight - front[chosen][1] / 125.0).abs() < 1e-9);
    assert!(
        result
            .active
            .rules
            .iter()
            .all(|r| r.weight >= pruning.mean_weight)
    );
    assert_eq!(result.active.rules.len(), pruning.rules_after);
    assert!(pruning.mse_after.is_finite() && result.fit.mse == pruning.mse_after);
}

#[test]
fn a_refinement_reads_stage_1s_own_trial_back_and_names_a_missing_file() {
    use fesknee::model::{Optimizer, Stage1Fit, Stage1Settings};
    let dir = std::env::temp_dir().join(format!("fesknee-stage1-trial-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let data = dir.join("pendulum.csv");
    std::fs::write(&data, "time_s,knee_angle_deg\n0,60\n0.05,59.5\n0.1,58\n").unwrap();
    let record = |data: &Path| Stage1Fit {
        settings: Stage1Settings::defaults(Optimizer::CmaesLm, 1),
        data: data.display().to_string(),
        mse: 1.0,
        release_deg: 60.2,
        evaluations: 1,
        history: vec![],
    };
    let mut model = crate::common::complete_model();
    model.stage1 = Some(record(&data));
    let (trial, path) = PendulumTrial::stage1_trial(&model, &Default::default()).unwrap();
    assert_eq!(path, data);
    assert_eq!(trial.knee_angle_deg, vec![60.0, 59.5, 58.0]);
    // A record whose file is gone is named; a model without a stage-1 record needs a trial.
    let gone = dir.join("gone.csv");
    model.stage1 = Some(record(&gone));
    let err = PendulumTrial::stage1_trial(&model, &Default::default()).unwrap_err();
    assert!(matches!(err, stage2::Stage2Error::NoStage1Data(_)), "{err}");
    assert!(
        err.to_string().contains("gone.csv") && !err.to_string().contains("--"),
        "{err}"
    );
    model.stage1 = None;
    let err = PendulumTrial::stage1_trial(&model, &Default::default()).unwrap_err();
    assert!(matches!(err, stage2::Stage2Error::NoPendulum), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_refined_fit_brings_in_no_friction_that_stage_1_did_not_fit() {
    // Stage 1's model without a friction (the papers' optimisers, a session's free swing):
    // the refinement's genes are the map, the activation stage, the correction and the
    // release, and its candidates have no friction moment.
    let subject = subject();
    let s = settings(ActiveOptimizer::Lm, ActivationMode::Dynamic);
    let p = ActiveProblem::new(times(8.0), burst(250.0), &subject, leg(), &stage1(), &s).unwrap();
    let pendulum = pendulum_6s(&subject, &s);
    let (form, start) = MuscleProblem::new(&p, Some(&pendulum), &subject, &s);
    assert_eq!(form.friction_gene(), None);
    assert_eq!(start.len(), form.stage_genes().end + 25 + 1);
    assert_eq!(form.decode(&start).passive.friction, None);
    // With stage 1's friction, one gene more, after the correction, from stage 1's value.
    use fesknee::model::moments::friction::Friction;
    let with = ModelFile {
        passive_friction: Some(Friction { coulomb_nm: 0.3 }),
        ..stage1()
    };
    let p = ActiveProblem::new(times(8.0), burst(250.0), &subject, leg(), &with, &s).unwrap();
    let (form, start) = MuscleProblem::new(&p, Some(&pendulum), &subject, &s);
    assert_eq!(form.friction_gene(), Some(form.stage_genes().end + 25));
    assert_eq!(start.len(), form.stage_genes().end + 25 + 2);
    assert_eq!(start[form.stage_genes().end + 25], 0.3);
}

#[test]
fn a_stage_2_fit_killed_in_any_part_resumes_to_the_uninterrupted_model() {
    use crate::common::StopAfter;
    let subject = subject();
    let mut trial = times(8.0);
    for (a, t) in trial.angle_deg.iter_mut().zip(&trial.time_s) {
        *a = if (1.5..4.5).contains(t) { 40.0 } else { 5.0 };
    }
    let dir = std::env::temp_dir().join(format!("fesknee-ck-stage2-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // lm: the smooth form at the search step (2 iterations) and its own (3), the rendering
    // (2); the papers' MOGA: 4 generations.
    let lm = Stage2Settings {
        prior_grid: [2, 2, 2, 2],
        generations: 5,
        render_iterations: 2,
        passive: PassiveFit::Held,
        search_dt_s: 0.008,
        ..settings(ActiveOptimizer::Lm, ActivationMode::Dynamic)
    };
    let moga = Stage2Settings {
        population: 8,
        generations: 4,
        ..settings(ActiveOptimizer::Moga, ActivationMode::Static)
    };
    for (s, afters) in [(lm, vec![1, 3, 4, 6]), (moga, vec![2])] {
        let p = ActiveProblem::new(trial.clone(), burst(250.0), &subject, leg(), &stage1(), &s)
            .unwrap();
        let fit = |checkpoint: Option<&Path>, observer: &mut dyn fesknee::optim::Observer| {
            stage2::fit(
                &p,
                None,
                &subject,
                &s,
                ("steps", "burst"),
                checkpoint,
                observer,
            )
            .map(|r| serde_json::to_string(&r.model(&stage1())).unwrap())
        };
        let straight = fit(None, &mut |_: &GenerationStats| {}).unwrap();
        let path = dir.join(format!("{:?}.json", s.optimizer));
        for after in afters {
            let mut stop = StopAfter { seen: 0, after };
            let e = fit(Some(&path), &mut stop).unwrap_err().to_string();
            assert!(e.contains("run the same command again"), "{e}");
            let resumed = fit(Some(&path), &mut |_: &GenerationStats| {}).unwrap();
            assert!(
                resumed == straight,
                "{:?} interrupted after {after}",
                s.optimizer
            );
            for f in stage2::checkpoint_files(&path) {
                std::fs::remove_file(&f).ok();
            }
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_refinement_over_its_allowance_is_warned_of_with_the_trial_and_its_cost() {
    use fesknee::identify::muscle::refinement_warning;
    use fesknee::model::{Optimizer, Stage1Fit, Stage1Settings, Stage2Fit};
    // Stage 1 fitted p.csv at 0.2 deg²; stage 2 refitted it at `after`.
    let model = |pendulum: &str, after: f64| ModelFile {
        stage1: Some(Stage1Fit {
            settings: Stage1Settings::defaults(Optimizer::CmaesLm, 1),
            data: "p.csv".into(),
            mse: 0.2,
            release_deg: 40.0,
            evaluations: 1,
            history: Vec::new(),
        }),
        stage2: Some(Stage2Fit {
            settings: settings(ActiveOptimizer::Lm, ActivationMode::Dynamic),
            data: "fes.csv".into(),
            stimulation: "pw.csv".into(),
            mse: 1.0,
            pendulum: Some(pendulum.into()),
            pendulum_mse: Some(after),
            rest_deg: 5.0,
            evaluations: 1,
            history: Vec::new(),
            front: Vec::new(),
            pruning: None,
        }),
        ..stage1()
    };
    let w = refinement_warning(&model("p.csv", 0.23)).expect("15 % is over 10 %");
    assert!(w.contains("p.csv 15.0 %"), "{w}");
    assert!(w.contains("0.2000 → 0.2300"), "{w}");
    assert_eq!(refinement_warning(&model("p.csv", 0.219)), None);
    // Another pendulum trial than stage 1's: stage 1's MSE does not apply.
    assert_eq!(refinement_warning(&model("q.csv", 0.5)), None);
}
