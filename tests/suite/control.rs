//! The closed loop and the PID, against hand cases and the exact sampled-data response of a
//! linear plant.

use std::path::Path;
use std::sync::{Arc, Mutex};

use fesknee::control::{
    self, ControllerKind, Design, FuzzyPd, FuzzyPdGains, OnlineGoniometer, Pid, PidGains,
    Stimulator, Task,
};
use fesknee::dynamics::{LegGeometry, RigidShankFoot, Rk4Plant};
use fesknee::model::moments::{KneeMoment, KneeState, MomentSet, SpringDamper};
use fesknee::model::subject::Subject;
use nalgebra::{Matrix3, Vector3};

fn subject() -> Subject {
    Subject::load(Path::new("scenes/subjects/s1.toml")).unwrap()
}

/// A zero-gravity rigid knee stepped by RK4 at 1 ms.
fn linear_plant(theta0: f64) -> Rk4Plant<RigidShankFoot> {
    let rigid = RigidShankFoot {
        gravity: 0.0,
        ..RigidShankFoot::new(subject().body())
    };
    Rk4Plant::new(rigid, LegGeometry::of(&subject()), theta0, 0.0, 0.001)
}

/// `M = g (PW − PW0)`: a muscle linear in the pulsewidth; records the pulsewidth of each step.
struct LinearMuscle {
    gain: f64,
    zero_us: f64,
    seen: Arc<Mutex<Vec<f64>>>,
}

impl KneeMoment for LinearMuscle {
    fn name(&self) -> &str {
        "linear_muscle"
    }
    fn moment(&self, s: &KneeState) -> f64 {
        self.gain * (s.pulsewidth_us - self.zero_us)
    }
    fn advance(&mut self, s: &KneeState, _: f64) {
        self.seen.lock().unwrap().push(s.pulsewidth_us);
    }
}

#[test]
fn anti_windup_holds_the_integral_while_the_output_is_saturated() {
    let mut pid = Pid::new(PidGains {
        kp: 10.0,
        ki: 5.0,
        kd: 0.0,
        derivative_tau_s: 0.1,
        bias_us: 0.0,
    });
    // e = 100°: u = 10 · 100 = 1000 µs > 500 from the first pulse on; integrating would only
    // wind up, so the integral stays 0 and the output at 500.
    for k in 0..100 {
        assert_eq!(pid.update(k as f64 * 0.04, 0.0, 100.0), 500.0);
    }
    assert_eq!(pid.integral, 0.0);
    // e = −10°: u = −100 + 5 ∫e < 0 drives further below 0: held again, output 0.
    assert_eq!(pid.update(4.0, 10.0, 0.0), 0.0);
    assert_eq!(pid.integral, 0.0);
    // e = 1° inside the range: integrates, ∫e = 1 · 0.04, u = 10 + 5 · 0.04 = 10.2 µs.
    let u = pid.update(4.04, 0.0, 1.0);
    assert!((pid.integral - 0.04).abs() < 1e-15, "{}", pid.integral);
    assert!((u - 10.2).abs() < 1e-12, "{u}");
}

/// Asks for pulsewidths the stimulator cannot deliver.
struct Awkward(usize);

impl Stimulator for Awkward {
    fn next(&mut self, _: f64, _: f64, _: f64) -> f64 {
        self.0 += 1;
        [7.3, 600.0, 250.6, -5.0, 19.4, 20.4][(self.0 - 1) % 6]
    }
}

#[test]
fn the_loop_updates_the_pulsewidth_at_25_hz_and_only_to_deliverable_values() {
    let seen = Arc::new(Mutex::new(Vec::new()));
    let mut moments = MomentSet::new(vec![Box::new(LinearMuscle {
        gain: 0.0,
        zero_us: 0.0,
        seen: seen.clone(),
    })]);
    let run = control::run(
        &mut linear_plant(0.0),
        &mut moments,
        &mut Awkward(0),
        &Task::Hold { target: 0.0 },
        &mut OnlineGoniometer::new(0.0, 1),
        0.48,
    )
    .unwrap();
    // 0.48 s at 25 Hz: 12 pulses, at k · 40 ms.
    assert_eq!(run.time_s.len(), 12);
    for (k, t) in run.time_s.iter().enumerate() {
        assert!((t - k as f64 * 0.04).abs() < 1e-9, "{t}");
    }
    let want = [0.0, 500.0, 251.0, 0.0, 0.0, 20.0];
    for (k, pw) in run.pulsewidth_us.iter().enumerate() {
        assert_eq!(*pw, want[k % 6]);
    }
    // Every 1 ms step between two pulses ran with that pulse's width.
    let seen = seen.lock().unwrap();
    assert_eq!(seen.len(), 480);
    for (i, pw) in seen.iter().enumerate() {
        assert_eq!(*pw, run.pulsewidth_us[i / 40], "step {i}");
    }
}

