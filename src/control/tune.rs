//! Tuning a controller on the identified model (never on the plant it is evaluated on): CMA-ES
//! over the controller's gains, minimising the tracking RMS of the task on the model (steps:
//! with their overshoot and settling as penalties, see [`Tuning::cost`]), every
//! candidate run with the same [`NOISE_REALISATIONS`] of the goniometer noise (common random
//! numbers, so the search is deterministic).

use crate::engine::{LegModel, Stepping};
use crate::model::ModelFile;
use crate::optim::{CmaConfig, Gene, Observer, Problem, minimise_cma};

use super::{ControlError, Design, OnlineGoniometer, Score, Task, model_plant, run};

/// Goniometer noise realisations (seeds `seed`, `seed + 1`, … wrapping) each candidate's cost is
/// averaged over: gains tuned on one realisation learn its noise (a step's settling inside a
/// 2 % band is decided by it).
pub const NOISE_REALISATIONS: u64 = 3;
/// Degrees of cost per % of overshoot beyond 5 % (steps).
pub const W_OVERSHOOT: f64 = 0.5;
/// Degrees of cost per second of settling beyond 1.5 s (steps).
pub const W_SETTLING: f64 = 4.0;

/// The tuning cost of a task on the model ([`Tuning::cost`]), as a function of the gains.
pub struct Tuning<'a> {
    pub model: &'a ModelFile,
    pub leg: &'a LegModel,
    pub stepping: Stepping,
    pub task: Task,
    pub duration_s: f64,
    pub noise: (f64, u64),
    /// Where the search starts; its filter constants are kept.
    pub start: Design,
    genes: Vec<Gene>,
}

impl<'a> Tuning<'a> {
    pub fn new(
        model: &'a ModelFile,
        leg: &'a LegModel,
        stepping: Stepping,
        task: Task,
        duration_s: f64,
        noise: (f64, u64),
        start: Design,
    ) -> Self {
        Self {
            model,
            leg,
            stepping,
            task,
            duration_s,
            noise,
            start,
            genes: start
                .ranges()
                .iter()
                .map(|&(lo, hi)| Gene::real(lo, hi))
                .collect(),
        }
    }

    /// The RMS (deg) of `design` on the model, with the first noise realisation.
    pub fn rms(&self, design: Design) -> Result<f64, ControlError> {
        Ok(self.score(design)?.rms_deg)
    }

    /// What the search minimises, averaged over `NOISE_REALISATIONS` noise draws: the RMS (deg); for a
    /// step, plus the step's specification
    /// as penalties, `W_OVERSHOOT · max(0, overshoot − 5 %) + W_SETTLING · max(0, settling −
    /// 1.5 s)` (a run that never settles counts its whole duration), because the RMS alone
    /// rewards a fast rise that overshoots and rings at the leg's pendulum frequency.
    pub fn cost(&self, design: Design) -> Result<f64, ControlError> {
        let mut sum = 0.0;
        for k in 0..NOISE_REALISATIONS {
            sum += cost_of(
                &self.score_seeded(design, self.noise.1.wrapping_add(k))?,
                self.duration_s,
            );
        }
        Ok(sum / NOISE_REALISATIONS as f64)
    }

    fn score(&self, design: Design) -> Result<Score, ControlError> {
        self.score_seeded(design, self.noise.1)
    }

    fn score_seeded(&self, design: Design, seed: u64) -> Result<Score, ControlError> {
        let mut plant = model_plant(self.model, self.leg, self.stepping)?;
        let r = run(
            &mut plant.leg,
            &mut plant.moments,
            design.stimulator(self.model, self.task)?.as_mut(),
            &self.task,
            &mut OnlineGoniometer::new(self.noise.0, seed),
            self.duration_s,
        )?;
        Ok(Score::of(&r, &self.task))
    }

    /// CMA-ES from the start gains (clamped into the ranges): the gains of the lowest cost.
    pub fn tune(
        &self,
        generations: usize,
        seed: u64,
        observer: &mut dyn Observer,
    ) -> Result<Design, ControlError> {
        // One evaluation up front: a model that cannot be controlled at all says why.
        self.rms(self.start)?;
        let config = CmaConfig {
            population: Some(8),
            max_evaluations: 8 * generations + 1,
            seed,
            ..Default::default()
        };
        let x0: Vec<f64> = self
            .start
            .params()
            .iter()
            .zip(&self.genes)
            .map(|(&x, g)| g.clamp(x))
            .collect();
        let out = minimise_cma(self, &config, Some(&x0), None, observer)
            .expect("no checkpoint, nothing to read or write");
        Ok(self.start.with_params(&out.best_x))
    }
}

/// [`Tuning::cost`] of a run's score, the run `duration_s` long.
pub fn cost_of(s: &Score, duration_s: f64) -> f64 {
    let overshoot = s.overshoot_pct.map_or(0.0, |o| (o - 5.0).max(0.0));
    let settling = s
        .settling_s
        .map_or(0.0, |t| (t.min(duration_s) - 1.5).max(0.0));
    s.rms_deg + W_OVERSHOOT * overshoot + W_SETTLING * settling
}

impl Problem for Tuning<'_> {
    fn genes(&self) -> &[Gene] {
        &self.genes
    }

    fn objective(&self, x: &[f64]) -> f64 {
        self.cost(self.start.with_params(x))
            .unwrap_or(f64::INFINITY)
    }
}
