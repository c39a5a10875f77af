//! Simple moments for tests and scenes: a constant moment and a linear spring–damper.

use super::{KneeMoment, KneeState};

/// A constant moment `τ` (Nm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantMoment {
    pub moment_nm: f64,
}

impl KneeMoment for ConstantMoment {
    fn name(&self) -> &str {
        "constant"
    }
    fn moment(&self, _s: &KneeState) -> f64 {
        self.moment_nm
    }
}

/// A linear spring–damper `M = −k (θ − θ_rest) − c θ̇`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringDamper {
    /// `k` (Nm/rad)
    pub stiffness: f64,
    /// `c` (Nm·s/rad)
    pub damping: f64,
    /// `θ_rest` (rad)
    pub rest_angle: f64,
}

impl KneeMoment for SpringDamper {
    fn name(&self) -> &str {
        "spring_damper"
    }
    fn moment(&self, s: &KneeState) -> f64 {
        -self.stiffness * (s.theta - self.rest_angle) - self.damping * s.omega
    }
}