#[test]
fn p_control_of_a_linear_knee_follows_the_exact_sampled_data_response() {
    // I θ̈ = −k θ − c θ̇ + g (PW − 250), PW = 250 + Kp (r − θ°) held over each 40 ms pulse.
    let (k, c, g, kp, r) = (20.0, 5.0, 0.05, 5.0, 30.0);
    let inertia = subject().body().knee_inertia();
    let mut moments = MomentSet::new(vec![
        Box::new(SpringDamper {
            stiffness: k,
            damping: c,
            rest_angle: 0.0,
        }),
        Box::new(LinearMuscle {
            gain: g,
            zero_us: 250.0,
            seen: Arc::default(),
        }),
    ]);
    let gains = PidGains {
        kp,
        ki: 0.0,
        kd: 0.0,
        derivative_tau_s: 0.1,
        bias_us: 250.0,
    };
    let run = control::run(
        &mut linear_plant(0.0),
        &mut moments,
        &mut Pid::new(gains),
        &Task::Step {
            from: 0.0,
            target: r,
        },
        &mut OnlineGoniometer::new(0.0, 1),
        6.0,
    )
    .unwrap();
    // Exact zero-order-hold discretisation: exp([[A, B], [0, 0]] T) = [[Φ, Γ], [0, 1]].
    let t = 0.04;
    let m = Matrix3::new(
        0.0,
        1.0,
        0.0,
        -k / inertia,
        -c / inertia,
        1.0 / inertia,
        0.0,
        0.0,
        0.0,
    ) * t;
    let e = m.exp();
    let mut x = Vector3::<f64>::zeros();
    let mut worst = 0.0f64;
    for angle in &run.angle_deg {
        let theta_deg = x[0].to_degrees();
        worst = worst.max((angle - theta_deg).abs());
        let u = g * kp * (r - theta_deg);
        x = e * Vector3::new(x[0], x[1], u);
    }
    // Steady state of the sampled loop equals the continuous one: k θ = g Kp (r − θ°).
    let ss = g * kp * r / (k + g * kp * 180.0 / std::f64::consts::PI);
    println!(
        "max |θ − exact| = {worst:.4}°, final {:.3}° (steady state {:.3}°)",
        run.angle_deg.last().unwrap(),
        ss.to_degrees()
    );
    // Pulsewidths are whole µs and readings 0.01°: a few hundredths of a degree at most.
    assert!(worst < 0.05, "{worst}");
    assert!((run.angle_deg.last().unwrap() - ss.to_degrees()).abs() < 0.1);
}

#[test]
fn the_same_seed_gives_the_same_run_on_the_truth_plant() {
    let truth = Subject::load(Path::new("scenes/subjects/s1-truth.toml")).unwrap();
    let leg = fesknee::engine::LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    let go = |seed| {
        let mut p = control::truth_plant(&truth, &leg, fesknee::sim::truth::STEPPING).unwrap();
        let task = Task::parse("sine:0.2:20:60", p.rest_deg, 3.0).unwrap();
        control::run(
            &mut p.leg,
            &mut p.moments,
            &mut Pid::new(PidGains::default()),
            &task,
            &mut OnlineGoniometer::new(1.0, seed),
            3.0,
        )
        .unwrap()
    };
    assert_eq!(go(7), go(7));
    assert_ne!(go(7).measured_deg, go(8).measured_deg);
    // Bad task strings name the option and the forms.
    let e = Task::parse("sine:0:20:60", 5.0, 10.0)
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("task `sine:0:20:60`: need 0 < HZ ≤ 5"), "{e}");
    assert!(Task::parse("ramp:3", 5.0, 10.0).is_err());
    // A step to where the leg already rests is no step.
    let e = Task::parse("step:5.5", 5.0, 10.0).unwrap_err().to_string();
    assert!(e.contains("at least 1° from the rest angle"), "{e}");
}

