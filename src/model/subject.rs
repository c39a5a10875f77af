//! Subject files (SPEC §5): anthropometry, the inertia parameters with their GA search ranges and,
//! for the synthetic truth subject, the reference-plant parameters (SPEC §4.1–4.2).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::model::moments::reference::{ActiveReference, PassiveReference};

/// A problem with a subject file; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum SubjectError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// TOML syntax, a missing or unknown field, or a wrong type (the message names line and field).
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    /// A value that parses but makes no sense (non-positive mass, value outside its range...).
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
}

/// A nominal value and the GA search range `[min, max]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Param {
    pub value: f64,
    pub range: [f64; 2],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segments {
    pub thigh_length_m: f64,
    /// `q2`: knee to ankle.
    pub shank_length_m: f64,
    pub foot_length_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Inertia {
    /// `m1`
    pub shank_mass_kg: Param,
    /// `m2`
    pub foot_mass_kg: Param,
    /// `I1`, about the shank COM, about the knee axis.
    pub shank_inertia_kgm2: Param,
    /// `r1`, knee to shank COM along the shank.
    pub shank_com_m: Param,
    /// `r2`, ankle to foot COM along the foot.
    pub foot_com_m: Param,
}

/// One subject file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Subject {
    pub name: String,
    pub height_m: f64,
    pub mass_kg: f64,
    pub segments: Segments,
    pub inertia: Inertia,
    /// Reference passive plant (SPEC §4.1); only the synthetic truth subject carries it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub passive_reference: Option<PassiveReference>,
    /// Reference active plant (SPEC §4.2); only the synthetic truth subject carries it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub active_reference: Option<ActiveReference>,
    /// Nominal values and search ranges of the activation stage (SPEC §3.6, §5); the
    /// defaults of [`ActivationRanges::default`] when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub activation: Option<ActivationRanges>,
}

/// The optional `[activation]` table (SPEC §5): the activation stage's `τ`, `δ` and, for the
/// recruitment in front of the lag, threshold and scale; `τ_d`, the lag while the activation
/// falls (project extension).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActivationRanges {
    #[serde(default = "default_time_constant")]
    pub time_constant_s: Param,
    #[serde(default = "default_delay")]
    pub delay_s: Param,
    #[serde(default = "default_threshold")]
    pub threshold_us: Param,
    #[serde(default = "default_scale")]
    pub scale_us: Param,
    #[serde(default = "default_deactivation")]
    pub deactivation_time_constant_s: Param,
}

/// SPEC §5: `τ` 0.30 s in [0.05, 0.60] (Ding 2007, SPEC §4.2).
fn default_time_constant() -> Param {
    Param {
        value: 0.30,
        range: [0.05, 0.60],
    }
}

/// `τ_d` 0.30 s (as `τ`) in [0.05, 2.0]: from `τ`'s fastest to relaxations far slower than any
/// activation (fitted on the real recruitment curves of README's sessions: 0.54 s against `τ`
/// 0.22 s, and 0.19 s against 0.08 s).
fn default_deactivation() -> Param {
    Param {
        value: 0.30,
        range: [0.05, 2.0],
    }
}

/// SPEC §5: `δ` 0.05 s in [0, 0.12].
fn default_delay() -> Param {
    Param {
        value: 0.05,
        range: [0.0, 0.12],
    }
}

/// Recruitment threshold (lit.: quadriceps thresholds of 100–200 µs at 40 mA; Ding 2007).
fn default_threshold() -> Param {
    Param {
        value: 130.0,
        range: [20.0, 300.0],
    }
}

/// Recruitment scale: from nearly linear to saturating within the 500 µs range.
fn default_scale() -> Param {
    Param {
        value: 200.0,
        range: [50.0, 1000.0],
    }
}

impl Default for ActivationRanges {
    fn default() -> Self {
        Self {
            time_constant_s: default_time_constant(),
            delay_s: default_delay(),
            threshold_us: default_threshold(),
            scale_us: default_scale(),
            deactivation_time_constant_s: default_deactivation(),
        }
    }
}

/// The five inertia parameters of SPEC §2.1 plus the shank length: everything the segment
/// dynamics need. This is what the GA varies.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BodyParams {
    pub m1: f64,
    pub m2: f64,
    pub i1: f64,
    pub r1: f64,
    pub r2: f64,
    pub q2: f64,
}

impl BodyParams {
    /// `I_k = I1 + m1 r1² + m2 (q2² + r2²)` (SPEC §2.1; the foot's own inertia `If` is 0).
    pub fn knee_inertia(&self) -> f64 {
        self.i1 + self.m1 * self.r1 * self.r1 + self.m2 * (self.q2 * self.q2 + self.r2 * self.r2)
    }

