//! The synthetic experiments behave as SPEC §4 says (and as the reference predicts).

use std::path::Path;

use fesknee::apps::experiment::{Fes, Goniometer, Pendulum};
use fesknee::dynamics::{LegGeometry, RigidShankFoot, Rk4Plant};
use fesknee::engine::LegModel;
use fesknee::formats::stimulation::PulseTrain;
use fesknee::model::subject::Subject;
use fesknee::sim::truth::{STEPPING, passive_equilibrium, reference_moments};
use fesknee::sim::{Trajectory, simulate_angles};

fn truth() -> Subject {
    Subject::load(Path::new("scenes/subjects/s1-truth.toml")).unwrap()
}

fn leg() -> LegModel {
    LegModel::load(Path::new("urdf/leg.urdf")).unwrap()
}

/// Local extrema (time, angle in degrees) of a trajectory.
fn extrema(traj: &Trajectory) -> Vec<(f64, f64)> {
    let th: Vec<f64> = traj.theta.iter().map(|t| t.to_degrees()).collect();
    (1..th.len() - 1)
        .filter(|&i| (th[i] - th[i - 1]) * (th[i + 1] - th[i]) < 0.0)
        .map(|i| (traj.time[i], th[i]))
        .collect()
}

#[test]
fn pendulum_test_matches_spec_4_3() {
    let s = truth();
    let traj = Pendulum::default().simulate(&s, &leg()).unwrap();
    let ext = extrema(&traj);
    let first_min = ext[0];
    let last2: Vec<f64> = traj
        .time
        .iter()
        .zip(&traj.theta)
        .filter(|(t, _)| **t >= 10.0)
        .map(|(_, a)| a.to_degrees())
        .collect();
    let rest = last2.iter().sum::<f64>() / last2.len() as f64;
    let minima: Vec<f64> = ext.iter().filter(|e| e.1 < rest).map(|e| e.0).collect();
    let period = (minima[3] - minima[0]) / 3.0;
    let visible = ext.iter().filter(|e| (e.1 - rest).abs() > 2.0).count() as f64 / 2.0;
    let relaxation = (70.0 - first_min.1) / (70.0 - rest);
    let equilibrium = passive_equilibrium(&s).unwrap().to_degrees();
    println!(
        "first flexion peak {:.2}° at {:.3} s, period {period:.3} s, {visible} oscillations > 2°, rest {rest:.2}° (equilibrium {equilibrium:.2}°), relaxation index {relaxation:.3}",
        first_min.1, first_min.0
    );
    // SPEC §4.3: about −37°, ≈1.3 s, about 8 oscillations, rest ≈ +5.5°, R ≈ 1.66.
    assert!(
        (first_min.1 + 37.0).abs() < 1.5,
        "first peak {}",
        first_min.1
    );
    assert!((period - 1.3).abs() < 0.1, "period {period}");
    assert!((6.0..=10.0).contains(&visible), "{visible}");
    assert!((rest - 5.5).abs() < 1.0, "rest {rest}");
    assert!((relaxation - 1.66).abs() < 0.05, "{relaxation}");
}

#[test]
fn pendulum_on_rapier_agrees_with_the_rk4_rigid_body() {
    let s = truth();
    let traj = Pendulum::default().simulate(&s, &leg()).unwrap();
    let mut rk4 = Rk4Plant::new(
        RigidShankFoot::new(s.body()),
        LegGeometry::of(&s),
        70f64.to_radians(),
        0.0,
        STEPPING.dt,
    );
    let reference = simulate_angles(
        &mut rk4,
        &mut reference_moments(&s, false).unwrap(),
        &|_| 0.0,
        12_000,
    )
    .unwrap();
    let d = traj
        .theta
        .iter()
        .zip(&reference)
        .map(|(a, b)| (a - b).abs().to_degrees())
        .fold(0.0, f64::max);
    println!("rapier vs RK4, reference pendulum: max |dθ| = {d:.4}°");
    assert!(d <= 0.1, "{d}");
}

fn constant(pw: f64, duration_s: f64, from_s: f64) -> PulseTrain {
    PulseTrain::from_fn(duration_s, |t| if t >= from_s { pw } else { 0.0 })
}

#[test]
fn no_motion_below_the_recruitment_threshold() {
    let s = truth();
    let rest = passive_equilibrium(&s).unwrap();
    let traj = Fes {
        programme: constant(131.0, 3.0, 0.5),
    }
    .simulate(&s, &leg())
    .unwrap();
    let moved = traj
        .theta
        .iter()
        .map(|t| (t - rest).abs().to_degrees())
        .fold(0.0, f64::max);
    assert!(moved < 0.01, "moved {moved}°");
    assert!(traj.internal[0].1.iter().all(|&a| a == 0.0));
}

#[test]
fn plateau_angle_rises_with_pulsewidth() {
    let s = truth();
    let plateaus: Vec<f64> = [150.0, 200.0, 250.0, 300.0, 350.0]
        .iter()
        .map(|&pw| {
            let traj = Fes {
                programme: constant(pw, 6.0, 0.5),
            }
            .simulate(&s, &leg())
            .unwrap();
            let tail: Vec<f64> = traj
                .time
                .iter()
                .zip(&traj.theta)
                .filter(|(t, _)| **t >= 5.0)
                .map(|(_, a)| a.to_degrees())
                .collect();
            tail.iter().sum::<f64>() / tail.len() as f64
        })
        .collect();
    println!("plateaus at 150..350 µs: {plateaus:.1?}");
    assert!(
        plateaus.windows(2).all(|w| w[1] > w[0] + 1.0),
        "{plateaus:?}"
    );
}