#[test]
fn tuning_on_a_model_is_seeded_bounded_and_never_worse_than_its_start() {
    let model = crate::common::complete_model();
    let leg = fesknee::engine::LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    let stepping = fesknee::engine::Stepping {
        dt: 0.002,
        substeps: 1,
    };
    let rest = control::model_plant(&model, &leg, stepping)
        .unwrap()
        .rest_deg;
    let task = Task::parse("step:40", rest, 2.0).unwrap();
    let tuning = control::Tuning::new(
        &model,
        &leg,
        stepping,
        task,
        2.0,
        (1.0, 3),
        Design::default_for(ControllerKind::Pid),
    );
    let quiet = &mut |_: &fesknee::optim::GenerationStats| {};
    let a = tuning.tune(3, 5, quiet).unwrap();
    assert_eq!(a, tuning.tune(3, 5, quiet).unwrap());
    assert!(a.check().is_ok(), "{a:?}");
    let Design::Pid(g) = a else { panic!("{a:?}") };
    assert!((0.0..=10.0).contains(&g.kp) && (0.0..=300.0).contains(&g.bias_us));
    let (start, tuned) = (
        tuning
            .rms(Design::default_for(ControllerKind::Pid))
            .unwrap(),
        tuning.rms(a).unwrap(),
    );
    println!("step RMS on the model: {start:.3}° → {tuned:.3}°");
    assert!(tuned <= start);
}

#[test]
fn a_chirp_sweeps_linearly_from_f0_to_f1() {
    // chirp:0.13:0.4:20:60 over 40 s: 0.13 · 40 + 0.27 · 40 / 2 = 10.6 cycles, so 11 peaks
    // (phase π, 3π, …, 21π); the first where 0.13 t + 0.27 t² / 80 = 1/2.
    let task = Task::parse("chirp:0.13:0.4:20:60", 5.0, 40.0).unwrap();
    assert_eq!(task.reference(0.0), 20.0);
    let (a, b, c): (f64, f64, f64) = (0.27 / 80.0, 0.13, -0.5);
    let first_peak = (-b + (b * b - 4.0 * a * c).sqrt()) / (2.0 * a);
    assert!((task.reference(first_peak) - 60.0).abs() < 1e-9);
    let r: Vec<f64> = (0..=40_000)
        .map(|i| task.reference(i as f64 * 1e-3))
        .collect();
    let peaks = r.windows(3).filter(|w| w[1] > w[0] && w[1] >= w[2]).count();
    assert_eq!(peaks, 11);
    assert!(r.iter().all(|v| (20.0 - 1e-9..=60.0 + 1e-9).contains(v)));
    let e = Task::parse("chirp:0.13:9:20:60", 5.0, 40.0).unwrap_err();
    assert!(e.to_string().contains("need 0 < F0, F1 ≤ 5"), "{e}");
}

#[test]
fn the_lag_of_a_delayed_sine_is_found_by_cross_correlation() {
    // y(t) = r(t − 0.3 s) at 25 Hz: the lag is 0.3 s, between samples (0.3 = 7.5 · 0.04).
    let dt = 0.04;
    let r = |t: f64| 40.0 - 20.0 * (std::f64::consts::TAU * 0.2 * t).cos();
    let times: Vec<f64> = (0..500).map(|k| k as f64 * dt).collect();
    let reference: Vec<f64> = times.iter().map(|&t| r(t)).collect();
    let angle: Vec<f64> = times.iter().map(|&t| r(t - 0.3)).collect();
    let lag = control::lag(&reference, &angle, dt, 2.0);
    assert!((lag - 0.3).abs() < 0.01, "{lag}");
    assert!(control::lag(&reference, &reference, dt, 2.0).abs() < 1e-12);
    // At 1 Hz the 0.3 s delay recurs every 1 s: the score searches below half a period.
    let fast = |t: f64| (std::f64::consts::TAU * t).sin();
    let reference: Vec<f64> = times.iter().map(|&t| fast(t)).collect();
    let angle: Vec<f64> = times.iter().map(|&t| fast(t - 0.3)).collect();
    let task = Task::parse("sine:1:20:60", 5.0, 20.0).unwrap();
    let half = task.shortest_period().unwrap() / 2.0;
    let lag = control::lag(&reference, &angle, dt, half);
    assert!((lag - 0.3).abs() < 0.01, "{lag}");
}

