//! The stage-2 identification problem (000 §2.8, 002 §II.C; SPEC §3.3, §3.6): a candidate
//! active model (and activation stage) on the FES trial, from rest at the model's own passive
//! equilibrium, driven by the pulsewidth programme that was delivered; scored by the MSE (deg²)
//! between measured and simulated angles, and for the papers' MOGA also by Σ weights.
//!
//! Genes: the active model's (439 grid125 / 689 full625, SPEC §3.3) and, with the activation
//! stage (SPEC §3.6), `τ`, `δ`, the recruitment threshold and scale within the subject's
//! `[activation]` ranges (the papers' MOGA and GA; the default fit searches
//! [`super::muscle`]'s smaller muscle form over this problem).

use super::prior::{self, NodeGrid};
use super::{Evaluator, TrialSeries};
use crate::dynamics::RigidShankFoot;
use crate::engine::{LegModel, LegSetup, Stepping, UrdfError};
use crate::formats::stimulation::PulseTrain;
use crate::fuzzy::{Inference, Mf};
use crate::model::moments::MomentSet;
use crate::model::moments::activation::Activation;
use crate::model::moments::fuzzy::{ActiveModel, RuleBase};
use crate::model::moments::passive::Passive;
use crate::model::subject::{BodyParams, Subject};
use crate::model::{ActivationMode, ActiveOptimizer, ModelFile, Stage2Settings};
use crate::optim::checkpoint::CheckpointError;
use crate::optim::problem::mean_square;
use crate::optim::{Gene, LeastSquares, MultiProblem};
use crate::sim::Backend;
use rayon::prelude::*;

