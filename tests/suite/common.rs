//! Helpers shared by the integration tests.

use fesknee::optim::{GenerationStats, Observer};

/// Interrupts a run (as Ctrl-C does) once `after` generations have been reported.
pub struct StopAfter {
    pub seen: usize,
    pub after: usize,
}

impl Observer for StopAfter {
    fn observe(&mut self, _: &GenerationStats) {
        self.seen += 1;
    }
    fn interrupted(&self) -> bool {
        self.seen >= self.after
    }
}

/// A spring `−2 θ` Nm until `t_fail` (s), NaN after: a moment that fails mid-run.
pub struct FailsAt(pub f64);

impl fesknee::model::moments::KneeMoment for FailsAt {
    fn name(&self) -> &str {
        "fails"
    }
    fn moment(&self, s: &fesknee::model::moments::KneeState) -> f64 {
        if s.t > self.0 {
            f64::NAN
        } else {
            -2.0 * s.theta
        }
    }
}

/// A complete model of the default subject, as `fit active` writes one: regular fuzzy parts
/// (grid125) whose active moment rises with the activation, and an activation stage.
pub fn complete_model() -> fesknee::model::ModelFile {
    use fesknee::model::moments::activation::Activation;
    use fesknee::model::moments::fuzzy::{ActiveModel, MfShape, PassiveModel, RuleBase};
    let s1 = fesknee::model::subject::Subject::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/subjects/s1.toml"
    )))
    .unwrap();
    fesknee::model::ModelFile {
        subject: s1.name.clone(),
        segments: Some(s1.segments.clone()),
        body: Some(s1.body()),
        passive: Some(PassiveModel::regular(
            MfShape::Tri,
            1.0 / 70.0,
            1.0 / 300.0,
            3.0,
            0.9,
        )),
        active: Some(ActiveModel::regular(
            RuleBase::Grid125,
            [1.0, 1.0 / 90.0, 1.0 / 300.0, 20.0],
            0.9,
            |t| t[0],
        )),
        activation: Some(Activation {
            time_constant_s: 0.3,
            deactivation_time_constant_s: None,
            delay_s: 0.05,
            threshold_us: 130.0,
            scale_us: 200.0,
        }),
        ..Default::default()
    }
}
