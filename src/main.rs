//! `fesknee`: the command line. Parses, calls the library, prints.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};

use fesknee::engine::LegModel;
use fesknee::experiment::{Fes, Goniometer, Pendulum};
use fesknee::fuzzy::cases::parse_cases;
use fesknee::fuzzy::table::describe;
use fesknee::fuzzy::{Defuzz, Fis, fis_file};
use fesknee::identify::stage1::{self, Optimizer, PassiveProblem, Stage1Fit, Stage1Settings};
use fesknee::identify::validate::validate_passive;
use fesknee::identify::{PassiveEvaluator, TrialSeries};
use fesknee::model::ModelFile;
use fesknee::moments::fuzzy::MfShape;
use fesknee::optim::Progress;
use fesknee::scene::Scene;
use fesknee::sim::{Backend, Trajectory, simulate};
use fesknee::stimulation::PulseTrain;
use fesknee::subject::Subject;
use fesknee::trial::Trial;

#[derive(Parser)]
#[command(
    name = "fesknee",
    version,
    about = "Knee-joint model of people with spinal cord injury under FES",
    long_about = "Knee-joint model of people with spinal cord injury under functional electrical \
stimulation: a URDF leg in a rapier multibody with a knee joint-torque plugin, the papers' Kane \
equation beside the exact rigid body, fuzzy knee moments and their genetic identification.\n\n\
Conventions: knee angle from the hanging vertical, extension positive (deg in files); \
moments positive when they extend the knee (Nm)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The main job on built-in defaults: generate the default subject's pendulum trials
    /// (70° training, 55° validation), fit inertia and fuzzy passive model, validate, and write
    /// trials, model, report.md and recordings to one folder.
    Pipeline {
        /// Output folder.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Truth subject the trials are generated from.
        #[arg(long, default_value = "scenes/subjects/s1-truth.toml")]
        truth: PathBuf,
        /// Subject the fit reads (nominal values, ranges).
        #[arg(long, default_value = "scenes/subjects/s1.toml")]
        subject: PathBuf,
        #[arg(long, default_value = "urdf/leg.urdf")]
        urdf: PathBuf,
        /// CMA-ES generations (λ = 20 each).
        #[arg(long, default_value_t = 1100)]
        generations: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Simulate a scene and write its knee-angle trajectory as a trial CSV.
    Simulate {
        /// Scene file (TOML), e.g. scenes/pendulum.toml.
        scene: PathBuf,
        /// Dynamics: rapier (URDF multibody), rigid (exact, RK4) or kane (paper, RK4).
        #[arg(long, default_value = "rapier")]
        dynamics: Backend,
        /// Output sample rate (Hz).
        #[arg(long, default_value_t = 100.0)]
        rate: f64,
        /// Trial CSV to write (time_s,knee_angle_deg); standard output if absent.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Rerun recording (.rrd) of the leg in 3D, angle, velocity and moments.
        #[arg(long)]
        record: Option<PathBuf>,
    },
    /// Run rapier, rigid and Kane on a scene and print max and RMS |Δθ| against rigid.
    Compare {
        scene: PathBuf,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Run a synthetic experiment on the reference plant (SPEC §4) and write the measured trial.
    Experiment {
        #[command(subcommand)]
        command: ExperimentCommand,
    },
    /// Fuzzy models: export to MATLAB .fis, evaluate, show the rule table.
    Fis {
        #[command(subcommand)]
        command: FisCommand,
    },
    /// Identify a model from a trial (stage 1: inertia + fuzzy passive from a pendulum test).
    Fit {
        #[command(subcommand)]
        command: FitCommand,
    },
    /// A model's MSE and largest error on a pendulum trial it was not fitted on.
    Validate {
        /// Model file from `fesknee fit passive`.
        #[arg(long)]
        model: PathBuf,
        /// Pendulum trial CSV.
        #[arg(long)]
        data: PathBuf,
        #[command(flatten)]
        leg: LegFiles,
        #[arg(long)]
        json: bool,
    },
    /// Time the inner loops (build with --release for meaningful numbers).
    Bench {
        /// Scene to time the dynamics on.
        #[arg(long, default_value = "scenes/pendulum.toml")]
        scene: PathBuf,
    },
}

/// Options every experiment shares.
#[derive(clap::Args)]
struct ExperimentArgs {
    /// Truth subject with the reference plant tables (SPEC §4).
    #[arg(long, default_value = "scenes/subjects/s1-truth.toml")]
    subject: PathBuf,
    /// Leg URDF.
    #[arg(long, default_value = "urdf/leg.urdf")]
    urdf: PathBuf,
    /// Goniometer noise σ (deg).
    #[arg(long, default_value_t = 1.0)]
    noise_deg: f64,
    /// Goniometer sampling rate (Hz).
    #[arg(long, default_value_t = 20.0)]
    rate: f64,
    /// Seed of the goniometer noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Trial CSV to write.
    #[arg(long)]
    out: PathBuf,
    /// Rerun recording of the experiment: 3D leg, true and measured angle, moments, activation.
    #[arg(long)]
    record: Option<PathBuf>,
}

#[derive(Subcommand)]
enum ExperimentCommand {
    /// Pendulum test: hold at the release angle, release with zero velocity, free swing.
    Pendulum {
        #[command(flatten)]
        common: ExperimentArgs,
        #[arg(long, default_value_t = 70.0)]
        release_deg: f64,
        /// Record length after release (s).
        #[arg(long, default_value_t = 12.0)]
        duration: f64,
    },
    /// FES swinging-leg test from rest: the default trapezoid train × scale, or a CSV programme.
    Fes {
        #[command(flatten)]
        common: ExperimentArgs,
        /// Amplitude scale of the default training input (1.1 for the validation trial).
        #[arg(long, default_value_t = 1.0, conflicts_with = "pulsewidth")]
        scale: f64,
        /// Pulsewidth programme CSV (columns time_s, pulsewidth_us).
        #[arg(long)]
        pulsewidth: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum FitCommand {
    /// Stage 1: the five inertia parameters (m1, m2, I1, r1, r2 within the subject's ranges) and
    /// the fuzzy passive model, fitted to a pendulum trial by simulating the leg per evaluation.
    Passive(FitPassiveArgs),
}

/// The subject a model is fitted for and its leg URDF.
#[derive(clap::Args)]
struct LegFiles {
    /// Subject file: nominal values and search ranges (validate: the one the model was fitted with).
    #[arg(long, default_value = "scenes/subjects/s1.toml")]
    subject: PathBuf,
    /// Leg URDF.
    #[arg(long, default_value = "urdf/leg.urdf")]
    urdf: PathBuf,
}

#[derive(clap::Args)]
struct FitPassiveArgs {
    /// Pendulum trial CSV (time_s, knee_angle_deg).
    #[arg(long)]
    data: PathBuf,
    #[command(flatten)]
    leg: LegFiles,
    /// Model file (JSON) to write.
    #[arg(long)]
    out: PathBuf,
    /// Membership functions: tri (73 fuzzy genes) or gauss (58).
    #[arg(long, value_enum, default_value = "tri")]
    mf: Mf,
    #[arg(long, default_value = "rapier")]
    dynamics: Backend,
    /// cmaes (default: CMA-ES from the regular partition) or ga (the papers' binary GA).
    #[arg(long, value_enum, default_value = "cmaes")]
    optimizer: OptimizerArg,
    /// GA population (default 50) or CMA-ES λ (default 20).
    #[arg(long)]
    population: Option<usize>,
    /// GA generations (default 200) or CMA-ES generations (default 1100).
    #[arg(long)]
    generations: Option<usize>,
    /// Simulation step (s).
    #[arg(long, default_value_t = 0.001)]
    dt: f64,
    /// rapier substeps (1: 0.1° of integration error, a quarter of the cost of 4).
    #[arg(long, default_value_t = 1)]
    substeps: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Repeat with seeds seed..seed+N−1 and print the papers' Table 5; the best run is saved.
    #[arg(long, default_value_t = 1)]
    runs: u64,
    /// GA checkpoint file: saved every generation, resumed from if it exists.
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// Rerun recording: convergence, measured vs simulated, membership functions, surface.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum Mf {
    Tri,
    Gauss,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum OptimizerArg {
    Cmaes,
    Ga,
}

#[derive(Subcommand)]
enum FisCommand {
    /// Write a model file's fuzzy model as a MATLAB .fis (physical units: deg, deg/s, µs, Nm).
    Export {
        /// Model file (JSON) from `fesknee fit`.
        model: PathBuf,
        /// Which fuzzy model of the file.
        #[arg(long, value_enum, default_value = "passive")]
        part: Part,
        #[arg(long)]
        out: PathBuf,
    },
    /// Evaluate a .fis on a CSV of cases (header row, one column per input).
    Eval {
        fis: PathBuf,
        #[arg(long)]
        inputs: PathBuf,
        /// Exact piecewise-linear centroid instead of MATLAB's 101 samples.
        #[arg(long)]
        exact: bool,
        /// Output CSV (one column); standard output if absent.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Print a .fis: variables, terms and the rule table (as the papers' Table 5).
    Show { fis: PathBuf },
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum Part {
    Passive,
    Active,
}

fn main() -> Result<()> {
    match Cli::parse().command {
        Command::Pipeline {
            out,
            truth,
            subject,
            urdf,
            generations,
            seed,
        } => cmd_pipeline(out, truth, subject, urdf, generations, seed),
        Command::Simulate {
            scene,
            dynamics,
            rate,
            out,
            record,
        } => cmd_simulate(&scene, dynamics, rate, out.as_deref(), record.as_deref()),
        Command::Compare { scene, json } => cmd_compare(&scene, json),
        Command::Experiment { command } => cmd_experiment(command),
        Command::Fis { command } => cmd_fis(command),
        Command::Fit {
            command: FitCommand::Passive(args),
        } => cmd_fit_passive(&args),
        Command::Validate {
            model,
            data,
            leg,
            json,
        } => cmd_validate(&model, &data, &leg, json),
        Command::Bench { scene } => cmd_bench(&scene),
    }
}

fn cmd_pipeline(
    out: PathBuf,
    truth: PathBuf,
    subject: PathBuf,
    urdf: PathBuf,
    generations: usize,
    seed: u64,
) -> Result<()> {
    let settings = Stage1Settings {
        shape: MfShape::Tri,
        dynamics: Backend::Rapier,
        dt_s: 0.001,
        substeps: 1,
        optimizer: Optimizer::Cmaes,
        seed,
        population: 20,
        generations,
    };
    let pipeline = fesknee::pipeline::Stage1Pipeline {
        out: out.clone(),
        truth,
        subject,
        urdf,
        train_release_deg: 70.0,
        validation_release_deg: 55.0,
        noise_deg: 1.0,
        settings,
    };
    let mut progress = Progress::new(generations, "stage 1 fit");
    let report = pipeline.run(&mut progress)?;
    progress.finish();
    print!("{}", report.markdown);
    eprintln!(
        "wrote trials, passive.json, report.md and recordings to {}",
        out.display()
    );
    Ok(())
}

fn cmd_simulate(
    path: &Path,
    backend: Backend,
    rate: f64,
    out: Option<&Path>,
    record: Option<&Path>,
) -> Result<()> {
    if !(rate.is_finite() && rate > 0.0) {
        bail!("--rate must be a positive number of Hz, got {rate}");
    }
    let scene = Scene::load(path)?;
    let mut plant = scene.plant(backend)?;
    let pw = |t: f64| scene.pulsewidth(t);
    let traj = simulate(plant.as_mut(), &mut scene.moments(), &pw, scene.steps())
        .with_context(|| format!("simulating {}", path.display()))?;
    let trial = to_trial(&scene, backend, &traj, rate);
    match out {
        Some(p) => {
            trial.save(p)?;
            eprintln!("wrote {} samples to {}", trial.len(), p.display());
        }
        None => print!("{}", trial.to_csv()),
    }
    if let Some(p) = record {
        write_recording(p, &scene, &traj, rate)?;
        eprintln!("recorded {}", p.display());
    }
    Ok(())
}

/// Samples a simulated trajectory at `rate` into a trial (with pulsewidth when stimulated).
fn to_trial(scene: &Scene, backend: Backend, traj: &Trajectory, rate: f64) -> Trial {
    let n = (scene.file.duration_s * rate).floor() as usize + 1;
    let times: Vec<f64> = (0..n).map(|i| i as f64 / rate).collect();
    let mut trial = Trial {
        knee_angle_deg: traj.angles_deg_at(&times),
        pulsewidth_us: scene
            .stimulation
            .as_ref()
            .map(|p| times.iter().map(|&t| p.at(t)).collect()),
        time_s: times,
        ..Default::default()
    };
    trial.set_meta("source", "fesknee simulate");
    trial.set_meta("scene", scene.path.display());
    trial.set_meta("dynamics", backend.name());
    trial
}

#[cfg(feature = "record")]
fn write_recording(path: &Path, scene: &Scene, traj: &Trajectory, rate: f64) -> Result<()> {
    let rec = fesknee::record::Recorder::create(path)?;
    rec.leg_geometry(&fesknee::dynamics::LegGeometry::of(&scene.subject))?;
    rec.trajectory(traj, rate)?;
    rec.finish()?;
    Ok(())
}

#[cfg(not(feature = "record"))]
fn write_recording(_: &Path, _: &Scene, _: &Trajectory, _: f64) -> Result<()> {
    bail!("this build has no recordings: rebuild with the `record` feature (on by default)")
}

fn cmd_compare(path: &Path, json: bool) -> Result<()> {
    let scene = Scene::load(path)?;
    let rows = fesknee::compare::compare(&scene)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    println!(
        "{}: differences from the exact rigid body (RK4 at the same dt)",
        path.display()
    );
    println!(
        "{:<8} {:>9} {:>9} {:>12} {:>10}",
        "dynamics", "dt (ms)", "substeps", "max |Δθ| °", "RMS °"
    );
    for r in rows {
        println!(
            "{:<8} {:>9.2} {:>9} {:>12.4} {:>10.4}",
            r.backend.name(),
            r.dt_s * 1e3,
            r.substeps,
            r.max_abs_deg,
            r.rms_deg
        );
    }
    Ok(())
}

fn cmd_experiment(command: ExperimentCommand) -> Result<()> {
    let (common, protocol) = match &command {
        ExperimentCommand::Pendulum { common, .. } => (common, "pendulum"),
        ExperimentCommand::Fes { common, .. } => (common, "fes"),
    };
    let subject = Subject::load(&common.subject)?;
    let leg = LegModel::load(&common.urdf)?;
    let goniometer = Goniometer {
        rate_hz: common.rate,
        noise_deg: common.noise_deg,
        seed: common.seed,
    };
    let (traj, mut trial) = match &command {
        ExperimentCommand::Pendulum {
            release_deg,
            duration,
            ..
        } => {
            let traj = Pendulum {
                release_deg: *release_deg,
                duration_s: *duration,
            }
            .simulate(&subject, &leg)?;
            let mut trial = goniometer.measure(&traj, false);
            trial.set_meta("release_deg", release_deg);
            (traj, trial)
        }
        ExperimentCommand::Fes {
            scale, pulsewidth, ..
        } => {
            let programme = match pulsewidth {
                Some(p) => PulseTrain::load_csv(p)?,
                None => PulseTrain::default_training(*scale),
            };
            let traj = Fes { programme }.simulate(&subject, &leg)?;
            let mut trial = goniometer.measure(&traj, true);
            match pulsewidth {
                Some(p) => trial.set_meta("pulsewidth_programme", p.display()),
                None => trial.set_meta("scale", scale),
            }
            (traj, trial)
        }
    };
    trial.comments.insert(0, format!("protocol={protocol}"));
    trial.set_meta("subject", &subject.name);
    trial.save(&common.out)?;
    eprintln!("wrote {} samples to {}", trial.len(), common.out.display());
    if let Some(p) = &common.record {
        record_experiment(p, &subject, &traj, &trial)?;
        eprintln!("recorded {}", p.display());
    }
    Ok(())
}

#[cfg(feature = "record")]
fn record_experiment(
    path: &Path,
    subject: &Subject,
    traj: &Trajectory,
    trial: &Trial,
) -> Result<()> {
    let rec = fesknee::record::Recorder::create(path)?;
    rec.leg_geometry(&fesknee::dynamics::LegGeometry::of(subject))?;
    rec.trajectory(traj, 100.0)?;
    rec.trial("measured", trial)?;
    rec.finish()?;
    Ok(())
}

#[cfg(not(feature = "record"))]
fn record_experiment(_: &Path, _: &Subject, _: &Trajectory, _: &Trial) -> Result<()> {
    bail!("this build has no recordings: rebuild with the `record` feature (on by default)")
}

fn cmd_fit_passive(a: &FitPassiveArgs) -> Result<()> {
    let subject = Subject::load(&a.leg.subject)?;
    let leg = LegModel::load(&a.leg.urdf)?;
    let trial = Trial::load(&a.data)?;
    let (optimizer, population, generations) = match a.optimizer {
        OptimizerArg::Ga => (
            Optimizer::Ga,
            a.population.unwrap_or(50),
            a.generations.unwrap_or(200),
        ),
        OptimizerArg::Cmaes => (
            Optimizer::Cmaes,
            a.population.unwrap_or(20),
            a.generations.unwrap_or(1100),
        ),
    };
    if a.checkpoint.is_some() && optimizer != Optimizer::Ga {
        bail!("--checkpoint is supported with --optimizer ga only");
    }
    if a.runs == 0 {
        bail!("--runs must be at least 1");
    }
    if a.checkpoint.is_some() && a.runs > 1 {
        bail!("--checkpoint holds one run: use it with --runs 1");
    }
    let shape = match a.mf {
        Mf::Tri => MfShape::Tri,
        Mf::Gauss => MfShape::Gauss,
    };
    let mut settings = Stage1Settings {
        shape,
        dynamics: a.dynamics,
        dt_s: a.dt,
        substeps: a.substeps,
        optimizer,
        seed: a.seed,
        population,
        generations,
    };
    let problem = PassiveProblem::new(
        TrialSeries::of(&trial),
        &subject,
        leg,
        shape,
        a.dynamics,
        settings.stepping(),
    );
    let mut runs = Vec::new();
    let mut best: Option<(ModelFile, f64)> = None;
    for seed in a.seed..a.seed + a.runs {
        settings.seed = seed;
        let started = std::time::Instant::now();
        let mut progress = Progress::new(generations, &format!("fit seed {seed}"));
        let (candidate, outcome) = stage1::fit(
            &problem,
            &subject,
            &settings,
            a.checkpoint.as_deref(),
            &mut progress,
        )?;
        progress.finish();
        let seconds = started.elapsed().as_secs_f64();
        eprintln!(
            "seed {seed}: MSE {:.4} deg² after {} evaluations in {seconds:.0} s ({:.1} evaluations/s)",
            outcome.best_f,
            outcome.evaluations,
            outcome.evaluations as f64 / seconds
        );
        runs.push(stage1::RunSummary {
            seed,
            body: candidate.body,
            mse: outcome.best_f,
            evaluations: outcome.evaluations,
        });
        let fit = Stage1Fit {
            settings: settings.clone(),
            data: a.data.display().to_string(),
            mse: outcome.best_f,
            release_deg: candidate.release_deg,
            evaluations: outcome.evaluations,
            history: outcome.history,
        };
        if best.as_ref().is_none_or(|(_, f)| outcome.best_f < *f) {
            if let Some(p) = &a.record {
                let predicted = problem
                    .evaluator
                    .predict(&candidate.body, &candidate.passive, candidate.release_deg)
                    .context("the best model no longer simulates")?;
                record_fit(
                    p,
                    &fit.history,
                    &problem.evaluator.trial,
                    &predicted,
                    &candidate.passive,
                )?;
            }
            best = Some((fit.model(&subject, &candidate), outcome.best_f));
        }
    }
    let (model, _) = best.expect("at least one run");
    model.save(&a.out)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&runs)?);
    } else {
        if a.runs > 1 {
            print!("{}", stage1::table5(&runs));
        }
        let b = model.body.expect("fitted body");
        println!(
            "MSE {:.4} deg²; m1 {:.4} kg, m2 {:.4} kg, I1 {:.5} kg m², r1 {:.5} m, r2 {:.5} m; I_k {:.5} kg m², m1 r1 + m2 q2 {:.5} kg m",
            model.stage1.as_ref().map_or(f64::NAN, |s| s.mse),
            b.m1,
            b.m2,
            b.i1,
            b.r1,
            b.r2,
            b.knee_inertia(),
            b.shank_lever()
        );
    }
    eprintln!("wrote {}", a.out.display());
    Ok(())
}

#[cfg(feature = "record")]
fn record_fit(
    path: &Path,
    history: &[fesknee::optim::GenerationStats],
    trial: &TrialSeries,
    predicted: &[f64],
    passive: &fesknee::moments::fuzzy::PassiveModel,
) -> Result<()> {
    let rec = fesknee::record::Recorder::create(path)?;
    rec.stage1_fit(history, trial, predicted, passive)?;
    rec.finish()?;
    Ok(())
}

#[cfg(not(feature = "record"))]
fn record_fit(
    _: &Path,
    _: &[fesknee::optim::GenerationStats],
    _: &TrialSeries,
    _: &[f64],
    _: &fesknee::moments::fuzzy::PassiveModel,
) -> Result<()> {
    bail!("this build has no recordings: rebuild with the `record` feature (on by default)")
}

fn cmd_validate(model: &Path, data: &Path, files: &LegFiles, json: bool) -> Result<()> {
    let file = ModelFile::load(model)?;
    let (Some(body), Some(passive), Some(fit)) = (&file.body, &file.passive, &file.stage1) else {
        bail!(
            "{} has no stage-1 fit (body, passive model and settings)",
            model.display()
        );
    };
    let subject = Subject::load(&files.subject)?;
    let trial = Trial::load(data)?;
    let evaluator = PassiveEvaluator::new(
        TrialSeries::of(&trial),
        &subject,
        LegModel::load(&files.urdf)?,
        fit.settings.dynamics,
        fit.settings.stepping(),
    );
    let v = validate_passive(&evaluator, body, passive)
        .context("the model does not simulate this trial")?;
    if json {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{} on {}: MSE {:.4} deg², max error {:.3}°, release {:.2}°",
            model.display(),
            data.display(),
            v.mse,
            v.max_error_deg,
            v.release_deg
        );
    }
    Ok(())
}

fn read_fis(path: &Path) -> Result<Fis> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(fis_file::from_fis(&text, &path.display().to_string())?)
}

fn cmd_fis(command: FisCommand) -> Result<()> {
    match command {
        FisCommand::Export { model, part, out } => {
            let file = ModelFile::load(&model)?;
            let fis = match part {
                Part::Passive => file
                    .passive
                    .with_context(|| format!("{} has no passive model", model.display()))?
                    .physical_fis()?,
                Part::Active => file
                    .active
                    .with_context(|| format!("{} has no active model", model.display()))?
                    .physical_fis()?,
            };
            std::fs::write(&out, fis_file::to_fis(&fis))
                .with_context(|| format!("writing {}", out.display()))?;
            eprintln!("wrote {}", out.display());
        }
        FisCommand::Eval {
            fis,
            inputs,
            exact,
            out,
        } => {
            let mut system = read_fis(&fis)?;
            if exact {
                system = system.with_defuzz(Defuzz::Exact)?;
            }
            let text = std::fs::read_to_string(&inputs)
                .with_context(|| format!("reading {}", inputs.display()))?;
            let cases = parse_cases(&text, &inputs.display().to_string(), &system)?;
            let mut csv = format!("{}\n", system.output().name);
            for x in &cases {
                csv.push_str(&format!("{}\n", system.eval(x)));
            }
            match out {
                Some(p) => {
                    std::fs::write(&p, csv).with_context(|| format!("writing {}", p.display()))?
                }
                None => print!("{csv}"),
            }
        }
        FisCommand::Show { fis } => print!("{}", describe(&read_fis(&fis)?)),
    }
    Ok(())
}

fn cmd_bench(scene: &Path) -> Result<()> {
    if cfg!(debug_assertions) {
        eprintln!("note: debug build; use `cargo run --release -- bench` for real figures");
    }
    let scene = Scene::load(scene)?;
    let print =
        |t: &fesknee::bench::Timing| println!("{:<52} {:>10.3} {}", t.what, t.value, t.unit);
    fesknee::bench::dynamics(&scene)?.iter().for_each(print);
    fesknee::bench::fuzzy().iter().for_each(print);
    print(&fesknee::bench::ga_overhead());
    print(&fesknee::bench::trial_read());
    Ok(())
}
