//! The default stage-2 fit (project method, SPEC §3.6): the fuzzy active model searched in
//! the muscle's own form, with the passive model corrected where the pendulum did not reach.
//!
//! - **Active:** `M_a = a · F(θ, θ̇)`, the activation `a` (SPEC §3.6's stage; `r(PW)` for the
//!   static model) times a map of angle and velocity. The genes are the node moments `F_k` of
//!   the equation-error start's grid ([`super::prior`]) and the activation stage; a gene vector
//!   decodes into the full625 fuzzy model whose node `(a_j, k)` gives `a_j · F_k`
//!   ([`ActiveProblem::prior_active`]). Every candidate is a fuzzy model that is zero without
//!   activation and linear in it at the nodes, so it cannot explain a passive error and it
//!   extrapolates to stronger pulses.
//! - **Passive (refined):** the stage-1 fuzzy moment plus a correction table `ΔM(θ, θ̇)`
//!   ([`MomentTable`]) over the angles and velocities of both trials. The pendulum swings
//!   through the held, extended positions of the FES trial too fast to tell their moment; the
//!   FES trial holds the leg there. Both trials are simulated for every candidate (the FES
//!   trial from the candidate's own rest) and their residuals stacked, so the correction
//!   moves only as far as the pendulum allows.
//! - **Objective:** the stacked residuals (deg) plus ridges on the active nodes and the
//!   correction (`Stage2Settings::ridge`, `passive_ridge`: a 1 Nm move of one node costs ρ
//!   deg² of the stacked trials' MSE); Levenberg–Marquardt, first on the smooth form with the
//!   ridges towards the start (the equation-error map, correction 0), then on its fuzzy
//!   rendering with them towards the smooth form's result.
//! - A refined fit corrects stage 1's fuzzy moment afresh: a correction already in the model
//!   is replaced, not refined again ([`super::stage2::fit`] drops it first).

use super::active_problem::{ActiveProblem, PRIOR_SMOOTHNESS, PriorFrame, Stage2Error};
use super::schedule::Schedule;
use super::stage1::{RELEASE_WINDOW_DEG, pendulum_leg};
use super::{Evaluator, TrialSeries, prior};
use crate::engine::{LegSetup, Stepping};
use crate::model::moments::activation::Activation;
use crate::model::moments::fatigue::{self, Fatigue, Fatigued};
use crate::model::moments::fuzzy::ActiveModel;
use crate::model::moments::passive::Passive;
use crate::model::moments::table::{ActivatedTable, MomentTable};
use crate::model::subject::Subject;
use crate::model::{ActivationMode, PassiveFit, Stage2Settings};
use crate::optim::Problem;
use crate::optim::problem::MeanSquare;
use crate::optim::{
    Anchored, Gene, LeastSquares, LmConfig, Observer, Outcome, polish, polish_approximate,
};
use rayon::prelude::*;

/// The fitness parameters' start (`f_min`, `T_fat`, `T_rec`) before the grid.
const FATIGUE_START: [f64; 3] = [0.5, 120.0, 600.0];
/// The grid over SPEC §4.5's fatigue ranges the start is chosen from.
const FATIGUE_GRID: [[f64; 3]; 3] = [
    [0.2, 0.5, 0.8],
    [30.0, 120.0, 480.0],
    [120.0, 600.0, 2400.0],
];

/// The equation-error starts simulated to choose the start (of `prior_grid`'s 1440): on a
/// 90 s trial the best simulated one ranks 54th in equation error.
const SHORTLIST: usize = 128;

/// The smooth form's last iterations, at the fit's own step (the first ones are at the search
/// step: the same path 4 × cheaper, then corrected). Their Jacobians must be the fit's own: on
/// the search step's, a session's fatigue ends elsewhere (T_fat 98 s against 70 s, each
/// trial's MSE 0.1–0.5 deg² worse).
const FINE_ITERATIONS: usize = 3;

/// Nodes of the passive correction per axis.
const CORRECTION_NODES: usize = 5;
/// The correction's node moments stay within ±this (Nm).
const CORRECTION_RANGE_NM: f64 = 5.0;
/// Margin of the correction's angle nodes beyond the trials' angles (deg).
const ANGLE_MARGIN_DEG: f64 = 10.0;

