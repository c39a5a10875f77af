//! The Sheffield GA Toolbox operators (Chipperfield et al. 1994; SPEC §3.4), one function each.

use rand::Rng;
use rand::seq::SliceRandom;

use super::encoding::{Chromosome, Encoding};

/// Linear ranking (`ranking.m`) for minimisation: the worst gets `2 − sp`, the best `sp`,
/// linearly in between; equal objective values share the average; NaN and ∞ rank worst.
pub fn ranking(objv: &[f64], sp: f64) -> Vec<f64> {
    let n = objv.len();
    if n == 1 {
        return vec![1.0];
    }
    let key = |v: f64| if v.is_nan() { f64::INFINITY } else { v };
    // Positions from the worst (0) to the best (n − 1).
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| key(objv[b]).total_cmp(&key(objv[a])));
    let raw = |p: usize| 2.0 - sp + 2.0 * (sp - 1.0) * p as f64 / (n - 1) as f64;
    let mut fit = vec![0.0; n];
    let mut p = 0;
    while p < n {
        let mut q = p + 1;
        while q < n && key(objv[order[q]]) == key(objv[order[p]]) {
            q += 1;
        }
        let mean = (p..q).map(raw).sum::<f64>() / (q - p) as f64;
        for &i in &order[p..q] {
            fit[i] = mean;
        }
        p = q;
    }
    fit
}

/// Stochastic universal sampling (`sus.m`): `nsel` equally spaced pointers over the cumulative
/// fitness from one random offset; the selected indices are then shuffled.
pub fn sus(fitness: &[f64], nsel: usize, rng: &mut impl Rng) -> Vec<usize> {
    let total: f64 = fitness.iter().sum();
    let offset: f64 = rng.random();
    let mut chosen = Vec::with_capacity(nsel);
    let (mut i, mut cum) = (0, fitness[0]);
    for t in 0..nsel {
        let pointer = total / nsel as f64 * (offset + t as f64);
        while cum <= pointer && i + 1 < fitness.len() {
            i += 1;
            cum += fitness[i];
        }
        chosen.push(i);
    }
    chosen.shuffle(rng);
    chosen
}

/// Two cut sites of `xovdp` (`xovmp.m` with two points): distinct, sorted, in `1..=len`.
pub fn cut_sites(len: usize, rng: &mut impl Rng) -> (usize, usize) {
    let x1 = ((len as f64 * rng.random::<f64>()).ceil() as usize).max(1);
    let x2 = ((x1 + ((len - 1) as f64 * rng.random::<f64>()).ceil() as usize).saturating_sub(1))
        % len
        + 1;
    (x1.min(x2), x1.max(x2))
}

/// Exchanges bits `x1 < j ≤ x2` (1-based) between two chromosomes.
pub fn swap_segment(a: &mut [u8], b: &mut [u8], (x1, x2): (usize, usize)) {
    a[x1..x2].swap_with_slice(&mut b[x1..x2]);
}

/// Two-point crossover of consecutive pairs with probability `p` (`xovdp`); an odd last
/// chromosome passes unchanged.
pub fn xovdp(chroms: &mut [Chromosome], p: f64, rng: &mut impl Rng) {
    for pair in chroms.chunks_exact_mut(2) {
        let cross = rng.random::<f64>() < p;
        let sites = cut_sites(pair[0].len(), rng);
        if cross {
            let (a, b) = pair.split_at_mut(1);
            swap_segment(&mut a[0], &mut b[0], sites);
        }
    }
}

/// Flips each bit with probability `p` (`mut.m`).
pub fn mutate(chroms: &mut [Chromosome], p: f64, rng: &mut impl Rng) {
    for c in chroms {
        for bit in c.iter_mut() {
            if rng.random::<f64>() < p {
                *bit ^= 1;
            }
        }
    }
}

/// The offspring of one generation, the step GA and MOGA share (`select.m`, `recombin.m`,
/// `mut.m`): `offspring` parents drawn by SUS on `fitness`, paired for two-point crossover
/// with probability `crossover`, then bit mutation with probability `mutation`.
pub fn breed(
    parents: &[Chromosome],
    fitness: &[f64],
    offspring: usize,
    (crossover, mutation): (f64, f64),
    rng: &mut impl Rng,
) -> Vec<Chromosome> {
    let mut children: Vec<Chromosome> = sus(fitness, offspring, rng)
        .into_iter()
        .map(|i| parents[i].clone())
        .collect();
    xovdp(&mut children, crossover, rng);
    mutate(&mut children, mutation, rng);
    children
}

/// `max(round(population × gap), 2)` offspring per generation (`select.m`).
pub fn offspring_count(population: usize, generation_gap: f64) -> usize {
    ((population as f64 * generation_gap).round() as usize).max(2)
}

/// Fitness-based reinsertion (`reins.m`, all offspring): the offspring replace the parents
/// with the largest `key` (the objective; NaN counts as worst), so the best
/// `parents − offspring` parents survive. `data` travels with each chromosome.
pub fn reinsert<T>(
    parents: &mut [Chromosome],
    data: &mut [T],
    key: &[f64],
    offspring: Vec<Chromosome>,
    offspring_data: Vec<T>,
) {
    let k = |v: f64| if v.is_nan() { f64::INFINITY } else { v };
    let mut worst_first: Vec<usize> = (0..parents.len()).collect();
    worst_first.sort_by(|&a, &b| k(key[b]).total_cmp(&k(key[a])));
    for ((slot, child), d) in worst_first.into_iter().zip(offspring).zip(offspring_data) {
        parents[slot] = child;
        data[slot] = d;
    }
}

/// Uniform random bits (`crtbp.m`).
pub fn random_chromosome(len: usize, rng: &mut impl Rng) -> Chromosome {
    (0..len).map(|_| rng.random_range(0..=1u8)).collect()
}

/// The initial population: the `start` points encoded first, random chromosomes after.
pub fn initial_population(
    encoding: &Encoding,
    size: usize,
    start: &[Vec<f64>],
    rng: &mut impl Rng,
) -> Vec<Chromosome> {
    (0..size)
        .map(|i| match start.get(i) {
            Some(x) => encoding.encode(x),
            None => random_chromosome(encoding.len(), rng),
        })
        .collect()
}
