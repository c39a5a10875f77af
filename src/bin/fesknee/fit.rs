//! `fesknee fit passive|active`: run a stage of the identification, print and record it.

use crate::args::*;
use crate::on_ctrl_c;
use anyhow::{Context, Result, bail};
use fesknee::engine::LegModel;
use fesknee::formats::stimulation::PulseTrain;
use fesknee::identify::TrialSeries;
use fesknee::identify::stage1::{self, PassiveProblem, Stage1Settings};
use fesknee::model::ModelFile;
use fesknee::model::subject::Subject;
use fesknee::model::{PassiveFit, Stage2Settings};
use fesknee::optim::Progress;
use std::path::{Path, PathBuf};

/// The last component of `path`, for files named after it.
fn file_name(path: &Path) -> String {
    path.file_name()
        .map_or("fit".into(), |n| n.to_string_lossy().into_owned())
}

/// A fit's `--out` can be written at the end (and its checkpoint beside it as it goes): its
/// folder exists. Checked before the fit, not after minutes of it.
fn check_out(out: &Path) -> Result<()> {
    match out.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(dir) if !dir.is_dir() => bail!(
            "--out {}: the folder {} does not exist",
            out.display(),
            dir.display()
        ),
        _ => Ok(()),
    }
}

pub fn cmd_fit_passive(a: &FitPassiveArgs) -> Result<()> {
    check_out(&a.out)?;
    let subject = Subject::load(&a.leg.subject)?;
    let leg = LegModel::load(&a.leg.urdf)?;
    let trial = fesknee::formats::import::load_trial(&a.data, &a.import.options())?;
    let optimizer = a.optimizer;
    if !(1..=100).contains(&a.runs) {
        bail!("--runs must be 1 to 100, got {}", a.runs);
    }
    let asked = fesknee::model::Stage1Overrides {
        shape: Some(a.mf),
        dynamics: Some(a.dynamics),
        dt_s: Some(a.dt),
        substeps: Some(a.substeps),
        population: a.population,
        generations: a.generations,
        search_dt_s: a.search_dt,
        lm_iterations: a.lm_iterations,
        ridge: a.ridge,
        friction: a.friction,
    };
    let settings = Stage1Settings::asked(optimizer, a.seed, &asked)?;
    let problem = PassiveProblem::for_settings(TrialSeries::of(&trial), &subject, leg, &settings)?;
    // Every run is resumable: by default their checkpoints sit beside the model file.
    let checkpoint = Resumable::of(a.checkpoint.as_deref(), &a.out, |p| {
        stage1::run_checkpoint_files(p, a.runs, a.seed)
    });
    let mut progress =
        Progress::new(settings.progress_length(), "stage 1 fit").interruptible(on_ctrl_c()?);
    let result = stage1::fit_runs(
        &problem,
        &subject,
        &settings,
        a.runs,
        &a.data.display().to_string(),
        Some(&checkpoint.path),
        &mut progress,
    )?;
    progress.finish();
    for r in &result.runs {
        eprintln!(
            "seed {}: MSE {:.4} deg² after {} evaluations ({} simulated, {} failed to simulate) in {:.1} s ({:.1} simulations/s)",
            r.seed,
            r.mse,
            r.evaluations,
            r.simulated,
            r.failed,
            r.seconds,
            r.simulated as f64 / r.seconds
        );
    }
    let c = &result.candidate;
    if let Some(p) = &a.record {
        let predicted = problem
            .evaluator
            .predict(
                stage1::pendulum_leg(&c.body, &c.passive_model(), c.release_deg)
                    .context("the best model is invalid")?,
            )
            .context("the best model no longer simulates")?;
        record_fit(
            p,
            &result.fit.history,
            &problem.evaluator.trial,
            &predicted,
            &c.passive,
        )?;
    }
    let model = result.model(&subject);
    model.save(&a.out)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&result.runs)?);
    } else {
        if a.runs > 1 {
            print!("{}", stage1::table5(&result.runs));
        }
        let b = &c.body;
        println!(
            "MSE {:.4} deg²; m1 {:.4} kg, m2 {:.4} kg, I1 {:.5} kg m², r1 {:.5} m, r2 {:.5} m; I_k {:.5} kg m², m1 r1 + m2 q2 {:.5} kg m",
            result.fit.mse,
            b.m1,
            b.m2,
            b.i1,
            b.r1,
            b.r2,
            b.knee_inertia(),
            b.shank_lever()
        );
    }
    checkpoint.finish()?;
    eprintln!("wrote {}", a.out.display());
    Ok(())
}

