//! The one evaluation engine of every identification stage (DESIGN.md's Evaluator): simulate
//! candidate legs on a trial — a pendulum release or an FES test from rest — under the
//! trial's stimulation, and sample each knee angle at the trial's times.
//!
//! On rapier, candidates are batched as several legs in one world per thread
//! ([`LegBatch`]); the result of a candidate does not depend on its batch or on the thread
//! count. The RK4 references (rigid, Kane) simulate one plant per candidate.

use rayon::prelude::*;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use super::TrialSeries;
use crate::dynamics::LegGeometry;
use crate::engine::{LegBatch, LegModel, LegSetup, Stepping, UrdfError};
use crate::formats::stimulation::PulseTrain;
use crate::model::moments::KneeState;
use crate::model::moments::tape::{self, Call, Taped};
use crate::model::subject::Subject;
use crate::sim::{Backend, Leg, Observer, Stimulation, build_plant, run};

/// Most legs in one rapier world: beyond this a world's step gets no cheaper per leg.
pub const MAX_LEGS_PER_WORLD: usize = 16;

/// A world's step costs about as much as this many more legs in it (`fesknee bench`: one leg
/// alone steps in 2.8–4.0 µs, sixteen together in 1.05–1.1 µs each).
const WORLD_COST_IN_LEGS: f64 = 3.0;

/// How many of `legs` to step in each world when `threads` step worlds at once: the size whose
/// worlds, each taken by the thread that is free first, end soonest (55 legs on 2 threads: four
/// worlds of 14, where 16, 16, 16 and 7 would leave one thread idle for the last).
fn legs_per_world(legs: usize, threads: usize) -> usize {
    let threads = threads.max(1);
    let finish = |per_world: usize| {
        let mut busy = vec![0.0_f64; threads];
        for start in (0..legs).step_by(per_world) {
            let size = per_world.min(legs - start);
            let first_free = (0..threads)
                .min_by(|&a, &b| busy[a].total_cmp(&busy[b]))
                .expect("a thread");
            busy[first_free] += size as f64 + WORLD_COST_IN_LEGS;
        }
        busy.into_iter().fold(0.0, f64::max)
    };
    (1..=MAX_LEGS_PER_WORLD.min(legs.max(1)))
        .rev()
        .min_by(|&a, &b| finish(a).total_cmp(&finish(b)))
        .expect("at least one size")
}

/// Simulates candidates on one trial.
#[derive(Clone)]
pub struct Evaluator {
    pub trial: TrialSeries,
    pub leg: LegModel,
    pub geometry: LegGeometry,
    pub dynamics: Backend,
    pub stepping: Stepping,
    /// The pulsewidth programme delivered during the trial; `None` for a pendulum test.
    pub stimulation: Option<PulseTrain>,
    /// For each sample: the step boundary before it and the interpolation weight.
    at: Vec<(usize, f64)>,
    steps: usize,
    /// Candidates that failed in [`Evaluator::residuals_all`], shared with the evaluator's
    /// other steppings.
    failures: Arc<AtomicUsize>,
    /// Legs simulated, shared likewise.
    simulated: Arc<AtomicUsize>,
}

impl Evaluator {
    /// Checks once that the leg can be built for the subject (a setup error, not a candidate's).
    pub fn new(
        trial: TrialSeries,
        subject: &Subject,
        leg: LegModel,
        dynamics: Backend,
        stepping: Stepping,
    ) -> Result<Self, UrdfError> {
        crate::engine::EngineLeg::new(&leg, &subject.body(), 0.0, 0.0, stepping)?;
        let (at, steps) = sample_plan(&trial, stepping.dt);
        Ok(Self {
            trial,
            leg,
            geometry: LegGeometry::of(subject),
            dynamics,
            stepping,
            stimulation: None,
            at,
            steps,
            failures: Arc::default(),
            simulated: Arc::default(),
        })
    }

    /// The same evaluation at another stepping (a coarse search before the accurate polish).
    pub fn with_stepping(&self, stepping: Stepping) -> Self {
        let (at, steps) = sample_plan(&self.trial, stepping.dt);
        Self {
            stepping,
            at,
            steps,
            ..self.clone()
        }
    }

    /// The same trial driven by `programme`.
    pub fn with_stimulation(mut self, programme: Option<PulseTrain>) -> Self {
        self.stimulation = programme;
        self
    }

    /// Simulated knee angles (deg) at the trial's times, one entry per leg in order; `None`
    /// where a leg failed (non-finite, or beyond ±360°).
    pub fn predict_all(&self, legs: Vec<LegSetup>) -> Vec<Option<Vec<f64>>> {
        if legs.is_empty() {
            return vec![];
        }
        self.simulated.fetch_add(legs.len(), Ordering::Relaxed);
        match self.dynamics {
            Backend::Rapier => {
                let per_world = legs_per_world(legs.len(), rayon::current_num_threads());
                let mut batches: Vec<Vec<LegSetup>> = Vec::new();
                for leg in legs {
                    match batches.last_mut() {
                        Some(b) if b.len() < per_world => b.push(leg),
                        _ => batches.push(vec![leg]),
                    }
                }
                batches
                    .into_par_iter()
                    .flat_map_iter(|batch| self.run_batch(batch))
                    .collect()
            }
            Backend::Rigid | Backend::Kane => legs
                .into_par_iter()
                .map(|leg| self.run_plant(leg))
                .collect(),
        }
    }

    /// One leg.
    pub fn predict(&self, leg: LegSetup) -> Option<Vec<f64>> {
        self.predict_all(vec![leg]).pop().flatten()
    }

