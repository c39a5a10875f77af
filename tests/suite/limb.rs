//! The lower limb and its scenes against independent truth: the single leg (seated, the legs
//! independent), the planar two-link equations (harness), conservation of angular momentum.

use std::path::{Path, PathBuf};

use fesknee::engine::{EngineLeg, LegModel};
use fesknee::model::moments::MomentSet;
use fesknee::model::subject::Subject;
use fesknee::sim::limb_scene::{LimbScene, LimbWorld};
use fesknee::sim::simulate_angles;
use fesknee::sim::truth::STEPPING;

/// A limb scene written next to the default subject files (so its relative paths resolve).
fn scene(name: &str, body: &str) -> PathBuf {
    scene_at(name, 0.001, body)
}

fn scene_at(name: &str, dt: f64, body: &str) -> PathBuf {
    let path = Path::new("scenes").join(format!("zz-test-{name}-{}.toml", std::process::id()));
    let text = format!(
        "subject = \"subjects/s1-truth.toml\"\nurdf = \"../urdf/lower_limb.urdf\"\n\
         duration_s = 5.0\ndt_s = {dt}\nsubsteps = 4\n{body}"
    );
    std::fs::write(&path, text).unwrap();
    path
}

fn load(name: &str, body: &str) -> LimbScene {
    load_at(name, 0.001, body)
}

fn load_at(name: &str, dt: f64, body: &str) -> LimbScene {
    let path = scene_at(name, dt, body);
    let s = LimbScene::load(&path);
    std::fs::remove_file(&path).unwrap();
    s.unwrap()
}

#[test]
fn seated_knees_move_like_the_single_leg() {
    // Hips locked, pelvis fixed: each knee is the single leg of SPEC §2.3, whatever the other
    // does. Same body, moments and stepping; different starts.
    let limb = load(
        "seated",
        r#"
[[joints]]
name = "left_hip"
locked = true
initial_angle_deg = 0.0
[[joints]]
name = "right_hip"
locked = true
initial_angle_deg = 0.0
[[joints]]
name = "left_knee"
initial_angle_deg = 70.0
moments = [{ type = "passive_reference" }]
[[joints]]
name = "right_knee"
initial_angle_deg = 40.0
moments = [{ type = "passive_reference" }]
"#,
    );
    let traj = limb.run().unwrap();
    assert_eq!(traj.names, ["left_knee", "right_knee"]);
    let truth = Subject::load(Path::new("scenes/subjects/s1-truth.toml")).unwrap();
    let leg = LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    for (k, start) in [70.0f64, 40.0].into_iter().enumerate() {
        let mut single =
            EngineLeg::new(&leg, &truth.body(), start.to_radians(), 0.0, STEPPING).unwrap();
        let passive = truth.passive_reference.unwrap_or_default();
        let mut moments = MomentSet::new(vec![Box::new(passive)]);
        let angles = simulate_angles(&mut single, &mut moments, &|_| 0.0, 5000).unwrap();
        let worst = angles
            .iter()
            .zip(&traj.angles[k])
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        println!("seated knee {k}: max |Δθ| against the single leg {worst:.2e} rad");
        assert!(worst <= 1e-6, "{worst}");
    }
}

/// The planar two-link pendulum (thigh on the hip, shank–foot on the knee), written here from
/// its Lagrangian in absolute angles `a1 = q_hip`, `a2 = q_hip + q_knee`, link frames rotated
/// by `a` in the (x, z) plane: `M(q) ä + c(q, ȧ) = Q − ∂V/∂a`.
struct TwoLink {
    /// Thigh: mass, COM (x, z) in its frame, inertia about the COM (axis y); thigh length.
    m1: f64,
    c1: [f64; 2],
    i1: f64,
    l: f64,
    /// Shank–foot.
    m2: f64,
    c2: [f64; 2],
    i2: f64,
    g: f64,
}