/// MATLAB's sampled centroid of one output term clipped at `alpha`, computed here point by
/// point over the 101 samples of [−1, 1].
fn centroid_by_hand(mu: impl Fn(f64) -> f64) -> f64 {
    let ys: Vec<f64> = (0..101).map(|k| -1.0 + 2.0 * k as f64 / 100.0).collect();
    let (num, den) = ys
        .iter()
        .fold((0.0, 0.0), |(n, d), &y| (n + y * mu(y), d + mu(y)));
    num / den
}

#[test]
fn the_fuzzy_pd_answers_hand_cases() {
    let tri = |y: f64, c: f64| (1.0 - (y - c).abs() / 0.5).max(0.0);
    let gains = FuzzyPdGains {
        s_error: 0.1,
        s_rate: 0.01,
        s_output_us: 200.0,
        bias_us: 150.0,
        derivative_tau_s: 0.1,
    };
    // No error, no rate: only (ZE, ZE) → ZE fires, whose centroid is 0: the bias.
    let mut pd = FuzzyPd::new(gains);
    assert!((pd.update(0.0, 30.0, 30.0) - 150.0).abs() < 1e-9);
    // e = 2.5° (S_e e = 0.25: ZE and PS at 0.5), rate 0 → ZE and PS clipped at 0.5, whose
    // aggregate is symmetric about 0.25: u = 150 + 200 · 0.25.
    let mut pd = FuzzyPd::new(gains);
    let u = pd.update(0.0, 27.5, 30.0);
    let by_hand = centroid_by_hand(|y| tri(y, 0.0).min(0.5).max(tri(y, 0.5).min(0.5)));
    assert!((by_hand - 0.25).abs() < 1e-12, "{by_hand}");
    assert!((u - 200.0).abs() < 1e-9, "{u}");
    // A saturated error (PB, 1) with no rate concludes PB: the right half-triangle.
    let mut pd = FuzzyPd::new(gains);
    let u = pd.update(0.0, 0.0, 50.0);
    let expected = 150.0 + 200.0 * centroid_by_hand(|y| tri(y, 1.0));
    assert!((u - expected).abs() < 1e-9, "{u} vs {expected}");
    // The rules are MacVicar-Whelan's: i + j − 2, clamped.
    let rules = control::pd_rules();
    assert_eq!(rules[0].consequent, 0);
    assert_eq!(rules[5 * 2 + 2].consequent, 2);
    assert_eq!(rules[5 * 4 + 1].consequent, 3);
    assert_eq!(rules[24].consequent, 4);
}

