//! Fonseca & Fleming's multi-objective GA (1993; SPEC §3.5) on the toolbox operators:
//! Pareto ranking, fitness interpolated over the sorted ranks and averaged within a rank,
//! niche sharing in normalised objective space, a Pareto archive and its hypervolume.

use std::path::Path;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::checkpoint::{
    CheckpointError, RngState, bits_to_string, load_json, save_json, strings_to_chromosomes,
};
use super::encoding::{Chromosome, Encoding};
use super::observer::{GenerationStats, Observer};
use super::operators::{breed, initial_population, offspring_count, ranking, reinsert};
use super::problem::{MultiProblem, evaluate_multi_all};

/// MOGA settings; defaults are the papers' (000 §2.8: population 50, p_c 0.8, p_m 0.001).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MogaConfig {
    pub population: usize,
    pub generations: usize,
    pub generation_gap: f64,
    pub crossover: f64,
    pub mutation: f64,
    pub bits_per_real: u32,
    pub gray: bool,
    /// Niche radius in normalised objective space; `None`: `M / (N − 1)`, Fonseca & Fleming's
    /// estimate for a front spanning the unit range of each of `M` objectives.
    pub sigma_share: Option<f64>,
    /// Reference point of the reported hypervolume (two objectives).
    pub reference: Option<[f64; 2]>,
    pub seed: u64,
}

impl Default for MogaConfig {
    fn default() -> Self {
        Self {
            population: 50,
            generations: 200,
            generation_gap: 0.9,
            crossover: 0.8,
            mutation: 0.001,
            bits_per_real: 16,
            gray: false,
            sigma_share: None,
            reference: None,
            seed: 1,
        }
    }
}

impl MogaConfig {
    fn sigma(&self, objectives: usize) -> f64 {
        self.sigma_share
            .unwrap_or(objectives as f64 / (self.population.max(2) - 1) as f64)
    }
}

/// A non-dominated point found during the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArchiveEntry {
    pub x: Vec<f64>,
    pub f: Vec<f64>,
}

/// `a` Pareto-dominates `b` (all objectives no worse, one better; minimisation).
pub fn dominates(a: &[f64], b: &[f64]) -> bool {
    a.iter().zip(b).all(|(x, y)| x <= y) && a.iter().zip(b).any(|(x, y)| x < y)
}

/// Fonseca–Fleming rank: 1 + the number of individuals that dominate each one.
pub fn pareto_ranks(objs: &[Vec<f64>]) -> Vec<usize> {
    objs.iter()
        .map(|a| 1 + objs.iter().filter(|b| dominates(b, a)).count())
        .collect()
}

/// MOGA fitness (higher is better): linear ranking over the Pareto ranks, averaged within a
/// rank, then shared within each rank, `f_i / m_i` with `m_i = Σ_j max(0, 1 − d_ij/σ)` over
/// the same rank in objective space normalised to the population's range, and rescaled so
/// each rank keeps its total fitness.
pub fn fitness(objs: &[Vec<f64>], sigma: f64) -> Vec<f64> {
    let ranks = pareto_ranks(objs);
    let raw = ranking(&ranks.iter().map(|&r| r as f64).collect::<Vec<_>>(), 2.0);
    let m = objs.first().map_or(0, Vec::len);
    let bounds: Vec<(f64, f64)> = (0..m)
        .map(|k| {
            let finite = objs.iter().map(|o| o[k]).filter(|v| v.is_finite());
            finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            })
        })
        .collect();
    let normalised = |o: &[f64]| -> Vec<f64> {
        o.iter()
            .zip(&bounds)
            .map(|(&v, &(lo, hi))| if hi > lo { (v - lo) / (hi - lo) } else { 0.0 })
            .collect()
    };
    let points: Vec<Vec<f64>> = objs.iter().map(|o| normalised(o)).collect();
    let niche = |i: usize| -> f64 {
        (0..objs.len())
            .filter(|&j| ranks[j] == ranks[i])
            .map(|j| {
                let d = points[i]
                    .iter()
                    .zip(&points[j])
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum::<f64>()
                    .sqrt();
                if d.is_finite() {
                    (1.0 - d / sigma).max(0.0)
                } else if i == j {
                    1.0
                } else {
                    0.0
                }
            })
            .sum()
    };
    let shared: Vec<f64> = (0..objs.len())
        .map(|i| raw[i] / niche(i).max(1.0))
        .collect();
    let mut out = shared.clone();
    for r in ranks
        .iter()
        .copied()
        .collect::<std::collections::BTreeSet<_>>()
    {
        let members: Vec<usize> = (0..objs.len()).filter(|&i| ranks[i] == r).collect();
        let (before, after): (f64, f64) = members
            .iter()
            .fold((0.0, 0.0), |(b, a), &i| (b + raw[i], a + shared[i]));
        if after > 0.0 {
            for &i in &members {
                out[i] = shared[i] * before / after;
            }
        }
    }
    out
}

