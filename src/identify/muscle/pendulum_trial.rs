//! The pendulum trial a refined passive model keeps fitting.

use crate::identify::active_problem::Stage2Error;
use crate::identify::{Evaluator, TrialSeries};
use crate::model::Stage2Settings;
use crate::model::subject::Subject;

/// The pendulum trial a refined passive model must keep fitting.
#[derive(Clone)]
pub struct PendulumTrial {
    pub evaluator: Evaluator,
    /// The release angle to start from (deg), e.g. stage 1's identified one.
    pub release_deg: f64,
}

impl PendulumTrial {
    /// Stage 1's own pendulum trial, read back (with `options`) from the file that `stage1`'s
    /// record names: what a refined passive model keeps fitting when no other trial is given.
    pub fn stage1_trial(
        stage1: &crate::model::ModelFile,
        options: &crate::formats::import::ImportOptions,
    ) -> Result<(crate::formats::trial::Trial, std::path::PathBuf), Stage2Error> {
        let data = stage1
            .stage1
            .as_ref()
            .map(|f| std::path::PathBuf::from(&f.data));
        match data {
            Some(p) if p.is_file() => Ok((crate::formats::import::load_trial(&p, options)?, p)),
            Some(p) => Err(Stage2Error::NoStage1Data(p.display().to_string())),
            None => Err(Stage2Error::NoPendulum),
        }
    }

    /// The pendulum trial `trial` (read from `source`, if from a file) for refining `stage1`'s
    /// passive model: released from stage 1's identified angle when it is stage 1's own
    /// trial (`stage1.stage1.data` names the same file), else from its first sample.
    pub fn for_model(
        trial: TrialSeries,
        source: Option<&std::path::Path>,
        stage1: &crate::model::ModelFile,
        subject: &Subject,
        leg: &crate::engine::LegModel,
        settings: &Stage2Settings,
    ) -> Result<Self, crate::engine::UrdfError> {
        let same = |a: &std::path::Path, b: &std::path::Path| matches!((a.canonicalize(), b.canonicalize()), (Ok(x), Ok(y)) if x == y);
        let release_deg = match (&stage1.stage1, source) {
            (Some(f), Some(path)) if same(std::path::Path::new(&f.data), path) => f.release_deg,
            _ => trial.angle_deg[0],
        };
        let evaluator = Evaluator::new(
            trial,
            subject,
            leg.clone(),
            crate::sim::Backend::Rapier,
            settings.stepping(),
        )?;
        Ok(Self {
            evaluator,
            release_deg,
        })
    }
}
