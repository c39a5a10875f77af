//! The main job on built-in defaults (the papers' method, end to end): generate the default
//! subject's pendulum trials (training 70°, validation 55°) and FES trials (training ×1.0,
//! validation ×1.1), fit stage 1 (inertia and fuzzy passive model) and stage 2 (fuzzy active
//! model, with the activation stage and, for comparison, the papers' static map), validate
//! both, and write trials, models, report and recordings to one folder.

use std::fmt::Write as _;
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
use crate::model::moments::passive::Passive;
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
        let stage1_passive = Passive::uncorrected(candidate.passive.clone());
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

/// The report's session section: `model.json` on each scored trial of `session.toml`.
fn session_report(scores: &[crate::identify::session::TrialScore]) -> String {
    let mut s = String::from(
        "\n## The session\n\n`model.json` on each trial of `session.toml`, read back from its file as `fesknee fit session` reads a lab's session, as `fit session --no-offsets` scores it (the sensor read as it is, as `model.json` was fitted; each FES trial from its own measured rest, the median of its samples before the first pulse, not the model's rest; the default subject's muscle does not tire). `fesknee fit session session.toml` fits them jointly, each trial weighted as its own MSE.\n\n| trial | role | sensor offset (°) | MSE (deg²) | max error (°) |\n|---|---|---|---|---|\n",
    );
    for t in scores {
        s.push_str(&format!(
            "| {} | {:?} | {} | {:.4} | {:.2} |\n",
            t.name,
            t.role,
            t.offset_deg.map_or("–".into(), |o| format!("{o:+.2}")),
            t.mse,
            t.max_error_deg
        ));
    }
    s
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

/// Stage 2's table: every fit's training and validation MSE, rules and time.
fn active_report(rows: &[ActiveReport]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\n# Stage 2: the active FES moment from a stimulated swinging-leg test\n"
    );
    let _ = writeln!(
        s,
        "Training: the default programme (SPEC §4.4, peaks 200/250/300/250 µs); validation: the same ×1.1. The leg starts at the model's own rest angle. The first row is the complete model (`model.json`).\n"
    );
    let _ = writeln!(
        s,
        "| fit | training MSE (deg²) | validation MSE (deg²) | max error (°) | pendulum training / validation MSE (deg²) | rules | time (s) | file |\n|---|---|---|---|---|---|---|---|"
    );
    for r in rows {
        let pendulum = r
            .pendulum
            .as_ref()
            .map_or("held (stage 1's)".to_string(), |(t, v)| {
                format!("{t:.4} / {:.4}", v.mse)
            });
        let _ = writeln!(
            s,
            "| {} | {:.4} | {:.4} | {:.2} | {pendulum} | {} | {:.0} | {} |",
            stage2_label(&r.settings),
            r.training_mse,
            r.validation.mse,
            r.validation.max_error_deg,
            r.rules,
            r.seconds,
            r.file
                .file_name()
                .map_or(String::new(), |f| f.to_string_lossy().into_owned())
        );
    }
    let _ = writeln!(
        s,
        "| papers: MOGA grid125 (000) | 1.88 | 3.25 | | | 125 → 55 | | |\n| papers: GA full625 (002) | 2.5 | | | | 625 | | |\n"
    );
    let _ = writeln!(
        s,
        "The papers' active model is static in the pulsewidth; the reference muscle answers through a 0.3 s activation and a 50 ms delay (SPEC §3.6, §4.2), which a static map can only partly absorb through its velocity input."
    );
    s
}

