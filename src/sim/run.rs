//! The one step loop: every knee-driven world — one leg of any backend, a fit's batch of
//! candidate legs in one rapier world, a limb scene — is stepped by [`run`], with one
//! stimulation interface ([`Stimulation`], which reads the state a sensor would), one place
//! where observers watch ([`Observer`]: trajectories, a fit's sampler), and one failure policy
//! ([`Diverged`]): a state or moment that is not finite ends the run there, and nothing past it
//! is observed.

use crate::dynamics::KneePlant;
#[cfg(feature = "tool")]
use crate::engine::LegBatch;
use crate::model::moments::{KneeState, MomentSet};

/// Why a run ended before its end: every loop (a fit's candidate, `simulate`, `export`,
/// `control`, a limb scene) stops at the first of these and writes nothing past it.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Diverged {
    /// The state left the physical range: angle or velocity not finite, or beyond ±360°.
    #[error("simulation diverged at t = {t:.3} s (knee angle {theta_deg} deg)")]
    State { t: f64, theta_deg: f64 },
    /// A knee moment was not finite (NaN or ∞) in the step from `t`.
    #[error(
        "simulation failed at t = {t:.3} s: a knee moment is not finite (knee angle {theta_deg:.2} deg); the run ends there"
    )]
    Moment { t: f64, theta_deg: f64 },
}

/// A world of knees that [`run`] steps.
pub trait KneeWorld {
    /// Knees in the world.
    fn knees(&self) -> usize;
    /// Knee `i`'s time, angle and velocity now (the pulsewidth is the loop's to fill).
    fn state(&self, i: usize) -> KneeState;
    /// One step of every knee from its state now, knee `i` under `pulsewidths[i]` (µs); the
    /// moments' internal states advance. `true` if a knee's moment was not finite so far
    /// ([`KneeWorld::failure`] tells which).
    fn step(&mut self, pulsewidths: &[f64]) -> bool;
    /// Knee `i`'s moment was not finite in a step so far: [`Diverged::Moment`] at the start
    /// of the last step.
    fn failure(&self, i: usize) -> Option<Diverged>;
    /// Whether the knees are separate runs that only share the stepping (a fit's batch of
    /// candidate legs): a failure then ends its own knee's run only. Otherwise the knees move
    /// one body and the first failure ends the run of all of them.
    fn independent(&self) -> bool {
        false
    }
}

/// What stimulates the knees: asked at the start of every step, and at the last step boundary.
pub trait Stimulation<W: ?Sized> {
    /// Pulsewidth (µs) for knee `i` during step `k`, which starts in state `s` (what a sensor
    /// on the knee would read); `k` = the run's step count at its last boundary.
    fn pulsewidth(&mut self, world: &W, i: usize, k: usize, s: &KneeState) -> f64;
}

/// Watches a run: every knee at every step boundary until its run ends.
pub trait Observer<W: ?Sized> {
    /// Knee `i` at step boundary `k` (0 to the step count) in state `s`, with the pulsewidth
    /// of the step that starts there.
    fn observe(&mut self, world: &W, i: usize, k: usize, s: &KneeState);
}

/// No stimulation: 0 µs throughout (a pendulum test).
pub struct Unstimulated;

impl<W: ?Sized> Stimulation<W> for Unstimulated {
    fn pulsewidth(&mut self, _: &W, _: usize, _: usize, _: &KneeState) -> f64 {
        0.0
    }
}

/// A programme of time: the pulsewidth at the state's time `s.t`, the same for every knee.
pub struct ByTime<'a>(pub &'a dyn Fn(f64) -> f64);

impl<W: ?Sized> Stimulation<W> for ByTime<'_> {
    fn pulsewidth(&mut self, _: &W, _: usize, _: usize, s: &KneeState) -> f64 {
        (self.0)(s.t)
    }
}

/// Watches nothing.
impl<W: ?Sized> Observer<W> for () {
    fn observe(&mut self, _: &W, _: usize, _: usize, _: &KneeState) {}
}

/// A moment was not finite in the step from `s`.
pub fn moment_failure(s: &KneeState) -> Diverged {
    Diverged::Moment {
        t: s.t,
        theta_deg: s.theta.to_degrees(),
    }
}

/// A finite state within ±360°, else where the run diverged.
fn check(s: &KneeState) -> Result<(), Diverged> {
    if s.theta.is_finite() && s.omega.is_finite() && s.theta.abs() < std::f64::consts::TAU {
        Ok(())
    } else {
        Err(Diverged::State {
            t: s.t,
            theta_deg: s.theta.to_degrees(),
        })
    }
}

