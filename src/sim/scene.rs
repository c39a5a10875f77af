//! Scene files (TOML): a subject, a URDF, initial state, stepping and the knee moments.
//! Relative paths inside a scene are relative to the scene file.
//!
//! ```toml
//! subject = "subjects/s1.toml"
//! urdf = "../urdf/leg.urdf"
//! initial_angle_deg = 70.0
//! duration_s = 10.0
//! dt_s = 0.001
//! substeps = 4
//! [[moments]]
//! type = "spring_damper"
//! stiffness_nm_per_rad = 2.0
//! damping_nms_per_rad = 0.3
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::dynamics::{KneePlant, LegGeometry};
use crate::engine::{LegModel, Stepping, UrdfError};
use crate::formats::stimulation::{PulseTrain, StimulationError};
use crate::formats::trial::MAX_DURATION_S;
use crate::fuzzy::FisError;
use crate::model::moments::activation::Activation;
use crate::model::moments::fatigue::{Fatigue, Fatigued};
use crate::model::moments::fuzzy::ActiveModel;
use crate::model::moments::passive::Passive;
use crate::model::moments::reference::{ActiveReference, PassiveReference};
use crate::model::moments::{ConstantMoment, KneeMoment, MomentSet, SpringDamper};
use crate::model::subject::{BodyParams, Subject, SubjectError};
use crate::model::{MIN_DT_S, ModelError, ModelFile};
use crate::sim::truth::{TruthError, passive_equilibrium};
use crate::sim::{Backend, build_plant};

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: field `{field}`: {message}")]
    Invalid {
        path: PathBuf,
        field: String,
        message: String,
    },
    #[error(transparent)]
    Subject(#[from] SubjectError),
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Stimulation(#[from] StimulationError),
    #[error("{path}: {source}")]
    Fuzzy { path: PathBuf, source: FisError },
}

/// One knee moment of a scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum MomentSpec {
    /// No moment (the free pendulum).
    None,
    /// `M = −k (θ − θ_rest) − c θ̇`.
    SpringDamper {
        stiffness_nm_per_rad: f64,
        damping_nms_per_rad: f64,
        #[serde(default)]
        rest_angle_deg: f64,
    },
    /// A constant moment.
    Constant { moment_nm: f64 },
    /// The subject's reference passive plant (SPEC §4.1; `[passive_reference]` of the subject).
    PassiveReference,
    /// The subject's reference active plant (SPEC §4.2; `[active_reference]` of the subject).
    ActiveReference,
    /// The fuzzy passive model of a model file (SPEC §3.2) and, if the file has one, stage 2's
    /// correction beside it: the moments `fuzzy_passive` and `passive_correction`.
    FuzzyPassive { model: PathBuf },
    /// The fuzzy active model of a model file (SPEC §3.3).
    FuzzyActive { model: PathBuf },
}

/// A moment with its parameters resolved from the subject and model files.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Resolved {
    SpringDamper(SpringDamper),
    Constant(ConstantMoment),
    PassiveReference(PassiveReference),
    ActiveReference(ActiveReference),
    FuzzyPassive(Passive),
    /// The active model, its activation stage and the muscle's fatigue (fresh at the start).
    FuzzyActive(ActiveModel, Option<Activation>, Option<Fatigue>),
}

impl Resolved {
    /// The moment, or for a fuzzy passive model its moments (the correction's too).
    pub(crate) fn build(&self) -> Vec<Box<dyn KneeMoment>> {
        let one: Box<dyn KneeMoment> = match self {
            Resolved::SpringDamper(m) => Box::new(*m),
            Resolved::Constant(m) => Box::new(*m),
            Resolved::PassiveReference(m) => Box::new(*m),
            Resolved::ActiveReference(m) => Box::new(m.plant()),
            Resolved::FuzzyPassive(m) => {
                return m
                    .moment()
                    .expect("checked when the scene loaded")
                    .into_moments();
            }
            Resolved::FuzzyActive(m, a, f) => {
                let active = m
                    .knee_moment(a.as_ref())
                    .expect("checked when the scene loaded");
                match f {
                    Some(f) => Box::new(Fatigued::new(Box::new(active), Some(*f), 1.0)),
                    None => Box::new(active),
                }
            }
        };
        vec![one]
    }
}

/// The pulsewidth programme of a stimulated scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum StimulationSpec {
    /// The default training input of SPEC §4.4, amplitudes × `scale`.
    Training {
        #[serde(default = "one")]
        scale: f64,
    },
    /// A `time_s,pulsewidth_us` CSV.
    Csv { path: PathBuf },
}

fn one() -> f64 {
    1.0
}

/// Where the knee starts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum InitialAngle {
    Degrees(f64),
    /// `"passive_equilibrium"`: at rest where gravity and the reference passive moment balance.
    Named(String),
}

