//! The stimulation a session delivered, in time order (SPEC §4.5): what carries the muscle's
//! fitness from one trial to the next. The activation depends only on the stimulation (SPEC
//! §3.6), not on the leg's motion, so the fitness at each trial's start follows from the
//! programmes and the rests between them without simulating the leg.

use crate::formats::session::Session;
use crate::formats::stimulation::PulseTrain;
use crate::model::moments::activation::Activation;
use crate::model::moments::fatigue::Fatigue;

/// One entry: a trial or a history of stimulation.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// Seconds from the session's start.
    pub start_s: f64,
    pub duration_s: f64,
    /// `None`: not stimulated (a pendulum test).
    pub programme: Option<PulseTrain>,
}

/// The session's entries in time order, not overlapping.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Schedule {
    pub entries: Vec<Entry>,
}

impl Schedule {
    /// Every trial of `session`, in its order.
    pub fn of(session: &Session) -> Self {
        Self {
            entries: session
                .trials
                .iter()
                .map(|t| Entry {
                    start_s: t.start_s,
                    duration_s: t.duration_s(),
                    programme: t.programme.clone(),
                })
                .collect(),
        }
    }

    /// The fitness at the start of each entry: 1 at the session's start; during an entry the
    /// activation of `stage` under its programme, stepped at `dt` from rest as a simulation
    /// steps it (the pulse in force at each step's start), moves the fitness step by step
    /// ([`Fatigue::advance`]); between entries the muscle rests ([`Fatigue::recover`]).
    pub fn fitness_at_starts(&self, stage: &Activation, fatigue: &Fatigue, dt: f64) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.entries.len());
        self.walk((stage, fatigue), dt, |_, _, _| {}, |_, f| out.push(f));
        out
    }

    /// The fitness during entry `entry` at its times `times` (s from its start), as
    /// [`Schedule::fitness_at_starts`] walks it (the fitness at each step's start).
    pub fn fitness_during(
        &self,
        entry: usize,
        times: &[f64],
        (stage, fatigue): (&Activation, &Fatigue),
        dt: f64,
    ) -> Vec<f64> {
        let mut out = Vec::with_capacity(times.len());
        let mut next = 0;
        self.walk(
            (stage, fatigue),
            dt,
            |e, t, f| {
                while e == entry && next < times.len() && times[next] < t + dt {
                    out.push(f);
                    next += 1;
                }
            },
            |_, _| {},
        );
        if out.is_empty() {
            // Not stimulated: the fitness stays what the rest before left it.
            out.push(self.fitness_at_starts(stage, fatigue, dt)[entry]);
        }
        out.resize(times.len(), out[out.len() - 1]);
        out
    }

    /// The fitness over the whole session, `[session time (s), f]`: at each entry's start and
    /// every `every_s` seconds of a stimulated entry, as [`Schedule::fitness_at_starts`]
    /// walks it (for a recording).
    pub fn fitness_curve(
        &self,
        (stage, fatigue): (&Activation, &Fatigue),
        dt: f64,
        every_s: f64,
    ) -> Vec<[f64; 2]> {
        let every = (every_s / dt).round().max(1.0) as usize;
        let mut out = Vec::new();
        let mut steps = 0usize;
        let starts: Vec<f64> = self.entries.iter().map(|e| e.start_s).collect();
        let curve = std::cell::RefCell::new(&mut out);
        self.walk(
            (stage, fatigue),
            dt,
            |e, t, f| {
                if steps.is_multiple_of(every) {
                    curve.borrow_mut().push([starts[e] + t, f]);
                }
                steps += 1;
            },
            |e, f| curve.borrow_mut().push([starts[e], f]),
        );
        out
    }

    /// Walks the session: `start(entry, f)` at each entry's start, `step(entry, t, f)` at the
    /// start of each step of a stimulated entry (`t` from its start).
    fn walk(
        &self,
        (stage, fatigue): (&Activation, &Fatigue),
        dt: f64,
        mut step: impl FnMut(usize, f64, f64),
        mut start: impl FnMut(usize, f64),
    ) {
        let mut f = 1.0;
        let mut end = 0.0f64;
        for (i, e) in self.entries.iter().enumerate() {
            f = fatigue.recover(f, (e.start_s - end).max(0.0));
            start(i, f);
            end = e.start_s + e.duration_s;
            let Some(p) = &e.programme else {
                continue;
            };
            let mut lag = stage.lag();
            let steps = (e.duration_s / dt).ceil() as usize;
            for k in 0..steps {
                let t = k as f64 * dt;
                step(i, t, f);
                f = fatigue.advance(f, lag.value(), dt);
                lag.advance(t, stage.recruitment(p.at(t)), dt);
            }
            // The rest of the last step, and the trial's end, are part of the next rest.
            end = end.max(e.start_s + steps as f64 * dt);
        }
    }
}
