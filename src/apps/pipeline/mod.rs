//! The main job on built-in defaults (the papers' method, end to end): generate the default
//! subject's pendulum trials (training 70°, validation 55°) and FES trials (training ×1.0,
//! validation ×1.1), fit stage 1 (inertia and fuzzy passive model) and stage 2 (fuzzy active
//! model, with the activation stage and, for comparison, the papers' static map), validate
//! both, and write trials, models, report and recordings to one folder.

mod report;

#[cfg(feature = "record")]
use report::record;
use report::{Figures, active_report, report, session_report};

use std::path::{Path, PathBuf};

use crate::apps::experiment::{Fes, Goniometer, Pendulum, programme_path};
use crate::engine::LegModel;
use crate::formats::stimulation::PulseTrain;
use crate::formats::trial::Trial;
use crate::identify::stage1::{self, Candidate, PassiveProblem, Stage1Fit, Stage1Settings};
use crate::identify::stage2::{
    self, ActivationMode, ActiveOptimizer, ActiveProblem, PendulumTrial, Stage2Result,
};
use crate::identify::validate::{Validation, predict_fes, predict_passive};
use crate::identify::{Evaluator, TrialSeries};
use crate::model::Stage2Settings;
use crate::model::subject::{BodyParams, Subject};
use crate::optim::Observer;

