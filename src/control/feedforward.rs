//! Inverse-model feedforward: from the identified model, the pulsewidth that produces the
//! moment the reference trajectory needs. The equation of motion (SPEC §2.1) solved for the
//! active moment along the reference `r(t)`,
//! `M_a = I_k r̈ − M_g(r) − M_p(r, ṙ)`,
//! then the fuzzy active model inverted for its input at `(r, ṙ)`: the pulsewidth itself
//! (static model), or the activation `a*`, whose lag `τ ȧ = r(PW(t − δ)) − a` is undone as
//! `r(PW(t)) = a*(t + δ) + τ ȧ*(t + δ)` (`τ_d` for `τ` where `a*` falls) and the recruitment
//! curve inverted (SPEC §3.6).
//!
//! A model that tires (a session fit's `fatigue`, SPEC §4.5) predicts its muscle's fitness `f̂`
//! from the pulses delivered so far ([`FeedForward::delivered`]: the activation stage and the
//! fitness ODE run on the commands) and asks the muscle for `M_a / f̂`: the feedforward of a
//! fresh muscle under-stimulates a tired one. A calibrated feedforward
//! ([`FeedForward::calibrated`]) starts from the fitness a probe found and runs the probe's
//! pulses through the prediction first.

use crate::dynamics::RigidShankFoot;
use crate::formats::stimulation::{MAX_PULSEWIDTH_US, PULSE_RATE_HZ, PulseTrain};
use crate::model::ModelFile;
use crate::model::moments::activation::{Activation, DelayedLag};
use crate::model::moments::fatigue::Fatigue;
use crate::model::moments::fuzzy::FuzzyActive;
use crate::model::moments::passive::PassiveMoment;

use super::{ControlError, Task};

/// Time step of the reference's numerical derivatives (s).
const H: f64 = 1e-3;
/// Largest recruitment the inverse asks for: `r⁻¹` grows without bound towards 1.
const MAX_RECRUITMENT: f64 = 0.995;

/// Step of the fitness prediction between pulses (s).
const PREDICTION_DT: f64 = 1e-3;

/// The muscle's fitness predicted from the delivered pulses: the model's activation stage and
/// fatigue run on them.
struct FitnessPredictor {
    stage: Activation,
    fatigue: Fatigue,
    lag: DelayedLag,
    /// The last pulse (time, µs), held until the next.
    last: (f64, f64),
}

impl FitnessPredictor {
    /// The pulse `pw_us` at `t`: the last one held until now moves `fitness`.
    fn delivered(&mut self, fitness: &mut f64, t: f64, pw_us: f64) {
        let (mut from, held) = self.last;
        while from < t - 1e-12 {
            let h = PREDICTION_DT.min(t - from);
            *fitness = self.fatigue.advance(*fitness, self.lag.value(), h);
            self.lag.advance(from, self.stage.recruitment(held), h);
            from += h;
        }
        self.last = (t, pw_us);
    }
}

/// The feedforward pulsewidth of a task on an identified model.
pub struct FeedForward {
    body: RigidShankFoot,
    passive: PassiveMoment,
    active: FuzzyActive,
    task: Task,
    /// The muscle's fitness now: 1, or a calibration's; a model that tires predicts it.
    fitness: f64,
    /// For a model that tires: how its fitness follows the pulses delivered.
    predictor: Option<FitnessPredictor>,
}

impl FeedForward {
    pub fn new(model: &ModelFile, task: Task) -> Result<Self, ControlError> {
        let (body, passive, active) = super::complete_parts(model)?;
        let predictor = match (model.fatigue, active.stage()) {
            (Some(fatigue), Some(stage)) => Some(FitnessPredictor {
                stage: *stage,
                fatigue,
                lag: stage.lag(),
                last: (0.0, 0.0),
            }),
            _ => None,
        };
        Ok(Self {
            body: RigidShankFoot::new(body),
            passive,
            active,
            task,
            fitness: 1.0,
            predictor,
        })
    }

    /// The feedforward of a muscle calibrated by a probe just before the task: its fitness
    /// `fitness` at the probe's start, then the probe's pulses (ending at the task's t = 0)
    /// delivered.
    pub fn calibrated(
        model: &ModelFile,
        task: Task,
        fitness: f64,
        probe: &PulseTrain,
    ) -> Result<Self, ControlError> {
        let mut ff = Self::new(model, task)?;
        ff.fitness = fitness;
        let start = -probe.duration();
        if let Some(p) = &mut ff.predictor {
            p.last = (start, 0.0);
        }
        for (k, &pw) in probe.pulsewidths_us.iter().enumerate() {
            ff.delivered(start + k as f64 / PULSE_RATE_HZ, pw);
        }
        Ok(ff)
    }

