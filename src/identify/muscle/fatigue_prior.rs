//! The physiological prior on the muscle's fatigue (project extension, issue 20): where a
//! session does not pin a fatigue parameter, the fit is repeated with that parameter drawn
//! towards a physiological value, a maximum a posteriori estimate in place of wherever a flat
//! ridge of the data let it end.
//!
//! Each such parameter adds the residual `√(κ S) z`, with `z` its departure from the centre in
//! spreads (`ln(T / T₀)/σ` for the times, `(logit f_min − logit f₀)/σ` for the least fitness),
//! `S` the first fit's stacked sum of squares and `κ` = [`PRIOR_COST`]: a departure of one
//! spread costs as much as `κ` (0.1 %) of the fit's error, so the data still move a
//! parameter they see even a little, and a parameter they do not see stays near the centre.
//!
//! The centre (least fitness 0.3, `T_fat` 60 s, `T_rec` 1800 s): electrically stimulated
//! quadriceps held on for 110 s keep 21 % (paraplegic) to 58 % (able-bodied) of their torque,
//! most of the decline within the first minute (Rabischong & Guiraud 1993), and force after a
//! fatiguing FES bout comes back over tens of minutes, not seconds; a spread of 1 covers a
//! factor e either way.

use super::MuscleProblem;
use crate::model::moments::fatigue::Fatigue;
use crate::optim::LeastSquares;

/// The prior's centre.
pub const CENTRE: Fatigue = Fatigue {
    min_fitness: 0.3,
    fatigue_time_s: 60.0,
    recovery_time_s: 1800.0,
};

/// The prior's spread, in `ln` (times) and logit (least fitness) units.
pub const SPREAD: f64 = 1.0;

/// The share of the first fit's stacked sum of squares a departure of one spread costs.
/// Chosen on two real sessions (README: the fatigue prior): at 1 % the second subject's
/// later trials scored 12.8 / 7.76 / 7.92 / 16.5 deg² against 8.85 / 4.13 / 3.56 / 17.4
/// without the prior; at 0.1 %, 9.39 / 4.93 / 4.51 / 16.9, while the first subject's kept
/// most of its gain (125 / 5.84 / 5.51 against 112 / 4.86 / 4.68 at 1 %, 3627 / 18.1 / 17.8
/// without).
pub const PRIOR_COST: f64 = 0.001;

/// The prior on some of the fatigue's parameters (in [`Fatigue::to_array`] order), each
/// residual weighing `weight`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FatiguePrior {
    pub drawn: [bool; 3],
    pub weight: f64,
}

fn logit(p: f64) -> f64 {
    (p / (1.0 - p)).ln()
}

impl FatiguePrior {
    /// The prior on the `drawn` parameters of a fit whose stacked sum of squares is
    /// `sum_of_squares`.
    pub fn new(drawn: [bool; 3], sum_of_squares: f64) -> Self {
        Self {
            drawn,
            weight: (PRIOR_COST * sum_of_squares).sqrt(),
        }
    }

    /// Each drawn parameter's departure from [`CENTRE`] in spreads.
    pub fn departures(fatigue: &Fatigue) -> [f64; 3] {
        [
            (logit(fatigue.min_fitness) - logit(CENTRE.min_fitness)) / SPREAD,
            (fatigue.fatigue_time_s / CENTRE.fatigue_time_s).ln() / SPREAD,
            (fatigue.recovery_time_s / CENTRE.recovery_time_s).ln() / SPREAD,
        ]
    }

    /// The prior's residuals of `fatigue`: `weight · z` for each drawn parameter.
    pub fn residuals(&self, fatigue: &Fatigue) -> Vec<f64> {
        Self::departures(fatigue)
            .into_iter()
            .zip(self.drawn)
            .filter(|&(_, drawn)| drawn)
            .map(|(z, _)| self.weight * z)
            .collect()
    }

    /// Residuals it adds.
    pub fn count(&self) -> usize {
        self.drawn.iter().filter(|&&d| d).count()
    }
}

impl<'a> MuscleProblem<'a> {
    /// The same problem with `prior` on its fatigue.
    pub fn with_fatigue_prior(&self, prior: FatiguePrior) -> Self {
        Self {
            fatigue_prior: Some(prior),
            ..self.clone()
        }
    }

    /// The stacked residuals of `xs` followed by the fatigue prior's, in a fit that has one.
    pub(super) fn with_prior(
        &self,
        stacked: Vec<Option<Vec<f64>>>,
        xs: &[Vec<f64>],
    ) -> Vec<Option<Vec<f64>>> {
        let Some(prior) = self.fatigue_prior else {
            return stacked;
        };
        stacked
            .into_iter()
            .zip(xs)
            .map(|(r, x)| {
                let mut r = r?;
                r.extend(prior.residuals(&self.fatigue_of(x)?));
                Some(r)
            })
            .collect()
    }

    /// `x` with each fatigue parameter `prior` draws at the prior's [`CENTRE`] (within its
    /// gene's range): where a fit with the prior starts.
    pub fn at_centre(&self, x: &[f64], prior: &FatiguePrior) -> Vec<f64> {
        let mut x = x.to_vec();
        let centre = CENTRE.to_array();
        for (k, i) in self.fatigue_genes().enumerate() {
            if prior.drawn[k] {
                x[i] = self.genes()[i].clamp(centre[k]);
            }
        }
        x
    }
}
