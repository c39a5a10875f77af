//! The compiled inner loop of a grid rule base: every rule names one term of every input
//! (no "don't care", no NOT), so the rules compile into flat weight tables and an evaluation
//! visits only the terms that fire. The rule tables change nothing: `w · min(μ)` and
//! `w · max(μ)` are monotone in `w`, so the largest weight per (antecedent, consequent) gives
//! the same firing strength as the rules one by one; triangles are evaluated without branches
//! or divisions, within an ulp of `trimf`.

use super::{Clause, Connective, Inference, MAX_TERMS, Mf, Rule, Variable};

/// Most antecedent combinations a compiled system may have (5 terms × 3 inputs is 125).
const MAX_CELLS: usize = 4096;
/// Most inputs and terms per input of a compiled system: small fixed buffers keep an
/// evaluation free of allocation and of large zero fills.
const INPUTS: usize = 4;
const TERMS: usize = 8;
/// Most output terms of a compiled system: each antecedent's weights fill one fixed-width
/// row, so updating the firing strengths is a branch-free vector max.
const OUTPUTS: usize = 8;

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

/// The terms of an input that are all non-degenerate triangles, lane by lane (padding lanes
/// are zero everywhere): evaluated as one branch-free vector expression.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Triangles {
    a: [f64; TERMS],
    c: [f64; TERMS],
    rise: [f64; TERMS],
    fall: [f64; TERMS],
}

impl Triangles {
    fn new(terms: &[Term]) -> Option<Self> {
        let mut t = Self {
            a: [0.0; TERMS],
            c: [0.0; TERMS],
            rise: [0.0; TERMS],
            fall: [0.0; TERMS],
        };
        for (k, term) in terms.iter().enumerate() {
            let Term::Triangle { a, c, rise, fall } = *term else {
                return None;
            };
            (t.a[k], t.c[k], t.rise[k], t.fall[k]) = (a, c, rise, fall);
        }
        Some(t)
    }

    /// [`Term::eval`] of every lane at `x`.
    #[inline(always)]
    fn eval(&self, x: f64, mu: &mut [f64; TERMS]) {
        for (k, mu) in mu.iter_mut().enumerate() {
            let (up, down) = (
                (x - self.a[k]) * self.rise[k],
                (self.c[k] - x) * self.fall[k],
            );
            let m = if up < down { up } else { down };
            *mu = if m > 0.0 { m } else { 0.0 };
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Compiled {
    /// Terms of each input.
    mfs: Vec<Vec<Term>>,
    /// The same terms lane by lane, for an input whose terms are all triangles.
    triangles: Vec<Option<Triangles>>,
    /// Terms per input.
    terms: Vec<usize>,
    /// Output terms.
    outputs: usize,
    /// `and_w[cell · OUTPUTS + c]`: largest weight (product inference: sum of the weights) of
    /// the AND rules on antecedent `cell` (mixed radix over the inputs' terms, first input
    /// slowest) that conclude `c`.
    and_w: Vec<f64>,
    /// `or_w[(c · inputs + i) · MAX_TERMS + t]`: largest weight of the OR rules concluding `c`
    /// whose clause on input `i` is term `t` (an OR rule fires `w · max_i μ_i`).
    or_w: Vec<f64>,
    has_or: bool,
    product: bool,
}

impl Compiled {
    /// `None` when a rule has a "don't care" or NOT clause, or the grid is too large (more
    /// than `MAX_CELLS` antecedents, `INPUTS` inputs, `TERMS` terms per input or `OUTPUTS`
    /// output terms): the generic path evaluates those.
    /// With product inference, OR rules are left to the generic path too.
    pub fn new(
        inputs: &[Variable],
        outputs: usize,
        rules: &[Rule],
        inference: Inference,
    ) -> Option<Self> {
        let product = inference == Inference::Product;
        let terms: Vec<usize> = inputs.iter().map(|v| v.terms.len()).collect();
        let cells: usize = terms.iter().product();
        if cells > MAX_CELLS
            || terms.len() > INPUTS
            || terms.iter().any(|&t| t > TERMS)
            || outputs > OUTPUTS
        {
            return None;
        }
        let n = terms.len();
        let mut and_w = vec![0.0f64; cells * OUTPUTS];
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
                    let w = &mut and_w[cell * OUTPUTS + c];
                    *w = inference.aggregate(*w, rule.weight);
                }
                Connective::Or if product => return None,
                Connective::Or => {
                    has_or = true;
                    for (i, &t) in idx[..n].iter().enumerate() {
                        let w = &mut or_w[(c * n + i) * MAX_TERMS + t];
                        *w = w.max(rule.weight);
                    }
                }
            }
        }
        let mfs: Vec<Vec<Term>> = inputs
            .iter()
            .map(|v| v.terms.iter().map(|t| Term::new(t.mf)).collect())
            .collect();
        Some(Self {
            triangles: mfs.iter().map(|t| Triangles::new(t)).collect(),
            mfs,
            terms,
            outputs,
            and_w,
            or_w,
            has_or,
            product,
        })
    }

