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
use crate::sim::{Backend, build_plant};
use crate::stimulation::PulseTrain;
use crate::subject::Subject;

/// Most legs in one rapier world: beyond this a world's step gets no cheaper per leg.
pub const MAX_LEGS_PER_WORLD: usize = 16;

/// A leg's angle must stay within ±360° (as `sim::simulate` checks).
const MAX_ANGLE: f64 = std::f64::consts::TAU;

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

    /// Pulsewidth (µs) during step `k`.
    fn pulsewidth(&self, k: usize) -> f64 {
        self.stimulation
            .as_ref()
            .map_or(0.0, |p| p.at(k as f64 * self.stepping.dt))
    }

    /// Simulated knee angles (deg) at the trial's times, one entry per leg in order; `None`
    /// where a leg failed (non-finite, or beyond ±360°).
    pub fn predict_all(&self, legs: Vec<LegSetup>) -> Vec<Option<Vec<f64>>> {
        if legs.is_empty() {
            return vec![];
        }
        match self.dynamics {
            Backend::Rapier => {
                let threads = rayon::current_num_threads().max(1);
                let per_world = legs.len().div_ceil(threads).clamp(1, MAX_LEGS_PER_WORLD);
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

    fn run_batch(&self, legs: Vec<LegSetup>) -> Vec<Option<Vec<f64>>> {
        let n = legs.len();
        let Ok(mut batch) = LegBatch::new(&self.leg, self.stepping, legs) else {
            return vec![None; n];
        };
        let mut samplers: Vec<Sampler> = (0..n).map(|_| Sampler::new(&self.at)).collect();
        let mut prev: Vec<f64> = (0..n).map(|i| batch.angle(i)).collect();
        for k in 0..self.steps {
            batch.step(self.pulsewidth(k));
            for (i, (sampler, p)) in samplers.iter_mut().zip(&mut prev).enumerate() {
                let theta = batch.angle(i);
                sampler.boundary(k, *p, theta, batch.failed(i));
                *p = theta;
            }
        }
        samplers.into_iter().map(Sampler::finish).collect()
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
        let mut sampler = Sampler::new(&self.at);
        let mut prev = plant.state().theta;
        for k in 0..self.steps {
            let mut s = plant.state();
            s.pulsewidth_us = self.pulsewidth(k);
            if !plant.step(&moments, &s) {
                return None;
            }
            moments.advance(&s, plant.dt());
            let theta = plant.state().theta;
            sampler.boundary(k, prev, theta, false);
            prev = theta;
        }
        sampler.finish()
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
    failed: bool,
}

impl<'a> Sampler<'a> {
    fn new(at: &'a [(usize, f64)]) -> Self {
        Self {
            at,
            next: 0,
            out: Vec::with_capacity(at.len()),
            failed: false,
        }
    }

    /// Step `k` went from angle `before` to `after` (rad).
    fn boundary(&mut self, k: usize, before: f64, after: f64, failed: bool) {
        // A NaN angle fails too (the comparison is false).
        let inside = after.abs() < MAX_ANGLE;
        self.failed |= failed || !inside;
        if self.failed {
            return;
        }
        while let Some(&(i, w)) = self.at.get(self.next) {
            if i != k {
                break;
            }
            self.out.push((before + w * (after - before)).to_degrees());
            self.next += 1;
        }
    }

    fn finish(self) -> Option<Vec<f64>> {
        (!self.failed && self.out.len() == self.at.len()).then_some(self.out)
    }
}
