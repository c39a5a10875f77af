//! The identified passive moment: the papers' fuzzy model (SPEC §3.2), the knee's dry
//! friction and, after a refined stage 2, its correction table (project extensions, not in
//! the papers) — moments each under its own name, whose sum the knee feels,
//!
//! `M_p(θ, θ̇) = S3 · FIS(S1 θ, S2 θ̇) + ΔM(θ, θ̇) + M_c(θ̇)`, `ΔM` and `M_c` 0 without them.

use super::friction::Friction;
use super::fuzzy::{FuzzyPassive, PassiveModel};
use super::table::MomentTable;
use super::{KneeMoment, KneeState};
use crate::fuzzy::FisError;

/// A passive model as a fit holds it: the fuzzy part, the friction, and the correction stage 2
/// fitted on them (a model file's `passive`, `passive_friction` and `passive_correction`).
#[derive(Debug, Clone, PartialEq)]
pub struct Passive {
    pub fuzzy: PassiveModel,
    /// What stage 2 learned of the passive moment where the pendulum did not reach (held,
    /// extended positions); `None` after stage 1.
    pub correction: Option<MomentTable>,
    /// The knee's dry friction (stage 1's, refined by stage 2); `None` in the papers' model.
    pub friction: Option<Friction>,
}

impl Passive {
    /// Stage 1's model: the fuzzy part alone.
    pub fn uncorrected(fuzzy: PassiveModel) -> Self {
        Self {
            fuzzy,
            correction: None,
            friction: None,
        }
    }

    /// The moments, the correction's table and the friction checked.
    pub fn moment(&self) -> Result<PassiveMoment, FisError> {
        let correction = match &self.correction {
            Some(c) => {
                c.validate()
                    .map_err(|e| FisError::Invalid(format!("passive correction: {e}")))?;
                Some(PassiveCorrection(c.clone()))
            }
            None => None,
        };
        if let Some(f) = &self.friction {
            f.validate().map_err(|(field, e)| {
                FisError::Invalid(format!("passive friction: {field} {e}"))
            })?;
        }
        Ok(PassiveMoment {
            fuzzy: self.fuzzy.moment()?,
            correction,
            friction: self.friction,
        })
    }
}

/// Stage 2's correction as a knee moment, `passive_correction`: `ΔM(θ, θ̇)` of its table.
#[derive(Debug, Clone)]
pub struct PassiveCorrection(pub MomentTable);

impl KneeMoment for PassiveCorrection {
    fn name(&self) -> &str {
        "passive_correction"
    }
    fn moment(&self, s: &KneeState) -> f64 {
        self.0.eval_deg(s.theta.to_degrees(), s.omega.to_degrees())
    }
}

/// The passive moments of a [`Passive`]: `fuzzy_passive` and, if any, `passive_correction`
/// and `passive_friction`.
#[derive(Debug, Clone)]
pub struct PassiveMoment {
    pub fuzzy: FuzzyPassive,
    pub correction: Option<PassiveCorrection>,
    pub friction: Option<Friction>,
}

impl PassiveMoment {
    /// `M_p` (Nm) at angle (deg) and velocity (deg/s): the fuzzy moment plus the correction
    /// and the friction.
    pub fn eval_deg(&self, angle_deg: f64, velocity_deg_s: f64) -> f64 {
        let correction = self
            .correction
            .as_ref()
            .map_or(0.0, |c| c.0.eval_deg(angle_deg, velocity_deg_s));
        let friction = self
            .friction
            .map_or(0.0, |f| f.eval(velocity_deg_s.to_radians()));
        self.fuzzy.eval_deg(angle_deg, velocity_deg_s) + correction + friction
    }

    /// The moments for a [`super::MomentSet`], fuzzy first: their sum is [`Self::eval_deg`].
    pub fn into_moments(self) -> Vec<Box<dyn KneeMoment>> {
        let mut out: Vec<Box<dyn KneeMoment>> = vec![Box::new(self.fuzzy)];
        if let Some(c) = self.correction {
            out.push(Box::new(c));
        }
        if let Some(f) = self.friction {
            out.push(Box::new(f));
        }
        out
    }
}
