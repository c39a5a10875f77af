//! What an optimiser reports each generation, and who listens (progress bars, recordings).

use serde::{Deserialize, Serialize};

use super::inf_as_null;

/// One generation's summary (objective values; for MOGA the first objective).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GenerationStats {
    pub generation: usize,
    pub evaluations: usize,
    #[serde(with = "inf_as_null")]
    pub best: f64,
    /// Mean over the finite values.
    #[serde(with = "inf_as_null")]
    pub mean: f64,
    #[serde(with = "inf_as_null")]
    pub worst: f64,
    /// Best value seen so far in the run.
    #[serde(with = "inf_as_null")]
    pub best_ever: f64,
    /// MOGA: size of the Pareto archive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub front_size: Option<usize>,
    /// MOGA with two objectives: hypervolume of the archive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hypervolume: Option<f64>,
}

impl GenerationStats {
    /// Best, mean (finite values) and worst of `values`.
    pub fn summarise(
        generation: usize,
        evaluations: usize,
        values: &[f64],
        best_ever: f64,
    ) -> Self {
        let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        let mean = if finite.is_empty() {
            f64::INFINITY
        } else {
            finite.iter().sum::<f64>() / finite.len() as f64
        };
        Self {
            generation,
            evaluations,
            best: values.iter().copied().fold(f64::INFINITY, f64::min),
            mean,
            worst: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            best_ever,
            front_size: None,
            hypervolume: None,
        }
    }
}

/// A run's reports numbered on after an earlier run of `generations` generations,
/// `evaluations` evaluations and best value `best`: two runs on one progress bar and history.
pub struct Continuing<'a> {
    pub inner: &'a mut dyn Observer,
    pub generations: usize,
    pub evaluations: usize,
    pub best: f64,
}

impl Continuing<'_> {
    /// `s` as a report of the two runs together.
    pub fn shift(&self, s: &GenerationStats) -> GenerationStats {
        GenerationStats {
            generation: s.generation + self.generations,
            evaluations: s.evaluations + self.evaluations,
            best_ever: s.best_ever.min(self.best),
            ..s.clone()
        }
    }
}

impl Observer for Continuing<'_> {
    fn observe(&mut self, s: &GenerationStats) {
        let s = self.shift(s);
        self.inner.observe(&s);
    }

    fn interrupted(&self) -> bool {
        self.inner.interrupted()
    }
}

/// Told about every generation as it completes.
pub trait Observer {
    fn observe(&mut self, stats: &GenerationStats);
    /// Asked between generations: `true` ends the run there (after its checkpoint is saved),
    /// e.g. on Ctrl-C.
    fn interrupted(&self) -> bool {
        false
    }
}

impl<F: FnMut(&GenerationStats)> Observer for F {
    fn observe(&mut self, stats: &GenerationStats) {
        self(stats)
    }
}

/// A terminal progress bar: generation, best value, evaluations per second, ETA.
#[cfg(feature = "tool")]
pub struct Progress {
    bar: indicatif::ProgressBar,
    started: std::time::Instant,
    label: String,
    /// Set (e.g. by a Ctrl-C handler) to end the run after the generation in progress.
    stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

#[cfg(feature = "tool")]
impl Progress {
    pub fn new(generations: usize, label: &str) -> Self {
        let bar = indicatif::ProgressBar::new(generations as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{prefix} [{bar:30}] gen {pos}/{len} {msg} ETA {eta}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        bar.set_prefix(label.to_string());
        Self {
            bar,
            started: std::time::Instant::now(),
            label: label.to_string(),
            stop: None,
        }
    }

    /// The same bar, reporting [`Observer::interrupted`] once `flag` is set.
    pub fn interruptible(mut self, flag: std::sync::Arc<std::sync::atomic::AtomicBool>) -> Self {
        self.stop = Some(flag);
        self
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

#[cfg(feature = "tool")]
impl Drop for Progress {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
    }
}

#[cfg(feature = "tool")]
impl Observer for Progress {
    fn interrupted(&self) -> bool {
        self.stop
            .as_ref()
            .is_some_and(|f| f.load(std::sync::atomic::Ordering::Relaxed))
    }

    fn observe(&mut self, s: &GenerationStats) {
        let rate = s.evaluations as f64 / self.started.elapsed().as_secs_f64().max(1e-9);
        self.bar.set_position(s.generation as u64);
        self.bar.set_message(format!(
            "best {:.4} ({} evals, {rate:.0}/s)",
            s.best_ever, s.evaluations
        ));
        if self.bar.is_hidden() && s.generation.is_multiple_of(10) {
            eprintln!(
                "{} gen {}: best {:.4}, {} evals, {rate:.0}/s",
                self.label, s.generation, s.best_ever, s.evaluations
            );
        }
    }
}