#[cfg(feature = "record")]
fn record(
    out: &std::path::Path,
    truth: &Subject,
    (fit, trial, predicted, c): (&Stage1Fit, &TrialSeries, &[f64], &Candidate),
    experiments: [(&crate::sim::Trajectory, &Trial, &str); 4],
    complete: Option<&(ActiveProblem, Stage2Result)>,
) -> Result<()> {
    use crate::apps::recordings;
    recordings::stage1_fit(
        &out.join("fit.rrd"),
        &fit.history,
        trial,
        predicted,
        &c.passive,
    )?;
    if let Some((problem, result)) = complete {
        recordings::stage2_fit(&out.join("fit-active.rrd"), problem, result)?;
    }
    let geometry = crate::dynamics::LegGeometry::of(truth);
    for (traj, trial, name) in experiments {
        let path = out.join(format!("{name}.rrd"));
        recordings::run(&path, &geometry, traj, 100.0, Some(trial))?;
    }
    Ok(())
}

/// What the report's figures show.
struct Figures<'a> {
    /// Training and validation pendulum trials with the stage-1 model's prediction.
    pendulum: [(&'a Trial, &'a [f64]); 2],
    /// Training and validation FES trials with the complete model's prediction.
    fes: Option<[(&'a Trial, &'a [f64], &'a PulseTrain); 2]>,
    stage1: &'a Stage1Fit,
    passive: &'a crate::model::moments::fuzzy::PassiveModel,
    complete: Option<&'a Stage2Result>,
    /// The first Pareto front of the stage-2 fits (MOGA).
    front: Option<&'a [[f64; 2]]>,
}

impl Figures<'_> {
    /// Writes the figures to `out/figures/` and returns the report's section embedding them.
    fn write(&self, out: &Path) -> Result<String> {
        use crate::apps::figures;
        let dir = out.join("figures");
        std::fs::create_dir_all(&dir).map_err(|source| PipelineError::CreateDir {
            path: dir.clone(),
            source,
        })?;
        let mut md = String::from("\n# Figures\n\n");
        let mut add = |file: &str, caption: &str| {
            let _ = writeln!(md, "![{caption}](figures/{file})\n\n*{caption}.*\n");
        };
        let pendulum = self
            .pendulum
            .iter()
            .zip(["pendulum-train", "pendulum-validation"])
            .map(|(&(trial, predicted), name)| (name, trial, predicted, None, "stage 1"));
        let fes = self
            .fes
            .iter()
            .flatten()
            .zip(["fes-train", "fes-validation"])
            .map(|(&(trial, predicted, programme), name)| {
                (name, trial, predicted, Some(programme), "complete model")
            });
        for (name, trial, predicted, programme, model) in pendulum.chain(fes) {
            let file = format!("{name}.svg");
            figures::prediction(
                &dir.join(&file),
                &format!("{name}: measured and simulated ({model})"),
                &TrialSeries::of(trial),
                predicted,
                programme,
            )?;
            let pw = if programme.is_some() {
                ", pulsewidth"
            } else {
                ""
            };
            add(
                &file,
                &format!("{name}: measured and simulated knee angle{pw}, residual"),
            );
        }
        let mut runs = vec![("stage 1", self.stage1.history.as_slice())];
        if let Some(r) = self.complete {
            runs.push(("stage 2", r.fit.history.as_slice()));
        }
        figures::convergence(&dir.join("convergence.svg"), &runs)?;
        add(
            "convergence.svg",
            "best MSE against evaluations, stage 1 and stage 2",
        );
        let fuzzy = self.passive.moment()?;
        figures::passive_slices(
            &dir.join("passive.svg"),
            &|a, v| fuzzy.eval_deg(a, v),
            "fuzzy passive moment",
        )?;
        add(
            "passive.svg",
            "the fuzzy passive moment stage 1 identified, as slices",
        );
        if let Some(table) = self
            .complete
            .and_then(|r| r.passive.as_ref()?.correction.as_ref())
        {
            figures::passive_slices(
                &dir.join("passive-correction.svg"),
                &|a, v| table.eval_deg(a, v),
                "passive correction",
            )?;
            add(
                "passive-correction.svg",
                "stage 2's correction of the passive moment, added to the fuzzy one in `model.json` (`passive_correction`), as slices",
            );
        }
        if let Some(r) = self.complete {
            figures::active_slices(
                &dir.join("active.svg"),
                &r.active.knee_moment(r.activation.as_ref())?,
            )?;
            add(
                "active.svg",
                "the identified fuzzy active moment at rest, as slices (002 Fig. 13–15)",
            );
        }
        if let Some(front) = self.front {
            let points: Vec<(f64, f64)> = front.iter().map(|p| (p[0], p[1])).collect();
            figures::front(
                &dir.join("pareto.svg"),
                "stage 2 Pareto front (MOGA)",
                ("MSE (deg²)", "Σ rule weights"),
                &points,
            )?;
            add("pareto.svg", "the MOGA's Pareto front");
        }
        Ok(md)
    }
}

