//! Muscle activation dynamics (SPEC §3.6 for the fuzzy active model, §4.2 for the reference
//! plant): recruitment `r(PW)` (Ding 2007), a dead time `δ` and a first-order lag,
//! `τ ȧ = r(PW(t − δ)) − a`, with its own time constant `τ_d` while `a` falls (project
//! extension: a muscle relaxes more slowly than it activates, as the calcium it released is
//! taken back up; Zajac 1989, Winters 1995). The lag is integrated exactly over each step's
//! piecewise-constant input, including a switch of the delayed input inside the step (under
//! one input `a` approaches it without crossing, so one time constant holds for the piece),
//! so that the state is a smooth function of `δ` (an optimiser can take its gradient).

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

/// Recruitment `r(PW) = 1 − exp(−(PW − PW_thr)/PW_s)` above the threshold, else 0 (Ding 2007;
/// SPEC §4.2): the fraction of the muscle a pulse of `pw_us` recruits.
pub fn recruitment(pw_us: f64, threshold_us: f64, scale_us: f64) -> f64 {
    if pw_us <= threshold_us {
        0.0
    } else {
        1.0 - (-(pw_us - threshold_us) / scale_us).exp()
    }
}

/// Parameters of the activation stage in front of the fuzzy active model (a model file's
/// `activation` part; SPEC §3.6). The fuzzy system then reads the activation `a ∈ [0, 1]`
/// instead of the pulsewidth: recruitment before the lag, as the muscle does it, so that the
/// map onto the moment is close to linear in `a` and extrapolates to stronger pulses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Activation {
    /// `τ` (s), while the activation rises.
    pub time_constant_s: f64,
    /// `τ_d` (s), while it falls; absent, `τ` (SPEC §3.6's one lag, the papers' and the
    /// reference plant's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deactivation_time_constant_s: Option<f64>,
    /// `δ` (s)
    pub delay_s: f64,
    /// Recruitment threshold `PW_thr` (µs).
    pub threshold_us: f64,
    /// Recruitment scale `PW_s` (µs).
    pub scale_us: f64,
}

impl Activation {
    /// The lag, starting at rest (`a = 0`).
    pub fn lag(&self) -> DelayedLag {
        DelayedLag::new([self.time_constant_s, self.deactivation()], self.delay_s)
    }

    /// `τ_d` (s): the lag's time constant while the activation falls.
    pub fn deactivation(&self) -> f64 {
        self.deactivation_time_constant_s
            .unwrap_or(self.time_constant_s)
    }

    /// `r(PW)` of this stage.
    pub fn recruitment(&self, pw_us: f64) -> f64 {
        recruitment(pw_us, self.threshold_us, self.scale_us)
    }

    /// `τ > 0`, `τ_d > 0`, `δ ≥ 0`, `PW_thr ≥ 0`, `PW_s > 0`, all finite.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.threshold_us.is_finite() && self.threshold_us >= 0.0) {
            return Err(format!(
                "threshold_us must be >= 0, got {}",
                self.threshold_us
            ));
        }
        if !(self.scale_us.is_finite() && self.scale_us > 0.0) {
            return Err(format!("scale_us must be positive, got {}", self.scale_us));
        }
        if !(self.time_constant_s.is_finite() && self.time_constant_s > 0.0) {
            return Err(format!(
                "time_constant_s must be positive, got {}",
                self.time_constant_s
            ));
        }
        if let Some(d) = self
            .deactivation_time_constant_s
            .filter(|d| !(d.is_finite() && *d > 0.0))
        {
            return Err(format!(
                "deactivation_time_constant_s must be positive, got {d}"
            ));
        }
        if !(self.delay_s.is_finite() && self.delay_s >= 0.0) {
            return Err(format!("delay_s must be >= 0, got {}", self.delay_s));
        }
        Ok(())
    }
}

/// Slack when comparing step boundaries with switch times (s).
const EPS: f64 = 1e-12;

/// `τ u̇ = x(t − δ) − u` (`τ_d` for `τ` while `u` falls) with its input history: the pieces of
/// `x` (start time, value) back to the delay. The input is 0 before the first piece.
#[derive(Debug, Clone, PartialEq)]
pub struct DelayedLag {
    /// `[τ, τ_d]`.
    tau: [f64; 2],
    delay: f64,
    state: f64,
    pieces: VecDeque<(f64, f64)>,
    /// `(h, [e^(−h/τ), e^(−h/τ_d)])` of the last whole-step decay, reused while the step does
    /// not change.
    decay: (f64, [f64; 2]),
}

impl DelayedLag {
    /// The lag of time constants `[τ, τ_d]` (rising, falling) and dead time `delay`, at rest.
    pub fn new(tau: [f64; 2], delay: f64) -> Self {
        Self {
            tau,
            delay,
            state: 0.0,
            pieces: VecDeque::with_capacity(8),
            decay: (f64::NAN, [f64::NAN; 2]),
        }
    }

    /// The lag's output `u`.
    pub fn value(&self) -> f64 {
        self.state
    }

    fn decay(&mut self, h: f64, falling: bool) -> f64 {
        if h != self.decay.0 {
            self.decay = (h, self.tau.map(|tau| (-h / tau).exp()));
        }
        self.decay.1[usize::from(falling)]
    }

    /// Input `x` holds from `t` for `dt`: advances `u` over `[t, t + dt]`, its input delayed by δ.
    pub fn advance(&mut self, t: f64, x: f64, dt: f64) {
        if self.pieces.back().is_none_or(|&(_, v)| v != x) {
            self.pieces.push_back((t, x));
        }
        let (mut from, to) = (t, t + dt);
        // Pieces that ended (delayed) before this step are no longer needed.
        while self.pieces.len() > 1 && self.pieces[1].0 + self.delay <= from + EPS {
            self.pieces.pop_front();
        }
        let mut u = self.state;
        while from < to - EPS {
            // The delayed input in force at `from`, and when it next changes.
            let next = self
                .pieces
                .iter()
                .position(|&(start, _)| start + self.delay > from + EPS);
            let value = match next {
                Some(0) => 0.0,
                Some(i) => self.pieces[i - 1].1,
                None => self.pieces.back().map_or(0.0, |p| p.1),
            };
            let until = next.map_or(f64::INFINITY, |i| self.pieces[i].0 + self.delay);
            let end = until.min(to);
            let falling = value < u;
            let e = if end >= to - EPS && from == t {
                self.decay(dt, falling)
            } else {
                (-(end - from) / self.tau[usize::from(falling)]).exp()
            };
            u = value + (u - value) * e;
            from = end;
        }
        self.state = u;
    }
}
