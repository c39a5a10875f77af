//! Sessions (SPEC §4.5): the fitness ODE against its closed form, the session's stimulation
//! schedule, session files refused field by field, and per-trial weights by hand.

use std::cell::Cell;
use std::path::{Path, PathBuf};
use std::rc::Rc;

use fesknee::formats::session::{Kind, Role, Session};
use fesknee::formats::stimulation::PulseTrain;
use fesknee::identify::schedule::{Entry, Schedule};
use fesknee::identify::session::trial_weights;
use fesknee::model::moments::activation::Activation;
use fesknee::model::moments::fatigue::{Fatigue, Fatigued};
use fesknee::model::moments::{KneeMoment, KneeState};

/// A moment of 10 Nm at a constant activation: only what [`Fatigued`] reads of it.
struct Held(f64);

impl KneeMoment for Held {
    fn name(&self) -> &str {
        "held"
    }
    fn moment(&self, _: &KneeState) -> f64 {
        10.0
    }
    fn activation(&self) -> Option<f64> {
        Some(self.0)
    }
}

const FATIGUE: Fatigue = Fatigue {
    min_fitness: 0.3,
    fatigue_time_s: 60.0,
    recovery_time_s: 1200.0,
};

/// The closed form of `ḟ = (f_min − f) a/T_fat + (1 − f)(1 − a)/T_rec` at constant `a`,
/// written out here from the ODE.
fn closed_form(f: &Fatigue, f0: f64, a: f64, t: f64) -> f64 {
    let k = a / f.fatigue_time_s + (1.0 - a) / f.recovery_time_s;
    let f_inf = (f.min_fitness * a / f.fatigue_time_s + (1.0 - a) / f.recovery_time_s) / k;
    f_inf + (f0 - f_inf) * (-k * t).exp()
}

#[test]
fn fitness_falls_and_recovers_as_the_closed_form_of_its_ode() {
    // Stepped at 1 ms for 90 s under a = 0.6 from a fresh muscle: every step exact.
    let mut m = Fatigued::new(Box::new(Held(0.6)), Some(FATIGUE), 1.0);
    let s = KneeState::default();
    for _ in 0..90_000 {
        m.advance(&s, 0.001);
    }
    let want = closed_form(&FATIGUE, 1.0, 0.6, 90.0);
    assert!(
        (m.fitness() - want).abs() < 1e-9,
        "{} vs {want}",
        m.fitness()
    );
    // Hand numbers: k = 0.6/60 + 0.4/1200 = 0.0103333/s, f∞ = (0.003 + 0.000333)/k = 0.32258.
    assert!((want - (0.322_580_6 + 0.677_419_4 * (-0.93f64).exp())).abs() < 1e-6);
    // The moment is scaled by the fitness.
    assert!((m.moment(&s) - 10.0 * m.fitness()).abs() < 1e-12);
    // Then 10 min of rest: 1 − (1 − f) e^(−600/1200).
    let tired = m.fitness();
    let rested = FATIGUE.recover(tired, 600.0);
    assert!((rested - (1.0 - (1.0 - tired) * (-0.5f64).exp())).abs() < 1e-12);
    // The ODE itself: a small step's slope is its right-hand side.
    for (f, a) in [(0.9, 0.3), (0.5, 1.0), (0.4, 0.0)] {
        let h = 1e-6;
        let slope = (FATIGUE.advance(f, a, h) - f) / h;
        let rhs = (0.3 - f) * a / 60.0 + (1.0 - f) * (1.0 - a) / 1200.0;
        assert!((slope - rhs).abs() < 1e-9, "f {f}, a {a}: {slope} vs {rhs}");
    }
}

#[test]
fn the_activation_rises_with_tau_and_falls_with_tau_d_as_the_closed_form_of_each_piece() {
    // r(400 µs) from 1 s to 3 s, 50.5 ms of dead time (so the delayed input switches inside a
    // 1 ms step), then nothing: τ 0.1 s while it rises, τ_d 0.5 s while it falls.
    let stage = Activation {
        time_constant_s: 0.1,
        deactivation_time_constant_s: Some(0.5),
        delay_s: 0.0505,
        threshold_us: 100.0,
        scale_us: 200.0,
    };
    let r = 1.0 - (-1.5f64).exp();
    assert_eq!(stage.recruitment(400.0), r);
    let on = |t: f64| r * (1.0 - (-(t - 1.0505) / 0.1f64).exp());
    let closed = |t: f64| match t {
        t if t <= 1.0505 => 0.0,
        t if t <= 3.0505 => on(t),
        t => on(3.0505) * (-(t - 3.0505) / 0.5f64).exp(),
    };
    let mut lag = stage.lag();
    let dt = 0.001;
    let mut worst = 0.0f64;
    for i in 0..5000 {
        let x = if (1000..3000).contains(&i) { r } else { 0.0 };
        lag.advance(i as f64 * dt, x, dt);
        worst = worst.max((lag.value() - closed((i + 1) as f64 * dt)).abs());
    }
    assert!(worst < 1e-9, "{worst}");
    // Without τ_d, the lag falls with τ (the papers' and the reference plant's one lag).
    let one = Activation {
        deactivation_time_constant_s: None,
        ..stage
    };
    assert_eq!(one.deactivation(), 0.1);
}

#[test]
fn fatigue_outside_its_domain_names_the_field() {
    let bad = Fatigue {
        recovery_time_s: -1.0,
        ..FATIGUE
    };
    assert_eq!(bad.validate().unwrap_err().0, "recovery_time_s");
    let slow = Fatigue {
        fatigue_time_s: 2000.0,
        ..FATIGUE
    };
    let (field, reason) = slow.check_ranges().unwrap_err();
    assert_eq!(field, "fatigue_time_s");
    assert!(reason.contains("[5, 900]"), "{reason}");
}

#[test]
fn the_schedule_carries_the_fitness_through_stimulation_and_rest() {
    // 30 s at a constant 400 µs from 10 s, then 5 min of rest, then a second trial. A fast
    // lag (τ 10 ms, no delay) holds a ≈ r(400) = 1 − e^(−2) nearly from the start.
    let stage = Activation {
        time_constant_s: 0.01,
        deactivation_time_constant_s: None,
        delay_s: 0.0,
        threshold_us: 0.0,
        scale_us: 200.0,
    };
    let programme = PulseTrain::from_fn(30.0, |_| 400.0);
    let schedule = Schedule {
        entries: vec![
            Entry {
                start_s: 10.0,
                duration_s: 30.0,
                programme: Some(programme),
            },
            Entry {
                start_s: 340.0,
                duration_s: 20.0,
                programme: None,
            },
        ],
    };
    let starts = schedule.fitness_at_starts(&stage, &FATIGUE, 0.001);
    assert_eq!(starts[0], 1.0);
    let a = 1.0 - (-2.0f64).exp();
    let tired = closed_form(&FATIGUE, 1.0, a, 30.0);
    let want = 1.0 - (1.0 - tired) * (-300.0f64 / 1200.0).exp();
    // The lag's first 10 ms below a: an error of order τ/T_fat.
    assert!((starts[1] - want).abs() < 2e-4, "{} vs {want}", starts[1]);
    // During the first trial, the fitness at each sample time.
    let during = schedule.fitness_during(0, &[0.0, 15.0, 29.5], (&stage, &FATIGUE), 0.001);
    for (f, t) in during.iter().zip([0.0, 15.0, 29.5]) {
        let want = closed_form(&FATIGUE, 1.0, a, t);
        assert!((f - want).abs() < 2e-4, "at {t} s: {f} vs {want}");
    }
    // By hand: k = 0.01452/s, f∞ = 0.3055, after 30 s 0.755; rested 5 min, 0.809.
    assert!((starts[1] - 0.809).abs() < 1e-3, "{}", starts[1]);
    // The whole session's curve (for a recording): in session seconds, every 0.5 s of the
    // first trial on its closed form, then each entry's start.
    let curve = schedule.fitness_curve((&stage, &FATIGUE), 0.001, 0.5);
    assert_eq!(curve[0], [10.0, 1.0]);
    assert_eq!(curve.len(), 1 + 60 + 1);
    for &[t, f] in &curve[1..61] {
        let want = closed_form(&FATIGUE, 1.0, a, t - 10.0);
        assert!((f - want).abs() < 2e-4, "at {t} s: {f} vs {want}");
    }
    assert_eq!(curve[61], [340.0, starts[1]]);
}

#[test]
fn each_trial_weighs_as_its_own_mse() {
    // 100 samples at MSE 2 and 300 at MSE 6: per sample the stack's mean square is
    // (200 + 1800)/400 = 5; weighted, it is the mean of the MSEs, 4.
    let w = trial_weights(&[100, 300]);
    assert!((w[0] - 2f64.sqrt()).abs() < 1e-12);
    assert!((w[1] - (2.0f64 / 3.0).sqrt()).abs() < 1e-12);
    let stacked = (w[0] * w[0] * 100.0 * 2.0 + w[1] * w[1] * 300.0 * 6.0) / 400.0;
    assert!((stacked - 4.0).abs() < 1e-12);
}

/// A folder with two trial CSVs (a pendulum and an FES trial, 2 s each at 20 Hz) and a
/// programme.
fn folder(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fesknee-session-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut pendulum = String::from("time_s,knee_angle_deg\n");
    let mut fes = String::from("time_s,knee_angle_deg,pulsewidth_us\n");
    for i in 0..=40 {
        let t = i as f64 / 20.0;
        pendulum.push_str(&format!("{t},{}\n", 70.0 - t));
        fes.push_str(&format!("{t},5,{}\n", if t > 1.0 { 200 } else { 0 }));
    }
    std::fs::write(dir.join("p.csv"), pendulum).unwrap();
    std::fs::write(dir.join("f.csv"), fes).unwrap();
    std::fs::write(
        dir.join("prog.csv"),
        "time_s,pulsewidth_us\n0,0\n1,300\n9,0\n",
    )
    .unwrap();
    dir
}