#[test]
fn the_feedforward_holds_the_model_where_gravity_and_passive_need_it() {
    let model = crate::common::complete_model();
    let body = model.body.unwrap();
    let passive = model.passive.as_ref().unwrap().moment().unwrap();
    let task = Task::Hold { target: 40.0 };
    let ff = control::FeedForward::new(&model, task).unwrap();
    // A hold needs M_a = −M_g − M_p at rest (SPEC §2.1 with θ̈ = 0), gravity by hand.
    let theta = 40f64.to_radians();
    let gravity = -9.81
        * ((body.m1 * body.r1 + body.m2 * body.q2) * theta.sin() + body.m2 * body.r2 * theta.cos());
    let needed = -gravity - passive.eval_deg(40.0, 0.0);
    assert!((ff.needed_moment(3.0) - needed).abs() < 1e-6 * needed.abs().max(1.0));
    // The recruitment inverse: r(PW) = 1 − exp(−(PW − 130)/200) undone.
    let stage = model.activation.unwrap();
    let r = 1.0 - (-(250.0 - 130.0) / 200.0f64).exp();
    assert!((control::inverse_recruitment(&stage, r) - 250.0).abs() < 1e-9);
    assert_eq!(control::inverse_recruitment(&stage, 0.0), 0.0);
    assert_eq!(
        control::inverse_recruitment(&stage, 2.0),
        500.0f64.min(130.0 - 200.0 * 0.005f64.ln())
    );
    // Open loop (no feedback gains, exact readings) on the model itself.
    let leg = fesknee::engine::LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    let mut plant = control::model_plant(&model, &leg, fesknee::sim::truth::STEPPING).unwrap();
    let open_loop = Design::FfPid(PidGains {
        kp: 0.0,
        ki: 0.0,
        kd: 0.0,
        derivative_tau_s: 0.1,
        bias_us: 0.0,
    });
    let run = control::run(
        &mut plant.leg,
        &mut plant.moments,
        open_loop.stimulator(&model, task).unwrap().as_mut(),
        &task,
        &mut OnlineGoniometer::new(0.0, 1),
        8.0,
    )
    .unwrap();
    // The pulsewidth is the static inverse: recruitment by hand, then the active model at
    // 40° balances gravity and the passive moment.
    let pw = *run.pulsewidth_us.last().unwrap();
    assert!(run.pulsewidth_us[1..].iter().all(|&p| p == pw));
    let a = 1.0 - (-(pw - 130.0) / 200.0f64).exp();
    let active = model.active.as_ref().unwrap().moment().unwrap();
    let residual = gravity + passive.eval_deg(40.0, 0.0) + active.eval_units(a, 40.0, 0.0);
    assert!(residual.abs() < 0.05, "{residual} Nm at {pw} µs");
    // The lightly damped leg swings about that equilibrium: the last 4 s average to 40°.
    let tail = &run.angle_deg[run.angle_deg.len() - 100..];
    let mean = tail.iter().sum::<f64>() / tail.len() as f64;
    println!(
        "feedforward hold at 40°: {pw} µs, from {:.2}°, mean of the last 4 s {mean:.2}°",
        plant.rest_deg
    );
    assert!((mean - 40.0).abs() < 1.5, "{mean}");
}

#[test]
fn fatigue_decays_fitness_at_the_rate_of_its_equation() {
    use fesknee::model::moments::reference::{ActiveReference, Fatigue};
    let fatigue = Fatigue::default();
    let params = ActiveReference {
        fatigue: Some(fatigue),
        ..Default::default()
    };
    let mut muscle = params.plant();
    // A constant 500 µs: a → r = 1 − exp(−(500 − 131.4)/194.1) within a second (τ = 0.3 s).
    let a = 1.0 - (-(500.0 - 131.4) / 194.1f64).exp();
    let dt = 1e-3;
    let mut state = Vec::new();
    for k in 0..60_000 {
        let s = KneeState {
            t: k as f64 * dt,
            theta: 0.5,
            omega: 0.0,
            pulsewidth_us: 500.0,
        };
        muscle.advance(&s, dt);
    }
    muscle.internal_state(&mut state);
    let fitness = state.iter().find(|(n, _)| *n == "fitness").unwrap().1;
    // ḟ = (f_min − f) a / T_fat + (1 − f)(1 − a) / T_rec with a constant: f relaxes to f_eq
    // at rate k (the first second's rising activation shifts it by well under 0.01).
    let k = a / fatigue.fatigue_time_s + (1.0 - a) / fatigue.recovery_time_s;
    let f_eq = (fatigue.min_fitness * a / fatigue.fatigue_time_s
        + (1.0 - a) / fatigue.recovery_time_s)
        / k;
    let expected = f_eq + (1.0 - f_eq) * (-k * 60.0).exp();
    assert!((fitness - expected).abs() < 0.01, "{fitness} vs {expected}");
    // The truth file has no fatigue table; turning it on gives the default.
    let mut truth = Subject::load(Path::new("scenes/subjects/s1-truth.toml")).unwrap();
    control::with_fatigue(&mut truth).unwrap();
    assert_eq!(truth.active_reference.unwrap().fatigue, Some(fatigue));
}

#[test]
fn a_steps_tuning_cost_adds_its_overshoot_and_settling_beyond_the_spec_by_hand() {
    use fesknee::control::{Score, cost_of};
    let score = |overshoot_pct, settling_s| Score {
        rms_deg: 2.0,
        max_error_deg: 40.0,
        overshoot_pct,
        settling_s,
        lag_s: None,
        mean_pulsewidth_us: 200.0,
    };
    // 15 % overshoot, settled at 3.5 s: 2 + 0.5 (15 − 5) + 4 (3.5 − 1.5) = 15.
    assert_eq!(cost_of(&score(Some(15.0), Some(3.5)), 10.0), 15.0);
    // Within the specification: the RMS alone.
    assert_eq!(cost_of(&score(Some(4.0), Some(1.2)), 10.0), 2.0);
    // Never settled within a 10 s run: the whole run counts, 2 + 4 (10 − 1.5) = 36.
    assert_eq!(cost_of(&score(Some(0.0), Some(f64::INFINITY)), 10.0), 36.0);
    // Not a step (a sine): the RMS.
    assert_eq!(cost_of(&score(None, None), 10.0), 2.0);
}