/// A fit's checkpoint by default: `<out>.checkpoint.json` beside the model file.
fn default_checkpoint(out: &Path) -> PathBuf {
    out.with_file_name(format!("{}.checkpoint.json", file_name(out)))
}

/// A fit's checkpoint: the file it is given (`path`), every file it may save there (`files`,
/// the latest part's first), and whether it is the default one.
struct Resumable {
    path: PathBuf,
    files: Vec<PathBuf>,
    default: bool,
}

impl Resumable {
    /// `asked`, else [`default_checkpoint`] beside `out`; says so when one of its `files`
    /// exists, which the fit then resumes from.
    fn of(asked: Option<&Path>, out: &Path, files: impl Fn(&Path) -> Vec<PathBuf>) -> Self {
        let path = asked.map_or_else(|| default_checkpoint(out), Path::to_path_buf);
        let files = files(&path);
        if let Some(p) = files.iter().find(|p| p.exists()) {
            eprintln!("resuming the fit saved in {}", p.display());
        }
        Self {
            path,
            files,
            default: asked.is_none(),
        }
    }

    /// After the model is written: removes the default checkpoint's files (a checkpoint given
    /// with `--checkpoint` is kept).
    fn finish(&self) -> Result<()> {
        for done in self.files.iter().filter(|f| self.default && f.exists()) {
            std::fs::remove_file(done)
                .with_context(|| format!("removing the finished checkpoint {}", done.display()))?;
        }
        Ok(())
    }
}

pub fn cmd_fit_active(a: &FitActiveArgs) -> Result<()> {
    use fesknee::identify::stage2::{self, ActiveProblem};
    check_out(&a.out)?;
    let subject = Subject::load(&a.leg.subject)?;
    let leg = LegModel::load(&a.leg.urdf)?;
    let stage1 = ModelFile::load(&a.model)?;
    let trial = fesknee::formats::import::load_trial(&a.data, &a.import.options())?;
    let (programme, source) = match &a.stimulation {
        Some(p) => (
            PulseTrain::load_csv_from(p, trial.start_s())?,
            p.display().to_string(),
        ),
        None => (
            stage2::programme_of(&trial).with_context(|| {
                format!(
                    "{} has no pulsewidth_us column: give the programme with --stimulation",
                    a.data.display()
                )
            })?,
            format!("{} (pulsewidth_us column, held)", a.data.display()),
        ),
    };
    let (optimizer, activation) = (a.optimizer, a.activation);
    let asked = fesknee::model::Stage2Overrides {
        rule_base: a.rules,
        population: a.population,
        generations: a.generations,
        render_iterations: a.render_iterations,
        ridge: a.ridge,
        passive: a.passive,
    };
    let settings = Stage2Settings::asked((optimizer, activation), a.seed, &asked)?;
    if a.pendulum.is_some() && settings.passive == PassiveFit::Held {
        bail!("--pendulum: only with --passive refined (a held passive model fits no pendulum)");
    }
    let pendulum = match settings.passive {
        PassiveFit::Held => None,
        PassiveFit::Refined => Some(pendulum_trial(a, &stage1, &subject, &leg, &settings)?),
    };
    let problem = ActiveProblem::new(
        TrialSeries::of(&trial),
        programme,
        &subject,
        leg,
        &stage1,
        &settings,
    )?;
    let started = std::time::Instant::now();
    let checkpoint = Resumable::of(a.checkpoint.as_deref(), &a.out, |p| {
        stage2::checkpoint_files(p).to_vec()
    });
    let mut progress =
        Progress::new(settings.progress_length(), "stage 2 fit").interruptible(on_ctrl_c()?);
    let result = stage2::fit(
        &problem,
        pendulum.as_ref().map(|(p, name)| (p, name.as_str())),
        &subject,
        &settings,
        (&a.data.display().to_string(), &source),
        Some(&checkpoint.path),
        &mut progress,
    )?;
    progress.finish();
    let seconds = started.elapsed().as_secs_f64();
    let model = result.model(&stage1);
    model.save(&a.out)?;
    checkpoint.finish()?;
    if let Some(p) = &a.record {
        let passive = model
            .passive_model()
            .context("the model has no passive part")?;
        record_active_fit(p, &problem.refined(&passive)?, &result)?;
    }
    let fit = &result.fit;
    if a.json {
        println!("{}", serde_json::to_string_pretty(fit)?);
    } else {
        let rules = result.active.rules.len();
        print!(
            "MSE {:.4} deg² ({} rules, {:?} activation",
            fit.mse, rules, settings.activation
        );
        if let Some(act) = &result.activation {
            print!(
                ": τ {:.3} s, τ_d {:.3} s, δ {:.3} s",
                act.time_constant_s,
                act.deactivation(),
                act.delay_s
            );
        }
        println!(
            "); rest {:.2}°; {} evaluations ({} failed to simulate) in {seconds:.0} s",
            fit.rest_deg,
            fit.evaluations,
            problem.evaluator.failures()
        );
        if let (Some(name), Some(mse)) = (&fit.pendulum, fit.pendulum_mse) {
            println!("passive model refined: pendulum {name} MSE {mse:.4} deg²");
        }
        if let Some(p) = &fit.pruning {
            println!(
                "pruned below the mean weight {:.3}: {} → {} rules, MSE {:.4} → {:.4} deg²",
                p.mean_weight, p.rules_before, p.rules_after, p.mse_before, p.mse_after
            );
        }
    }
    if let Some(w) = fesknee::identify::muscle::refinement_warning(&model) {
        eprintln!("warning: {w}");
    }
    eprintln!("wrote {}", a.out.display());
    Ok(())
}

