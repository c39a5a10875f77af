//! The command line: every command, option and its help text (clap).

use clap::{Parser, Subcommand};
use fesknee::control::ControllerKind;
use fesknee::formats::import::AngleFrom;
use fesknee::formats::shipped;
use fesknee::identify::session::MAX_RESTARTS;
use fesknee::model::moments::fuzzy::{MfShape, RuleBase};
use fesknee::model::{ActivationMode, ActiveOptimizer, Optimizer, PassiveFit};
use fesknee::sim::Backend;
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "fesknee",
    version,
    about = "Knee-joint model of people with spinal cord injury under FES",
    long_about = "Knee-joint model of people with spinal cord injury under functional electrical \
stimulation: a URDF leg in a rapier multibody with a knee joint-torque plugin, the papers' Kane \
equation beside the exact rigid body, fuzzy knee moments and their genetic identification.\n\n\
Conventions: knee angle from the hanging vertical, extension positive (deg in files); \
moments positive when they extend the knee (Nm).\n\n\
The default files (scenes/subjects/*.toml, urdf/leg.urdf, scenes/pendulum.toml) are read from \
the working directory when they are there, else from the copies built into fesknee: every \
command runs on its defaults from any folder."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// The main job on built-in defaults: generate the default subject's pendulum trials (70°
    /// training, 55° validation) and FES trials (training, validation ×1.1), fit stage 1
    /// (inertia, fuzzy passive) and stage 2 (fuzzy active with activation dynamics, and the
    /// papers' static map beside it), validate both, and write trials, passive.json, the
    /// complete model.json, report.md and recordings to one folder.
    Pipeline(PipelineArgs),
    /// Simulate a scene and write its knee-angle trajectory as a trial CSV.
    Simulate {
        /// Scene file (TOML), e.g. scenes/pendulum.toml, or a limb scene (scenes/seated.toml,
        /// scenes/harness.toml: one column per joint, time_s,left_knee_deg,…).
        scene: PathBuf,
        /// Dynamics: rapier (URDF multibody), rigid (exact, RK4) or kane (paper, RK4).
        #[arg(long, default_value = "rapier")]
        dynamics: Backend,
        /// Output sample rate (Hz).
        #[arg(long, default_value_t = 100.0)]
        rate: f64,
        /// Trial CSV to write (time_s,knee_angle_deg), or an OpenSim motion file (`.mot`,
        /// `.sto`: knee_angle_r, flexion negative); standard output (CSV) if absent.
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
    /// A model's MSE and largest error on a trial it was not fitted on, or on every trial of a
    /// session (--session).
    ///
    /// The trial is a pendulum trial
    /// (released within ±3° of the first sample), or an FES trial (a trial with a
    /// pulsewidth_us column, or --stimulation), which a complete model simulates from its own
    /// rest angle. With --session, each trial of the session file is read with its own import
    /// options, and a muscle that tires starts each trial as the session's stimulation and
    /// rests left it.
    Validate {
        /// Model file from `fesknee fit passive`, `fit active` or `fit session`.
        #[arg(long)]
        model: PathBuf,
        /// Trial CSV, or a lab file read with the import options: OpenSim .mot/.sto,
        /// MATLAB .mat, C3D .c3d (or --session).
        #[arg(long, required_unless_present = "session")]
        data: Option<PathBuf>,
        /// Score every fitting and validation trial of a session file instead (as `fit
        /// session` does at its end): the muscle's fitness at each trial's start walked through
        /// the session's stimulation and rests with the model's fatigue, each FES trial's
        /// sensor zeroed on its own rest (unless --no-offsets). A model fitted on one session
        /// scored on another day's, or on the same session with other roles.
        #[arg(long, conflicts_with_all = [
            "data", "stimulation", "angle", "analog", "time", "pulsewidth",
            "angle_from", "flexion_positive", "radians",
        ])]
        session: Option<PathBuf>,
        /// With --session: start each FES trial at its measured rest, read as it is (as `fit
        /// session --no-offsets`).
        #[arg(long, conflicts_with = "data")]
        no_offsets: bool,
        #[command(flatten)]
        import: ImportArgs,
        /// The delivered programme of an FES trial (time_s, pulsewidth_us).
        #[arg(long)]
        stimulation: Option<PathBuf>,
        /// Calibrate on the trial's first S seconds (FES trials): fit only the muscle's
        /// fitness and the sensor's offset there (and the fatigue's f_min and T_fat where the
        /// model's session did not pin them and the probe shows them), then predict and score
        /// the rest (t > S). The fit starts at the sensor offset the trial's rest shows and,
        /// of a fresh muscle and a grid of fitnesses (0.1–1.25), the one that fits the probe
        /// best. With --session: each validation FES trial, the fitness the session's
        /// stimulation and rests left the muscle at among those starts, its rest scored
        /// uncalibrated too (over the same samples).
        #[arg(long, value_name = "S")]
        calibrate: Option<f64>,
        #[command(flatten)]
        leg: LegFiles,
        #[arg(long)]
        json: bool,
    },
    /// Simulate a model file and write the trajectory for OpenSim (a `.mot` whose
    /// `knee_angle_r` a standard gait model's knee coordinate reads: flexion negative, 0 at
    /// full extension). A complete model runs from its own rest under --stimulation (default:
    /// the training programme of SPEC §4.4); --release-deg runs a pendulum release instead.
    Export {
        #[arg(long)]
        model: PathBuf,
        /// Output format.
        #[arg(long, value_enum, default_value = "mot")]
        format: ExportFormat,
        /// Pulsewidth programme CSV (time_s, pulsewidth_us).
        #[arg(long, conflicts_with = "release_deg")]
        stimulation: Option<PathBuf>,
        /// Release the leg at this angle (deg) with no stimulation.
        #[arg(long)]
        release_deg: Option<f64>,
        /// Seconds to simulate (default: the programme's length, or 12 s for a release).
        #[arg(long)]
        duration: Option<f64>,
        /// Output sample rate (Hz).
        #[arg(long, default_value_t = 100.0)]
        rate: f64,
        #[arg(long, default_value = shipped::URDF)]
        urdf: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
    /// Plot a model on a trial as an SVG figure: measured and simulated knee angle, the
    /// residual and, for an FES trial, the pulsewidth (the trial is simulated as `validate` does).
    Plot {
        /// Model file from `fesknee fit passive` or `fesknee fit active`.
        model: PathBuf,
        /// Trial CSV, or a lab file (.mot/.sto, .mat, .c3d) read with the import options.
        #[arg(long)]
        data: PathBuf,
        #[command(flatten)]
        import: ImportArgs,
        /// The delivered programme of an FES trial (time_s, pulsewidth_us).
        #[arg(long)]
        stimulation: Option<PathBuf>,
        #[command(flatten)]
        leg: LegFiles,
        /// SVG file to write.
        #[arg(long)]
        out: PathBuf,
    },
    /// Track a knee-angle task with a controller on the stimulation: on the identified
    /// complete model (the design side) or on a truth subject's reference plant (--truth, the
    /// evaluation), from rest, the pulsewidth updated at 25 Hz from an online goniometer.
    /// Prints the RMS and largest error, overshoot and 2 % settling (steps), lag (sine, chirp).
    Control(ControlArgs),
    /// Convert a lab file into a trial CSV (`fit`, `validate` and `plot` read the same files
    /// directly, with the same options): an OpenSim motion file (.mot, .sto), whose knee coordinate
    /// (flexion negative, 0 at full extension) becomes the knee angle from the hanging
    /// vertical, θ = 90° + knee_angle, radians (inDegrees=no) converted; a MATLAB .mat file
    /// (level 5: `save` with -v7 or -v6), columns from numeric variables (a two-column matrix
    /// needs no options: time, angle). --angle-from and --flexion-positive convert a .mat
    /// angle to ours (from the hanging vertical, extension positive); a C3D file (.c3d: Intel,
    /// DEC or MIPS, integer or float), the angle from a point (--angle LKneeAngles: X, the
    /// flexion, with --flexion-positive --angle-from horizontal) or an analog channel
    /// (--analog Angle), with the file's rates. Samples are kept as they are, to the file's
    /// precision: a trial need not be uniform in time. With --programme-time and
    /// --programme-pulsewidth, a stimulator's log in a .mat file becomes a programme CSV
    /// instead (for --stimulation; a session reads the .mat itself with `programme_import`).
    Import {
        /// The lab file (.mot, .sto, .mat or .c3d).
        file: PathBuf,
        #[command(flatten)]
        import: ImportArgs,
        #[command(flatten)]
        programme: ProgrammeArgs,
        /// Trial CSV to write (a programme CSV with --programme-time).
        #[arg(long)]
        out: PathBuf,
    },
    /// Time the inner loops and the default fit (build with --release for meaningful numbers):
    /// µs per step of each backend, µs per rapier leg-step alone and batched, stage-1
    /// evaluations/s, ns per fuzzy evaluation, and the default stage-1 fit's wall time.
    Bench {
        /// Scene to time the backends on.
        #[arg(long, default_value = shipped::SCENE)]
        scene: PathBuf,
        /// Truth subject of the default trial (evaluations/s, fit time).
        #[arg(long, default_value = shipped::TRUTH)]
        truth: PathBuf,
        #[command(flatten)]
        leg: LegFiles,
        /// Skip the default fit (about a minute).
        #[arg(long)]
        no_fit: bool,
        /// Also measure the session figures (several minutes): stage 2 on a 90 s, 200 Hz FES
        /// trial, and a session fit with three calibrated validations (and the time its stage 1,
        /// stage 2 and calibrations take), on a session of this truth subject (its muscle
        /// tiring) written to a temporary folder.
        #[arg(long, value_name = "TRUTH", num_args = 0..=1, default_missing_value = shipped::SESSION_TRUTH)]
        sessions: Option<PathBuf>,
        /// Print the figures as JSON.
        #[arg(long)]
        json: bool,
    },
}

