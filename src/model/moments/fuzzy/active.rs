//! The fuzzy active-properties model (SPEC §3.3; 000 §2.8, 002 §II.C): pulsewidth (µs), knee
//! angle (deg) and velocity (deg/s) → active moment (Nm), triangular terms, two rule bases.

use serde::{Deserialize, Serialize};

use super::{MfShape, check_scales, normalise, physical, variable};
use crate::fuzzy::{Clause, Connective, Fis, FisError, Inference, Mf, Rule};
use crate::model::moments::activation::{Activation, DelayedLag};
use crate::model::moments::{KneeMoment, KneeState};

/// Which rule base the model was built with.
#[cfg_attr(feature = "tool", derive(clap::ValueEnum))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RuleBase {
    /// All 125 antecedent combinations; per rule a consequent, AND/OR and weight (000, MOGA).
    Grid125,
    /// Every antecedent combination with every consequent, AND only, 625 weights (002, GA).
    Full625,
}

impl RuleBase {
    pub fn rule_count(self) -> usize {
        match self {
            RuleBase::Grid125 => 125,
            RuleBase::Full625 => 625,
        }
    }

    /// 60 MF genes + the rule genes + 4 scaling factors: 439 or 689.
    pub fn gene_count(self) -> usize {
        60 + match self {
            RuleBase::Grid125 => 3 * 125,
            RuleBase::Full625 => 625,
        } + 4
    }
}

/// One rule: term of pulsewidth, angle and velocity (0 = NB … 4 = PB) → consequent term.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActiveRule {
    pub terms: [usize; 3],
    pub consequent: usize,
    pub connective: Connective,
    pub weight: f64,
}

/// Parameters of the active model (a model file's `active` part).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActiveModel {
    pub rule_base: RuleBase,
    pub pulsewidth_terms: Vec<Mf>,
    pub angle_terms: Vec<Mf>,
    pub velocity_terms: Vec<Mf>,
    pub moment_terms: Vec<Mf>,
    /// The rules (fewer than the rule base after [`ActiveModel::prune`]).
    pub rules: Vec<ActiveRule>,
    /// Pulsewidth scaling (1/µs)
    pub s_pulsewidth: f64,
    /// Angle scaling (1/deg)
    pub s_angle: f64,
    /// Velocity scaling (1/(deg/s))
    pub s_velocity: f64,
    /// Output scaling (Nm)
    pub s_moment: f64,
    /// The operators: the papers' min/max (SPEC §3.1), or product inference (a project
    /// extension beyond it: the muscle form, see `identify::muscle`).
    #[serde(default, skip_serializing_if = "is_min_max")]
    pub inference: Inference,
}

fn is_min_max(i: &Inference) -> bool {
    *i == Inference::MinMax
}

/// Antecedent `r` of 125 in pulsewidth-major order.
fn antecedent(r: usize) -> [usize; 3] {
    [r / 25, (r / 5) % 5, r % 5]
}

const SHAPE: MfShape = MfShape::Tri;

impl ActiveModel {
    /// Regular partitions; grid125 rules conclude a consequent chosen by `consequent(terms)`.
    pub fn regular(
        rule_base: RuleBase,
        scales: [f64; 4],
        weight: f64,
        consequent: impl Fn([usize; 3]) -> usize,
    ) -> Self {
        let terms = || (0..5).map(|j| SHAPE.regular(j)).collect::<Vec<_>>();
        let rules = match rule_base {
            RuleBase::Grid125 => (0..125)
                .map(|r| ActiveRule {
                    terms: antecedent(r),
                    consequent: consequent(antecedent(r)),
                    connective: Connective::And,
                    weight,
                })
                .collect(),
            RuleBase::Full625 => (0..625)
                .map(|r| ActiveRule {
                    terms: antecedent(r / 5),
                    consequent: r % 5,
                    connective: Connective::And,
                    weight,
                })
                .collect(),
        };
        Self {
            rule_base,
            pulsewidth_terms: terms(),
            angle_terms: terms(),
            velocity_terms: terms(),
            moment_terms: terms(),
            rules,
            s_pulsewidth: scales[0],
            s_angle: scales[1],
            s_velocity: scales[2],
            s_moment: scales[3],
            inference: Inference::MinMax,
        }
    }

