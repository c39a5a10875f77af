//! The compiled inner loop of a grid rule base: every rule names one term of every input
//! (no "don't care", no NOT), so the rules compile into flat weight tables and an evaluation
//! visits only the terms that fire. The rule tables change nothing: `w · min(μ)` and
//! `w · max(μ)` are monotone in `w`, so the largest weight per (antecedent, consequent) gives
//! the same firing strength as the rules one by one; triangles are evaluated without branches
//! or divisions, within an ulp of `trimf`.

use super::{Clause, Connective, MAX_TERMS, Mf, Rule, Variable};

/// Most antecedent combinations a compiled system may have (5 terms × 3 inputs is 125).
const MAX_CELLS: usize = 4096;
/// Most inputs and terms per input of a compiled system: small fixed buffers keep an
/// evaluation free of allocation and of large zero fills.
const INPUTS: usize = 4;
const TERMS: usize = 8;

/// A membership function prepared for the inner loop: a non-degenerate triangle as
/// `max(0, min((x − a)/(b − a), (c − x)/(c − b)))` with the divisions turned into products and
/// no branch (within an ulp of `trimf`, which the tests bound at 1e-12); anything else as is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Term {
    Triangle {
        a: f64,
        c: f64,
        rise: f64,
        fall: f64,
    },
    Other(Mf),
}

impl Term {
    fn new(mf: Mf) -> Self {
        match mf {
            Mf::Trimf { a, b, c } if a < b && b < c => Term::Triangle {
                a,
                c,
                rise: 1.0 / (b - a),
                fall: 1.0 / (c - b),
            },
            mf => Term::Other(mf),
        }
    }

    #[inline(always)]
    fn eval(&self, x: f64) -> f64 {
        match *self {
            Term::Triangle { a, c, rise, fall } => {
                let (up, down) = ((x - a) * rise, (c - x) * fall);
                let m = if up < down { up } else { down };
                if m > 0.0 { m } else { 0.0 }
            }
            Term::Other(mf) => mf.eval(x),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Compiled {
    /// Terms of each input.
    mfs: Vec<Vec<Term>>,
    /// Terms per input.
    terms: Vec<usize>,
    /// Output terms.
    outputs: usize,
    /// `and_w[cell · outputs + c]`: largest weight of the AND rules on antecedent `cell`
    /// (mixed radix over the inputs' terms, first input slowest) that conclude `c`.
    and_w: Vec<f64>,
    /// `or_w[(c · inputs + i) · MAX_TERMS + t]`: largest weight of the OR rules concluding `c`
    /// whose clause on input `i` is term `t` (an OR rule fires `w · max_i μ_i`).
    or_w: Vec<f64>,
    has_or: bool,
}

impl Compiled {
    /// `None` when a rule has a "don't care" or NOT clause, or the grid is too large.
    pub fn new(inputs: &[Variable], outputs: usize, rules: &[Rule]) -> Option<Self> {
        let terms: Vec<usize> = inputs.iter().map(|v| v.terms.len()).collect();
        let cells: usize = terms.iter().product();
        if cells > MAX_CELLS || terms.len() > INPUTS || terms.iter().any(|&t| t > TERMS) {
            return None;
        }
        let n = terms.len();
        let mut and_w = vec![0.0f64; cells * outputs];
        let mut or_w = vec![0.0f64; outputs * n * MAX_TERMS];
        let mut has_or = false;
        for rule in rules {
            let mut idx = [0usize; INPUTS];
            for (i, clause) in rule.antecedent.iter().enumerate() {
                match *clause {
                    Clause::Is(t) => idx[i] = t,
                    Clause::Any | Clause::IsNot(_) => return None,
                }
            }
            let c = rule.consequent;
            match rule.connective {
                Connective::And => {
                    let cell = (0..n).fold(0, |acc, i| acc * terms[i] + idx[i]);
                    let w = &mut and_w[cell * outputs + c];
                    *w = w.max(rule.weight);
                }
                Connective::Or => {
                    has_or = true;
                    for (i, &t) in idx[..n].iter().enumerate() {
                        let w = &mut or_w[(c * n + i) * MAX_TERMS + t];
                        *w = w.max(rule.weight);
                    }
                }
            }
        }
        Some(Self {
            mfs: inputs
                .iter()
                .map(|v| v.terms.iter().map(|t| Term::new(t.mf)).collect())
                .collect(),
            terms,
            outputs,
            and_w,
            or_w,
            has_or,
        })
    }

    /// Firing strength per output term at the inputs `x`.
    #[inline]
    pub fn strengths(&self, x: &[f64]) -> [f64; MAX_TERMS] {
        let n = self.terms.len();
        let mut alpha = [0.0f64; MAX_TERMS];
        // The membership degrees and the firing terms of each input.
        let mut mu = [[0.0f64; TERMS]; INPUTS];
        let mut firing = [[0usize; TERMS]; INPUTS];
        let mut count = [0usize; INPUTS];
        for (i, (mfs, &xi)) in self.mfs.iter().zip(x).enumerate() {
            for (t, mf) in mfs.iter().enumerate() {
                let m = mf.eval(xi);
                mu[i][t] = m;
                if m > 0.0 {
                    firing[i][count[i]] = t;
                    count[i] += 1;
                }
            }
        }
        if count[..n].iter().all(|&c| c > 0) {
            // Odometer over the firing terms' combinations, last input fastest.
            let mut pos = [0usize; INPUTS];
            'cells: loop {
                let (mut cell, mut degree) = (0, 1.0f64);
                for i in 0..n {
                    let t = firing[i][pos[i]];
                    cell = cell * self.terms[i] + t;
                    let m = mu[i][t];
                    degree = if m < degree { m } else { degree };
                }
                // Plain comparisons: weights and degrees are finite and ≥ 0, a zero weight
                // changes nothing.
                let w = &self.and_w[cell * self.outputs..(cell + 1) * self.outputs];
                for (a, &wc) in alpha.iter_mut().zip(w) {
                    let v = wc * degree;
                    if v > *a {
                        *a = v;
                    }
                }
                let mut i = n;
                loop {
                    if i == 0 {
                        break 'cells;
                    }
                    i -= 1;
                    pos[i] += 1;
                    if pos[i] < count[i] {
                        break;
                    }
                    pos[i] = 0;
                }
            }
        }
        if self.has_or {
            for (c, a) in alpha.iter_mut().enumerate().take(self.outputs) {
                for i in 0..n {
                    let w = &self.or_w[(c * n + i) * MAX_TERMS..];
                    for &t in &firing[i][..count[i]] {
                        if w[t] > 0.0 {
                            *a = a.max(w[t] * mu[i][t]);
                        }
                    }
                }
            }
        }
        alpha
    }
}
