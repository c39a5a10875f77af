//! `fesknee`: the command line. Parses, calls the library, prints.

/// mimalloc: rapier's multibody step allocates and frees its temporaries every step, where
/// glibc's allocator took a tenth of a fit's samples (README, "Build cost": a fit runs 5.8 %
/// fewer instructions and a leg stepped alone about 30 % faster, bit-identical).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

mod args;
mod control;
mod fis;
mod fit;
mod scene;
mod validate;

use args::*;
use control::cmd_control;
use fis::cmd_fis;
use fit::{cmd_fit_active, cmd_fit_passive};
use scene::{cmd_compare, cmd_simulate};
use std::path::Path;
use validate::{cmd_calibrate, cmd_validate, cmd_validate_session};

use anyhow::{Context, Result, bail};
use clap::Parser;

use fesknee::apps::experiment::{Fes, Goniometer, Pendulum};
use fesknee::engine::LegModel;
use fesknee::formats::stimulation::PulseTrain;
use fesknee::formats::trial::Trial;
use fesknee::model::ModelFile;
use fesknee::model::subject::Subject;
use fesknee::optim::Progress;
use fesknee::optim::checkpoint::CheckpointError;
use fesknee::sim::Trajectory;
use fesknee::sim::scene::Scene;

/// Runs the command; a failure prints one line, `error: ` and the reason with its context.
fn main() -> std::process::ExitCode {
    match run(Cli::parse().command) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // The context chain, without causes the messages already quote.
            let mut line = e.to_string();
            for cause in e.chain().skip(1).map(|c| c.to_string()) {
                if !line.contains(&cause) {
                    line = format!("{line}: {cause}");
                }
            }
            let line = args::in_cli_words(&e, line);
            eprintln!("error: {line}");
            let interrupted = e.chain().any(|c| {
                matches!(
                    c.downcast_ref::<CheckpointError>(),
                    Some(CheckpointError::Interrupted { .. })
                )
            });
            // 130: the shell's code for a run stopped by Ctrl-C.
            std::process::ExitCode::from(if interrupted { 130 } else { 1 })
        }
    }
}

/// A flag that Ctrl-C (SIGINT) or SIGTERM sets, so that a fit stops after the generation in
/// progress and saves its checkpoint; a second Ctrl-C exits at once.
fn on_ctrl_c() -> Result<std::sync::Arc<std::sync::atomic::AtomicBool>> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for signal in [SIGINT, SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(signal, 130, flag.clone())
            .and_then(|_| signal_hook::flag::register(signal, flag.clone()))
            .context("cannot install the Ctrl-C handler")?;
    }
    Ok(flag)
}