pub fn cmd_fit_session(a: &FitSessionArgs) -> Result<()> {
    use fesknee::identify::session::{self, SessionSettings};
    check_out(&a.out)?;
    let subject = Subject::load(&a.leg.subject)?;
    let leg = LegModel::load(&a.leg.urdf)?;
    let session = fesknee::formats::session::Session::load(&a.session)?;
    let mut settings = SessionSettings {
        fatigue: !a.no_fatigue,
        offsets: !a.no_offsets,
        restarts: a.restarts,
        ..SessionSettings::defaults(a.seed)
    };
    settings.stage1.friction = a.friction;
    settings.stage2.passive = a.passive;
    let started = std::time::Instant::now();
    let checkpoint = Resumable::of(a.checkpoint.as_deref(), &a.out, |p| {
        session::restart_checkpoint_files(p, &settings)
    });
    let flag = on_ctrl_c()?;
    let model = session::fit(
        &session,
        &subject,
        &leg,
        &settings,
        Some(&checkpoint.path),
        &mut |label, length| {
            Box::new(Progress::new(length, label).interruptible(flag.clone()))
                as Box<dyn fesknee::optim::Observer>
        },
    )?;
    model.save(&a.out)?;
    checkpoint.finish()?;
    if let Some(path) = &a.record {
        record_session_fit(path, &model, &session, (&settings, &subject, &leg))?;
        eprintln!("wrote {}", path.display());
    }
    let record = model
        .session
        .as_ref()
        .context("a session fit records its scores")?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(record)?);
    } else {
        crate::validate::print_scores(&record.trials);
        if let Some(f) = &model.fatigue {
            println!(
                "fatigue: f_min {:.3}, T_fat {:.1} s, T_rec {:.1} s",
                f.min_fitness, f.fatigue_time_s, f.recovery_time_s
            );
        }
        println!(
            "\nwhat the session pins down (value ± standard error, robust to errors correlated \
             from sample to sample; in brackets: taking them as independent):"
        );
        for e in &record.estimates {
            if e.at_bound {
                println!(
                    "  {}: {:.5} at a bound of its range: the session does not pin it",
                    e.name, e.value
                );
            } else {
                let unpinned = if !e.pinned() {
                    ": not pinned, the session cannot tell it"
                } else {
                    ""
                };
                println!(
                    "  {}: {:.5} ± {:.5} (± {:.5}){unpinned}",
                    e.name, e.value, e.std_error, e.white_std_error
                );
            }
        }
        for c in &record.correlated {
            println!(
                "  the session cannot separate {} and {} (correlation {:+.3})",
                c.a, c.b, c.correlation
            );
        }
        print_fatigue_correlations(record);
        print_restarts(record);
    }
    let has_pendulum = session
        .with_role(fesknee::formats::session::Role::Fit)
        .any(|(_, t)| t.kind == fesknee::formats::session::Kind::Pendulum);
    if let Some(fit) = model.stage1.as_ref().filter(|_| !has_pendulum) {
        eprintln!(
            "the session has no fitting pendulum test: stage 1 ran on {} (MSE {:.4} deg²)",
            fit.data, fit.mse
        );
    }
    for w in session::warnings(&model) {
        eprintln!("warning: {w}");
    }
    eprintln!(
        "wrote {} in {:.0} s",
        a.out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Each restart's score, the kept one (the lowest) marked.
fn print_restarts(record: &fesknee::model::SessionRecord) {
    let kept = record.fitting_mse();
    if !record.restarts.is_empty() {
        println!("\nrestarts (the mean of the fitting trials' MSEs):");
    }
    for r in &record.restarts {
        let mark = if r.fitting_mse == kept { ": kept" } else { "" };
        println!("  seed {}: {:.4} deg²{mark}", r.seed, r.fitting_mse);
    }
}

/// The correlations of the fatigue parameters among themselves (how they trade).
fn print_fatigue_correlations(record: &fesknee::model::SessionRecord) {
    let names = fesknee::model::FATIGUE_ESTIMATES;
    let pairs: Vec<String> = [(0, 1), (0, 2), (1, 2)]
        .into_iter()
        .filter_map(|(a, b)| {
            let r = record.correlation(names[a], names[b])?;
            Some(format!("{} and {} {r:+.3}", names[a], names[b]))
        })
        .collect();
    if !pairs.is_empty() {
        println!("  the fatigue's correlations: {}", pairs.join(", "));
    }
}

/// The pendulum trial a refined passive model keeps fitting: `--pendulum`, else the stage-1
/// model's training trial; its release starts at stage 1's when it is that trial.
fn pendulum_trial(
    a: &FitActiveArgs,
    stage1: &ModelFile,
    subject: &Subject,
    leg: &LegModel,
    settings: &Stage2Settings,
) -> Result<(fesknee::identify::stage2::PendulumTrial, String)> {
    use fesknee::identify::stage2::PendulumTrial;
    let (trial, path) = match &a.pendulum {
        Some(p) => (
            fesknee::formats::import::load_trial(p, &a.import.options())?,
            p.clone(),
        ),
        None => PendulumTrial::stage1_trial(stage1, &a.import.options()).with_context(|| {
            format!(
                "{}: give the pendulum trial with --pendulum, or use --passive held",
                a.model.display()
            )
        })?,
    };
    let pendulum = PendulumTrial::for_model(
        TrialSeries::of(&trial),
        Some(&path),
        stage1,
        subject,
        leg,
        settings,
    )?;
    Ok((pendulum, path.display().to_string()))
}

/// The recording of a session fit: every scored trial predicted again under `model`.
#[cfg(feature = "record")]
fn record_session_fit(
    path: &Path,
    model: &ModelFile,
    session: &fesknee::formats::session::Session,
    context: (
        &fesknee::identify::session::SessionSettings,
        &Subject,
        &LegModel,
    ),
) -> Result<()> {
    Ok(fesknee::apps::recordings::session_fit(
        path, model, session, context,
    )?)
}

#[cfg(not(feature = "record"))]
fn record_session_fit(
    _: &Path,
    _: &ModelFile,
    _: &fesknee::formats::session::Session,
    _: (
        &fesknee::identify::session::SessionSettings,
        &Subject,
        &LegModel,
    ),
) -> Result<()> {
    bail!("this build has no recordings: rebuild with the `record` feature (on by default)")
}

#[cfg(feature = "record")]
pub fn record_active_fit(
    path: &Path,
    problem: &fesknee::identify::stage2::ActiveProblem,
    result: &fesknee::identify::stage2::Stage2Result,
) -> Result<()> {
    Ok(fesknee::apps::recordings::stage2_fit(
        path, problem, result,
    )?)
}

#[cfg(not(feature = "record"))]
pub fn record_active_fit(
    _: &Path,
    _: &fesknee::identify::stage2::ActiveProblem,
    _: &fesknee::identify::stage2::Stage2Result,
) -> Result<()> {
    bail!("this build has no recordings: rebuild with the `record` feature (on by default)")
}

#[cfg(feature = "record")]
pub fn record_fit(
    path: &Path,
    history: &[fesknee::model::Generation],
    trial: &TrialSeries,
    predicted: &[f64],
    passive: &fesknee::model::moments::fuzzy::PassiveModel,
) -> Result<()> {
    Ok(fesknee::apps::recordings::stage1_fit(
        path, history, trial, predicted, passive,
    )?)
}

#[cfg(not(feature = "record"))]
pub fn record_fit(
    _: &Path,
    _: &[fesknee::model::Generation],
    _: &TrialSeries,
    _: &[f64],
    _: &fesknee::model::moments::fuzzy::PassiveModel,
) -> Result<()> {
    bail!("this build has no recordings: rebuild with the `record` feature (on by default)")
}
