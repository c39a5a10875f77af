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
//!   ([`MomentTable`]) over the angles and velocities of both trials and the knee's dry
//!   friction `c` ([`Friction`]) when stage 1 fitted one, from its value. The pendulum swings
//!   through the held, extended positions of the FES trial too fast to tell their moment; the
//!   FES trial holds the leg there. Both trials are simulated for every candidate (the FES
//!   trial from the candidate's own rest) and their residuals stacked, so the correction
//!   moves only as far as the pendulum allows.
//! - **Objective:** the stacked residuals (deg) plus ridges on the active nodes and the
//!   correction (`Stage2Settings::ridge`, `passive_ridge`: a 1 Nm move of one node costs ρ
//!   deg² of the stacked trials' MSE); Levenberg–Marquardt, first on the smooth form with the
//!   ridges towards the start (the equation-error map, correction 0), then on its fuzzy
//!   rendering with them towards the smooth form's result; a rendering that costs the
//!   pendulum more than [`PENDULUM_ALLOWANCE`] of stage 1's MSE is polished again with the
//!   pendulum weighing more (and when none is within it, the polish whose trials score best
//!   is kept).
//! - A refined fit corrects stage 1's fuzzy moment afresh: a correction already in the model
//!   is replaced, not refined again ([`super::stage2::fit`] drops it first).

use super::active_problem::{ActiveProblem, PriorFrame, Stage2Error};
use super::schedule::Schedule;
use crate::engine::Stepping;
use crate::model::moments::activation::Activation;
use crate::model::moments::fatigue::{Fatigue, Fatigued};
use crate::model::moments::friction::Friction;
use crate::model::moments::fuzzy::ActiveModel;
use crate::model::moments::passive::Passive;
use crate::model::moments::table::{ActivatedTable, MomentTable};
use crate::model::subject::Subject;
use crate::model::{ActivationMode, PassiveFit, Stage2Settings};
use crate::optim::checkpoint::part_path;
use crate::optim::problem::MeanSquare;
use crate::optim::{
    Anchored, Gene, LmConfig, Observer, Outcome, Problem, StopReason, polish, polish_approximate,
};
use std::path::{Path, PathBuf};

pub mod fatigue_prior;
mod pendulum_trial;
mod residuals;
mod start;

pub use fatigue_prior::FatiguePrior;
pub use pendulum_trial::PendulumTrial;
pub use residuals::trial_weights;

/// The smooth form's last iterations, at the fit's own step (the first ones are at the search
/// step: the same path 4 × cheaper, then corrected). Their Jacobians must be the fit's own: on
/// the search step's, a session's fatigue ends elsewhere (T_fat 98 s against 70 s, each
/// trial's MSE 0.1–0.5 deg² worse).
const FINE_ITERATIONS: usize = 3;

/// Nodes of the passive correction per axis.
const CORRECTION_NODES: usize = 5;

/// The most of stage 1's MSE a refinement may cost the pendulum (issue 20): a fit that costs
/// it more is polished again with the pendulum weighing `EMPHASIS_STEP` (4) times as much, up to
/// [`EMPHASES`] times, until it does not. Weighted as its own MSE, the pendulum traded at par
/// with FES trials whose MSE is 10× its own: on the default session without its pendulum tests
/// the refinement cost the free swing 39 %. A penalty on the excess instead (beyond 9 %, its
/// width 10⁻³ of the limit) made a narrow valley: 10 iterations took the suite's test
/// pendulum (a 0.3° ripple on a swing stage 1 knew) from 0.136 deg² only to 0.096 (limit
/// 0.049); penalised from the start, the search stalled (that session's FES trials 5.5 / 3.6
/// / 3.1 deg² against 2.0 / 1.8 / 1.4).
pub const PENDULUM_ALLOWANCE: f64 = 0.10;

/// The factor the pendulum's weight grows by at each polish again.
const EMPHASIS_STEP: f64 = 4.0;

