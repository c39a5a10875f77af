//! The muscle fit's residuals: every FES trial's and the pendulum's, each trial weighted as
//! its own MSE.

use super::MuscleProblem;
use crate::engine::LegSetup;
use crate::identify::stage1::pendulum_leg;
use crate::model::moments::passive::Passive;
use crate::optim::{Gene, LeastSquares};

/// `√(N / (T nᵢ))` for trials of `nᵢ` samples: each trial's squared residuals then sum to
/// `N/T` times its MSE, so the stacked mean square is the mean of the trials' MSEs and a 200 Hz
/// trial does not outweigh a 20 Hz one.
pub fn trial_weights(counts: &[usize]) -> Vec<f64> {
    let total: usize = counts.iter().sum();
    let trials = counts.len() as f64;
    counts
        .iter()
        .map(|&n| (total as f64 / (trials * n.max(1) as f64)).sqrt())
        .collect()
}

/// One trial's residuals of each candidate, and each candidate's sensor offset there (deg).
type TrialResiduals = (Vec<Option<Vec<f64>>>, Vec<f64>);

/// `r · w`, unchanged when `w` is 1.
fn weighted(mut r: Vec<f64>, w: f64) -> Vec<f64> {
    if w != 1.0 {
        r.iter_mut().for_each(|v| *v *= w);
    }
    r
}

impl LeastSquares for MuscleProblem<'_> {
    fn genes(&self) -> &[Gene] {
        &self.genes
    }

    /// Each candidate's residuals: every FES trial's (times its weight) in order, then the
    /// pendulum's.
    fn residuals(&self, xs: &[Vec<f64>]) -> Vec<Option<Vec<f64>>> {
        let candidates: Vec<(Passive, Option<f64>)> = xs.iter().map(|x| self.passive(x)).collect();
        let fitness: Vec<Vec<f64>> = xs.iter().map(|x| self.start_fitness(x)).collect();
        let fes = || {
            let per_trial: Vec<TrialResiduals> = self
                .trials
                .iter()
                .enumerate()
                .map(|(i, t)| {
                    let legs: Vec<Option<LegSetup>> = candidates
                        .iter()
                        .zip(xs)
                        .zip(&fitness)
                        .map(|(((passive, _), x), f)| {
                            t.problem.leg_with(passive, self.active_moment(x, f[i])?)
                        })
                        .collect();
                    let offsets = legs
                        .iter()
                        .map(|l| l.as_ref().map_or(0.0, |l| t.problem.offset_deg(l.theta0)))
                        .collect();
                    (t.problem.evaluator.residuals_all(legs), offsets)
                })
                .collect();
            (0..xs.len())
                .map(|c| {
                    let mut r = Vec::new();
                    for ((trial, offsets), t) in per_trial.iter().zip(&self.trials) {
                        let mut ri = trial[c].clone()?;
                        if offsets[c] != 0.0 {
                            ri.iter_mut().for_each(|v| *v += offsets[c]);
                        }
                        r.extend(weighted(ri, t.weight));
                    }
                    Some(r)
                })
                .collect::<Vec<_>>()
        };
        let Some(p) = self.pendulum.filter(|_| self.refine) else {
            return fes();
        };
        // The pendulum sees only the passive genes (the correction, the release), which most
        // of a Jacobian's probes leave as they are: each distinct passive part is simulated
        // once, and its residuals are shared.
        let pendulum = || {
            let parts: Vec<&[f64]> = xs.iter().map(|x| &x[self.fatigue_genes().end..]).collect();
            let same =
                |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(u, v)| u.to_bits() == v.to_bits());
            let mut distinct: Vec<usize> = Vec::new();
            let shared: Vec<usize> = parts
                .iter()
                .enumerate()
                .map(|(c, part)| {
                    distinct
                        .iter()
                        .position(|&d| same(parts[d], part))
                        .unwrap_or_else(|| {
                            distinct.push(c);
                            distinct.len() - 1
                        })
                })
                .collect();
            let simulated = p.evaluator.residuals_all(
                distinct
                    .iter()
                    .map(|&c| {
                        let (passive, release) = &candidates[c];
                        pendulum_leg(&self.problem.body, passive, (*release)?)
                    })
                    .collect(),
            );
            shared
                .into_iter()
                .map(|k| simulated[k].clone())
                .collect::<Vec<_>>()
        };
        let (fes, pendulum) = rayon::join(fes, pendulum);
        fes.into_iter()
            .zip(pendulum)
            .map(|(f, p)| {
                let mut f = f?;
                f.extend(weighted(p?, self.pendulum_weight));
                Some(f)
            })
            .collect()
    }
    /// Every FES trial's samples, then the pendulum's when it is refitted.
    fn series(&self, _: usize) -> Vec<usize> {
        let fes = self
            .trials
            .iter()
            .map(|t| t.problem.evaluator.trial.angle_deg.len());
        let pendulum =
            (self.pendulum.filter(|_| self.refine)).map(|p| p.evaluator.trial.angle_deg.len());
        fes.chain(pendulum).collect()
    }
}
