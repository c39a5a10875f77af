//! The single-objective GA of the Sheffield toolbox (SPEC §3.4): linear ranking, SUS with a
//! generation gap, two-point crossover, bit mutation, fitness-based reinsertion. Parallel
//! evaluation that keeps results bit-identical for a seed on any number of threads, and a
//! checkpoint after every generation from which a killed run resumes exactly.

use std::path::Path;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::checkpoint::{
    CheckpointError, RngState, bits_to_string, inf_as_null, load_json, save_json,
    strings_to_chromosomes,
};
use super::encoding::{Chromosome, Encoding};
use super::observer::{GenerationStats, Observer};
use super::operators::{breed, initial_population, offspring_count, ranking, reinsert};
use super::problem::{Problem, evaluate_all};

/// GA settings; the defaults are the papers' (SPEC §3.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaConfig {
    pub population: usize,
    /// Maximum number of generations.
    pub generations: usize,
    pub generation_gap: f64,
    pub crossover: f64,
    /// Per-bit mutation probability.
    pub mutation: f64,
    /// Selective pressure of the linear ranking.
    pub pressure: f64,
    pub bits_per_real: u32,
    pub gray: bool,
    /// Stop after this many generations without improvement.
    pub stall_generations: Option<usize>,
    /// Stop once the best value reaches this.
    pub target: Option<f64>,
    pub seed: u64,
}

impl Default for GaConfig {
    fn default() -> Self {
        Self {
            population: 50,
            generations: 200,
            generation_gap: 0.9,
            crossover: 0.8,
            mutation: 0.001,
            pressure: 2.0,
            bits_per_real: 16,
            gray: false,
            stall_generations: None,
            target: None,
            seed: 1,
        }
    }
}

impl GaConfig {
    /// `max(round(population × gap), 2)` offspring per generation (`select.m`).
    pub fn offspring(&self) -> usize {
        offspring_count(self.population, self.generation_gap)
    }

    /// The settings that must not change between a checkpoint and its resumption.
    fn same_run(&self, other: &GaConfig) -> bool {
        GaConfig {
            generations: 0,
            stall_generations: None,
            target: None,
            ..self.clone()
        } == GaConfig {
            generations: 0,
            stall_generations: None,
            target: None,
            ..other.clone()
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum StopReason {
    Generations,
    Stalled,
    Target,
    /// Asked to stop ([`super::Observer::interrupted`]); the checkpoint holds the run.
    Interrupted,
}

/// The result of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    pub best_x: Vec<f64>,
    #[serde(with = "inf_as_null")]
    pub best_f: f64,
    pub generations: usize,
    pub evaluations: usize,
    pub history: Vec<GenerationStats>,
    pub stop: StopReason,
}

/// Everything needed to continue a run.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Checkpoint {
    config: GaConfig,
    encoding: Encoding,
    generation: usize,
    evaluations: usize,
    chroms: Vec<String>,
    #[serde(with = "inf_as_null::vec")]
    objv: Vec<f64>,
    rng: RngState,
    best_x: Vec<f64>,
    #[serde(with = "inf_as_null")]
    best_f: f64,
    stall: usize,
    history: Vec<GenerationStats>,
}

/// Objective values of chromosomes, evaluated as one batch (order preserved).
fn evaluate_chroms(problem: &dyn Problem, encoding: &Encoding, chroms: &[Chromosome]) -> Vec<f64> {
    let xs: Vec<Vec<f64>> = chroms.iter().map(|c| encoding.decode(c)).collect();
    evaluate_all(problem, &xs)
}

struct State {
    generation: usize,
    evaluations: usize,
    chroms: Vec<Chromosome>,
    objv: Vec<f64>,
    rng: ChaCha8Rng,
    best_x: Vec<f64>,
    best_f: f64,
    stall: usize,
    history: Vec<GenerationStats>,
}

impl State {
    fn fresh(
        problem: &dyn Problem,
        encoding: &Encoding,
        config: &GaConfig,
        start: &[Vec<f64>],
    ) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let chroms = initial_population(encoding, config.population, start, &mut rng);
        let objv = evaluate_chroms(problem, encoding, &chroms);
        let mut s = Self {
            generation: 0,
            evaluations: chroms.len(),
            chroms,
            objv,
            rng,
            best_x: Vec::new(),
            best_f: f64::INFINITY,
            stall: 0,
            history: Vec::new(),
        };
        s.update_best(encoding);
        s.history.push(s.stats());
        s
    }

    fn stats(&self) -> GenerationStats {
        GenerationStats::summarise(self.generation, self.evaluations, &self.objv, self.best_f)
    }

