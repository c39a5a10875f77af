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