/// The pendulum trial a refined passive model must keep fitting.
#[derive(Clone)]
pub struct PendulumTrial {
    pub evaluator: Evaluator,
    /// The release angle to start from (deg), e.g. stage 1's identified one.
    pub release_deg: f64,
}

impl PendulumTrial {
    /// Stage 1's own pendulum trial, read back (with `options`) from the file that `stage1`'s
    /// record names: what a refined passive model keeps fitting when no other trial is given.
    pub fn stage1_trial(
        stage1: &crate::model::ModelFile,
        options: &crate::formats::import::ImportOptions,
    ) -> Result<(crate::formats::trial::Trial, std::path::PathBuf), Stage2Error> {
        let data = stage1
            .stage1
            .as_ref()
            .map(|f| std::path::PathBuf::from(&f.data));
        match data {
            Some(p) if p.is_file() => Ok((crate::formats::import::load_trial(&p, options)?, p)),
            Some(p) => Err(Stage2Error::NoStage1Data(p.display().to_string())),
            None => Err(Stage2Error::NoPendulum),
        }
    }

    /// The pendulum trial `trial` (read from `source`, if from a file) for refining `stage1`'s
    /// passive model: released from stage 1's identified angle when it is stage 1's own
    /// trial (`stage1.stage1.data` names the same file), else from its first sample.
    pub fn for_model(
        trial: TrialSeries,
        source: Option<&std::path::Path>,
        stage1: &crate::model::ModelFile,
        subject: &Subject,
        leg: &crate::engine::LegModel,
        settings: &Stage2Settings,
    ) -> Result<Self, crate::engine::UrdfError> {
        let same = |a: &std::path::Path, b: &std::path::Path| matches!((a.canonicalize(), b.canonicalize()), (Ok(x), Ok(y)) if x == y);
        let release_deg = match (&stage1.stage1, source) {
            (Some(f), Some(path)) if same(std::path::Path::new(&f.data), path) => f.release_deg,
            _ => trial.angle_deg[0],
        };
        let evaluator = Evaluator::new(
            trial,
            subject,
            leg.clone(),
            crate::sim::Backend::Rapier,
            settings.stepping(),
        )?;
        Ok(Self {
            evaluator,
            release_deg,
        })
    }
}

/// How a candidate's active moment is simulated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rendering {
    /// `a · F` bilinear between the nodes ([`ActivatedTable`]): smooth, fast to fit.
    Table,
    /// The fuzzy model that reproduces it at the nodes (what the model file holds).
    Fuzzy,
}

/// One FES trial of a fit: its problem (whose [`ActiveProblem::start`] says where the leg
/// starts and how the sensor reads it), the weight of its residuals and (in a session) its
/// entry in the session's stimulation schedule.
#[derive(Clone, Copy)]
pub struct FesTrial<'a> {
    pub problem: &'a ActiveProblem,
    pub weight: f64,
    pub entry: usize,
}

/// The muscle-structured problem over one or more [`ActiveProblem`]s (the first gives the
/// equation-error start).
#[derive(Clone)]
pub struct MuscleProblem<'a> {
    pub problem: &'a ActiveProblem,
    /// Every FES trial fitted, the first being `problem`.
    pub trials: Vec<FesTrial<'a>>,
    pub rendering: Rendering,
    pub pendulum: Option<&'a PendulumTrial>,
    /// The weight of the pendulum's residuals.
    pub pendulum_weight: f64,
    /// The passive model is corrected (its table's genes follow the fatigue's); with the
    /// pendulum when there is one, else on the FES trials alone.
    pub refine: bool,
    /// In a session fit with fatigue: the stimulation the muscle received, which carries the
    /// fitness from trial to trial (its genes follow the activation stage's).
    pub fatigue: Option<&'a Schedule>,
    frame: PriorFrame,
    correction_nodes: [Vec<f64>; 2],
    genes: Vec<Gene>,
}

/// A decoded candidate.
pub struct MuscleCandidate {
    pub active: ActiveModel,
    pub activation: Option<Activation>,
    /// The fitness parameters, in a session fit with fatigue.
    pub fatigue: Option<Fatigue>,
    pub passive: Passive,
    /// The pendulum's release (deg) when the passive model is refined.
    pub release_deg: Option<f64>,
}

