//! The rapier leg against the exact rigid-body solution (SPEC §2.1, §2.3).

use std::path::Path;

use fesknee::dynamics::{Kane, KneePlant, LegGeometry, RigidShankFoot, Rk4Plant};
use fesknee::engine::{EngineLeg, LegModel, Stepping, UrdfError};
use fesknee::model::moments::{ConstantMoment, MomentSet, SpringDamper};
use fesknee::model::subject::{BodyParams, Subject};
use fesknee::sim::simulate_angles;

fn subject() -> Subject {
    Subject::load(Path::new("scenes/subjects/s1.toml")).unwrap()
}

fn leg() -> LegModel {
    LegModel::load(Path::new("urdf/leg.urdf")).unwrap()
}

const STEPPING: Stepping = Stepping {
    dt: 0.001,
    substeps: 4,
};

fn no_pw(_: f64) -> f64 {
    0.0
}

fn rapier_angles(
    body: &BodyParams,
    theta0_deg: f64,
    moments: impl Fn() -> MomentSet,
    steps: usize,
) -> Vec<f64> {
    let mut plant = EngineLeg::new(&leg(), body, theta0_deg.to_radians(), 0.0, STEPPING).unwrap();
    simulate_angles(&mut plant, &mut moments(), &no_pw, steps).unwrap()
}

fn rigid_angles(
    body: &BodyParams,
    theta0_deg: f64,
    moments: impl Fn() -> MomentSet,
    steps: usize,
) -> Vec<f64> {
    let s = subject();
    let mut plant = Rk4Plant::new(
        RigidShankFoot::new(*body),
        LegGeometry::of(&s),
        theta0_deg.to_radians(),
        0.0,
        STEPPING.dt,
    );
    simulate_angles(&mut plant, &mut moments(), &no_pw, steps).unwrap()
}

fn max_abs_diff_deg(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs().to_degrees())
        .fold(0.0, f64::max)
}

#[test]
fn free_swing_matches_rigid_body_within_a_tenth_of_a_degree() {
    let body = subject().body();
    let none = MomentSet::default;
    let r = rapier_angles(&body, 70.0, none, 10_000);
    let e = rigid_angles(&body, 70.0, none, 10_000);
    let d = max_abs_diff_deg(&r, &e);
    println!("free swing max |dtheta| = {d:.4} deg");
    assert!(d <= 0.1, "max |dθ| = {d}°");
    // It does swing: the reference passes through the hanging position.
    assert!(e.iter().any(|x| x.to_degrees() < -40.0));
}

#[test]
fn spring_damper_plugin_matches_rigid_body_within_a_tenth_of_a_degree() {
    let body = subject().body();
    let spring = || {
        MomentSet::new(vec![Box::new(SpringDamper {
            stiffness: 8.0,
            damping: 0.4,
            rest_angle: 20f64.to_radians(),
        })])
    };
    let r = rapier_angles(&body, 70.0, spring, 10_000);
    let e = rigid_angles(&body, 70.0, spring, 10_000);
    let d = max_abs_diff_deg(&r, &e);
    println!("spring-damper max |dtheta| = {d:.4} deg");
    assert!(d <= 0.1, "max |dθ| = {d}°");
    // The damper takes energy out (decay rate c / 2 I_k ≈ 0.2 /s): the swing shrinks.
    let spread = |w: &[f64]| {
        w.iter().cloned().fold(f64::MIN, f64::max) - w.iter().cloned().fold(f64::MAX, f64::min)
    };
    assert!(spread(&r[8_000..]) < 0.5 * spread(&r[..2_000]));
}

#[test]
fn zero_gravity_constant_torque_gives_tau_over_knee_inertia() {
    let body = subject().body();
    let tau = 2.5;
    let mut leg = EngineLeg::new(&leg(), &body, 0.0, 0.0, STEPPING).unwrap();
    leg.set_gravity(0.0);
    let mut m = MomentSet::new(vec![Box::new(ConstantMoment { moment_nm: tau })]);
    let steps = 200;
    simulate_angles(&mut leg, &mut m, &no_pw, steps).unwrap();
    let t = steps as f64 * STEPPING.dt;
    let alpha = leg.state().omega / t;
    // I_k of SPEC §2.1 (the foot's own inertia is 0).
    let expected = tau / body.knee_inertia();
    let rel = (alpha - expected).abs() / expected;
    println!("zero-g: alpha = {alpha:.6}, tau/I_k = {expected:.6}, rel = {rel:.2e}");
    assert!(rel < 1e-4, "relative error {rel}");
}

