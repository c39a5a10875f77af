//! `fesknee`: the command line. Parses, calls the library, prints.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};

use fesknee::engine::LegModel;
use fesknee::experiment::{Fes, Goniometer, Pendulum};
use fesknee::fuzzy::cases::parse_cases;
use fesknee::fuzzy::table::describe;
use fesknee::fuzzy::{Defuzz, Fis, fis_file};
use fesknee::identify::TrialSeries;
use fesknee::identify::stage1::{self, Optimizer, PassiveProblem, Stage1Settings};
use fesknee::model::ModelFile;
use fesknee::model::Stage2Settings;
use fesknee::moments::fuzzy::MfShape;
use fesknee::moments::fuzzy::RuleBase;
use fesknee::optim::Progress;
use fesknee::optim::checkpoint::CheckpointError;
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
    /// The main job on built-in defaults: generate the default subject's pendulum trials (70°
    /// training, 55° validation) and FES trials (training, validation ×1.1), fit stage 1
    /// (inertia, fuzzy passive) and stage 2 (fuzzy active with activation dynamics, and the
    /// papers' static map beside it), validate both, and write trials, passive.json, the
    /// complete model.json, report.md and recordings to one folder.
    Pipeline(PipelineArgs),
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
        /// Pulsewidth programme CSV (time_s, pulsewidth_us) instead of the scene's
        /// `[stimulation]`, over the scene's duration.
        #[arg(long)]
        stimulation: Option<PathBuf>,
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
    /// A model's MSE and largest error on a trial it was not fitted on: a pendulum trial
    /// (released within ±3° of the first sample), or an FES trial (a trial with a
    /// pulsewidth_us column, or --stimulation), which a complete model simulates from its own
    /// rest angle.
    Validate {
        /// Model file from `fesknee fit passive` or `fesknee fit active`.
        #[arg(long)]
        model: PathBuf,
        /// Trial CSV.
        #[arg(long)]
        data: PathBuf,
        /// The delivered programme of an FES trial (time_s, pulsewidth_us).
        #[arg(long)]
        stimulation: Option<PathBuf>,
        #[command(flatten)]
        leg: LegFiles,
        #[arg(long)]
        json: bool,
    },
    /// Time the inner loops and the default fit (build with --release for meaningful numbers):
    /// µs per step of each backend, µs per rapier leg-step alone and batched, stage-1
    /// evaluations/s, ns per fuzzy evaluation, and the default stage-1 fit's wall time.
    Bench {
        /// Scene to time the backends on.
        #[arg(long, default_value = "scenes/pendulum.toml")]
        scene: PathBuf,
        /// Truth subject of the default trial (evaluations/s, fit time).
        #[arg(long, default_value = "scenes/subjects/s1-truth.toml")]
        truth: PathBuf,
        #[command(flatten)]
        leg: LegFiles,
        /// Skip the default fit (about a minute).
        #[arg(long)]
        no_fit: bool,
        /// Print the figures as JSON.
        #[arg(long)]
        json: bool,
    },
}

#[derive(clap::Args)]
struct PipelineArgs {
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
    /// Stage 1: CMA-ES generations (λ = 20 each) before the Levenberg–Marquardt polish.
    #[arg(long, default_value_t = fesknee::identify::stage1::Optimizer::CmaesLm.default_generations())]
    generations: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Also run the papers' stage-2 optimisers at their settings (MOGA grid125 50 × 200, GA
    /// full625 50 × 170; several minutes each).
    #[arg(long)]
    papers: bool,
    /// A smoke run with tiny budgets (seconds, not minutes): checks that everything runs and
    /// writes; its models are not fits worth using.
    #[arg(long)]
    quick: bool,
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
    /// Besides the trial (pulsewidth sampled at the goniometer's rate), the programme as
    /// delivered, one row per pulse, goes to `<out stem>-programme.csv` next to it: give it to
    /// `fit active --stimulation` so the fit does not see the resampled column.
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
    /// Stage 2: the fuzzy active FES moment (and activation stage), fitted to a stimulated
    /// swinging-leg trial with the stage-1 body and passive model held; writes the complete model.
    Active(FitActiveArgs),
}

