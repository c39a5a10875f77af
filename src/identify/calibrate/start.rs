//! Where a calibration's fit starts: the probe is fitted locally, so it starts at the sensor
//! offset the trial's rest shows and, of the fitness the model expects and [`FITNESS_GRID`],
//! the one whose prediction fits the probe best.

use rayon::prelude::*;
use serde::Serialize;

use super::{CalibrateError, FITNESS_RANGE, OFFSET_RANGE_DEG, predict, search_stepping};
use crate::engine::LegModel;
use crate::formats::stimulation::PulseTrain;
use crate::identify::stage2::ActiveProblem;
use crate::identify::{TrialSeries, mse};
use crate::model::ModelFile;
use crate::model::subject::Subject;

/// The muscle's fitness and the sensor's offset (deg) a model expects of a trial before its
/// probe, where a calibration's search starts (beside [`FITNESS_GRID`]): for a trial on its own
/// ([`super::calibrate`]), a fresh muscle and the sensor zeroed on the trial's rest; for a
/// session's trial, where the session's stimulation and rests left the muscle, and the same
/// offset ([`crate::identify::session::calibrate`]). Each is taken to the range a
/// calibration searches.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Expected {
    pub fitness: f64,
    pub offset_deg: f64,
}

impl Expected {
    /// The state as the probe's genes start it, each inside its range.
    pub(super) fn genes(&self) -> [f64; 2] {
        [
            self.fitness.clamp(FITNESS_RANGE[0], FITNESS_RANGE[1]),
            self.offset_deg
                .clamp(OFFSET_RANGE_DEG[0], OFFSET_RANGE_DEG[1]),
        ]
    }
}

/// What a trial on its own lets a calibration expect: a fresh muscle (fitness 1), the sensor
/// zeroed on the trial's rest (its median before the first pulse, less the model's rest
/// angle), or read as it is without [`MIN_REST_SAMPLES`] there.
///
/// [`MIN_REST_SAMPLES`]: crate::identify::active_problem::MIN_REST_SAMPLES
pub fn fresh_at_rest(
    model: &ModelFile,
    trial: &TrialSeries,
    programme: &PulseTrain,
    (subject, leg): (&Subject, &LegModel),
) -> Expected {
    let rest = ActiveProblem::for_model(
        trial.clone(),
        programme.clone(),
        subject,
        leg.clone(),
        model,
    )
    .ok()
    .and_then(|p| Some(p.measured_rest_deg()? - p.rest.to_degrees()));
    Expected {
        fitness: 1.0,
        offset_deg: rest.unwrap_or(0.0),
    }
}

/// Fitnesses a probe's fit may start at, beside the expected one: the probe is fitted
/// locally, and from one start alone it can end in a worse optimum. On the real 2019-07-02
/// session (README, *Calibration*) a fresh start fitted the 20-, 23- and 26-min probes at
/// 2662 (its offset on the −15° bound), 1.33 and 1.46 deg² and from the grid's best at 32.5,
/// 0.53 and 0.58; the rests scored 3041, 11.4 and 7.06 against 25.6, 3.72 and 4.10.
pub const FITNESS_GRID: [f64; 8] = [0.1, 0.2, 0.3, 0.45, 0.6, 0.8, 1.0, 1.25];

/// `expected`'s sensor offset, and of `expected`'s fitness and [`FITNESS_GRID`] the one whose
/// prediction at that offset fits `problem`'s probe best, on the search step (`expected`'s on
/// a tie).
pub(super) fn best_start(
    problem: &ActiveProblem,
    model: &ModelFile,
    expected: Expected,
) -> Result<Expected, CalibrateError> {
    let [fitness, offset_deg] = expected.genes();
    let coarse = problem.with_stepping(search_stepping(model)?);
    let measured = &coarse.evaluator.trial.angle_deg;
    let tried: Vec<(f64, f64)> = std::iter::once(fitness)
        .chain(FITNESS_GRID)
        .collect::<Vec<f64>>()
        .into_par_iter()
        .map(|f| {
            let m =
                predict(&coarse, model, f, offset_deg).map_or(f64::INFINITY, |p| mse(measured, &p));
            (f, m)
        })
        .collect();
    let fitness = tried
        .into_iter()
        .reduce(|best, t| if t.1 < best.1 { t } else { best })
        .map_or(fitness, |(f, _)| f);
    Ok(Expected {
        fitness,
        offset_deg,
    })
}