#[test]
fn loaded_mass_com_and_inertia_are_the_subjects() {
    // The engine carries the shank–foot as one body: mass m1 + m2, COM at the mass-weighted
    // mean of the shank COM (0, 0, −r1) and the foot COM (r2, 0, −q2), and about the knee axis
    // (y through the origin) the inertia I_k of SPEC §2.1, all by hand.
    let b = subject().body();
    let leg = EngineLeg::new(&leg(), &b, 0.3, 0.0, STEPPING).unwrap();
    let [_, shank] = leg.link_masses();
    // rapier holds mass properties in f32: a few parts in a million.
    let close = |a: f64, e: f64| (a - e).abs() < 1e-5 * e.abs().max(1.0);
    let m = b.m1 + b.m2;
    assert!(close(shank.mass, 3.42 + 1.06), "{shank:?}");
    let com = [b.m2 * b.r2 / m, 0.0, -(b.m1 * b.r1 + b.m2 * b.q2) / m];
    for (got, want) in shank.local_com.iter().zip(com) {
        assert!(close(*got, want), "{shank:?} vs {com:?}");
    }
    let [cx, _, cz] = shank.local_com;
    let about_knee = shank.inertia[1][1] + shank.mass * (cx * cx + cz * cz);
    assert!(
        close(about_knee, b.knee_inertia()),
        "{about_knee} vs I_k {}",
        b.knee_inertia()
    );
}

#[test]
fn subject_override_changes_the_dynamics_and_still_matches_the_rigid_body() {
    let nominal = subject().body();
    let heavy = BodyParams {
        m1: 3.60,
        m2: 0.96,
        i1: 0.33,
        r1: 0.23,
        r2: 0.09,
        ..nominal
    };
    let none = MomentSet::default;
    let a = rapier_angles(&nominal, 70.0, none, 5_000);
    let b = rapier_angles(&heavy, 70.0, none, 5_000);
    assert!(
        max_abs_diff_deg(&a, &b) > 5.0,
        "override had no visible effect"
    );
    let e = rigid_angles(&heavy, 70.0, none, 5_000);
    assert!(max_abs_diff_deg(&b, &e) <= 0.1);
}

#[test]
fn kane_equals_rigid_without_foot_offset_and_differs_with_it() {
    let s = subject();
    let run = |body: BodyParams, kane: bool| {
        let g = LegGeometry::of(&s);
        let mut p: Box<dyn KneePlant> = if kane {
            Box::new(Rk4Plant::new(
                Kane::new(body),
                g,
                70f64.to_radians(),
                0.0,
                0.001,
            ))
        } else {
            Box::new(Rk4Plant::new(
                RigidShankFoot::new(body),
                g,
                70f64.to_radians(),
                0.0,
                0.001,
            ))
        };
        simulate_angles(p.as_mut(), &mut MomentSet::default(), &no_pw, 10_000).unwrap()
    };
    // With r2 = 0 the two equations of SPEC §2.1 and §2.2 are the same equation.
    let no_offset = BodyParams {
        r2: 0.0,
        ..s.body()
    };
    assert!(max_abs_diff_deg(&run(no_offset, true), &run(no_offset, false)) < 1e-9);
    let d = max_abs_diff_deg(&run(s.body(), true), &run(s.body(), false));
    println!("kane vs rigid, default subject, 10 s from 70 deg: max |dtheta| = {d:.2} deg");
    assert!(d > 1.0);
}

fn load_err(text: &str) -> UrdfError {
    LegModel::from_str(text, Path::new("bad.urdf")).unwrap_err()
}