impl TwoLink {
    /// `[q_hip, q_knee, q̇_hip, q̇_knee]` → its derivative, with joint torques `(τ_hip, τ_knee)`.
    fn derivative(&self, x: [f64; 4], tau: (f64, f64)) -> [f64; 4] {
        let (a1, a2) = (x[0], x[0] + x[1]);
        let (w1, w2) = (x[2], x[2] + x[3]);
        let q2 = x[1];
        let [c2x, c2z] = self.c2;
        let d_prime = -self.l * (c2x * q2.sin() + c2z * q2.cos());
        let d = self.l * (c2x * q2.cos() - c2z * q2.sin());
        let a = self.m1 * (self.c1[0].powi(2) + self.c1[1].powi(2))
            + self.i1
            + self.m2 * self.l * self.l;
        let c = self.m2 * (c2x * c2x + c2z * c2z) + self.i2;
        let b = self.m2 * d;
        let qd2 = x[3];
        let dv1 = self.g
            * (self.m1 * (self.c1[0] * a1.cos() - self.c1[1] * a1.sin())
                + self.m2 * self.l * a1.cos());
        let dv2 = self.g * self.m2 * (c2x * a2.cos() - c2z * a2.sin());
        let r1 = tau.0 - tau.1 - dv1 - self.m2 * d_prime * (qd2 * w2 + w1 * w2);
        let r2 = tau.1 - dv2 - self.m2 * d_prime * (qd2 * w1 - w1 * w2);
        let det = a * c - b * b;
        let (acc1, acc2) = ((c * r1 - b * r2) / det, (a * r2 - b * r1) / det);
        [x[2], x[3], acc1, acc2 - acc1]
    }

    fn energy(&self, x: [f64; 4]) -> f64 {
        let (a1, a2, w1, w2) = (x[0], x[0] + x[1], x[2], x[2] + x[3]);
        let [c2x, c2z] = self.c2;
        let d = self.l * (c2x * x[1].cos() - c2z * x[1].sin());
        let kinetic =
            0.5 * (self.m1 * (self.c1[0].powi(2) + self.c1[1].powi(2)) + self.i1) * w1 * w1
                + 0.5
                    * self.m2
                    * (w1 * w1 * self.l * self.l
                        + w2 * w2 * (c2x * c2x + c2z * c2z)
                        + 2.0 * w1 * w2 * d)
                + 0.5 * self.i2 * w2 * w2;
        let z1 = self.c1[0] * a1.sin() + self.c1[1] * a1.cos();
        let z2 = self.l * a1.sin() + c2x * a2.sin() + c2z * a2.cos();
        kinetic + self.g * (self.m1 * z1 + self.m2 * z2)
    }