fn run(command: Command) -> Result<()> {
    match command {
        Command::Pipeline(args) => cmd_pipeline(args),
        Command::Simulate {
            scene,
            dynamics,
            rate,
            out,
            record,
            stimulation,
        } => cmd_simulate(
            &scene,
            dynamics,
            rate,
            (out.as_deref(), record.as_deref()),
            stimulation.as_deref(),
        ),
        Command::Compare { scene, json } => cmd_compare(&scene, json),
        Command::Experiment { command } => cmd_experiment(command),
        Command::Fis { command } => cmd_fis(command),
        Command::Fit {
            command: FitCommand::Passive(args),
        } => cmd_fit_passive(&args),
        Command::Fit {
            command: FitCommand::Active(args),
        } => cmd_fit_active(&args),
        Command::Fit {
            command: FitCommand::Session(args),
        } => fit::cmd_fit_session(&args),
        Command::Validate {
            model,
            session: Some(session),
            no_offsets,
            calibrate,
            leg,
            json,
            ..
        } => cmd_validate_session(&model, &session, (!no_offsets, calibrate), &leg, json),
        Command::Validate {
            model,
            data: Some(data),
            import,
            stimulation,
            calibrate: Some(probe_s),
            leg,
            json,
            ..
        } => cmd_calibrate(
            &model,
            (&data, &import.options()),
            stimulation.as_deref(),
            probe_s,
            &leg,
            json,
        ),
        Command::Validate {
            model,
            data,
            import,
            stimulation,
            leg,
            json,
            ..
        } => cmd_validate(
            &model,
            (
                &data.context("validate needs --data or --session")?,
                &import.options(),
            ),
            stimulation.as_deref(),
            &leg,
            json,
        ),
        Command::Export {
            model,
            format: ExportFormat::Mot,
            stimulation,
            release_deg,
            duration,
            rate,
            urdf,
            out,
        } => cmd_export(
            &model,
            (stimulation.as_deref(), release_deg, duration),
            rate,
            &urdf,
            &out,
        ),
        Command::Plot {
            model,
            data,
            import,
            stimulation,
            leg,
            out,
        } => cmd_plot(
            &model,
            (&data, &import.options()),
            stimulation.as_deref(),
            &leg,
            &out,
        ),
        Command::Control(args) => cmd_control(&args),
        Command::Import {
            file,
            import,
            programme,
            out,
        } => match programme.columns() {
            Some(columns) => cmd_import_log(&file, &columns, &out),
            None => cmd_import(&file, &import.options(), &out),
        },
        Command::Bench {
            scene,
            truth,
            leg,
            no_fit,
            sessions,
            json,
        } => cmd_bench(&scene, &truth, &leg, (no_fit, sessions.as_deref()), json),
    }
}

fn cmd_pipeline(a: PipelineArgs) -> Result<()> {
    use fesknee::apps::pipeline::{Pipeline, Plan};
    let plan = Plan {
        generations: a.generations,
        seed: a.seed,
        quick: a.quick,
        papers: a.papers,
    };
    let pipeline = Pipeline::planned(a.out.clone(), (a.truth, a.subject, a.urdf), plan);
    let report = pipeline.run(&mut |label, length| {
        Box::new(Progress::new(length, label)) as Box<dyn fesknee::optim::Observer>
    })?;
    print!("{}", report.markdown);
    eprintln!(
        "wrote trials, passive.json, model.json, report.md and recordings to {} in {:.0} s",
        a.out.display(),
        report.seconds
    );
    Ok(())
}

fn cmd_import(
    file: &Path,
    options: &fesknee::formats::import::ImportOptions,
    out: &Path,
) -> Result<()> {
    if fesknee::formats::import::FileKind::of(file) == fesknee::formats::import::FileKind::TrialCsv
    {
        bail!(
            "{}: cannot import this file type (supported: OpenSim .mot and .sto, MATLAB .mat, \
             C3D .c3d)",
            file.display()
        );
    }
    let trial = fesknee::formats::import::load_trial(file, options)?;
    trial.save(out)?;
    eprintln!("wrote {} samples to {}", trial.len(), out.display());
    Ok(())
}

/// A stimulator's log in a lab file as a programme CSV on the log's clock.
fn cmd_import_log(
    file: &Path,
    columns: &fesknee::formats::import::LogColumns,
    out: &Path,
) -> Result<()> {
    let options = [
        "--programme-time",
        "--programme-pulsewidth",
        "--programme-current",
    ];
    let csv = fesknee::formats::import::load_log(file, columns, options)?.programme_csv()?;
    std::fs::write(out, &csv).with_context(|| format!("cannot write {}", out.display()))?;
    eprintln!("wrote the programme to {}", out.display());
    Ok(())
}

