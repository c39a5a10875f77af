//! The fuzzy inference system and its evaluation (SPEC §3.1).

use serde::{Deserialize, Serialize};

use super::compiled::Compiled;
use super::defuzz::{Defuzz, exact_centroid, sampled_centroid};
use super::{Clause, Inference, MAX_INPUTS, MAX_TERMS, Mf, Rule, SAMPLES};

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
    inference: Inference,
    /// `(S_j, M_j)`: sampled area and first moment of output term `j` (product inference).
    moments: Vec<(f64, f64)>,
    /// The centroid's sample points over the output range.
    points: [f64; SAMPLES],
    /// `table[j][k]`: output term `j` at sample point `k`.
    table: Vec<[f64; SAMPLES]>,
    /// Sample points `lo..hi` outside which output term `j` is zero.
    support: Vec<(usize, usize)>,
    /// The rules as flat tables, when every rule names one term of every input.
    compiled: Option<Compiled>,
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
                        u128::from(t as u64) + 1
                    )));
                }
            }
            if rule.consequent >= output.terms.len() {
                return Err(invalid(format!(
                    "rule {n}: output has no term {}",
                    u128::from(rule.consequent as u64) + 1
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
        let table: Vec<[f64; SAMPLES]> = output
            .terms
            .iter()
            .map(|t| points.map(|y| t.mf.eval(y)))
            .collect();
        let support = table
            .iter()
            .map(|row| {
                let lo = row.iter().position(|&v| v > 0.0).unwrap_or(0);
                let hi = row.iter().rposition(|&v| v > 0.0).map_or(0, |k| k + 1);
                (lo, hi.max(lo))
            })
            .collect();
        let compiled = Compiled::new(&inputs, output.terms.len(), &rules, Inference::MinMax);
        let moments = table
            .iter()
            .map(|row| {
                let area: f64 = row.iter().sum();
                let moment: f64 = row.iter().zip(&points).map(|(m, y)| m * y).sum();
                (area, moment)
            })
            .collect();
        Ok(Self {
            name: name.into(),
            inputs,
            output,
            rules,
            defuzz: Defuzz::Sampled,
            inference: Inference::MinMax,
            moments,
            points,
            table,
            support,
            compiled,
        })
    }

    /// Selects the operators (the default is [`Inference::MinMax`]). Product inference takes
    /// the sampled centroid.
    pub fn with_inference(mut self, inference: Inference) -> Result<Self, FisError> {
        if inference == Inference::Product && self.defuzz == Defuzz::Exact {
            return Err(invalid(
                "product inference takes the sampled centroid, not the exact one".into(),
            ));
        }
        self.compiled = Compiled::new(
            &self.inputs,
            self.output.terms.len(),
            &self.rules,
            inference,
        );
        self.inference = inference;
        Ok(self)
    }

    pub fn inference(&self) -> Inference {
        self.inference
    }

    /// `(S_j, M_j)`: sampled area and first moment of each output term (product inference's
    /// centroid is `Σ α_j M_j / Σ α_j S_j`).
    pub fn output_moments(&self) -> &[(f64, f64)] {
        &self.moments
    }

    /// Selects the defuzzifier. [`Defuzz::Exact`] needs piecewise-linear output terms and
    /// min/max inference.
    pub fn with_defuzz(mut self, defuzz: Defuzz) -> Result<Self, FisError> {
        if defuzz == Defuzz::Exact && self.inference == Inference::Product {
            return Err(invalid("the exact centroid needs min/max inference".into()));
        }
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

    /// Firing strength per output term: max (product inference: sum) over the rules that
    /// conclude it (the shortcut of SPEC §3.1; it leaves the aggregation unchanged).
    /// `x.len()` must equal the number of inputs. Inputs outside their range are evaluated as
    /// given (MATLAB warns only).
    pub fn term_strengths(&self, x: &[f64]) -> [f64; MAX_TERMS] {
        match &self.compiled {
            Some(c) => {
                assert_eq!(x.len(), self.inputs.len(), "one value per input");
                c.strengths(x)
            }
            None => self.rule_by_rule(&self.memberships(x)),
        }
    }

    /// [`Fis::term_strengths`] rule by rule, without the compiled tables: the reference the
    /// compiled path is tested against.
    pub fn term_strengths_generic(&self, x: &[f64]) -> [f64; MAX_TERMS] {
        self.rule_by_rule(&self.memberships(x))
    }

    /// Whether evaluation uses the compiled tables (every rule names one term of every input).
    pub fn is_compiled(&self) -> bool {
        self.compiled.is_some()
    }

    /// `mu[input][term]` at `x`.
    fn memberships(&self, x: &[f64]) -> [[f64; MAX_TERMS]; MAX_INPUTS] {
        assert_eq!(x.len(), self.inputs.len(), "one value per input");
        let mut mu = [[0.0; MAX_TERMS]; MAX_INPUTS];
        for ((row, v), &xi) in mu.iter_mut().zip(&self.inputs).zip(x) {
            for (m, t) in row.iter_mut().zip(&v.terms) {
                *m = t.mf.eval(xi);
            }
        }
        mu
    }

    fn rule_by_rule(&self, mu: &[[f64; MAX_TERMS]; MAX_INPUTS]) -> [f64; MAX_TERMS] {
        let mut alpha = [0.0f64; MAX_TERMS];
        for rule in &self.rules {
            let w = rule.firing(mu, self.inference);
            let a = &mut alpha[rule.consequent];
            *a = self.inference.aggregate(*a, w);
        }
        alpha
    }

    /// Crisp output for crisp inputs (min/max/min/max/centroid, SPEC §3.1). Allocates nothing.
    pub fn eval(&self, x: &[f64]) -> f64 {
        self.defuzzify(&self.term_strengths(x))
    }

    /// [`Fis::eval`] rule by rule (see [`Fis::term_strengths_generic`]).
    pub fn eval_generic(&self, x: &[f64]) -> f64 {
        self.defuzzify(&self.term_strengths_generic(x))
    }

    /// The crisp output of the output terms' firing strengths `alpha` (clip, aggregate,
    /// defuzzify).
    pub fn defuzzify(&self, alpha: &[f64; MAX_TERMS]) -> f64 {
        let alpha = &alpha[..self.output.terms.len()];
        if self.inference == Inference::Product {
            // Σ_k Σ_j α_j μ_j(y_k) y_k / Σ_k Σ_j α_j μ_j(y_k), summed term by term.
            let (mut num, mut den) = (0.0, 0.0);
            for (&a, &(area, moment)) in alpha.iter().zip(&self.moments) {
                num += a * moment;
                den += a * area;
            }
            return if den > 0.0 {
                num / den
            } else {
                0.5 * (self.output.range[0] + self.output.range[1])
            };
        }
        match self.defuzz {
            Defuzz::Sampled => sampled_centroid(
                self.output.range,
                &self.points,
                &self.table,
                &self.support,
                alpha,
            ),
            Defuzz::Exact => exact_centroid(&self.output, alpha),
        }
    }
}

/// Sample point `k` of `SAMPLES` evenly spaced over `range`, both ends included.
pub fn sample_point([lo, hi]: [f64; 2], k: usize) -> f64 {
    lo + (hi - lo) * k as f64 / (SAMPLES - 1) as f64
}