/// The markdown report of stage 1: truth vs identified, the identifiable combinations, MSEs.
fn report(
    truth: &BodyParams,
    nominal: &BodyParams,
    fit: &Stage1Fit,
    c: &Candidate,
    v: &Validation,
    seconds: f64,
) -> String {
    let mut s = String::new();
    let b = &c.body;
    let _ = writeln!(
        s,
        "# Stage 1: inertia and fuzzy passive viscoelasticity from a pendulum test\n"
    );
    let st = &fit.settings;
    let _ = writeln!(
        s,
        "Optimiser {:?} (population/λ {}, {} generations, seed {}), {:?} dynamics at dt {} s with {} substep(s), {:?} membership functions; {} evaluations, {:.0} s wall time for the fit.\n",
        st.optimizer,
        st.population,
        st.generations,
        st.seed,
        st.dynamics,
        st.dt_s,
        st.substeps,
        st.shape,
        fit.evaluations,
        seconds
    );
    let _ = writeln!(s, "| | MSE (deg²) |\n|---|---|");
    let _ = writeln!(
        s,
        "| training (release {:.2}°) | {:.4} |",
        fit.release_deg, fit.mse
    );
    let _ = writeln!(
        s,
        "| validation (release {:.2}°) | {:.4} (max error {:.2}°) |",
        v.start_deg, v.mse, v.max_error_deg
    );
    let _ = writeln!(s, "| papers (000 §3.1) | 1.87 |\n");
    let _ = writeln!(
        s,
        "The goniometer noise (σ = 1°) puts the floor of the MSE at 1.0 deg².\n"
    );
    let _ = writeln!(
        s,
        "| parameter | truth | nominal (start) | identified | error |\n|---|---|---|---|---|"
    );
    type Column = (&'static str, fn(&BodyParams) -> f64);
    let rows: [Column; 7] = [
        ("shank mass m1 (kg)", |b| b.m1),
        ("foot mass m2 (kg)", |b| b.m2),
        ("shank inertia I1 (kg m²)", |b| b.i1),
        ("shank COM r1 (m)", |b| b.r1),
        ("foot COM r2 (m)", |b| b.r2),
        ("I_k = I1 + m1 r1² + m2 (q2² + r2²) (kg m²)", |b| {
            b.knee_inertia()
        }),
        ("m1 r1 + m2 q2 (kg m)", |b| b.shank_lever()),
    ];
    for (name, f) in rows {
        let (t, n, i) = (f(truth), f(nominal), f(b));
        let _ = writeln!(
            s,
            "| {name} | {t:.5} | {n:.5} | {i:.5} | {:+.1} % |",
            100.0 * (i - t) / t
        );
    }
    let _ = writeln!(
        s,
        "\nThe pendulum sees the segment parameters only through the equation of motion (SPEC §2.1): \
the knee inertia I_k, the gravity levers m1 r1 + m2 q2 (along the shank) and m2 r2 (along the foot). \
The five parameters are not separately identifiable from one swing: masses and COM positions trade \
against each other and against I1 along directions that leave these combinations (and so the swing) \
unchanged. Moreover the fuzzy passive moment can absorb part of the gravity moment, so even the \
combinations are determined only as well as the passive model is constrained by the data."
    );
    s
}