/// Runs `world` for `steps` steps: at every boundary each knee's state is checked
/// ([`Diverged::State`]), stimulated and observed, then the world steps; a knee whose moment
/// was not finite in the step ends with [`Diverged::Moment`]. One outcome per knee; the loop
/// stops early once every run has ended.
pub fn run<W, S, O>(
    world: &mut W,
    stimulation: &mut S,
    observer: &mut O,
    steps: usize,
) -> Vec<Result<(), Diverged>>
where
    W: KneeWorld + ?Sized,
    S: Stimulation<W> + ?Sized,
    O: Observer<W> + ?Sized,
{
    let n = world.knees();
    let independent = world.independent();
    let mut outcome: Vec<Result<(), Diverged>> = vec![Ok(()); n];
    let mut live = n;
    // Ends knee `i`'s run (every knee's, in a world that is not independent); how many ended.
    let end = |outcome: &mut [Result<(), Diverged>], i: usize, e: Diverged| {
        let ended = if independent {
            &mut outcome[i..=i]
        } else {
            outcome
        };
        let mut count = 0;
        for o in ended.iter_mut().filter(|o| o.is_ok()) {
            *o = Err(e);
            count += 1;
        }
        count
    };
    let mut pulsewidths = vec![0.0; n];
    for k in 0..=steps {
        for i in 0..n {
            let s = world.state(i);
            if outcome[i].is_ok() {
                match check(&s) {
                    Ok(()) => {
                        let s = KneeState {
                            pulsewidth_us: stimulation.pulsewidth(world, i, k, &s),
                            ..s
                        };
                        observer.observe(world, i, k, &s);
                        pulsewidths[i] = s.pulsewidth_us;
                    }
                    Err(e) => live -= end(&mut outcome, i, e),
                }
            }
        }
        if k == steps || live == 0 {
            break;
        }
        if !world.step(&pulsewidths) {
            continue;
        }
        for i in 0..n {
            if let (Ok(()), Some(e)) = (&outcome[i], world.failure(i)) {
                live -= end(&mut outcome, i, e);
            }
        }
    }
    outcome
}

/// One knee plant of any backend with its moments: the world of `simulate`, `control` and a
/// fit's RK4 candidates.
pub struct Leg<'a> {
    pub plant: &'a mut dyn KneePlant,
    pub moments: &'a mut MomentSet,
    failure: Option<Diverged>,
}

impl<'a> Leg<'a> {
    pub fn new(plant: &'a mut dyn KneePlant, moments: &'a mut MomentSet) -> Self {
        Self {
            plant,
            moments,
            failure: None,
        }
    }

    /// [`run`] on this one knee.
    pub fn run<S, O>(
        &mut self,
        stimulation: &mut S,
        observer: &mut O,
        steps: usize,
    ) -> Result<(), Diverged>
    where
        S: Stimulation<Self> + ?Sized,
        O: Observer<Self> + ?Sized,
    {
        run(self, stimulation, observer, steps).remove(0)
    }
}

impl KneeWorld for Leg<'_> {
    fn knees(&self) -> usize {
        1
    }

    fn state(&self, _: usize) -> KneeState {
        self.plant.state()
    }

    fn step(&mut self, pulsewidths: &[f64]) -> bool {
        let s = KneeState {
            pulsewidth_us: pulsewidths[0],
            ..self.plant.state()
        };
        if !self.plant.step(self.moments, &s) {
            self.failure = Some(moment_failure(&s));
            return true;
        }
        self.moments.advance(&s, self.plant.dt());
        false
    }

    fn failure(&self, _: usize) -> Option<Diverged> {
        self.failure
    }
}

#[cfg(feature = "tool")]
impl KneeWorld for LegBatch {
    fn knees(&self) -> usize {
        self.len()
    }

    fn state(&self, i: usize) -> KneeState {
        LegBatch::state(self, i)
    }

    fn step(&mut self, pulsewidths: &[f64]) -> bool {
        LegBatch::step(self, pulsewidths);
        (0..self.len()).any(|i| self.failed(i))
    }

    fn failure(&self, i: usize) -> Option<Diverged> {
        self.failed(i).then(|| moment_failure(&self.last_start(i)))
    }

    fn independent(&self) -> bool {
        true
    }
}
