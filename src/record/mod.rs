//! Rerun recordings (`.rrd`) for offline review: the leg in 3D and the knee's time series on a
//! `sim_time` timeline. Entity layout:
//!
//! - `leg/{thigh,shank,foot}`: link transforms; `leg/*/box`: the segment boxes (static)
//! - `knee/angle_deg`, `knee/velocity_deg_s`, `knee/pulsewidth_us`
//! - `moments/<name>` for each knee moment and `moments/total` (Nm)
//! - `muscle/<name>`: internal states of the moments (activation, fitness)
//! - `trial/<name>/angle_deg`: measured trials (goniometer samples)
//! - control runs: `control/{reference,measured,true}_deg`, `control/pulsewidth_us`,
//!   `control/activation`, and the leg's link transforms
//! - limb scenes: `body/<link>` transforms with their boxes, `joints/<joint>_deg`
//! - fits: `fit/best_mse`, `fit/mean_mse` on the `generation` timeline; `fit/measured_deg`
//!   on `sim_time` beside the simulated angle (stage 1: `fit/simulated_deg`; stage 2: the
//!   simulated trial's `knee/angle_deg`); `fit/mf/<variable>`: the five membership functions
//!   over the normalised universe as lines (static); `fit/surface`: the passive moment over
//!   (angle, velocity) as points; stage 2: `fit/pareto_front`, `fit/active_surface/<slice>`
//!
//! Every recording carries a blueprint (the `layout` module) built from what was logged.

mod layout;

use std::path::{Path, PathBuf};

use re_sdk::RecordingStream;
use re_sdk::RecordingStreamBuilder;
use re_sdk_types::archetypes::{
    Boxes3D, LineStrips2D, Points2D, Points3D, Scalars, Transform3D, ViewCoordinates,
};
use re_sdk_types::components::Color;
use re_sdk_types::datatypes::Quaternion;

use crate::dynamics::{LegGeometry, LinkPose};
use crate::fuzzy::Mf;
use crate::sim::Trajectory;
pub use layout::GENERATION;
use layout::Shown;

/// The timeline every series is logged on.
pub const TIMELINE: &str = "sim_time";
/// Names of the three link entities, in [`LinkPose`] order.
pub const LINKS: [&str; 3] = ["leg/thigh", "leg/shank", "leg/foot"];

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{path}: cannot create recording: {message}")]
    Create { path: PathBuf, message: String },
    #[error("recording: {0}")]
    Log(String),
}

fn log_err(e: impl std::fmt::Display) -> RecordError {
    RecordError::Log(e.to_string())
}

/// An open recording: the stream, and what it holds so far (for its blueprint).
pub struct Recorder {
    rec: RecordingStream,
    shown: Shown,
}

/// Term colours NB…PB, cold to warm.
const TERM_COLORS: [[u8; 3]; 5] = [
    [60, 90, 200],
    [80, 170, 220],
    [120, 120, 120],
    [230, 150, 60],
    [200, 50, 50],
];

/// One scored trial of a session recording: where it starts in the session and its angles
/// (deg) at its samples (s from its own start).
/// A closed-loop run at its pulses, as `control::ControlRun` holds it.
pub struct ControlTrace<'a> {
    pub time_s: &'a [f64],
    pub reference_deg: &'a [f64],
    pub measured_deg: &'a [f64],
    /// The plant's true angle (deg).
    pub angle_deg: &'a [f64],
    pub pulsewidth_us: &'a [f64],
    pub activation: &'a [f64],
}

/// A stage-2 fit: how it converged, the trial it fitted, and the fitted model simulated on it.
pub struct Stage2Trace<'a> {
    pub history: &'a [crate::model::Generation],
    /// MOGA's Pareto front (MSE, Σw); empty for the other optimisers.
    pub front: &'a [[f64; 2]],
    pub time_s: &'a [f64],
    pub measured_deg: &'a [f64],
    /// The fitted model over the trial, with the leg drawn from `geometry`.
    pub simulated: Option<&'a Trajectory>,
    pub geometry: &'a LegGeometry,
    pub active: &'a crate::model::moments::fuzzy::ActiveModel,
    /// The active model reads an activation (an activation stage precedes it), not the
    /// pulsewidth.
    pub activation: bool,
}

