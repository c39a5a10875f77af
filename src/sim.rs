//! Running a knee plant: the step loop shared by every backend, and the trajectories it yields.

#[cfg(feature = "tool")]
use crate::dynamics::{Kane, LegGeometry, RigidShankFoot, Rk4Plant};
use crate::dynamics::{KneePlant, LinkPose};
#[cfg(feature = "tool")]
use crate::engine::{EngineLeg, LegModel, Stepping, UrdfError};
use crate::moments::{KneeState, MomentSet};
#[cfg(feature = "tool")]
use crate::subject::BodyParams;

/// Longest simulated or measured record (s): an hour, a long laboratory session (3.6 million
/// steps of a 1 ms plant). Experiments, scenes, trials and programmes beyond it are refused.
pub const MAX_DURATION_S: f64 = 3600.0;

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

/// Why a run ended before its end: every loop (a fit's candidate, `simulate`, `export`,
/// `control`, a limb scene) stops at the first of these and writes nothing past it.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Diverged {
    /// The state left the physical range: angle or velocity not finite, or beyond ±360°.
    #[error("simulation diverged at t = {t:.3} s (knee angle {theta_deg} deg)")]
    State { t: f64, theta_deg: f64 },
    /// A knee moment was not finite (NaN or ∞) in the step from `t`.
    #[error(
        "simulation failed at t = {t:.3} s: a knee moment is not finite (knee angle {theta_deg:.2} deg); the run ends there"
    )]
    Moment { t: f64, theta_deg: f64 },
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
        interpolate(&self.time, &self.theta, times)
            .into_iter()
            .map(f64::to_degrees)
            .collect()
    }
}

/// Linear interpolation of `(xs, ys)` at sorted `at`; `xs` is increasing.
pub fn interpolate(xs: &[f64], ys: &[f64], at: &[f64]) -> Vec<f64> {
    let mut j = 0;
    at.iter()
        .map(|&x| {
            while j + 2 < xs.len() && xs[j + 1] < x {
                j += 1;
            }
            if xs.len() < 2 || x <= xs[0] {
                return ys[0];
            }
            let (x0, x1) = (xs[j], xs[j + 1]);
            if x >= x1 {
                return ys[j + 1];
            }
            let w = (x - x0) / (x1 - x0);
            ys[j] + w * (ys[j + 1] - ys[j])
        })
        .collect()
}

/// A finite state within ±360°, else where the run diverged.
pub(crate) fn check(s: &KneeState) -> Result<(), Diverged> {
    if s.theta.is_finite() && s.omega.is_finite() && s.theta.abs() < std::f64::consts::TAU {
        Ok(())
    } else {
        Err(Diverged::State {
            t: s.t,
            theta_deg: s.theta.to_degrees(),
        })
    }
}

/// The plant's state now, with the pulsewidth in force.
fn start_state(plant: &dyn KneePlant, pulsewidth: &dyn Fn(f64) -> f64) -> KneeState {
    let mut s = plant.state();
    s.pulsewidth_us = pulsewidth(s.t);
    s
}

/// One step from `s`: the plant steps, the moments' internal state advances; a moment that is
/// not finite ends the run.
pub(crate) fn step_from(
    plant: &mut dyn KneePlant,
    moments: &mut MomentSet,
    s: &KneeState,
) -> Result<(), Diverged> {
    if !plant.step(moments, s) {
        return Err(Diverged::Moment {
            t: s.t,
            theta_deg: s.theta.to_degrees(),
        });
    }
    moments.advance(s, plant.dt());
    Ok(())
}

/// The fast path for identification: knee angle (rad) at every step boundary, and nothing else.
pub fn simulate_angles(
    plant: &mut dyn KneePlant,
    moments: &mut MomentSet,
    pulsewidth: &dyn Fn(f64) -> f64,
    steps: usize,
) -> Result<Vec<f64>, Diverged> {
    let mut theta = Vec::with_capacity(steps + 1);
    for _ in 0..steps {
        let s = start_state(plant, pulsewidth);
        check(&s)?;
        theta.push(s.theta);
        step_from(plant, moments, &s)?;
    }
    let last = plant.state();
    check(&last)?;
    theta.push(last.theta);
    Ok(theta)
}

/// The full record: angles, velocities, pulsewidth, each moment and the link poses.
pub fn simulate(
    plant: &mut dyn KneePlant,
    moments: &mut MomentSet,
    pulsewidth: &dyn Fn(f64) -> f64,
    steps: usize,
) -> Result<Trajectory, Diverged> {
    let mut traj = Trajectory {
        moment_names: moments.names(),
        moments: vec![Vec::with_capacity(steps + 1); moments.len()],
        ..Default::default()
    };
    let mut values = Vec::with_capacity(moments.len());
    let mut internal = Vec::new();
    moments.internal_state(&mut internal);
    traj.internal = internal
        .iter()
        .map(|(n, _)| (n.to_string(), Vec::with_capacity(steps + 1)))
        .collect();
    let record = |traj: &mut Trajectory,
                  s: &KneeState,
                  plant: &dyn KneePlant,
                  moments: &MomentSet,
                  values: &mut Vec<f64>,
                  internal: &mut Vec<(&'static str, f64)>| {
        traj.time.push(s.t);
        traj.theta.push(s.theta);
        traj.omega.push(s.omega);
        traj.pulsewidth.push(s.pulsewidth_us);
        traj.poses.push(plant.link_poses());
        moments.each(s, values);
        for (column, v) in traj.moments.iter_mut().zip(values.iter()) {
            column.push(*v);
        }
        moments.internal_state(internal);
        for ((_, column), (_, v)) in traj.internal.iter_mut().zip(internal.iter()) {
            column.push(*v);
        }
    };
    for _ in 0..steps {
        let s = start_state(plant, pulsewidth);
        check(&s)?;
        record(&mut traj, &s, plant, moments, &mut values, &mut internal);
        step_from(plant, moments, &s)?;
    }
    let last = start_state(plant, pulsewidth);
    check(&last)?;
    record(&mut traj, &last, plant, moments, &mut values, &mut internal);
    Ok(traj)
}

/// Zero-order hold: `ys` at the last `xs` not after `t` (the first value before the record).
pub fn interpolate_step(xs: &[f64], ys: &[f64], t: f64) -> f64 {
    let i = xs.partition_point(|&x| x <= t + 1e-12);
    ys[i.saturating_sub(1)]
}