    /// Tracks the best individual; returns whether it improved.
    fn update_best(&mut self, encoding: &Encoding) -> bool {
        let (i, &f) = self
            .objv
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))
            .expect("non-empty population");
        if f < self.best_f || self.best_x.is_empty() {
            self.best_f = f;
            self.best_x = encoding.decode(&self.chroms[i]);
            true
        } else {
            false
        }
    }

    /// One generation of the toolbox loop.
    fn step(&mut self, problem: &dyn Problem, encoding: &Encoding, config: &GaConfig) {
        let fitness = ranking(&self.objv, config.pressure);
        let children = breed(
            &self.chroms,
            &fitness,
            config.offspring(),
            (config.crossover, config.mutation),
            &mut self.rng,
        );
        let child_objv = evaluate_chroms(problem, encoding, &children);
        self.evaluations += children.len();
        let key = self.objv.clone();
        reinsert(&mut self.chroms, &mut self.objv, &key, children, child_objv);
        self.generation += 1;
        self.stall = if self.update_best(encoding) {
            0
        } else {
            self.stall + 1
        };
        self.history.push(self.stats());
    }

    fn checkpoint(&self, config: &GaConfig, encoding: &Encoding) -> Checkpoint {
        Checkpoint {
            config: config.clone(),
            encoding: encoding.clone(),
            generation: self.generation,
            evaluations: self.evaluations,
            chroms: self.chroms.iter().map(|c| bits_to_string(c)).collect(),
            objv: self.objv.clone(),
            rng: RngState::of(&self.rng),
            best_x: self.best_x.clone(),
            best_f: self.best_f,
            stall: self.stall,
            history: self.history.clone(),
        }
    }

    fn restore(
        path: &Path,
        ck: Checkpoint,
        config: &GaConfig,
        encoding: &Encoding,
    ) -> Result<Self, CheckpointError> {
        let mismatch = |message: &str| CheckpointError::Mismatch {
            path: path.to_path_buf(),
            message: message.into(),
        };
        if !ck.config.same_run(config) {
            return Err(mismatch(
                "GA settings differ (only generations, stall and target may change)",
            ));
        }
        if ck.encoding != *encoding {
            return Err(mismatch("the problem's genes differ"));
        }
        let chroms = strings_to_chromosomes(&ck.chroms, encoding.len())
            .ok_or_else(|| mismatch("malformed chromosome"))?;
        if chroms.len() != config.population || ck.objv.len() != chroms.len() {
            return Err(mismatch("population size differs"));
        }
        Ok(Self {
            generation: ck.generation,
            evaluations: ck.evaluations,
            chroms,
            objv: ck.objv,
            rng: ck
                .rng
                .restore()
                .ok_or_else(|| mismatch("malformed generator state"))?,
            best_x: ck.best_x,
            best_f: ck.best_f,
            stall: ck.stall,
            history: ck.history,
        })
    }
}

/// Minimises `problem`. `start` seeds the first individuals of the initial population (the
/// rest are random). With `checkpoint`, the state is saved after every generation, and a run
/// whose checkpoint file exists resumes from it.
pub fn minimise(
    problem: &dyn Problem,
    config: &GaConfig,
    start: &[Vec<f64>],
    checkpoint: Option<&Path>,
    observer: &mut dyn Observer,
) -> Result<Outcome, CheckpointError> {
    let encoding = Encoding::new(problem.genes().to_vec(), config.bits_per_real, config.gray);
    let mut state = match checkpoint.filter(|p| p.exists()) {
        Some(path) => State::restore(path, load_json(path)?, config, &encoding)?,
        None => State::fresh(problem, &encoding, config, start),
    };
    for s in &state.history {
        observer.observe(s);
    }
    let stop = loop {
        if config.target.is_some_and(|t| state.best_f <= t) {
            break StopReason::Target;
        }
        if config.stall_generations.is_some_and(|k| state.stall >= k) {
            break StopReason::Stalled;
        }
        if state.generation >= config.generations {
            break StopReason::Generations;
        }
        if observer.interrupted() {
            break StopReason::Interrupted;
        }
        state.step(problem, &encoding, config);
        if let Some(path) = checkpoint {
            save_json(path, &state.checkpoint(config, &encoding))?;
        }
        observer.observe(state.history.last().expect("one entry per generation"));
    };
    Ok(Outcome {
        best_x: state.best_x,
        best_f: state.best_f,
        generations: state.generation,
        evaluations: state.evaluations,
        history: state.history,
        stop,
    })
}