/// What stops the pipeline: a setting, a file it reads or writes, or a fit.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error(transparent)]
    Setting(#[from] crate::model::SettingError),
    #[error("creating {}: {source}", path.display())]
    CreateDir {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("writing {}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Subject(#[from] crate::model::subject::SubjectError),
    #[error(transparent)]
    Urdf(#[from] crate::engine::UrdfError),
    #[error(transparent)]
    Experiment(#[from] crate::apps::experiment::ExperimentError),
    #[error(transparent)]
    Trial(#[from] crate::formats::trial::TrialError),
    #[error(transparent)]
    Stimulation(#[from] crate::formats::stimulation::StimulationError),
    #[error(transparent)]
    Session(#[from] crate::formats::session::SessionError),
    #[error(transparent)]
    Stage1(#[from] crate::identify::FitError),
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    #[error(transparent)]
    Stage2(#[from] crate::identify::stage2::Stage2Error),
    #[error(transparent)]
    Score(#[from] crate::identify::session::SessionFitError),
    #[error(transparent)]
    Fis(#[from] crate::fuzzy::FisError),
    #[error(transparent)]
    Figure(#[from] crate::apps::figures::FigureError),
    #[cfg(feature = "record")]
    #[error(transparent)]
    Record(#[from] crate::record::RecordError),
    /// A fitted model diverges on a trial it is scored on.
    #[error("the {model} model does not simulate {trial}")]
    DoesNotSimulate {
        model: &'static str,
        trial: &'static str,
    },
    #[error("the complete model has no passive part")]
    NoPassive,
}

type Result<T> = std::result::Result<T, PipelineError>;

/// Inputs of the pipeline.
#[derive(Debug, Clone)]
pub struct Pipeline {
    pub out: PathBuf,
    /// The synthetic truth the trials are generated from.
    pub truth: PathBuf,
    /// What the fit reads: nominal values and ranges.
    pub subject: PathBuf,
    pub urdf: PathBuf,
    pub train_release_deg: f64,
    pub validation_release_deg: f64,
    /// Amplitude scale of the FES validation trial's programme (SPEC §4.4: 1.1).
    pub validation_scale: f64,
    pub noise_deg: f64,
    pub settings: Stage1Settings,
    /// Stage-2 fits to run and report, the first one being the complete model.
    pub active: Vec<Stage2Settings>,
}

/// What the main job fits, as its command line asks: stage 1's CMA-ES generations, the seed,
/// `quick` (the smoke test's budgets: 3 generations, one iteration of everything) and
/// `papers` (the papers' MOGA and GA on the static map beside the default fits).
#[derive(Debug, Clone, Copy)]
pub struct Plan {
    pub generations: usize,
    pub seed: u64,
    pub quick: bool,
    pub papers: bool,
}

impl Pipeline {
    /// The main job on the default protocols (SPEC §4.4: releases at 70° and 55°, the FES
    /// validation at ×1.1, σ = 1°) from `truth`, fitted with `subject` on `urdf` as `plan`
    /// says: stage 1 by CMA-ES + LM; stage 2 the dynamic activation with the refined passive
    /// model (the complete model), and beside it the static map on stage 1's passive model (a
    /// correction fitted with it would absorb what a static map misses, at the pendulum's
    /// cost).
    pub fn planned(
        out: PathBuf,
        (truth, subject, urdf): (PathBuf, PathBuf, PathBuf),
        plan: Plan,
    ) -> Self {
        use crate::model::{ActivationMode, ActiveOptimizer, PassiveFit};
        let mut settings = Stage1Settings {
            generations: plan.generations,
            ..Stage1Settings::defaults(stage1::Optimizer::CmaesLm, plan.seed)
        };
        let mut active = vec![
            Stage2Settings::defaults(ActiveOptimizer::Lm, ActivationMode::Dynamic, plan.seed),
            Stage2Settings {
                passive: PassiveFit::Held,
                ..Stage2Settings::defaults(ActiveOptimizer::Lm, ActivationMode::Static, plan.seed)
            },
        ];
        if plan.quick {
            settings.generations = settings.generations.min(3);
            settings.lm_iterations = 1;
            for s in &mut active {
                s.prior_grid = [2; 4];
                s.render_iterations = 1;
                s.generations = 1;
            }
        }
        if plan.papers {
            for optimizer in [ActiveOptimizer::Moga, ActiveOptimizer::Ga] {
                active.push(Stage2Settings::defaults(
                    optimizer,
                    ActivationMode::Static,
                    plan.seed,
                ));
            }
        }
        Self {
            out,
            truth,
            subject,
            urdf,
            train_release_deg: 70.0,
            validation_release_deg: 55.0,
            validation_scale: 1.1,
            noise_deg: 1.0,
            settings,
            active,
        }
    }
}

/// One stage-2 fit of the pipeline.
#[derive(Debug, Clone)]
pub struct ActiveReport {
    pub settings: Stage2Settings,
    pub training_mse: f64,
    pub rules: usize,
    pub validation: Validation,
    /// With a refined passive model: its pendulum training MSE and validation.
    pub pendulum: Option<(f64, Validation)>,
    pub seconds: f64,
    pub file: PathBuf,
    /// The MOGA's Pareto front (MSE, Σ weights); empty for other optimisers.
    pub front: Vec<[f64; 2]>,
}

/// What the pipeline found.
#[derive(Debug, Clone)]
pub struct PipelineReport {
    pub truth: BodyParams,
    pub fit: Stage1Fit,
    pub candidate: Candidate,
    pub validation: Validation,
    pub active: Vec<ActiveReport>,
    pub seconds: f64,
    pub markdown: String,
}

/// The goniometer of the default protocols (SPEC §4.4) with noise σ and seed.
fn goniometer(noise_deg: f64, seed: u64) -> Goniometer {
    Goniometer {
        noise_deg,
        seed,
        ..Default::default()
    }
}

/// Writes `trial` to `out/name.csv` and, for FES, its programme next to it.
fn save(out: &Path, name: &str, trial: &Trial, programme: Option<&PulseTrain>) -> Result<PathBuf> {
    let path = out.join(format!("{name}.csv"));
    trial.save(&path)?;
    if let Some(p) = programme {
        p.save(&programme_path(&path))?;
    }
    Ok(path)
}

impl Pipeline {
    /// Runs everything; `progress(label, length)` gives each fit its observer.
    pub fn run(
        &self,
        progress: &mut dyn FnMut(&str, usize) -> Box<dyn Observer>,
    ) -> Result<PipelineReport> {
        let started = std::time::Instant::now();
        self.settings.check()?;
        for s in &self.active {
            s.check()?;
        }
        let out = &self.out;
        std::fs::create_dir_all(out).map_err(|source| PipelineError::CreateDir {
            path: out.clone(),
            source,
        })?;
        let truth = Subject::load(&self.truth)?;
        let subject = Subject::load(&self.subject)?;
        let leg = LegModel::load(&self.urdf)?;
        let seed = self.settings.seed;
        let pendulum = |release_deg: f64, seed: u64| {
            Pendulum {
                release_deg,
                duration_s: 12.0,
            }
            .trial(&truth, &leg, &goniometer(self.noise_deg, seed))
        };
        let (train_traj, train) = pendulum(self.train_release_deg, seed)?;
        let (valid_traj, valid) = pendulum(self.validation_release_deg, seed + 1000)?;
        let programmes = [
            PulseTrain::default_training(1.0),
            PulseTrain::default_training(self.validation_scale),
        ];
        let fes = |programme: &PulseTrain, seed: u64| {
            Fes {
                programme: programme.clone(),
            }
            .trial(&truth, &leg, &goniometer(self.noise_deg, seed))
        };
        let (fes_train_traj, fes_train) = fes(&programmes[0], seed + 2000)?;
        let (fes_valid_traj, fes_valid) = fes(&programmes[1], seed + 3000)?;
        let train_path = save(out, "pendulum-train", &train, None)?;
        save(out, "pendulum-validation", &valid, None)?;
        let fes_train_path = save(out, "fes-train", &fes_train, Some(&programmes[0]))?;
        save(out, "fes-validation", &fes_valid, Some(&programmes[1]))?;
        let session_path = out.join("session.toml");
        session_file().save(&session_path)?;

        // Stage 1.
        let stage1_started = std::time::Instant::now();
        let stepping = self.settings.stepping();
        let problem = PassiveProblem::for_settings(
            TrialSeries::of(&train),
            &subject,
            leg.clone(),
            &self.settings,
        )?;
        let mut observer = progress("stage 1 fit", self.settings.progress_length());
        let result = stage1::fit_runs(
            &problem,
            &subject,
            &self.settings,
            1,
            &train_path.display().to_string(),
            None,
            observer.as_mut(),
        )?;
        drop(observer);
        let stage1_seconds = stage1_started.elapsed().as_secs_f64();
        let stage1_model = result.model(&subject);
        stage1_model.save(&out.join("passive.json"))?;
        let (candidate, fit) = (result.candidate, result.fit);
        let evaluator = Evaluator::new(
            TrialSeries::of(&valid),
            &subject,
            leg.clone(),
            self.settings.dynamics,
            stepping,
        )?;
        let evaluator_train = problem.evaluator.clone();
        let stage1_passive = candidate.passive_model();
        let (validation, valid_predicted) =
            predict_passive(&evaluator, &candidate.body, &stage1_passive).ok_or(
                PipelineError::DoesNotSimulate {
                    model: "fitted",
                    trial: "the validation trial",
                },
            )?;

        // Stage 2: each requested fit, validated on the ×1.1 trial.
        let mut active = Vec::new();
        let mut complete: Option<(ActiveProblem, Stage2Result)> = None;
        let mut fes_predicted: Option<Vec<Vec<f64>>> = None;
        for (i, settings) in self.active.iter().enumerate() {
            let t0 = std::time::Instant::now();
            let problem = ActiveProblem::new(
                TrialSeries::of(&fes_train),
                programmes[0].clone(),
                &subject,
                leg.clone(),
                &stage1_model,
                settings,
            )?;
            let label = format!("stage 2 fit ({})", stage2_label(settings));
            let mut observer = progress(&label, settings.progress_length());
            let programme_file = programme_path(&fes_train_path).display().to_string();
            let pendulum_trial = PendulumTrial {
                evaluator: evaluator_train.with_stepping(settings.stepping()),
                release_deg: candidate.release_deg,
            };
            let result = stage2::fit(
                &problem,
                Some((&pendulum_trial, &train_path.display().to_string())),
                &subject,
                settings,
                (&fes_train_path.display().to_string(), &programme_file),
                None,
                observer.as_mut(),
            )?;
            drop(observer);
            let model = result.model(&stage1_model);
            let passive = model.passive_model().ok_or(PipelineError::NoPassive)?;
            let problem = problem.refined(&passive)?;
            let pendulum_validation = match &result.passive {
                Some(passive) => Some(
                    predict_passive(&evaluator, &candidate.body, passive)
                        .ok_or(PipelineError::DoesNotSimulate {
                            model: "refined",
                            trial: "the pendulum validation trial",
                        })?
                        .0,
                ),
                None => None,
            };
            let file = out.join(if i == 0 {
                "model.json".to_string()
            } else {
                format!("model-{}.json", stage2_label(settings).replace(", ", "-"))
            });
            model.save(&file)?;
            let check = ActiveProblem::new(
                TrialSeries::of(&fes_valid),
                programmes[1].clone(),
                &subject,
                leg.clone(),
                &model,
                settings,
            )?;
            let (v, fes_valid_predicted) =
                predict_fes(&check, &result.active, result.activation.as_ref()).ok_or(
                    PipelineError::DoesNotSimulate {
                        model: "fitted",
                        trial: "the FES validation trial",
                    },
                )?;
            active.push(ActiveReport {
                settings: settings.clone(),
                training_mse: result.fit.mse,
                rules: result.active.rules.len(),
                validation: v,
                pendulum: result.fit.pendulum_mse.zip(pendulum_validation),
                seconds: t0.elapsed().as_secs_f64(),
                file,
                front: result.fit.front.clone(),
            });
            if complete.is_none() {
                fes_predicted = problem
                    .predict(&result.active, result.activation.as_ref())
                    .map(|train_predicted| vec![train_predicted, fes_valid_predicted]);
                complete = Some((problem, result));
            }
        }
        // The complete model on the session the pipeline wrote: every trial read back from its
        // file, as `fit session` and a lab's own session would be.
        let scores = match active.is_empty() {
            true => Vec::new(),
            false => {
                let session = crate::formats::session::Session::load(&session_path)?;
                let model = crate::model::ModelFile::load(&out.join("model.json"))?;
                crate::identify::session::score(&model, &session, false, &subject, &leg)?
            }
        };
        let seconds = started.elapsed().as_secs_f64();
        let truth_body = truth.body();
        let mut markdown = report(
            &truth_body,
            &subject.body(),
            &fit,
            &candidate,
            &validation,
            stage1_seconds,
        );
        markdown.push_str(&active_report(&active));
        if !scores.is_empty() {
            markdown.push_str(&session_report(&scores));
        }
        let train_predicted =
            stage1::pendulum_leg(&candidate.body, &stage1_passive, candidate.release_deg)
                .and_then(|leg| problem.evaluator.predict(leg))
                .ok_or(PipelineError::DoesNotSimulate {
                    model: "fitted",
                    trial: "its training trial",
                })?;
        let figures = Figures {
            pendulum: [
                (&train, train_predicted.as_slice()),
                (&valid, valid_predicted.as_slice()),
            ],
            fes: fes_predicted.as_ref().map(|p| {
                [
                    (&fes_train, p[0].as_slice(), &programmes[0]),
                    (&fes_valid, p[1].as_slice(), &programmes[1]),
                ]
            }),
            stage1: &fit,
            passive: &candidate.passive,
            complete: complete.as_ref().map(|(_, r)| r),
            front: active
                .iter()
                .map(|r| r.front.as_slice())
                .find(|f| !f.is_empty()),
        };
        markdown.push_str(&figures.write(out)?);
        let report = out.join("report.md");
        std::fs::write(&report, &markdown).map_err(|source| PipelineError::Write {
            path: report,
            source,
        })?;
        #[cfg(feature = "record")]
        {
            record(
                out,
                &truth,
                (&fit, &problem.evaluator.trial, &train_predicted, &candidate),
                [
                    (&train_traj, &train, "pendulum-train"),
                    (&valid_traj, &valid, "pendulum-validation"),
                    (&fes_train_traj, &fes_train, "fes-train"),
                    (&fes_valid_traj, &fes_valid, "fes-validation"),
                ],
                complete.as_ref(),
            )?;
        }
        #[cfg(not(feature = "record"))]
        let _ = (
            &train_traj,
            &valid_traj,
            &fes_train_traj,
            &fes_valid_traj,
            &complete,
        );
        Ok(PipelineReport {
            truth: truth_body,
            fit,
            candidate,
            validation,
            active,
            seconds,
            markdown,
        })
    }
}

/// The pipeline's four trials as a session (`fesknee fit session out/session.toml` fits them
/// jointly): the trials minutes apart, in the order a lab would run them (the default subject's
/// muscle does not tire, so the times only order them).
fn session_file() -> crate::formats::session::SessionFile {
    use crate::formats::session::{Kind, Role, SessionFile, TrialEntry};
    let entry = |name: &str, kind, role, start_s| TrialEntry {
        name: Some(name.into()),
        kind,
        role,
        file: Some(format!("{name}.csv").into()),
        programme: (kind == Kind::Fes).then(|| format!("{name}-programme.csv").into()),
        programme_import: None,
        start_s: Some(start_s),
        start_clock: None,
        import: Default::default(),
    };
    SessionFile {
        subject: None,
        trial: vec![
            entry("pendulum-train", Kind::Pendulum, Role::Fit, 0.0),
            entry("pendulum-validation", Kind::Pendulum, Role::Validate, 60.0),
            entry("fes-train", Kind::Fes, Role::Fit, 300.0),
            entry("fes-validation", Kind::Fes, Role::Validate, 900.0),
        ],
    }
}

/// A short name of a stage-2 configuration, e.g. `dynamic, full625, lm`.
pub fn stage2_label(s: &Stage2Settings) -> String {
    let activation = match s.activation {
        ActivationMode::Dynamic => "dynamic",
        ActivationMode::Static => "static",
    };
    let optimizer = match s.optimizer {
        ActiveOptimizer::Lm => "lm",
        ActiveOptimizer::Moga => "moga",
        ActiveOptimizer::Ga => "ga",
    };
    let rules = match s.rule_base {
        crate::model::moments::fuzzy::RuleBase::Grid125 => "grid125",
        crate::model::moments::fuzzy::RuleBase::Full625 => "full625",
    };
    format!("{activation}, {rules}, {optimizer}")
}
