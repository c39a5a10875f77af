//! What a problem declares about its genes, and how chromosomes (bit strings, as in the
//! Sheffield GA Toolbox) decode into them (SPEC §3.4).

use serde::{Deserialize, Serialize};

/// One decision variable.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Gene {
    /// A real in `[lo, hi]`.
    Real { lo: f64, hi: f64 },
    /// A whole number in `lo..=hi` (a rule's consequent, its AND/OR).
    Integer { lo: i64, hi: i64 },
}

impl Gene {
    pub fn real(lo: f64, hi: f64) -> Self {
        Gene::Real { lo, hi }
    }

    pub fn lo(&self) -> f64 {
        match *self {
            Gene::Real { lo, .. } => lo,
            Gene::Integer { lo, .. } => lo as f64,
        }
    }

    pub fn hi(&self) -> f64 {
        match *self {
            Gene::Real { hi, .. } => hi,
            Gene::Integer { hi, .. } => hi as f64,
        }
    }

    /// `v` brought inside the gene's domain (rounded for integers).
    pub fn clamp(&self, v: f64) -> f64 {
        match *self {
            Gene::Real { lo, hi } => v.clamp(lo, hi),
            Gene::Integer { lo, hi } => v.round().clamp(lo as f64, hi as f64),
        }
    }
}
