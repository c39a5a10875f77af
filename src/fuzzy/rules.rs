//! Rules: one antecedent clause per input, a connective, a weight and a consequent term.

use serde::{Deserialize, Serialize};

/// What a rule says about one input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Clause {
    /// Don't care: 1 in an AND rule, 0 in an OR rule (SPEC §3.1).
    Any,
    /// The input is term `i` (0-based).
    Is(usize),
    /// The input is not term `i`: `1 − μ`.
    IsNot(usize),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Connective {
    And,
    Or,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rule {
    pub antecedent: Vec<Clause>,
    pub connective: Connective,
    /// In [0, 1]; firing strength = weight × antecedent.
    pub weight: f64,
    /// Output term (0-based).
    pub consequent: usize,
}

impl Rule {
    /// Firing strength given the membership degrees `mu[input][term]`: weight × antecedent,
    /// AND by `inference` (SPEC §3.1: min; product inference: prod), OR = max.
    #[inline]
    pub fn firing(&self, mu: &[[f64; super::MAX_TERMS]], inference: super::Inference) -> f64 {
        let degree = |(i, clause): (usize, &Clause)| match *clause {
            Clause::Any => None,
            Clause::Is(t) => Some(mu[i][t]),
            Clause::IsNot(t) => Some(1.0 - mu[i][t]),
        };
        let clauses = self.antecedent.iter().enumerate().filter_map(degree);
        let antecedent = match self.connective {
            Connective::And => clauses.fold(1.0, |a, b| inference.and(a, b)),
            Connective::Or => clauses.fold(0.0, f64::max),
        };
        self.weight * antecedent
    }
}
