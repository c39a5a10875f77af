//! Knee moments: the implementations the knee joint-torque plugin sums every step
//! (SPEC §2: `M_i = M_a + M_g + M_s + M_d`; gravity and inertia belong to the segment dynamics).
//!
//! Sign convention (SPEC §1): a positive moment extends the knee (increases `θ`).

pub mod activation;
pub mod fatigue;
pub mod friction;
pub mod fuzzy;
pub mod passive;
pub mod reference;
mod simple;
pub mod table;
pub mod tape;

pub use simple::{ConstantMoment, SpringDamper};

/// What a knee moment sees at one instant, in SI units (SPEC §1).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct KneeState {
    /// Simulated time (s).
    pub t: f64,
    /// Knee angle from the hanging vertical, extension positive (rad).
    pub theta: f64,
    /// Knee angular velocity (rad/s).
    pub omega: f64,
    /// Stimulation pulsewidth applied now (µs); 0 when unstimulated.
    pub pulsewidth_us: f64,
}

/// A moment about the knee axis. `moment` is pure, so integrators may evaluate it several
/// times per step (RK4); state such as muscle activation moves only in `advance`, once per step.
pub trait KneeMoment: Send {
    /// Short name, used for recordings and trajectory columns.
    fn name(&self) -> &str;
    /// Moment in Nm, extension positive.
    fn moment(&self, s: &KneeState) -> f64;
    /// Advances internal state over the step of length `dt` that starts at `s`.
    fn advance(&mut self, _s: &KneeState, _dt: f64) {}
    /// Internal state worth recording (e.g. muscle activation), as `(name, value)` pairs.
    fn internal_state(&self, _out: &mut Vec<(&'static str, f64)>) {}
    /// The muscle activation `a ∈ [0, 1]` now, for a moment that has one.
    fn activation(&self) -> Option<f64> {
        None
    }
    /// The muscle fitness `f ∈ [f_min, 1]` now, for a moment that tires ([`fatigue`]).
    fn fitness(&self) -> Option<f64> {
        None
    }
}

/// The moments acting on one knee; their sum is what the plugin applies.
#[derive(Default)]
pub struct MomentSet {
    moments: Vec<Box<dyn KneeMoment>>,
}

impl MomentSet {
    pub fn new(moments: Vec<Box<dyn KneeMoment>>) -> Self {
        Self { moments }
    }

    pub fn push(&mut self, m: Box<dyn KneeMoment>) {
        self.moments.push(m);
    }

    pub fn len(&self) -> usize {
        self.moments.len()
    }

    pub fn is_empty(&self) -> bool {
        self.moments.is_empty()
    }

    pub fn names(&self) -> Vec<String> {
        self.moments.iter().map(|m| m.name().to_string()).collect()
    }

    /// Sum of all moments (Nm).
    pub fn total(&self, s: &KneeState) -> f64 {
        self.moments.iter().map(|m| m.moment(s)).sum()
    }

    /// Each moment in order, written into `out` (cleared first).
    pub fn each(&self, s: &KneeState, out: &mut Vec<f64>) {
        out.clear();
        out.extend(self.moments.iter().map(|m| m.moment(s)));
    }

    /// Every moment's internal state, in order (cleared first).
    pub fn internal_state(&self, out: &mut Vec<(&'static str, f64)>) {
        out.clear();
        for m in &self.moments {
            m.internal_state(out);
        }
    }

    /// The first moment's muscle activation, if one has it.
    pub fn activation(&self) -> Option<f64> {
        self.moments.iter().find_map(|m| m.activation())
    }

    /// The first moment's muscle fitness, if one tires.
    pub fn fitness(&self) -> Option<f64> {
        self.moments.iter().find_map(|m| m.fitness())
    }

    pub fn advance(&mut self, s: &KneeState, dt: f64) {
        for m in &mut self.moments {
            m.advance(s, dt);
        }
    }
}