#[test]
fn activation_follows_the_analytic_first_order_response() {
    let s = truth();
    let a = s.active_reference.unwrap();
    let (t0, pw) = (1.0, 250.0);
    let traj = Fes {
        programme: constant(pw, 3.0, t0),
    }
    .simulate(&s, &leg())
    .unwrap();
    let (_, activation) = &traj.internal[0];
    let r = 1.0 - (-(pw - 131.4) / 194.1f64).exp();
    let mut worst: f64 = 0.0;
    for (t, act) in traj.time.iter().zip(activation) {
        // τ_a ȧ = r(PW(t − δ)) − a with a step at t0: a = r (1 − e^(−(t − t0 − δ)/τ_a)).
        let expected = if *t <= t0 + a.delay_s {
            0.0
        } else {
            r * (1.0 - (-(t - t0 - a.delay_s) / a.activation_time_s).exp())
        };
        worst = worst.max((act - expected).abs());
    }
    assert!(worst < 1e-3 * r, "worst {worst}");
    // The lag: 63 % of the step is reached τ_a after the delay.
    let i = traj
        .time
        .iter()
        .position(|&t| (t - (t0 + a.delay_s + a.activation_time_s)).abs() < 1e-6)
        .unwrap();
    assert!((activation[i] / r - (1.0 - (-1f64).exp())).abs() < 1e-3);
}

#[test]
fn goniometer_noise_is_unbiased_with_the_stated_sd_and_seeded() {
    // One hour at 20 Hz of a leg at rest: the samples are the noise.
    let traj = Trajectory {
        time: vec![0.0, 3600.0],
        theta: vec![0.0, 0.0],
        ..Default::default()
    };
    let g = Goniometer {
        noise_deg: 1.0,
        seed: 42,
        ..Default::default()
    };
    let trial = g.measure(&traj, false);
    assert_eq!(trial.len(), 72_001);
    let n = trial.len() as f64;
    let mean = trial.knee_angle_deg.iter().sum::<f64>() / n;
    let sd = (trial
        .knee_angle_deg
        .iter()
        .map(|x| (x - mean).powi(2))
        .sum::<f64>()
        / (n - 1.0))
        .sqrt();
    println!("noise mean {mean:.4}°, sd {sd:.4}°");
    // Standard error of the mean 1/√72001 ≈ 0.0037°; of the SD ≈ 0.0026°.
    assert!(
        mean.abs() < 0.015 && (sd - 1.0).abs() < 0.012,
        "{mean} {sd}"
    );
    assert!(
        trial
            .knee_angle_deg
            .iter()
            .all(|x| (x * 100.0 - (x * 100.0).round()).abs() < 1e-6),
        "0.01° resolution"
    );
    assert_eq!(
        g.measure(&traj, false).to_csv(),
        trial.to_csv(),
        "same seed, same file"
    );
    assert_ne!(
        Goniometer { seed: 43, ..g }.measure(&traj, false).to_csv(),
        trial.to_csv()
    );
}

#[test]
fn pendulum_trial_starts_at_release_at_20_hz() {
    let traj = Pendulum::default().simulate(&truth(), &leg()).unwrap();
    let trial = Goniometer {
        noise_deg: 0.0,
        ..Default::default()
    }
    .measure(&traj, false);
    assert_eq!(trial.len(), 241);
    assert_eq!((trial.time_s[0], trial.knee_angle_deg[0]), (0.0, 70.0));
    assert!((trial.time_s[1] - 0.05).abs() < 1e-12);
}

#[test]
fn absurd_experiment_settings_are_refused_before_simulating() {
    let (s, leg) = (truth(), leg());
    let refused = |pendulum: Pendulum, goniometer: Goniometer, option: &str| {
        let e = pendulum
            .trial(&s, &leg, &goniometer)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with(option), "{e}");
    };
    let ok = Goniometer::default();
    let rate = |rate_hz| Goniometer { rate_hz, ..ok };
    refused(
        Pendulum::default(),
        rate(0.0),
        "rate_hz must be in (0, 1000] Hz",
    );
    refused(Pendulum::default(), rate(f64::NAN), "rate_hz");
    refused(Pendulum::default(), rate(5000.0), "rate_hz");
    let noise = Goniometer {
        noise_deg: -1.0,
        ..ok
    };
    refused(Pendulum::default(), noise, "noise_deg must be in [0, 10]");
    let swing = |release_deg, duration_s| Pendulum {
        release_deg,
        duration_s,
    };
    refused(
        swing(f64::NAN, 12.0),
        ok,
        "release_deg must lie within ±120°",
    );
    // Past the leg's end stop (urdf/leg.urdf: 100°, 10° past full extension).
    refused(
        swing(110.0, 12.0),
        ok,
        "release_deg must lie within the knee's range in urdf/leg.urdf (-177.6° to 100.0°), got 110",
    );
    refused(swing(70.0, 0.0), ok, "duration_s must be in (0, 3600] s");
    refused(swing(70.0, 1e9), ok, "duration_s");
    for scale in [0.0, -1.0, 1.7, f64::NAN] {
        let e = Fes::default_training(scale).unwrap_err().to_string();
        assert!(e.starts_with("scale must be in (0, 1.667]"), "{e}");
    }
    // 500 / 300: the largest scale that keeps the 300 µs peak deliverable.
    let top = Fes::default_training(500.0 / 300.0).unwrap();
    assert_eq!(
        top.programme
            .pulsewidths_us
            .iter()
            .fold(0.0f64, |m, &p| m.max(p)),
        500.0
    );
}
