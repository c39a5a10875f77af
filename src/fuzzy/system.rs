//! The fuzzy inference system and its evaluation (SPEC §3.1).

use serde::{Deserialize, Serialize};

use super::defuzz::{Defuzz, exact_centroid, sampled_centroid};
use super::{Clause, MAX_INPUTS, MAX_TERMS, Mf, Rule, SAMPLES};

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FisError {
    #[error("{0}")]
    Invalid(String),
    #[error("{path}:{line}: {message}")]
    File {
        path: String,
        line: usize,
        message: String,
    },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Term {
    pub name: String,
    pub mf: Mf,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Variable {
    pub name: String,
    pub range: [f64; 2],
    pub terms: Vec<Term>,
}

/// A Mamdani system with one output. Build with [`Fis::new`], which validates and tabulates the
/// output terms at the centroid's sample points.
#[derive(Debug, Clone, PartialEq)]
pub struct Fis {
    pub name: String,
    inputs: Vec<Variable>,
    output: Variable,
    rules: Vec<Rule>,
    defuzz: Defuzz,
    /// The centroid's sample points over the output range.
    points: [f64; SAMPLES],
    /// `table[j][k]`: output term `j` at sample point `k`.
    table: Vec<[f64; SAMPLES]>,
}

fn invalid(message: String) -> FisError {
    FisError::Invalid(message)
}

impl Fis {
    pub fn new(
        name: impl Into<String>,
        inputs: Vec<Variable>,
        output: Variable,
        rules: Vec<Rule>,
    ) -> Result<Self, FisError> {
        if inputs.is_empty() || inputs.len() > MAX_INPUTS {
            return Err(invalid(format!(
                "a system has 1 to {MAX_INPUTS} inputs, got {}",
                inputs.len()
            )));
        }
        for v in inputs.iter().chain([&output]) {
            let [lo, hi] = v.range;
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(invalid(format!(
                    "variable `{}`: range [{lo} {hi}] must be increasing",
                    v.name
                )));
            }
            if v.terms.is_empty() || v.terms.len() > MAX_TERMS {
                return Err(invalid(format!(
                    "variable `{}`: 1 to {MAX_TERMS} terms, got {}",
                    v.name,
                    v.terms.len()
                )));
            }
            for t in &v.terms {
                t.mf.validate().map_err(|m| {
                    invalid(format!("variable `{}`, term `{}`: {m}", v.name, t.name))
                })?;
            }
        }
        for (r, rule) in rules.iter().enumerate() {
            let n = r + 1;
            if rule.antecedent.len() != inputs.len() {
                return Err(invalid(format!(
                    "rule {n}: {} clauses for {} inputs",
                    rule.antecedent.len(),
                    inputs.len()
                )));
            }
            for (clause, v) in rule.antecedent.iter().zip(&inputs) {
                if let Clause::Is(t) | Clause::IsNot(t) = *clause
                    && t >= v.terms.len()
                {
                    return Err(invalid(format!(
                        "rule {n}: input `{}` has no term {}",
                        v.name,
                        t + 1
                    )));
                }
            }
            if rule.consequent >= output.terms.len() {
                return Err(invalid(format!(
                    "rule {n}: output has no term {}",
                    rule.consequent + 1
                )));
            }
            if !(0.0..=1.0).contains(&rule.weight) {
                return Err(invalid(format!(
                    "rule {n}: weight {} outside [0, 1]",
                    rule.weight
                )));
            }
        }
        let points: [f64; SAMPLES] = std::array::from_fn(|k| sample_point(output.range, k));
        let table = output
            .terms
            .iter()
            .map(|t| points.map(|y| t.mf.eval(y)))
            .collect();
        Ok(Self {
            name: name.into(),
            inputs,
            output,
            rules,
            defuzz: Defuzz::Sampled,
            points,
            table,
        })
    }

    /// Selects the defuzzifier. [`Defuzz::Exact`] needs piecewise-linear output terms.
    pub fn with_defuzz(mut self, defuzz: Defuzz) -> Result<Self, FisError> {
        if defuzz == Defuzz::Exact
            && self
                .output
                .terms
                .iter()
                .any(|t| t.mf.breakpoints().is_none())
        {
            return Err(invalid(
                "the exact centroid needs piecewise-linear output terms (trimf, trapmf)".into(),
            ));
        }
        self.defuzz = defuzz;
        Ok(self)
    }

    pub fn inputs(&self) -> &[Variable] {
        &self.inputs
    }

    pub fn output(&self) -> &Variable {
        &self.output
    }

    pub fn rules(&self) -> &[Rule] {
        &self.rules
    }

    pub fn defuzz(&self) -> Defuzz {
        self.defuzz
    }

    /// Firing strength per output term: max over the rules that conclude it (the shortcut of
    /// SPEC §3.1; it leaves max-of-min aggregation unchanged). `x.len()` must equal the
    /// number of inputs. Inputs outside their range are evaluated as given (MATLAB warns only).
    pub fn term_strengths(&self, x: &[f64]) -> [f64; MAX_TERMS] {
        assert_eq!(x.len(), self.inputs.len(), "one value per input");
        let mut mu = [[0.0; MAX_TERMS]; MAX_INPUTS];
        for ((row, v), &xi) in mu.iter_mut().zip(&self.inputs).zip(x) {
            for (m, t) in row.iter_mut().zip(&v.terms) {
                *m = t.mf.eval(xi);
            }
        }
        let mut alpha = [0.0f64; MAX_TERMS];
        for rule in &self.rules {
            let w = rule.firing(&mu);
            let a = &mut alpha[rule.consequent];
            *a = a.max(w);
        }
        alpha
    }

    /// Crisp output for crisp inputs (min/max/min/max/centroid, SPEC §3.1). Allocates nothing.
    pub fn eval(&self, x: &[f64]) -> f64 {
        let alpha = self.term_strengths(x);
        let alpha = &alpha[..self.output.terms.len()];
        match self.defuzz {
            Defuzz::Sampled => {
                sampled_centroid(self.output.range, &self.points, &self.table, alpha)
            }
            Defuzz::Exact => exact_centroid(&self.output, alpha),
        }
    }
}

/// Sample point `k` of `SAMPLES` evenly spaced over `range`, both ends included.
pub fn sample_point([lo, hi]: [f64; 2], k: usize) -> f64 {
    lo + (hi - lo) * k as f64 / (SAMPLES - 1) as f64
}
