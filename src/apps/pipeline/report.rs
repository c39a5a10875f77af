//! The pipeline's report: stage 1's and stage 2's tables, the session's scores, the figures
//! (`out/figures/*.svg`) and the recordings (`.rrd`).

use std::fmt::Write as _;
use std::path::Path;

use super::{ActiveReport, PipelineError, Result, stage2_label};
use crate::formats::stimulation::PulseTrain;
use crate::formats::trial::Trial;
use crate::identify::TrialSeries;
use crate::identify::stage1::{Candidate, Stage1Fit};
#[cfg(feature = "record")]
use crate::identify::stage2::ActiveProblem;
use crate::identify::stage2::Stage2Result;
use crate::identify::validate::Validation;
use crate::model::subject::BodyParams;
#[cfg(feature = "record")]
use crate::model::subject::Subject;

/// The report's session section: `model.json` on each scored trial of `session.toml`.
pub(super) fn session_report(scores: &[crate::identify::session::TrialScore]) -> String {
    let mut s = String::from(
        "\n## The session\n\n`model.json` on each trial of `session.toml`, read back from its file as `fesknee fit session` reads a lab's session, as `fit session --no-offsets` scores it (the sensor read as it is, as `model.json` was fitted; each FES trial from its own measured rest, the median of its samples before the first pulse, not the model's rest; the default subject's muscle does not tire). `fesknee fit session session.toml` fits them jointly, each trial weighted as its own MSE.\n\n| trial | role | sensor offset (°) | MSE (deg²) | noise floor (deg²) | max error (°) |\n|---|---|---|---|---|---|\n",
    );
    for t in scores {
        s.push_str(&format!(
            "| {} | {:?} | {} | {:.4} | {} | {:.2} |\n",
            t.name,
            t.role,
            t.offset_deg.map_or("–".into(), |o| format!("{o:+.2}")),
            t.mse,
            t.noise_floor
                .map_or("–".into(), crate::identify::noise_floor::text),
            t.max_error_deg
        ));
    }
    s
}

/// Stage 2's table: every fit's training and validation MSE, rules and time.
pub(super) fn active_report(rows: &[ActiveReport]) -> String {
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
pub(super) fn record(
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
pub(super) struct Figures<'a> {
    /// Training and validation pendulum trials with the stage-1 model's prediction.
    pub(super) pendulum: [(&'a Trial, &'a [f64]); 2],
    /// Training and validation FES trials with the complete model's prediction.
    pub(super) fes: Option<[(&'a Trial, &'a [f64], &'a PulseTrain); 2]>,
    pub(super) stage1: &'a Stage1Fit,
    pub(super) passive: &'a crate::model::moments::fuzzy::PassiveModel,
    pub(super) complete: Option<&'a Stage2Result>,
    /// The first Pareto front of the stage-2 fits (MOGA).
    pub(super) front: Option<&'a [[f64; 2]]>,
}

impl Figures<'_> {
    /// Writes the figures to `out/figures/` and returns the report's section embedding them.
    pub(super) fn write(&self, out: &Path) -> Result<String> {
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
pub(super) fn report(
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
    if let Some(f) = c.friction {
        let _ = writeln!(
            s,
            "\nThe knee's dry friction (beyond the papers; the model's `passive_friction`, a moment \
−c tanh(θ̇/ε) against the motion): c = {:.3} Nm.",
            f.coulomb_nm
        );
    }
    s
}