/// Polishes again at most (the pendulum weighing 4, 16, 64 times its own MSE).
pub const EMPHASES: usize = 3;

/// Each polish again's iterations at most.
const EMPHASIS_ITERATIONS: usize = 5;

/// The least stage-1 MSE (deg², 0.01° RMS) the allowance is taken of: a noise-free
/// pendulum's is all model error.
const LEAST_START_MSE: f64 = 1e-4;

/// A warning when `model`'s refinement still costs the trial stage 1 fitted more than
/// [`PENDULUM_ALLOWANCE`] of its stage-1 MSE (the pendulum weighing its most); `None` when it
/// does not, or stage 2 did not refit that trial.
pub fn refinement_warning(model: &crate::model::ModelFile) -> Option<String> {
    let (s1, s2) = (model.stage1.as_ref()?, model.stage2.as_ref()?);
    let after = s2
        .pendulum_mse
        .filter(|_| s2.pendulum.as_ref() == Some(&s1.data))?;
    let cost = after / s1.mse.max(LEAST_START_MSE) - 1.0;
    (cost > PENDULUM_ALLOWANCE).then(|| {
        format!(
            "the refinement costs {} {:.1} % of its stage-1 MSE ({:.4} → {after:.4} deg²), over the {:.0} % allowed even with it weighing up to {}× its own MSE (the fit keeps the polish whose trials score best): the FES trials ask for a passive moment it does not show; compare `--passive held`",
            s1.data,
            100.0 * cost,
            s1.mse,
            100.0 * PENDULUM_ALLOWANCE,
            EMPHASIS_STEP.powi(EMPHASES as i32)
        )
    })
}