/// Hypervolume dominated by 2-objective points up to `reference` (minimisation).
pub fn hypervolume_2d(points: &[Vec<f64>], reference: [f64; 2]) -> f64 {
    let mut pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p[0] < reference[0] && p[1] < reference[1])
        .map(|p| (p[0], p[1]))
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let (mut hv, mut best_f2) = (0.0, reference[1]);
    for (i, &(f1, f2)) in pts.iter().enumerate() {
        if f2 >= best_f2 {
            continue;
        }
        let next = pts[i + 1..]
            .iter()
            .find(|p| p.1 < f2)
            .map_or(reference[0], |p| p.0);
        hv += (next - f1) * (reference[1] - f2);
        best_f2 = f2;
    }
    hv
}

/// Adds `entry` to the archive unless dominated or a duplicate; removes what it dominates.
pub fn archive_insert(archive: &mut Vec<ArchiveEntry>, entry: ArchiveEntry) {
    if entry.f.iter().any(|v| !v.is_finite())
        || archive
            .iter()
            .any(|a| dominates(&a.f, &entry.f) || a.f == entry.f)
    {
        return;
    }
    archive.retain(|a| !dominates(&entry.f, &a.f));
    archive.push(entry);
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MogaOutcome {
    /// The Pareto archive, sorted by the first objective.
    pub front: Vec<ArchiveEntry>,
    pub generations: usize,
    pub evaluations: usize,
    pub history: Vec<GenerationStats>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Checkpoint {
    config: MogaConfig,
    encoding: Encoding,
    generation: usize,
    evaluations: usize,
    chroms: Vec<String>,
    objs: Vec<Vec<Option<f64>>>,
    rng: RngState,
    archive: Vec<ArchiveEntry>,
    history: Vec<GenerationStats>,
}

struct State {
    generation: usize,
    evaluations: usize,
    chroms: Vec<Chromosome>,
    objs: Vec<Vec<f64>>,
    rng: ChaCha8Rng,
    archive: Vec<ArchiveEntry>,
    history: Vec<GenerationStats>,
}

fn evaluate_all(
    problem: &dyn MultiProblem,
    encoding: &Encoding,
    chroms: &[Chromosome],
) -> Vec<(Vec<f64>, Vec<f64>)> {
    let xs: Vec<Vec<f64>> = chroms.iter().map(|c| encoding.decode(c)).collect();
    let fs = evaluate_multi_all(problem, &xs);
    xs.into_iter().zip(fs).collect()
}

impl State {
    fn absorb(&mut self, evaluated: Vec<(Vec<f64>, Vec<f64>)>) -> Vec<Vec<f64>> {
        self.evaluations += evaluated.len();
        evaluated
            .into_iter()
            .map(|(x, f)| {
                archive_insert(&mut self.archive, ArchiveEntry { x, f: f.clone() });
                f
            })
            .collect()
    }

    fn stats(&self, config: &MogaConfig) -> GenerationStats {
        let first: Vec<f64> = self.objs.iter().map(|o| o[0]).collect();
        let best_ever = self
            .archive
            .iter()
            .map(|a| a.f[0])
            .fold(f64::INFINITY, f64::min);
        let mut s =
            GenerationStats::summarise(self.generation, self.evaluations, &first, best_ever);
        s.front_size = Some(self.archive.len());
        s.hypervolume = config
            .reference
            .filter(|_| self.objs.first().is_some_and(|o| o.len() == 2))
            .map(|r| {
                hypervolume_2d(
                    &self.archive.iter().map(|a| a.f.clone()).collect::<Vec<_>>(),
                    r,
                )
            });
        s
    }

    fn step(&mut self, problem: &dyn MultiProblem, encoding: &Encoding, config: &MogaConfig) {
        let fit = fitness(&self.objs, config.sigma(problem.objective_count()));
        let children = breed(
            &self.chroms,
            &fit,
            offspring_count(config.population, config.generation_gap),
            (config.crossover, config.mutation),
            &mut self.rng,
        );
        let evaluated = evaluate_all(problem, encoding, &children);
        let child_objs = self.absorb(evaluated);
        // Fitness-based reinsertion: the offspring replace the least fit parents.
        let key: Vec<f64> = fit.iter().map(|f| -f).collect();
        reinsert(&mut self.chroms, &mut self.objs, &key, children, child_objs);
        self.generation += 1;
        self.history.push(self.stats(config));
    }
}

/// Runs MOGA. With `checkpoint`, saves after every generation and resumes from an existing file.
pub fn minimise_multi(
    problem: &dyn MultiProblem,
    config: &MogaConfig,
    start: &[Vec<f64>],
    checkpoint: Option<&Path>,
    observer: &mut dyn Observer,
) -> Result<MogaOutcome, CheckpointError> {
    let encoding = Encoding::new(problem.genes().to_vec(), config.bits_per_real, config.gray);
    let mut state = match checkpoint.filter(|p| p.exists()) {
        Some(path) => restore(path, load_json(path)?, config, &encoding)?,
        None => {
            let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
            let chroms = initial_population(&encoding, config.population, start, &mut rng);
            let evaluated = evaluate_all(problem, &encoding, &chroms);
            let mut s = State {
                generation: 0,
                evaluations: 0,
                chroms,
                objs: Vec::new(),
                rng,
                archive: Vec::new(),
                history: Vec::new(),
            };
            s.objs = s.absorb(evaluated);
            s.history.push(s.stats(config));
            s
        }
    };
    for s in &state.history {
        observer.observe(s);
    }
    // Interrupted (Observer::interrupted): the front so far; the caller asks the observer.
    while state.generation < config.generations && !observer.interrupted() {
        state.step(problem, &encoding, config);
        if let Some(path) = checkpoint {
            save_json(path, &to_checkpoint(&state, config, &encoding))?;
        }
        observer.observe(state.history.last().expect("one entry per generation"));
    }
    let mut front = state.archive;
    front.sort_by(|a, b| a.f[0].total_cmp(&b.f[0]));
    Ok(MogaOutcome {
        front,
        generations: state.generation,
        evaluations: state.evaluations,
        history: state.history,
    })
}

fn to_checkpoint(s: &State, config: &MogaConfig, encoding: &Encoding) -> Checkpoint {
    Checkpoint {
        config: config.clone(),
        encoding: encoding.clone(),
        generation: s.generation,
        evaluations: s.evaluations,
        chroms: s.chroms.iter().map(|c| bits_to_string(c)).collect(),
        objs: s
            .objs
            .iter()
            .map(|o| o.iter().map(|v| v.is_finite().then_some(*v)).collect())
            .collect(),
        rng: RngState::of(&s.rng),
        archive: s.archive.clone(),
        history: s.history.clone(),
    }
}

fn restore(
    path: &Path,
    ck: Checkpoint,
    config: &MogaConfig,
    encoding: &Encoding,
) -> Result<State, CheckpointError> {
    let mismatch = |message: &str| CheckpointError::Mismatch {
        path: path.to_path_buf(),
        message: message.into(),
    };
    let same = MogaConfig {
        generations: 0,
        ..ck.config.clone()
    } == MogaConfig {
        generations: 0,
        ..config.clone()
    };
    if !same || ck.encoding != *encoding {
        return Err(mismatch(
            "MOGA settings or genes differ (only generations may change)",
        ));
    }
    let chroms = strings_to_chromosomes(&ck.chroms, encoding.len())
        .ok_or_else(|| mismatch("malformed chromosome"))?;
    Ok(State {
        generation: ck.generation,
        evaluations: ck.evaluations,
        chroms,
        objs: ck
            .objs
            .into_iter()
            .map(|o| o.into_iter().map(|v| v.unwrap_or(f64::INFINITY)).collect())
            .collect(),
        rng: ck
            .rng
            .restore()
            .ok_or_else(|| mismatch("malformed generator state"))?,
        archive: ck.archive,
        history: ck.history,
    })
}