impl<'a> MuscleProblem<'a> {
    /// The problem and its start: the equation-error candidate (one per activation stage of
    /// `settings.prior_grid`) whose simulated FES trial (smooth form, coarse step) fits best,
    /// correction 0; the FES trial and the pendulum each weighted as its own MSE
    /// ([`trial_weights`]).
    pub fn new(
        problem: &'a ActiveProblem,
        pendulum: Option<&'a PendulumTrial>,
        subject: &Subject,
        settings: &Stage2Settings,
    ) -> (Self, Vec<f64>) {
        let counts: Vec<usize> = std::iter::once(&problem.evaluator)
            .chain(pendulum.map(|p| &p.evaluator))
            .map(|e| e.trial.time_s.len())
            .collect();
        let weights = trial_weights(&counts);
        let trials = vec![FesTrial {
            problem,
            weight: weights[0],
            entry: 0,
        }];
        Self::with_trials(
            trials,
            (pendulum.map(|p| (p, weights[1])), pendulum.is_some()),
            None,
            subject,
            settings,
        )
    }

    /// The problem over several FES trials fitted jointly (each with its residual weight) and
    /// the pendulum (with its weight), the passive model corrected with `refine` (on the FES
    /// trials alone without a pendulum), the fitness carried through `fatigue`'s schedule when
    /// given; the start as [`MuscleProblem::new`]'s, on the first trial, then the fatigue of a
    /// small grid over SPEC §4.5's ranges that simulates every trial best.
    pub fn with_trials(
        trials: Vec<FesTrial<'a>>,
        (pendulum, refine): (Option<(&'a PendulumTrial, f64)>, bool),
        fatigue: Option<&'a Schedule>,
        subject: &Subject,
        settings: &Stage2Settings,
    ) -> (Self, Vec<f64>) {
        let problem = trials[0].problem;
        let pendulum_weight = pendulum.map_or(1.0, |p| p.1);
        let pendulum = pendulum.map(|p| p.0);
        let (frame, nodes) = problem.prior_nodes(subject, PRIOR_SMOOTHNESS, settings.prior_grid);
        let dynamic = problem.activation == ActivationMode::Dynamic;
        let f_max = 0.8 * frame.s_moment;
        let mut genes = vec![Gene::real(-f_max, f_max); nodes[0].1.len()];
        let r = subject.activation_ranges();
        let stage_params = if dynamic {
            vec![r.time_constant_s, r.delay_s, r.threshold_us, r.scale_us]
        } else {
            vec![r.threshold_us, r.scale_us]
        };
        genes.extend(
            stage_params
                .iter()
                .map(|p| Gene::real(p.range[0], p.range[1])),
        );
        let mut tail = Vec::new();
        if fatigue.is_some() {
            genes.extend(fatigue::RANGES.iter().map(|(_, r)| Gene::real(r[0], r[1])));
            tail.extend(FATIGUE_START);
        }
        let mut correction_nodes = [Vec::new(), Vec::new()];
        if refine {
            let mut evaluators: Vec<&Evaluator> =
                trials.iter().map(|t| &t.problem.evaluator).collect();
            evaluators.extend(pendulum.map(|p| &p.evaluator));
            correction_nodes = correction_grid(&evaluators);
            genes.extend(vec![
                Gene::real(-CORRECTION_RANGE_NM, CORRECTION_RANGE_NM);
                CORRECTION_NODES * CORRECTION_NODES
            ]);
            tail.extend(vec![0.0; CORRECTION_NODES * CORRECTION_NODES]);
        }
        if let Some(p) = pendulum.filter(|_| refine) {
            let a0 = p.evaluator.trial.angle_deg[0];
            genes.push(Gene::real(a0 - RELEASE_WINDOW_DEG, a0 + RELEASE_WINDOW_DEG));
            tail.push(p.release_deg);
        }
        let this = Self {
            problem,
            trials: trials.clone(),
            rendering: Rendering::Table,
            pendulum,
            pendulum_weight,
            refine,
            fatigue,
            frame,
            correction_nodes,
            genes,
        };
        let candidates: Vec<Vec<f64>> = nodes
            .iter()
            .map(|(stage, f, _)| {
                let mut x = f.clone();
                if dynamic {
                    x.extend([stage.time_constant_s, stage.delay_s]);
                }
                x.extend([stage.threshold_us, stage.scale_us]);
                x.extend(&tail);
                x.iter()
                    .zip(&this.genes)
                    .map(|(&v, g)| g.clamp(v))
                    .collect()
            })
            .collect();
        // The first trial alone at the search step, the passive model held.
        let first = [problem.with_stepping(settings.search_stepping())];
        let search = MuscleProblem {
            refine: false,
            ..this.on(&first, None)
        };
        // The candidates of the smallest equation error, simulated.
        let mut order: Vec<usize> = (0..nodes.len()).collect();
        order.sort_by(|&a, &b| nodes[a].2.total_cmp(&nodes[b].2));
        let shortlist: Vec<Vec<f64>> = order
            .iter()
            .take(SHORTLIST)
            .map(|&i| candidates[i].clone())
            .collect();
        let scores = MeanSquare(&search).objectives(&shortlist);
        let best = (0..shortlist.len())
            .min_by(|&a, &b| scores[a].total_cmp(&scores[b]))
            .expect("at least one candidate");
        let mut start = shortlist[best].clone();

        if let Some(schedule) = fatigue {
            this.fatigue_start(&mut start, schedule, PRIOR_SMOOTHNESS);
        }
        (this, start)
    }

    /// The fatigue start by equation error (as [`super::prior`] picks the activation stage):
    /// on every FES trial, the moment the data needed `M = f(t) a(t) F(θ, θ̇)`, `a` under the
    /// start's activation stage and `f` walked through the session; for each point of a grid
    /// over SPEC §4.5's ranges the map `F` fitted to all trials at once (each weighted as in
    /// the fit); the fatigue with the smallest cost goes into `start` (the map stays the one
    /// whose simulation fitted best).
    fn fatigue_start(
        &self,
        start: &mut [f64],
        schedule: &Schedule,
        (smoothness, flatness): (f64, f64),
    ) {
        let stage = self.stage(start);
        let dt = 0.001;
        let passive = self
            .problem
            .passive
            .moment()
            .expect("checked in ActiveProblem::new");
        let frame = &self.frame;
        let data: Vec<_> = self
            .trials
            .iter()
            .map(|t| {
                let trial = &t.problem.evaluator.trial;
                let d = prior::derivatives(trial);
                let needed = prior::required_moment(&self.problem.body, &passive, &d);
                let x: Vec<[f64; 2]> = d
                    .iter()
                    .map(|&[theta, omega, _]| {
                        [
                            (frame.s_angle * theta.to_degrees()).clamp(-1.0, 1.0),
                            (frame.s_velocity * omega.to_degrees()).clamp(-1.0, 1.0),
                        ]
                    })
                    .collect();
                let a = prior::activation_at(&t.problem.programme, &trial.time_s, &stage, dt);
                (t, x, a, needed)
            })
            .collect();
        let samples: usize = data.iter().map(|d| d.1.len()).sum();
        let per_node = samples as f64 / 25.0;
        let grid: Vec<[f64; 3]> = FATIGUE_GRID[0]
            .iter()
            .flat_map(|&f| FATIGUE_GRID[1].iter().map(move |&t| (f, t)))
            .flat_map(|(f, t)| FATIGUE_GRID[2].iter().map(move |&r| [f, t, r]))
            .collect();
        let costs: Vec<f64> = grid
            .par_iter()
            .map(|&p| {
                let fatigue = Fatigue::from_array(p);
                let (mut x, mut gain, mut b) = (Vec::new(), Vec::new(), Vec::new());
                for (t, xi, a, needed) in &data {
                    let f = schedule.fitness_during(
                        t.entry,
                        &t.problem.evaluator.trial.time_s,
                        (&stage, &fatigue),
                        dt,
                    );
                    x.extend(xi);
                    gain.extend(f.iter().zip(a).map(|(f, a)| t.weight * f * a));
                    b.extend(needed.iter().map(|m| t.weight * m));
                }
                frame
                    .grid
                    .fit(&x, &gain, &b, (smoothness * per_node, flatness * per_node))
                    .1
            })
            .collect();
        let best = (0..grid.len())
            .min_by(|&i, &j| costs[i].total_cmp(&costs[j]))
            .expect("a grid");
        let at = self.fatigue_genes().start;
        start[at..at + 3].copy_from_slice(&grid[best]);
    }

    /// Copies of its trials and pendulum at `stepping` (for [`MuscleProblem::on`]).
    pub(crate) fn copies_at(
        &self,
        stepping: Stepping,
    ) -> (Vec<ActiveProblem>, Option<PendulumTrial>) {
        (
            self.trials
                .iter()
                .map(|t| t.problem.with_stepping(stepping))
                .collect(),
            self.pendulum.map(|p| PendulumTrial {
                evaluator: p.evaluator.with_stepping(stepping),
                release_deg: p.release_deg,
            }),
        )
    }

    /// The same problem on other copies of its trials (the same trials at another step, in
    /// order) and pendulum.
    pub(crate) fn on<'b>(
        &self,
        problems: &'b [ActiveProblem],
        pendulum: Option<&'b PendulumTrial>,
    ) -> MuscleProblem<'b>
    where
        'a: 'b,
    {
        MuscleProblem {
            problem: &problems[0],
            trials: self
                .trials
                .iter()
                .zip(problems)
                .map(|(t, problem)| FesTrial { problem, ..*t })
                .collect(),
            pendulum,
            ..self.clone()
        }
    }

    /// The genes of the fitness parameters `f_min`, `T_fat`, `T_rec` (empty without fatigue).
    pub fn fatigue_genes(&self) -> std::ops::Range<usize> {
        let from = self.stage_genes().end;
        from..from + if self.fatigue.is_some() { 3 } else { 0 }
    }

    /// The fitness parameters of a gene vector, in a fit with fatigue.
    fn fatigue_of(&self, x: &[f64]) -> Option<Fatigue> {
        self.fatigue.map(|_| {
            let g = &x[self.fatigue_genes()];
            Fatigue::from_array([g[0], g[1], g[2]])
        })
    }

    /// The fitness at the start of each FES trial of a gene vector (1 without fatigue).
    fn start_fitness(&self, x: &[f64]) -> Vec<f64> {
        match (self.fatigue, self.fatigue_of(x)) {
            (Some(schedule), Some(f)) => {
                let dt = self.problem.evaluator.stepping.dt;
                let at = schedule.fitness_at_starts(&self.stage(x), &f, dt);
                self.trials.iter().map(|t| at[t.entry]).collect()
            }
            _ => vec![1.0; self.trials.len()],
        }
    }

    /// Node count of the active map.
    fn nodes(&self) -> usize {
        self.frame.grid.nodes[0].len() * self.frame.grid.nodes[1].len()
    }

    /// The active model (product inference) and activation stage of a gene vector.
    fn fuzzy(&self, x: &[f64]) -> (ActiveModel, Option<Activation>) {
        let stage = self.stage(x);
        let active = self
            .problem
            .prior_active(stage, &x[..self.nodes()], &self.frame);
        let dynamic = self.problem.activation == ActivationMode::Dynamic;
        (active, dynamic.then_some(stage))
    }

    /// The active moment of a gene vector, as [`MuscleProblem::rendering`] simulates it,
    /// scaled by the fitness starting at `fitness` in a fit with fatigue.
    fn active_moment(
        &self,
        x: &[f64],
        fitness: f64,
    ) -> Option<Box<dyn crate::model::moments::KneeMoment>> {
        let m = self.unfatigued_moment(x)?;
        Some(match self.fatigue_of(x) {
            Some(f) => Box::new(Fatigued::new(m, Some(f), fitness)),
            None => m,
        })
    }

    fn unfatigued_moment(&self, x: &[f64]) -> Option<Box<dyn crate::model::moments::KneeMoment>> {
        match self.rendering {
            Rendering::Table => {
                let [a, v] = &self.frame.grid.nodes;
                let map = MomentTable {
                    angle_deg: a.iter().map(|n| n / self.frame.s_angle).collect(),
                    velocity_deg_s: v.iter().map(|n| n / self.frame.s_velocity).collect(),
                    moment_nm: x[..self.nodes()].to_vec(),
                };
                let dynamic = self.problem.activation == ActivationMode::Dynamic;
                Some(Box::new(ActivatedTable::new(map, self.stage(x), dynamic)))
            }
            Rendering::Fuzzy => {
                let (active, activation) = self.fuzzy(x);
                Some(Box::new(active.knee_moment(activation.as_ref()).ok()?))
            }
        }
    }

    /// The activation stage: its genes (static: recruitment only, no lag).
    fn stage(&self, x: &[f64]) -> Activation {
        let g = &x[self.stage_genes()];
        match self.problem.activation {
            ActivationMode::Dynamic => Activation {
                time_constant_s: g[0],
                delay_s: g[1],
                threshold_us: g[2],
                scale_us: g[3],
            },
            ActivationMode::Static => Activation {
                time_constant_s: 0.0,
                delay_s: 0.0,
                threshold_us: g[0],
                scale_us: g[1],
            },
        }
    }

    /// The genes of the activation stage: τ, δ, threshold, scale (static: threshold, scale).
    pub fn stage_genes(&self) -> std::ops::Range<usize> {
        let k = self.nodes();
        match self.problem.activation {
            ActivationMode::Dynamic => k..k + 4,
            ActivationMode::Static => k..k + 2,
        }
    }

    /// The passive model (stage 1's, corrected when refined) and pendulum release of a gene
    /// vector.
    fn passive(&self, x: &[f64]) -> (Passive, Option<f64>) {
        let mut passive = self.problem.passive.clone();
        if !self.refine {
            return (passive, None);
        }
        let from = self.fatigue_genes().end;
        let n = CORRECTION_NODES * CORRECTION_NODES;
        passive.correction = Some(MomentTable {
            angle_deg: self.correction_nodes[0].clone(),
            velocity_deg_s: self.correction_nodes[1].clone(),
            moment_nm: x[from..from + n].to_vec(),
        });
        (passive, self.pendulum.map(|_| x[from + n]))
    }

    /// The candidate as the model file holds it: the fuzzy model, whatever the rendering.
    pub fn decode(&self, x: &[f64]) -> MuscleCandidate {
        let (active, activation) = self.fuzzy(x);
        let (passive, release_deg) = self.passive(x);
        MuscleCandidate {
            active,
            activation,
            fatigue: self.fatigue_of(x),
            passive,
            release_deg,
        }
    }

    /// The ridge of each gene (see the module's doc): `ρ · samples · span²` on the residual
    /// `√ρ' (x − prior)/span`, so that `ρ` is per sample and Nm².
    pub fn ridges(&self, settings: &Stage2Settings) -> Vec<f64> {
        let samples = self
            .trials
            .iter()
            .map(|t| t.problem.evaluator.trial.time_s.len())
            .sum::<usize>()
            + self.pendulum.map_or(0, |p| p.evaluator.trial.time_s.len());
        let k = self.nodes();
        let correction_from = self.fatigue_genes().end;
        let correction_to = correction_from
            + if self.refine {
                CORRECTION_NODES * CORRECTION_NODES
            } else {
                0
            };
        self.genes
            .iter()
            .enumerate()
            .map(|(i, g)| {
                let rho = if i < k {
                    settings.ridge
                } else if (correction_from..correction_to).contains(&i) {
                    settings.passive_ridge
                } else {
                    0.0
                };
                rho * samples as f64 * (g.hi() - g.lo()).powi(2)
            })
            .collect()
    }
}

/// `√(N / (T nᵢ))` for trials of `nᵢ` samples: each trial's squared residuals then sum to
/// `N/T` times its MSE, so the stacked mean square is the mean of the trials' MSEs and a 200 Hz
/// trial does not outweigh a 20 Hz one.
pub fn trial_weights(counts: &[usize]) -> Vec<f64> {
    let total: usize = counts.iter().sum();
    let trials = counts.len() as f64;
    counts
        .iter()
        .map(|&n| (total as f64 / (trials * n.max(1) as f64)).sqrt())
        .collect()
}

/// Nodes of the passive correction: angles from the trials' lowest to highest sample, a margin
/// beyond, velocities ±1.1 × the fastest sample.
fn correction_grid(evaluators: &[&Evaluator]) -> [Vec<f64>; 2] {
    let angles = evaluators.iter().flat_map(|e| e.trial.angle_deg.iter());
    let (lo, hi) = angles.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &a| {
        (lo.min(a), hi.max(a))
    });
    let v = 1.1
        * evaluators
            .iter()
            .map(|e| e.trial.max_abs_velocity())
            .fold(0.0, f64::max);
    let spaced = |lo: f64, hi: f64| -> Vec<f64> {
        (0..CORRECTION_NODES)
            .map(|j| lo + (hi - lo) * j as f64 / (CORRECTION_NODES - 1) as f64)
            .collect()
    };
    [
        spaced(lo - ANGLE_MARGIN_DEG, hi + ANGLE_MARGIN_DEG),
        spaced(-v, v),
    ]
}

