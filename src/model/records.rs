//! How a fit ran, as a model file keeps it: the settings of each stage (with the overrides a
//! fit is asked for and their checks), the records of stage 1 and stage 2 (a session's is
//! `session_record.rs`), and the dynamics they ran on. Plain data: no optimiser or engine
//! types.

use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::model::moments::fuzzy::{MfShape, RuleBase};

/// Which optimiser fits stage 1.
#[cfg_attr(feature = "tool", derive(clap::ValueEnum))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Optimizer {
    /// The papers' binary GA (SPEC §3.4), random initial population.
    Ga,
    /// CMA-ES from the regular partition of SPEC §3.2 and the nominal inertia.
    Cmaes,
    /// The default: CMA-ES at the coarse search step, then Levenberg–Marquardt on the residuals
    /// at the accurate step, which also gives the reported MSE.
    #[default]
    CmaesLm,
}

impl Optimizer {
    /// Population (GA) or λ (CMA-ES) by default.
    pub fn default_population(self) -> usize {
        match self {
            Optimizer::Ga => 50,
            Optimizer::Cmaes | Optimizer::CmaesLm => 20,
        }
    }

    /// Generations by default: the papers' 200 (GA); 1 100 for CMA-ES alone (22 001
    /// evaluations reach the noise floor); 250 before the polish.
    pub fn default_generations(self) -> usize {
        match self {
            Optimizer::Ga => 200,
            Optimizer::Cmaes => 1100,
            Optimizer::CmaesLm => 250,
        }
    }
}

/// Search step of `cmaes-lm` by default (s): 4× the accurate 1 ms, 4× cheaper; rapier's error at
/// it is a fraction of a degree (`fesknee compare`), and the polish runs at `dt_s`.
pub const SEARCH_DT_S: f64 = 0.004;
/// The finest step a fit or scene accepts (s).
pub const MIN_DT_S: f64 = 0.0001;
/// Levenberg–Marquardt iterations at most, by default.
pub const LM_ITERATIONS: usize = 40;
/// Ridge of the stage-1 polish by default: none (a ridge towards the regular partition cost
/// training accuracy and did not make validation better on the default trials).
pub const RIDGE: f64 = 0.0;

/// What a stage-1 fit is asked for beyond its optimiser and seed (the command line's flags,
/// the Python keywords); `None` keeps the optimiser's default.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Stage1Overrides {
    pub shape: Option<MfShape>,
    pub dynamics: Option<Backend>,
    pub dt_s: Option<f64>,
    pub substeps: Option<usize>,
    pub population: Option<usize>,
    pub generations: Option<usize>,
    /// Default: the default search step, or the accurate step if that is coarser.
    pub search_dt_s: Option<f64>,
    pub lm_iterations: Option<usize>,
    pub ridge: Option<f64>,
    pub friction: Option<bool>,
}

/// What a stage-2 fit is asked for beyond its optimiser, activation stage and seed (the
/// command line's flags, the Python keywords); `None` keeps the optimiser's default.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Stage2Overrides {
    pub rule_base: Option<RuleBase>,
    pub population: Option<usize>,
    pub generations: Option<usize>,
    pub render_iterations: Option<usize>,
    pub ridge: Option<f64>,
    pub passive: Option<PassiveFit>,
}

/// Settings of a stage-1 fit, stored in the model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stage1Settings {
    pub shape: MfShape,
    pub dynamics: Backend,
    pub dt_s: f64,
    pub substeps: usize,
    pub optimizer: Optimizer,
    pub seed: u64,
    /// GA: population; CMA-ES: λ.
    pub population: usize,
    /// GA: generations; CMA-ES: evaluation budget ÷ λ.
    pub generations: usize,
    /// `cmaes-lm`: the step (s) of the CMA-ES search.
    #[serde(default = "default_search_dt")]
    pub search_dt_s: f64,
    /// `cmaes-lm`: Levenberg–Marquardt iterations at most.
    #[serde(default = "default_lm_iterations")]
    pub lm_iterations: usize,
    /// `cmaes-lm`: ridge weight `ρ` of the polish pulling the fuzzy genes (membership
    /// functions, rule weights) towards the regular partition of SPEC §3.2.
    #[serde(default)]
    pub ridge: f64,
    /// The knee's dry friction `c` fitted beside the fuzzy model (project extension; by default
    /// with `cmaes-lm`, which polishes it in at the papers' fit and searches for it once more,
    /// and not with `ga` or `cmaes`, the papers' genes). Written only when on: a file without
    /// it was fitted without.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub friction: bool,
}

