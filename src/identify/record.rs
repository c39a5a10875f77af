//! What identification writes into a model file's fit records beside the fit itself: the
//! physics its settings run at, and its optimiser's history as the record keeps it.

use crate::engine::Stepping;
use crate::model::{Generation, Stage1Settings, Stage2Settings};
use crate::optim::GenerationStats;

impl Stage1Settings {
    /// The accurate step the fit is scored at.
    pub fn stepping(&self) -> Stepping {
        Stepping {
            dt: self.dt_s,
            substeps: self.substeps,
        }
    }
}

impl Stage2Settings {
    /// The accurate step the fit is scored at.
    pub fn stepping(&self) -> Stepping {
        Stepping {
            dt: self.dt_s,
            substeps: self.substeps,
        }
    }

    /// The coarse step of the start's simulations and the smooth form's first iterations.
    pub fn search_stepping(&self) -> Stepping {
        Stepping {
            dt: self.search_dt_s,
            substeps: self.substeps,
        }
    }
}

/// An optimiser's history as a fit record keeps it: non-finite values (no candidate
/// simulated) as `None`.
pub fn history(stats: &[GenerationStats]) -> Vec<Generation> {
    let finite = |v: f64| v.is_finite().then_some(v);
    stats
        .iter()
        .map(|g| Generation {
            generation: g.generation,
            evaluations: g.evaluations,
            best: finite(g.best),
            mean: finite(g.mean),
            worst: finite(g.worst),
            best_ever: finite(g.best_ever),
            front_size: g.front_size,
            hypervolume: g.hypervolume,
        })
        .collect()
}