fn load(dir: &Path, toml: &str) -> Result<Session, String> {
    let path = dir.join("session.toml");
    std::fs::write(&path, toml).unwrap();
    Session::load(&path).map_err(|e| e.to_string())
}

#[test]
fn a_session_reads_its_trials_in_time_order() {
    let dir = folder("ok");
    let s = load(
        &dir,
        r#"
subject = "S1"
[[trial]]
kind = "pendulum"
role = "fit"
file = "p.csv"
start_clock = "10:00:00"
[[trial]]
name = "burst"
kind = "fes"
role = "history"
programme = "prog.csv"
start_clock = "10:00:30"
[[trial]]
kind = "fes"
role = "validate"
file = "f.csv"
start_clock = "10:01:30.5"
"#,
    )
    .unwrap();
    let names: Vec<&str> = s.trials.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(names, ["p", "burst", "f"]);
    let starts: Vec<f64> = s.trials.iter().map(|t| t.start_s).collect();
    assert_eq!(starts, [0.0, 30.0, 90.5]);
    assert_eq!(s.trials[0].kind, Kind::Pendulum);
    assert_eq!(s.trials[1].role, Role::History);
    // The history lasts as long as its programme (to 9 s), the trials to their last sample.
    assert!((s.trials[1].duration_s() - 9.0).abs() < 0.05);
    assert_eq!(s.trials[2].duration_s(), 2.0);
    // The FES trial's programme is its column held: 200 µs after 1 s.
    let p = s.trials[2].programme.as_ref().unwrap();
    assert_eq!((p.at(0.5), p.at(1.5)), (0.0, 200.0));
}

#[test]
fn a_programme_file_is_read_on_its_trial_files_clock() {
    // A goniometer and a stimulator log recorded together: both on a clock at 1000 s (the
    // trial `late.csv`: 2 s at 20 Hz from 1000 s; its log 300 µs from 1001 s to 1009 s).
    let dir = folder("clock");
    let mut late = String::from("time_s,knee_angle_deg\n");
    for i in 0..=40 {
        late.push_str(&format!("{},5\n", 1000.0 + i as f64 / 20.0));
    }
    std::fs::write(dir.join("late.csv"), late).unwrap();
    std::fs::write(
        dir.join("late-prog.csv"),
        "time_s,pulsewidth_us\n1000,0\n1001,300\n1009,0\n",
    )
    .unwrap();
    let fes = |file: &str, programme: &str| {
        format!(
            "subject = \"S1\"\n[[trial]]\nkind = \"fes\"\nrole = \"fit\"\nfile = \"{file}\"\nprogramme = \"{programme}\"\nstart_s = 0\n"
        )
    };
    let s = load(&dir, &fes("late.csv", "late-prog.csv")).unwrap();
    // The trial's zero is its first sample, 1000 s: the pulses start 1 s in, as in `prog.csv`
    // (the same programme from 0 s) beside a trial from 0 s.
    let p = s.trials[0].programme.as_ref().unwrap();
    let same = load(&dir, &fes("f.csv", "prog.csv")).unwrap();
    assert_eq!(p, same.trials[0].programme.as_ref().unwrap());
    assert_eq!(
        (p.at(0.96), p.at(1.0), p.at(8.96), p.at(9.0)),
        (0.0, 300.0, 300.0, 0.0)
    );
    // A history entry has no trial: its log counts from its own first row.
    let history = |programme: &str| {
        format!(
            "[[trial]]\nkind = \"fes\"\nrole = \"history\"\nprogramme = \"{programme}\"\nstart_s = 30\n"
        )
    };
    let logged = load(
        &dir,
        &(fes("late.csv", "late-prog.csv") + &history("late-prog.csv")),
    );
    let from_zero = load(&dir, &(fes("f.csv", "prog.csv") + &history("prog.csv")));
    assert_eq!(
        logged.unwrap().trials[1].programme,
        from_zero.unwrap().trials[1].programme
    );
    // Logs on two different clocks deliver no pulse while the trial runs: refused, naming
    // the field and both spans.
    for (file, programme, want) in [
        ("late.csv", "prog.csv", "1000 s to 1002 s"),
        ("f.csv", "late-prog.csv", "its first pulse at 1001 s"),
    ] {
        let e = load(&dir, &fes(file, programme)).unwrap_err();
        for w in [
            "trial[0].programme",
            "delivers no pulse while the trial runs",
            want,
        ] {
            assert!(e.contains(w), "`{w}` not in: {e}");
        }
    }
    // A goniometer and stimulator logging on the Unix clock (seconds since 1970): the same
    // programme, relative to the trial's first sample.
    let epoch = 1_766_000_000.0;
    let mut unix = String::from("time_s,knee_angle_deg\n");
    for i in 0..=40 {
        unix.push_str(&format!("{},5\n", epoch + i as f64 / 20.0));
    }
    std::fs::write(dir.join("unix.csv"), unix).unwrap();
    std::fs::write(
        dir.join("unix-prog.csv"),
        format!(
            "time_s,pulsewidth_us\n{epoch},0\n{},300\n{},0\n",
            epoch + 1.0,
            epoch + 9.0
        ),
    )
    .unwrap();
    let s = load(&dir, &fes("unix.csv", "unix-prog.csv")).unwrap();
    assert_eq!(s.trials[0].programme, same.trials[0].programme);
    // Beside a trial from 0 s, that log would be 56 years of pulses: refused, naming the
    // file, its line and the field.
    let e = load(&dir, &fes("f.csv", "unix-prog.csv"))
        .unwrap_err()
        .to_string();
    for w in ["unix-prog.csv:4", "time_s", "more than 3600 s after 0 s"] {
        assert!(e.contains(w), "`{w}` not in: {e}");
    }
}

#[test]
fn a_bad_session_is_refused_naming_the_field() {
    let dir = folder("bad");
    let trial = |kind: &str, role: &str, extra: &str| {
        format!("[[trial]]\nkind = \"{kind}\"\nrole = \"{role}\"\n{extra}\n")
    };
    let cases: Vec<(String, &[&str])> = vec![
        (
            trial("pendulum", "fit", "file = \"p.csv\"\nstart_s = 100")
                + &trial("fes", "fit", "file = \"f.csv\"\nstart_s = 50"),
            &["trial[1].start_s", "out of time order"],
        ),
        (
            trial("pendulum", "fit", "file = \"p.csv\"\nstart_s = 0")
                + &trial("fes", "fit", "file = \"f.csv\"\nstart_s = 1.5"),
            &["trial[1].start_s", "overlaps trial[0]", "0 s to 2 s"],
        ),
        (
            trial("fes", "fit", "file = \"missing.csv\"\nstart_s = 0"),
            &["trial[0].file", "missing.csv does not exist"],
        ),
        (
            trial("fes", "history", "start_s = 0"),
            &["trial[0].programme", "missing"],
        ),
        (
            trial(
                "pendulum",
                "fit",
                "file = \"p.csv\"\nprogramme = \"prog.csv\"\nstart_s = 0",
            ),
            &["trial[0].programme", "not stimulated"],
        ),
        (
            trial("pendulum", "fit", "file = \"p.csv\"\nstart_s = 0")
                + &trial("fes", "fit", "file = \"f.csv\"\nstart_clock = \"10:00:00\""),
            &["trial[0].start_s", "one form"],
        ),
        (
            trial("fes", "fit", "file = \"f.csv\"\nstart_clock = \"25:00:00\""),
            &["trial[0].start_clock", "HH:MM:SS"],
        ),
        (
            trial("fes", "fit", "file = \"f.csv\"\nstart_s = -3"),
            &["trial[0].start_s", "[0, 86400]"],
        ),
        (
            trial("fes", "fit", "file = \"f.csv\""),
            &["trial[0].start_s", "missing"],
        ),
        (
            trial(
                "fes",
                "fit",
                "file = \"f.csv\"\nstart_s = 0\nimport = { angle_from = \"sideways\" }",
            ),
            &["trial[0].import.angle_from", "sideways"],
        ),
        (
            trial("fes", "sometimes", "file = \"f.csv\"\nstart_s = 0"),
            &["not a session file", "sometimes"],
        ),
        (String::new(), &["no [[trial]]"]),
    ];
    for (toml, want) in cases {
        let e = load(&dir, &toml).unwrap_err();
        assert!(e.contains("session.toml"), "{e}");
        for w in want {
            assert!(e.contains(w), "`{w}` not in: {e}\n{toml}");
        }
    }
}

/// `model`'s leg under `programme`, its muscle starting at `fitness`, read noise-free at
/// 20 Hz for `samples` intervals by a sensor reading `offset` degrees high: the trial, and the
/// true angles.
fn noise_free_trial(
    model: &fesknee::model::ModelFile,
    programme: &PulseTrain,
    samples: usize,
    (fitness, offset): (f64, f64),
) -> (fesknee::formats::trial::Trial, Vec<f64>) {
    use fesknee::engine::LegModel;
    use fesknee::identify::TrialSeries;
    use fesknee::identify::stage2::ActiveProblem;
    use fesknee::model::subject::Subject;
    let subject = Subject::load(Path::new("scenes/subjects/s1.toml")).unwrap();
    let leg = LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    let time_s: Vec<f64> = (0..=samples).map(|i| i as f64 / 20.0).collect();
    let placeholder = TrialSeries {
        angle_deg: vec![0.0; time_s.len()],
        time_s: time_s.clone(),
    };
    let problem =
        ActiveProblem::for_model(placeholder, programme.clone(), &subject, leg, model).unwrap();
    let active = model
        .active
        .as_ref()
        .unwrap()
        .knee_moment(model.activation.as_ref())
        .unwrap();
    let moment = Fatigued::new(Box::new(active), model.fatigue, fitness);
    let truth = problem
        .evaluator
        .predict(
            problem
                .leg_with(&problem.passive, Box::new(moment))
                .unwrap(),
        )
        .unwrap();
    let trial = fesknee::formats::trial::Trial {
        time_s,
        knee_angle_deg: truth.iter().map(|a| a + offset).collect(),
        ..Default::default()
    };
    (trial, truth)
}