/// The scene file as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub subject: PathBuf,
    pub urdf: PathBuf,
    pub initial_angle_deg: InitialAngle,
    #[serde(default)]
    pub initial_velocity_deg_s: f64,
    pub duration_s: f64,
    pub dt_s: f64,
    pub substeps: usize,
    #[serde(default)]
    pub moments: Vec<MomentSpec>,
    #[serde(default)]
    pub stimulation: Option<StimulationSpec>,
}

/// A scene with its subject and parsed URDF, ready to build plants.
#[derive(Debug, Clone)]
pub struct Scene {
    pub path: PathBuf,
    pub file: SceneFile,
    pub subject: Subject,
    /// The inertia the plants use: the identified body of the scene's model files, else the
    /// subject's nominal one.
    pub body: BodyParams,
    pub leg: LegModel,
    /// Pulsewidths over time; none for an unstimulated scene.
    pub stimulation: Option<PulseTrain>,
    /// Initial knee angle (rad).
    pub theta0: f64,
    resolved: Vec<Resolved>,
}

impl Scene {
    /// Reads a scene file (the shipped one from any folder: [`crate::formats::shipped`]), its
    /// subject and URDF relative to it.
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        let text = crate::formats::shipped::read(path).map_err(|source| SceneError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let file: SceneFile = toml::from_str(&text).map_err(|e| SceneError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let subject = Subject::load(&dir.join(&file.subject))?;
        let leg = LegModel::load(&dir.join(&file.urdf))?;
        let invalid = |field: &str, message: String| SceneError::Invalid {
            path: path.to_path_buf(),
            field: field.into(),
            message,
        };
        let (resolved, bodies): (Vec<Resolved>, Vec<Option<BodyParams>>) = file
            .moments
            .iter()
            .filter(|m| **m != MomentSpec::None)
            .map(|m| resolve(m, &subject, path))
            .collect::<Result<Vec<_>, _>>()?
            .into_iter()
            .unzip();
        // The identified body of the scene's model files (which must agree), else the
        // subject's nominal one.
        let mut identified = bodies.into_iter().flatten();
        let body = match identified.next() {
            Some(b) if identified.all(|o| o == b) => b,
            Some(_) => {
                return Err(invalid(
                    "moments",
                    "the model files were identified with different bodies".into(),
                ));
            }
            None => subject.body(),
        };
        let stimulation = file
            .stimulation
            .as_ref()
            .map(|spec| programme(spec, path, "stimulation"))
            .transpose()?;
        let theta0 = initial_angle(&file.initial_angle_deg, &subject)
            .map_err(|m| invalid("initial_angle_deg", m))?;
        if let Some(range) = leg.outside_range(theta0) {
            return Err(invalid(
                "initial_angle_deg",
                format!("{range}, got {:.1}°", theta0.to_degrees()),
            ));
        }
        let scene = Self {
            path: path.to_path_buf(),
            file,
            subject,
            body,
            leg,
            stimulation,
            theta0,
            resolved,
        };
        scene.validate()?;
        Ok(scene)
    }

    fn validate(&self) -> Result<(), SceneError> {
        let f = &self.file;
        check_stepping(&self.path, f.dt_s, f.duration_s, f.substeps)
    }

    pub fn stepping(&self) -> Stepping {
        Stepping {
            dt: self.file.dt_s,
            substeps: self.file.substeps,
        }
    }

    /// Number of steps covering the duration.
    pub fn steps(&self) -> usize {
        (self.file.duration_s / self.file.dt_s).round() as usize
    }

    pub fn moments(&self) -> MomentSet {
        MomentSet::new(self.resolved.iter().flat_map(Resolved::build).collect())
    }

    /// Pulsewidth at time `t` (0 when unstimulated).
    pub fn pulsewidth(&self, t: f64) -> f64 {
        self.stimulation.as_ref().map_or(0.0, |p| p.at(t))
    }

    /// A plant of the chosen backend with `body` and the given stepping.
    pub fn plant_with(
        &self,
        backend: Backend,
        body: &BodyParams,
        stepping: Stepping,
    ) -> Result<Box<dyn KneePlant>, SceneError> {
        let omega0 = self.file.initial_velocity_deg_s.to_radians();
        let geometry = LegGeometry::of(&self.subject);
        Ok(build_plant(
            backend,
            &self.leg,
            body,
            geometry,
            (self.theta0, omega0),
            stepping,
        )?)
    }

    /// A plant of the chosen backend with the scene's subject and stepping.
    pub fn plant(&self, backend: Backend) -> Result<Box<dyn KneePlant>, SceneError> {
        self.plant_with(backend, &self.body, self.stepping())
    }
}

/// `dt_s` in [0.1 ms, 10 ms], `duration_s` in (0, 1 h], `substeps` 1–100; errors name the
/// scene and the field.
pub(crate) fn check_stepping(
    path: &Path,
    dt_s: f64,
    duration_s: f64,
    substeps: usize,
) -> Result<(), SceneError> {
    let invalid = |field: &str, message: String| SceneError::Invalid {
        path: path.to_path_buf(),
        field: field.into(),
        message,
    };
    if !(MIN_DT_S..=0.01).contains(&dt_s) {
        return Err(invalid(
            "dt_s",
            format!("must lie in [{MIN_DT_S}, 0.01] s, got {dt_s}"),
        ));
    }
    if !(duration_s > 0.0 && duration_s <= MAX_DURATION_S) {
        return Err(invalid(
            "duration_s",
            format!("must lie in (0, {MAX_DURATION_S}] s, got {duration_s}"),
        ));
    }
    if !(1..=100).contains(&substeps) {
        return Err(invalid(
            "substeps",
            format!("must be 1 to 100, got {substeps}"),
        ));
    }
    Ok(())
}

/// The pulsewidth programme of `spec`; paths are relative to the scene file `scene`, errors
/// name `field`.
pub(crate) fn programme(
    spec: &StimulationSpec,
    scene: &Path,
    field: &str,
) -> Result<PulseTrain, SceneError> {
    let dir = scene.parent().unwrap_or(Path::new("."));
    Ok(match spec {
        StimulationSpec::Training { scale } => {
            PulseTrain::checked_training(*scale).map_err(|message| SceneError::Invalid {
                path: scene.to_path_buf(),
                field: format!("{field}.scale"),
                message,
            })?
        }
        StimulationSpec::Csv { path } => PulseTrain::load_csv(&dir.join(path))?,
    })
}

/// An initial angle (rad): degrees within ±180, or the subject's passive equilibrium with the
/// thigh horizontal.
pub(crate) fn initial_angle(angle: &InitialAngle, subject: &Subject) -> Result<f64, String> {
    match angle {
        InitialAngle::Degrees(d) if d.is_finite() && d.abs() <= 180.0 => Ok(d.to_radians()),
        InitialAngle::Named(n) if n == "passive_equilibrium" => {
            passive_equilibrium(subject).map_err(|e: TruthError| e.to_string())
        }
        other => Err(format!(
            "must be degrees within ±180 or \"passive_equilibrium\", got {other:?}"
        )),
    }
}

/// Resolves a moment against the subject and the scene's folder (`scene` labels errors), with
/// the identified body of its model file, if any (checked against the subject's segments).
pub(crate) fn resolve(
    m: &MomentSpec,
    subject: &Subject,
    scene: &Path,
) -> Result<(Resolved, Option<BodyParams>), SceneError> {
    let dir = scene.parent().unwrap_or(Path::new("."));
    let invalid = |message: String| SceneError::Invalid {
        path: scene.to_path_buf(),
        field: "moments".into(),
        message,
    };
    let missing = |table: &str| invalid(format!("the subject has no [{table}] table"));
    let fuzzy = |p: &Path| {
        let path = dir.join(p);
        move |source| SceneError::Fuzzy { path, source }
    };
    let model = |p: &Path| -> Result<ModelFile, SceneError> {
        let file = match ModelFile::load(&dir.join(p)) {
            Err(ModelError::Io { path, source })
                if source.kind() == std::io::ErrorKind::NotFound =>
            {
                return Err(invalid(format!(
                    "{} does not exist: identify a model first (the pipeline writes out/model.json)",
                    path.display()
                )));
            }
            other => other?,
        };
        file.check_subject(subject)?;
        Ok(file)
    };
    let resolved = match m {
        MomentSpec::None => unreachable!("filtered out"),
        MomentSpec::SpringDamper {
            stiffness_nm_per_rad,
            damping_nms_per_rad,
            rest_angle_deg,
        } => Resolved::SpringDamper(SpringDamper {
            stiffness: *stiffness_nm_per_rad,
            damping: *damping_nms_per_rad,
            rest_angle: rest_angle_deg.to_radians(),
        }),
        MomentSpec::Constant { moment_nm } => Resolved::Constant(ConstantMoment {
            moment_nm: *moment_nm,
        }),
        MomentSpec::PassiveReference => Resolved::PassiveReference(
            subject
                .passive_reference
                .ok_or_else(|| missing("passive_reference"))?,
        ),
        MomentSpec::ActiveReference => Resolved::ActiveReference(
            subject
                .active_reference
                .ok_or_else(|| missing("active_reference"))?,
        ),
        MomentSpec::FuzzyPassive { model: p } => {
            let file = model(p)?;
            let passive = file
                .passive_model()
                .ok_or_else(|| invalid(format!("{} has no passive model", p.display())))?;
            passive.moment().map_err(fuzzy(p))?;
            return Ok((Resolved::FuzzyPassive(passive), file.body));
        }
        MomentSpec::FuzzyActive { model: p } => {
            let file = model(p)?;
            let active = file
                .active
                .ok_or_else(|| invalid(format!("{} has no active model", p.display())))?;
            active
                .knee_moment(file.activation.as_ref())
                .map_err(fuzzy(p))?;
            return Ok((
                Resolved::FuzzyActive(active, file.activation, file.fatigue),
                file.body,
            ));
        }
    };
    Ok((resolved, None))
}
