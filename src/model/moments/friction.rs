//! The knee's dry friction (project extension, not in the papers): a moment of constant size
//! against the motion, smoothed through zero velocity,
//!
//! `M_c(θ̇) = −c · tanh(θ̇ / ε)`, `c` ≥ 0 (Nm), `ε` = [`SMOOTHING_RAD_S`].
//!
//! Neither the papers' fuzzy passive model nor stage 2's bilinear correction can hold it: both
//! are smooth in the velocity over nodes hundreds of degrees per second apart, so near rest
//! they are viscous, and a constant moment that stops a small swing within a few periods
//! (the ringing after each ramp of a stimulated trial, the last swings of a pendulum test)
//! is missed. Stage 1 fits `c` beside the fuzzy model when asked (`fit passive --friction
//! true`); a refined stage 2 starts from it and fits it again with the correction.

use serde::{Deserialize, Serialize};

use super::{KneeMoment, KneeState};

/// `ε` (rad/s): the velocity over which the friction turns from one sign to the other, a
/// numerical smoothing of `sign(θ̇)` (3°/s, well below a swing's velocities) so that the
/// moment is continuous for the integrator.
pub const SMOOTHING_RAD_S: f64 = 0.05;

/// The range of `c` a fit searches and a model file may hold (Nm).
pub const COULOMB_RANGE_NM: [f64; 2] = [0.0, 2.0];

/// Dry friction of the knee, `passive_friction` in a model file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Friction {
    /// `c` (Nm): the friction moment's size while the knee moves.
    pub coulomb_nm: f64,
}

impl Friction {
    /// `c` finite and within [`COULOMB_RANGE_NM`]; the error names the field.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let [lo, hi] = COULOMB_RANGE_NM;
        if self.coulomb_nm.is_finite() && (lo..=hi).contains(&self.coulomb_nm) {
            Ok(())
        } else {
            Err((
                "coulomb_nm".into(),
                format!(
                    "must be a number in [{lo}, {hi}] Nm, got {}",
                    self.coulomb_nm
                ),
            ))
        }
    }

    /// `M_c` (Nm) at velocity `omega` (rad/s).
    pub fn eval(&self, omega: f64) -> f64 {
        -self.coulomb_nm * (omega / SMOOTHING_RAD_S).tanh()
    }
}

impl KneeMoment for Friction {
    fn name(&self) -> &str {
        "passive_friction"
    }
    fn moment(&self, s: &KneeState) -> f64 {
        self.eval(s.omega)
    }
}