/// One trial's residuals of each candidate, and each candidate's sensor offset there (deg).
type TrialResiduals = (Vec<Option<Vec<f64>>>, Vec<f64>);

/// `r · w`, unchanged when `w` is 1.
fn weighted(mut r: Vec<f64>, w: f64) -> Vec<f64> {
    if w != 1.0 {
        r.iter_mut().for_each(|v| *v *= w);
    }
    r
}

impl LeastSquares for MuscleProblem<'_> {
    fn genes(&self) -> &[Gene] {
        &self.genes
    }

    /// Each candidate's residuals: every FES trial's (times its weight) in order, then the
    /// pendulum's.
    fn residuals(&self, xs: &[Vec<f64>]) -> Vec<Option<Vec<f64>>> {
        let candidates: Vec<(Passive, Option<f64>)> = xs.iter().map(|x| self.passive(x)).collect();
        let fitness: Vec<Vec<f64>> = xs.iter().map(|x| self.start_fitness(x)).collect();
        let fes = || {
            let per_trial: Vec<TrialResiduals> = self
                .trials
                .iter()
                .enumerate()
                .map(|(i, t)| {
                    let legs: Vec<Option<LegSetup>> = candidates
                        .iter()
                        .zip(xs)
                        .zip(&fitness)
                        .map(|(((passive, _), x), f)| {
                            t.problem.leg_with(passive, self.active_moment(x, f[i])?)
                        })
                        .collect();
                    let offsets = legs
                        .iter()
                        .map(|l| l.as_ref().map_or(0.0, |l| t.problem.offset_deg(l.theta0)))
                        .collect();
                    (t.problem.evaluator.residuals_all(legs), offsets)
                })
                .collect();
            (0..xs.len())
                .map(|c| {
                    let mut r = Vec::new();
                    for ((trial, offsets), t) in per_trial.iter().zip(&self.trials) {
                        let mut ri = trial[c].clone()?;
                        if offsets[c] != 0.0 {
                            ri.iter_mut().for_each(|v| *v += offsets[c]);
                        }
                        r.extend(weighted(ri, t.weight));
                    }
                    Some(r)
                })
                .collect::<Vec<_>>()
        };
        let Some(p) = self.pendulum.filter(|_| self.refine) else {
            return fes();
        };
        // The pendulum sees only the passive genes (the correction, the release), which most
        // of a Jacobian's probes leave as they are: each distinct passive part is simulated
        // once, and its residuals are shared.
        let pendulum = || {
            let parts: Vec<&[f64]> = xs.iter().map(|x| &x[self.fatigue_genes().end..]).collect();
            let same =
                |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(u, v)| u.to_bits() == v.to_bits());
            let mut distinct: Vec<usize> = Vec::new();
            let shared: Vec<usize> = parts
                .iter()
                .enumerate()
                .map(|(c, part)| {
                    distinct
                        .iter()
                        .position(|&d| same(parts[d], part))
                        .unwrap_or_else(|| {
                            distinct.push(c);
                            distinct.len() - 1
                        })
                })
                .collect();
            let simulated = p.evaluator.residuals_all(
                distinct
                    .iter()
                    .map(|&c| {
                        let (passive, release) = &candidates[c];
                        pendulum_leg(&self.problem.body, passive, (*release)?)
                    })
                    .collect(),
            );
            shared
                .into_iter()
                .map(|k| simulated[k].clone())
                .collect::<Vec<_>>()
        };
        let (fes, pendulum) = rayon::join(fes, pendulum);
        fes.into_iter()
            .zip(pendulum)
            .map(|(f, p)| {
                let mut f = f?;
                f.extend(weighted(p?, self.pendulum_weight));
                Some(f)
            })
            .collect()
    }
    /// Every FES trial's samples, then the pendulum's when it is refitted.
    fn series(&self, _: usize) -> Vec<usize> {
        let fes = self
            .trials
            .iter()
            .map(|t| t.problem.evaluator.trial.angle_deg.len());
        let pendulum =
            (self.pendulum.filter(|_| self.refine)).map(|p| p.evaluator.trial.angle_deg.len());
        fes.chain(pendulum).collect()
    }
}

