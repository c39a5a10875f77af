//! The muscle fit's residuals: every FES trial's and the pendulum's, each trial weighted as
//! its own MSE.

use rayon::prelude::*;

use super::MuscleProblem;
use crate::engine::LegSetup;
use crate::identify::stage1::pendulum_leg;
use crate::model::moments::passive::Passive;
use crate::model::moments::tape::Call;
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

/// `r · w`, unchanged when `w` is 1.
fn weighted(mut r: Vec<f64>, w: f64) -> Vec<f64> {
    if w != 1.0 {
        r.iter_mut().for_each(|v| *v *= w);
    }
    r
}

/// `(r + offset) · w`: a trial's simulated residuals as the stacked vector holds them.
fn finished(mut r: Vec<f64>, offset: f64, w: f64) -> Vec<f64> {
    if offset != 0.0 {
        r.iter_mut().for_each(|v| *v += offset);
    }
    weighted(r, w)
}

fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(u, v)| u.to_bits() == v.to_bits())
}

/// What moves of a base are known to leave in each FES trial: the base's part of the stacked
/// residuals there, and which moves swing that trial exactly as the base does.
struct Known {
    base: Vec<Vec<f64>>,
    /// `[trial][candidate]`
    inert: Vec<Vec<bool>>,
}

/// Each candidate's passive part (model, release) and its fitness at each FES trial's start.
type Decoded = (Vec<(Passive, Option<f64>)>, Vec<Vec<f64>>);