fn default_search_dt() -> f64 {
    SEARCH_DT_S
}

fn default_lm_iterations() -> usize {
    LM_ITERATIONS
}

/// A fit setting outside its range: the setting (its field in the settings, e.g.
/// `population`) and the range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{setting} must be {allowed}, got {got}")]
pub struct SettingError {
    pub setting: &'static str,
    pub allowed: &'static str,
    pub got: String,
}

fn setting(
    ok: bool,
    name: &'static str,
    allowed: &'static str,
    got: impl std::fmt::Display,
) -> Result<(), SettingError> {
    if ok {
        Ok(())
    } else {
        Err(SettingError {
            setting: name,
            allowed,
            got: got.to_string(),
        })
    }
}

/// The accurate and the search step (s) in [0.1 ms, 10 ms] (finer steps add nothing the
/// 1 ms default misses and would make a fit run for days), and 1 to 64 substeps.
fn check_steps(
    (dt_name, dt): (&'static str, f64),
    (search_name, search_dt): (&'static str, f64),
    substeps: usize,
) -> Result<(), SettingError> {
    let step_ok = |dt: f64| (MIN_DT_S..=0.01).contains(&dt);
    setting(step_ok(dt), dt_name, "in [0.0001, 0.01] s", dt)?;
    setting(
        step_ok(search_dt),
        search_name,
        "in [0.0001, 0.01] s",
        search_dt,
    )?;
    setting(
        (1..=64).contains(&substeps),
        "substeps",
        "1 to 64",
        substeps,
    )
}

fn check_generations(generations: usize) -> Result<(), SettingError> {
    setting(
        (1..=1_000_000).contains(&generations),
        "generations",
        "1 to 1000000",
        generations,
    )
}

fn check_ridge(name: &'static str, ridge: f64) -> Result<(), SettingError> {
    setting(
        ridge.is_finite() && ridge >= 0.0,
        name,
        "a number >= 0",
        ridge,
    )
}

impl Stage1Settings {
    /// Every setting within its range, checked before the first evaluation.
    pub fn check(&self) -> Result<(), SettingError> {
        check_steps(
            ("dt_s", self.dt_s),
            ("search_dt_s", self.search_dt_s),
            self.substeps,
        )?;
        let min_population = match self.optimizer {
            Optimizer::Ga => 2,
            Optimizer::Cmaes | Optimizer::CmaesLm => 4,
        };
        setting(
            self.population >= min_population && self.population <= 10_000,
            "population",
            "4 to 10000 (GA: 2 to 10000)",
            self.population,
        )?;
        check_generations(self.generations)?;
        check_ridge("ridge", self.ridge)
    }

    /// The defaults of `optimizer` for a fit on `dynamics`.
    pub fn defaults(optimizer: Optimizer, seed: u64) -> Self {
        Self {
            shape: MfShape::Tri,
            dynamics: Backend::Rapier,
            dt_s: 0.001,
            substeps: 1,
            optimizer,
            seed,
            population: optimizer.default_population(),
            generations: optimizer.default_generations(),
            search_dt_s: SEARCH_DT_S,
            lm_iterations: LM_ITERATIONS,
            ridge: RIDGE,
            // On the pipeline's trials the complete model then validates at 1.388 deg² on the
            // FES trial (1.593 without), the default session's 24-min trial at 1.40 (1.71),
            // and a real pendulum test fits at 0.557 (0.630).
            friction: optimizer == Optimizer::CmaesLm,
        }
    }

    /// `optimizer`'s defaults with what `asked` changes, checked ([`Stage1Settings::check`]).
    pub fn asked(
        optimizer: Optimizer,
        seed: u64,
        asked: &Stage1Overrides,
    ) -> Result<Self, SettingError> {
        let d = Self::defaults(optimizer, seed);
        let dt_s = asked.dt_s.unwrap_or(d.dt_s);
        let settings = Self {
            shape: asked.shape.unwrap_or(d.shape),
            dynamics: asked.dynamics.unwrap_or(d.dynamics),
            dt_s,
            substeps: asked.substeps.unwrap_or(d.substeps),
            population: asked.population.unwrap_or(d.population),
            generations: asked.generations.unwrap_or(d.generations),
            search_dt_s: asked.search_dt_s.unwrap_or(d.search_dt_s.max(dt_s)),
            lm_iterations: asked.lm_iterations.unwrap_or(d.lm_iterations),
            ridge: asked.ridge.unwrap_or(d.ridge),
            friction: asked.friction.unwrap_or(d.friction),
            ..d
        };
        settings.check()?;
        Ok(settings)
    }

    /// Generations and iterations the progress bar counts.
    pub fn progress_length(&self) -> usize {
        match self.optimizer {
            Optimizer::CmaesLm => {
                let runs = 1 + usize::from(self.friction);
                (self.generations + self.lm_iterations) * runs + self.lm_iterations * (runs - 1)
            }
            _ => self.generations,
        }
    }
}

/// The record of a fit, stored in the model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stage1Fit {
    pub settings: Stage1Settings,
    /// The training trial.
    pub data: String,
    /// Training MSE (deg²).
    pub mse: f64,
    /// Identified release angle of the training trial (deg).
    pub release_deg: f64,
    pub evaluations: usize,
    pub history: Vec<Generation>,
}

/// How the active model reads the stimulation (SPEC §3.6).
#[cfg_attr(feature = "tool", derive(clap::ValueEnum))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ActivationMode {
    /// The default: a dead time and first-order lag in front of the fuzzy system.
    #[default]
    Dynamic,
    /// The papers' static map of the pulsewidth now.
    Static,
}

