//! Tuning a controller on the identified model (never on the plant it is evaluated on): CMA-ES
//! over the controller's gains, minimising the tracking RMS of the task on the model, every
//! candidate run with the same goniometer noise (common random numbers, so the search is
//! deterministic).

use crate::engine::{LegModel, Stepping};
use crate::model::ModelFile;
use crate::optim::{CmaConfig, Gene, Observer, Problem, minimise_cma};

use super::{ControlError, Design, OnlineGoniometer, Score, Task, model_plant, run};

/// The tracking RMS of a task on the model, as a function of the gains.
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

    /// The RMS (deg) of `design` on the model.
    pub fn rms(&self, design: Design) -> Result<f64, ControlError> {
        let mut plant = model_plant(self.model, self.leg, self.stepping)?;
        let r = run(
            &mut plant.leg,
            &mut plant.moments,
            design.stimulator(self.model, self.task)?.as_mut(),
            &self.task,
            &mut OnlineGoniometer::new(self.noise.0, self.noise.1),
            self.duration_s,
        )?;
        Ok(Score::of(&r, &self.task).rms_deg)
    }

    /// CMA-ES from the start gains (clamped into the ranges): the gains of the lowest RMS.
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

impl Problem for Tuning<'_> {
    fn genes(&self) -> &[Gene] {
        &self.genes
    }

    fn objective(&self, x: &[f64]) -> f64 {
        self.rms(self.start.with_params(x)).unwrap_or(f64::INFINITY)
    }
}