impl MuscleProblem<'_> {
    fn decoded(&self, xs: &[Vec<f64>]) -> Decoded {
        (
            xs.iter().map(|x| self.passive(x)).collect(),
            xs.par_iter().map(|x| self.start_fitness(x)).collect(),
        )
    }

    /// The stacked residuals of `xs`; a trial `known` says a candidate leaves as the base had
    /// it is not simulated.
    fn stacked(
        &self,
        xs: &[Vec<f64>],
        (candidates, fitness): &Decoded,
        known: Option<&Known>,
    ) -> Vec<Option<Vec<f64>>> {
        let fes = || {
            let per_trial: Vec<Vec<Option<Vec<f64>>>> = self
                .trials
                .iter()
                .enumerate()
                .map(|(i, t)| {
                    let skip = |c: usize| known.is_some_and(|k| k.inert[i][c]);
                    let legs: Vec<Option<LegSetup>> = (0..xs.len())
                        .filter(|&c| !skip(c))
                        .map(|c| {
                            let active = self.active_moment(&xs[c], fitness[c][i])?;
                            t.problem.leg_with(&candidates[c].0, active)
                        })
                        .collect();
                    let offsets: Vec<f64> = legs
                        .iter()
                        .map(|l| l.as_ref().map_or(0.0, |l| t.problem.offset_deg(l.theta0)))
                        .collect();
                    let mut run = t
                        .problem
                        .evaluator
                        .residuals_all(legs)
                        .into_iter()
                        .zip(offsets);
                    (0..xs.len())
                        .map(|c| match known.filter(|_| skip(c)) {
                            Some(k) => Some(k.base[i].clone()),
                            None => {
                                let (r, offset) = run.next().expect("one per simulated leg");
                                r.map(|r| finished(r, offset, t.weight))
                            }
                        })
                        .collect()
                })
                .collect();
            (0..xs.len())
                .map(|c| {
                    let mut r = Vec::new();
                    for trial in &per_trial {
                        r.extend(trial[c].clone()?);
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
            let mut distinct: Vec<usize> = Vec::new();
            let shared: Vec<usize> = parts
                .iter()
                .enumerate()
                .map(|(c, part)| {
                    distinct
                        .iter()
                        .position(|&d| same_bits(parts[d], part))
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

    /// Which of the candidates, moves of `base` (stacked residuals `base_r`), swing each FES
    /// trial exactly as `base` does: the same start, and moments that answer every call of
    /// `base`'s run there the same ([`MomentSet::replays`]). `None` where `base`'s runs, taped,
    /// do not give `base_r` back bit for bit.
    ///
    /// [`MomentSet::replays`]: crate::model::moments::MomentSet::replays
    fn known(
        &self,
        (base, base_r): (&[f64], &[f64]),
        xs: &[Vec<f64>],
        decoded: &Decoded,
    ) -> Option<Known> {
        let (bases, base_fitness) = self.decoded(&[base.to_vec()]);
        let ((passive, _), fitness) = (&bases[0], &base_fitness[0]);
        let mut from = 0;
        let slices: Vec<&[f64]> = (self.trials.iter())
            .map(|t| {
                let n = t.problem.evaluator.trial.angle_deg.len();
                from += n;
                base_r.get(from - n..from)
            })
            .collect::<Option<_>>()?;
        // Each trial's base run, taped (the trials in parallel).
        let tapes: Vec<(Vec<Call>, (u64, u64))> = (self.trials.par_iter().zip(&slices))
            .enumerate()
            .map(|(i, (t, slice))| {
                let measured = &t.problem.evaluator.trial.angle_deg;
                let leg = t
                    .problem
                    .leg_with(passive, self.active_moment(base, fitness[i])?)?;
                let start = (leg.theta0.to_bits(), leg.omega0.to_bits());
                let offset = t.problem.offset_deg(leg.theta0);
                let (run, calls) = t.problem.evaluator.predict_taped(leg)?;
                let r: Vec<f64> = run.iter().zip(measured).map(|(p, m)| p - m).collect();
                same_bits(&finished(r, offset, t.weight), slice).then_some((calls, start))
            })
            .collect::<Option<_>>()?;
        let (candidates, fitness) = decoded;
        let known = Known {
            base: slices.iter().map(|s| s.to_vec()).collect(),
            inert: (self.trials.iter().zip(&tapes))
                .enumerate()
                .map(|(i, (t, (calls, start)))| {
                    (xs.par_iter().zip(candidates).zip(fitness))
                        .map(|((x, (passive, _)), f)| {
                            let Some(active) = self.active_moment(x, f[i]) else {
                                return false;
                            };
                            t.problem.leg_with(passive, active).is_some_and(|mut leg| {
                                (leg.theta0.to_bits(), leg.omega0.to_bits()) == *start
                                    && leg.moments.replays(calls)
                            })
                        })
                        .collect()
                })
                .collect(),
        };
        Some(known)
    }

    /// For each FES trial, which of `xs` (moves of `base`, stacked residuals `base_r`) swing it
    /// exactly as `base` does, and are not simulated there by [`LeastSquares::moved`]; `None`
    /// where `base`'s runs, taped, do not give `base_r` back.
    pub fn inert(&self, base: (&[f64], &[f64]), xs: &[Vec<f64>]) -> Option<Vec<Vec<bool>>> {
        Some(self.known(base, xs, &self.decoded(xs))?.inert)
    }
}

impl LeastSquares for MuscleProblem<'_> {
    fn genes(&self) -> &[Gene] {
        &self.genes
    }

    /// Each candidate's residuals: every FES trial's (times its weight) in order, then the
    /// pendulum's.
    fn residuals(&self, xs: &[Vec<f64>]) -> Vec<Option<Vec<f64>>> {
        self.with_prior(self.stacked(xs, &self.decoded(xs), None), xs)
    }

    /// A Jacobian's moves: in each FES trial, a move whose moments answer the base's run there
    /// the same is not simulated (most of the active map's and the correction's nodes lie
    /// where a trial never swings).
    fn moved(&self, base: (&[f64], &[f64]), xs: &[Vec<f64>]) -> Vec<Option<Vec<f64>>> {
        let decoded = self.decoded(xs);
        let known = self.known(base, xs, &decoded);
        self.with_prior(self.stacked(xs, &decoded, known.as_ref()), xs)
    }

    /// Every FES trial's samples, then the pendulum's when it is refitted, then each prior
    /// residual a series of its own.
    fn series(&self, _: usize) -> Vec<usize> {
        let fes = self
            .trials
            .iter()
            .map(|t| t.problem.evaluator.trial.angle_deg.len());
        let pendulum =
            (self.pendulum.filter(|_| self.refine)).map(|p| p.evaluator.trial.angle_deg.len());
        let prior = std::iter::repeat_n(1, self.fatigue_prior.map_or(0, |p| p.count()));
        fes.chain(pendulum).chain(prior).collect()
    }
}