fn cmd_experiment(command: ExperimentCommand) -> Result<()> {
    let (common, test) = match command {
        ExperimentCommand::Pendulum {
            common,
            release_deg,
            duration,
        } => (
            common,
            Test::Pendulum(Pendulum {
                release_deg,
                duration_s: duration,
            }),
        ),
        ExperimentCommand::Fes {
            common,
            scale,
            pulsewidth,
        } => (common, Test::Fes { scale, pulsewidth }),
        ExperimentCommand::Session {
            subject,
            urdf,
            noise_deg,
            rate,
            seed,
            out,
        } => {
            let truth = Subject::load(&subject)?;
            let goniometer = Goniometer {
                rate_hz: rate,
                noise_deg,
                seed,
            };
            let plan = fesknee::apps::experiment::SessionPlan::default_session();
            let (path, fitness) = plan.write(&truth, &LegModel::load(&urdf)?, &goniometer, &out)?;
            for (t, f) in plan.trials.iter().zip(fitness) {
                eprintln!(
                    "{:>18} at {:>6.0} s ({:?}): truth fitness {f:.3} at its start",
                    t.name, t.start_s, t.role
                );
            }
            eprintln!("wrote {}", path.display());
            return Ok(());
        }
    };
    let subject = Subject::load(&common.subject)?;
    let leg = LegModel::load(&common.urdf)?;
    let goniometer = Goniometer {
        rate_hz: common.rate,
        noise_deg: common.noise_deg,
        seed: common.seed,
    };
    let (traj, trial) = match test {
        Test::Pendulum(p) => p.trial(&subject, &leg, &goniometer)?,
        Test::Fes { scale, pulsewidth } => {
            let programme = match &pulsewidth {
                Some(p) => PulseTrain::load_csv(p)?,
                None => Fes::default_training(scale)?.programme,
            };
            let delivered = fesknee::apps::experiment::programme_path(&common.out);
            programme.save(&delivered)?;
            eprintln!("wrote the delivered programme to {}", delivered.display());
            let (traj, mut trial) = Fes { programme }.trial(&subject, &leg, &goniometer)?;
            trial.set_meta("programme", delivered.display());
            match pulsewidth {
                Some(p) => trial.set_meta("pulsewidth_programme", p.display()),
                None => trial.set_meta("scale", scale),
            }
            (traj, trial)
        }
    };
    trial.save(&common.out)?;
    eprintln!("wrote {} samples to {}", trial.len(), common.out.display());
    if let Some(p) = &common.record {
        record_experiment(p, &subject, &traj, &trial)?;
        eprintln!("recorded {}", p.display());
    }
    Ok(())
}

/// One test of `fesknee experiment`.
enum Test {
    Pendulum(Pendulum),
    Fes {
        scale: f64,
        pulsewidth: Option<std::path::PathBuf>,
    },
}

#[cfg(feature = "record")]
fn record_experiment(
    path: &Path,
    subject: &Subject,
    traj: &Trajectory,
    trial: &Trial,
) -> Result<()> {
    let geometry = fesknee::dynamics::LegGeometry::of(subject);
    Ok(fesknee::apps::recordings::run(
        path,
        &geometry,
        traj,
        100.0,
        Some(trial),
    )?)
}

#[cfg(not(feature = "record"))]
fn record_experiment(_: &Path, _: &Subject, _: &Trajectory, _: &Trial) -> Result<()> {
    bail!("this build has no recordings: rebuild with the `record` feature (on by default)")
}

/// An output sample rate: (0, 10 kHz], as `export` takes it.
fn check_rate(rate: f64) -> Result<()> {
    let max = fesknee::apps::export::MAX_RATE_HZ;
    if !(rate > 0.0 && rate <= max) {
        bail!("--rate must be in (0, {max}] Hz, got {rate}");
    }
    Ok(())
}

