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

use crate::dynamics::{Kane, KneePlant, LegGeometry, RigidBody, Rk4Plant};
use crate::engine::{EngineLeg, LegModel, Stepping, UrdfError};
use crate::moments::{ConstantMoment, KneeMoment, MomentSet, SpringDamper};
use crate::sim::Backend;
use crate::stimulation::PulseTrain;
use crate::subject::{BodyParams, Subject, SubjectError};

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
}

impl MomentSpec {
    fn build(&self) -> Option<Box<dyn KneeMoment>> {
        match *self {
            MomentSpec::None => None,
            MomentSpec::SpringDamper {
                stiffness_nm_per_rad,
                damping_nms_per_rad,
                rest_angle_deg,
            } => Some(Box::new(SpringDamper {
                stiffness: stiffness_nm_per_rad,
                damping: damping_nms_per_rad,
                rest_angle: rest_angle_deg.to_radians(),
            })),
            MomentSpec::Constant { moment_nm } => Some(Box::new(ConstantMoment { moment_nm })),
        }
    }
}

/// The scene file as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub subject: PathBuf,
    pub urdf: PathBuf,
    pub initial_angle_deg: f64,
    #[serde(default)]
    pub initial_velocity_deg_s: f64,
    pub duration_s: f64,
    pub dt_s: f64,
    pub substeps: usize,
    #[serde(default)]
    pub moments: Vec<MomentSpec>,
}

/// A scene with its subject and parsed URDF, ready to build plants.
#[derive(Debug, Clone)]
pub struct Scene {
    pub path: PathBuf,
    pub file: SceneFile,
    pub subject: Subject,
    pub leg: LegModel,
    /// Pulsewidths over time; none for an unstimulated scene.
    pub stimulation: Option<PulseTrain>,
}

impl Scene {
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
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
        let scene = Self {
            path: path.to_path_buf(),
            file,
            subject,
            leg,
            stimulation: None,
        };
        scene.validate()?;
        Ok(scene)
    }

    fn validate(&self) -> Result<(), SceneError> {
        let f = &self.file;
        let invalid = |field: &str, message: String| SceneError::Invalid {
            path: self.path.clone(),
            field: field.into(),
            message,
        };
        if !(f.dt_s.is_finite() && f.dt_s > 0.0 && f.dt_s <= 0.01) {
            return Err(invalid(
                "dt_s",
                format!("must lie in (0, 0.01] s, got {}", f.dt_s),
            ));
        }
        if !(f.duration_s.is_finite() && f.duration_s > 0.0) {
            return Err(invalid(
                "duration_s",
                format!("must be positive, got {}", f.duration_s),
            ));
        }
        if f.substeps == 0 {
            return Err(invalid("substeps", "must be at least 1".into()));
        }
        if !(f.initial_angle_deg.is_finite() && f.initial_angle_deg.abs() <= 180.0) {
            return Err(invalid("initial_angle_deg", "must lie within ±180°".into()));
        }
        Ok(())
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
        MomentSet::new(
            self.file
                .moments
                .iter()
                .filter_map(MomentSpec::build)
                .collect(),
        )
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
        let theta0 = self.file.initial_angle_deg.to_radians();
        let omega0 = self.file.initial_velocity_deg_s.to_radians();
        let geometry = LegGeometry::of(&self.subject);
        Ok(match backend {
            Backend::Rapier => Box::new(EngineLeg::new(&self.leg, body, theta0, omega0, stepping)?),
            Backend::Rigid => Box::new(Rk4Plant::new(
                RigidBody::new(*body),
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

    /// A plant of the chosen backend with the scene's subject and stepping.
    pub fn plant(&self, backend: Backend) -> Result<Box<dyn KneePlant>, SceneError> {
        self.plant_with(backend, &self.subject.body(), self.stepping())
    }
}