/// What keeps a stage-2 fit from starting.
#[derive(Debug, thiserror::Error)]
pub enum Stage2Error {
    #[error("{0} has no stage-1 body and passive model: fit stage 1 (the pendulum test) first")]
    NoStage1(String),
    #[error(
        "the stage-1 model has no rest angle between −60° and 80° (gravity and its passive moment never balance)"
    )]
    NoRest,
    #[error("the stage-1 passive model is invalid: {0}")]
    Passive(#[from] crate::fuzzy::FisError),
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    #[error("{0} has no active model: fit stage 2 (the FES trial) first")]
    NoActive(String),
    #[error(
        "refining the passive model needs the pendulum trial it was fitted on: give it, or hold the stage-1 passive model (passive held)"
    )]
    NoPendulum,
    #[error(
        "refining the passive model needs the pendulum trial of stage 1, and the file its record names ({0}) is not there: give the trial, or hold the stage-1 passive model"
    )]
    NoStage1Data(String),
    #[error(transparent)]
    Import(#[from] crate::formats::import::ImportError),
    #[error(
        "the trial is not stimulated: no pulsewidth above 0 µs in the programme (a programme file is read on its trial file's clock, from the trial's first sample)"
    )]
    Unstimulated,
    #[error(
        "the programme delivers no pulse while the trial runs (its samples span 0–{trial_s:.2} s from the first, its first pulse is at {first_pulse_s:.2} s): a programme file's time_s is read on the trial file's clock, so both must come from the same recording"
    )]
    NoPulseInTrial { first_pulse_s: f64, trial_s: f64 },
    #[error("{0}")]
    Checkpoint(#[from] CheckpointError),
    #[error("{0}")]
    Fit(#[from] super::FitError),
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    #[error(transparent)]
    Setting(#[from] crate::model::SettingError),
}

/// The stage-2 identification problem.
#[derive(Clone)]
pub struct ActiveProblem {
    pub evaluator: Evaluator,
    pub body: BodyParams,
    pub passive: Passive,
    /// The model's rest angle (rad).
    pub rest: f64,
    /// Where the leg starts and how the sensor reads it.
    pub start: Start,
    pub rule_base: RuleBase,
    pub activation: ActivationMode,
    pub programme: PulseTrain,
    genes: Vec<Gene>,
}

/// Where an FES trial's leg starts and how its sensor reads it (SPEC §4.5, project extension).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// At the model's rest angle, the sensor read as it is (a single trial's fit).
    ModelRest,
    /// At the model's rest angle; the sensor, zeroed elsewhere, reads that rest as the trial's
    /// measured one (deg), so every simulated angle is offset by `measured − model rest`.
    Zeroed { measured_deg: f64 },
    /// At the trial's own measured rest (deg), the sensor read as it is.
    MeasuredRest { measured_deg: f64 },
}

/// Samples before the first pulse a trial's own rest needs.
pub const MIN_REST_SAMPLES: usize = 5;
/// Nominal pulsewidth range the active model's input covers (µs, SPEC §4.4: 0–500).
const PULSEWIDTH_RANGE_US: f64 = 500.0;
/// Angle range the prior's angle terms span (deg): from hanging a little flexed to horizontal.
const ANGLE_RANGE_DEG: [f64; 2] = [-10.0, 90.0];

impl ActiveProblem {
    /// The problem of fitting `model`'s active part (body and passive from stage 1) to `trial`
    /// driven by `programme`.
    pub fn new(
        trial: TrialSeries,
        programme: PulseTrain,
        subject: &Subject,
        leg: LegModel,
        model: &ModelFile,
        settings: &Stage2Settings,
    ) -> Result<Self, Stage2Error> {
        let (Some(body), Some(passive)) = (model.body, model.passive_model()) else {
            return Err(Stage2Error::NoStage1(model.subject.clone()));
        };
        model.check_subject(subject)?;
        let Some(first_pulse_s) = programme.first_pulse_s() else {
            return Err(Stage2Error::Unstimulated);
        };
        let trial_s = trial.duration_s();
        if first_pulse_s > trial_s {
            return Err(Stage2Error::NoPulseInTrial {
                first_pulse_s,
                trial_s,
            });
        }
        let rest = rest_of(&body, &passive, &trial)?.ok_or(Stage2Error::NoRest)?;
        let max_pw = programme
            .pulsewidths_us
            .iter()
            .fold(0.0f64, |m, &p| m.max(p));
        let mut genes = super::genes::active_genes(
            settings.rule_base,
            max_pw,
            trial.max_abs_angle(),
            trial.max_abs_velocity(),
        );
        if settings.activation == ActivationMode::Dynamic {
            let r = subject.activation_ranges();
            // The fuzzy system reads the activation a ∈ [0, 1], not the pulsewidth.
            let n = settings.rule_base.gene_count();
            genes[n - 4] = Gene::real(0.5, 2.0);
            for p in [r.time_constant_s, r.delay_s, r.threshold_us, r.scale_us] {
                genes.push(Gene::real(p.range[0], p.range[1]));
            }
        }
        // Always the rapier scene: the fit's answer comes from the engine.
        let evaluator = Evaluator::new(trial, subject, leg, Backend::Rapier, settings.stepping())?
            .with_stimulation(Some(programme.clone()));
        Ok(Self {
            evaluator,
            body,
            passive,
            rest,
            start: Start::ModelRest,
            rule_base: settings.rule_base,
            activation: settings.activation,
            programme,
            genes,
        })
    }

    /// The FES trial of a complete model (to validate or simulate it), with the settings the
    /// model was fitted with, or the defaults that match its parts.
    pub fn for_model(
        trial: TrialSeries,
        programme: PulseTrain,
        subject: &Subject,
        leg: LegModel,
        model: &ModelFile,
    ) -> Result<Self, Stage2Error> {
        let settings = Self::settings_of(model)?;
        Self::new(trial, programme, subject, leg, model, &settings)
    }

    /// The settings a complete model was fitted with, or the defaults that match its parts.
    pub fn settings_of(model: &ModelFile) -> Result<Stage2Settings, Stage2Error> {
        let active = model
            .active
            .as_ref()
            .ok_or_else(|| Stage2Error::NoActive(model.subject.clone()))?;
        Ok(match &model.stage2 {
            Some(fit) => fit.settings.clone(),
            None => {
                let mode = if model.activation.is_some() {
                    ActivationMode::Dynamic
                } else {
                    ActivationMode::Static
                };
                Stage2Settings {
                    rule_base: active.rule_base,
                    ..Stage2Settings::defaults(ActiveOptimizer::Lm, mode, 1)
                }
            }
        })
    }

    /// The same problem with another passive model (a refined one): its own rest angle.
    pub fn refined(&self, passive: &Passive) -> Result<Self, Stage2Error> {
        let rest =
            rest_of(&self.body, passive, &self.evaluator.trial)?.ok_or(Stage2Error::NoRest)?;
        Ok(Self {
            passive: passive.clone(),
            rest,
            ..self.clone()
        })
    }

    /// The trial's own rest (deg): the median of its samples before the first pulse, if there
    /// are at least [`MIN_REST_SAMPLES`] of them.
    pub fn measured_rest_deg(&self) -> Option<f64> {
        let first = self.programme.first_pulse_s()?;
        let trial = &self.evaluator.trial;
        let mut before: Vec<f64> = trial
            .time_s
            .iter()
            .zip(&trial.angle_deg)
            .filter(|(t, _)| **t < first)
            .map(|(_, a)| *a)
            .collect();
        if before.len() < MIN_REST_SAMPLES {
            return None;
        }
        before.sort_by(f64::total_cmp);
        let n = before.len();
        Some(if n % 2 == 1 {
            before[n / 2]
        } else {
            0.5 * (before[n / 2 - 1] + before[n / 2])
        })
    }

    /// The same problem started as `start` says.
    pub fn starting(&self, start: Start) -> Self {
        Self {
            start,
            ..self.clone()
        }
    }

    /// The sensor's offset (deg) for a leg started at `theta0` (rad): measured = simulated +
    /// offset; 0 unless the sensor is zeroed on the trial's own rest.
    pub fn offset_deg(&self, theta0: f64) -> f64 {
        match self.start {
            Start::Zeroed { measured_deg } => measured_deg - theta0.to_degrees(),
            Start::ModelRest | Start::MeasuredRest { .. } => 0.0,
        }
    }

    /// The angle (deg) the sensor reads at the trial's start: the model's rest, or the trial's
    /// own where the leg starts there or the sensor is zeroed on it.
    pub fn start_deg(&self) -> f64 {
        match self.start {
            Start::ModelRest => self.rest.to_degrees(),
            Start::Zeroed { measured_deg } | Start::MeasuredRest { measured_deg } => measured_deg,
        }
    }

    /// The same problem simulated at another stepping.
    pub fn with_stepping(&self, stepping: Stepping) -> Self {
        Self {
            evaluator: self.evaluator.with_stepping(stepping),
            ..self.clone()
        }
    }

    /// The active model and activation stage of a gene vector.
    pub fn decode(&self, x: &[f64]) -> (ActiveModel, Option<Activation>) {
        let n = self.rule_base.gene_count();
        let activation = (self.activation == ActivationMode::Dynamic).then(|| Activation {
            time_constant_s: x[n],
            deactivation_time_constant_s: None,
            delay_s: x[n + 1],
            threshold_us: x[n + 2],
            scale_us: x[n + 3],
        });
        (ActiveModel::from_genes(self.rule_base, &x[..n]), activation)
    }

    /// The leg of the FES trial for a model: at the model's rest angle, passive and active
    /// moments; `None` if the active model is invalid.
    pub fn leg(&self, active: &ActiveModel, activation: Option<&Activation>) -> Option<LegSetup> {
        self.leg_with(
            &self.passive,
            Box::new(active.knee_moment(activation).ok()?),
        )
    }

    /// The leg of the FES trial under `passive` and any active moment, from the rest angle of
    /// `passive` (or the trial's measured rest, as [`ActiveProblem::start`] says); `None` if
    /// `passive` is invalid or gravity and it never balance.
    pub fn leg_with(
        &self,
        passive: &Passive,
        active: Box<dyn crate::model::moments::KneeMoment>,
    ) -> Option<LegSetup> {
        let mut moments = passive.moment().ok()?.into_moments();
        moments.push(active);
        let theta0 = match self.start {
            Start::MeasuredRest { measured_deg } => measured_deg.to_radians(),
            _ if *passive == self.passive => self.rest,
            _ => rest_of(&self.body, passive, &self.evaluator.trial).ok()??,
        };
        Some(LegSetup {
            body: self.body,
            moments: MomentSet::new(moments),
            theta0,
            omega0: 0.0,
        })
    }

    /// Simulated angles (deg) at the trial's times.
    pub fn predict(
        &self,
        active: &ActiveModel,
        activation: Option<&Activation>,
    ) -> Option<Vec<f64>> {
        self.evaluator.predict(self.leg(active, activation)?)
    }

    /// The full trajectory of a model on the trial (angles, moments, activation, link poses),
    /// for recordings.
    pub fn trajectory(
        &self,
        active: &ActiveModel,
        activation: Option<&Activation>,
    ) -> Option<crate::sim::Trajectory> {
        let leg = self.leg(active, activation)?;
        let mut plant = crate::engine::EngineLeg::new(
            &self.evaluator.leg,
            &leg.body,
            leg.theta0,
            0.0,
            self.evaluator.stepping,
        )
        .ok()?;
        let mut moments = leg.moments;
        let t_end = self.evaluator.trial.time_s.last().copied().unwrap_or(0.0);
        let steps = (t_end / self.evaluator.stepping.dt).ceil() as usize;
        let pw = |t: f64| self.programme.at(t);
        crate::sim::simulate(&mut plant, &mut moments, &pw, steps).ok()
    }

    /// Training MSE (deg²) of a model.
    pub fn mse(&self, active: &ActiveModel, activation: Option<&Activation>) -> f64 {
        let r = self
            .evaluator
            .residuals_all(vec![self.leg(active, activation)]);
        mean_square(r[0].as_deref())
    }

    /// The equation-error start (see [`prior`]): the frame every map shares (the fuzzy model's
    /// scales, membership functions at a physiological partition) and, for each activation
    /// stage of a grid over the subject's ranges, the node values `F` of the smooth
    /// angle–velocity map fitted to the moment the data needed (`M = a · F`; the static model
    /// the same with `a = r(PW)`, no lag) and that fit's cost.
    pub fn prior_nodes(
        &self,
        subject: &Subject,
        (smoothness, flatness): (f64, f64),
        [n_tau, n_delay, n_threshold, n_scale]: [usize; 4],
    ) -> (PriorFrame, Vec<(Activation, Vec<f64>, f64)>) {
        let trial = &self.evaluator.trial;
        let d = prior::derivatives(trial);
        let passive = self.passive.moment().expect("checked in new");
        let needed = prior::required_moment(&self.body, &passive, &d);
        let n = self.rule_base.gene_count();
        let bound = |i: usize, v: f64| self.genes[i].clamp(v);
        let dynamic = self.activation == ActivationMode::Dynamic;
        // The first input spans the activation [0, 1], or the pulsewidths 0–500 µs.
        let s_input = bound(
            n - 4,
            if dynamic {
                1.0
            } else {
                1.0 / PULSEWIDTH_RANGE_US
            },
        );
        let s_angle = bound(n - 3, 1.0 / ANGLE_RANGE_DEG[1]);
        let s_velocity = bound(n - 2, 0.8 / trial.max_abs_velocity());
        let spaced = |lo: f64, hi: f64| -> Vec<f64> {
            (0..5).map(|j| lo + (hi - lo) * j as f64 / 4.0).collect()
        };
        let grid = NodeGrid {
            nodes: [
                spaced(s_angle * ANGLE_RANGE_DEG[0], s_angle * ANGLE_RANGE_DEG[1]),
                spaced(-1.0, 1.0),
            ],
        };
        let x: Vec<[f64; 2]> = d
            .iter()
            .map(|&[theta, omega, _]| {
                [
                    (s_angle * theta.to_degrees()).clamp(-1.0, 1.0),
                    (s_velocity * omega.to_degrees()).clamp(-1.0, 1.0),
                ]
            })
            .collect();
        let r = subject.activation_ranges();
        let span = |p: crate::model::subject::Param, k: usize| -> Vec<f64> {
            (0..k)
                .map(|i| p.range[0] + (p.range[1] - p.range[0]) * i as f64 / (k - 1).max(1) as f64)
                .collect()
        };
        let lags: Vec<(f64, f64)> = if dynamic {
            span(r.time_constant_s, n_tau)
                .into_iter()
                .flat_map(|t| span(r.delay_s, n_delay).into_iter().map(move |d| (t, d)))
                .collect()
        } else {
            vec![(0.0, 0.0)]
        };
        let recruitments: Vec<(f64, f64)> = span(r.threshold_us, n_threshold)
            .into_iter()
            .flat_map(|t| span(r.scale_us, n_scale).into_iter().map(move |s| (t, s)))
            .collect();
        // The output range: the moments the data needed (their 99th percentile of |M|).
        let peak = {
            let mut m: Vec<f64> = needed.iter().map(|v| v.abs()).collect();
            m.sort_by(f64::total_cmp);
            m[(m.len() * 99 / 100).min(m.len() - 1)]
        };
        let per_node = trial.time_s.len() as f64 / 25.0;
        let weights = (smoothness * per_node, flatness * per_node);
        let stages: Vec<Activation> = lags
            .iter()
            .flat_map(|&(tau, delay)| {
                recruitments
                    .iter()
                    .map(move |&(threshold, scale)| Activation {
                        time_constant_s: tau,
                        deactivation_time_constant_s: None,
                        delay_s: delay,
                        threshold_us: threshold,
                        scale_us: scale,
                    })
            })
            .collect();
        let nodes = stages
            .into_par_iter()
            .map(|stage| {
                let gain = if dynamic {
                    prior::activation_at(&self.programme, &trial.time_s, &stage, 0.001)
                } else {
                    trial
                        .time_s
                        .iter()
                        .map(|&t| stage.recruitment(self.programme.at(t)))
                        .collect()
                };
                let (nodes, cost) = grid.fit(&x, &gain, &needed, weights);
                (stage, nodes, cost)
            })
            .collect();
        let frame = PriorFrame {
            s_input,
            s_angle,
            s_velocity,
            // Node moments up to 0.8 S4 ≈ 2.7 × the peak: room for a map divided by an
            // activation well below 1.
            s_moment: bound(n - 1, peak / 0.3),
            grid,
        };
        (frame, nodes)
    }

    /// The full625 product-inference fuzzy model whose node (j, k) gives `a_j · F_k` (node
    /// moments `F` in Nm, clamped to ±0.8 `S4`): exact between the nodes too (multilinear),
    /// along the activation as well, so it is `a · F` (project method beyond SPEC §3.1's
    /// min/max, SPEC §3.6's muscle form).
    pub fn prior_active(&self, stage: Activation, f: &[f64], frame: &PriorFrame) -> ActiveModel {
        let dynamic = self.activation == ActivationMode::Dynamic;
        let PriorFrame {
            s_input,
            s_angle,
            s_velocity,
            s_moment,
            ref grid,
        } = *frame;
        let input_nodes: Vec<f64> = (0..5).map(|j| j as f64 / 4.0).collect();
        // Node value of input node j: a_j · F, a_j the activation (dynamic) or r(PW_j).
        let gain_at = |j: usize| {
            if dynamic {
                input_nodes[j]
            } else {
                stage.recruitment(input_nodes[j] / s_input)
            }
        };
        let tri = |c: &[f64]| -> Vec<Mf> {
            let w = c[1] - c[0];
            c.iter()
                .map(|&b| Mf::Trimf {
                    a: b - w,
                    b,
                    c: b + w,
                })
                .collect()
        };
        let mut model = ActiveModel::regular(
            RuleBase::Full625,
            [s_input, s_angle, s_velocity, s_moment],
            1.0,
            |_| 2,
        );
        model.pulsewidth_terms = tri(&input_nodes);
        model.angle_terms = tri(&grid.nodes[0]);
        model.velocity_terms = tri(&grid.nodes[1]);
        model.inference = Inference::Product;
        let output = model.fis().expect("a regular model");
        for j in 0..5 {
            for (k, &v) in f.iter().enumerate() {
                let cell = j * 25 + k;
                let target = (gain_at(j) * v / s_moment).clamp(-0.8, 0.8);
                for (c, w) in product_weights(&output, target).iter().enumerate() {
                    model.rules[cell * 5 + c].weight = *w;
                }
            }
        }
        model
    }
}

/// What every equation-error map of one problem shares: the fuzzy model's scales (`S4` from
/// the moments the data needed) and the node grid of angle and velocity (normalised).
#[derive(Debug, Clone, PartialEq)]
pub struct PriorFrame {
    pub s_input: f64,
    pub s_angle: f64,
    pub s_velocity: f64,
    pub s_moment: f64,
    pub grid: NodeGrid,
}

/// Weights of the five consequents of one cell whose output under product inference is
/// `target`: the two terms whose centroids `ȳ_c = M_c/S_c` bracket it, mixed linearly with
/// `Σ_c w_c S_c` the same for every cell (the smallest `S_c`), so that between cells the
/// output interpolates the cells' targets multilinearly.
fn product_weights(output: &crate::fuzzy::Fis, target: f64) -> [f64; 5] {
    let m = output.output_moments();
    let centroid = |c: usize| m[c].1 / m[c].0;
    let d = m.iter().map(|t| t.0).fold(f64::INFINITY, f64::min);
    let c = (0..4).find(|&c| target <= centroid(c + 1)).unwrap_or(3);
    let lambda = ((target - centroid(c)) / (centroid(c + 1) - centroid(c))).clamp(0.0, 1.0);
    let mut w = [0.0; 5];
    w[c] = (1.0 - lambda) * d / m[c].0;
    w[c + 1] = lambda * d / m[c + 1].0;
    w
}

impl LeastSquares for ActiveProblem {
    fn genes(&self) -> &[Gene] {
        &self.genes
    }

    fn residuals(&self, xs: &[Vec<f64>]) -> Vec<Option<Vec<f64>>> {
        self.evaluator.residuals_all(
            xs.iter()
                .map(|x| {
                    let (active, activation) = self.decode(x);
                    self.leg(&active, activation.as_ref())
                })
                .collect(),
        )
    }
}

/// The papers' two objectives (000 §2.8): MSE and the sum of the rule weights.
impl MultiProblem for ActiveProblem {
    fn genes(&self) -> &[Gene] {
        &self.genes
    }

    fn objective_count(&self) -> usize {
        2
    }

    fn objectives(&self, x: &[f64]) -> Vec<f64> {
        self.objectives_all(&[x.to_vec()]).pop().unwrap_or_default()
    }

    fn objectives_all(&self, xs: &[Vec<f64>]) -> Vec<Vec<f64>> {
        self.residuals(xs)
            .iter()
            .zip(xs)
            .map(|(r, x)| vec![mean_square(r.as_deref()), self.decode(x).0.weight_sum()])
            .collect()
    }
}

/// The rest angle (rad) of `body` under `passive` nearest the trial's first sample, where
/// gravity and the passive moment balance; `Ok(None)` if they never do.
fn rest_of(
    body: &BodyParams,
    passive: &Passive,
    trial: &TrialSeries,
) -> Result<Option<f64>, crate::fuzzy::FisError> {
    let moment = passive.moment()?;
    let near = trial.angle_deg[0].to_radians();
    Ok(RigidShankFoot::new(*body)
        .rest_angle(|theta| moment.eval_deg(theta.to_degrees(), 0.0), near))
}

/// Smoothness and flatness of the equation-error map, relative to the data's weight per node.
pub const PRIOR_SMOOTHNESS: (f64, f64) = (0.5, 0.05);

/// The pulsewidth programme of a trial: its `pulsewidth_us` column held between samples
/// (zero-order), times from the first sample; `None` for a trial without the column.
pub fn programme_of(trial: &crate::formats::trial::Trial) -> Option<PulseTrain> {
    PulseTrain::of_trial(trial)
}