/// Runs the fit: `settings.generations` iterations on the smooth form, `render_iterations` on
/// its fuzzy rendering. `pendulum` is required when the passive model is refined.
pub fn fit(
    problem: &ActiveProblem,
    pendulum: Option<&PendulumTrial>,
    subject: &Subject,
    settings: &Stage2Settings,
    observer: &mut dyn Observer,
) -> Result<(MuscleCandidate, Outcome), Stage2Error> {
    let pendulum = match settings.passive {
        PassiveFit::Held => None,
        PassiveFit::Refined => Some(pendulum.ok_or(Stage2Error::NoPendulum)?),
    };
    let (table, start) = MuscleProblem::new(problem, pendulum, subject, settings);
    run(&table, start, settings, observer)
}

/// Levenberg–Marquardt from `start`: `settings.generations` iterations on the smooth form,
/// `render_iterations` on its fuzzy rendering (activation stage and fatigue held).
pub fn run(
    table: &MuscleProblem<'_>,
    start: Vec<f64>,
    settings: &Stage2Settings,
    observer: &mut dyn Observer,
) -> Result<(MuscleCandidate, Outcome), Stage2Error> {
    let ridge = table.ridges(settings);
    let config = |iterations| LmConfig {
        max_iterations: iterations,
        ..Default::default()
    };
    // 1. The smooth form, every gene free: first at the search step, the last
    //    [`FINE_ITERATIONS`] at the fit's own.
    let free = vec![true; start.len()];
    let coarse_iterations = settings.generations.saturating_sub(FINE_ITERATIONS);
    let (problems, pendulum) = table.copies_at(settings.search_stepping());
    let searching = table.on(&problems, pendulum.as_ref());
    let coarse = polish(
        &Anchored::new(&searching, start.clone(), &free, ridge.clone()),
        &config(coarse_iterations),
        &start,
        (0, 0),
        None,
        observer,
    )?;
    let fine = polish(
        &Anchored::new(table, start.clone(), &free, ridge.clone()),
        &config(settings.generations - coarse_iterations),
        &coarse.best_x,
        (coarse.generations, coarse.evaluations),
        None,
        observer,
    )?;
    let mut history = coarse.history;
    history.extend(fine.history.iter().cloned());
    let smooth = Outcome { history, ..fine };
    // 2. Its fuzzy rendering (product inference): the same map between the nodes; it differs
    //    where the terms end (below the lowest angle node) and, for the static model, in the
    //    recruitment between pulsewidth nodes. The activation stage stays; the maps follow.
    let fuzzy = MuscleProblem {
        rendering: Rendering::Fuzzy,
        ..table.clone()
    };
    let held = fuzzy.stage_genes().start..fuzzy.fatigue_genes().end;
    let free: Vec<bool> = (0..start.len()).map(|i| !held.contains(&i)).collect();
    // Its Jacobians on the search step: their differences stand in for the fit's own.
    let fuzzy_searching = MuscleProblem {
        rendering: Rendering::Fuzzy,
        ..searching
    };
    let out = polish_approximate(
        (
            &Anchored::new(&fuzzy, smooth.best_x.clone(), &free, ridge.clone()),
            &Anchored::new(&fuzzy_searching, smooth.best_x.clone(), &free, ridge),
        ),
        &config(settings.render_iterations),
        &smooth.best_x,
        (smooth.generations, smooth.evaluations),
        observer,
    )?;
    let mut history = smooth.history;
    history.extend(out.history.iter().cloned());
    let candidate = fuzzy.decode(&out.best_x);
    let out = Outcome { history, ..out };
    Ok((candidate, out))
}