    pub fn from_genes(rule_base: RuleBase, g: &[f64]) -> Self {
        assert_eq!(g.len(), rule_base.gene_count(), "active gene count");
        let mfs: Vec<Mf> = g[..60].chunks(3).map(|c| SHAPE.from_genes(c)).collect();
        let rule_genes = &g[60..g.len() - 4];
        let rules = match rule_base {
            RuleBase::Grid125 => rule_genes
                .chunks(3)
                .enumerate()
                .map(|(r, c)| ActiveRule {
                    terms: antecedent(r),
                    consequent: c[0].round().clamp(0.0, 4.0) as usize,
                    connective: if c[1].round() >= 1.0 {
                        Connective::Or
                    } else {
                        Connective::And
                    },
                    weight: c[2],
                })
                .collect(),
            RuleBase::Full625 => rule_genes
                .iter()
                .enumerate()
                .map(|(r, &w)| ActiveRule {
                    terms: antecedent(r / 5),
                    consequent: r % 5,
                    connective: Connective::And,
                    weight: w,
                })
                .collect(),
        };
        let s = &g[g.len() - 4..];
        Self {
            rule_base,
            pulsewidth_terms: mfs[0..5].to_vec(),
            angle_terms: mfs[5..10].to_vec(),
            velocity_terms: mfs[10..15].to_vec(),
            moment_terms: mfs[15..20].to_vec(),
            rules,
            s_pulsewidth: s[0],
            s_angle: s[1],
            s_velocity: s[2],
            s_moment: s[3],
            inference: Inference::MinMax,
        }
    }

    /// Flat genes (only for the unpruned rule base).
    pub fn to_genes(&self) -> Vec<f64> {
        assert_eq!(
            self.rules.len(),
            self.rule_base.rule_count(),
            "genes of a pruned model"
        );
        let mut g: Vec<f64> = [
            &self.pulsewidth_terms,
            &self.angle_terms,
            &self.velocity_terms,
            &self.moment_terms,
        ]
        .into_iter()
        .flatten()
        .flat_map(|mf| SHAPE.to_genes(mf))
        .collect();
        for r in &self.rules {
            match self.rule_base {
                RuleBase::Grid125 => g.extend([
                    r.consequent as f64,
                    if r.connective == Connective::Or {
                        1.0
                    } else {
                        0.0
                    },
                    r.weight,
                ]),
                RuleBase::Full625 => g.push(r.weight),
            }
        }
        g.extend([
            self.s_pulsewidth,
            self.s_angle,
            self.s_velocity,
            self.s_moment,
        ]);
        g
    }

    /// `Σ w` over the rules: MOGA's second objective (000 eq. 5).
    pub fn weight_sum(&self) -> f64 {
        self.rules.iter().map(|r| r.weight).sum()
    }

    /// Deletes the rules whose weight is below the average `w_ave = Σw / N` (000 eq. 6).
    /// Returns `w_ave`.
    pub fn prune(&mut self) -> f64 {
        let w_ave = self.weight_sum() / self.rules.len().max(1) as f64;
        self.rules.retain(|r| r.weight >= w_ave);
        w_ave
    }

    pub fn fis(&self) -> Result<Fis, FisError> {
        for (name, t) in [
            ("pulsewidth", &self.pulsewidth_terms),
            ("angle", &self.angle_terms),
            ("velocity", &self.velocity_terms),
            ("moment", &self.moment_terms),
        ] {
            if t.len() != 5 {
                return Err(FisError::Invalid(format!(
                    "{name} needs five terms, got {}",
                    t.len()
                )));
            }
        }
        check_scales(&[
            ("s_pulsewidth", self.s_pulsewidth),
            ("s_angle", self.s_angle),
            ("s_velocity", self.s_velocity),
            ("s_moment", self.s_moment),
        ])?;
        let rules = self
            .rules
            .iter()
            .map(|r| Rule {
                antecedent: r.terms.iter().map(|&t| Clause::Is(t)).collect(),
                connective: r.connective,
                weight: r.weight,
                consequent: r.consequent,
            })
            .collect();
        Fis::new(
            "active",
            vec![
                variable("pulsewidth", &self.pulsewidth_terms),
                variable("angle", &self.angle_terms),
                variable("velocity", &self.velocity_terms),
            ],
            variable("moment", &self.moment_terms),
            rules,
        )?
        .with_inference(self.inference)
    }

