//! The knee model: the subject's body (subject files, de Leva's anthropometry), the knee
//! moments, and model files (JSON) — what an identification produces and a simulation loads
//! back: the subject's identified body parameters and the fuzzy knee moments.

pub mod anthropometry;
pub mod moments;
mod records;
mod session_record;
pub mod subject;

pub use records::*;
pub use session_record::*;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::model::moments::activation::Activation;
use crate::model::moments::fatigue::Fatigue;
use crate::model::moments::friction::Friction;
use crate::model::moments::fuzzy::{ActiveModel, PassiveModel};
use crate::model::moments::passive::Passive;
use crate::model::moments::table::MomentTable;
use crate::model::subject::{BodyParams, Segments, Subject};

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a fesknee model file: {message}")]
    Parse { path: PathBuf, message: String },
    /// A field that parses but makes no sense (a negative mass, a table of the wrong size…).
    #[error("{path}: field `{field}`: {message}")]
    Invalid {
        path: PathBuf,
        field: String,
        message: String,
    },
    #[error("{path}: cannot write: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(
        "the model of `{model}` was identified with {field} = {fitted} m, but subject `{subject}` has {given} m: use the subject file the model was fitted with (--subject)"
    )]
    OtherSubject {
        model: String,
        subject: String,
        field: &'static str,
        fitted: f64,
        given: f64,
    },
}

/// An identified knee model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    /// Name of the subject the model was identified for.
    #[serde(default)]
    pub subject: String,
    /// The subject's segment lengths the model was identified with: a model is only valid on
    /// a leg of these lengths ([`ModelFile::check_subject`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segments: Option<Segments>,
    /// Identified inertia parameters (SPEC §2.1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub body: Option<BodyParams>,
    /// Fuzzy passive viscoelasticity (SPEC §3.2), as stage 1 identified it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub passive: Option<PassiveModel>,
    /// Stage 2's correction of the passive moment (project extension, not in the papers): what
    /// the FES trials showed of it where the pendulum did not reach, a moment of its own
    /// (`passive_correction`) beside `passive`'s. Absent unless stage 2 refined the passive
    /// model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub passive_correction: Option<MomentTable>,
    /// The knee's dry friction (project extension, not in the papers; [`moments::friction`]),
    /// a moment of its own (`passive_friction`): fitted by stage 1 beside `passive` when asked
    /// and refined by stage 2 with the correction. Absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub passive_friction: Option<Friction>,
    /// Fuzzy active properties (SPEC §3.3).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub active: Option<ActiveModel>,
    /// The activation stage in front of the active model (SPEC §3.6); absent: the papers'
    /// static model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub activation: Option<Activation>,
    /// Muscle fatigue and recovery identified from a session (SPEC §4.5): the fitness that
    /// scales the active moment; absent: a muscle that never tires. A simulation starts
    /// fresh (fitness 1) unless told the fitness at its start.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fatigue: Option<Fatigue>,
    /// How stage 1 produced `body` and `passive`: settings, seed, MSE, history.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stage1: Option<Stage1Fit>,
    /// How stage 2 produced `active`, `activation` and (when refined) `passive_correction` and
    /// `passive_friction`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stage2: Option<Stage2Fit>,
    /// A session fit: its file and every trial's score under this model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub session: Option<SessionRecord>,
}

impl ModelFile {
    /// The passive model with its correction, if the file has a passive part.
    pub fn passive_model(&self) -> Option<Passive> {
        Some(Passive {
            fuzzy: self.passive.clone()?,
            correction: self.passive_correction.clone(),
            friction: self.passive_friction,
        })
    }