#[derive(clap::Args)]
pub struct PipelineArgs {
    /// Output folder.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Truth subject the trials are generated from.
    #[arg(long, default_value = shipped::TRUTH)]
    pub truth: PathBuf,
    /// Subject the fit reads (nominal values, ranges).
    #[arg(long, default_value = shipped::SUBJECT)]
    pub subject: PathBuf,
    #[arg(long, default_value = shipped::URDF)]
    pub urdf: PathBuf,
    /// Stage 1: CMA-ES generations (λ = 20 each) before the Levenberg–Marquardt polish.
    #[arg(long, default_value_t = fesknee::identify::stage1::Optimizer::CmaesLm.default_generations())]
    pub generations: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Also run the papers' stage-2 optimisers at their settings (MOGA grid125 50 × 200, GA
    /// full625 50 × 170; several minutes each).
    #[arg(long)]
    pub papers: bool,
    /// A smoke run with tiny budgets (seconds, not minutes): checks that everything runs and
    /// writes; its models are not fits worth using.
    #[arg(long)]
    pub quick: bool,
}

/// Options every experiment shares.
#[derive(clap::Args)]
pub struct ExperimentArgs {
    /// Truth subject with the reference plant tables (SPEC §4).
    #[arg(long, default_value = shipped::TRUTH)]
    pub subject: PathBuf,
    /// Leg URDF.
    #[arg(long, default_value = shipped::URDF)]
    pub urdf: PathBuf,
    /// Goniometer noise σ (deg).
    #[arg(long, default_value_t = 1.0)]
    pub noise_deg: f64,
    /// Goniometer sampling rate (Hz).
    #[arg(long, default_value_t = 20.0)]
    pub rate: f64,
    /// Seed of the goniometer noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Trial CSV to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Rerun recording of the experiment: 3D leg, true and measured angle, moments, activation.
    #[arg(long)]
    pub record: Option<PathBuf>,
}