#[test]
fn the_built_in_probe_is_the_default_trainings_trapezoids_that_fit() {
    // 30 s: 1 s of rest, four 7 s trapezoids (peaks 200, 250, 300, 250 µs at the middle of
    // each 2 s hold: t = 3, 10, 17, 24 s), then 1 s of rest. At 1.5 s the pulse of 1.48 s
    // holds: 0.48 s into the 1 s ramp to 200 µs, 96 µs.
    let probe = control::probe_programme(30.0).unwrap();
    assert_eq!(probe.pulsewidths_us.len(), 750);
    for (t, want) in [
        (0.5, 0.0),
        (1.5, 96.0),
        (3.0, 200.0),
        (10.0, 250.0),
        (17.0, 300.0),
        (24.0, 250.0),
        (29.5, 0.0),
    ] {
        assert_eq!(probe.at(t), want, "t = {t} s");
    }
    // 20 s: two trapezoids (to 15 s), then rest.
    let probe = control::probe_programme(20.0).unwrap();
    assert_eq!(probe.at(10.0), 250.0);
    assert!(probe.pulsewidths_us[15 * 25..].iter().all(|&p| p == 0.0));
    // Below one trapezoid there is no built-in probe.
    assert!(control::probe_programme(7.9).is_none());
}

#[test]
fn calibration_before_control_recovers_a_tired_muscle_and_a_shifted_sensor() {
    use fesknee::model::moments::fatigue::Fatigue;
    let model = fesknee::model::ModelFile {
        fatigue: Some(Fatigue::from_array([0.3, 60.0, 1200.0])),
        ..crate::common::complete_model()
    };
    let leg = fesknee::engine::LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    let stepping = fesknee::sim::truth::STEPPING;
    // The plant is the model itself, its muscle at 70 % and its goniometer 2° high (exact
    // readings but for 0.01° resolution).
    let (fitness, offset) = (0.7, 2.0);
    let mut plant = control::model_plant_at(&model, &leg, stepping, fitness).unwrap();
    let mut goniometer = OnlineGoniometer::new(0.0, 1).with_offset(offset);
    let probe = control::probe_programme(15.0).unwrap();
    let c = control::calibrate(
        &mut plant,
        &model,
        (&subject(), &leg),
        probe.clone(),
        &mut goniometer,
    )
    .unwrap();
    assert!(
        (c.state.fitness - fitness).abs() < 0.01,
        "{}",
        c.state.fitness
    );
    assert!(
        (c.state.offset_deg - offset).abs() < 0.05,
        "{}",
        c.state.offset_deg
    );
    assert_eq!(c.run.time_s.len(), 15 * 25);
    // The calibrated feedforward has run the probe through the model's fatigue: its fitness at
    // the task's start is the plant's.
    let task = Task::Hold { target: 40.0 };
    let ff = control::FeedForward::calibrated(&model, task, c.state.fitness, &probe).unwrap();
    let plant_fitness = plant.moments.fitness().unwrap();
    assert!(plant_fitness < fitness, "the probe tires the muscle");
    assert!(
        (ff.fitness() - plant_fitness).abs() < 0.01,
        "{} vs {plant_fitness}",
        ff.fitness()
    );
    // The task's clock starts at 0 after the probe.
    let run = control::run(
        &mut plant.leg,
        &mut plant.moments,
        Design::default_for(ControllerKind::FfPid)
            .calibrated_stimulator(&model, task, &c)
            .unwrap()
            .as_mut(),
        &task,
        &mut goniometer,
        1.0,
    )
    .unwrap();
    assert_eq!(run.time_s[0], 0.0);
    // (The plant's clock sums 1 ms steps: to 1e-6 s.)
    assert!((run.time_s[1] - 0.04).abs() < 1e-6, "{}", run.time_s[1]);
}
