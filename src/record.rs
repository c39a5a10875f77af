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
//! - fits: `fit/best_mse`, `fit/mean_mse` on the `generation` timeline; `fit/measured_deg`,
//!   `fit/simulated_deg` on `sim_time`; `fit/mf/<variable>/<term>` on the `mf_x` timeline
//!   (x = −1…1 in 201 steps); `fit/surface`: the passive moment over (angle, velocity) as points

use std::path::{Path, PathBuf};

use re_sdk::{RecordingStream, RecordingStreamBuilder};
use re_sdk_types::archetypes::{Boxes3D, Points3D, Scalars, Transform3D};
use re_sdk_types::components::Color;
use re_sdk_types::datatypes::Quaternion;

use crate::dynamics::{LegGeometry, LinkPose};
use crate::sim::Trajectory;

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

/// An open recording.
pub struct Recorder {
    rec: RecordingStream,
}

impl Recorder {
    /// A recording written to `path` (`.rrd`).
    pub fn create(path: &Path) -> Result<Self, RecordError> {
        let rec = RecordingStreamBuilder::new("fesknee")
            .save(path)
            .map_err(|e| RecordError::Create {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        Ok(Self { rec })
    }

    /// A recording over an existing stream (e.g. an in-memory one in tests).
    pub fn from_stream(rec: RecordingStream) -> Self {
        Self { rec }
    }

    /// Logs one scalar `value` at `path` at time `t` (s).
    pub fn scalar(&self, path: &str, t: f64, value: f64) -> Result<(), RecordError> {
        self.rec.set_duration_secs(TIMELINE, t);
        self.rec.log(path, &Scalars::single(value)).map_err(log_err)
    }

    /// The segment boxes in their link frames (static), after SPEC §2.1's geometry.
    pub fn leg_geometry(&self, g: &LegGeometry) -> Result<(), RecordError> {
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
    pub fn poses(&self, t: f64, poses: &[LinkPose; 3]) -> Result<(), RecordError> {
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
    pub fn trajectory(&self, traj: &Trajectory, rate_hz: f64) -> Result<(), RecordError> {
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
            self.scalar("knee/pulsewidth_us", t, traj.pulsewidth[i])?;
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
        &self,
        boxes: &[crate::engine::VisualBox],
        traj: &crate::limb_scene::JointTrajectory,
        rate_hz: f64,
    ) -> Result<(), RecordError> {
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
        &self,
        run: &crate::control::ControlRun,
        geometry: Option<&LegGeometry>,
    ) -> Result<(), RecordError> {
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
    pub fn trial(&self, name: &str, trial: &crate::trial::Trial) -> Result<(), RecordError> {
        for (i, &t) in trial.time_s.iter().enumerate() {
            self.scalar(
                &format!("trial/{name}/angle_deg"),
                t,
                trial.knee_angle_deg[i],
            )?;
            if let Some(pw) = &trial.pulsewidth_us {
                self.scalar(&format!("trial/{name}/pulsewidth_us"), t, pw[i])?;
            }
        }
        Ok(())
    }

    /// A fit's convergence (best and mean objective) on the `generation` timeline.
    fn convergence(&self, history: &[crate::optim::GenerationStats]) -> Result<(), RecordError> {
        self.rec.reset_time();
        for h in history {
            self.rec
                .set_time_sequence("generation", h.generation as i64);
            for (path, v) in [("fit/best_mse", h.best_ever), ("fit/mean_mse", h.mean)] {
                if v.is_finite() {
                    self.rec.log(path, &Scalars::single(v)).map_err(log_err)?;
                }
            }
        }
        self.rec.reset_time();
        Ok(())
    }

    /// Measured and simulated angles of a fitted trial, on `sim_time`.
    fn measured_and_simulated(
        &self,
        measured: &crate::identify::TrialSeries,
        simulated_deg: &[f64],
    ) -> Result<(), RecordError> {
        for (i, &t) in measured.time_s.iter().enumerate() {
            self.scalar("fit/measured_deg", t, measured.angle_deg[i])?;
            self.scalar("fit/simulated_deg", t, simulated_deg[i])?;
        }
        Ok(())
    }

    /// A stage-1 fit: convergence, measured vs simulated angle, membership functions and the
    /// passive-moment surface (the papers' Fig. 6, 7 and 9).
    pub fn stage1_fit(
        &self,
        history: &[crate::optim::GenerationStats],
        measured: &crate::identify::TrialSeries,
        simulated_deg: &[f64],
        passive: &crate::moments::fuzzy::PassiveModel,
    ) -> Result<(), RecordError> {
        self.convergence(history)?;
        self.measured_and_simulated(measured, simulated_deg)?;
        self.rec.reset_time();
        let names = crate::moments::fuzzy::TERM_NAMES;
        for (var, terms) in [
            ("angle", &passive.angle_terms),
            ("velocity", &passive.velocity_terms),
            ("moment", &passive.moment_terms),
        ] {
            for k in 0..=200 {
                let x = -1.0 + k as f64 / 100.0;
                self.rec.set_time_sequence("mf_x", k as i64);
                for (name, mf) in names.iter().zip(terms.iter()) {
                    self.rec
                        .log(format!("fit/mf/{var}/{name}"), &Scalars::single(mf.eval(x)))
                        .map_err(log_err)?;
                }
            }
        }
        self.rec.reset_time();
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
            self.rec
                .log_static("fit/surface", &Points3D::new(points))
                .map_err(log_err)?;
        }
        Ok(())
    }

    /// A stage-2 fit: convergence, measured vs simulated angle, the whole simulated trial (leg,
    /// pulsewidth, activation, moments), the Pareto front (MOGA) and slices of the active
    /// moment surface (002 Fig. 13–15: over pulsewidth × angle at rest, pulsewidth × velocity
    /// at 30°, angle × velocity at 300 µs).
    pub fn stage2_fit(
        &self,
        problem: &crate::identify::stage2::ActiveProblem,
        result: &crate::identify::stage2::Stage2Result,
    ) -> Result<(), RecordError> {
        self.convergence(&result.fit.history)?;
        let activation = result.activation.as_ref();
        if let Some(traj) = problem.trajectory(&result.active, activation) {
            self.leg_geometry(&problem.evaluator.geometry)?;
            self.trajectory(&traj, 50.0)?;
        }
        if let Some(simulated) = problem.predict(&result.active, activation) {
            self.measured_and_simulated(&problem.evaluator.trial, &simulated)?;
        }
        self.rec.reset_time();
        if !result.fit.front.is_empty() {
            let points: Vec<[f32; 3]> = result
                .fit
                .front
                .iter()
                .map(|&[mse, w]| [mse as f32, w as f32, 0.0])
                .collect();
            self.rec
                .log_static("fit/pareto_front", &Points3D::new(points))
                .map_err(log_err)?;
        }
        if let Ok(m) = result.active.moment() {
            let a = &result.active;
            let (pw_max, angle_max, vel_max) =
                (1.0 / a.s_pulsewidth, 1.0 / a.s_angle, 1.0 / a.s_velocity);
            let grid = |f: &dyn Fn(f64, f64) -> [f64; 3]| -> Vec<[f32; 3]> {
                (0..=30)
                    .flat_map(|i| (0..=30).map(move |j| (i as f64 / 30.0, j as f64 / 30.0)))
                    .map(|(u, v)| f(u, v).map(|c| c as f32))
                    .collect()
            };
            let slices: [(&str, Vec<[f32; 3]>); 3] = [
                (
                    "fit/active_surface/pulsewidth_angle",
                    grid(&|u, v| {
                        let (pw, th) = (u * pw_max, v * angle_max);
                        [pw, th, m.eval_units(pw, th, 0.0)]
                    }),
                ),
                (
                    "fit/active_surface/pulsewidth_velocity",
                    grid(&|u, v| {
                        let (pw, w) = (u * pw_max, (2.0 * v - 1.0) * vel_max);
                        [pw, w, m.eval_units(pw, 30.0, w)]
                    }),
                ),
                (
                    "fit/active_surface/angle_velocity",
                    grid(&|u, v| {
                        let (th, w) = (u * angle_max, (2.0 * v - 1.0) * vel_max);
                        [th, w, m.eval_units(300.0, th, w)]
                    }),
                ),
            ];
            for (path, points) in slices {
                self.rec
                    .log_static(path, &Points3D::new(points))
                    .map_err(log_err)?;
            }
        }
        Ok(())
    }

    /// Flushes everything to the sink.
    pub fn finish(self) -> Result<(), RecordError> {
        self.rec.flush_blocking().map_err(log_err)
    }
}