#[test]
fn calibration_on_a_noise_free_trial_recovers_the_known_state() {
    use fesknee::engine::LegModel;
    use fesknee::formats::trial::Trial;
    use fesknee::identify::calibrate::calibrate;
    use fesknee::model::subject::Subject;
    let model = fesknee::model::ModelFile {
        fatigue: Some(FATIGUE),
        ..crate::common::complete_model()
    };
    let subject = Subject::load(Path::new("scenes/subjects/s1.toml")).unwrap();
    let leg = LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    let programme = PulseTrain::default_training(1.0);
    // The known state: a muscle at 60 % of its strength, a sensor reading 2.5° high.
    let (fitness, offset) = (0.6, 2.5);
    let (trial, truth) = noise_free_trial(&model, &programme, 580, (fitness, offset));
    let calibrated = |trial: &Trial| {
        calibrate(
            &model,
            trial,
            Some(programme.clone()),
            12.0,
            &subject,
            leg.clone(),
        )
        .unwrap()
    };
    let c = calibrated(&trial);
    assert!(
        (c.state.fitness - fitness).abs() < 0.01,
        "fitness {}",
        c.state.fitness
    );
    assert!(
        (c.state.offset_deg - offset).abs() < 0.05,
        "offset {}",
        c.state.offset_deg
    );
    assert!(c.rest.mse < 0.01, "rest MSE {}", c.rest.mse);
    // The rest's noise floor: a noise-free trial's, the 0.01° rounding (≈ 1e-5 deg²).
    assert!(
        c.rest.noise_floor.unwrap() < 1e-3,
        "{:?}",
        c.rest.noise_floor
    );
    assert_eq!(c.state.bound_warning(), None);
    // Only the samples after the probe are scored.
    assert_eq!(c.rest_samples, 580 - 240);
    // A muscle at 2 %, below the fitness a calibration searches (0.05–1.5): the fit ends on
    // that bound, and says so.
    let (weak, _) = noise_free_trial(&model, &programme, 580, (0.02, offset));
    let c = calibrated(&weak);
    assert_eq!(c.state.fitness, 0.05);
    let w = c.state.bound_warning().expect("on a bound");
    assert!(
        w.contains("fitness at 0.05 (range 0.05–1.5)") && !w.contains("offset"),
        "{w}"
    );
    // A probe longer than the trial is refused, naming the limits.
    let model_trial = Trial {
        knee_angle_deg: truth.clone(),
        time_s: trial.time_s.clone(),
        ..Default::default()
    };
    let refused = |probe_s: f64| {
        calibrate(
            &model,
            &model_trial,
            Some(PulseTrain::default_training(1.0)),
            probe_s,
            &subject,
            LegModel::load(Path::new("urdf/leg.urdf")).unwrap(),
        )
        .unwrap_err()
        .to_string()
    };
    let e = refused(40.0);
    assert!(e.contains("probe") && e.contains("29.00 s"), "{e}");
    // A probe inside the programme's first second of rest sees no pulse: refused, not a
    // fitness left at its start.
    let e = refused(0.6);
    assert!(
        e.contains("the first 0.60 s") && e.contains("holds no pulse"),
        "{e}"
    );
}

