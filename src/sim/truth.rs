//! The truth subject's reference plant (SPEC §4.1–4.2) as the experiments, scenes and
//! controllers simulate it: its knee moments, its rest angle, and the stepping it runs with.

use crate::dynamics::RigidShankFoot;
use crate::engine::Stepping;
use crate::model::moments::MomentSet;
use crate::model::moments::reference::{ActiveReference, PassiveReference};
use crate::model::subject::Subject;

/// The physics the experiments run with: rapier at 1 ms, 4 substeps (SPEC §2.3).
pub const STEPPING: Stepping = Stepping {
    dt: 0.001,
    substeps: 4,
};

/// Why a subject's reference plant cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TruthError {
    #[error(
        "subject `{subject}` has no [{table}] table: experiments need the reference plant (SPEC §4)"
    )]
    NoReference {
        subject: String,
        table: &'static str,
    },
    #[error("no passive equilibrium between −60° and 80°")]
    NoRest,
}

fn passive(subject: &Subject) -> Result<PassiveReference, TruthError> {
    subject
        .passive_reference
        .ok_or_else(|| TruthError::NoReference {
            subject: subject.name.clone(),
            table: "passive_reference",
        })
}

/// Angle (rad) where gravity and the reference passive moment balance at rest (SPEC §2.1,
/// §4.1): the leg's rest angle nearest hanging.
pub fn passive_equilibrium(subject: &Subject) -> Result<f64, TruthError> {
    let p = passive(subject)?;
    RigidShankFoot::new(subject.body())
        .rest_angle(|theta| p.total(theta, 0.0), 0.0)
        .ok_or(TruthError::NoRest)
}

/// The reference plant's moments for `subject` (passive, plus active when stimulated).
pub fn reference_moments(subject: &Subject, stimulated: bool) -> Result<MomentSet, TruthError> {
    let mut m = MomentSet::new(vec![Box::new(passive(subject)?)]);
    if stimulated {
        m.push(Box::new(active(subject)?.plant()));
    }
    Ok(m)
}

/// The reference plant's moments under stimulation, its muscle's fitness starting at
/// `fitness` (SPEC §4.5; a fitness that stays at 1 unless the subject's muscle tires).
pub fn tiring_moments(subject: &Subject, fitness: f64) -> Result<MomentSet, TruthError> {
    Ok(MomentSet::new(vec![
        Box::new(passive(subject)?),
        Box::new(active(subject)?.plant_with_fitness(fitness)),
    ]))
}

fn active(subject: &Subject) -> Result<ActiveReference, TruthError> {
    subject
        .active_reference
        .ok_or_else(|| TruthError::NoReference {
            subject: subject.name.clone(),
            table: "active_reference",
        })
}
