//! The operators of a Mamdani system: how a rule's clauses combine, how its firing shapes
//! its consequent, how the rules' outputs aggregate. SPEC §3.1 fixes the papers' min/max;
//! product inference is a project extension beyond it (the default stage-2 model's).

use serde::{Deserialize, Serialize};

/// MATLAB's two standard operator sets. OR is `max` in both.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Inference {
    /// The toolbox default (SPEC §3.1): AND = min, implication = min (clip), aggregation = max.
    #[default]
    MinMax,
    /// Project extension beyond SPEC §3.1: AND = prod, implication = prod (scale),
    /// aggregation = sum (`AndMethod='prod'`, `ImpMethod='prod'`, `AggMethod='sum'`). The
    /// centroid is then
    /// `Σ_c α_c M_c / Σ_c α_c S_c`, `α_c` the summed firing of output term `c`, `S_c` and
    /// `M_c` its sampled area and first moment; on a triangular partition the firings are
    /// multilinear in the inputs, so the output interpolates the cells' centroids.
    Product,
}

impl Inference {
    /// AND of two degrees.
    #[inline(always)]
    pub fn and(self, a: f64, b: f64) -> f64 {
        match self {
            Inference::MinMax => a.min(b),
            Inference::Product => a * b,
        }
    }

    /// A rule's firing added to its output term's strength.
    #[inline(always)]
    pub fn aggregate(self, acc: f64, firing: f64) -> f64 {
        match self {
            Inference::MinMax => acc.max(firing),
            Inference::Product => acc + firing,
        }
    }

    /// `AndMethod`, `ImpMethod`, `AggMethod` of a `.fis` file.
    pub fn fis_methods(self) -> [&'static str; 3] {
        match self {
            Inference::MinMax => ["min", "min", "max"],
            Inference::Product => ["prod", "prod", "sum"],
        }
    }
}
