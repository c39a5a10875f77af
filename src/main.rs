//! `fesknee`: the command line. Parses, calls the library, prints.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};

use fesknee::dynamics::LegGeometry;
use fesknee::engine::LegModel;
use fesknee::experiment::{Fes, Goniometer, Pendulum};
use fesknee::fuzzy::cases::parse_cases;
use fesknee::fuzzy::table::describe;
use fesknee::fuzzy::{Defuzz, Fis, fis_file};
use fesknee::model::ModelFile;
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
        Command::Bench { scene } => cmd_bench(&scene),
    }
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
    rec.leg_geometry(&LegGeometry::of(&scene.subject))?;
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
    rec.leg_geometry(&LegGeometry::of(subject))?;
    rec.trajectory(traj, 100.0)?;
    rec.trial("measured", trial)?;
    rec.finish()?;
    Ok(())
}

#[cfg(not(feature = "record"))]
fn record_experiment(_: &Path, _: &Subject, _: &Trajectory, _: &Trial) -> Result<()> {
    bail!("this build has no recordings: rebuild with the `record` feature (on by default)")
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
    for t in fesknee::bench::dynamics(&scene)?
        .into_iter()
        .chain(fesknee::bench::fuzzy())
    {
        println!("{:<52} {:>10.3} {}", t.what, t.value, t.unit);
    }
    Ok(())
}