/// Which optimiser fits stage 2.
#[cfg_attr(feature = "tool", derive(clap::ValueEnum))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ActiveOptimizer {
    /// The default: an equation-error start from the data, then Levenberg–Marquardt on the
    /// simulated angles (coarse step first, then the accurate one).
    #[default]
    Lm,
    /// The papers' MOGA on (MSE, Σw), grid125 (000 §2.8), then pruning below the mean weight.
    Moga,
    /// The papers' binary GA, full625 (002).
    Ga,
}

/// Default [`Stage2Settings::ridge`]: a 1 Nm move of one active node from the start costs as
/// much as 8.5e-5 deg² of the stacked trials' MSE (0.07 deg² of squared error summed over
/// 800 samples).
pub const ACTIVE_RIDGE: f64 = 8.5e-5;
/// Default [`Stage2Settings::passive_ridge`]: a 1 Nm correction at one node costs as much as
/// 8.5e-3 deg² of the stacked trials' MSE (7 deg² of squared error summed over 800 samples),
/// so only what both trials need moves it.
pub const PASSIVE_RIDGE: f64 = 8.5e-3;

/// What stage 2 does with the stage-1 passive model.
#[cfg_attr(feature = "tool", derive(clap::ValueEnum))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum PassiveFit {
    /// Kept as stage 1 left it (the papers).
    #[default]
    Held,
    /// Corrected where the FES trial needs it, under the pendulum trial too (project method).
    Refined,
}

