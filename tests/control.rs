//! The closed loop and the PID, against hand cases and the exact sampled-data response of a
//! linear plant.

mod common;

use std::path::Path;
use std::sync::{Arc, Mutex};

use fesknee::control::{self, OnlineGoniometer, Pid, PidGains, Stimulator, Task};
use fesknee::dynamics::{LegGeometry, RigidBody, Rk4Plant};
use fesknee::moments::{KneeMoment, KneeState, MomentSet, SpringDamper};
use fesknee::subject::Subject;
use nalgebra::{Matrix3, Vector3};

fn subject() -> Subject {
    Subject::load(Path::new("scenes/subjects/s1.toml")).unwrap()
}

/// A zero-gravity rigid knee stepped by RK4 at 1 ms.
fn linear_plant(theta0: f64) -> Rk4Plant<RigidBody> {
    let rigid = RigidBody {
        gravity: 0.0,
        ..RigidBody::new(subject().body())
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
        let mut p = control::truth_plant(&truth, &leg, fesknee::experiment::STEPPING).unwrap();
        let task = Task::parse("sine:0.2:20:60", p.rest_deg).unwrap();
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
    let e = Task::parse("sine:0:20:60", 5.0).unwrap_err().to_string();
    assert!(
        e.starts_with("--task `sine:0:20:60`: need 0 < HZ ≤ 5"),
        "{e}"
    );
    assert!(Task::parse("ramp:3", 5.0).is_err());
}

#[test]
fn tuning_on_a_model_is_seeded_bounded_and_never_worse_than_its_start() {
    let model = common::complete_model();
    let leg = fesknee::engine::LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    let stepping = fesknee::engine::Stepping {
        dt: 0.002,
        substeps: 1,
    };
    let rest = control::model_plant(&model, &leg, stepping)
        .unwrap()
        .rest_deg;
    let task = Task::parse("step:40", rest).unwrap();
    let tuning = control::Tuning::new(
        &model,
        &leg,
        stepping,
        task,
        2.0,
        (1.0, 3),
        PidGains::default(),
    );
    let quiet = &mut |_: &fesknee::optim::GenerationStats| {};
    let a = tuning.tune(3, 5, quiet).unwrap();
    assert_eq!(a, tuning.tune(3, 5, quiet).unwrap());
    assert!(a.check().is_ok(), "{a:?}");
    assert!((0.0..=10.0).contains(&a.kp) && (0.0..=300.0).contains(&a.bias_us));
    let (start, tuned) = (
        tuning.rms(PidGains::default()).unwrap(),
        tuning.rms(a).unwrap(),
    );
    println!("step RMS on the model: {start:.3}° → {tuned:.3}°");
    assert!(tuned <= start);
}
