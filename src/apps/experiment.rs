//! The papers' two experiments on the synthetic subject (SPEC §4.4): the pendulum test and the
//! FES swinging-leg test, run on the reference plant (SPEC §4.1–4.2) in the rapier leg, and
//! measured like a goniometer into trial files (SPEC §6).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::dynamics::KneePlant;
use crate::engine::{EngineLeg, LegModel, UrdfError};
use crate::formats::session::{Kind, Role, SessionFile, TrialEntry};
use crate::formats::stimulation::PulseTrain;
use crate::formats::trial::MAX_DURATION_S;
use crate::formats::trial::Trial;
use crate::model::subject::Subject;
use crate::sim::truth::{
    STEPPING, TruthError, passive_equilibrium, reference_moments, tiring_moments,
};
use crate::sim::{Diverged, Trajectory, simulate};

#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    #[error(transparent)]
    Truth(#[from] TruthError),
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    #[error(transparent)]
    Diverged(#[from] Diverged),
    #[error("{0}")]
    Invalid(String),
}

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

fn run(
    subject: &Subject,
    leg: &LegModel,
    theta0: f64,
    duration_s: f64,
    programme: Option<&PulseTrain>,
) -> Result<Trajectory, ExperimentError> {
    Ok(run_tiring(subject, leg, theta0, duration_s, programme, 1.0)?.0)
}

/// [`run`] with the muscle's fitness starting at `fitness` (fatigue on: SPEC §4.5); also
/// returns the fitness at the end.
fn run_tiring(
    subject: &Subject,
    leg: &LegModel,
    theta0: f64,
    duration_s: f64,
    programme: Option<&PulseTrain>,
    fitness: f64,
) -> Result<(Trajectory, f64), ExperimentError> {
    let mut plant = EngineLeg::new(leg, &subject.body(), theta0, 0.0, STEPPING)?;
    let mut moments = match programme {
        Some(_) => tiring_moments(subject, fitness)?,
        None => reference_moments(subject, false)?,
    };
    let pw = |t: f64| programme.map_or(0.0, |p| p.at(t));
    let steps = (duration_s / plant.dt()).round() as usize;
    let traj = simulate(&mut plant, &mut moments, &pw, steps)?;
    Ok((traj, moments.fitness().unwrap_or(fitness)))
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
                "release_deg must lie within ±120°, got {}",
                self.release_deg
            )));
        }
        if let Some(range) = leg.outside_range(self.release_deg.to_radians()) {
            return Err(ExperimentError::Invalid(format!(
                "release_deg {range}, got {}",
                self.release_deg
            )));
        }
        if !(self.duration_s > 0.0 && self.duration_s <= MAX_DURATION_S) {
            return Err(ExperimentError::Invalid(format!(
                "duration_s must be in (0, {MAX_DURATION_S}] s, got {}",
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
        Ok(Self {
            programme: PulseTrain::checked_training(scale).map_err(ExperimentError::Invalid)?,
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
                "rate_hz must be in (0, 1000] Hz, got {}",
                self.rate_hz
            )));
        }
        if !(0.0..=10.0).contains(&self.noise_deg) {
            return Err(ExperimentError::Invalid(format!(
                "noise_deg must be in [0, 10]°, got {}",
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
                .map(|&t| crate::formats::trial::interpolate_step(&traj.time, &traj.pulsewidth, t))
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

/// One test of a synthetic session.
#[derive(Debug, Clone, PartialEq)]
pub enum SessionTest {
    Pendulum(Pendulum),
    /// An FES test from rest; with [`Role::History`], stimulation that is not recorded.
    Fes(Fes),
}

/// One entry of a synthetic session: a test, when it starts and what it is for.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedTrial {
    pub name: String,
    pub test: SessionTest,
    /// Seconds from the session's start.
    pub start_s: f64,
    pub role: Role,
}

/// A synthetic session (SPEC §4.5): a truth subject's tests minutes apart, its muscle's
/// fitness carried through them (tiring while stimulated, recovering at rest between tests).
#[derive(Debug, Clone, PartialEq)]
pub struct SessionPlan {
    pub trials: Vec<PlannedTrial>,
}

/// The rest after the default session's recruitment curve (s): the leg swings freely there,
/// a pendulum test inside the trial for a session without one.
const FREE_SWING_S: f64 = 12.0;

impl SessionPlan {
    /// The default session: a pendulum test (70°), a recruitment curve (SPEC §4.5) ending in
    /// 12 s of free swing, three minutes of continuous 200–400 µs at 10 min (as a closed loop
    /// delivers), 60 s of unrecorded bursts at 14 min and the default FES programme ×1.1 twice
    /// (58 s) at 18 min to fit on; then a minute of another continuous pattern (100–400 µs,
    /// slower) at 24 min and a pendulum test from 55° at 27 min to validate on. What the fit
    /// needs from it: trials after two rests of different lengths (one rest pins only one
    /// combination of fatigue and recovery), and one trial long enough for the muscle's
    /// decline to flatten (a minute sees only its start, which `f_min` and `T_fat` trade).
    pub fn default_session() -> Self {
        let fes = |programme: PulseTrain| SessionTest::Fes(Fes { programme });
        let trial = |name: &str, test, start_s, role| PlannedTrial {
            name: name.into(),
            test,
            start_s,
            role,
        };
        // After 1 s of rest, `mean ± amplitude` µs at `hz` for `seconds`.
        let continuous = |mean: f64, amplitude: f64, hz: f64, seconds: f64| {
            fes(PulseTrain::from_fn(seconds, |t| {
                if t < 1.0 {
                    0.0
                } else {
                    mean + amplitude * (std::f64::consts::TAU * hz * (t - 1.0)).sin()
                }
            }))
        };
        let bursts = PulseTrain::default_training(1.2);
        Self {
            trials: vec![
                trial(
                    "pendulum",
                    SessionTest::Pendulum(Pendulum::default()),
                    0.0,
                    Role::Fit,
                ),
                trial(
                    "recruitment",
                    fes(PulseTrain::recruitment_curve()
                        .then(&PulseTrain::from_fn(FREE_SWING_S, |_| 0.0))),
                    60.0,
                    Role::Fit,
                ),
                trial(
                    "continuous-10min",
                    continuous(300.0, 100.0, 0.2, 180.0),
                    600.0,
                    Role::Fit,
                ),
                trial(
                    "bursts-14min",
                    fes(bursts.clone().then(&bursts)),
                    840.0,
                    Role::History,
                ),
                trial(
                    "fes-18min",
                    fes(PulseTrain::default_training(1.1).then(&PulseTrain::default_training(1.1))),
                    1080.0,
                    Role::Fit,
                ),
                trial(
                    "continuous-24min",
                    continuous(250.0, 150.0, 0.1, 60.0),
                    1440.0,
                    Role::Validate,
                ),
                trial(
                    "pendulum-27min",
                    SessionTest::Pendulum(Pendulum {
                        release_deg: 55.0,
                        duration_s: 12.0,
                    }),
                    1620.0,
                    Role::Validate,
                ),
            ],
        }
    }

    /// Runs the session on `truth` and writes each recorded trial (and programme) and the
    /// session file `session.toml` to `dir`; returns the session file's path and the truth's
    /// fitness at each entry's start. Fatigue must be on in `truth` for the muscle to tire.
    pub fn write(
        &self,
        truth: &Subject,
        leg: &LegModel,
        goniometer: &Goniometer,
        dir: &std::path::Path,
    ) -> Result<(std::path::PathBuf, Vec<f64>), ExperimentError> {
        goniometer.check()?;
        let fatigue = truth.active_reference.and_then(|a| a.fatigue);
        let io = |e: std::io::Error| ExperimentError::Invalid(format!("{}: {e}", dir.display()));
        std::fs::create_dir_all(dir).map_err(io)?;
        let mut fitness = 1.0;
        let mut end = 0.0f64;
        let mut starts = Vec::new();
        let mut entries = Vec::new();
        for (i, planned) in self.trials.iter().enumerate() {
            if planned.start_s < end {
                return Err(ExperimentError::Invalid(format!(
                    "trial `{}` starts at {} s, before the one before it ends ({end} s)",
                    planned.name, planned.start_s
                )));
            }
            if let Some(f) = fatigue {
                fitness = f.recover(fitness, planned.start_s - end);
            }
            starts.push(fitness);
            let g = Goniometer {
                seed: goniometer.seed + 1000 * i as u64,
                ..*goniometer
            };
            let (traj, mut trial, programme) = match &planned.test {
                SessionTest::Pendulum(p) => {
                    let (traj, trial) = p.trial(truth, leg, &g)?;
                    (traj, trial, None)
                }
                SessionTest::Fes(fes) => {
                    let rest = passive_equilibrium(truth)?;
                    let (traj, f) = run_tiring(
                        truth,
                        leg,
                        rest,
                        fes.programme.duration(),
                        Some(&fes.programme),
                        fitness,
                    )?;
                    fitness = f;
                    let trial = measured(&g, &traj, "fes", truth);
                    (traj, trial, Some(&fes.programme))
                }
            };
            end = planned.start_s + traj.time.last().copied().unwrap_or(0.0);
            let kind = match planned.test {
                SessionTest::Pendulum(_) => Kind::Pendulum,
                SessionTest::Fes(_) => Kind::Fes,
            };
            let csv = format!("{}.csv", planned.name);
            let file = (planned.role != Role::History).then(|| {
                trial.set_meta("session_start_s", planned.start_s);
                trial.save(&dir.join(&csv))
            });
            if let Some(r) = file {
                r.map_err(|e| ExperimentError::Invalid(e.to_string()))?;
            }
            let programme_file = match programme {
                Some(p) => {
                    let path = programme_path(&dir.join(&csv));
                    p.save(&path)
                        .map_err(|e| ExperimentError::Invalid(e.to_string()))?;
                    path.file_name().map(std::path::PathBuf::from)
                }
                None => None,
            };
            entries.push(TrialEntry {
                name: Some(planned.name.clone()),
                kind,
                role: planned.role,
                file: (planned.role != Role::History).then(|| csv.into()),
                programme: programme_file,
                programme_import: None,
                start_s: Some(planned.start_s),
                start_clock: None,
                import: Default::default(),
            });
        }
        let path = dir.join("session.toml");
        SessionFile {
            subject: Some(truth.name.clone()),
            trial: entries,
        }
        .save(&path)
        .map_err(|e| ExperimentError::Invalid(e.to_string()))?;
        Ok((path, starts))
    }
}