    /// Gravity lever along the shank, `m1 r1 + m2 q2` (SPEC §2.1).
    pub fn shank_lever(&self) -> f64 {
        self.m1 * self.r1 + self.m2 * self.q2
    }
}

impl Subject {
    /// Reads and validates a subject file (a shipped one from any folder:
    /// [`crate::formats::shipped`]).
    pub fn load(path: &Path) -> Result<Self, SubjectError> {
        let text = crate::formats::shipped::read(path).map_err(|source| SubjectError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml(&text, path)
    }

    /// Parses and validates subject TOML; `path` only labels errors.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, SubjectError> {
        let subject: Subject = toml::from_str(text).map_err(|e| SubjectError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        subject.validate(path)?;
        Ok(subject)
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a subject always serialises")
    }

    pub fn save(&self, path: &Path) -> Result<(), SubjectError> {
        std::fs::write(path, self.to_toml()).map_err(|source| SubjectError::Write {
            path: path.to_path_buf(),
            source,
        })
    }

    /// The nominal body parameters (`value` of each inertia entry).
    pub fn body(&self) -> BodyParams {
        let i = &self.inertia;
        BodyParams {
            m1: i.shank_mass_kg.value,
            m2: i.foot_mass_kg.value,
            i1: i.shank_inertia_kgm2.value,
            r1: i.shank_com_m.value,
            r2: i.foot_com_m.value,
            q2: self.segments.shank_length_m,
        }
    }

    /// The activation stage's ranges: the file's `[activation]` table or the defaults.
    pub fn activation_ranges(&self) -> ActivationRanges {
        self.activation.unwrap_or_default()
    }

    /// The inertia parameters in GA order (m1, m2, I1, r1, r2) with their field names.
    pub fn inertia_params(&self) -> [(&'static str, Param); 5] {
        let i = &self.inertia;
        [
            ("inertia.shank_mass_kg", i.shank_mass_kg),
            ("inertia.foot_mass_kg", i.foot_mass_kg),
            ("inertia.shank_inertia_kgm2", i.shank_inertia_kgm2),
            ("inertia.shank_com_m", i.shank_com_m),
            ("inertia.foot_com_m", i.foot_com_m),
        ]
    }

    fn validate(&self, path: &Path) -> Result<(), SubjectError> {
        let invalid = |field: &str, message: String| SubjectError::Invalid {
            path: path.to_path_buf(),
            field: field.to_string(),
            message,
        };
        let positive = [
            ("height_m", self.height_m),
            ("mass_kg", self.mass_kg),
            ("segments.thigh_length_m", self.segments.thigh_length_m),
            ("segments.shank_length_m", self.segments.shank_length_m),
            ("segments.foot_length_m", self.segments.foot_length_m),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(
                    field,
                    format!("must be a positive number, got {v}"),
                ));
            }
        }
        for (field, p) in self.inertia_params() {
            let [lo, hi] = p.range;
            if !(p.value.is_finite() && p.value > 0.0) {
                return Err(invalid(
                    field,
                    format!("value must be a positive number, got {}", p.value),
                ));
            }
            if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi) {
                return Err(invalid(
                    field,
                    format!("range must be [min, max] with 0 < min <= max, got [{lo}, {hi}]"),
                ));
            }
            if p.value < lo || p.value > hi {
                return Err(invalid(
                    field,
                    format!("value {} lies outside its range [{lo}, {hi}]", p.value),
                ));
            }
        }
        if let Some(a) = &self.activation {
            let positive = |p: Param| (p, "0 < min", 0.0 < p.range[0]);
            let non_negative = |p: Param| (p, "0 <= min", 0.0 <= p.range[0]);
            for (field, (p, rule, lo_ok)) in [
                ("activation.time_constant_s", positive(a.time_constant_s)),
                ("activation.delay_s", non_negative(a.delay_s)),
                ("activation.threshold_us", non_negative(a.threshold_us)),
                ("activation.scale_us", positive(a.scale_us)),
                (
                    "activation.deactivation_time_constant_s",
                    positive(a.deactivation_time_constant_s),
                ),
            ] {
                let [lo, hi] = p.range;
                if !(lo_ok && hi.is_finite() && lo <= hi) {
                    return Err(invalid(
                        field,
                        format!("range must be [min, max] with {rule} <= max, got [{lo}, {hi}]"),
                    ));
                }
                if !(p.value >= lo && p.value <= hi) {
                    return Err(invalid(
                        field,
                        format!("value {} lies outside its range [{lo}, {hi}]", p.value),
                    ));
                }
            }
        }
        if let Some(p) = &self.passive_reference {
            p.validate()
                .map_err(|(f, m)| invalid(&format!("passive_reference.{f}"), m))?;
        }
        if let Some(a) = &self.active_reference {
            a.validate()
                .map_err(|(f, m)| invalid(&format!("active_reference.{f}"), m))?;
        }
        Ok(())
    }
}