    /// One leg, and every call its moments received ([`Taped`]), in order.
    pub fn predict_taped(&self, mut leg: LegSetup) -> Option<(Vec<f64>, Vec<Call>)> {
        let tape;
        (leg.moments, tape) = Taped::around(leg.moments);
        let predicted = self.predict(leg)?;
        Some((predicted, tape::take(&tape)))
    }

    /// Residuals `predicted − measured` (deg) of each leg; `None` where there is no leg (an
    /// invalid candidate: it fails alone, the others are still batched) or it failed. Failures
    /// are counted ([`Evaluator::failures`]).
    pub fn residuals_all(&self, legs: Vec<Option<LegSetup>>) -> Vec<Option<Vec<f64>>> {
        let present: Vec<bool> = legs.iter().map(Option::is_some).collect();
        let mut predicted = self
            .predict_all(legs.into_iter().flatten().collect())
            .into_iter();
        let residuals: Vec<Option<Vec<f64>>> = present
            .into_iter()
            .map(|p| if p { predicted.next().flatten() } else { None })
            .map(|p| {
                p.map(|p| {
                    p.iter()
                        .zip(&self.trial.angle_deg)
                        .map(|(p, m)| p - m)
                        .collect()
                })
            })
            .collect();
        let failed = residuals.iter().filter(|r| r.is_none()).count();
        self.failures.fetch_add(failed, Ordering::Relaxed);
        residuals
    }

    /// Candidates that failed to simulate (diverged, or invalid) so far, at any stepping.
    pub fn failures(&self) -> usize {
        self.failures.load(Ordering::Relaxed)
    }

    /// Legs simulated so far, at any stepping: an optimiser's evaluations less the moves it
    /// answered without simulating ([`crate::optim::LeastSquares::moved`]), plus the taped
    /// runs that told it which.
    pub fn simulations(&self) -> usize {
        self.simulated.load(Ordering::Relaxed)
    }

    fn run_batch(&self, legs: Vec<LegSetup>) -> Vec<Option<Vec<f64>>> {
        let n = legs.len();
        let Ok(mut batch) = LegBatch::new(&self.leg, self.stepping, legs) else {
            return vec![None; n];
        };
        let mut samplers = Samplers((0..n).map(|_| Sampler::new(&self.at)).collect());
        let outcome = run(&mut batch, &mut self.programme(), &mut samplers, self.steps);
        samplers
            .0
            .into_iter()
            .zip(outcome)
            .map(|(sampler, o)| o.ok().and_then(|_| sampler.finish()))
            .collect()
    }

    fn run_plant(&self, leg: LegSetup) -> Option<Vec<f64>> {
        let mut plant = build_plant(
            self.dynamics,
            &self.leg,
            &leg.body,
            self.geometry,
            (leg.theta0, leg.omega0),
            self.stepping,
        )
        .ok()?;
        let mut moments = leg.moments;
        let mut samplers = Samplers(vec![Sampler::new(&self.at)]);
        Leg::new(plant.as_mut(), &mut moments)
            .run(&mut self.programme(), &mut samplers, self.steps)
            .ok()?;
        samplers.0.pop()?.finish()
    }

    /// The trial's stimulation, step by step.
    fn programme(&self) -> Programme<'_> {
        Programme {
            train: self.stimulation.as_ref(),
            dt: self.stepping.dt,
        }
    }
}

/// The trial's pulsewidth programme at step `k`'s start `k·dt` (none for a pendulum test).
struct Programme<'a> {
    train: Option<&'a PulseTrain>,
    dt: f64,
}

impl<W: ?Sized> Stimulation<W> for Programme<'_> {
    fn pulsewidth(&mut self, _: &W, _: usize, k: usize, _: &KneeState) -> f64 {
        self.train.map_or(0.0, |p| p.at(k as f64 * self.dt))
    }
}

/// Steps to simulate, and for each sample the step boundary before it and the weight of the
/// next one.
fn sample_plan(trial: &TrialSeries, dt: f64) -> (Vec<(usize, f64)>, usize) {
    let t_end = trial.time_s.last().copied().unwrap_or(0.0);
    let steps = (t_end / dt).ceil() as usize + 1;
    let at = trial
        .time_s
        .iter()
        .map(|&t| {
            let u = t / dt;
            let i = (u.floor().max(0.0) as usize).min(steps - 1);
            (i, u - i as f64)
        })
        .collect();
    (at, steps)
}

/// Collects one leg's angle at the sample times as the steps go by: linear interpolation
/// between the boundaries around each sample time.
struct Sampler<'a> {
    at: &'a [(usize, f64)],
    next: usize,
    out: Vec<f64>,
    /// The angle at the last boundary (rad).
    before: f64,
}

impl<'a> Sampler<'a> {
    fn new(at: &'a [(usize, f64)]) -> Self {
        Self {
            at,
            next: 0,
            out: Vec::with_capacity(at.len()),
            before: 0.0,
        }
    }

    /// Boundary `k` at angle `theta` (rad): the samples within step `k − 1` are taken.
    fn boundary(&mut self, k: usize, theta: f64) {
        if k > 0 {
            while let Some(&(i, w)) = self.at.get(self.next) {
                if i != k - 1 {
                    break;
                }
                self.out
                    .push((self.before + w * (theta - self.before)).to_degrees());
                self.next += 1;
            }
        }
        self.before = theta;
    }

    fn finish(self) -> Option<Vec<f64>> {
        (self.out.len() == self.at.len()).then_some(self.out)
    }
}

/// One sampler per leg of the run.
struct Samplers<'a>(Vec<Sampler<'a>>);

impl<W: ?Sized> Observer<W> for Samplers<'_> {
    fn observe(&mut self, _: &W, i: usize, k: usize, s: &KneeState) {
        self.0[i].boundary(k, s.theta);
    }
}
