//! The calls a knee's moments received along one run, in order, and whether another set of
//! moments answers them the same. A run is a deterministic function of the moments' answers:
//! a set that gives the same sum, bit for bit, at every state the run asked about (its
//! internal state advanced as the run advanced it) drives the same run, without simulating
//! it. Identification uses this to skip the Jacobian columns of genes a trial never reaches.

use std::sync::{Arc, Mutex, PoisonError};

use super::{KneeMoment, KneeState, MomentSet};

/// One call of a run on its moments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Call {
    /// `moment(state)` answered with this sum (Nm).
    Moment(KneeState, f64),
    /// `advance(state, dt)`.
    Advance(KneeState, f64),
}

/// The calls of one run, shared between the [`Taped`] moment that records them and whoever
/// reads them once the run is over.
pub type Tape = Arc<Mutex<Vec<Call>>>;

/// A moment set that answers as `inner` does and records every call on `tape`. Alone in a
/// [`MomentSet`], it drives the run bit for bit as `inner` would (the set's sum of one term
/// is that term).
pub struct Taped {
    inner: MomentSet,
    tape: Tape,
}

impl Taped {
    /// `moments` taped: the set to run in their place, and the tape their calls go on.
    pub fn around(moments: MomentSet) -> (MomentSet, Tape) {
        let tape = Tape::default();
        let taped = Self {
            inner: moments,
            tape: tape.clone(),
        };
        (MomentSet::new(vec![Box::new(taped)]), tape)
    }

    fn record(&self, call: Call) {
        self.tape
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .push(call);
    }
}

impl KneeMoment for Taped {
    fn name(&self) -> &str {
        "taped"
    }

    fn moment(&self, s: &KneeState) -> f64 {
        let m = self.inner.total(s);
        self.record(Call::Moment(*s, m));
        m
    }

    fn advance(&mut self, s: &KneeState, dt: f64) {
        self.record(Call::Advance(*s, dt));
        self.inner.advance(s, dt);
    }

    fn internal_state(&self, out: &mut Vec<(&'static str, f64)>) {
        for m in &self.inner.moments {
            m.internal_state(out);
        }
    }

    fn activation(&self) -> Option<f64> {
        self.inner.activation()
    }

    fn fitness(&self) -> Option<f64> {
        self.inner.fitness()
    }
}

/// The calls on `tape` so far, taken off it.
pub fn take(tape: &Tape) -> Vec<Call> {
    std::mem::take(&mut *tape.lock().unwrap_or_else(PoisonError::into_inner))
}

impl MomentSet {
    /// Whether these moments, from their state now, answer every call of `calls` with the
    /// same sum bit for bit (advancing as the run did): then they drive the same run.
    pub fn replays(&mut self, calls: &[Call]) -> bool {
        for call in calls {
            match *call {
                Call::Moment(s, m) => {
                    if self.total(&s).to_bits() != m.to_bits() {
                        return false;
                    }
                }
                Call::Advance(s, dt) => self.advance(&s, dt),
            }
        }
        true
    }
}
