//! Tuning a controller on the identified model (never on the plant it is evaluated on): CMA-ES
//! over the PID gains, minimising the tracking RMS of the task on the model, every candidate
//! run with the same goniometer noise (common random numbers, so the search is deterministic).

use crate::engine::{LegModel, Stepping};
use crate::model::ModelFile;
use crate::optim::{CmaConfig, Gene, Observer, Problem, minimise_cma};

use super::{ControlError, OnlineGoniometer, Pid, PidGains, Score, Task, model_plant, run};

/// The gains' search ranges: Kp, Ki (µs/deg, µs/(deg·s)), Kd (µs·s/deg), bias (µs).
const RANGES: [(f64, f64); 4] = [(0.0, 10.0), (0.0, 10.0), (0.0, 3.0), (0.0, 300.0)];

/// The tracking RMS of a task on the model, as a function of the gains.
pub struct Tuning<'a> {
    pub model: &'a ModelFile,
    pub leg: &'a LegModel,
    pub stepping: Stepping,
    pub task: Task,
    pub duration_s: f64,
    pub noise: (f64, u64),
    /// Where the search starts; its derivative filter constant is kept.
    pub start: PidGains,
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
        start: PidGains,
    ) -> Self {
        Self {
            model,
            leg,
            stepping,
            task,
            duration_s,
            noise,
            start,
            genes: RANGES.iter().map(|&(lo, hi)| Gene::real(lo, hi)).collect(),
        }
    }

    fn gains(&self, x: &[f64]) -> PidGains {
        PidGains {
            kp: x[0],
            ki: x[1],
            kd: x[2],
            bias_us: x[3],
            ..self.start
        }
    }

    /// The RMS (deg) of `gains` on the model.
    pub fn rms(&self, gains: PidGains) -> Result<f64, ControlError> {
        let mut plant = model_plant(self.model, self.leg, self.stepping)?;
        let r = run(
            &mut plant.leg,
            &mut plant.moments,
            &mut Pid::new(gains),
            &self.task,
            &mut OnlineGoniometer::new(self.noise.0, self.noise.1),
            self.duration_s,
        )?;
        Ok(Score::of(&r, &self.task).rms_deg)
    }

    /// CMA-ES from the start gains: the gains of the lowest RMS.
    pub fn tune(
        &self,
        generations: usize,
        seed: u64,
        observer: &mut dyn Observer,
    ) -> Result<PidGains, ControlError> {
        let start = self.start;
        // One evaluation up front: a model that cannot be controlled at all says why.
        self.rms(start)?;
        let config = CmaConfig {
            population: Some(8),
            max_evaluations: 8 * generations + 1,
            seed,
            ..Default::default()
        };
        let x0 = [start.kp, start.ki, start.kd, start.bias_us];
        let out = minimise_cma(self, &config, Some(&x0), None, observer)
            .expect("no checkpoint, nothing to read or write");
        Ok(self.gains(&out.best_x))
    }
}

impl Problem for Tuning<'_> {
    fn genes(&self) -> &[Gene] {
        &self.genes
    }

    fn objective(&self, x: &[f64]) -> f64 {
        self.rms(self.gains(x)).unwrap_or(f64::INFINITY)
    }
}