    /// Refuses a subject whose segment lengths differ from those the model was identified
    /// with (files without the record pass).
    pub fn check_subject(&self, subject: &Subject) -> Result<(), ModelError> {
        let Some(fitted) = &self.segments else {
            return Ok(());
        };
        let given = &subject.segments;
        let lengths = |s: &Segments| {
            [
                ("thigh_length_m", s.thigh_length_m),
                ("shank_length_m", s.shank_length_m),
                ("foot_length_m", s.foot_length_m),
            ]
        };
        match lengths(fitted)
            .into_iter()
            .zip(lengths(given))
            .find(|((_, a), (_, b))| (a - b).abs() > 1e-9)
        {
            Some(((field, fitted), (_, given))) => Err(ModelError::OtherSubject {
                model: self.subject.clone(),
                subject: subject.name.clone(),
                field,
                fitted,
                given,
            }),
            None => Ok(()),
        }
    }

    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses a model file's JSON and checks every field ([`ModelFile::validate`]); `path`
    /// labels errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ModelError> {
        let model: Self = serde_json::from_str(text)
            .or_else(|e| moved_correction(text).ok_or(e))
            .map_err(|e| ModelError::Parse {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        model
            .validate()
            .map_err(|(field, message)| ModelError::Invalid {
                path: path.to_path_buf(),
                field,
                message,
            })?;
        Ok(model)
    }

    /// Every part checked as a subject file is (SPEC §5): numbers finite, physical ones
    /// positive and within the physiological ranges of [`SEGMENTS`], [`BODY`] and
    /// [`ACTIVATION`], every table of its size; the error is the
    /// field (`body.m1`, `passive_correction`, …) and what it must be. One function per part.
    pub fn validate(&self) -> Result<(), (String, String)> {
        if let Some(s) = &self.segments {
            validate_segments(s)?;
        }
        if let Some(b) = &self.body {
            validate_body(b, self.segments.as_ref())?;
        }
        if let Some(p) = &self.passive {
            validate_passive(p)?;
        }
        if let Some(table) = &self.passive_correction {
            table
                .validate()
                .map_err(|e| ("passive_correction".into(), e))?;
        }
        if let Some(f) = &self.passive_friction {
            f.validate()
                .map_err(|(field, e)| (format!("passive_friction.{field}"), e))?;
        }
        if let Some(a) = &self.activation {
            validate_activation(a)?;
        }
        if let Some(a) = &self.active {
            validate_active(a, self.activation.as_ref())?;
        }
        if let Some(f) = &self.stage1 {
            validate_stage1(f)?;
        }
        if let Some(f) = &self.stage2 {
            validate_stage2(f)?;
        }
        if let Some(f) = &self.fatigue {
            validate_fatigue(f)?;
        }
        if let Some(s) = &self.session {
            for (i, t) in s.trials.iter().enumerate() {
                t.validate()
                    .map_err(|e| (format!("session.trials[{i}]"), e))?;
            }
            for (i, c) in s.correlations.iter().enumerate() {
                c.validate()
                    .map_err(|e| (format!("session.correlations[{i}]"), e))?;
            }
            for (i, r) in s.restarts.iter().enumerate() {
                r.validate()
                    .map_err(|e| (format!("session.restarts[{i}]"), e))?;
            }
            for (i, name) in s.fatigue_prior.iter().enumerate() {
                if !FATIGUE_ESTIMATES.contains(&name.as_str()) {
                    return Err((
                        format!("session.fatigue_prior[{i}]"),
                        format!("must be one of {FATIGUE_ESTIMATES:?}, got `{name}`"),
                    ));
                }
            }
        }
        Ok(())
    }

    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        let text = serde_json::to_string_pretty(self).expect("models serialise");
        std::fs::write(path, text).map_err(|source| ModelError::Write {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// A range a model file's field must lie in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub field: &'static str,
    pub min: f64,
    pub max: f64,
    pub unit: &'static str,
}

const fn range(field: &'static str, min: f64, max: f64, unit: &'static str) -> Range {
    Range {
        field,
        min,
        max,
        unit,
    }
}

impl Range {
    /// `value` finite and within the range, or the field and what it must be.
    fn check(&self, value: f64) -> Result<(), (String, String)> {
        if value.is_finite() && (self.min..=self.max).contains(&value) {
            Ok(())
        } else {
            Err((
                self.field.to_string(),
                format!(
                    "must be a number in [{}, {}] {}, got {value}",
                    self.min, self.max, self.unit
                ),
            ))
        }
    }
}

/// What a model file's segments, body and activation may hold. Wide physiological ranges
/// around the search ranges of SPEC §5 (a subject file sets its own ranges, so a model is held
/// to what a leg can be, not to one subject's ranges): segment lengths of children and adults;
/// shank and foot masses from a 20 kg child to a 200 kg adult (de Leva 1996: 4.3 % and 1.4 %
/// of the body mass, with margin); `I1` from a child's shank to twice SPEC §5's 0.58 kg m²
/// (its Lebiedowska range) and more; the activation stage of SPEC §3.6 within what a muscle
/// and the stimulator's 0–500 µs do (SPEC §5's defaults: τ in [0.05, 0.60] s, δ in
/// [0, 0.12] s).
pub const SEGMENTS: [Range; 3] = [
    range("segments.thigh_length_m", 0.2, 0.8, "m"),
    range("segments.shank_length_m", 0.2, 0.7, "m"),
    range("segments.foot_length_m", 0.1, 0.4, "m"),
];
/// See [`SEGMENTS`]: m1, m2, I1, r1, r2, q2 (SPEC §2.1).
pub const BODY: [Range; 6] = [
    range("body.m1", 0.5, 15.0, "kg"),
    range("body.m2", 0.1, 5.0, "kg"),
    range("body.i1", 0.001, 3.0, "kg m²"),
    range("body.r1", 0.01, 0.7, "m"),
    range("body.r2", 0.001, 0.3, "m"),
    range("body.q2", 0.2, 0.7, "m"),
];
/// See [`SEGMENTS`]: τ, δ, recruitment threshold and scale, τ_d.
pub const ACTIVATION: [Range; 5] = [
    range("activation.time_constant_s", 0.001, 5.0, "s"),
    range("activation.delay_s", 0.0, 1.0, "s"),
    range("activation.threshold_us", 0.0, 500.0, "µs"),
    range("activation.scale_us", 0.1, 10_000.0, "µs"),
    range("activation.deactivation_time_constant_s", 0.001, 5.0, "s"),
];

/// Each value within its range.
fn within(ranges: &[Range], values: &[f64]) -> Result<(), (String, String)> {
    ranges.iter().zip(values).try_for_each(|(r, &v)| r.check(v))
}

/// Within the ODE's domain and SPEC §4.5's physiological ranges.
fn validate_fatigue(f: &Fatigue) -> Result<(), (String, String)> {
    f.validate()
        .and_then(|()| f.check_ranges())
        .map_err(|(field, reason)| (format!("fatigue.{field}"), reason))
}

fn validate_segments(s: &Segments) -> Result<(), (String, String)> {
    within(
        &SEGMENTS,
        &[s.thigh_length_m, s.shank_length_m, s.foot_length_m],
    )
}

/// The body's parameters, the shank COM on the shank, and `q2` the segments' shank length.
fn validate_body(b: &BodyParams, segments: Option<&Segments>) -> Result<(), (String, String)> {
    within(&BODY, &[b.m1, b.m2, b.i1, b.r1, b.r2, b.q2])?;
    if b.r1 >= b.q2 {
        return Err((
            "body.r1".into(),
            format!(
                "the shank's centre of mass must lie on the shank, below q2 = {} m, got {} m",
                b.q2, b.r1
            ),
        ));
    }
    if let Some(s) = segments
        && (b.q2 - s.shank_length_m).abs() > 1e-9
    {
        return Err((
            "body.q2".into(),
            format!(
                "must be segments.shank_length_m = {} m, got {} m",
                s.shank_length_m, b.q2
            ),
        ));
    }
    Ok(())
}

/// A file written before stage 2's correction became a moment of its own (it was
/// `passive.correction`), read with the table moved to `passive_correction`; `None` if that
/// does not read either.
fn moved_correction(text: &str) -> Option<ModelFile> {
    let mut value: serde_json::Value = serde_json::from_str(text).ok()?;
    let table = value
        .get_mut("passive")?
        .as_object_mut()?
        .remove("correction")?;
    value
        .as_object_mut()?
        .insert("passive_correction".into(), table);
    serde_json::from_value(value).ok()
}

/// The fuzzy system (five terms a variable, 25 weights in [0, 1], positive scaling factors,
/// valid membership functions).
fn validate_passive(p: &PassiveModel) -> Result<(), (String, String)> {
    p.fis().map_err(|e| ("passive".into(), e.to_string()))?;
    Ok(())
}

fn validate_activation(a: &Activation) -> Result<(), (String, String)> {
    within(
        &ACTIVATION,
        &[
            a.time_constant_s,
            a.delay_s,
            a.threshold_us,
            a.scale_us,
            a.deactivation(),
        ],
    )
}

/// The fuzzy system as it runs: its rules' terms and weights, the scaling factors, and with
/// an activation stage the activation's universe.
fn validate_active(
    a: &ActiveModel,
    activation: Option<&Activation>,
) -> Result<(), (String, String)> {
    a.knee_moment(activation)
        .map(|_| ())
        .map_err(|e| ("active".into(), e.to_string()))
}

/// A non-negative, finite MSE (deg²) and an angle within ±180°.
fn validate_record(
    part: &str,
    mse: &[(&str, f64)],
    angle: (&str, f64),
) -> Result<(), (String, String)> {
    if let Some((field, v)) = mse.iter().find(|(_, v)| !(v.is_finite() && *v >= 0.0)) {
        return Err((
            format!("{part}.{field}"),
            format!("must be a finite number >= 0 deg², got {v}"),
        ));
    }
    if !(angle.1.is_finite() && angle.1.abs() <= 180.0) {
        return Err((
            format!("{part}.{}", angle.0),
            format!("must be within ±180°, got {}", angle.1),
        ));
    }
    Ok(())
}

fn validate_stage1(f: &Stage1Fit) -> Result<(), (String, String)> {
    f.settings
        .check()
        .map_err(|e| ("stage1.settings".into(), e.to_string()))?;
    validate_record("stage1", &[("mse", f.mse)], ("release_deg", f.release_deg))
}

fn validate_stage2(f: &Stage2Fit) -> Result<(), (String, String)> {
    f.settings
        .check()
        .map_err(|e| ("stage2.settings".into(), e.to_string()))?;
    let mut mse = vec![("mse", f.mse)];
    if let Some(p) = f.pendulum_mse {
        mse.push(("pendulum_mse", p));
    }
    validate_record("stage2", &mse, ("rest_deg", f.rest_deg))
}
