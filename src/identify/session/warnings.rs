//! What a session fit's user must be told: the warnings `fit session`, `validate --session`
//! and Python's `score_session` print beside the scores.

use crate::model::ModelFile;

/// How far above their noise floor
/// ([`crate::model::SessionRecord::fitting_noise_floor`]) the fitting trials may score on
/// average before a fit is told it may have stopped in a worse optimum.
/// Over the six noise seeds of the default synthetic session (σ = 1°) the default fits score
/// 12 % and 15 % above theirs on seeds 3 and 2 and predict the held-out 24-min trial at 1.30
/// and 1.27 deg²; 23–60 % above on seeds 4, 1, 6 and 5, at 1.98, 1.40, 3.31 and 4.31, where
/// `--restarts 3` takes seeds 4, 5 and 6 to 1.05, 1.41 and 2.35 (README: over noise seeds).
pub const NOISE_EXCESS: f64 = 0.20;

/// What a user of `model`, a session fit's, must be told, one sentence each: the session had
/// neither a fitting pendulum test nor a free swing (stage 1 did not run: the body is the
/// nominal one), the refinement costs stage 1's trial more than it may
/// ([`crate::identify::muscle::refinement_warning`]), the fitting trials score more than
/// [`NOISE_EXCESS`] above their noise floor, the session does not pin the muscle's fatigue (so
/// the fitness it predicts for later trials is not identified). Empty for other models.
pub fn warnings(model: &ModelFile) -> Vec<String> {
    let Some(record) = &model.session else {
        return Vec::new();
    };
    let mut warnings = Vec::new();
    if model.stage1.is_none() {
        warnings.push(format!(
            "the session has no fitting pendulum test and no fitting FES trial ends with a free swing of {} s: the body is the subject's nominal one (not identified) and the passive moment only what the FES trials show; check the scores",
            crate::identify::free_swing::MIN_SWING_S
        ));
    }
    warnings.extend(crate::identify::muscle::refinement_warning(model));
    let (mse, floor) = (record.fitting_mse(), record.fitting_noise_floor());
    if let Some(floor) = floor.filter(|&f| mse > (1.0 + NOISE_EXCESS) * f) {
        warnings.push(format!(
            "the fitting trials score {mse:.3} deg² on average against a noise floor of {} deg² (their sensor's white noise, estimated from their own samples): more than {:.0} % above it is the model's error, or the sensor's correlated error (an IMU's filtered angle has almost no white noise). A fit can stop in a worse optimum, which `--restarts 3` may leave (README: over noise seeds); if it does not, the model lacks something these trials show",
            crate::identify::noise_floor::text(floor),
            100.0 * NOISE_EXCESS
        ));
    }
    let unpinned = record.unpinned_fatigue();
    if !unpinned.is_empty() {
        let prior = if record.fatigue_prior.is_empty() {
            String::new()
        } else {
            let c = crate::identify::muscle::fatigue_prior::CENTRE;
            format!(
                " (the fit drew {} towards a physiological prior: f_min {}, T_fat {} s, T_rec {} s, each within a factor e)",
                record.fatigue_prior.join(", "),
                c.min_fitness,
                c.fatigue_time_s,
                c.recovery_time_s
            )
        };
        warnings.push(format!(
            "the session does not pin the muscle's fatigue ({}): its fitting trials show too little of the muscle tiring and recovering, so the fitness the model predicts for later trials is not identified{prior}; fit a long continuous trial too, after a second rest of another length (README: what a session must hold), and score later trials with `validate --calibrate S`",
            unpinned.join(", ")
        ));
    }
    warnings
}