/// Which of a fit's polishes it keeps when every one left the pendulum over its allowance
/// (the rendering first, then each polish again), given their trials' mean MSE (each trial as
/// its own, the pendulum weighing as in the fit): the lowest, the earlier of equals. Weighing
/// the pendulum more must not cost the fit more than it gains: on a real recruitment curve
/// whose free swing stage 1 had fitted at 0.0895 deg², 64× took the free swing only from
/// 0.857 to 0.193 deg² (the allowance 0.098) and cost the curve 9.22 → 18.48 deg².
pub fn kept_polish(trials_mse: &[f64]) -> usize {
    (0..trials_mse.len())
        .min_by(|&a, &b| trials_mse[a].total_cmp(&trials_mse[b]))
        .unwrap_or(0)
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
    /// The physiological prior on the fatigue parameters a first fit left unpinned.
    pub fatigue_prior: Option<FatiguePrior>,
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

    /// The most MSE (deg²) the refitted pendulum may have: [`PENDULUM_ALLOWANCE`] over stage
    /// 1's passive model's.
    fn pendulum_allowance(&self) -> Option<f64> {
        let start = self.released_mse(&self.problem.passive)?;
        Some((1.0 + PENDULUM_ALLOWANCE) * start.max(LEAST_START_MSE))
    }

    /// The refitted pendulum's MSE (deg²) under `passive`, released where it fits best (as a
    /// validation scores it).
    fn released_mse(&self, passive: &Passive) -> Option<f64> {
        let p = self.pendulum.filter(|_| self.refine)?;
        let v =
            crate::identify::validate::predict_passive(&p.evaluator, &self.problem.body, passive);
        Some(v.map_or(f64::INFINITY, |(v, _)| v.mse))
    }

    /// The same problem with the pendulum weighing `emphasis` times its own MSE.
    fn emphasised(&self, emphasis: f64) -> Self {
        Self {
            pendulum_weight: self.pendulum_weight * emphasis.sqrt(),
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
                deactivation_time_constant_s: Some(g[4]),
            },
            ActivationMode::Static => Activation {
                time_constant_s: 0.0,
                deactivation_time_constant_s: None,
                delay_s: 0.0,
                threshold_us: g[0],
                scale_us: g[1],
            },
        }
    }

    /// The genes of the activation stage: τ, δ, threshold, scale, τ_d (static: threshold,
    /// scale).
    pub fn stage_genes(&self) -> std::ops::Range<usize> {
        let k = self.nodes();
        match self.problem.activation {
            ActivationMode::Dynamic => k..k + 5,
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
        let release = match self.friction_gene() {
            Some(g) => {
                passive.friction = Some(Friction { coulomb_nm: x[g] });
                g + 1
            }
            None => from + n,
        };
        (passive, self.pendulum.map(|_| x[release]))
    }

    /// The gene of the friction `c` (after the correction's), when the passive model is
    /// refined and stage 1 fitted a friction: stage 2 refines it but does not bring one in
    /// (from none, on a session's FES trials and pendulum it went to 0.003 Nm; on a
    /// recruitment curve and its free swing alone it traded with the fatigue).
    pub fn friction_gene(&self) -> Option<usize> {
        (self.refine && self.problem.passive.friction.is_some())
            .then(|| self.fatigue_genes().end + CORRECTION_NODES * CORRECTION_NODES)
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

/// Runs the fit: `settings.generations` iterations on the smooth form, `render_iterations` on
/// its fuzzy rendering, saving to and resuming from `checkpoint` as [`run`] does. `pendulum` is
/// required when the passive model is refined.
pub fn fit(
    problem: &ActiveProblem,
    pendulum: Option<&PendulumTrial>,
    subject: &Subject,
    settings: &Stage2Settings,
    checkpoint: Option<&Path>,
    observer: &mut dyn Observer,
) -> Result<(MuscleCandidate, Outcome), Stage2Error> {
    let pendulum = match settings.passive {
        PassiveFit::Held => None,
        PassiveFit::Refined => Some(pendulum.ok_or(Stage2Error::NoPendulum)?),
    };
    let (table, start) = MuscleProblem::new(problem, pendulum, subject, settings);
    run(&table, start, settings, checkpoint, observer)
}

/// The checkpoints of [`run`]'s polishes given `checkpoint`, its last's first: the
/// pendulum's polishes again (`<stem>.pendulum3.json` to `<stem>.pendulum1.json`, when the
/// rendering is over its allowance), `<stem>.render.json`, `<stem>.fine.json` and
/// `checkpoint` itself (the search step's).
pub fn checkpoint_files(checkpoint: &Path) -> [PathBuf; EMPHASES + 3] {
    let mut files = std::array::from_fn(|_| checkpoint.to_path_buf());
    for (i, f) in files.iter_mut().take(EMPHASES).enumerate() {
        *f = part_path(checkpoint, &format!("pendulum{}", EMPHASES - i));
    }
    files[EMPHASES] = part_path(checkpoint, "render");
    files[EMPHASES + 1] = part_path(checkpoint, "fine");
    files
}

/// Levenberg–Marquardt from `start`: `settings.generations` iterations on the smooth form,
/// `render_iterations` on its fuzzy rendering (activation stage and fatigue held), then, while
/// the rendering costs the pendulum more than [`PENDULUM_ALLOWANCE`], up to
/// `EMPHASIS_ITERATIONS` (5) more on it at a time with the pendulum weighing more ([`EMPHASES`]
/// times at most; when the last still costs it more, the polish whose trials score best,
/// [`kept_polish`]). With `checkpoint`, each polish saves its state after every iteration
/// ([`checkpoint_files`]) and resumes from it, bit-identical to a run not interrupted.
pub fn run(
    table: &MuscleProblem<'_>,
    start: Vec<f64>,
    settings: &Stage2Settings,
    checkpoint: Option<&Path>,
    observer: &mut dyn Observer,
) -> Result<(MuscleCandidate, Outcome), Stage2Error> {
    let from = start.clone();
    run_from(table, (start, &from), settings, checkpoint, observer)
}

/// [`run`] with its ridges towards `start` as [`run`]'s, its search starting at `from`.
pub fn run_from(
    table: &MuscleProblem<'_>,
    (start, from): (Vec<f64>, &[f64]),
    settings: &Stage2Settings,
    checkpoint: Option<&Path>,
    observer: &mut dyn Observer,
) -> Result<(MuscleCandidate, Outcome), Stage2Error> {
    let files = checkpoint.map(checkpoint_files);
    let path = |i: usize| files.as_ref().map(|f| f[i].clone());
    let emphasis_paths: Vec<Option<PathBuf>> = (0..EMPHASES).map(path).collect();
    let [render_path, fine_path, coarse_path] = [EMPHASES, EMPHASES + 1, EMPHASES + 2].map(path);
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
        from,
        (0, 0),
        coarse_path.as_deref(),
        observer,
    )?;
    if coarse.stop == StopReason::Interrupted {
        return Ok((table.decode(&coarse.best_x), coarse));
    }
    let fine = polish(
        &Anchored::new(table, start.clone(), &free, ridge.clone()),
        &config(settings.generations - coarse_iterations),
        &coarse.best_x,
        (coarse.generations, coarse.evaluations),
        fine_path.as_deref(),
        observer,
    )?;
    if fine.stop == StopReason::Interrupted {
        return Ok((table.decode(&fine.best_x), fine));
    }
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
            &Anchored::new(
                &fuzzy_searching,
                smooth.best_x.clone(),
                &free,
                ridge.clone(),
            ),
        ),
        &config(settings.render_iterations),
        &smooth.best_x,
        (smooth.generations, smooth.evaluations),
        render_path.as_deref(),
        observer,
    )?;
    let mut history = smooth.history;
    history.extend(out.history.iter().cloned());
    // 3. A rendering that costs the pendulum more than [`PENDULUM_ALLOWANCE`], polished
    //    again as it was with the pendulum weighing more, until it does not: on the fit's own
    //    Jacobians (on the search step's, a real session's free swing did not move from
    //    0.2198 deg² even weighing 4096×; on its own, 0.2029 at 4×).
    let allowed = fuzzy.pendulum_allowance();
    let over = |x: &[f64]| {
        allowed.is_some_and(|a| {
            fuzzy
                .released_mse(&fuzzy.passive(x).0)
                .is_some_and(|m| m > a)
        })
    };
    let mut out = out;
    let mut emphasis = 1.0;
    // Each polish that left the pendulum over its allowance.
    let mut over_allowance: Vec<Outcome> = Vec::new();
    for path in emphasis_paths.iter().rev() {
        if !over(&out.best_x) {
            break;
        }
        emphasis *= EMPHASIS_STEP;
        let again = polish(
            &Anchored::new(
                &fuzzy.emphasised(emphasis),
                smooth.best_x.clone(),
                &free,
                ridge.clone(),
            ),
            &config(EMPHASIS_ITERATIONS),
            &out.best_x,
            (out.generations, out.evaluations),
            path.as_deref(),
            observer,
        )?;
        history.extend(again.history.iter().cloned());
        let interrupted = again.stop == StopReason::Interrupted;
        over_allowance.push(std::mem::replace(&mut out, again));
        if interrupted {
            return Ok((fuzzy.decode(&out.best_x), Outcome { history, ..out }));
        }
    }
    // Still over after the last: the polish whose trials score best.
    if !over_allowance.is_empty() && over(&out.best_x) {
        let tried: Vec<Vec<f64>> = (over_allowance.iter().chain([&out]))
            .map(|o| o.best_x.clone())
            .collect();
        let k = kept_polish(&MeanSquare(&fuzzy).objectives(&tried));
        if let Some(kept) = over_allowance.into_iter().nth(k) {
            out = Outcome {
                best_x: kept.best_x,
                best_f: kept.best_f,
                ..out
            };
        }
    }
    let candidate = fuzzy.decode(&out.best_x);
    let out = Outcome { history, ..out };
    Ok((candidate, out))
}