    /// The system in µs, degrees, deg/s and Nm, for MATLAB.
    /// Behind an activation stage (`activated`), the first input is the activation `a`
    /// (dimensionless), and named so.
    pub fn physical_fis(&self, activated: bool) -> Result<Fis, FisError> {
        let n = self.fis()?;
        let s = [self.s_pulsewidth, self.s_angle, self.s_velocity];
        let mut inputs: Vec<_> = n
            .inputs()
            .iter()
            .zip(s)
            .map(|(v, s)| physical(v, s, true))
            .collect();
        if activated {
            inputs[0].name = "activation".into();
        }
        Fis::new(
            "active",
            inputs,
            physical(n.output(), self.s_moment, false),
            n.rules().to_vec(),
        )?
        .with_inference(self.inference)
    }

    /// The papers' static knee moment `M_a = S4 · FIS(clamp(S_pw PW), clamp(S_θ θ),
    /// clamp(S_θ̇ θ̇))` (000 §2.8).
    pub fn moment(&self) -> Result<FuzzyActive, FisError> {
        Ok(FuzzyActive {
            fis: self.fis()?,
            s: [
                self.s_pulsewidth,
                self.s_angle,
                self.s_velocity,
                self.s_moment,
            ],
            stage: None,
        })
    }

    /// The moment behind the activation stage of SPEC §3.6: the fuzzy system's first input is
    /// the activation `a`, `τ ȧ = r(PW(t − δ)) − a`, instead of `PW`.
    pub fn activated(&self, activation: &Activation) -> Result<FuzzyActive, FisError> {
        activation.validate().map_err(FisError::Invalid)?;
        Ok(FuzzyActive {
            stage: Some((*activation, activation.lag())),
            ..self.moment()?
        })
    }

    /// [`ActiveModel::activated`] or, without an activation stage, [`ActiveModel::moment`].
    pub fn knee_moment(&self, activation: Option<&Activation>) -> Result<FuzzyActive, FisError> {
        match activation {
            Some(a) => self.activated(a),
            None => self.moment(),
        }
    }
}

/// The active model as a knee moment.
#[derive(Debug, Clone)]
pub struct FuzzyActive {
    fis: Fis,
    s: [f64; 4],
    /// The activation stage (SPEC §3.6); `None`: the papers' static model.
    stage: Option<(Activation, DelayedLag)>,
}

impl FuzzyActive {
    /// The activation stage in front of the fuzzy system; `None` for the papers' static model.
    pub fn stage(&self) -> Option<&Activation> {
        self.stage.as_ref().map(|(a, _)| a)
    }

    /// Active moment (Nm) at pulsewidth (µs; behind an activation stage: the activation),
    /// angle (deg) and velocity (deg/s).
    pub fn eval_units(&self, pw_us: f64, angle_deg: f64, velocity_deg_s: f64) -> f64 {
        let x = [
            normalise(self.s[0], pw_us),
            normalise(self.s[1], angle_deg),
            normalise(self.s[2], velocity_deg_s),
        ];
        self.s[3] * self.fis.eval(&x)
    }
}

impl KneeMoment for FuzzyActive {
    fn name(&self) -> &str {
        "fuzzy_active"
    }
    /// Behind an activation stage, no activation is no moment: a muscle with no fibre recruited
    /// produces no force, whatever the fuzzy map says there.
    fn moment(&self, s: &KneeState) -> f64 {
        let input = match &self.stage {
            Some((_, lag)) if lag.value() <= 0.0 => return 0.0,
            Some((_, lag)) => lag.value(),
            None => s.pulsewidth_us,
        };
        self.eval_units(input, s.theta.to_degrees(), s.omega.to_degrees())
    }

    fn advance(&mut self, s: &KneeState, dt: f64) {
        if let Some((a, lag)) = &mut self.stage {
            lag.advance(s.t, a.recruitment(s.pulsewidth_us), dt);
        }
    }

    fn activation(&self) -> Option<f64> {
        self.stage.as_ref().map(|(_, lag)| lag.value())
    }

    fn internal_state(&self, out: &mut Vec<(&'static str, f64)>) {
        if let Some((_, lag)) = &self.stage {
            out.push(("activation", lag.value()));
        }
    }
}
