//! The fuzzy passive viscoelasticity model (SPEC §3.2; 000 §2.7.2, 001 §2.4): knee angle (deg)
//! and velocity (deg/s) → passive moment (Nm), 25 AND rules with Table 3's consequents. Stage
//! 2's correction is a moment of its own ([`crate::model::moments::passive`]).

use serde::{Deserialize, Serialize};

use super::{MfShape, check_scales, normalise, physical, variable};
use crate::fuzzy::{Clause, Connective, Fis, FisError, Mf, Rule};
use crate::model::moments::{KneeMoment, KneeState};

/// Table 3 of paper 000: consequent (0 = NB … 4 = PB) for angle term (rows) × velocity term.
pub const TABLE3: [[usize; 5]; 5] = [
    [4, 4, 4, 3, 2],
    [4, 4, 3, 2, 1],
    [4, 3, 2, 1, 0],
    [3, 2, 1, 0, 0],
    [2, 1, 0, 0, 0],
];

/// Parameters of the passive model (a model file's `passive` part).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PassiveModel {
    pub shape: MfShape,
    /// NB…PB of the normalised angle.
    pub angle_terms: Vec<Mf>,
    /// NB…PB of the normalised velocity.
    pub velocity_terms: Vec<Mf>,
    /// NB…PB of the normalised moment.
    pub moment_terms: Vec<Mf>,
    /// Rule weights, row-major: angle term × 5 + velocity term.
    pub weights: Vec<f64>,
    /// `S1` (1/deg)
    pub s_angle: f64,
    /// `S2` (1/(deg/s))
    pub s_velocity: f64,
    /// `S3` (Nm)
    pub s_moment: f64,
}

impl PassiveModel {
    /// The regular partition for every variable, all weights `weight` (SPEC §3.2's start).
    pub fn regular(
        shape: MfShape,
        s_angle: f64,
        s_velocity: f64,
        s_moment: f64,
        weight: f64,
    ) -> Self {
        let terms = || (0..5).map(|j| shape.regular(j)).collect::<Vec<_>>();
        Self {
            shape,
            angle_terms: terms(),
            velocity_terms: terms(),
            moment_terms: terms(),
            weights: vec![weight; 25],
            s_angle,
            s_velocity,
            s_moment,
        }
    }

    /// Number of genes: 15 MFs × 3 + 25 + 3 = 73 (triangular) or 15 × 2 + 25 + 3 = 58.
    pub fn gene_count(shape: MfShape) -> usize {
        15 * shape.genes_per_mf() + 25 + 3
    }

    /// Flat gene vector: angle, velocity, moment terms; weights; S1, S2, S3.
    pub fn to_genes(&self) -> Vec<f64> {
        let mut g: Vec<f64> = [&self.angle_terms, &self.velocity_terms, &self.moment_terms]
            .into_iter()
            .flatten()
            .flat_map(|mf| self.shape.to_genes(mf))
            .collect();
        g.extend(&self.weights);
        g.extend([self.s_angle, self.s_velocity, self.s_moment]);
        g
    }

    pub fn from_genes(shape: MfShape, g: &[f64]) -> Self {
        assert_eq!(g.len(), Self::gene_count(shape), "passive gene count");
        let k = shape.genes_per_mf();
        let mfs: Vec<Mf> = g[..15 * k].chunks(k).map(|c| shape.from_genes(c)).collect();
        let rest = &g[15 * k..];
        Self {
            shape,
            angle_terms: mfs[0..5].to_vec(),
            velocity_terms: mfs[5..10].to_vec(),
            moment_terms: mfs[10..15].to_vec(),
            weights: rest[..25].to_vec(),
            s_angle: rest[25],
            s_velocity: rest[26],
            s_moment: rest[27],
        }
    }

    /// The 25 rules of Table 3 with this model's weights.
    fn rules(&self) -> Vec<Rule> {
        (0..25)
            .map(|r| Rule {
                antecedent: vec![Clause::Is(r / 5), Clause::Is(r % 5)],
                connective: Connective::And,
                weight: self.weights[r],
                consequent: TABLE3[r / 5][r % 5],
            })
            .collect()
    }

    /// The system on the normalised universes.
    pub fn fis(&self) -> Result<Fis, FisError> {
        if self.angle_terms.len() != 5
            || self.velocity_terms.len() != 5
            || self.moment_terms.len() != 5
        {
            return Err(FisError::Invalid(
                "the passive model has five terms per variable".into(),
            ));
        }
        if self.weights.len() != 25 {
            return Err(FisError::Invalid(format!(
                "25 rule weights expected, got {}",
                self.weights.len()
            )));
        }
        check_scales(&[
            ("s_angle", self.s_angle),
            ("s_velocity", self.s_velocity),
            ("s_moment", self.s_moment),
        ])?;
        Fis::new(
            "passive",
            vec![
                variable("angle", &self.angle_terms),
                variable("velocity", &self.velocity_terms),
            ],
            variable("moment", &self.moment_terms),
            self.rules(),
        )
    }

    /// The same system in degrees, deg/s and Nm, for MATLAB (`fesknee fis export`). It agrees
    /// with the model wherever the inputs lie inside `±1/S` (the model saturates beyond).
    pub fn physical_fis(&self) -> Result<Fis, FisError> {
        let n = self.fis()?;
        Fis::new(
            "passive",
            vec![
                physical(&n.inputs()[0], self.s_angle, true),
                physical(&n.inputs()[1], self.s_velocity, true),
            ],
            physical(n.output(), self.s_moment, false),
            n.rules().to_vec(),
        )
    }

    /// The knee moment: `M_p = S3 · FIS(clamp(S1 θ), clamp(S2 θ̇))`, θ in deg, θ̇ in deg/s.
    pub fn moment(&self) -> Result<FuzzyPassive, FisError> {
        Ok(FuzzyPassive {
            fis: self.fis()?,
            s: [self.s_angle, self.s_velocity, self.s_moment],
        })
    }
}

/// The passive model as a knee moment.
#[derive(Debug, Clone)]
pub struct FuzzyPassive {
    fis: Fis,
    s: [f64; 3],
}

impl FuzzyPassive {
    /// Passive moment (Nm) at angle (deg) and velocity (deg/s).
    pub fn eval_deg(&self, angle_deg: f64, velocity_deg_s: f64) -> f64 {
        let x = [
            normalise(self.s[0], angle_deg),
            normalise(self.s[1], velocity_deg_s),
        ];
        self.s[2] * self.fis.eval(&x)
    }
}

impl KneeMoment for FuzzyPassive {
    fn name(&self) -> &str {
        "fuzzy_passive"
    }
    fn moment(&self, s: &KneeState) -> f64 {
        self.eval_deg(s.theta.to_degrees(), s.omega.to_degrees())
    }
}