/// Settings of a stage-2 fit, stored in the model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stage2Settings {
    pub rule_base: RuleBase,
    pub activation: ActivationMode,
    pub optimizer: ActiveOptimizer,
    pub seed: u64,
    /// MOGA/GA population.
    pub population: usize,
    /// MOGA/GA generations; `lm`: iterations on the smooth muscle form.
    pub generations: usize,
    pub dt_s: f64,
    pub substeps: usize,
    /// `lm`: the coarse step (s) the start's candidates are simulated at.
    pub search_dt_s: f64,
    /// `lm`: iterations on the fuzzy model after those on the smooth form (older files'
    /// `search_iterations` reads here: it only records how a finished fit ran).
    #[serde(default, alias = "search_iterations")]
    pub render_iterations: usize,
    /// `lm`: ridge ρ pulling each node moment of the active map towards the equation-error
    /// start (then, on the fuzzy rendering, towards the smooth form's fit): a 1 Nm move costs
    /// ρ deg² of the trials' MSE.
    pub ridge: f64,
    /// Whether the stage-1 passive model is held, or refined by a correction table fitted
    /// with the active model on the FES and pendulum trials together (`lm` only).
    #[serde(default)]
    pub passive: PassiveFit,
    /// `lm` with a refined passive model: ridge ρ pulling each node of the correction towards
    /// 0 (a 1 Nm correction costs ρ deg² of the trials' MSE).
    #[serde(default)]
    pub passive_ridge: f64,
    /// `lm`: points of the start's grid over the activation stage: `τ`, `δ`, recruitment
    /// threshold and scale (each spans the subject's range).
    pub prior_grid: [usize; 4],
}

impl Stage2Settings {
    /// Every setting within its range, checked before the first evaluation.
    pub fn check(&self) -> Result<(), SettingError> {
        check_steps(
            ("dt_s", self.dt_s),
            ("search_dt_s", self.search_dt_s),
            self.substeps,
        )?;
        if self.optimizer != ActiveOptimizer::Lm {
            setting(
                (2..=10_000).contains(&self.population),
                "population",
                "2 to 10000",
                self.population,
            )?;
        }
        check_generations(self.generations)?;
        setting(
            self.render_iterations <= 1_000,
            "render_iterations",
            "0 to 1000",
            self.render_iterations,
        )?;
        setting(
            self.rule_base == RuleBase::Full625 || self.optimizer != ActiveOptimizer::Lm,
            "rule_base",
            "full625 with the lm optimizer (its muscle form a·F needs a consequent mix per cell; grid125 is the papers' MOGA structure, for moga)",
            "grid125",
        )?;
        check_ridge("ridge", self.ridge)?;
        check_ridge("passive_ridge", self.passive_ridge)?;
        setting(
            self.passive == PassiveFit::Held || self.optimizer == ActiveOptimizer::Lm,
            "passive",
            "held with the moga or ga optimizer (refined needs lm)",
            format!("{:?}", self.passive).to_lowercase(),
        )?;
        setting(
            self.prior_grid.iter().all(|&n| (1..=50).contains(&n)),
            "prior_grid",
            "1 to 50 points per parameter",
            format!("{:?}", self.prior_grid),
        )
    }

    /// The defaults of `optimizer` (the papers' settings for `moga` and `ga`).
    pub fn defaults(optimizer: ActiveOptimizer, activation: ActivationMode, seed: u64) -> Self {
        let (rule_base, population, generations) = match optimizer {
            ActiveOptimizer::Lm => (RuleBase::Full625, 0, 15),
            ActiveOptimizer::Moga => (RuleBase::Grid125, 50, 200),
            ActiveOptimizer::Ga => (RuleBase::Full625, 50, 170),
        };
        Self {
            rule_base,
            activation,
            optimizer,
            seed,
            population,
            generations,
            dt_s: 0.001,
            substeps: 1,
            search_dt_s: 0.004,
            render_iterations: 3,
            ridge: ACTIVE_RIDGE,
            passive: if optimizer == ActiveOptimizer::Lm {
                PassiveFit::Refined
            } else {
                PassiveFit::Held
            },
            passive_ridge: PASSIVE_RIDGE,
            prior_grid: [6, 5, 8, 6],
        }
    }