#[derive(clap::Args)]
struct FitActiveArgs {
    /// FES trial CSV (time_s, knee_angle_deg, pulsewidth_us).
    #[arg(long)]
    data: PathBuf,
    /// Stage-1 model file (from `fesknee fit passive`).
    #[arg(long)]
    model: PathBuf,
    #[command(flatten)]
    leg: LegFiles,
    /// Complete model file (JSON) to write.
    #[arg(long)]
    out: PathBuf,
    /// The delivered pulsewidth programme (time_s, pulsewidth_us; each value holds until the
    /// next row), as `experiment fes` writes it next to the trial. Default: the trial's
    /// pulsewidth_us column, held between samples.
    #[arg(long)]
    stimulation: Option<PathBuf>,
    /// Rule base: full625 (default for lm and ga) or grid125 (default for moga).
    #[arg(long, value_enum)]
    rules: Option<RulesArg>,
    /// dynamic (default: delay and first-order lag before the fuzzy map, SPEC §3.6) or static
    /// (the papers' map of the pulsewidth now).
    #[arg(long, value_enum, default_value = "dynamic")]
    activation: ActivationArg,
    /// lm (default: equation-error start, then Levenberg–Marquardt), moga (the papers' MOGA,
    /// 50 × 200, grid125, pruned) or ga (the papers' GA, 50 × 170, full625).
    #[arg(long, value_enum, default_value = "lm")]
    optimizer: ActiveOptimizerArg,
    /// MOGA/GA population (default 50).
    #[arg(long)]
    population: Option<usize>,
    /// MOGA/GA generations (200/170), or lm iterations at the accurate step (8).
    #[arg(long)]
    generations: Option<usize>,
    /// lm: iterations at the coarse 4 ms step first (20).
    #[arg(long)]
    search_iterations: Option<usize>,
    /// lm: ridge ρ pulling every gene towards the equation-error start (500).
    #[arg(long)]
    ridge: Option<f64>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Rerun recording: convergence, measured vs simulated, pulsewidth, activation, front.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum RulesArg {
    Grid125,
    Full625,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum ActivationArg {
    Dynamic,
    Static,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum ActiveOptimizerArg {
    Lm,
    Moga,
    Ga,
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
    /// cmaes-lm (default: CMA-ES from the regular partition at the coarse --search-dt, then
    /// Levenberg–Marquardt at --dt), cmaes (CMA-ES alone at --dt) or ga (the papers' binary GA).
    #[arg(long, value_enum, default_value = "cmaes-lm")]
    optimizer: OptimizerArg,
    /// GA population (default 50) or CMA-ES λ (default 20).
    #[arg(long)]
    population: Option<usize>,
    /// GA generations (default 200), CMA-ES generations (cmaes: 1100; cmaes-lm: 250).
    #[arg(long)]
    generations: Option<usize>,
    /// cmaes-lm: step of the CMA-ES search (s; default 0.004). Every reported MSE is at --dt.
    #[arg(long)]
    search_dt: Option<f64>,
    /// cmaes-lm: Levenberg–Marquardt iterations at most (default 40).
    #[arg(long)]
    lm_iterations: Option<usize>,
    /// cmaes-lm: ridge ρ pulling the fuzzy genes towards the regular partition in the polish
    /// (default 0: none).
    #[arg(long)]
    ridge: Option<f64>,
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
    /// Checkpoint file (JSON), saved atomically every generation and resumed from if it
    /// exists: the resumed fit ends exactly as an uninterrupted one. With cmaes-lm the polish
    /// keeps its own beside it (`<stem>.lm.json`). Ctrl-C saves and stops; run the same
    /// command again to resume.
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
    CmaesLm,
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
        Command::Validate {
            model,
            data,
            stimulation,
            leg,
            json,
        } => cmd_validate(&model, &data, stimulation.as_deref(), &leg, json),
        Command::Bench {
            scene,
            truth,
            leg,
            no_fit,
            json,
        } => cmd_bench(&scene, &truth, &leg, no_fit, json),
    }
}

fn cmd_pipeline(a: PipelineArgs) -> Result<()> {
    use fesknee::identify::stage2::{ActivationMode, ActiveOptimizer};
    let settings = Stage1Settings {
        generations: a.generations,
        ..Stage1Settings::defaults(Optimizer::CmaesLm, a.seed)
    };
    let mut settings = settings;
    let mut active = vec![
        Stage2Settings::defaults(ActiveOptimizer::Lm, ActivationMode::Dynamic, a.seed),
        Stage2Settings::defaults(ActiveOptimizer::Lm, ActivationMode::Static, a.seed),
    ];
    if a.quick {
        settings.generations = settings.generations.min(3);
        settings.lm_iterations = 1;
        for s in &mut active {
            s.prior_grid = [2; 4];
            s.search_iterations = 1;
            s.generations = 0;
        }
    }
    if a.papers {
        for optimizer in [ActiveOptimizer::Moga, ActiveOptimizer::Ga] {
            active.push(Stage2Settings::defaults(
                optimizer,
                ActivationMode::Static,
                a.seed,
            ));
        }
    }
    let pipeline = fesknee::pipeline::Pipeline {
        out: a.out.clone(),
        truth: a.truth,
        subject: a.subject,
        urdf: a.urdf,
        train_release_deg: 70.0,
        validation_release_deg: 55.0,
        validation_scale: 1.1,
        noise_deg: 1.0,
        settings,
        active,
    };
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

fn cmd_simulate(
    path: &Path,
    backend: Backend,
    rate: f64,
    (out, record): (Option<&Path>, Option<&Path>),
    stimulation: Option<&Path>,
) -> Result<()> {
    if !(rate > 0.0 && rate <= 10_000.0) {
        bail!("--rate must be in (0, 10000] Hz, got {rate}");
    }
    let mut scene = Scene::load(path)?;
    if let Some(p) = stimulation {
        scene.stimulation = Some(PulseTrain::load_csv(p)?);
    }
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
    let common = match &command {
        ExperimentCommand::Pendulum { common, .. } | ExperimentCommand::Fes { common, .. } => {
            common
        }
    };
    let subject = Subject::load(&common.subject)?;
    let leg = LegModel::load(&common.urdf)?;
    let goniometer = Goniometer {
        rate_hz: common.rate,
        noise_deg: common.noise_deg,
        seed: common.seed,
    };
    let (traj, trial) = match &command {
        ExperimentCommand::Pendulum {
            release_deg,
            duration,
            ..
        } => Pendulum {
            release_deg: *release_deg,
            duration_s: *duration,
        }
        .trial(&subject, &leg, &goniometer)?,
        ExperimentCommand::Fes {
            scale, pulsewidth, ..
        } => {
            let programme = match pulsewidth {
                Some(p) => PulseTrain::load_csv(p)?,
                None => Fes::default_training(*scale)?.programme,
            };
            let delivered = fesknee::experiment::programme_path(&common.out);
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
    let optimizer = match a.optimizer {
        OptimizerArg::Ga => Optimizer::Ga,
        OptimizerArg::Cmaes => Optimizer::Cmaes,
        OptimizerArg::CmaesLm => Optimizer::CmaesLm,
    };
    if !(1..=100).contains(&a.runs) {
        bail!("--runs must be 1 to 100, got {}", a.runs);
    }
    if a.checkpoint.is_some() && a.runs > 1 {
        bail!("--checkpoint holds one run: use it with --runs 1");
    }
    let mut settings = Stage1Settings::defaults(optimizer, a.seed);
    settings.shape = match a.mf {
        Mf::Tri => MfShape::Tri,
        Mf::Gauss => MfShape::Gauss,
    };
    settings.dynamics = a.dynamics;
    settings.dt_s = a.dt;
    settings.substeps = a.substeps;
    settings.population = a.population.unwrap_or(settings.population);
    settings.generations = a.generations.unwrap_or(settings.generations);
    settings.search_dt_s = a.search_dt.unwrap_or(settings.search_dt_s.max(a.dt));
    settings.lm_iterations = a.lm_iterations.unwrap_or(settings.lm_iterations);
    settings.ridge = a.ridge.unwrap_or(settings.ridge);
    settings.check()?;
    let problem = PassiveProblem::for_settings(TrialSeries::of(&trial), &subject, leg, &settings)?;
    let mut progress =
        Progress::new(settings.progress_length(), "stage 1 fit").interruptible(on_ctrl_c()?);
    let result = stage1::fit_runs(
        &problem,
        &subject,
        &settings,
        a.runs,
        &a.data.display().to_string(),
        a.checkpoint.as_deref(),
        &mut progress,
    )?;
    progress.finish();
    for r in &result.runs {
        eprintln!(
            "seed {}: MSE {:.4} deg² after {} evaluations in {:.1} s ({:.1} evaluations/s)",
            r.seed,
            r.mse,
            r.evaluations,
            r.seconds,
            r.evaluations as f64 / r.seconds
        );
    }
    let c = &result.candidate;
    if let Some(p) = &a.record {
        let predicted = problem
            .evaluator
            .predict(
                stage1::pendulum_leg(&c.body, &c.passive, c.release_deg)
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
    eprintln!("wrote {}", a.out.display());
    Ok(())
}

fn cmd_fit_active(a: &FitActiveArgs) -> Result<()> {
    use fesknee::identify::stage2::{self, ActivationMode, ActiveOptimizer, ActiveProblem};
    let subject = Subject::load(&a.leg.subject)?;
    let leg = LegModel::load(&a.leg.urdf)?;
    let stage1 = ModelFile::load(&a.model)?;
    let trial = Trial::load(&a.data)?;
    let (programme, source) = match &a.stimulation {
        Some(p) => (PulseTrain::load_csv(p)?, p.display().to_string()),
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
    let optimizer = match a.optimizer {
        ActiveOptimizerArg::Lm => ActiveOptimizer::Lm,
        ActiveOptimizerArg::Moga => ActiveOptimizer::Moga,
        ActiveOptimizerArg::Ga => ActiveOptimizer::Ga,
    };
    let activation = match a.activation {
        ActivationArg::Dynamic => ActivationMode::Dynamic,
        ActivationArg::Static => ActivationMode::Static,
    };
    let mut settings = Stage2Settings::defaults(optimizer, activation, a.seed);
    if let Some(r) = a.rules {
        settings.rule_base = match r {
            RulesArg::Grid125 => RuleBase::Grid125,
            RulesArg::Full625 => RuleBase::Full625,
        };
    }
    settings.population = a.population.unwrap_or(settings.population);
    settings.generations = a.generations.unwrap_or(settings.generations);
    settings.search_iterations = a.search_iterations.unwrap_or(settings.search_iterations);
    settings.ridge = a.ridge.unwrap_or(settings.ridge);
    settings.check()?;
    let problem = ActiveProblem::new(
        TrialSeries::of(&trial),
        programme,
        &subject,
        leg,
        &stage1,
        &settings,
    )?;
    let started = std::time::Instant::now();
    let mut progress =
        Progress::new(settings.progress_length(), "stage 2 fit").interruptible(on_ctrl_c()?);
    let result = stage2::fit(
        &problem,
        &subject,
        &settings,
        (&a.data.display().to_string(), &source),
        &mut progress,
    )?;
    progress.finish();
    let seconds = started.elapsed().as_secs_f64();
    let model = result.model(&stage1);
    model.save(&a.out)?;
    if let Some(p) = &a.record {
        record_active_fit(p, &problem, &result)?;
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
            print!(": τ {:.3} s, δ {:.3} s", act.time_constant_s, act.delay_s);
        }
        println!(
            "); rest {:.2}°; {} evaluations in {seconds:.0} s",
            fit.rest_deg, fit.evaluations
        );
        if let Some(p) = &fit.pruning {
            println!(
                "pruned below the mean weight {:.3}: {} → {} rules, MSE {:.4} → {:.4} deg²",
                p.mean_weight, p.rules_before, p.rules_after, p.mse_before, p.mse_after
            );
        }
    }
    eprintln!("wrote {}", a.out.display());
    Ok(())
}

#[cfg(feature = "record")]
fn record_active_fit(
    path: &Path,
    problem: &fesknee::identify::stage2::ActiveProblem,
    result: &fesknee::identify::stage2::Stage2Result,
) -> Result<()> {
    let rec = fesknee::record::Recorder::create(path)?;
    rec.stage2_fit(problem, result)?;
    rec.finish()?;
    Ok(())
}

#[cfg(not(feature = "record"))]
fn record_active_fit(
    _: &Path,
    _: &fesknee::identify::stage2::ActiveProblem,
    _: &fesknee::identify::stage2::Stage2Result,
) -> Result<()> {
    bail!("this build has no recordings: rebuild with the `record` feature (on by default)")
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

fn cmd_validate(
    model: &Path,
    data: &Path,
    stimulation: Option<&Path>,
    files: &LegFiles,
    json: bool,
) -> Result<()> {
    use fesknee::identify::validate::{Protocol, validate_model};
    let file = ModelFile::load(model)?;
    let trial = Trial::load(data)?;
    let programme = stimulation.map(PulseTrain::load_csv).transpose()?;
    let v = validate_model(
        &file,
        &trial,
        programme,
        &Subject::load(&files.subject)?,
        LegModel::load(&files.urdf)?,
    )
    .with_context(|| format!("validating {} on {}", model.display(), data.display()))?;
    if json {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        let start = match v.protocol {
            Protocol::Pendulum => "release",
            Protocol::Fes => "from rest at",
        };
        println!(
            "{} on {}: MSE {:.4} deg², max error {:.3}°, {start} {:.2}°",
            model.display(),
            data.display(),
            v.mse,
            v.max_error_deg,
            v.start_deg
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
                    .as_ref()
                    .with_context(|| format!("{} has no active model", model.display()))?
                    .physical_fis(file.activation.is_some())?,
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

fn cmd_bench(scene: &Path, truth: &Path, files: &LegFiles, no_fit: bool, json: bool) -> Result<()> {
    if cfg!(debug_assertions) {
        eprintln!("note: debug build; use `cargo run --release -- bench` for real figures");
    }
    let scene = Scene::load(scene)?;
    let subject = Subject::load(&files.subject)?;
    let leg = LegModel::load(&files.urdf)?;
    let trial = fesknee::bench::default_trial(&Subject::load(truth)?, &leg)?;
    let mut timings = fesknee::bench::dynamics(&scene)?;
    timings.extend(fesknee::bench::leg_steps(&leg, &subject.body()));
    timings.push(fesknee::bench::evaluations_per_second(
        &trial, &subject, &leg,
    )?);
    timings.extend(fesknee::bench::fuzzy());
    timings.push(fesknee::bench::ga_overhead());
    timings.push(fesknee::bench::trial_read());
    if !no_fit {
        timings.extend(fesknee::bench::default_fit(&trial, &subject, &leg)?);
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