#[derive(Subcommand)]
pub enum ExperimentCommand {
    /// A synthetic session (SPEC §4.5): the truth subject's pendulum test, recruitment curve
    /// and FES trials minutes apart, its muscle tiring while stimulated and recovering between
    /// trials; writes each trial, its programme and `session.toml` to --out (a folder).
    Session {
        /// Truth subject with the reference plant and its [active_reference.fatigue] table.
        #[arg(long, default_value = shipped::SESSION_TRUTH)]
        subject: PathBuf,
        /// Leg URDF.
        #[arg(long, default_value = shipped::URDF)]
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
        /// Folder to write the session to.
        #[arg(long)]
        out: PathBuf,
    },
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
pub enum FitCommand {
    /// Stage 1: the five inertia parameters (m1, m2, I1, r1, r2 within the subject's ranges) and
    /// the fuzzy passive model, fitted to a pendulum trial by simulating the leg per evaluation.
    Passive(FitPassiveArgs),
    /// Stage 2: the fuzzy active FES moment (and activation stage), fitted to a stimulated
    /// swinging-leg trial with the stage-1 body and passive model held; writes the complete model.
    Active(FitActiveArgs),
    /// A whole session (TOML: the trials in time order, see `fesknee::formats::session`): stage 1 on its
    /// fitting pendulum test, then stage 2 on every fitting FES trial jointly, each trial
    /// weighted as its own MSE, with the muscle's fatigue and recovery carried through the
    /// session; then every fitting and validation trial predicted and scored.
    Session(FitSessionArgs),
}

#[derive(clap::Args)]
pub struct FitSessionArgs {
    /// Session file (TOML): one [[trial]] per trial in time order, each with kind (pendulum,
    /// fes), role (fit, validate, history), file (any format `import` reads, with import = {
    /// angle, time, … }), programme (a CSV, or the stimulator's log in a .mat file with
    /// programme_import = { time, pulsewidth, current }) and start_s or start_clock (README:
    /// Files, Sessions).
    pub session: PathBuf,
    #[command(flatten)]
    pub leg: LegFiles,
    /// Complete model file (JSON) to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Fit without muscle fatigue (the fitness stays 1), for comparison.
    #[arg(long)]
    pub no_fatigue: bool,
    /// Do not zero each FES trial's sensor on its own rest (by default its offset, as of an IMU
    /// zeroed elsewhere, is the median of its samples before the first pulse minus the model's
    /// rest angle); the leg then starts at that measured rest, read as it is.
    #[arg(long)]
    pub no_offsets: bool,
    /// Fit the knee's dry friction in stage 1 when the session has a pendulum test (as `fit
    /// passive` does by default; a free swing of an FES trial is fitted without: there it
    /// trades with the muscle's moment).
    #[arg(long, value_name = "true|false", default_value_t = true, action = clap::ArgAction::Set)]
    pub friction: bool,
    /// refined (default: a correction of stage 1's passive moment fitted with the muscle on
    /// the fitting FES trials and the pendulum test, or free swing, together; polished again
    /// while it costs that more than 10 % of its stage-1 MSE) or held (stage 1's as it is,
    /// to compare when the fit warns that the refinement costs more).
    #[arg(long, value_enum, default_value = "refined")]
    pub passive: PassiveFit,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Fit the session this many times, the k-th from seed + k − 1 (both stages), and keep
    /// the fit whose fitting trials score best (the mean of their MSEs, each trial as its
    /// own): on some sessions a fit stops in a worse optimum, which its fitting trials show
    /// (README: over noise seeds). Each restart costs a whole fit.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=MAX_RESTARTS))]
    pub restarts: u64,
    /// Print the trials' scores as JSON.
    #[arg(long)]
    pub json: bool,
    /// Rerun recording (.rrd) on one timeline in session seconds: convergence, each scored
    /// trial measured and predicted, the muscle's fitness through the session.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Checkpoint file (JSON) of stage 1's search, saved atomically every generation and
    /// resumed from if it exists: the resumed fit ends exactly as an uninterrupted one. The
    /// later parts keep their own beside it: stage 1's as in `fit passive` (`<stem>.lm.json`,
    /// `<stem>.friction-polish.json`, `<stem>.friction.json`, `<stem>.friction.lm.json`), and
    /// stage 2's polishes (`<stem>.stage2.json`, `<stem>.stage2.fine.json`,
    /// `<stem>.stage2.render.json`, and `<stem>.stage2.pendulum1.json` to `pendulum3` when the
    /// refinement costs the pendulum more than 10 %). With --restarts N each restart keeps
    /// its own (`<stem>.seed-<seed>.json`, its parts beside it), so a resumed fit repeats none
    /// that finished. Default: `<out>.checkpoint.json`, removed with the others when the fit
    /// ends. Ctrl-C saves and stops; run the same command again to resume.
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
}

#[derive(clap::Args)]
pub struct FitActiveArgs {
    /// FES trial CSV (time_s, knee_angle_deg, pulsewidth_us), or a lab file (.mot/.sto,
    /// .mat, .c3d) read with the import options.
    #[arg(long)]
    pub data: PathBuf,
    #[command(flatten)]
    pub import: ImportArgs,
    /// Stage-1 model file (from `fesknee fit passive`).
    #[arg(long)]
    pub model: PathBuf,
    #[command(flatten)]
    pub leg: LegFiles,
    /// Complete model file (JSON) to write.
    #[arg(long)]
    pub out: PathBuf,
    /// The delivered pulsewidth programme (time_s, pulsewidth_us; each value holds until the
    /// next row), as `experiment fes` writes it next to the trial. Default: the trial's
    /// pulsewidth_us column, held between samples.
    #[arg(long)]
    pub stimulation: Option<PathBuf>,
    /// The pendulum trial the stage-1 model was fitted on, which a refined passive model must
    /// keep fitting (default: the stage-1 model's training trial, if the file is there); read
    /// with the same import options as --data. Only with --passive refined.
    #[arg(long)]
    pub pendulum: Option<PathBuf>,
    /// refined (default with lm: a correction of the stage-1 passive moment fitted with the
    /// active model on the FES and pendulum trials together, where the pendulum did not reach)
    /// or held (stage 1's as it is, the papers; default with moga and ga).
    #[arg(long, value_enum)]
    pub passive: Option<PassiveFit>,
    /// Rule base: full625 (default for lm and ga; the only one lm renders) or grid125 (default
    /// for moga).
    #[arg(long, value_enum)]
    pub rules: Option<RuleBase>,
    /// dynamic (default: delay and first-order lag before the fuzzy map, SPEC §3.6) or static
    /// (the papers' map of the pulsewidth now).
    #[arg(long, value_enum, default_value = "dynamic")]
    pub activation: ActivationMode,
    /// lm (default: equation-error start, then Levenberg–Marquardt on the muscle's form
    /// activation × map of angle and velocity (29 genes, and 26 of the passive correction),
    /// first smooth, then as the product-inference fuzzy model that reproduces it),
    /// moga (the papers' MOGA,
    /// 50 × 200, grid125, pruned) or ga (the papers' GA, 50 × 170, full625).
    #[arg(long, value_enum, default_value = "lm")]
    pub optimizer: ActiveOptimizer,
    /// MOGA/GA population (default 50).
    #[arg(long)]
    pub population: Option<usize>,
    /// MOGA/GA generations (200/170), or lm iterations on the smooth muscle form (15).
    #[arg(long)]
    pub generations: Option<usize>,
    /// lm: iterations on the fuzzy model after those on the smooth form (3; 0 to 1000).
    #[arg(long)]
    pub render_iterations: Option<usize>,
    /// lm: ridge ρ pulling each active node moment towards the equation-error start: a 1 Nm
    /// move costs ρ deg² of MSE (8.5e-5).
    #[arg(long)]
    pub ridge: Option<f64>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Rerun recording: convergence, measured vs simulated, pulsewidth, activation, front.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
    /// Checkpoint file (JSON), saved atomically every generation and resumed from if it
    /// exists: the resumed fit ends exactly as an uninterrupted one. lm keeps its later
    /// polishes beside it (`<stem>.fine.json`, `<stem>.render.json`, and `<stem>.pendulum1.json`
    /// to `pendulum3` when the refinement costs the pendulum more than 10 %). Default:
    /// `<out>.checkpoint.json`, removed with the others when the fit ends. Ctrl-C saves and
    /// stops; run the same command again to resume.
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
}

/// How a lab file's columns are read (`import`, and `--data` of `fit`, `validate`, `plot`).
#[derive(clap::Args, Clone, Default)]
pub struct ImportArgs {
    /// The knee angle: a .mot coordinate (default knee_angle_r, else knee_angle_l); a .mat
    /// variable (a vector), VAR:K (column K of matrix VAR) or K (column K of the file's only
    /// matrix; default 2); a .c3d point POINT[:AXIS] (axis X, Y or Z, default X: e.g.
    /// LKneeAngles, whose X is the flexion), at the point rate.
    #[arg(long, visible_alias = "coordinate", help_heading = "Lab files")]
    pub angle: Option<String>,
    /// The knee angle from a .c3d analog channel (a goniometer, a dynamometer's angle), named
    /// by its label, at the analog rate.
    #[arg(long, conflicts_with = "angle", help_heading = "Lab files")]
    pub analog: Option<String>,
    /// The time (s) of a .mat file: a variable, VAR:K or K (default 1).
    #[arg(long, help_heading = "Lab files")]
    pub time: Option<String>,
    /// The pulsewidth (µs) of an FES trial: in a .mat file, named as --angle; in a .c3d file,
    /// an analog channel (read at the angle's samples).
    #[arg(long, help_heading = "Lab files")]
    pub pulsewidth: Option<String>,
    /// What the file's angle is measured from: vertical (0° hanging, ours) or horizontal (0°
    /// with the shank horizontal: θ = q + 90°). .mat and .c3d.
    #[arg(
        long,
        value_enum,
        default_value = "vertical",
        help_heading = "Lab files"
    )]
    pub angle_from: AngleFrom,
    /// The file's angle grows with flexion (ours grows with extension). .mat and .c3d.
    #[arg(long, help_heading = "Lab files")]
    pub flexion_positive: bool,
    /// The file's angle is in radians (default degrees). .mat and .c3d.
    #[arg(long, help_heading = "Lab files")]
    pub radians: bool,
}

