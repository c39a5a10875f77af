//! The papers' two experiments on the synthetic subject (SPEC §4.4): the pendulum test and the
//! FES swinging-leg test, run on the reference plant (SPEC §4.1–4.2) in the rapier leg, and
//! measured like a goniometer into trial files (SPEC §6).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::dynamics::{KneePlant, RigidBody};
use crate::engine::{EngineLeg, LegModel, Stepping, UrdfError};
use crate::moments::MomentSet;
use crate::moments::reference::PassiveReference;
use crate::sim::{Diverged, MAX_DURATION_S, Trajectory, simulate};
use crate::stimulation::{MAX_PULSEWIDTH_US, PulseTrain};
use crate::subject::Subject;
use crate::trial::Trial;

#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    #[error(
        "subject `{subject}` has no [{table}] table: experiments need the reference plant (SPEC §4)"
    )]
    NoReference {
        subject: String,
        table: &'static str,
    },
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    #[error(transparent)]
    Diverged(#[from] Diverged),
    #[error("{0}")]
    Invalid(String),
}

/// The physics the experiments run with: rapier at 1 ms, 4 substeps (SPEC §2.3).
pub const STEPPING: Stepping = Stepping {
    dt: 0.001,
    substeps: 4,
};

/// Pendulum test (000 §2.4.1): the leg held still at `release_deg`, released with θ̇ = 0, free
/// swing for `duration_s`. The hold is the initial condition; the record starts at release.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pendulum {
    pub release_deg: f64,
    pub duration_s: f64,
}

impl Default for Pendulum {
    fn default() -> Self {
        Self {
            release_deg: 70.0,
            duration_s: 12.0,
        }
    }
}

/// FES swinging-leg test (002 §II.B): the leg hangs at rest at its passive equilibrium and the
/// quadriceps is stimulated with `programme` (40 mA, 25 Hz doublets).
#[derive(Debug, Clone, PartialEq)]
pub struct Fes {
    pub programme: PulseTrain,
}

/// Where the delivered programme of the FES trial at `trial` is written: `<stem>-programme.csv`
/// in the same folder.
pub fn programme_path(trial: &std::path::Path) -> std::path::PathBuf {
    let stem = trial
        .file_stem()
        .map_or("trial".into(), |s| s.to_string_lossy());
    trial.with_file_name(format!("{stem}-programme.csv"))
}

/// The goniometer (SPEC §4.4): sampling rate, Gaussian noise σ (seeded), 0.01° resolution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Goniometer {
    pub rate_hz: f64,
    pub noise_deg: f64,
    pub seed: u64,
}

impl Default for Goniometer {
    fn default() -> Self {
        Self {
            rate_hz: 20.0,
            noise_deg: 1.0,
            seed: 1,
        }
    }
}

fn passive(subject: &Subject) -> Result<PassiveReference, ExperimentError> {
    subject
        .passive_reference
        .ok_or_else(|| ExperimentError::NoReference {
            subject: subject.name.clone(),
            table: "passive_reference",
        })
}

/// Angle (rad) where gravity and the reference passive moment balance at rest (SPEC §2.1,
/// §4.1): the leg's rest angle nearest hanging.
pub fn passive_equilibrium(subject: &Subject) -> Result<f64, ExperimentError> {
    let p = passive(subject)?;
    RigidBody::new(subject.body())
        .rest_angle(|theta| p.total(theta, 0.0), 0.0)
        .ok_or_else(|| {
            ExperimentError::Invalid("no passive equilibrium between −60° and 80°".into())
        })
}

/// The reference plant's moments for `subject` (passive, plus active when stimulated).
pub fn reference_moments(
    subject: &Subject,
    stimulated: bool,
) -> Result<MomentSet, ExperimentError> {
    let mut m = MomentSet::new(vec![Box::new(passive(subject)?)]);
    if stimulated {
        let a = subject
            .active_reference
            .ok_or_else(|| ExperimentError::NoReference {
                subject: subject.name.clone(),
                table: "active_reference",
            })?;
        m.push(Box::new(a.plant()));
    }
    Ok(m)
}

fn run(
    subject: &Subject,
    leg: &LegModel,
    theta0: f64,
    duration_s: f64,
    programme: Option<&PulseTrain>,
) -> Result<Trajectory, ExperimentError> {
    let mut plant = EngineLeg::new(leg, &subject.body(), theta0, 0.0, STEPPING)?;
    let mut moments = reference_moments(subject, programme.is_some())?;
    let pw = |t: f64| programme.map_or(0.0, |p| p.at(t));
    let steps = (duration_s / plant.dt()).round() as usize;
    Ok(simulate(&mut plant, &mut moments, &pw, steps)?)
}

impl Pendulum {
    /// The true trajectory of the pendulum test on the rapier leg.
    pub fn simulate(
        &self,
        subject: &Subject,
        leg: &LegModel,
    ) -> Result<Trajectory, ExperimentError> {
        if !(-120.0..=120.0).contains(&self.release_deg) {
            return Err(ExperimentError::Invalid(format!(
                "--release-deg must lie within ±120°, got {}",
                self.release_deg
            )));
        }
        if !(self.duration_s > 0.0 && self.duration_s <= MAX_DURATION_S) {
            return Err(ExperimentError::Invalid(format!(
                "--duration must be in (0, {MAX_DURATION_S}] s, got {}",
                self.duration_s
            )));
        }
        run(
            subject,
            leg,
            self.release_deg.to_radians(),
            self.duration_s,
            None,
        )
    }
}