fn cmd_export(
    model: &Path,
    (stimulation, release_deg, duration): (Option<&Path>, Option<f64>, Option<f64>),
    rate: f64,
    urdf: &Path,
    out: &Path,
) -> Result<()> {
    use fesknee::apps::export::{Motion, simulate_model};
    let file = ModelFile::load(model)?;
    let leg = LegModel::load(urdf)?;
    let motion = match (release_deg, stimulation) {
        (Some(release_deg), _) => Motion::Release { release_deg },
        (None, Some(p)) => Motion::Programme(PulseTrain::load_csv(p)?),
        (None, None) => Motion::Programme(PulseTrain::default_training(1.0)),
    };
    let mut trial = simulate_model(&file, &leg, &motion, duration, rate)
        .with_context(|| format!("fesknee export {}", model.display()))?;
    trial.pulsewidth_us = None;
    let name = format!("fesknee export {}", model.display());
    std::fs::write(out, fesknee::formats::import::to_mot(&trial, &name))
        .with_context(|| format!("cannot write {}", out.display()))?;
    eprintln!(
        "wrote {} samples to {} (OpenSim)",
        trial.len(),
        out.display()
    );
    Ok(())
}

fn cmd_plot(
    model: &Path,
    (data, options): (&Path, &fesknee::formats::import::ImportOptions),
    stimulation: Option<&Path>,
    files: &LegFiles,
    out: &Path,
) -> Result<()> {
    use fesknee::identify::{TrialSeries, validate::predict_model};
    let file = ModelFile::load(model)?;
    let trial = fesknee::formats::import::load_trial(data, options)?;
    let programme = PulseTrain::load_for(stimulation, &trial)?;
    let (v, predicted) = predict_model(
        &file,
        &trial,
        programme.clone(),
        &Subject::load(&files.subject)?,
        LegModel::load(&files.urdf)?,
    )
    .with_context(|| format!("simulating {} on {}", model.display(), data.display()))?;
    let programme = programme.or_else(|| fesknee::identify::stage2::programme_of(&trial));
    // Files by their names, as a figure in a paper names them (not /home/…/trial.csv).
    let name = |p: &Path| {
        p.file_name()
            .map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into())
    };
    let title = format!("{} on {}: MSE {:.3} deg²", name(model), name(data), v.mse);
    fesknee::apps::figures::prediction(
        out,
        &title,
        &TrialSeries::of(&trial),
        &predicted,
        programme.as_ref(),
    )?;
    eprintln!("wrote {}", out.display());
    Ok(())
}

fn cmd_bench(
    scene: &Path,
    truth: &Path,
    files: &LegFiles,
    (no_fit, sessions): (bool, Option<&Path>),
    json: bool,
) -> Result<()> {
    if cfg!(debug_assertions) {
        eprintln!("note: debug build; use `cargo run --release -- bench` for real figures");
    }
    let scene = Scene::load(scene)?;
    let subject = Subject::load(&files.subject)?;
    let leg = LegModel::load(&files.urdf)?;
    let trial = fesknee::apps::bench::default_trial(&Subject::load(truth)?, &leg)?;
    let mut timings = fesknee::apps::bench::dynamics(&scene)?;
    timings.extend(fesknee::apps::bench::leg_steps(&leg, &subject.body()));
    timings.push(fesknee::apps::bench::evaluations_per_second(
        &trial, &subject, &leg,
    )?);
    timings.extend(fesknee::apps::bench::fuzzy());
    timings.push(fesknee::apps::bench::ga_overhead());
    timings.push(fesknee::apps::bench::trial_read());
    if !no_fit {
        timings.extend(fesknee::apps::bench::default_fit(&trial, &subject, &leg)?);
    }
    if let Some(truth) = sessions {
        let dir =
            std::env::temp_dir().join(format!("fesknee-bench-session-{}", std::process::id()));
        eprintln!("session figures: writing the session to {}", dir.display());
        let truth = Subject::load(truth)?;
        timings.extend(fesknee::apps::bench::sessions(
            &truth, &subject, &leg, &dir,
        )?);
        std::fs::remove_dir_all(&dir).ok();
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&timings)?);
    } else {
        for t in &timings {
            println!("{:<78} {:>10.3} {}", t.what, t.value, t.unit);
        }
    }
    Ok(())
}
