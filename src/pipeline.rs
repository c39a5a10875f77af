//! The main job on built-in defaults (stage 1 of the papers' method, end to end): generate the
//! default subject's pendulum trials (training 70°, validation 55°), fit inertia and the fuzzy
//! passive model, validate, and write trials, model, report and recordings to one folder.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};

use crate::engine::LegModel;
use crate::experiment::{Goniometer, Pendulum};
use crate::identify::stage1::{self, Candidate, PassiveProblem, Stage1Fit, Stage1Settings};
use crate::identify::validate::{Validation, validate_passive};
use crate::identify::{PassiveEvaluator, TrialSeries};
use crate::optim::Observer;
use crate::sim::Trajectory;
use crate::subject::{BodyParams, Subject};
use crate::trial::Trial;

/// Inputs of the pipeline.
#[derive(Debug, Clone)]
pub struct Stage1Pipeline {
    pub out: PathBuf,
    /// The synthetic truth the trials are generated from.
    pub truth: PathBuf,
    /// What the fit reads: nominal values and ranges.
    pub subject: PathBuf,
    pub urdf: PathBuf,
    pub train_release_deg: f64,
    pub validation_release_deg: f64,
    pub noise_deg: f64,
    pub settings: Stage1Settings,
}

/// What the pipeline found.
#[derive(Debug, Clone)]
pub struct Stage1Report {
    pub truth: BodyParams,
    pub fit: Stage1Fit,
    pub candidate: Candidate,
    pub validation: Validation,
    pub seconds: f64,
    pub markdown: String,
}

/// A pendulum trial of the truth subject; returns the true trajectory and the measurement.
fn pendulum(
    truth: &Subject,
    leg: &LegModel,
    release_deg: f64,
    noise_deg: f64,
    seed: u64,
) -> Result<(Trajectory, Trial)> {
    let traj = Pendulum {
        release_deg,
        duration_s: 12.0,
    }
    .simulate(truth, leg)?;
    let mut trial = Goniometer {
        noise_deg,
        seed,
        ..Default::default()
    }
    .measure(&traj, false);
    trial.comments.insert(0, "protocol=pendulum".into());
    trial.set_meta("subject", &truth.name);
    trial.set_meta("release_deg", release_deg);
    Ok((traj, trial))
}

impl Stage1Pipeline {
    pub fn run(&self, observer: &mut dyn Observer) -> Result<Stage1Report> {
        let started = std::time::Instant::now();
        std::fs::create_dir_all(&self.out)
            .with_context(|| format!("creating {}", self.out.display()))?;
        let truth = Subject::load(&self.truth)?;
        let subject = Subject::load(&self.subject)?;
        let leg = LegModel::load(&self.urdf)?;
        let seed = self.settings.seed;
        let (train_traj, train) =
            pendulum(&truth, &leg, self.train_release_deg, self.noise_deg, seed)?;
        let (valid_traj, valid) = pendulum(
            &truth,
            &leg,
            self.validation_release_deg,
            self.noise_deg,
            seed + 1000,
        )?;
        let train_path = self.out.join("pendulum-train.csv");
        train.save(&train_path)?;
        valid.save(&self.out.join("pendulum-validation.csv"))?;

        let stepping = self.settings.stepping();
        let problem = PassiveProblem::new(
            TrialSeries::of(&train),
            &subject,
            leg.clone(),
            self.settings.shape,
            self.settings.dynamics,
            stepping,
        );
        let (candidate, outcome) = stage1::fit(&problem, &subject, &self.settings, None, observer)?;
        let fit = Stage1Fit {
            settings: self.settings.clone(),
            data: train_path.display().to_string(),
            mse: outcome.best_f,
            release_deg: candidate.release_deg,
            evaluations: outcome.evaluations,
            history: outcome.history,
        };
        fit.clone()
            .model(&subject, &candidate)
            .save(&self.out.join("passive.json"))?;

        let evaluator = PassiveEvaluator::new(
            TrialSeries::of(&valid),
            &subject,
            leg,
            self.settings.dynamics,
            stepping,
        );
        let validation = validate_passive(&evaluator, &candidate.body, &candidate.passive)
            .context("the fitted model does not simulate the validation trial")?;
        let seconds = started.elapsed().as_secs_f64();
        let truth_body = truth.body();
        let markdown = report(
            &truth_body,
            &subject.body(),
            &fit,
            &candidate,
            &validation,
            seconds,
        );
        std::fs::write(self.out.join("report.md"), &markdown)?;
        #[cfg(feature = "record")]
        {
            let predicted = problem
                .evaluator
                .predict(&candidate.body, &candidate.passive, candidate.release_deg)
                .context("best model")?;
            record(
                &self.out,
                &truth,
                &fit,
                &problem.evaluator.trial,
                &predicted,
                &candidate,
                [
                    (&train_traj, &train, "train"),
                    (&valid_traj, &valid, "validation"),
                ],
            )?;
        }
        #[cfg(not(feature = "record"))]
        let _ = (&train_traj, &valid_traj);
        Ok(Stage1Report {
            truth: truth_body,
            fit,
            candidate,
            validation,
            seconds,
            markdown,
        })
    }
}

#[cfg(feature = "record")]
fn record(
    out: &std::path::Path,
    truth: &Subject,
    fit: &Stage1Fit,
    trial: &TrialSeries,
    predicted: &[f64],
    c: &Candidate,
    experiments: [(&Trajectory, &Trial, &str); 2],
) -> Result<()> {
    use crate::record::Recorder;
    let rec = Recorder::create(&out.join("fit.rrd"))?;
    rec.stage1_fit(&fit.history, trial, predicted, &c.passive)?;
    rec.finish()?;
    for (traj, trial, name) in experiments {
        let rec = Recorder::create(&out.join(format!("pendulum-{name}.rrd")))?;
        rec.leg_geometry(&crate::dynamics::LegGeometry::of(truth))?;
        rec.trajectory(traj, 100.0)?;
        rec.trial("measured", trial)?;
        rec.finish()?;
    }
    Ok(())
}

/// The markdown report: truth vs identified, the identifiable combinations, MSEs.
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
        "Optimiser {:?} (population/λ {}, {} generations, seed {}), {:?} dynamics at dt {} s with {} substep(s), {:?} membership functions; {} evaluations, {:.0} s wall time.\n",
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
        v.release_deg, v.mse, v.max_error_deg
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