impl ImportArgs {
    pub fn options(&self) -> fesknee::formats::import::ImportOptions {
        fesknee::formats::import::ImportOptions {
            angle: self.angle.clone(),
            analog: self.analog.clone(),
            time: self.time.clone(),
            pulsewidth: self.pulsewidth.clone(),
            angle_from: self.angle_from,
            flexion_positive: self.flexion_positive,
            radians: self.radians,
        }
    }
}

/// A stimulator's log in a .mat file, written as a programme CSV by `import`.
#[derive(clap::Args, Clone, Default)]
pub struct ProgrammeArgs {
    /// The log's time (s), on the trial file's clock: a .mat variable, VAR:K or K, named as
    /// --angle. With it, `import` writes the log as a programme CSV (time_s, pulsewidth_us,
    /// on the log's clock), which --stimulation reads beside the trial file; a time that
    /// repeats keeps its later sample, one that goes back is refused.
    #[arg(
        long,
        requires = "programme_pulsewidth",
        conflicts_with_all = ["angle", "analog", "time", "pulsewidth"],
        help_heading = "Stimulator logs"
    )]
    pub programme_time: Option<String>,
    /// The log's pulsewidth (µs, 0–500), named as --angle.
    #[arg(long, requires = "programme_time", help_heading = "Stimulator logs")]
    pub programme_pulsewidth: Option<String>,
    /// The log's current (mA), named as --angle: a pulse counts where it is above 0 (a
    /// channel switched off with its pulsewidth still set delivers nothing).
    #[arg(long, requires = "programme_time", help_heading = "Stimulator logs")]
    pub programme_current: Option<String>,
}