impl Fes {
    /// The default training input (SPEC §4.4) with its amplitudes scaled by `scale` (1.1 for the
    /// validation trial); the 300 µs peak must stay within the stimulator's 500 µs.
    pub fn default_training(scale: f64) -> Result<Self, ExperimentError> {
        let max = MAX_PULSEWIDTH_US / 300.0;
        if !(scale > 0.0 && scale <= max) {
            return Err(ExperimentError::Invalid(format!(
                "scale must be in (0, {max:.3}] (the 300 µs peak within 500 µs), got {scale}"
            )));
        }
        Ok(Self {
            programme: PulseTrain::default_training(scale),
        })
    }

    /// The true trajectory of the FES test on the rapier leg, from the passive equilibrium.
    pub fn simulate(
        &self,
        subject: &Subject,
        leg: &LegModel,
    ) -> Result<Trajectory, ExperimentError> {
        let rest = passive_equilibrium(subject)?;
        run(
            subject,
            leg,
            rest,
            self.programme.duration(),
            Some(&self.programme),
        )
    }
}

/// A measured trial of `traj` with the protocol's metadata in front (`protocol=…`, subject).
fn measured(
    goniometer: &Goniometer,
    traj: &Trajectory,
    protocol: &str,
    subject: &Subject,
) -> Trial {
    let mut trial = goniometer.measure(traj, protocol == "fes");
    trial.comments.insert(0, format!("protocol={protocol}"));
    trial.set_meta("subject", &subject.name);
    trial
}

impl Pendulum {
    /// The test as a goniometer records it: the true trajectory and the measured trial
    /// (metadata: protocol, subject, release angle).
    pub fn trial(
        &self,
        subject: &Subject,
        leg: &LegModel,
        goniometer: &Goniometer,
    ) -> Result<(Trajectory, Trial), ExperimentError> {
        goniometer.check()?;
        let traj = self.simulate(subject, leg)?;
        let mut trial = measured(goniometer, &traj, "pendulum", subject);
        trial.set_meta("release_deg", self.release_deg);
        Ok((traj, trial))
    }
}

impl Fes {
    /// The test as a goniometer records it: the true trajectory and the measured trial with
    /// the pulsewidth column (metadata: protocol, subject).
    pub fn trial(
        &self,
        subject: &Subject,
        leg: &LegModel,
        goniometer: &Goniometer,
    ) -> Result<(Trajectory, Trial), ExperimentError> {
        goniometer.check()?;
        let traj = self.simulate(subject, leg)?;
        let trial = measured(goniometer, &traj, "fes", subject);
        Ok((traj, trial))
    }
}

impl Goniometer {
    /// The rate must lie in (0, 1000] Hz (the plant is stepped at 1 ms) and σ in [0, 10]°.
    pub fn check(&self) -> Result<(), ExperimentError> {
        if !(self.rate_hz > 0.0 && self.rate_hz <= 1000.0) {
            return Err(ExperimentError::Invalid(format!(
                "--rate must be in (0, 1000] Hz, got {}",
                self.rate_hz
            )));
        }
        if !(0.0..=10.0).contains(&self.noise_deg) {
            return Err(ExperimentError::Invalid(format!(
                "--noise-deg must be in [0, 10]°, got {}",
                self.noise_deg
            )));
        }
        Ok(())
    }

    /// Samples `traj` at the goniometer rate from t = 0, adds seeded Gaussian noise and rounds
    /// to 0.01°. Stimulated trajectories keep their pulsewidth column.
    pub fn measure(&self, traj: &Trajectory, stimulated: bool) -> Trial {
        let duration = traj.time.last().copied().unwrap_or(0.0);
        let n = (duration * self.rate_hz + 1e-9).floor() as usize + 1;
        let times: Vec<f64> = (0..n).map(|i| i as f64 / self.rate_hz).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let noise = Normal::new(0.0, self.noise_deg.max(0.0)).expect("finite σ");
        let angles = traj
            .angles_deg_at(&times)
            .into_iter()
            .map(|a| {
                let e: f64 = if self.noise_deg > 0.0 {
                    noise.sample(&mut rng)
                } else {
                    0.0
                };
                ((a + e) * 100.0).round() / 100.0
            })
            .collect();
        let pulsewidth = stimulated.then(|| {
            times
                .iter()
                .map(|&t| crate::sim::interpolate_step(&traj.time, &traj.pulsewidth, t))
                .collect()
        });
        let mut trial = Trial {
            time_s: times,
            knee_angle_deg: angles,
            pulsewidth_us: pulsewidth,
            ..Default::default()
        };
        trial.set_meta("goniometer_rate_hz", self.rate_hz);
        trial.set_meta("noise_deg", self.noise_deg);
        trial.set_meta("seed", self.seed);
        trial
    }
}