    /// The pulse delivered at `t` (µs), which a model that tires predicts its fitness from.
    pub fn delivered(&mut self, t: f64, pw_us: f64) {
        if let Some(p) = &mut self.predictor {
            p.delivered(&mut self.fitness, t, pw_us);
        }
    }

    /// The predicted fitness of the muscle now (1 for a fresh muscle that does not tire).
    pub fn fitness(&self) -> f64 {
        self.fitness
    }

    /// The reference angle (rad) and its first two derivatives at `t`, by central differences.
    fn reference(&self, t: f64) -> [f64; 3] {
        let r = |t: f64| self.task.reference(t).to_radians();
        let (before, now, after) = (r(t - H), r(t), r(t + H));
        [
            now,
            (after - before) / (2.0 * H),
            (after - 2.0 * now + before) / (H * H),
        ]
    }

    /// `M_a = I_k r̈ − M_g(r) − M_p(r, ṙ)` (Nm, SPEC §2.1 solved for the active moment): what the
    /// muscle must add for the leg to follow the reference at `t`.
    pub fn needed_moment(&self, t: f64) -> f64 {
        let [r, rd, rdd] = self.reference(t);
        self.body.body.knee_inertia() * rdd
            - self.body.gravity_moment(r)
            - self.passive.eval_deg(r.to_degrees(), rd.to_degrees())
    }

    /// The fuzzy active model's input (activation, or pulsewidth for the static model) that
    /// gives the needed moment at `t`.
    fn input(&self, t: f64, hi: f64) -> f64 {
        let [r, rd, _] = self.reference(t);
        let (deg, rate) = (r.to_degrees(), rd.to_degrees());
        let staged = self.active.stage().is_some();
        let moment = |x: f64| {
            if staged && x <= 0.0 {
                0.0
            } else {
                self.active.eval_units(x, deg, rate)
            }
        };
        invert(moment, self.needed_moment(t) / self.fitness(), hi)
    }

    /// The feedforward pulsewidth (µs, within 0–500) for the pulse at `t`: what the middle of
    /// the 40 ms the pulse holds for needs (half a pulse interval ahead), plus the dead time.
    pub fn pulsewidth(&self, t: f64) -> f64 {
        let t = t + 0.5 / PULSE_RATE_HZ;
        match self.active.stage() {
            None => self.input(t, MAX_PULSEWIDTH_US),
            Some(stage) => {
                let ahead = t + stage.delay_s;
                let (a, before, after) = (
                    self.input(ahead, 1.0),
                    self.input(ahead - H, 1.0),
                    self.input(ahead + H, 1.0),
                );
                // The lag's inverse, `r = a + τ ȧ` (τ_d while `a` falls).
                let rate = (after - before) / (2.0 * H);
                let tau = if rate < 0.0 {
                    stage.deactivation()
                } else {
                    stage.time_constant_s
                };
                let recruitment = a + tau * rate;
                inverse_recruitment(stage, recruitment)
            }
        }
    }
}

/// The pulsewidth (µs, ≤ 500) whose recruitment is `u`: `PW_thr − PW_s ln(1 − u)`; 0 for u ≤ 0.
pub fn inverse_recruitment(stage: &Activation, u: f64) -> f64 {
    if u <= 0.0 {
        return 0.0;
    }
    let u = u.min(MAX_RECRUITMENT);
    (stage.threshold_us - stage.scale_us * (1.0 - u).ln()).min(MAX_PULSEWIDTH_US)
}

/// The input `x ∈ [0, hi]` at which `f(x) = target`: the first crossing from 0 upwards (100
/// intervals, then bisection), else the grid point nearest the target.
fn invert(f: impl Fn(f64) -> f64, target: f64, hi: f64) -> f64 {
    const N: usize = 100;
    let xs: Vec<f64> = (0..=N).map(|i| hi * i as f64 / N as f64).collect();
    let gaps: Vec<f64> = xs.iter().map(|&x| f(x) - target).collect();
    if gaps[0] >= 0.0 {
        return 0.0;
    }
    if let Some(i) = gaps.windows(2).position(|w| w[1] >= 0.0) {
        let (mut lo, mut up) = (xs[i], xs[i + 1]);
        for _ in 0..40 {
            let mid = 0.5 * (lo + up);
            if f(mid) - target >= 0.0 {
                up = mid;
            } else {
                lo = mid;
            }
        }
        return 0.5 * (lo + up);
    }
    let nearest = (0..=N)
        .min_by(|&a, &b| gaps[a].abs().total_cmp(&gaps[b].abs()))
        .expect("a grid");
    xs[nearest]
}