    fn rk4(&self, x: [f64; 4], dt: f64, tau: impl Fn([f64; 4]) -> (f64, f64)) -> [f64; 4] {
        let add = |x: [f64; 4], k: [f64; 4], h: f64| std::array::from_fn(|i| x[i] + h * k[i]);
        let f = |x: [f64; 4]| self.derivative(x, tau(x));
        let k1 = f(x);
        let k2 = f(add(x, k1, dt / 2.0));
        let k3 = f(add(x, k2, dt / 2.0));
        let k4 = f(add(x, k3, dt));
        std::array::from_fn(|i| x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
    }
}

/// The left leg's links as rapier holds them: mass, COM (x, z) and inertia about y.
fn two_link(w: &LimbWorld, limb: &LimbScene, g: f64) -> TwoLink {
    let link = |name: &str| {
        let h = w.links.iter().find(|(n, _)| n == name).unwrap().1;
        let p = w.world.bodies[h].mass_properties().local_mprops;
        let inertia = p.reconstruct_inertia_matrix();
        (
            p.mass() as f64,
            [p.local_com.x as f64, p.local_com.z as f64],
            inertia.y_axis.y as f64,
        )
    };
    let (m1, c1, i1) = link("left_thigh");
    let (m2, c2, i2) = link("left_shank");
    TwoLink {
        m1,
        c1,
        i1,
        l: limb.setup.left.thigh_length_m,
        m2,
        c2,
        i2,
        g,
    }
}

/// The right leg held hanging straight, out of the way of the left one.
const RIGHT_LEG_LOCKED: &str = r#"
[[joints]]
name = "right_hip"
locked = true
initial_angle_deg = -90.0
[[joints]]
name = "right_knee"
locked = true
initial_angle_deg = 90.0
"#;

const HARNESS_LEFT: &str = r#"
[[joints]]
name = "left_hip"
initial_angle_deg = -70.0
moments = [{ type = "spring_damper", stiffness_nm_per_rad = 5.0, damping_nms_per_rad = 1.0, rest_angle_deg = -90.0 }]
[[joints]]
name = "left_knee"
initial_angle_deg = 60.0
moments = [{ type = "spring_damper", stiffness_nm_per_rad = 10.0, damping_nms_per_rad = 0.5, rest_angle_deg = 80.0 }]
"#;

#[test]
fn harness_leg_follows_the_planar_two_link_equations() {
    let limb = load("harness", &format!("{HARNESS_LEFT}{RIGHT_LEG_LOCKED}"));
    let traj = limb.run().unwrap();
    assert_eq!(traj.names, ["left_hip", "left_knee"]);
    let w = limb.world().unwrap();
    let model = two_link(&w, &limb, 9.81);
    // The test's equations conserve energy without the joint moments (RK4 at 0.1 ms).
    let free = |_: [f64; 4]| (0.0, 0.0);
    let mut x = [-70f64.to_radians(), 60f64.to_radians(), 0.0, 0.0];
    let e0 = model.energy(x);
    for _ in 0..20_000 {
        x = model.rk4(x, 1e-4, free);
    }
    assert!(
        (model.energy(x) - e0).abs() < 1e-6 * e0.abs().max(1.0),
        "energy drift"
    );
    // With the scene's hip and knee spring-dampers, against rapier over 5 s.
    let tau = |x: [f64; 4]| {
        (
            -5.0 * (x[0] + 90f64.to_radians()) - 1.0 * x[2],
            -10.0 * (x[1] - 80f64.to_radians()) - 0.5 * x[3],
        )
    };
    let mut x = [-70f64.to_radians(), 60f64.to_radians(), 0.0, 0.0];
    let mut worst: f64 = 0.0;
    for i in 0..=5000 {
        for (angles, q) in traj.angles.iter().zip(&x[..2]) {
            worst = worst.max((angles[i] - q).abs().to_degrees());
        }
        for _ in 0..10 {
            x = model.rk4(x, 1e-4, tau);
        }
    }
    println!("harness: rapier vs the two-link equations, max |Δq| {worst:.4}° over 5 s");
    assert!(worst <= 0.1, "{worst}");

    // The same hip spring-damper as a user's own actuator beside the plugin (the scene's hip
    // gets no moments): both torques act, the motion is the same.
    let own = load(
        "harness-own",
        &format!("{HARNESS_LEFT}{RIGHT_LEG_LOCKED}").replace(
            "moments = [{ type = \"spring_damper\", stiffness_nm_per_rad = 5.0, damping_nms_per_rad = 1.0, rest_angle_deg = -90.0 }]\n",
            "",
        ),
    );
    let mut w = own.world().unwrap();
    assert!(w.actuators[0].moments.is_empty());
    let hip = w.actuators[0].drive.joint;
    let mut worst: f64 = 0.0;
    for i in 0..5000 {
        worst = worst.max((w.actuators[1].drive.joint.angle(&w.world) - traj.angles[1][i]).abs());
        w.step_with(|world| {
            let (q, qd) = (hip.angle(world), hip.velocity(world));
            hip.add_moment(world, -5.0 * (q + 90f64.to_radians()) - 1.0 * qd);
        })
        .unwrap();
    }
    println!(
        "hip spring as a user actuator: max |Δknee| {:.4}°",
        worst.to_degrees()
    );
    assert!(worst.to_degrees() <= 0.1, "{worst}");
}

#[test]
fn without_gravity_internal_moments_keep_the_angular_momentum_about_the_hip_at_zero() {
    // Free hip, no hip moment; a knee spring swings the shank, the thigh answers.
    // Rapier integrates the multibody to first order: |L| is its O(dt) error, zero in the
    // limit (a lost reaction torque would give |L| of the order of the parts themselves).
    let run = |dt: f64| {
        let limb = load_at(
            "momentum",
            dt,
            &format!(
                r#"
[[joints]]
name = "left_hip"
initial_angle_deg = -90.0
[[joints]]
name = "left_knee"
initial_angle_deg = 30.0
moments = [{{ type = "spring_damper", stiffness_nm_per_rad = 20.0, damping_nms_per_rad = 0.0, rest_angle_deg = 90.0 }}]
{RIGHT_LEG_LOCKED}"#
            ),
        );
        let mut w = limb.world().unwrap();
        w.world.gravity = rapier3d::prelude::Vector::ZERO;
        let body = |w: &LimbWorld, name: &str| w.links.iter().find(|(n, _)| n == name).unwrap().1;
        let hip = w.world.bodies[body(&w, "left_thigh")]
            .position()
            .translation;
        // L_y about the hip: Σ (I_yy ω_y + m ((p − H) × v)_y) over the thigh and shank–foot.
        let momentum = |w: &LimbWorld| {
            let (mut l, mut scale) = (0.0f64, 0.0f64);
            for name in ["left_thigh", "left_shank"] {
                let b = &w.world.bodies[body(w, name)];
                let p = b.mass_properties().local_mprops;
                let (m, iyy) = (
                    p.mass() as f64,
                    p.reconstruct_inertia_matrix().y_axis.y as f64,
                );
                let r = b.center_of_mass() - hip;
                let v = b.linvel();
                let spin = iyy * b.angvel().y as f64;
                let orbit = m * (r.z as f64 * v.x as f64 - r.x as f64 * v.z as f64);
                l += spin + orbit;
                scale = scale.max(spin.abs()).max(orbit.abs());
            }
            (l, scale)
        };
        let (mut worst, mut largest) = (0.0f64, 0.0f64);
        for _ in 0..(3.0 / dt).round() as usize {
            w.step().unwrap();
            let (l, scale) = momentum(&w);
            worst = worst.max(l.abs());
            largest = largest.max(scale);
        }
        println!("dt {dt}: max |L| about the hip {worst:.2e}, parts up to {largest:.3} kg m²/s");
        assert!(largest > 0.5, "the leg moved: {largest}");
        worst / largest
    };
    let (coarse, fine) = (run(1e-3), run(2.5e-4));
    assert!(coarse <= 2e-3, "{coarse}");
    assert!(fine <= coarse / 3.0, "{fine} vs {coarse}: not O(dt)");
}

#[test]
fn limb_scene_errors_name_the_field() {
    for (body, expected) in [
        (
            "[[joints]]\nname = \"left_elbow\"\ninitial_angle_deg = 0.0\n",
            "field `joints[0].name`: `left_elbow` is not a revolute joint of the URDF",
        ),
        (
            "[[joints]]\nname = \"left_knee\"\nlocked = true\ninitial_angle_deg = 0.0\nmoments = [{ type = \"passive_reference\" }]\n",
            "field `joints[0].locked`: a locked joint takes no moments",
        ),
        (
            "[[joints]]\nname = \"left_hip\"\ninitial_angle_deg = 0.0\nmoments = [{ type = \"passive_reference\" }]\n",
            "field `joints[0].moments`: a hip (or any joint but a knee) takes spring_damper, constant or none",
        ),
        (
            "[[joints]]\nname = \"left_hip\"\ninitial_angle_deg = \"passive_equilibrium\"\n",
            "field `joints[0].initial_angle_deg`: must be degrees",
        ),
        (
            "[[joints]]\nname = \"left_hip\"\nlocked = true\ninitial_angle_deg = 0.0\ninitial_velocity_deg_s = 10.0\n",
            "field `joints[0].initial_velocity_deg_s`: must lie within ±3600 deg/s, and be 0 for a locked joint",
        ),
        (
            "[[joints]]\nname = \"left_knee\"\ninitial_angle_deg = 0.0\n",
            "field `joints`: `left_hip` is not listed",
        ),
        (
            "[[joints]]\nname = \"left_knee\"\ninitial_angle_deg = 0.0\nmoments = [{ type = \"fuzzy_passive\", model = \"no-such-model.json\" }]\n",
            "no-such-model.json does not exist: identify a model first (the pipeline writes out/model.json)",
        ),
        (
            "[[joints]]\nname = \"left_knee\"\ninitial_angle_deg = 0.0\n[[joints]]\nname = \"left_knee\"\ninitial_angle_deg = 0.0\n",
            "field `joints[1].name`: `left_knee` appears twice",
        ),
        (
            "[[joints]]\nname = \"left_knee\"\ninitial_angle_deg = 400.0\n",
            "field `joints[0].initial_angle_deg`: must be degrees within ±180",
        ),
    ] {
        let path = scene("errors", body);
        let e = LimbScene::load(&path).unwrap_err().to_string();
        std::fs::remove_file(&path).unwrap();
        assert!(e.contains(expected), "{e}");
    }
}

#[test]
fn a_limb_scene_ends_at_a_nan_moment_before_the_world_steps() {
    use crate::common::FailsAt;
    use fesknee::model::moments::MomentSet;
    let limb = load("harness-nan", &format!("{HARNESS_LEFT}{RIGHT_LEG_LOCKED}"));
    let mut w = limb.world().unwrap();
    w.actuators[1].moments = MomentSet::new(vec![Box::new(FailsAt(0.5))]);
    let mut steps = 0;
    let e = loop {
        match w.step() {
            Ok(()) => steps += 1,
            Err(e) => break e,
        }
    };
    // The moment of the step from t is taken at t + ½ ms: the first past 0.5 s is step 500's.
    assert_eq!(steps, 500);
    assert!(
        matches!(e, fesknee::sim::Diverged::Moment { t, .. } if (t - 0.5).abs() < 1e-6),
        "{e}"
    );
    let knee = w.actuators[1].drive.joint;
    let angle = knee.angle(&w.world);
    assert!(w.step().is_err());
    assert_eq!(knee.angle(&w.world), angle, "the world did not step");
}