impl ProgrammeArgs {
    /// The log's columns, when it is asked for.
    pub fn columns(&self) -> Option<fesknee::formats::import::LogColumns> {
        Some(fesknee::formats::import::LogColumns {
            time: self.programme_time.clone()?,
            pulsewidth: self.programme_pulsewidth.clone()?,
            current: self.programme_current.clone(),
        })
    }
}

/// The subject a model is fitted for and its leg URDF.
#[derive(clap::Args)]
pub struct LegFiles {
    /// Subject file: nominal values and search ranges (validate: the one the model was fitted with).
    #[arg(long, default_value = shipped::SUBJECT)]
    pub subject: PathBuf,
    /// Leg URDF.
    #[arg(long, default_value = shipped::URDF)]
    pub urdf: PathBuf,
}

#[derive(clap::Args)]
pub struct FitPassiveArgs {
    /// Pendulum trial CSV (time_s, knee_angle_deg), or a lab file (.mot/.sto, .mat, .c3d)
    /// read with the import options.
    #[arg(long)]
    pub data: PathBuf,
    #[command(flatten)]
    pub import: ImportArgs,
    #[command(flatten)]
    pub leg: LegFiles,
    /// Model file (JSON) to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Membership functions: tri (73 fuzzy genes) or gauss (58).
    #[arg(long, value_enum, default_value = "tri")]
    pub mf: MfShape,
    #[arg(long, default_value = "rapier")]
    pub dynamics: Backend,
    /// cmaes-lm (default: CMA-ES from the regular partition at the coarse --search-dt, then
    /// Levenberg–Marquardt at --dt), cmaes (CMA-ES alone at --dt) or ga (the papers' binary GA).
    #[arg(long, value_enum, default_value = "cmaes-lm")]
    pub optimizer: Optimizer,
    /// GA population (default 50) or CMA-ES λ (default 20).
    #[arg(long)]
    pub population: Option<usize>,
    /// GA generations (default 200), CMA-ES generations (cmaes: 1100; cmaes-lm: 250).
    #[arg(long)]
    pub generations: Option<usize>,
    /// cmaes-lm: step of the CMA-ES search (s; default 0.004). Every reported MSE is at --dt.
    #[arg(long)]
    pub search_dt: Option<f64>,
    /// cmaes-lm: Levenberg–Marquardt iterations at most (default 40).
    #[arg(long)]
    pub lm_iterations: Option<usize>,
    /// cmaes-lm: ridge ρ pulling the fuzzy genes towards the regular partition in the polish
    /// (default 0: none).
    #[arg(long)]
    pub ridge: Option<f64>,
    /// Fit the knee's dry friction c (a constant moment against the motion, 0–2 Nm) beside the
    /// fuzzy model (default: true with cmaes-lm, which then polishes c in from 0 at the papers'
    /// fit, never fitting worse than it, then searches and polishes again with c a gene from
    /// the start and keeps the better fit, in about twice the time; false with ga and cmaes,
    /// the papers' genes).
    #[arg(long, value_name = "true|false")]
    pub friction: Option<bool>,
    /// Simulation step (s).
    #[arg(long, default_value_t = 0.001)]
    pub dt: f64,
    /// rapier substeps (1: 0.1° of integration error, a quarter of the cost of 4).
    #[arg(long, default_value_t = 1)]
    pub substeps: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Repeat with seeds seed..seed+N−1 and print the papers' Table 5; the best run is saved.
    #[arg(long, default_value_t = 1)]
    pub runs: u64,
    /// Checkpoint file (JSON), saved atomically every generation and resumed from if it
    /// exists: the resumed fit ends exactly as an uninterrupted one. With cmaes-lm the polish
    /// keeps its own beside it (`<stem>.lm.json`), and with the friction its later parts too
    /// (`<stem>.friction-polish.json`, `<stem>.friction.json`, `<stem>.friction.lm.json`).
    /// With --runs N each run keeps its own (`<stem>.seed-<seed>.json`, its parts beside it),
    /// so a resumed fit repeats none that finished. Default: `<out>.checkpoint.json`, removed
    /// with the others when the fit ends. Ctrl-C saves and stops; run the same command again
    /// to resume.
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Rerun recording: convergence, measured vs simulated, membership functions, surface.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Subcommand)]
pub enum FisCommand {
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
pub enum Part {
    Passive,
    Active,
}

#[derive(clap::Args)]
pub struct ControlArgs {
    /// Complete model file (from `fesknee fit active`): the design side (tuning, feedforward).
    #[arg(long)]
    pub model: PathBuf,
    /// Run on the model itself (the default without --truth).
    #[arg(long, value_enum, conflicts_with = "truth")]
    pub plant: Option<PlantArg>,
    /// Run on this truth subject's reference plant instead of the model.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// pid (filtered derivative, anti-windup), fuzzy (fuzzy PD on the Mamdani engine) or ffpid
    /// (inverse-model feedforward from --model plus PID feedback).
    #[arg(long, value_enum, default_value = "pid")]
    pub controller: ControllerKind,
    /// step:DEG (from rest), sine:HZ:LOW:HIGH, chirp:F0:F1:LOW:HIGH (F0 → F1 over --duration)
    /// or hold:DEG.
    #[arg(long, default_value = "step:45")]
    pub task: String,
    /// The controller's gains (JSON; pid/ffpid: kp, ki, kd, derivative_tau_s, bias_us;
    /// fuzzy: s_error, s_rate, s_output_us, bias_us, derivative_tau_s); built-in defaults if
    /// absent. With --tune: where the tuned gains are written.
    #[arg(long)]
    pub gains: Option<PathBuf>,
    /// Tune the gains first, on the model (never on --truth): CMA-ES minimising the task's
    /// RMS (a step's: plus 0.5 per % of overshoot beyond 5 % and 4 per s of settling beyond
    /// 1.5 s), from the built-in (or --gains) values, seeded; then run the tuned gains.
    #[arg(long)]
    pub tune: bool,
    /// Muscle fatigue in the truth plant (SPEC §4.2): the truth file's [active_reference.fatigue]
    /// or the built-in one. Needs --truth.
    #[arg(long, requires = "truth")]
    pub fatigue: bool,
    /// The plant's muscle fitness at the start (0.05–1; 1: fresh). A truth plant's stays at 1
    /// without --fatigue.
    #[arg(long, default_value_t = 1.0)]
    pub plant_fitness: f64,
    /// The goniometer reads the plant's angle plus this offset (deg, ±15: a sensor zeroed
    /// elsewhere).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub sensor_offset: f64,
    /// Calibrate first: an open-loop probe of this many seconds (8–600) stimulates the plant,
    /// its readings fit the model's muscle fitness and the sensor offset, and the controller
    /// starts from them (the feedforward from the fitness, every controller reading the
    /// goniometer less the offset). The task's --duration and scores follow the probe.
    #[arg(long)]
    pub calibrate: Option<f64>,
    /// The probe's programme (CSV time_s, pulsewidth_us); default: 1 s of rest, then the
    /// default training's trapezoids (200, 250, 300, 250 µs; 7 s each) as many as fit, then rest.
    #[arg(long, requires = "calibrate")]
    pub probe: Option<PathBuf>,
    /// Seconds to run (1 ms steps, pulses at 25 Hz).
    #[arg(long, default_value_t = 10.0)]
    pub duration: f64,
    /// Goniometer noise σ (deg).
    #[arg(long, default_value_t = 1.0)]
    pub noise_deg: f64,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The leg; the subject is the one the model was fitted for (--calibrate fits on it).
    #[command(flatten)]
    pub files: LegFiles,
    /// The run at the pulses as CSV (time_s, reference_deg, measured_deg, angle_deg,
    /// pulsewidth_us, activation).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Rerun recording: reference, measured and true angle, pulsewidth, activation, the leg.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Print the scores as JSON (with --calibrate: `{"score": …, "calibration": …}`).
    #[arg(long)]
    pub json: bool,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum PlantArg {
    Model,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum ExportFormat {
    /// OpenSim motion file.
    Mot,
}

/// An error line in the CLI's words: the library names fit settings, import options,
/// experiment settings and a control task by their fields (`population`, ``option `angle` ``,
/// `rate_hz`, ``task `…` ``); the CLI names them by the flags that set them.
pub fn in_cli_words(e: &anyhow::Error, mut line: String) -> String {
    use fesknee::model::SettingError;
    for setting in e.chain().filter_map(|c| c.downcast_ref::<SettingError>()) {
        let flag = SettingError {
            setting: setting_flag(setting.setting),
            ..setting.clone()
        };
        line = line.replace(&setting.to_string(), &flag.to_string());
    }
    if e.chain()
        .any(|c| c.is::<fesknee::formats::import::ImportError>())
    {
        line = import_in_cli_words(&line);
    }
    if e.chain().any(|c| {
        c.is::<fesknee::apps::experiment::ExperimentError>()
            || c.is::<fesknee::control::TaskError>()
    }) {
        line = experiment_in_cli_words(&line);
    }
    line
}

/// The flag of a fit setting (`population` → `--population`).
fn setting_flag(setting: &'static str) -> &'static str {
    match setting {
        "dt_s" => "--dt",
        "search_dt_s" => "--search-dt",
        "substeps" => "--substeps",
        "population" => "--population",
        "generations" => "--generations",
        "ridge" => "--ridge",
        "render_iterations" => "--render-iterations",
        "rule_base" => "--rules",
        "passive" => "--passive",
        other => other,
    }
}

/// An experiment's or a control task's error with its settings named by their flags
/// (`rate_hz must` → `--rate must`, `` task `…` `` → `` --task `…` ``).
fn experiment_in_cli_words(line: &str) -> String {
    [
        ("release_deg must", "--release-deg must"),
        ("duration_s must", "--duration must"),
        ("rate_hz must", "--rate must"),
        ("noise_deg must", "--noise-deg must"),
        ("task `", "--task `"),
    ]
    .iter()
    .fold(line.to_string(), |l, (field, flag)| l.replace(field, flag))
}

/// A lab-file import error with its options named by their flags (``option `angle_from` `` →
/// `--angle-from`): the library names them by their `ImportOptions` fields.
fn import_in_cli_words(line: &str) -> String {
    [
        ("angle_from", "--angle-from"),
        ("flexion_positive", "--flexion-positive"),
        ("radians", "--radians"),
        ("analog", "--analog"),
        ("pulsewidth", "--pulsewidth"),
        ("time", "--time"),
        ("angle", "--angle"),
    ]
    .iter()
    .fold(line.to_string(), |l, (field, flag)| {
        l.replace(&format!("option `{field}`"), flag)
    })
}
