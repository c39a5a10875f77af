//! Running a knee plant: building one of any backend, the one step loop ([`run`]) and the
//! trajectories it yields.

#[cfg(feature = "tool")]
use crate::dynamics::{Kane, LegGeometry, RigidShankFoot, Rk4Plant};
use crate::dynamics::{KneePlant, LinkPose};
#[cfg(feature = "tool")]
use crate::engine::{EngineLeg, LegModel, Stepping, UrdfError};
use crate::model::moments::{KneeState, MomentSet};

#[cfg(feature = "tool")]
pub mod limb_scene;
mod run;
#[cfg(feature = "tool")]
pub mod scene;
#[cfg(feature = "tool")]
pub mod truth;

#[cfg(feature = "tool")]
use crate::model::subject::BodyParams;
pub use run::{
    ByTime, Diverged, KneeWorld, Leg, Observer, Stimulation, Unstimulated, moment_failure, run,
};

pub use crate::model::Backend;

#[cfg(feature = "tool")]
/// A plant of `backend` for `body`, knee at `theta0` (rad) moving at `omega0` (rad/s). The
/// RK4 references use `geometry` for drawing and the step `stepping.dt`.
pub fn build_plant(
    backend: Backend,
    leg: &LegModel,
    body: &BodyParams,
    geometry: LegGeometry,
    (theta0, omega0): (f64, f64),
    stepping: Stepping,
) -> Result<Box<dyn KneePlant>, UrdfError> {
    Ok(match backend {
        Backend::Rapier => Box::new(EngineLeg::new(leg, body, theta0, omega0, stepping)?),
        Backend::Rigid => Box::new(Rk4Plant::new(
            RigidShankFoot::new(*body),
            geometry,
            theta0,
            omega0,
            stepping.dt,
        )),
        Backend::Kane => Box::new(Rk4Plant::new(
            Kane::new(*body),
            geometry,
            theta0,
            omega0,
            stepping.dt,
        )),
    })
}

/// Everything a simulation produced, one entry per step boundary (`steps + 1` samples).
#[derive(Debug, Clone, Default)]
pub struct Trajectory {
    pub time: Vec<f64>,
    /// rad
    pub theta: Vec<f64>,
    /// rad/s
    pub omega: Vec<f64>,
    /// µs, as applied during the step that starts at each sample.
    pub pulsewidth: Vec<f64>,
    pub moment_names: Vec<String>,
    /// `moments[k][i]`: moment `k` (Nm) at sample `i`.
    pub moments: Vec<Vec<f64>>,
    /// Internal states of the moments (e.g. activation) at each sample, by name.
    pub internal: Vec<(String, Vec<f64>)>,
    /// Thigh, shank and foot poses at each sample.
    pub poses: Vec<[LinkPose; 3]>,
}

impl Trajectory {
    /// Knee angle (deg) linearly interpolated at `times` (s); times outside the record clamp.
    pub fn angles_deg_at(&self, times: &[f64]) -> Vec<f64> {
        crate::formats::trial::interpolate(&self.time, &self.theta, times)
            .into_iter()
            .map(f64::to_degrees)
            .collect()
    }
}

/// Every joint's angle over time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct JointTrajectory {
    pub time: Vec<f64>,
    /// The free joints, in the scene's order.
    pub names: Vec<String>,
    /// `angles[k][i]`: joint `k` (rad) at sample `i`.
    pub angles: Vec<Vec<f64>>,
    /// The rigid bodies' link names.
    pub links: Vec<String>,
    /// Every link's pose at each sample, in `links` order.
    pub poses: Vec<Vec<LinkPose>>,
}

impl JointTrajectory {
    /// The sample times `k / rate_hz` within the run.
    pub fn sample_times(&self, rate_hz: f64) -> Vec<f64> {
        let end = self.time.last().copied().unwrap_or(0.0);
        let n = (end * rate_hz + 1e-9).floor() as usize + 1;
        (0..n).map(|k| k as f64 / rate_hz).collect()
    }