#[test]
fn calibration_recovers_a_weak_muscle_and_a_shifted_sensor_under_500_us() {
    use fesknee::engine::LegModel;
    use fesknee::model::subject::Subject;
    let model = crate::common::complete_model();
    let subject = Subject::load(Path::new("scenes/subjects/s1.toml")).unwrap();
    let leg = LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    // 500 µs after a second of rest, which takes the model's fresh muscle (at 1.5) to the
    // knee's end stop; the trial's muscle is at 20 % and its sensor reads 3° high.
    let programme = PulseTrain::from_fn(31.0, |t| if t < 1.0 { 0.0 } else { 500.0 });
    let (_, strong) = noise_free_trial(&model, &programme, 600, (1.5, 0.0));
    assert!(strong.iter().any(|&a| a > 99.0), "the end stop is 100°");
    let (fitness, offset) = (0.2, 3.0);
    let (trial, _) = noise_free_trial(&model, &programme, 600, (fitness, offset));
    let c = fesknee::identify::calibrate::calibrate(
        &model,
        &trial,
        Some(programme.clone()),
        15.0,
        &subject,
        leg.clone(),
    )
    .unwrap();
    assert!((c.state.fitness - fitness).abs() < 0.01, "{:?}", c.state);
    assert!((c.state.offset_deg - offset).abs() < 0.05, "{:?}", c.state);
    assert!(c.rest.mse < 0.01, "rest MSE {}", c.rest.mse);
    assert_eq!(c.state.bound_warning(), None);
    // A start that is not a state is refused, naming it.
    let e = fesknee::identify::calibrate::calibrate_from(
        &model,
        (&trial, Some(programme)),
        15.0,
        (&subject, leg),
        fesknee::identify::calibrate::Expected {
            fitness: f64::NAN,
            offset_deg: 0.0,
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("must be finite: fitness NaN"), "{e}");
}

#[test]
fn calibration_fits_the_fatigue_too_where_the_session_left_it_unpinned_and_the_probe_shows_it() {
    use fesknee::engine::LegModel;
    use fesknee::identify::calibrate::calibrate;
    use fesknee::model::subject::Subject;
    use fesknee::model::{Estimate, SessionRecord};
    // The truth tires with T_fat = 60 s; the model's session (bursts only) left it at 400 s,
    // unpinned.
    let truth_model = fesknee::model::ModelFile {
        fatigue: Some(FATIGUE),
        ..crate::common::complete_model()
    };
    let unpinned = SessionRecord {
        file: "bursts.toml".into(),
        trials: Vec::new(),
        estimates: vec![Estimate {
            name: "fatigue T_fat (s)".into(),
            value: 400.0,
            std_error: 3000.0,
            white_std_error: 0.0,
            at_bound: false,
        }],
        correlated: Vec::new(),
        correlations: Vec::new(),
        restarts: Vec::new(),
        fatigue_prior: Vec::new(),
    };
    let model = fesknee::model::ModelFile {
        fatigue: Some(Fatigue {
            fatigue_time_s: 400.0,
            ..FATIGUE
        }),
        session: Some(unpinned),
        ..truth_model.clone()
    };
    let subject = Subject::load(Path::new("scenes/subjects/s1.toml")).unwrap();
    let leg = LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    // 50 s of continuous stimulation after a second of rest, the muscle at 80 %, the sensor
    // reading 1° high.
    let programme = PulseTrain::from_fn(51.0, |t| if t < 1.0 { 0.0 } else { 300.0 });
    let (fitness, offset) = (0.8, 1.0);
    let (trial, _) = noise_free_trial(&truth_model, &programme, 1020, (fitness, offset));
    let calibrated = |model: &fesknee::model::ModelFile| {
        calibrate(
            model,
            &trial,
            Some(programme.clone()),
            20.0,
            &subject,
            leg.clone(),
        )
        .unwrap()
    };
    let c = calibrated(&model);
    let t_fat = c
        .state
        .fatigue_time_s
        .expect("the probe shows the muscle tiring");
    assert!((t_fat - 60.0).abs() < 3.0, "T_fat {t_fat}");
    assert!(
        (c.state.fitness - fitness).abs() < 0.02,
        "fitness {}",
        c.state.fitness
    );
    assert!(
        (c.state.offset_deg - offset).abs() < 0.1,
        "offset {}",
        c.state.offset_deg
    );
    assert!(c.rest.mse < 0.05, "rest MSE {}", c.rest.mse);
    // Where the session pinned it (or said nothing), the fatigue time is the model's, and
    // the rest is missed.
    let held = calibrated(&fesknee::model::ModelFile {
        session: None,
        ..model.clone()
    });
    assert_eq!(held.state.fatigue_time_s, None);
    assert!(
        held.rest.mse > 20.0 * c.rest.mse.max(0.01),
        "held {} deg²",
        held.rest.mse
    );
    // A session that left f_min unpinned too, at 0.9 (a recruitment curve alone): both are
    // fitted, and the fitness they predict under the trial's constant activation, by the
    // closed form of the ODE, is the truth's through the rest of it.
    let both = fesknee::model::ModelFile {
        fatigue: Some(Fatigue {
            min_fitness: 0.9,
            fatigue_time_s: 400.0,
            ..FATIGUE
        }),
        session: model.session.clone().map(|mut s| {
            s.estimates.push(Estimate {
                name: "fatigue f_min".into(),
                value: 0.9,
                std_error: 2.0,
                white_std_error: 0.0,
                at_bound: false,
            });
            s
        }),
        ..model.clone()
    };
    let c = calibrated(&both);
    let fitted = Fatigue {
        min_fitness: c.state.min_fitness.expect("f_min unpinned"),
        fatigue_time_s: c.state.fatigue_time_s.expect("T_fat unpinned"),
        ..FATIGUE
    };
    assert!((fitted.min_fitness - 0.3).abs() < 0.02, "{fitted:?}");
    assert!((fitted.fatigue_time_s - 60.0).abs() < 3.0, "{fitted:?}");
    let a = both.activation.as_ref().unwrap().recruitment(300.0);
    for t in [20.0, 35.0, 50.0] {
        let (f, want) = (
            closed_form(&fitted, c.state.fitness, a, t),
            closed_form(&FATIGUE, fitness, a, t),
        );
        assert!((f - want).abs() < 0.01, "fitness at {t} s: {f} vs {want}");
    }
    assert!(c.rest.mse < 0.05, "rest MSE {}", c.rest.mse);
    // With f_min held at 0.9 the muscle cannot tire as far: T_fat alone does not predict the
    // probe's last third better, and the state is fitted alone.
    let t_only = calibrated(&fesknee::model::ModelFile {
        fatigue: both.fatigue,
        ..model
    });
    assert_eq!(
        (t_only.state.min_fitness, t_only.state.fatigue_time_s),
        (None, None)
    );
    assert!(
        t_only.rest.mse > 20.0 * c.rest.mse.max(0.01),
        "f_min held {} deg²",
        t_only.rest.mse
    );
}

#[test]
fn an_fes_trial_starts_from_its_own_measured_rest() {
    use fesknee::engine::LegModel;
    use fesknee::identify::TrialSeries;
    use fesknee::identify::active_problem::Start;
    use fesknee::identify::session::start_of;
    use fesknee::identify::stage2::ActiveProblem;
    use fesknee::identify::validate::predict_complete;
    use fesknee::model::subject::Subject;
    let model = crate::common::complete_model();
    let subject = Subject::load(Path::new("scenes/subjects/s1.toml")).unwrap();
    let leg = LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    let programme = PulseTrain::default_training(1.0);
    let time_s: Vec<f64> = (0..=580).map(|i| i as f64 / 20.0).collect();
    let problem_on = |angle_deg: Vec<f64>| {
        ActiveProblem::for_model(
            TrialSeries {
                angle_deg,
                time_s: time_s.clone(),
            },
            programme.clone(),
            &subject,
            leg.clone(),
            &model,
        )
        .unwrap()
    };
    // The model's own trial from its rest, then read by a sensor 2.5° high.
    let placeholder = problem_on(vec![0.0; time_s.len()]);
    let (_, truth) = predict_complete(&placeholder, &model, 1.0).unwrap();
    let offset = 2.5;
    let rest = placeholder.rest.to_degrees();
    let problem = problem_on(truth.iter().map(|a| a + offset).collect());
    // 21 samples before the first pulse (at 1.04 s), all at the model's rest + the offset.
    let measured = problem.measured_rest_deg().unwrap();
    assert!((measured - (rest + offset)).abs() < 1e-6, "{measured}");

    // Zeroed on its own rest: the offset is found and the trial is the model's exactly.
    let zeroed = problem.starting(start_of(&problem, true));
    assert!(matches!(zeroed.start, Start::Zeroed { .. }));
    assert!((zeroed.offset_deg(zeroed.rest) - offset).abs() < 1e-6);
    let (v, _) = predict_complete(&zeroed, &model, 1.0).unwrap();
    assert!(v.mse < 1e-9, "zeroed MSE {}", v.mse);

    // Read as it is: the leg starts at the measured rest, 2.5° from the model's, no offset.
    let measured_start = problem.starting(start_of(&problem, false));
    assert_eq!(measured_start.offset_deg(measured_start.rest), 0.0);
    let (v, predicted) = predict_complete(&measured_start, &model, 1.0).unwrap();
    // (rapier holds the pose in f32: 1e-6° is its rounding at this angle, and more.)
    assert!((predicted[0] - measured).abs() < 1e-6, "{}", predicted[0]);
    assert!((v.start_deg - measured).abs() < 1e-12);
    assert!(v.mse > 0.1, "an offset it does not model costs: {}", v.mse);

    // At the model's rest (a single trial's fit), the unshifted trial is the model's.
    let late = problem_on(truth.clone()).starting(Start::ModelRest);
    let (v, _) = predict_complete(&late, &model, 1.0).unwrap();
    assert!(v.mse < 1e-9 && (v.start_deg - rest).abs() < 1e-12);
}

#[test]
fn a_free_swing_after_the_last_pulse_starts_at_a_turning_point() {
    use fesknee::apps::experiment::{Fes, Goniometer};
    use fesknee::engine::LegModel;
    use fesknee::identify::TrialSeries;
    use fesknee::identify::free_swing::free_swing;
    use fesknee::model::subject::Subject;
    let truth = Subject::load(Path::new("scenes/subjects/s1-truth.toml")).unwrap();
    let leg = LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    let exact = Goniometer {
        rate_hz: 100.0,
        noise_deg: 0.0,
        seed: 1,
    };
    // The default trapezoids (the last pulse at 28 s), then 10 s of rest.
    let programme = PulseTrain::default_training(1.0).then(&PulseTrain::from_fn(10.0, |_| 0.0));
    let last_pulse = programme
        .pulsewidths_us
        .iter()
        .rposition(|&p| p > 0.0)
        .unwrap() as f64
        / 25.0;
    let (traj, trial) = Fes {
        programme: programme.clone(),
    }
    .trial(&truth, &leg, &exact)
    .unwrap();
    let swing = free_swing(&TrialSeries::of(&trial), &programme, &truth).unwrap();
    // After the last pulse and 5 τ + δ of the nominal stage (1.55 s).
    assert!(swing.start_s >= last_pulse + 1.55, "{}", swing.start_s);
    // At a turning point of the true motion: its velocity there is nearly zero against the
    // swing's fastest, and the angle an extremum of its neighbours 0.1 s either side.
    let at = |t: f64| traj.time.partition_point(|&s| s < t);
    let i = at(swing.start_s);
    let fastest = traj.omega[i..].iter().fold(0.0f64, |m, w| m.max(w.abs()));
    assert!(
        traj.omega[i].abs() < 0.05 * fastest,
        "ω {} of {fastest}",
        traj.omega[i]
    );
    let (before, after) = (
        traj.theta[at(swing.start_s - 0.1)],
        traj.theta[at(swing.start_s + 0.1)],
    );
    assert!(
        (traj.theta[i] - before) * (traj.theta[i] - after) > 0.0,
        "not an extremum"
    );
    assert!((swing.series.time_s[0]).abs() < 1e-12);
    assert!(swing.series.duration_s() > 5.0);

    // An IMU's clock: the same trial with every timestamp jittered by up to ±2 ms and a
    // 0.4 s gap every 3 s finds the same turning point, to within the gap's neighbours.
    let all = TrialSeries::of(&trial);
    let kept: Vec<usize> = (0..all.time_s.len())
        .filter(|&i| all.time_s[i] % 3.0 < 2.6)
        .collect();
    let irregular = TrialSeries {
        time_s: kept
            .iter()
            .map(|&i| all.time_s[i] + 0.002 * ((i * 7919 % 11) as f64 / 5.0 - 1.0))
            .collect(),
        angle_deg: kept.iter().map(|&i| all.angle_deg[i]).collect(),
    };
    let found = free_swing(&irregular, &programme, &truth).unwrap();
    assert!(
        (found.start_s - swing.start_s).abs() < 0.45,
        "{} vs {}",
        found.start_s,
        swing.start_s
    );

    // An IMU at 200 Hz with σ = 1° of noise: one sample's step is within the smoothed
    // noise, so the turning point is judged a smoothing half-width either side; found
    // within 0.05 s of the noise-free one (sample to sample, it came 0.3 s early in a
    // session's recruitment curve, mid-swing).
    let noisy = Goniometer {
        rate_hz: 200.0,
        noise_deg: 1.0,
        seed: 3,
    };
    let (_, imu) = Fes {
        programme: programme.clone(),
    }
    .trial(&truth, &leg, &noisy)
    .unwrap();
    let found = free_swing(&TrialSeries::of(&imu), &programme, &truth).unwrap();
    assert!(
        (found.start_s - swing.start_s).abs() < 0.05,
        "{} vs {}",
        found.start_s,
        swing.start_s
    );

    // Stimulated to its end, or a leg that does not swing: no free swing.
    let to_the_end = PulseTrain::default_training(1.0);
    let (_, stimulated) = Fes {
        programme: to_the_end.clone(),
    }
    .trial(&truth, &leg, &exact)
    .unwrap();
    let short = TrialSeries::of(&stimulated);
    assert!(free_swing(&short, &PulseTrain::from_fn(29.0, |_| 100.0), &truth).is_none());
    let still = TrialSeries {
        time_s: (0..400).map(|k| k as f64 / 10.0).collect(),
        angle_deg: vec![-3.4; 400],
    };
    assert!(free_swing(&still, &to_the_end, &truth).is_none());
}

#[test]
fn an_estimate_is_pinned_inside_its_range_with_a_standard_error_at_most_half_its_value() {
    use fesknee::model::Estimate;
    let estimate = |value: f64, std_error: f64, at_bound: bool| Estimate {
        name: "fatigue T_fat (s)".into(),
        value,
        std_error,
        white_std_error: 0.0,
        at_bound,
    };
    // The default session's T_fat (65.0 ± 1.2 s) and a recruitment curve's alone (516 ± 6000 s).
    assert!(estimate(65.0, 1.2, false).pinned());
    assert!(!estimate(516.0, 6000.0, false).pinned());
    assert!(
        estimate(-10.0, 5.0, false).pinned(),
        "half of |value| is the edge"
    );
    assert!(!estimate(-10.0, 5.01, false).pinned());
    assert!(
        !estimate(3600.0, 0.0, true).pinned(),
        "at a bound says nothing"
    );
    assert!(
        !estimate(2400.0, 0.0, false).pinned(),
        "no standard error: the trials do not move with it"
    );
}

/// An estimate inside its range, with a standard error (none taking errors as independent).
fn estimate(name: &str, value: f64, std_error: f64) -> fesknee::model::Estimate {
    fesknee::model::Estimate {
        name: name.into(),
        value,
        std_error,
        white_std_error: 0.0,
        at_bound: false,
    }
}

#[test]
fn a_session_record_names_only_its_fatigue_parameters_that_are_not_pinned() {
    use fesknee::model::SessionRecord;
    let record = SessionRecord {
        file: "s.toml".into(),
        trials: Vec::new(),
        estimates: vec![
            estimate("recruitment scale (µs)", 137.0, 100.0),
            estimate("fatigue f_min", 0.3, 0.006),
            estimate("fatigue T_fat (s)", 516.0, 6000.0),
            estimate("fatigue T_rec (s)", 1232.0, 28.0),
        ],
        correlated: Vec::new(),
        correlations: Vec::new(),
        restarts: Vec::new(),
        fatigue_prior: Vec::new(),
    };
    assert_eq!(record.unpinned_fatigue(), ["fatigue T_fat (s)"]);
    // What `fit session` and `validate --session` (and Python's `fit_session` and
    // `score_session`, as `UserWarning`s) warn of: a session fit without stage 1 (no pendulum
    // test, no free swing), and the unpinned T_fat.
    let model = fesknee::model::ModelFile {
        session: Some(record.clone()),
        ..Default::default()
    };
    let w = fesknee::identify::session::warnings(&model);
    assert_eq!(w.len(), 2, "{w:?}");
    assert!(
        w[0].contains("no fitting pendulum test") && w[0].contains("nominal"),
        "{}",
        w[0]
    );
    assert!(
        w[1].contains("does not pin the muscle's fatigue (fatigue T_fat (s))"),
        "{}",
        w[1]
    );
    // Every fatigue parameter pinned: nothing on fatigue.
    let mut pinned = record;
    pinned.estimates[2].std_error = 10.0;
    let model = fesknee::model::ModelFile {
        session: Some(pinned),
        ..Default::default()
    };
    let w = fesknee::identify::session::warnings(&model);
    assert_eq!(w.len(), 1, "{w:?}");
}

/// Counts the reports of every stage of a session fit in `seen` and interrupts it (as Ctrl-C
/// does) once `after` of them have been seen, whichever stage is running.
struct Counting(Rc<Cell<usize>>, usize);

impl fesknee::optim::Observer for Counting {
    fn observe(&mut self, _: &fesknee::optim::GenerationStats) {
        self.0.set(self.0.get() + 1);
    }
    fn interrupted(&self) -> bool {
        self.0.get() >= self.1
    }
}

/// A pendulum test and an FES trial, both fitting (in `folder(name)`), and a session fit on a
/// small budget from `seed` that runs every part of each stage (stage 1 with its friction:
/// five parts; stage 2: the smooth form at the search step and its own, then the rendering).
fn small_fit(
    name: &str,
    seed: u64,
) -> (
    PathBuf,
    Session,
    fesknee::identify::session::SessionSettings,
) {
    let dir = folder(name);
    let s = load(
        &dir,
        r#"
subject = "S1"
[[trial]]
kind = "pendulum"
role = "fit"
file = "p.csv"
start_s = 0
[[trial]]
kind = "fes"
role = "fit"
file = "f.csv"
start_s = 60
"#,
    )
    .unwrap();
    let mut settings = fesknee::identify::session::SessionSettings::defaults(seed);
    settings.stage1.population = 6;
    settings.stage1.generations = 3;
    settings.stage1.lm_iterations = 2;
    settings.stage2.generations = 5;
    settings.stage2.render_iterations = 2;
    (dir, s, settings)
}

/// `session::fit` of `settings` with `checkpoint`, interrupted (as Ctrl-C does) after `after`
/// reports of its stages: the model, each part's label with the reports before it, and the
/// reports in all.
fn counted_fit(
    s: &Session,
    settings: &fesknee::identify::session::SessionSettings,
    checkpoint: Option<&Path>,
    after: usize,
) -> (
    Result<fesknee::model::ModelFile, fesknee::identify::session::SessionFitError>,
    Vec<(String, usize)>,
    usize,
) {
    use fesknee::engine::LegModel;
    use fesknee::model::subject::Subject;
    let subject = Subject::load(Path::new("scenes/subjects/s1.toml")).unwrap();
    let leg = LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    let seen = Rc::new(Cell::new(0));
    let mut labels = Vec::new();
    let model = fesknee::identify::session::fit(
        s,
        &subject,
        &leg,
        settings,
        checkpoint,
        &mut |label, _| {
            labels.push((label.to_string(), seen.get()));
            Box::new(Counting(seen.clone(), after)) as Box<dyn fesknee::optim::Observer>
        },
    );
    (model, labels, seen.get())
}

#[test]
fn a_session_fit_killed_in_either_stage_resumes_to_the_uninterrupted_model() {
    use fesknee::identify::session::checkpoint_files;
    let (dir, s, settings) = small_fit("resume", 3);
    let fit =
        |checkpoint: Option<&Path>, after: usize| counted_fit(&s, &settings, checkpoint, after);
    let (straight, labels, reports) = fit(None, usize::MAX);
    let straight = straight.unwrap();
    // Its file loads back as it was written: stage 2's correlation matrix is the same read
    // either way round (a load refuses one that is not symmetric).
    let record = straight.session.as_ref().unwrap();
    assert!(!record.correlations.is_empty());
    for c in &record.correlations {
        let n = c.names.len();
        assert!(n >= 5 && c.matrix.len() == n);
        for i in 0..n {
            assert_eq!(c.matrix[i][i], 1.0);
            for j in 0..n {
                assert_eq!(c.matrix[i][j], c.matrix[j][i], "{:?} [{i}][{j}]", c.names);
            }
        }
    }
    let file = dir.join("written.json");
    straight.save(&file).unwrap();
    let straight = serde_json::to_string(&straight).unwrap();
    let loaded = fesknee::model::ModelFile::load(&file).unwrap();
    assert_eq!(serde_json::to_string(&loaded).unwrap(), straight);
    let stage2_from = labels[1].1;
    assert_eq!(labels[1].0, "stage 2 fit (session)");
    assert!(
        stage2_from > 8 && reports > stage2_from + 5,
        "{labels:?} {reports}"
    );
    let path = dir.join("m.json.checkpoint.json");
    // In stage 1's first search and its last polish; in stage 2 between the smooth form's two
    // polishes, in the second, and in the rendering.
    for after in [
        2,
        stage2_from - 1,
        stage2_from + 2,
        stage2_from + 4,
        reports - 1,
    ] {
        let (e, _, _) = fit(Some(&path), after);
        let e = e.unwrap_err().to_string();
        assert!(
            e.contains("run the same command again"),
            "after {after}: {e}"
        );
        // The latest part's file is named, and a stage-2 part's once stage 2 has reported.
        let saved = checkpoint_files(&path)
            .into_iter()
            .find(|f| f.exists())
            .unwrap();
        assert!(e.contains(&saved.display().to_string()), "{e}");
        let in_stage2 = saved.to_string_lossy().contains(".stage2");
        assert_eq!(in_stage2, after > stage2_from, "after {after}: {e}");
        let (resumed, _, _) = fit(Some(&path), usize::MAX);
        let resumed = serde_json::to_string(&resumed.unwrap()).unwrap();
        assert!(resumed == straight, "interrupted after {after} reports");
        for f in checkpoint_files(&path) {
            std::fs::remove_file(&f).ok();
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_fatigue_prior_is_its_spreads_from_its_centre_in_log_and_logit_units() {
    use fesknee::identify::muscle::FatiguePrior;
    use fesknee::model::moments::fatigue::Fatigue;
    // By hand: logit 0.5 − logit 0.3 = ln(7/3) = 0.84730; ln(120/60) = ln 2; ln(900/1800).
    use std::f64::consts::LN_2;
    let z = FatiguePrior::departures(&Fatigue::from_array([0.5, 120.0, 900.0]));
    for (z, want) in z.into_iter().zip([0.847298, LN_2, -LN_2]) {
        assert!((z - want).abs() < 1e-6, "{z} against {want}");
    }
    assert_eq!(
        FatiguePrior::departures(&Fatigue::from_array([0.3, 60.0, 1800.0])),
        [0.0; 3]
    );
    // Each drawn parameter weighs √(κ S): κ = 0.1 % of a fit's sum of squares 4000 is 2.
    let prior = FatiguePrior::new([true, false, true], 4000.0);
    let r = prior.residuals(&Fatigue::from_array([0.5, 120.0, 900.0]));
    assert_eq!(r.len(), 2);
    assert!((r[0] - 2.0 * 0.847298).abs() < 1e-5 && (r[1] + 2.0 * LN_2).abs() < 1e-5);
}

#[test]
fn a_session_that_cannot_pin_its_fatigue_draws_it_to_within_a_spread_of_the_prior() {
    use fesknee::identify::muscle::FatiguePrior;
    // A pendulum test and one short FES trial a minute later: the trial does not show the
    // muscle tiring for long, so neither f_min nor T_fat is pinned, nor T_rec (no stimulation
    // before the trial, only its own pauses show any recovery; with one lag, before τ_d, the
    // fit's five iterations ended where T_rec looked pinned), and the fit is repeated with the
    // prior on all three.
    let (dir, s, settings) = small_fit("prior", 3);
    let (model, labels, _) = counted_fit(&s, &settings, None, usize::MAX);
    let model = model.unwrap();
    let names: Vec<&str> = labels.iter().map(|(l, _)| l.as_str()).collect();
    assert_eq!(
        names,
        [
            "stage 1 fit",
            "stage 2 fit (session)",
            "stage 2 fit (session, fatigue prior)"
        ]
    );
    let record = model.session.as_ref().unwrap();
    assert_eq!(
        record.fatigue_prior,
        ["fatigue f_min", "fatigue T_fat (s)", "fatigue T_rec (s)"]
    );
    // Where the data are flat, the posterior's mode is the prior's: within one spread.
    let z = FatiguePrior::departures(model.fatigue.as_ref().unwrap());
    for (name, z) in fesknee::model::FATIGUE_ESTIMATES.iter().zip(z) {
        if record.fatigue_prior.iter().any(|n| n == name) {
            assert!(z.abs() < 1.0, "{name}: {z} spreads from the prior");
        }
    }
    // A model file naming anything else as drawn is refused, naming the field.
    let mut bad = model.clone();
    bad.session.as_mut().unwrap().fatigue_prior = vec!["fatigue tau".into()];
    let e = fesknee::model::ModelFile::parse(
        &serde_json::to_string(&bad).unwrap(),
        Path::new("m.json"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("session.fatigue_prior[0]"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The mean of a session model's fitting trials' MSEs, from its scores.
fn fitting_mean(model: &fesknee::model::ModelFile) -> f64 {
    let trials = &model.session.as_ref().unwrap().trials;
    let fit: Vec<f64> = (trials.iter().filter(|t| t.role == Role::Fit))
        .map(|t| t.mse)
        .collect();
    assert_eq!(fit.len(), 2);
    (fit[0] + fit[1]) / 2.0
}

#[test]
fn a_session_fit_with_restarts_keeps_the_one_whose_fitting_trials_score_best() {
    use fesknee::identify::session::restart_checkpoint_files;
    let (dir, s, settings) = small_fit("restarts", 3);
    let one = |seed: u64| {
        let mut one = settings.clone();
        (one.stage1.seed, one.stage2.seed) = (seed, seed);
        counted_fit(&s, &one, None, usize::MAX).0.unwrap()
    };
    let (three, four) = (one(3), one(4));
    let (mse3, mse4) = (fitting_mean(&three), fitting_mean(&four));
    assert!(mse3 != mse4, "the two seeds fit alike: {mse3}");
    let restarts = fesknee::identify::session::SessionSettings {
        restarts: 2,
        ..settings.clone()
    };
    let (kept, labels, reports) = counted_fit(&s, &restarts, None, usize::MAX);
    let kept = kept.unwrap();
    // Each restart's parts say which they are.
    let names: Vec<&str> = labels.iter().map(|(l, _)| l.as_str()).collect();
    assert_eq!(
        names,
        [
            "stage 1 fit, restart 1 of 2",
            "stage 2 fit (session), restart 1 of 2",
            "stage 2 fit (session, fatigue prior), restart 1 of 2",
            "stage 1 fit, restart 2 of 2",
            "stage 2 fit (session), restart 2 of 2",
            "stage 2 fit (session, fatigue prior), restart 2 of 2"
        ]
    );
    // The record lists both, and the model is the better one's, restarts aside.
    let record = kept.session.as_ref().unwrap();
    let listed: Vec<(u64, f64)> = record
        .restarts
        .iter()
        .map(|r| (r.seed, r.fitting_mse))
        .collect();
    assert_eq!(listed, [(3, mse3), (4, mse4)]);
    let mut plain = kept.clone();
    plain.session.as_mut().unwrap().restarts.clear();
    let better = if mse3 <= mse4 { &three } else { &four };
    assert_eq!(
        serde_json::to_string(&plain).unwrap(),
        serde_json::to_string(better).unwrap()
    );
    // Its file loads back; one whose restart has a negative MSE is refused, naming it.
    let file = dir.join("kept.json");
    kept.save(&file).unwrap();
    assert_eq!(fesknee::model::ModelFile::load(&file).unwrap(), kept);
    let mut bad = kept.clone();
    bad.session.as_mut().unwrap().restarts[1].fitting_mse = -1.0;
    let text = serde_json::to_string(&bad).unwrap();
    let e = fesknee::model::ModelFile::parse(&text, &file)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("session.restarts[1]") && e.contains("fitting_mse"),
        "{e}"
    );
    // Interrupted in the second restart's stage 2, it resumes to the same model; the first
    // restart's files are taken as they were left.
    let path = dir.join("m.json.checkpoint.json");
    let (e, _, _) = counted_fit(&s, &restarts, Some(&path), reports - 2);
    let e = e.unwrap_err().to_string();
    assert!(e.contains("seed-4.stage2"), "{e}");
    let (resumed, _, _) = counted_fit(&s, &restarts, Some(&path), usize::MAX);
    assert_eq!(resumed.unwrap(), kept);
    let files = restart_checkpoint_files(&path, &restarts);
    assert!(
        files
            .iter()
            .any(|f| f.to_string_lossy().ends_with("seed-3.json"))
    );
    for f in files {
        std::fs::remove_file(&f).ok();
    }
    // No restart, or more than 20, is refused, naming the setting.
    for n in [0, 21] {
        let asked = fesknee::identify::session::SessionSettings {
            restarts: n,
            ..settings.clone()
        };
        let e = counted_fit(&s, &asked, None, usize::MAX)
            .0
            .unwrap_err()
            .to_string();
        assert_eq!(e, format!("restarts must be 1 to 20, got {n}"));
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_session_fit_with_its_passive_model_held_keeps_stage_1s_fuzzy_moment_uncorrected() {
    use fesknee::model::PassiveFit;
    let (dir, s, settings) = small_fit("held", 3);
    let refined = counted_fit(&s, &settings, None, usize::MAX).0.unwrap();
    let mut asked = settings.clone();
    asked.stage2.passive = PassiveFit::Held;
    let held = counted_fit(&s, &asked, None, usize::MAX).0.unwrap();
    // The same stage 1 (the same seed) and its fuzzy passive model, which the refined fit
    // corrects and the held one keeps as it is, fitting no pendulum in stage 2.
    assert_eq!(held.stage1, refined.stage1);
    assert_eq!(held.passive, refined.passive);
    assert!(refined.passive_correction.is_some());
    assert!(held.passive_correction.is_none());
    let fit = held.stage2.as_ref().unwrap();
    assert_eq!(fit.settings.passive, PassiveFit::Held);
    assert_eq!((fit.pendulum.as_ref(), fit.pendulum_mse), (None, None));
    assert!(refined.stage2.as_ref().unwrap().pendulum_mse.is_some());
    std::fs::remove_dir_all(&dir).ok();
}

/// A folder holding the tiring model `model.json` and `session.toml`: a minute of constant
/// 500 µs (history, not recorded), 10 min of rest, then trial `b` under the training
/// programme, validated; `b.csv` is the model's leg from `(fitness, offset)` (deg), read
/// noise-free.
fn history_session(name: &str, (fitness, offset): (f64, f64)) -> PathBuf {
    let model = fesknee::model::ModelFile {
        fatigue: Some(FATIGUE),
        ..crate::common::complete_model()
    };
    let dir = std::env::temp_dir().join(format!("fesknee-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    model.save(&dir.join("model.json")).unwrap();
    PulseTrain::from_fn(60.0, |_| 500.0)
        .save(&dir.join("held-programme.csv"))
        .unwrap();
    let programme = PulseTrain::default_training(1.0);
    programme.save(&dir.join("b-programme.csv")).unwrap();
    let (trial, _) = noise_free_trial(&model, &programme, 580, (fitness, offset));
    trial.save(&dir.join("b.csv")).unwrap();
    std::fs::write(
        dir.join("session.toml"),
        r#"subject = "S1"
[[trial]]
name = "held"
kind = "fes"
role = "history"
programme = "held-programme.csv"
start_s = 0
[[trial]]
name = "b"
kind = "fes"
role = "validate"
file = "b.csv"
programme = "b-programme.csv"
start_s = 660
"#,
    )
    .unwrap();
    dir
}

#[test]
fn validate_session_walks_the_fitness_through_the_session_and_scores_each_trial() {
    // A model's own leg, read noise-free: a minute of constant 500 µs (history, not
    // recorded), then 10 min of rest, then the training programme, scored.
    // The closed form at a = r(500 µs) = 1 − e^(−370/200) (the model's recruitment; its lag,
    // τ 0.3 s and δ 0.05 s, spares (τ + δ)(f − f_min) a/T_fat ≈ 0.0034 of fitness at first,
    // about 0.001 by the next trial's start after the fall and the rest), then rest.
    let a = 1.0 - (-370.0f64 / 200.0).exp();
    let tired = closed_form(&FATIGUE, 1.0, a, 60.0);
    let fitness = closed_form(&FATIGUE, tired, 0.0, 600.0);
    let dir = history_session("validate-session", (fitness, 0.0));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_fesknee"))
        .args(["validate", "--json", "--model"])
        .arg(dir.join("model.json"))
        .arg("--session")
        .arg(dir.join("session.toml"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let scores: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let scores = scores.as_array().unwrap();
    // Only the scored trial, started where the history and rest left the muscle.
    assert_eq!(scores.len(), 1);
    let b = &scores[0];
    assert_eq!(b["name"], "b");
    let f = b["fitness_start"].as_f64().unwrap();
    assert!((f - fitness).abs() < 0.002, "{f} vs {fitness}");
    assert!(fitness < 0.9, "the minute tired the muscle: {fitness}");
    // By hand: k = 0.8428/60 + 0.1572/1200 = 0.014177/s, f∞ = 0.3065, after 60 s 0.6027;
    // rested 10 min: 1 − 0.3973 e^(−600/1200) = 0.7590.
    assert!((fitness - 0.7590).abs() < 1e-3, "{fitness}");
    // The model's own noise-free leg from that state: the score is the fitness's small
    // error only.
    let mse = b["mse"].as_f64().unwrap();
    assert!(mse < 0.05, "MSE {mse}");
    // Its noise floor: a noise-free trial's (angles to 0.01°: 0.01²/12 ≈ 1e-5 deg²).
    let floor = b["noise_floor"].as_f64().unwrap();
    assert!(floor < 1e-3, "noise floor {floor}");
    // A session and a trial at once are refused by name.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_fesknee"))
        .args([
            "validate",
            "--model",
            "m.json",
            "--data",
            "b.csv",
            "--session",
            "s.toml",
        ])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && e.contains("--session"), "{e}");
    // So are a trial's import options (each session trial has its own), and --no-offsets
    // without a session.
    for args in [
        &["--session", "s.toml", "--angle", "knee_angle_l"][..],
        &["--session", "s.toml", "--radians"],
        &["--data", "b.csv", "--no-offsets"],
    ] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_fesknee"))
            .args(["validate", "--model", "m.json"])
            .args(args)
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && e.contains("cannot be used with") && e.contains(args[2]),
            "{args:?}: {e}"
        );
    }
}

#[test]
fn validate_session_calibrates_each_validation_trial_from_where_the_session_left_the_muscle() {
    // As above: a minute of constant 500 µs (history), 10 min of rest, then the training
    // programme; but the trial's muscle is at 50 % (the walk expects 0.7590) and its sensor
    // reads 2° high.
    let (fitness, offset) = (0.5, 2.0);
    let dir = history_session("validate-session-calibrate", (fitness, offset));
    let validate = |probe_s: &str| {
        std::process::Command::new(env!("CARGO_BIN_EXE_fesknee"))
            .args(["validate", "--json", "--calibrate", probe_s, "--model"])
            .arg(dir.join("model.json"))
            .arg("--session")
            .arg(dir.join("session.toml"))
            .output()
            .unwrap()
    };
    let out = validate("12");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let calibrated: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let calibrated = calibrated.as_array().unwrap();
    assert_eq!(calibrated.len(), 1);
    let b = &calibrated[0];
    assert_eq!(b["name"], "b");
    // What the session expects: the walk's fitness (by hand above, 0.7590) and the sensor
    // zeroed on the trial's rest, which it reads 2° high.
    let expected = |k: &str| b["expected"][k].as_f64().unwrap();
    assert!((expected("fitness") - 0.7590).abs() < 1e-3, "{b}");
    assert!((expected("offset_deg") - offset).abs() < 0.02, "{b}");
    // The probe finds the trial's own state, and the rest is then the model's own leg.
    let state = |k: &str| b["calibration"][k].as_f64().unwrap();
    assert!((state("fitness") - fitness).abs() < 0.01, "{b}");
    assert!((state("offset_deg") - offset).abs() < 0.05, "{b}");
    let calibrated_mse = b["calibration"]["rest"]["mse"].as_f64().unwrap();
    assert!(calibrated_mse < 0.01, "{b}");
    // Uncalibrated, over the same samples (t > 12 s), the muscle the walk expects is half as
    // strong again as the trial's: far off.
    let uncalibrated = b["uncalibrated_rest"]["mse"].as_f64().unwrap();
    assert!(uncalibrated > 100.0 * calibrated_mse.max(0.01), "{b}");
    assert_eq!(b["calibration"]["rest_samples"], 580 - 240);
    // A probe the trial cannot hold is refused, naming the trial.
    let out = validate("40");
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("trial `b`") && e.contains("29.00 s"),
        "{e}"
    );
    // A session with no validation FES trial has nothing to calibrate, and says so.
    let toml = std::fs::read_to_string(dir.join("session.toml")).unwrap();
    std::fs::write(
        dir.join("session.toml"),
        toml.replace("role = \"validate\"", "role = \"fit\""),
    )
    .unwrap();
    let out = validate("12");
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("session.toml: no validation FES trial to calibrate"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_distance_of_values_from_a_sessions_estimates_is_their_joint_chi_square() {
    use fesknee::model::{CorrelationMatrix, SessionRecord};
    let block = |r: f64| CorrelationMatrix {
        names: vec!["fatigue f_min".into(), "fatigue T_fat (s)".into()],
        matrix: vec![vec![1.0, r], vec![r, 1.0]],
    };
    let record = |r: f64| SessionRecord {
        file: "s.toml".into(),
        trials: Vec::new(),
        estimates: vec![
            estimate("fatigue f_min", 0.27, 0.015),
            estimate("fatigue T_fat (s)", 66.0, 3.0),
        ],
        correlated: Vec::new(),
        correlations: vec![block(r)],
        restarts: Vec::new(),
        fatigue_prior: Vec::new(),
    };
    // One standard error off in each, (0.285, 69): by hand d² = (z₁² − 2ρ z₁z₂ + z₂²)/(1 − ρ²)
    // with z = (1, 1): 2 uncorrelated; 2/1.5 = 1.333 at ρ = 0.5; 2·1.5/0.75 = 4 at ρ = −0.5.
    let values = [("fatigue f_min", 0.285), ("fatigue T_fat (s)", 69.0)];
    for (r, want) in [(0.0, 2.0), (0.5, 4.0 / 3.0), (-0.5, 4.0)] {
        let d2 = record(r).distance2(&values).unwrap();
        assert!((d2 - want).abs() < 1e-9, "ρ {r}: {d2} vs {want}");
    }
    // The pair's correlation, either way round; none with a name no fit identified.
    assert_eq!(
        record(0.5).correlation("fatigue T_fat (s)", "fatigue f_min"),
        Some(0.5)
    );
    assert_eq!(
        record(0.5).correlation("fatigue f_min", "fatigue T_rec (s)"),
        None
    );
    // One value alone: z².
    let d2 = record(0.9)
        .distance2(&[("fatigue T_fat (s)", 60.0)])
        .unwrap();
    assert!((d2 - 4.0).abs() < 1e-9, "{d2}");
    // A name no fit identified, a singular covariance (ρ = 1), no values, or an estimate on
    // a bound of its range (it has no standard error): no distance.
    assert_eq!(record(0.0).distance2(&[("fatigue T_rec (s)", 1.0)]), None);
    assert_eq!(record(1.0).distance2(&values), None);
    assert_eq!(record(0.0).distance2(&[]), None);
    let mut bound = record(0.0);
    bound.estimates[1].at_bound = true;
    assert_eq!(bound.distance2(&values), None);
    assert!(bound.distance2(&values[..1]).is_some());
    // A model file's matrix that is not a correlation matrix is refused naming the field.
    let model = fesknee::model::ModelFile {
        session: Some(SessionRecord {
            correlations: vec![block(1.5)],
            ..record(0.0)
        }),
        ..Default::default()
    };
    let json = serde_json::to_string(&model).unwrap();
    let e = fesknee::model::ModelFile::parse(&json, Path::new("m.json"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("session.correlations[0]") && e.contains("matrix[0][1]") && e.contains("1.5"),
        "{e}"
    );
    // Nor is an asymmetric one, or a name twice.
    let mut asymmetric = block(0.5);
    asymmetric.matrix[1][0] = 0.4;
    assert!(asymmetric.validate().unwrap_err().contains("symmetric"));
    // Rounding is not an edit: files written before the covariance was made symmetric
    // differ by ~1e-9 between the triangles.
    let mut rounded = block(0.5);
    rounded.matrix[1][0] = 0.5 + 3e-9;
    assert_eq!(rounded.validate(), Ok(()));
    let mut twice = block(0.5);
    twice.names[1] = twice.names[0].clone();
    assert!(twice.validate().unwrap_err().contains("names[1]"));
    assert_eq!(block(-0.5).validate(), Ok(()));
}

/// A pendulum-like swing and a slow stimulated lift (deg) at `t` (s): smooth at any rate.
fn knee(t: f64) -> f64 {
    let swing = 50.0 * (-0.3 * t).exp() * (std::f64::consts::TAU * t / 1.3).cos();
    let lift = 30.0 * (1.0 - (std::f64::consts::TAU * t / 20.0).cos());
    swing + lift
}

/// `n` draws of a seeded Gaussian of standard deviation `sigma` (Box–Muller).
fn gaussian(n: usize, sigma: f64, seed: u64) -> Vec<f64> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let (u, v): (f64, f64) = (1.0 - rng.random::<f64>(), rng.random());
            sigma * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        })
        .collect()
}

#[test]
fn a_trials_noise_floor_is_the_variance_of_its_sensors_white_noise() {
    use fesknee::identify::noise_floor::noise_floor;
    let variance = |e: &[f64]| e.iter().map(|e| e * e).sum::<f64>() / e.len() as f64;
    // A goniometer at 20 Hz for a minute, σ = 1°: the floor is the noise drawn.
    let t: Vec<f64> = (0..1200).map(|i| i as f64 / 20.0).collect();
    let noise = gaussian(t.len(), 1.0, 7);
    let measured: Vec<f64> = t.iter().zip(&noise).map(|(&t, e)| knee(t) + e).collect();
    let floor = noise_floor(&t, &measured).unwrap();
    let drawn = variance(&noise);
    assert!((floor / drawn - 1.0).abs() < 0.1, "{floor} vs {drawn}");
    // The same swing noise-free: the knee's own motion over 7 samples is not noise.
    let clean: Vec<f64> = t.iter().map(|&t| knee(t)).collect();
    let floor = noise_floor(&t, &clean).unwrap();
    assert!(floor < 0.005, "noise-free floor {floor}");
    // A spike of 30° (a dropped IMU packet read as an angle) hardly counts.
    let mut spiked = measured.clone();
    spiked[600] += 30.0;
    let with_spike = noise_floor(&t, &spiked).unwrap();
    assert!(
        (with_spike / drawn - 1.0).abs() < 0.1,
        "{with_spike} vs {drawn}"
    );
    // An IMU at ~200 Hz, its times jittered by up to ±20 % of a sample, 15 % of the samples
    // dropped and a 0.4 s gap, σ = 0.5°.
    let jitter = gaussian(20_000, 0.1, 8);
    let keep = gaussian(20_000, 1.0, 9);
    let t: Vec<f64> = (0..20_000)
        .filter(|&i| keep[i] > -1.04 && !(8000..8080).contains(&i))
        .map(|i| (i as f64 + jitter[i].clamp(-0.2, 0.2)) / 200.0)
        .collect();
    let noise = gaussian(t.len(), 0.5, 10);
    let measured: Vec<f64> = t.iter().zip(&noise).map(|(&t, e)| knee(t) + e).collect();
    let floor = noise_floor(&t, &measured).unwrap();
    let drawn = variance(&noise);
    assert!((floor / drawn - 1.0).abs() < 0.1, "{floor} vs {drawn}");
    // Too few samples to tell: none.
    assert_eq!(noise_floor(&t[..20], &measured[..20]), None);
}

#[test]
fn a_session_fit_far_above_its_trials_noise_floor_is_told_it_may_have_stopped_short() {
    use fesknee::model::{SessionRecord, TrialScore};
    let score = |name: &str, role, mse, noise_floor| TrialScore {
        name: name.into(),
        kind: Kind::Fes,
        role,
        start_s: 0.0,
        fitness_start: 1.0,
        offset_deg: None,
        mse,
        max_error_deg: 3.0,
        samples: 100,
        noise_floor,
    };
    let model = |trials: Vec<TrialScore>| fesknee::model::ModelFile {
        session: Some(SessionRecord {
            file: "s.toml".into(),
            trials,
            estimates: Vec::new(),
            correlated: Vec::new(),
            correlations: Vec::new(),
            restarts: Vec::new(),
            fatigue_prior: Vec::new(),
        }),
        ..Default::default()
    };
    let warned = |trials| {
        let w = fesknee::identify::session::warnings(&model(trials));
        w.into_iter()
            .filter(|w| w.contains("noise floor"))
            .collect::<Vec<_>>()
    };
    // By hand: fitting trials 1.6 and 1.5 deg² on floors 1.1 and 0.9: a mean of 1.55 against
    // 1.0, 55 % above (the validation trial does not count).
    let w = warned(vec![
        score("a", Role::Fit, 1.6, Some(1.1)),
        score("b", Role::Fit, 1.5, Some(0.9)),
        score("c", Role::Validate, 9.0, Some(1.0)),
    ]);
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].contains("score 1.550 deg² on average against a noise floor of 1.000 deg²")
            && w[0].contains("--restarts 3"),
        "{}",
        w[0]
    );
    // A filtered IMU's angle has almost no white noise (a real recruitment curve's, 200 Hz:
    // 7.9e-7 deg²): its floor is written so.
    let w = warned(vec![score("a", Role::Fit, 11.0, Some(7.9e-7))]);
    assert!(
        w[0].contains("against a noise floor of 7.9e-7 deg²"),
        "{w:?}"
    );
    // 1.15 and 1.25 on the same floors: 20 % above, not more; a trial without a floor: no
    // floor to tell.
    assert!(
        warned(vec![
            score("a", Role::Fit, 1.15, Some(1.1)),
            score("b", Role::Fit, 1.25, Some(0.9)),
        ])
        .is_empty()
    );
    assert!(
        warned(vec![
            score("a", Role::Fit, 1.6, Some(1.1)),
            score("b", Role::Fit, 1.5, None),
        ])
        .is_empty()
    );
    // A model file whose trial's floor is negative is refused, naming it.
    let bad = model(vec![score("a", Role::Fit, 1.6, Some(-1.0))]);
    let text = serde_json::to_string(&bad).unwrap();
    let e = fesknee::model::ModelFile::parse(&text, Path::new("m.json"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("session.trials[0]") && e.contains("noise_floor"),
        "{e}"
    );
}

/// A lab's `.mat` file as the stimulator and goniometer logged it, both on one clock from
/// 100 s: the knee angle `t`, `q` at 20 Hz for 10 s, and the stimulator's log `stim` with
/// columns time, current (mA), pulsewidth (µs): its first time logged twice (the later row,
/// 0 µs, holds), 200 µs from 101 s, the current off from 103 s with 250 µs still set, 150 µs
/// from 105 s, off at 106 s. `rows` replaces the log.
fn lab_mat(dir: &Path, name: &str, rows: &[[f64; 3]]) -> PathBuf {
    use crate::import::mat5;
    let t: Vec<f64> = (0..=200).map(|i| 100.0 + i as f64 / 20.0).collect();
    let q = vec![5.0; t.len()];
    let column_major: Vec<f64> = (0..3)
        .flat_map(|c| rows.iter().map(move |r| r[c]))
        .collect();
    let bytes = mat5::file(&[
        mat5::double("t", t.len(), 1, &t),
        mat5::double("q", q.len(), 1, &q),
        mat5::double("stim", rows.len(), 3, &column_major),
    ]);
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

const STIM_LOG: [[f64; 3]; 7] = [
    [100.0, 0.0, 300.0],
    [100.0, 30.0, 0.0],
    [101.0, 30.0, 200.0],
    [103.0, 0.0, 250.0],
    [105.0, 30.0, 150.0],
    [106.0, 30.0, 0.0],
    [110.0, 30.0, 0.0],
];

/// The 250 pulses (25 Hz, 10 s from the trial's first sample) that [`STIM_LOG`] delivers,
/// by hand: 200 µs for pulses 25–74 (101–103 s), nothing while the current is off, 150 µs
/// for pulses 125–149 (105–106 s); `current_off`: the 250 µs of pulses 75–124, read without
/// the current column.
fn stim_log_pulses(current_off: f64) -> Vec<f64> {
    (0..250)
        .map(|k| match k {
            25..75 => 200.0,
            75..125 => current_off,
            125..150 => 150.0,
            _ => 0.0,
        })
        .collect()
}

#[test]
fn a_session_reads_an_fes_trials_programme_from_its_mat_stimulator_log() {
    let dir = folder("matlog");
    lab_mat(&dir, "lab.mat", &STIM_LOG);
    let session = |programme: &str, columns: &str| {
        format!(
            "[[trial]]\nkind = \"fes\"\nrole = \"fit\"\nfile = \"lab.mat\"\nimport = {{ time = \"t\", angle = \"q\" }}\nprogramme = \"{programme}\"\n{columns}start_s = 0\n"
        )
    };
    let columns = |current: &str| {
        format!("programme_import = {{ time = \"stim:1\", pulsewidth = \"stim:3\"{current} }}\n")
    };
    let s = load(
        &dir,
        &session("lab.mat", &columns(", current = \"stim:2\"")),
    )
    .unwrap();
    assert_eq!(
        s.trials[0].programme.as_ref().unwrap().pulsewidths_us,
        stim_log_pulses(0.0)
    );
    // Without the current column the 250 µs set while it was off is delivered.
    let s = load(&dir, &session("lab.mat", &columns(""))).unwrap();
    assert_eq!(
        s.trials[0].programme.as_ref().unwrap().pulsewidths_us,
        stim_log_pulses(250.0)
    );
    // `import --programme-*` writes the same log as a programme CSV on the log's clock:
    // `--stimulation` and a session's `programme` read it to the same pulses.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_fesknee"))
        .current_dir(&dir)
        .args([
            "import",
            "lab.mat",
            "--programme-time",
            "stim:1",
            "--programme-pulsewidth",
            "stim:3",
            "--programme-current",
            "stim:2",
            "--out",
            "lab-programme.csv",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = PulseTrain::load_csv_from(&dir.join("lab-programme.csv"), 100.0).unwrap();
    assert_eq!(csv.pulsewidths_us, stim_log_pulses(0.0));
    let s = load(&dir, &session("lab-programme.csv", "")).unwrap();
    assert_eq!(s.trials[0].programme.as_ref(), Some(&csv));
    // A history entry's log counts from its own first sample, here the trial's 100 s.
    let history = format!(
        "[[trial]]\nkind = \"fes\"\nrole = \"history\"\nprogramme = \"lab.mat\"\n{}start_s = 0\n",
        columns(", current = \"stim:2\"")
    );
    let s = load(&dir, &history).unwrap();
    assert_eq!(
        s.trials[0].programme.as_ref().unwrap().pulsewidths_us,
        stim_log_pulses(0.0)
    );
}

#[test]
fn a_bad_stimulator_log_is_refused_naming_the_column_and_the_sample() {
    let dir = folder("badlog");
    lab_mat(&dir, "lab.mat", &STIM_LOG);
    let with_row = |k: usize, row: [f64; 3]| {
        let mut rows = STIM_LOG;
        rows[k] = row;
        rows
    };
    lab_mat(&dir, "back.mat", &with_row(3, [100.5, 0.0, 250.0]));
    lab_mat(&dir, "wide.mat", &with_row(4, [105.0, 30.0, 600.0]));
    lab_mat(&dir, "minus.mat", &with_row(2, [101.0, -30.0, 200.0]));
    let session = |programme: &str, columns: &str| {
        format!(
            "[[trial]]\nkind = \"fes\"\nrole = \"fit\"\nfile = \"lab.mat\"\nimport = {{ time = \"t\", angle = \"q\" }}\nprogramme = \"{programme}\"\n{columns}start_s = 0\n"
        )
    };
    let all =
        "programme_import = { time = \"stim:1\", pulsewidth = \"stim:3\", current = \"stim:2\" }\n";
    for (programme, columns, want) in [
        (
            "back.mat",
            all,
            &[
                "trial[0].programme_import.time",
                "`stim:1` of",
                "sample 4 (time 100.5 s) is before sample 3 (101 s)",
            ][..],
        ),
        (
            "wide.mat",
            all,
            &[
                "trial[0].programme_import.pulsewidth",
                "sample 5 (time 105 s): 600 µs is outside 0–500 µs",
            ],
        ),
        (
            "minus.mat",
            all,
            &[
                "trial[0].programme_import.current",
                "sample 3 (time 101 s): -30",
            ],
        ),
        (
            "lab.mat",
            "programme_import = { time = \"stim:1\", pulsewidth = \"stim:3\", current = \"amps\" }\n",
            &[
                "trial[0].programme",
                "programme_import.current: no numeric variable `amps`",
            ],
        ),
        (
            "lab.mat",
            "programme_import = { time = \"stim:1\", pulsewidth = \"stim:4\" }\n",
            &["programme_import.pulsewidth: variable `stim` (7×3) has 3 columns, not 4"],
        ),
        (
            "lab.mat",
            "",
            &[
                "trial[0].programme_import",
                "missing: a .mat programme names",
            ],
        ),
        (
            "prog.csv",
            all,
            &["trial[0].programme_import", "only for a .mat programme"],
        ),
        (
            "lab.mat",
            "programme_import = { time = \"stim:1\", pulsewidth = \"stim:3\", amps = \"stim:2\" }\n",
            &["unknown field `amps`"],
        ),
    ] {
        let e = load(&dir, &session(programme, columns)).unwrap_err();
        for w in want {
            assert!(e.contains(w), "`{w}` not in: {e}");
        }
    }
    // A programme_import without a programme has nothing to read.
    let e = load(
        &dir,
        &format!("[[trial]]\nkind = \"fes\"\nrole = \"fit\"\nfile = \"f.csv\"\n{all}start_s = 0\n"),
    )
    .unwrap_err();
    assert!(
        e.contains("trial[0].programme_import: there is no programme"),
        "{e}"
    );
    // `--stimulation lab.mat` (a programme CSV is asked for) says how to convert the log.
    let e = PulseTrain::load_csv(&dir.join("lab.mat"))
        .unwrap_err()
        .to_string();
    for w in [
        "lab.mat: a programme file is a CSV",
        "fesknee import",
        "--programme-time",
    ] {
        assert!(e.contains(w), "`{w}` not in: {e}");
    }
}