    /// Raise the AND rules' firing strengths by antecedent `cell` fired to `degree`. Plain
    /// comparisons: weights and degrees are finite and ≥ 0, a zero weight changes nothing.
    #[inline(always)]
    fn fire<const PRODUCT: bool>(&self, cell: usize, degree: f64, alpha: &mut [f64; OUTPUTS]) {
        let w: &[f64; OUTPUTS] = self.and_w[cell * OUTPUTS..][..OUTPUTS]
            .try_into()
            .expect("a row of OUTPUTS weights");
        for (a, &wc) in alpha.iter_mut().zip(w) {
            let v = wc * degree;
            *a = if PRODUCT {
                *a + v
            } else if v > *a {
                v
            } else {
                *a
            };
        }
    }

    /// AND of two degrees.
    #[inline(always)]
    fn and<const PRODUCT: bool>(a: f64, b: f64) -> f64 {
        if PRODUCT {
            a * b
        } else if a < b {
            a
        } else {
            b
        }
    }

    /// Firing strength per output term at the inputs `x`.
    #[inline]
    pub fn strengths(&self, x: &[f64]) -> [f64; MAX_TERMS] {
        if self.product {
            self.strengths_with::<true>(x)
        } else {
            self.strengths_with::<false>(x)
        }
    }

    #[inline(always)]
    fn strengths_with<const PRODUCT: bool>(&self, x: &[f64]) -> [f64; MAX_TERMS] {
        let n = self.terms.len();
        let mut alpha = [0.0f64; MAX_TERMS];
        let mut and_alpha = [0.0f64; OUTPUTS];
        // The membership degrees and the firing terms of each input.
        let mut mu = [[0.0f64; TERMS]; INPUTS];
        let mut firing = [[0u8; TERMS]; INPUTS];
        let mut count = [0usize; INPUTS];
        for (i, (mfs, &xi)) in self.mfs.iter().zip(x).enumerate() {
            match &self.triangles[i] {
                Some(tri) => tri.eval(xi, &mut mu[i]),
                None => {
                    for (m, mf) in mu[i].iter_mut().zip(mfs) {
                        *m = mf.eval(xi);
                    }
                }
            }
            for (t, &m) in mu[i][..mfs.len()].iter().enumerate() {
                if m > 0.0 {
                    firing[i][count[i]] = t as u8;
                    count[i] += 1;
                }
            }
        }
        if n == 2 {
            // Two inputs (the passive model): the same cells in the same order, as two loops.
            for &t0 in &firing[0][..count[0]] {
                let (m0, base) = (mu[0][t0 as usize], t0 as usize * self.terms[1]);
                for &t1 in &firing[1][..count[1]] {
                    let degree = Self::and::<PRODUCT>(mu[1][t1 as usize], m0);
                    self.fire::<PRODUCT>(base + t1 as usize, degree, &mut and_alpha);
                }
            }
        } else if count[..n].iter().all(|&c| c > 0) {
            // Odometer over the firing terms' combinations, last input fastest.
            let mut pos = [0usize; INPUTS];
            'cells: loop {
                let (mut cell, mut degree) = (0, 1.0f64);
                for i in 0..n {
                    let t = firing[i][pos[i]] as usize;
                    cell = cell * self.terms[i] + t;
                    degree = Self::and::<PRODUCT>(mu[i][t], degree);
                }
                self.fire::<PRODUCT>(cell, degree, &mut and_alpha);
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
        alpha[..OUTPUTS].copy_from_slice(&and_alpha);
        if self.has_or {
            for (c, a) in alpha.iter_mut().enumerate().take(self.outputs) {
                for i in 0..n {
                    let w = &self.or_w[(c * n + i) * MAX_TERMS..];
                    for &t in &firing[i][..count[i]] {
                        let t = t as usize;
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