    /// The step nearest each of `times`.
    pub fn nearest_steps(&self, times: &[f64]) -> Vec<usize> {
        let dt = match self.time.as_slice() {
            [t0, t1, ..] => t1 - t0,
            _ => return vec![0; times.len()],
        };
        times
            .iter()
            .map(|t| ((t / dt).round() as usize).min(self.time.len() - 1))
            .collect()
    }

    /// CSV `time_s,<joint>_deg,…` at the times `k / rate_hz`, each joint's angle interpolated
    /// linearly between steps.
    pub fn to_csv(&self, rate_hz: f64) -> String {
        let times = self.sample_times(rate_hz);
        let columns: Vec<Vec<f64>> = self
            .angles
            .iter()
            .map(|a| crate::formats::trial::interpolate(&self.time, a, &times))
            .collect();
        let mut out = String::from("time_s");
        for n in &self.names {
            out += &format!(",{n}_deg");
        }
        out.push('\n');
        for (i, t) in times.iter().enumerate() {
            out += &format!("{t:.4}");
            for c in &columns {
                out += &format!(",{:.4}", c[i].to_degrees());
            }
            out.push('\n');
        }
        out
    }
}

/// Records a knee's angle (rad) at every step boundary: the fast path of identification.
struct Angles(Vec<f64>);

impl<W: ?Sized> Observer<W> for Angles {
    fn observe(&mut self, _: &W, _: usize, _: usize, s: &KneeState) {
        self.0.push(s.theta);
    }
}

/// The fast path for identification: knee angle (rad) at every step boundary, and nothing else.
pub fn simulate_angles(
    plant: &mut dyn KneePlant,
    moments: &mut MomentSet,
    pulsewidth: &dyn Fn(f64) -> f64,
    steps: usize,
) -> Result<Vec<f64>, Diverged> {
    let mut angles = Angles(Vec::with_capacity(steps + 1));
    Leg::new(plant, moments).run(&mut ByTime(pulsewidth), &mut angles, steps)?;
    Ok(angles.0)
}

/// Records everything of a leg at every step boundary into a [`Trajectory`].
struct Recorder {
    traj: Trajectory,
    values: Vec<f64>,
    internal: Vec<(&'static str, f64)>,
}

impl Observer<Leg<'_>> for Recorder {
    fn observe(&mut self, leg: &Leg<'_>, _: usize, _: usize, s: &KneeState) {
        let traj = &mut self.traj;
        traj.time.push(s.t);
        traj.theta.push(s.theta);
        traj.omega.push(s.omega);
        traj.pulsewidth.push(s.pulsewidth_us);
        traj.poses.push(leg.plant.link_poses());
        leg.moments.each(s, &mut self.values);
        for (column, v) in traj.moments.iter_mut().zip(self.values.iter()) {
            column.push(*v);
        }
        leg.moments.internal_state(&mut self.internal);
        for ((_, column), (_, v)) in traj.internal.iter_mut().zip(self.internal.iter()) {
            column.push(*v);
        }
    }
}

/// The full record: angles, velocities, pulsewidth, each moment and the link poses.
pub fn simulate(
    plant: &mut dyn KneePlant,
    moments: &mut MomentSet,
    pulsewidth: &dyn Fn(f64) -> f64,
    steps: usize,
) -> Result<Trajectory, Diverged> {
    let mut internal = Vec::new();
    moments.internal_state(&mut internal);
    let mut recorder = Recorder {
        traj: Trajectory {
            moment_names: moments.names(),
            moments: vec![Vec::with_capacity(steps + 1); moments.len()],
            internal: internal
                .iter()
                .map(|(n, _)| (n.to_string(), Vec::with_capacity(steps + 1)))
                .collect(),
            ..Default::default()
        },
        values: Vec::with_capacity(moments.len()),
        internal,
    };
    Leg::new(plant, moments).run(&mut ByTime(pulsewidth), &mut recorder, steps)?;
    Ok(recorder.traj)
}