pub struct SessionTrace<'a> {
    pub name: &'a str,
    pub start_s: f64,
    pub time_s: &'a [f64],
    pub measured_deg: &'a [f64],
    pub predicted_deg: &'a [f64],
}

impl Recorder {
    /// A recording written to `path` (`.rrd`). Its application id is `fesknee-<file stem>`:
    /// the viewer keeps one blueprint per application, so recordings opened together (a
    /// pendulum trial beside a fit, say) each keep their own layout.
    pub fn create(path: &Path) -> Result<Self, RecordError> {
        let stem: String = path
            .file_stem()
            .map_or("recording".into(), |s| s.to_string_lossy())
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        let app = re_sdk::ApplicationId::try_new(format!("fesknee-{stem}"))
            .unwrap_or_else(|_| re_sdk::ApplicationId::from("fesknee"));
        let rec = RecordingStreamBuilder::new(app)
            .save(path)
            .map_err(|e| RecordError::Create {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        Ok(Self {
            rec,
            shown: Shown::default(),
        })
    }

    /// Marks `path` as a 3D space with z up (the leg hangs along −z): the viewer then shows it
    /// upright rather than from below.
    fn z_up(&self, path: &str) -> Result<(), RecordError> {
        self.rec
            .log_static(path, &ViewCoordinates::RIGHT_HAND_Z_UP())
            .map_err(log_err)
    }

    /// Logs one scalar `value` at `path` at time `t` (s).
    fn scalar(&self, path: &str, t: f64, value: f64) -> Result<(), RecordError> {
        self.rec.set_duration_secs(TIMELINE, t);
        self.rec.log(path, &Scalars::single(value)).map_err(log_err)
    }

    /// The segment boxes in their link frames (static), after SPEC §2.1's geometry.
    pub fn leg_geometry(&mut self, g: &LegGeometry) -> Result<(), RecordError> {
        self.z_up("leg")?;
        self.shown.scene = Some("leg");
        let (l1, q2, lf) = (
            g.thigh_length as f32,
            g.shank_length as f32,
            g.foot_length as f32,
        );
        let boxes = [
            (
                [l1 / 2.0, 0.0, 0.0],
                [l1, 0.12, 0.12],
                Color::from_rgb(120, 120, 200),
            ),
            (
                [0.0, 0.0, -q2 / 2.0],
                [0.09, 0.09, q2],
                Color::from_rgb(200, 120, 80),
            ),
            (
                [lf / 2.0 - 0.02, 0.0, -0.03],
                [lf, 0.09, 0.06],
                Color::from_rgb(80, 160, 80),
            ),
        ];
        for (link, (center, size, color)) in LINKS.iter().zip(boxes) {
            let b = Boxes3D::from_centers_and_sizes([center], [size]).with_colors([color]);
            self.rec
                .log_static(format!("{link}/box"), &b)
                .map_err(log_err)?;
        }
        Ok(())
    }

    /// Link transforms at time `t`.
    fn poses(&self, t: f64, poses: &[LinkPose; 3]) -> Result<(), RecordError> {
        self.rec.set_duration_secs(TIMELINE, t);
        for (link, p) in LINKS.iter().zip(poses) {
            let tf = Transform3D::from_translation_rotation(
                p.translation,
                Quaternion::from_xyzw(p.rotation_xyzw),
            );
            self.rec.log(*link, &tf).map_err(log_err)?;
        }
        Ok(())
    }

    /// A whole trajectory, thinned to at most `rate_hz` frames per second.
    pub fn trajectory(&mut self, traj: &Trajectory, rate_hz: f64) -> Result<(), RecordError> {
        let stimulated = traj.pulsewidth.iter().any(|&p| p > 0.0);
        self.shown.angle("knee/angle_deg");
        self.shown.velocity = true;
        self.shown.moments = true;
        if stimulated {
            self.shown.pulsewidth("knee/pulsewidth_us");
        }
        for (name, _) in &traj.internal {
            self.shown.activation(&format!("muscle/{name}"));
        }
        let mut next = f64::NEG_INFINITY;
        for i in 0..traj.time.len() {
            let t = traj.time[i];
            if t + 1e-9 < next {
                continue;
            }
            next = t + 1.0 / rate_hz;
            if let Some(p) = traj.poses.get(i) {
                self.poses(t, p)?;
            }
            self.scalar("knee/angle_deg", t, traj.theta[i].to_degrees())?;
            self.scalar("knee/velocity_deg_s", t, traj.omega[i].to_degrees())?;
            if stimulated {
                self.scalar("knee/pulsewidth_us", t, traj.pulsewidth[i])?;
            }
            let mut total = 0.0;
            for (name, column) in traj.moment_names.iter().zip(&traj.moments) {
                self.scalar(&format!("moments/{name}"), t, column[i])?;
                total += column[i];
            }
            self.scalar("moments/total", t, total)?;
            for (name, column) in &traj.internal {
                self.scalar(&format!("muscle/{name}"), t, column[i])?;
            }
        }
        Ok(())
    }

    /// A limb scene's run at the times `k / rate_hz` (the nearest step's state): every rigid
    /// body with its boxes, every joint's angle.
    pub fn limb(
        &mut self,
        boxes: &[crate::engine::VisualBox],
        traj: &crate::sim::JointTrajectory,
        rate_hz: f64,
    ) -> Result<(), RecordError> {
        self.z_up("body")?;
        self.shown.scene = Some("body");
        self.shown.joints = true;
        let f32s = |v: [f64; 3]| v.map(|c| c as f32);
        for link in &traj.links {
            let (centers, sizes): (Vec<[f32; 3]>, Vec<[f32; 3]>) = boxes
                .iter()
                .filter(|b| b.body == *link)
                .map(|b| (f32s(b.center), f32s(b.size)))
                .unzip();
            let color = match link.as_str() {
                "pelvis" => Color::from_rgb(150, 150, 150),
                l if l.ends_with("thigh") => Color::from_rgb(120, 120, 200),
                _ => Color::from_rgb(200, 120, 80),
            };
            let b = Boxes3D::from_centers_and_sizes(centers, sizes).with_colors([color]);
            self.rec
                .log_static(format!("body/{link}/box"), &b)
                .map_err(log_err)?;
        }
        let times = traj.sample_times(rate_hz);
        for (&t, i) in times.iter().zip(traj.nearest_steps(&times)) {
            self.rec.set_duration_secs(TIMELINE, t);
            for (link, p) in traj.links.iter().zip(&traj.poses[i]) {
                let tf = Transform3D::from_translation_rotation(
                    p.translation,
                    Quaternion::from_xyzw(p.rotation_xyzw),
                );
                self.rec.log(format!("body/{link}"), &tf).map_err(log_err)?;
            }
            for (name, angles) in traj.names.iter().zip(&traj.angles) {
                self.scalar(&format!("joints/{name}_deg"), t, angles[i].to_degrees())?;
            }
        }
        Ok(())
    }

    /// A closed-loop run at its pulses: reference, measured and true angle, pulsewidth,
    /// activation, and the leg (when its geometry is known) at the true angle.
    pub fn control_run(
        &mut self,
        run: &ControlTrace<'_>,
        geometry: Option<&LegGeometry>,
    ) -> Result<(), RecordError> {
        for path in [
            "control/reference_deg",
            "control/measured_deg",
            "control/true_deg",
        ] {
            self.shown.angle(path);
        }
        self.shown.pulsewidth("control/pulsewidth_us");
        self.shown.activation("control/activation");
        if let Some(g) = geometry {
            self.leg_geometry(g)?;
        }
        for (i, &t) in run.time_s.iter().enumerate() {
            if let Some(g) = geometry {
                self.poses(t, &g.link_poses(run.angle_deg[i].to_radians()))?;
            }
            self.scalar("control/reference_deg", t, run.reference_deg[i])?;
            self.scalar("control/measured_deg", t, run.measured_deg[i])?;
            self.scalar("control/true_deg", t, run.angle_deg[i])?;
            self.scalar("control/pulsewidth_us", t, run.pulsewidth_us[i])?;
            self.scalar("control/activation", t, run.activation[i])?;
        }
        Ok(())
    }

    /// A measured trial's angles (and pulsewidths) as `trial/<name>/...` series.
    pub fn trial(
        &mut self,
        name: &str,
        trial: &crate::formats::trial::Trial,
    ) -> Result<(), RecordError> {
        let angle = format!("trial/{name}/angle_deg");
        let pulsewidth = format!("trial/{name}/pulsewidth_us");
        let pw = trial
            .pulsewidth_us
            .as_ref()
            .filter(|pw| pw.iter().any(|&p| p > 0.0));
        self.shown.angle(&angle);
        if pw.is_some() {
            self.shown.pulsewidth(&pulsewidth);
        }
        for (i, &t) in trial.time_s.iter().enumerate() {
            self.scalar(&angle, t, trial.knee_angle_deg[i])?;
            if let Some(pw) = pw {
                self.scalar(&pulsewidth, t, pw[i])?;
            }
        }
        Ok(())
    }

    /// A fit's convergence (best and mean objective) on the `generation` timeline.
    fn convergence(&mut self, history: &[crate::model::Generation]) -> Result<(), RecordError> {
        self.shown.convergence = true;
        self.rec.reset_time();
        for h in history {
            self.rec.set_time_sequence(GENERATION, h.generation as i64);
            for (path, v) in [("fit/best_mse", h.best_ever), ("fit/mean_mse", h.mean)] {
                if let Some(v) = v {
                    self.rec.log(path, &Scalars::single(v)).map_err(log_err)?;
                }
            }
        }
        self.rec.reset_time();
        Ok(())
    }

    /// An angle series (deg) at `times`, on `sim_time`, in the knee-angle plot.
    fn angle_series(
        &mut self,
        path: &str,
        times: &[f64],
        angles_deg: &[f64],
    ) -> Result<(), RecordError> {
        self.shown.angle(path);
        for (&t, &a) in times.iter().zip(angles_deg) {
            self.scalar(path, t, a)?;
        }
        Ok(())
    }

    /// A stage-1 fit: convergence, measured vs simulated angle, membership functions and the
    /// passive-moment surface (the papers' Fig. 6, 7 and 9).
    pub fn stage1_fit(
        &mut self,
        history: &[crate::model::Generation],
        (time_s, measured_deg): (&[f64], &[f64]),
        simulated_deg: &[f64],
        passive: &crate::model::moments::fuzzy::PassiveModel,
    ) -> Result<(), RecordError> {
        self.convergence(history)?;
        self.angle_series("fit/measured_deg", time_s, measured_deg)?;
        self.angle_series("fit/simulated_deg", time_s, simulated_deg)?;
        for (var, terms) in [
            ("angle", &passive.angle_terms),
            ("velocity", &passive.velocity_terms),
            ("moment", &passive.moment_terms),
        ] {
            self.membership_functions(var, terms)?;
        }
        if let Ok(m) = passive.moment() {
            let (amax, vmax) = (1.0 / passive.s_angle, 1.0 / passive.s_velocity);
            let mut points = Vec::new();
            for i in 0..=40 {
                for j in 0..=40 {
                    let a = -amax + 2.0 * amax * i as f64 / 40.0;
                    let v = -vmax + 2.0 * vmax * j as f64 / 40.0;
                    // Normalised axes as in 001 Fig. 9: angle, velocity, moment / S3.
                    points.push([
                        (a * passive.s_angle) as f32,
                        (v * passive.s_velocity) as f32,
                        (m.eval_deg(a, v) / passive.s_moment) as f32,
                    ]);
                }
            }
            self.surface(
                "fit/surface",
                "Passive moment (normalised, 001 Fig. 9)",
                points,
            )?;
        }
        Ok(())
    }

    /// The five terms of `var` over its normalised universe [−1, 1] as lines, one plot, each
    /// drawn over its support within the universe (so that its label sits on it). (2D views
    /// point y down: a membership grade μ is drawn at −μ, so peaks point up.)
    fn membership_functions(&mut self, var: &str, terms: &[Mf]) -> Result<(), RecordError> {
        let x = |k: usize| -1.0 + k as f64 / 100.0;
        let strips: Vec<Vec<[f32; 2]>> = terms
            .iter()
            .map(|mf| {
                let on: Vec<usize> = (0..=200).filter(|&k| mf.eval(x(k)) > 0.0).collect();
                let (first, last) = match (on.first(), on.last()) {
                    (Some(&a), Some(&b)) => (a.saturating_sub(1), (b + 1).min(200)),
                    _ => (0, 200),
                };
                (first..=last)
                    .map(|k| [x(k) as f32, -mf.eval(x(k)) as f32])
                    .collect()
            })
            .collect();
        let n = strips.len();
        let path = format!("fit/mf/{var}");
        let lines = LineStrips2D::new(strips)
            .with_colors(
                TERM_COLORS
                    .iter()
                    .take(n)
                    .map(|c| Color::from_rgb(c[0], c[1], c[2])),
            )
            .with_labels(
                crate::model::moments::fuzzy::TERM_NAMES
                    .iter()
                    .take(n)
                    .copied(),
            )
            .with_radii([0.005f32]);
        self.rec
            .log_static(path.as_str(), &lines)
            .map_err(log_err)?;
        self.shown
            .plots2d
            .push((path, format!("Membership functions: {var} (normalised)")));
        Ok(())
    }

    /// A static 3D point surface shown in its own view.
    fn surface(
        &mut self,
        path: &str,
        title: &str,
        points: Vec<[f32; 3]>,
    ) -> Result<(), RecordError> {
        self.z_up(path)?;
        self.rec
            .log_static(path, &Points3D::new(points).with_radii([0.008f32]))
            .map_err(log_err)?;
        self.shown.surfaces.push((path.into(), title.into()));
        Ok(())
    }

    /// A stage-2 fit: convergence, measured vs simulated angle, the whole simulated trial (leg,
    /// pulsewidth, activation, moments), the Pareto front (MOGA) and slices of the active
    /// moment surface (002 Fig. 13–15: over pulsewidth × angle at rest, pulsewidth × velocity
    /// at 30°, angle × velocity at 300 µs; behind an activation stage, the activation stands
    /// for the pulsewidth and full activation for 300 µs).
    pub fn stage2_fit(&mut self, fit: &Stage2Trace<'_>) -> Result<(), RecordError> {
        self.convergence(fit.history)?;
        if let Some(traj) = fit.simulated {
            self.leg_geometry(fit.geometry)?;
            self.trajectory(traj, 50.0)?;
        }
        // The simulated angle is the trajectory's `knee/angle_deg`; the measured one beside it.
        self.angle_series("fit/measured_deg", fit.time_s, fit.measured_deg)?;
        self.rec.reset_time();
        let (a, activation) = (fit.active, fit.activation);
        let input = if activation {
            "activation"
        } else {
            "pulsewidth"
        };
        for (var, terms) in [
            (input, &a.pulsewidth_terms),
            ("angle", &a.angle_terms),
            ("velocity", &a.velocity_terms),
            ("moment", &a.moment_terms),
        ] {
            self.membership_functions(var, terms)?;
        }
        if !fit.front.is_empty() {
            self.pareto_front(fit.front)?;
        }
        if let Ok(m) = a.moment() {
            let (pw_max, angle_max, vel_max) =
                (1.0 / a.s_pulsewidth, 1.0 / a.s_angle, 1.0 / a.s_velocity);
            // Normalised axes as in 002 Fig. 13–15: inputs over [0, 1] (velocity [−1, 1]),
            // moment / S4.
            let grid = |f: &dyn Fn(f64, f64) -> f64, signed: bool| -> Vec<[f32; 3]> {
                (0..=30)
                    .flat_map(|i| (0..=30).map(move |j| (i as f64 / 30.0, j as f64 / 30.0)))
                    .map(|(u, v)| {
                        let v = if signed { 2.0 * v - 1.0 } else { v };
                        [u as f32, v as f32, (f(u, v) / a.s_moment) as f32]
                    })
                    .collect()
            };
            let slices = [
                (
                    "fit/active_surface/input_angle",
                    format!("Active moment over {input} × angle, at rest (002 Fig. 13)"),
                    grid(&|u, v| m.eval_units(u * pw_max, v * angle_max, 0.0), false),
                ),
                (
                    "fit/active_surface/input_velocity",
                    format!("Active moment over {input} × velocity, at 30° (002 Fig. 14)"),
                    grid(&|u, v| m.eval_units(u * pw_max, 30.0, v * vel_max), true),
                ),
                (
                    "fit/active_surface/angle_velocity",
                    format!(
                        "Active moment over angle × velocity, at {} (002 Fig. 15)",
                        if activation {
                            "full activation"
                        } else {
                            "300 µs"
                        }
                    ),
                    grid(
                        &|u, v| {
                            let full = if activation { 1.0 } else { 300.0 };
                            m.eval_units(full, u * angle_max, v * vel_max)
                        },
                        true,
                    ),
                ),
            ];
            for (path, title, points) in slices {
                self.surface(path, &title, points)?;
            }
        }
        Ok(())
    }

    /// A session fit on one timeline in session seconds: the stage-2 convergence, each scored
    /// trial's measured and predicted angle (`session/<trial>/…`) and the muscle's fitness
    /// through the whole session, rests included (`session/fitness`).
    pub fn session_fit(
        &mut self,
        history: &[crate::model::Generation],
        trials: &[SessionTrace<'_>],
        fitness: &[[f64; 2]],
    ) -> Result<(), RecordError> {
        self.convergence(history)?;
        for trace in trials {
            let times: Vec<f64> = trace.time_s.iter().map(|t| trace.start_s + t).collect();
            for (series, angles) in [
                ("measured_deg", trace.measured_deg),
                ("predicted_deg", trace.predicted_deg),
            ] {
                let path = format!("session/{}/{series}", trace.name);
                self.angle_series(&path, &times, angles)?;
            }
        }
        if !fitness.is_empty() {
            self.shown.activation("session/fitness");
            for &[t, f] in fitness {
                self.scalar("session/fitness", t, f)?;
            }
        }
        Ok(())
    }

    /// MOGA's Pareto front (MSE, Σw), each objective normalised to the front's range, the two
    /// ends labelled with their values.
    fn pareto_front(&mut self, front: &[[f64; 2]]) -> Result<(), RecordError> {
        let range = |k: usize| {
            let lo = front.iter().map(|f| f[k]).fold(f64::INFINITY, f64::min);
            let hi = front.iter().map(|f| f[k]).fold(f64::NEG_INFINITY, f64::max);
            (lo, (hi - lo).max(f64::MIN_POSITIVE))
        };
        let ((mse0, mse_span), (w0, w_span)) = (range(0), range(1));
        let mut sorted = front.to_vec();
        sorted.sort_by(|a, b| a[0].total_cmp(&b[0]));
        let points: Vec<[f32; 2]> = sorted
            .iter()
            .map(|f| {
                [
                    ((f[0] - mse0) / mse_span) as f32,
                    // 2D views point y down: a larger Σw is drawn higher.
                    (-(f[1] - w0) / w_span) as f32,
                ]
            })
            .collect();
        let last = sorted.len() - 1;
        let labels: Vec<String> = (0..sorted.len())
            .map(|i| {
                if i == 0 || i == last {
                    format!("MSE {:.3}, Σw {:.1}", sorted[i][0], sorted[i][1])
                } else {
                    String::new()
                }
            })
            .collect();
        let path = "fit/pareto_front";
        self.rec
            .log_static(
                path,
                &Points2D::new(points)
                    .with_labels(labels)
                    .with_radii([0.015f32]),
            )
            .map_err(log_err)?;
        self.shown.plots2d.push((
            path.into(),
            "Pareto front: MSE (right) vs Σ weights (up), normalised".into(),
        ));
        Ok(())
    }

    /// Sends the blueprint of what was logged and flushes everything to the sink.
    pub fn finish(self) -> Result<(), RecordError> {
        if let Some(blueprint) = self.shown.blueprint() {
            blueprint
                .send(&self.rec, re_sdk::blueprint::BlueprintActivation::default())
                .map_err(log_err)?;
        }
        self.rec.flush_blocking().map_err(log_err)
    }
}