    /// The defaults of `optimizer` and `activation` with what `asked` changes, checked
    /// ([`Stage2Settings::check`]).
    pub fn asked(
        (optimizer, activation): (ActiveOptimizer, ActivationMode),
        seed: u64,
        asked: &Stage2Overrides,
    ) -> Result<Self, SettingError> {
        let d = Self::defaults(optimizer, activation, seed);
        let settings = Self {
            rule_base: asked.rule_base.unwrap_or(d.rule_base),
            population: asked.population.unwrap_or(d.population),
            generations: asked.generations.unwrap_or(d.generations),
            render_iterations: asked.render_iterations.unwrap_or(d.render_iterations),
            ridge: asked.ridge.unwrap_or(d.ridge),
            passive: asked.passive.unwrap_or(d.passive),
            ..d
        };
        settings.check()?;
        Ok(settings)
    }

    /// Generations and iterations the progress bar counts.
    pub fn progress_length(&self) -> usize {
        match self.optimizer {
            ActiveOptimizer::Lm => self.generations + self.render_iterations,
            _ => self.generations,
        }
    }
}

/// Rules before and after deleting those below the mean weight (000 eq. 6).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pruning {
    pub rules_before: usize,
    pub rules_after: usize,
    /// The mean weight `w_ave` the rules were cut at.
    pub mean_weight: f64,
    /// Training MSE (deg²) before and after pruning.
    pub mse_before: f64,
    pub mse_after: f64,
}

/// The record of a stage-2 fit, stored in the model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stage2Fit {
    pub settings: Stage2Settings,
    /// The training trial.
    pub data: String,
    /// Where the delivered programme came from (a file, or the trial's column).
    pub stimulation: String,
    /// Training MSE (deg²) of the model as saved.
    pub mse: f64,
    /// With a refined passive model: the pendulum trial fitted with it, and its MSE (deg²).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pendulum: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pendulum_mse: Option<f64>,
    /// The model's own rest angle the trial starts from (deg).
    pub rest_deg: f64,
    pub evaluations: usize,
    /// One entry per generation (MOGA: the MSE objective) or per Levenberg–Marquardt iteration
    /// (`lm`: the mean square of the residuals including the ridge, coarse step first).
    pub history: Vec<Generation>,
    /// MOGA: the final Pareto front as (MSE, Σw), sorted by MSE.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub front: Vec<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pruning: Option<Pruning>,
}

/// Which dynamics integrate the shank–foot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// rapier multibody from the URDF (SPEC §2.3), the mission's engine.
    #[default]
    Rapier,
    /// Exact rigid body, RK4 (SPEC §2.1).
    Rigid,
    /// The papers' Kane equation, RK4 (SPEC §2.2).
    Kane,
}

impl Backend {
    pub const ALL: [Backend; 3] = [Backend::Rapier, Backend::Rigid, Backend::Kane];

    pub fn name(&self) -> &'static str {
        match self {
            Backend::Rapier => "rapier",
            Backend::Rigid => "rigid",
            Backend::Kane => "kane",
        }
    }
}

impl FromStr for Backend {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Backend::ALL
            .into_iter()
            .find(|b| b.name() == s)
            .ok_or_else(|| format!("unknown dynamics `{s}` (rapier, rigid or kane)"))
    }
}

/// One generation of a fit (or one Levenberg–Marquardt iteration) as its record keeps it:
/// the objective's best, mean (over the candidates that simulated) and worst, and the best so
/// far; `None` (`null` in the file) where no candidate simulated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Generation {
    pub generation: usize,
    pub evaluations: usize,
    pub best: Option<f64>,
    pub mean: Option<f64>,
    pub worst: Option<f64>,
    pub best_ever: Option<f64>,
    /// MOGA: size of the Pareto archive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub front_size: Option<usize>,
    /// MOGA with two objectives: hypervolume of the archive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hypervolume: Option<f64>,
}
