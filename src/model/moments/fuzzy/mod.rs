//! The papers' fuzzy knee moments (SPEC §3.2–3.3) on the Mamdani engine of `crate::fuzzy`.
//! Models are plain serde structs (JSON files); their parameters also read and write as a flat
//! parameter vector (their bounds live in `identify::genes`). Universes are `[−1, 1]`; inputs are normalised
//! `x_n = clamp(S_i · x, −1, 1)` and the output is `y = S_out · y_n` (SPEC §3.1).

mod active;
mod passive;

pub use active::{ActiveModel, ActiveRule, FuzzyActive, RuleBase};
pub use passive::{FuzzyPassive, PassiveModel, TABLE3};

use serde::{Deserialize, Serialize};

use crate::fuzzy::{FisError, Mf, Term, Variable};

/// The five linguistic terms of every variable.
pub const TERM_NAMES: [&str; 5] = ["NB", "NS", "ZO", "PS", "PB"];

/// Shape of the membership functions (the papers use triangular in 000, Gaussian in 001).
#[cfg_attr(feature = "tool", derive(clap::ValueEnum))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MfShape {
    Tri,
    Gauss,
}

impl MfShape {
    /// Genes per membership function: 3 breakpoints, or centre and width.
    pub fn genes_per_mf(self) -> usize {
        match self {
            MfShape::Tri => 3,
            MfShape::Gauss => 2,
        }
    }

    /// Term `j` of the regular partition: NB…PB evenly spaced over [−1, 1], neighbours crossing
    /// at 0.5 (SPEC §3.2, the partition Table 3 presumes).
    pub fn regular(self, j: usize) -> Mf {
        let c = -1.0 + 0.5 * j as f64;
        match self {
            MfShape::Tri => Mf::Trimf {
                a: c - 0.5,
                b: c,
                c: c + 0.5,
            },
            // exp(−0.25² / 2σ²) = 0.5
            MfShape::Gauss => Mf::Gaussmf {
                sigma: 0.25 / (2.0 * std::f64::consts::LN_2).sqrt(),
                c,
            },
        }
    }

    /// A membership function from its genes (triangle breakpoints sorted, SPEC §3.2).
    pub fn from_genes(self, g: &[f64]) -> Mf {
        match self {
            MfShape::Tri => {
                let mut p = [g[0], g[1], g[2]];
                p.sort_by(f64::total_cmp);
                Mf::Trimf {
                    a: p[0],
                    b: p[1],
                    c: p[2],
                }
            }
            MfShape::Gauss => Mf::Gaussmf {
                c: g[0],
                sigma: g[1],
            },
        }
    }

    /// The genes of a membership function of this shape.
    pub fn to_genes(self, mf: &Mf) -> Vec<f64> {
        match (self, *mf) {
            (MfShape::Tri, Mf::Trimf { a, b, c }) => vec![a, b, c],
            (MfShape::Gauss, Mf::Gaussmf { sigma, c }) => vec![c, sigma],
            (shape, mf) => panic!("a {shape:?} model holds a {} term", mf.matlab_name()),
        }
    }
}

/// Every scaling factor is a positive number.
fn check_scales(scales: &[(&str, f64)]) -> Result<(), FisError> {
    match scales.iter().find(|(_, s)| !(s.is_finite() && *s > 0.0)) {
        Some((name, s)) => Err(FisError::Invalid(format!(
            "{name} must be positive, got {s}"
        ))),
        None => Ok(()),
    }
}

/// `clamp(S · x, −1, 1)` (SPEC §3.1).
#[inline]
pub fn normalise(s: f64, x: f64) -> f64 {
    (s * x).clamp(-1.0, 1.0)
}

/// A variable on the normalised universe with the five terms.
fn variable(name: &str, mfs: &[Mf]) -> Variable {
    Variable {
        name: name.into(),
        range: [-1.0, 1.0],
        terms: mfs
            .iter()
            .zip(TERM_NAMES)
            .map(|(&mf, n)| Term { name: n.into(), mf })
            .collect(),
    }
}

/// The same variable in physical units: `μ(S x)` has breakpoints `p / S` (SPEC §3.1 scaling
/// moved into the terms), so MATLAB evaluates the exported file in degrees and Nm. Inputs are
/// scaled by `1/S` (`inverse = true`), the output by `S`.
fn physical(v: &Variable, s: f64, inverse: bool) -> Variable {
    let f = if inverse { 1.0 / s } else { s };
    let scale = |mf: Mf| match mf {
        Mf::Trimf { a, b, c } => Mf::Trimf {
            a: a * f,
            b: b * f,
            c: c * f,
        },
        Mf::Gaussmf { sigma, c } => Mf::Gaussmf {
            sigma: sigma * f,
            c: c * f,
        },
        Mf::Trapmf { a, b, c, d } => Mf::Trapmf {
            a: a * f,
            b: b * f,
            c: c * f,
            d: d * f,
        },
    };
    Variable {
        name: v.name.clone(),
        range: [v.range[0] * f, v.range[1] * f],
        terms: v
            .terms
            .iter()
            .map(|t| Term {
                name: t.name.clone(),
                mf: scale(t.mf),
            })
            .collect(),
    }
}