fn with_knee(joint_type: &str, name: &str) -> String {
    std::fs::read_to_string("urdf/leg.urdf").unwrap().replace(
        r#"<joint name="knee" type="revolute">"#,
        &format!(r#"<joint name="{name}" type="{joint_type}">"#),
    )
}

#[test]
fn urdf_errors_are_typed() {
    let missing = LegModel::load(Path::new("urdf/no-such-leg.urdf")).unwrap_err();
    assert!(matches!(missing, UrdfError::Io { .. }), "{missing}");
    assert!(missing.to_string().contains("no-such-leg.urdf"));
    let malformed = load_err("<robot name=\"x\"><link name=\"a\"></robot>");
    assert!(
        matches!(malformed, UrdfError::Malformed { .. }),
        "{malformed}"
    );
    let no_knee = load_err(&with_knee("revolute", "elbow"));
    assert!(matches!(no_knee, UrdfError::NoKnee { .. }), "{no_knee}");
    let fixed = load_err(&with_knee("fixed", "knee"));
    assert!(
        matches!(fixed, UrdfError::NotRevolute { ref kind, .. } if kind == "fixed"),
        "{fixed}"
    );
    let prismatic = load_err(&with_knee("prismatic", "knee"));
    assert!(
        matches!(prismatic, UrdfError::NotRevolute { .. }),
        "{prismatic}"
    );
}

#[test]
fn one_urdf_serves_a_subject_of_another_shank_length() {
    // A shorter shank than the URDF was drawn with (0.36 m, not 0.4256): the leg follows the
    // subject, and still swings as the exact rigid body of that subject does.
    let short = BodyParams {
        q2: 0.36,
        ..subject().body()
    };
    let none = MomentSet::default;
    let drawn = rapier_angles(&subject().body(), 70.0, none, 5_000);
    let scaled = rapier_angles(&short, 70.0, none, 5_000);
    assert!(
        max_abs_diff_deg(&drawn, &scaled) > 1.0,
        "the length had no effect"
    );
    let exact = rigid_angles(&short, 70.0, none, 5_000);
    let d = max_abs_diff_deg(&scaled, &exact);
    println!("0.36 m shank: rapier vs rigid body max |dθ| = {d:.4}°");
    assert!(d <= 0.1, "{d}");
    // A URDF whose ankle sits at the knee gives no shank direction.
    let at_knee = std::fs::read_to_string("urdf/leg.urdf")
        .unwrap()
        .replace("<origin xyz=\"0 0 -0.4256\"/>", "<origin xyz=\"0 0 0\"/>");
    let err = load_err(&at_knee);
    assert!(err.to_string().contains("away from the knee"), "{err}");
}

#[test]
fn a_swing_under_dry_friction_loses_twice_its_moment_over_the_gravity_stiffness_each_half_swing() {
    use fesknee::model::moments::friction::Friction;
    // Small swings about the vertical (r2 = 0): I θ̈ = −k θ − c sign(θ̇), k = g (m1 r1 + m2 q2).
    // Each half swing ends 2c/k closer to rest (the oscillator with Coulomb friction), where a
    // viscous damper would take a fixed fraction instead.
    let body = BodyParams {
        r2: 0.0,
        ..subject().body()
    };
    let c = 0.1;
    let k = fesknee::dynamics::GRAVITY * body.shank_lever();
    let friction = || MomentSet::new(vec![Box::new(Friction { coulomb_nm: c })]);
    let theta = rapier_angles(&body, 6.0, friction, 4000);
    let turning: Vec<f64> = theta
        .windows(3)
        .filter(|w| (w[1] - w[0]) * (w[2] - w[1]) <= 0.0 && w[1] != w[2])
        .map(|w| w[1].abs())
        .collect();
    assert!(turning.len() >= 4, "{} turning points", turning.len());
    let expected = 2.0 * c / k;
    for pair in turning.windows(2).take(4) {
        let loss = pair[0] - pair[1];
        assert!(
            (loss - expected).abs() < 0.05 * expected,
            "lost {:.4}° in a half swing, 2c/k = {:.4}°",
            loss.to_degrees(),
            expected.to_degrees()
        );
    }
}

/// Driven by a moment no gravity can hold (30 Nm, against the leg's 12 Nm at most), the
/// knee stops at its end stop, 10° past full extension, as a knee does, instead of swinging
/// over the top; until it gets there it moves as the free rigid body does, which goes on past.
#[test]
fn a_knee_driven_past_full_extension_stops_at_the_urdf_end_stop() {
    let body = subject().body();
    let [_, stop] = leg().knee_range().unwrap();
    assert!((stop.to_degrees() - 100.0).abs() < 0.01, "{stop}");
    let push = || MomentSet::new(vec![Box::new(ConstantMoment { moment_nm: 30.0 })]);
    let r = rapier_angles(&body, 0.0, push, 3_000);
    let furthest = r.iter().cloned().fold(f64::MIN, f64::max);
    let end = *r.last().unwrap();
    println!(
        "furthest {:.2}°, end {:.2}°",
        furthest.to_degrees(),
        end.to_degrees()
    );
    assert!(
        furthest <= stop + 0.5f64.to_radians(),
        "{}°",
        furthest.to_degrees()
    );
    assert!(
        (end - stop).abs() <= 0.5f64.to_radians(),
        "{}°",
        end.to_degrees()
    );
    let free = rigid_angles(&body, 0.0, push, 600);
    let reached = free.iter().position(|&a| a >= stop).unwrap();
    assert!(free.iter().any(|&a| a > stop + 1.0));
    let d = max_abs_diff_deg(&r[..reached], &free[..reached]);
    assert!(d <= 0.1, "{d}°");
}

/// A scene that starts the knee past its end stop is refused, naming the field and the range.
#[test]
fn a_scene_starting_past_the_end_stop_is_refused_naming_the_field() {
    let repository = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(repository.join("scenes/pendulum.toml"))
        .unwrap()
        .replace("initial_angle_deg = 70.0", "initial_angle_deg = 110.0")
        .replace(
            "\"subjects/",
            &format!("\"{}/scenes/subjects/", repository.display()),
        )
        .replace("\"../urdf/", &format!("\"{}/urdf/", repository.display()));
    let path = std::env::temp_dir().join(format!("fesknee-past-stop-{}.toml", std::process::id()));
    std::fs::write(&path, text).unwrap();
    let err = fesknee::sim::scene::Scene::load(&path)
        .map(|_| ())
        .unwrap_err();
    std::fs::remove_file(&path).unwrap();
    let e = err.to_string();
    assert!(
        e.contains("field `initial_angle_deg`: must lie within the knee's range in")
            && e.ends_with("leg.urdf (-177.6° to 100.0°), got 110.0°"),
        "{e}"
    );
}
