//! The command line end to end on small inputs.

use std::path::PathBuf;
use std::process::Command;

use crate::common::complete_model;

use fesknee::model::ModelFile;
use fesknee::model::moments::fuzzy::{MfShape, PassiveModel};

fn fesknee(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_fesknee"))
        .args(args)
        .output()
        .unwrap()
}

/// `fesknee args` run in `dir`.
fn fesknee_in(dir: &std::path::Path, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_fesknee"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap()
}

/// A new empty folder: no `scenes/` or `urdf/` under it.
fn empty_folder(name: &str) -> PathBuf {
    let dir = tmp(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A two-generation stage-1 fit on the rigid body of the trial in `data` (its `--data` and
/// import options), written to `model`; the run must succeed.
fn quick_passive_fit(model: &std::path::Path, data: &[&str]) {
    let mut args = vec![
        "fit",
        "passive",
        "--out",
        model.to_str().unwrap(),
        "--dynamics",
        "rigid",
        "--optimizer",
        "cmaes",
        "--generations",
        "2",
        "--dt",
        "0.002",
    ];
    args.extend(data);
    let out = fesknee(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fesknee-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn fis_export_eval_show() {
    let model = ModelFile {
        subject: "S1".into(),
        passive: Some(PassiveModel::regular(MfShape::Tri, 0.01, 0.005, 10.0, 1.0)),
        ..Default::default()
    };
    let json = tmp("model.json");
    model.save(&json).unwrap();
    let fis = tmp("passive.fis");
    let out = fesknee(&[
        "fis",
        "export",
        json.to_str().unwrap(),
        "--out",
        fis.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&fis).unwrap();
    assert!(text.starts_with("[System]\nName='passive'\nType='mamdani'"));
    // In physical units: 25° and 0 deg/s give −2.5 Nm (hand computation in tests/fuzzy.rs).
    let cases = tmp("cases.csv");
    std::fs::write(&cases, "angle,velocity\n25,0\n-25,0\n0,0\n").unwrap();
    let out = fesknee(&[
        "fis",
        "eval",
        fis.to_str().unwrap(),
        "--inputs",
        cases.to_str().unwrap(),
        "--exact",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let values: Vec<f64> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.parse().unwrap())
        .collect();
    assert_eq!(values.len(), 3);
    assert!(
        (values[0] + 2.5).abs() < 1e-9 && (values[1] - 2.5).abs() < 1e-9 && values[2].abs() < 1e-9,
        "{values:?}"
    );
    let out = fesknee(&["fis", "show", fis.to_str().unwrap()]);
    let table = String::from_utf8(out.stdout).unwrap();
    assert!(
        table.contains("(1.00) PB") && table.contains("angle\\velocity"),
        "{table}"
    );
    // A bad case file names file and line.
    std::fs::write(&cases, "angle,velocity\n25,abc\n").unwrap();
    let out = fesknee(&[
        "fis",
        "eval",
        fis.to_str().unwrap(),
        "--inputs",
        cases.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("cases.csv:2") && err.contains("velocity"),
        "{err}"
    );
}

#[test]
fn simulate_writes_a_trial_at_the_requested_rate() {
    let csv = tmp("swing.csv");
    let out = fesknee(&[
        "simulate",
        "scenes/pendulum.toml",
        "--dynamics",
        "rigid",
        "--rate",
        "20",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let trial = fesknee::formats::trial::Trial::load(&csv).unwrap();
    assert_eq!(trial.len(), 201);
    assert_eq!(trial.knee_angle_deg[0], 70.0);
    assert!((trial.time_s[200] - 10.0).abs() < 1e-9);
    assert_eq!(trial.meta("dynamics"), Some("rigid"));
    let out = fesknee(&["simulate", "scenes/no-such-scene.toml"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no-such-scene.toml"));
}

#[test]
fn fit_validate_and_export_a_passive_model_on_a_tiny_budget() {
    // A short noisy pendulum trial, fitted with the rigid-body dynamics for speed.
    let trial = tmp("short.csv");
    let out = fesknee(&[
        "experiment",
        "pendulum",
        "--duration",
        "4",
        "--seed",
        "5",
        "--out",
        trial.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let model = tmp("fit.json");
    let rrd = tmp("fit.rrd");
    let mut args = vec![
        "fit",
        "passive",
        "--data",
        trial.to_str().unwrap(),
        "--out",
        model.to_str().unwrap(),
        "--dynamics",
        "rigid",
        "--optimizer",
        "cmaes",
        "--generations",
        "3",
        "--runs",
        "2",
        "--dt",
        "0.002",
    ];
    let unrecorded = args.len();
    if cfg!(feature = "record") {
        args.extend(["--record", rrd.to_str().unwrap()]);
    }
    let out = fesknee(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = String::from_utf8(out.stdout).unwrap();
    assert!(
        table.contains("| **mean** |") && table.contains("| **SD** |"),
        "{table}"
    );
    let file = fesknee::model::ModelFile::load(&model).unwrap();
    let fit = file.stage1.as_ref().unwrap();
    assert_eq!(fit.evaluations, 1 + 3 * 20);
    assert!(fit.mse.is_finite() && file.body.is_some());
    #[cfg(feature = "record")]
    assert!(std::fs::metadata(&rrd).unwrap().len() > 0);
    let out = fesknee(&[
        "validate",
        "--model",
        model.to_str().unwrap(),
        "--data",
        trial.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // On its own training trial the validation MSE is the fit's, up to the re-searched release.
    assert!(
        v["mse"].as_f64().unwrap() <= fit.mse + 1e-9,
        "{v} vs {}",
        fit.mse
    );
    let fis = tmp("fit.fis");
    assert!(
        fesknee(&[
            "fis",
            "export",
            model.to_str().unwrap(),
            "--out",
            fis.to_str().unwrap()
        ])
        .status
        .success()
    );
    // One figure of the model on its trial.
    let svg = tmp("fit.svg");
    let out = fesknee(&[
        "plot",
        model.to_str().unwrap(),
        "--data",
        trial.to_str().unwrap(),
        "--out",
        svg.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (w, h) = fesknee::apps::figures::SIZE;
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with(&format!(r#"<svg width="{w}" height="{h}""#)));
    assert!(text.contains("measured") && text.contains("residual"));
    // Titled by the files' names, as a paper's figure: no temporary directory in it.
    assert!(text.contains("fit.json on short.csv: MSE"), "{text}");
    assert!(!text.contains(&*std::env::temp_dir().to_string_lossy()));
    // Several runs keep one checkpoint each: by default beside the model file, removed when
    // the fit ends; given with --checkpoint, kept.
    assert!(files_from(model.parent().unwrap(), "fit.json.checkpoint").is_empty());
    let ck = tmp("runs-ck").join("ck.json");
    std::fs::create_dir_all(ck.parent().unwrap()).unwrap();
    args.truncate(unrecorded);
    args.extend(["--checkpoint", ck.to_str().unwrap()]);
    let out = fesknee(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        files_from(ck.parent().unwrap(), "ck"),
        ["ck.seed-1.json", "ck.seed-2.json"]
    );
}

#[test]
fn a_pipeline_whose_truth_file_is_missing_stops_with_a_typed_error_naming_it() {
    use fesknee::apps::pipeline::{Pipeline, PipelineError, Plan};
    let missing = tmp("no-such-truth.toml");
    let pipeline = Pipeline::planned(
        tmp("pipeline-missing-truth"),
        (
            missing.clone(),
            "scenes/subjects/s1.toml".into(),
            "urdf/leg.urdf".into(),
        ),
        Plan {
            generations: 1,
            seed: 1,
            quick: true,
            papers: false,
        },
    );
    let err = pipeline
        .run(&mut |_, _| {
            Box::new(|_: &fesknee::optim::GenerationStats| {}) as Box<dyn fesknee::optim::Observer>
        })
        .map(|_| ())
        .unwrap_err();
    assert!(matches!(err, PipelineError::Subject(_)), "{err:?}");
    assert!(err.to_string().contains(missing.to_str().unwrap()), "{err}");
}

/// Run in a folder without the repository's files, as after `cargo install`: its default
/// subject, truth and URDF are the copies built in.
#[test]
fn pipeline_writes_everything_to_one_folder() {
    let dir = tmp("pipeline");
    let out = fesknee_in(
        &empty_folder("pipeline-cwd"),
        &["pipeline", "--out", dir.to_str().unwrap(), "--quick"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in [
        "pendulum-train.csv",
        "pendulum-validation.csv",
        "fes-train.csv",
        "fes-train-programme.csv",
        "fes-validation.csv",
        "fes-validation-programme.csv",
        "passive.json",
        "model.json",
        "report.md",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }
    #[cfg(feature = "record")]
    for f in [
        "fit.rrd",
        "fit-active.rrd",
        "pendulum-train.rrd",
        "pendulum-validation.rrd",
        "fes-train.rrd",
        "fes-validation.rrd",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }
    // The complete model carries all four parts, each fit's record and a finite MSE.
    let model = fesknee::model::ModelFile::load(&dir.join("model.json")).unwrap();
    assert!(model.body.is_some() && model.passive.is_some() && model.active.is_some());
    assert!(model.activation.is_some());
    assert!(
        model.passive_correction.is_some(),
        "stage 2 refines by default"
    );
    assert!(model.stage2.as_ref().is_some_and(|f| f.mse.is_finite()));
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(
        report.contains("| validation") && report.contains("I_k") && report.contains("Stage 2"),
        "{report}"
    );
    // Every figure the report embeds is an SVG of the figures' size with lines in it.
    let figures: Vec<&str> = report
        .split("](figures/")
        .skip(1)
        .map(|rest| &rest[..rest.find(')').unwrap()])
        .collect();
    assert_eq!(
        figures,
        [
            "pendulum-train.svg",
            "pendulum-validation.svg",
            "fes-train.svg",
            "fes-validation.svg",
            "convergence.svg",
            "passive.svg",
            "passive-correction.svg",
            "active.svg"
        ]
    );
    let (w, h) = fesknee::apps::figures::SIZE;
    for f in figures {
        let svg = std::fs::read_to_string(dir.join("figures").join(f)).unwrap();
        assert!(
            svg.starts_with(&format!(
                r#"<svg width="{w}" height="{h}" viewBox="0 0 {w} {h}""#
            )),
            "{f}"
        );
        assert!(svg.trim_end().ends_with("</svg>"), "{f}");
        // Data lines: polylines of many points (the grid's are two-point lines).
        let long = svg
            .split("<polyline")
            .skip(1)
            .filter(|p| {
                p.split("points=\"")
                    .nth(1)
                    .is_some_and(|pts| pts.split('"').next().unwrap().split(' ').count() >= 3)
            })
            .count();
        assert!(long >= 2, "{f}: {long} data lines");
        assert!(!svg.contains("NaN"), "{f}");
    }
}

#[test]
fn absurd_fit_settings_are_refused_before_the_first_evaluation() {
    let trial = tmp("settings.csv");
    let out = fesknee(&[
        "experiment",
        "pendulum",
        "--duration",
        "2",
        "--out",
        trial.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    for (option, value) in [
        ("--dt", "0"),
        ("--dt", "1"),
        ("--search-dt", "0.5"),
        ("--population", "0"),
        ("--generations", "0"),
    ] {
        let model = tmp("never.json");
        let out = fesknee(&[
            "fit",
            "passive",
            "--data",
            trial.to_str().unwrap(),
            "--out",
            model.to_str().unwrap(),
            option,
            value,
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{option} {value} was accepted");
        assert!(err.contains(option) && !err.contains("panicked"), "{err}");
        assert!(!model.exists());
    }
}

#[test]
fn control_runs_each_controller_and_names_a_bad_gains_file() {
    let model = tmp("control-model.json");
    complete_model().save(&model).unwrap();
    let model = model.to_str().unwrap();
    for controller in ["pid", "fuzzy", "ffpid"] {
        let out = fesknee(&[
            "control",
            "--model",
            model,
            "--controller",
            controller,
            "--task",
            "chirp:0.13:0.4:20:60",
            "--duration",
            "3",
            "--json",
        ]);
        assert!(
            out.status.success(),
            "{controller}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let score: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert!(score["rms_deg"].as_f64().unwrap().is_finite(), "{score}");
        assert!(score["lag_s"].as_f64().is_some(), "{score}");
    }
    // A PID gains file given to the fuzzy controller: the file, the controller and the field.
    let gains = tmp("pid-gains.json");
    std::fs::write(
        &gains,
        r#"{"kp":1,"ki":2,"kd":0.5,"derivative_tau_s":0.1,"bias_us":150}"#,
    )
    .unwrap();
    let out = fesknee(&[
        "control",
        "--model",
        model,
        "--controller",
        "fuzzy",
        "--gains",
        gains.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("pid-gains.json: not fuzzy gains: unknown field `kp`"),
        "{err}"
    );
    // Fatigue lives in a truth plant.
    let out = fesknee(&["control", "--model", model, "--fatigue"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--truth"));
    // Calibration's options, each named with its range.
    for (args, want) in [
        (
            vec!["--calibrate", "0.5"],
            "--calibrate must be in [1, 600] s, got 0.5",
        ),
        (
            vec!["--calibrate", "5"],
            "the built-in probe needs at least 8 s",
        ),
        (
            vec!["--plant-fitness", "1.2"],
            "--plant-fitness must be in [0.05, 1], got 1.2",
        ),
        (
            vec!["--sensor-offset", "-20"],
            "--sensor-offset must be in [-15, 15]°, got -20",
        ),
        (
            vec![
                "--truth",
                "scenes/subjects/s1-truth.toml",
                "--plant-fitness",
                "0.5",
            ],
            "--plant-fitness needs --fatigue on a truth plant",
        ),
    ] {
        let mut all = vec!["control", "--model", model];
        all.extend(&args);
        let out = fesknee(&all);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
    // A calibrated run reports what the probe found beside the scores.
    let out = fesknee(&[
        "control",
        "--model",
        model,
        "--controller",
        "ffpid",
        "--plant-fitness",
        "0.8",
        "--calibrate",
        "8",
        "--task",
        "hold:40",
        "--duration",
        "2",
        "--noise-deg",
        "0",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let fitness = json["calibration"]["fitness"].as_f64().unwrap();
    assert!((fitness - 0.8).abs() < 0.02, "{json}");
    assert!(json["score"]["rms_deg"].as_f64().unwrap().is_finite());
}

#[test]
fn a_subject_with_a_0_36_m_shank_fits_and_validates_without_touching_the_urdf() {
    // The default truth and subject files with a 0.36 m shank (the URDF is drawn at 0.4256 m).
    let short = |from: &str, to: &str| {
        let text = std::fs::read_to_string(from)
            .unwrap()
            .replace("shank_length_m = 0.4256", "shank_length_m = 0.36");
        assert!(text.contains("shank_length_m = 0.36"));
        let path = tmp(to);
        std::fs::write(&path, text).unwrap();
        path
    };
    let truth = short("scenes/subjects/s1-truth.toml", "truth-036.toml");
    let subject = short("scenes/subjects/s1.toml", "s1-036.toml");
    let trial = tmp("pendulum-036.csv");
    let run = |args: &[&str]| {
        let out = fesknee(args);
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };
    run(&[
        "experiment",
        "pendulum",
        "--subject",
        truth.to_str().unwrap(),
        "--duration",
        "4",
        "--out",
        trial.to_str().unwrap(),
    ]);
    let model = tmp("fit-036.json");
    run(&[
        "fit",
        "passive",
        "--data",
        trial.to_str().unwrap(),
        "--subject",
        subject.to_str().unwrap(),
        "--out",
        model.to_str().unwrap(),
        "--optimizer",
        "cmaes",
        "--generations",
        "2",
        "--dt",
        "0.002",
    ]);
    let file = ModelFile::load(&model).unwrap();
    assert_eq!(file.segments.as_ref().unwrap().shank_length_m, 0.36);
    assert_eq!(file.body.unwrap().q2, 0.36);
    let report = run(&[
        "validate",
        "--model",
        model.to_str().unwrap(),
        "--data",
        trial.to_str().unwrap(),
        "--subject",
        subject.to_str().unwrap(),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&report).unwrap();
    assert!(v["mse"].as_f64().unwrap().is_finite(), "{v}");
}

#[test]
fn export_writes_a_motion_file_opensim_reads_as_the_knee_coordinate() {
    let model = tmp("export-model.json");
    complete_model().save(&model).unwrap();
    let mot = tmp("export.mot");
    let out = fesknee(&[
        "export",
        "--model",
        model.to_str().unwrap(),
        "--duration",
        "2",
        "--rate",
        "50",
        "--out",
        mot.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // From the model's own rest (no stimulation in the first second of the training
    // programme), knee_angle_r = θ − 90° (flexion negative), read back by `import`.
    let leg = fesknee::engine::LegModel::load(std::path::Path::new("urdf/leg.urdf")).unwrap();
    let rest =
        fesknee::control::model_plant(&complete_model(), &leg, fesknee::sim::truth::STEPPING)
            .unwrap()
            .rest_deg;
    let text = std::fs::read_to_string(&mot).unwrap();
    assert!(text.contains("nRows=101") && text.contains("time\tknee_angle_r"));
    let trial = fesknee::formats::import::load_mot(&mot, None).unwrap();
    assert_eq!(trial.len(), 101);
    // (Rapier holds the angle in f32.)
    assert!(
        (trial.knee_angle_deg[0] - rest).abs() < 1e-6,
        "{} vs {rest}",
        trial.knee_angle_deg[0]
    );
    assert!((trial.knee_angle_deg[49] - rest).abs() < 0.01);
    // Only OpenSim's format is offered.
    let out = fesknee(&[
        "export",
        "--model",
        model.to_str().unwrap(),
        "--format",
        "c3d",
        "--out",
        mot.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
}

#[test]
fn a_mat_pendulum_measured_from_the_horizontal_fits_and_validates_directly() {
    use crate::import::mat5;
    // A pendulum trial, saved as MATLAB would: [time, q] with q from the horizontal.
    let csv = tmp("mat-source.csv");
    let out = fesknee(&[
        "experiment",
        "pendulum",
        "--duration",
        "3",
        "--seed",
        "8",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let trial = fesknee::formats::trial::Trial::load(&csv).unwrap();
    let values: Vec<f64> = trial
        .time_s
        .iter()
        .copied()
        .chain(trial.knee_angle_deg.iter().map(|a| a - 90.0))
        .collect();
    let mat = tmp("pendulum.mat");
    std::fs::write(
        &mat,
        mat5::file(&[mat5::double("pendulum", trial.len(), 2, &values)]),
    )
    .unwrap();
    let model = tmp("mat-fit.json");
    let from_mat = [
        "--data",
        mat.to_str().unwrap(),
        "--angle-from",
        "horizontal",
    ];
    quick_passive_fit(&model, &from_mat);
    let validate = |data: &[&str]| -> serde_json::Value {
        let mut args = vec!["validate", "--model", model.to_str().unwrap(), "--json"];
        args.extend(data);
        let out = fesknee(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    // The .mat and the CSV are the same samples: the same validation, to rounding of q ± 90°.
    let (m, c) = (
        validate(&from_mat),
        validate(&["--data", csv.to_str().unwrap()]),
    );
    // Both with the trial's noise floor: the experiment's goniometer noise, σ = 1° (61
    // samples: within half of σ²).
    let floor = |v: &serde_json::Value| v["noise_floor"].as_f64().unwrap();
    assert!((floor(&m) - floor(&c)).abs() < 1e-6, "{m} vs {c}");
    assert!((floor(&c) - 1.0).abs() < 0.5, "noise floor {}", floor(&c));
    let (m, c) = (m["mse"].as_f64().unwrap(), c["mse"].as_f64().unwrap());
    assert!(
        m.is_finite() && (m - c).abs() <= 1e-9 * c.max(1.0),
        "{m} vs {c}"
    );
    // `import` writes the same trial, with where it came from.
    let out_csv = tmp("imported.csv");
    let out = fesknee(&[
        "import",
        mat.to_str().unwrap(),
        "--angle-from",
        "horizontal",
        "--out",
        out_csv.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let imported = fesknee::formats::trial::Trial::load(&out_csv).unwrap();
    assert_eq!(imported.meta("angle"), Some("pendulum:2"));
    assert_eq!(imported.meta("angle_from"), Some("horizontal"));
    for (a, b) in imported.knee_angle_deg.iter().zip(&trial.knee_angle_deg) {
        assert!((a - b).abs() < 1e-9, "{a} vs {b}");
    }
    // A wrong variable name is named, with what the file holds.
    let out = fesknee(&[
        "import",
        mat.to_str().unwrap(),
        "--angle",
        "knee",
        "--out",
        out_csv.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(
            "pendulum.mat: --angle: no numeric variable `knee` (its numeric variables: pendulum ("
        ),
        "{err}"
    );
}

#[test]
fn fit_session_and_calibrate_refuse_bad_input_in_one_line() {
    // A session whose FES trial starts before the pendulum test: the field and the reason.
    let dir = tmp("session");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("p.csv"), "time_s,knee_angle_deg\n0,70\n0.05,69\n").unwrap();
    std::fs::write(
        dir.join("f.csv"),
        "time_s,knee_angle_deg,pulsewidth_us\n0,5,0\n0.05,5,200\n",
    )
    .unwrap();
    let session = dir.join("session.toml");
    std::fs::write(
        &session,
        "[[trial]]\nkind = \"pendulum\"\nrole = \"fit\"\nfile = \"p.csv\"\nstart_s = 60\n\
         [[trial]]\nkind = \"fes\"\nrole = \"fit\"\nfile = \"f.csv\"\nstart_s = 10\n",
    )
    .unwrap();
    let out = fesknee(&[
        "fit",
        "session",
        session.to_str().unwrap(),
        "--out",
        tmp("never.json").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.starts_with("error: ")
            && err.contains("session.toml: trial[1].start_s: out of time order"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(!tmp("never.json").exists());
    // An option out of its range or its names: refused naming it and what it takes, before
    // the session is read.
    for ([option, value], named, allowed) in [
        (
            ["--restarts", "0"],
            "'--restarts <RESTARTS>'",
            "0 is not in 1..=20",
        ),
        (
            ["--passive", "kept"],
            "'--passive <PASSIVE>'",
            "[possible values: held, refined]",
        ),
    ] {
        let out = fesknee(&[
            "fit",
            "session",
            session.to_str().unwrap(),
            option,
            value,
            "--out",
            tmp("never.json").to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(named) && err.contains(allowed), "{err}");
    }
    // A model file whose folder does not exist: refused before the fit, not after it (where
    // the first checkpoint would fail to save), by every fit.
    let nowhere = dir.join("no-such-folder").join("m.json");
    let model = tmp("calibrate-model.json");
    complete_model().save(&model).unwrap();
    let (p, f) = (dir.join("p.csv"), dir.join("f.csv"));
    for args in [
        vec!["fit", "session", session.to_str().unwrap()],
        vec!["fit", "passive", "--data", p.to_str().unwrap()],
        vec![
            "fit",
            "active",
            "--data",
            f.to_str().unwrap(),
            "--model",
            model.to_str().unwrap(),
        ],
    ] {
        let mut args = args;
        args.extend(["--out", nowhere.to_str().unwrap()]);
        let err = one_error_line(&fesknee(&args));
        assert!(
            err.contains(&format!(
                "--out {}: the folder {} does not exist",
                nowhere.display(),
                nowhere.parent().unwrap().display()
            )),
            "{args:?}: {err}"
        );
    }
    // A trial too short to calibrate on.
    let out = fesknee(&[
        "validate",
        "--model",
        model.to_str().unwrap(),
        "--data",
        dir.join("f.csv").to_str().unwrap(),
        "--calibrate",
        "30",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("the trial has 2 samples: a calibration needs 10 in the probe"),
        "{err}"
    );
}

/// The one `error:` line of a failed run.
fn one_error_line(out: &std::process::Output) -> String {
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("error: "), "{err}");
    err
}

#[test]
fn huge_counts_and_impossible_bodies_give_one_error_line_naming_the_file_and_field() {
    // A .fis whose NumMFs would allocate 64 PB: an error, not an abort.
    let model = ModelFile {
        subject: "S1".into(),
        passive: Some(PassiveModel::regular(MfShape::Tri, 0.01, 0.005, 10.0, 1.0)),
        ..Default::default()
    };
    let json = tmp("huge.json");
    model.save(&json).unwrap();
    let fis = tmp("huge.fis");
    assert!(
        fesknee(&[
            "fis",
            "export",
            json.to_str().unwrap(),
            "--out",
            fis.to_str().unwrap()
        ])
        .status
        .success()
    );
    let text = std::fs::read_to_string(&fis).unwrap();
    let line = text
        .lines()
        .position(|l| l == "NumMFs=5")
        .map(|i| i + 1)
        .unwrap();
    std::fs::write(&fis, text.replacen("NumMFs=5", "NumMFs=999999999999999", 1)).unwrap();
    for args in [
        vec!["fis", "show", fis.to_str().unwrap()],
        vec!["fis", "eval", fis.to_str().unwrap(), "--inputs", "in.csv"],
    ] {
        let err = one_error_line(&fesknee(&args));
        assert!(
            err.ends_with(&format!(
                "huge.fis:{line}: NumMFs=999999999999999, but a variable has 1 to 16 terms and \
                 [Input1] has 5 MF lines\n"
            )),
            "{err}"
        );
    }
    std::fs::write(
        &fis,
        text.replacen("NumRules=25", "NumRules=999999999999999", 1),
    )
    .unwrap();
    let err = one_error_line(&fesknee(&["fis", "show", fis.to_str().unwrap()]));
    assert!(
        err.contains("huge.fis:7: NumRules=999999999999999 but [Rules] has 25"),
        "{err}"
    );
    // A model whose shank weighs −3.4 kg.
    let mut bad = complete_model();
    bad.body.as_mut().unwrap().m1 = -3.4;
    let path = tmp("negative-mass.json");
    bad.save(&path).unwrap();
    for args in [
        vec![
            "validate",
            "--model",
            path.to_str().unwrap(),
            "--data",
            "t.csv",
        ],
        vec!["control", "--model", path.to_str().unwrap()],
    ] {
        let err = one_error_line(&fesknee(&args));
        assert!(
            err.contains(
                "negative-mass.json: field `body.m1`: must be a number in [0.5, 15] kg, got -3.4"
            ),
            "{err}"
        );
    }
}

#[test]
fn a_c3d_pendulum_fits_validates_and_imports_like_a_mat_one() {
    use crate::c3d::c3dw::{Point, Writer};
    use fesknee::formats::import::c3d::Processor;
    // A pendulum trial, as Vicon writes a knee angle: a point `LKneeAngles` whose X is the
    // flexion from full extension (flexion positive), at 20 Hz, floats on an Intel processor.
    let csv = tmp("c3d-source.csv");
    let out = fesknee(&[
        "experiment",
        "pendulum",
        "--duration",
        "3",
        "--seed",
        "9",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let trial = fesknee::formats::trial::Trial::load(&csv).unwrap();
    let writer = Writer {
        processor: Processor::Intel,
        scale: -0.01,
        point_rate: 20.0,
        first_frame: 1,
        per_frame: 1,
        gen_scale: 1.0,
    };
    let angles = Point {
        label: "LKneeAngles",
        frames: trial
            .knee_angle_deg
            .iter()
            .map(|a| Some([90.0 - a, 0.0, 0.0]))
            .collect(),
    };
    let c3d = tmp("pendulum.c3d");
    std::fs::write(&c3d, writer.file(&[angles], &[])).unwrap();
    let from_c3d = [
        "--data",
        c3d.to_str().unwrap(),
        "--angle",
        "LKneeAngles",
        "--flexion-positive",
        "--angle-from",
        "horizontal",
    ];
    let model = tmp("c3d-fit.json");
    quick_passive_fit(&model, &from_c3d);
    let validate = |data: &[&str]| -> f64 {
        let mut args = vec!["validate", "--model", model.to_str().unwrap(), "--json"];
        args.extend(data);
        let out = fesknee(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        v["mse"].as_f64().unwrap()
    };
    // The .c3d and the CSV hold the same samples: the same validation.
    let (m, c) = (
        validate(&from_c3d),
        validate(&["--data", csv.to_str().unwrap()]),
    );
    assert!(
        m.is_finite() && (m - c).abs() <= 1e-9 * c.max(1.0),
        "{m} vs {c}"
    );
    // `import` writes the CSV's angles back exactly (a float32 keeps the 0.01° of the
    // goniometer), and a figure of it.
    let out_csv = tmp("c3d-imported.csv");
    let mut args = vec![
        "import",
        c3d.to_str().unwrap(),
        "--out",
        out_csv.to_str().unwrap(),
    ];
    args.extend(&from_c3d[2..]);
    let out = fesknee(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let imported = fesknee::formats::trial::Trial::load(&out_csv).unwrap();
    assert_eq!(imported.time_s, trial.time_s);
    assert_eq!(imported.knee_angle_deg, trial.knee_angle_deg);
    assert_eq!(imported.meta("angle"), Some("point LKneeAngles:X"));
    let svg = tmp("c3d.svg");
    let mut args = vec![
        "plot",
        model.to_str().unwrap(),
        "--out",
        svg.to_str().unwrap(),
    ];
    args.extend(from_c3d);
    let out = fesknee(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        std::fs::read_to_string(&svg)
            .unwrap()
            .contains("c3d-fit.json on pendulum.c3d")
    );
}

#[test]
fn an_import_option_the_file_has_no_use_for_is_named_by_its_flag() {
    // The library names the option by its field (option `angle_from`); the CLI by its flag.
    let trial = tmp("flags.mat");
    std::fs::write(&trial, b"options are checked before the file is read").unwrap();
    let out = fesknee(&[
        "import",
        trial.to_str().unwrap(),
        "--analog",
        "Angle",
        "--out",
        tmp("never.csv").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("flags.mat: --analog does not apply to MATLAB files")
            && err.contains("--angle names the variable")
            && !err.contains("option `"),
        "{err}"
    );
}

/// The names of the files in `dir` that start with `prefix`, sorted.
fn files_from(dir: &std::path::Path, prefix: &str) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(prefix))
        .collect();
    names.sort();
    names
}

#[test]
fn a_finished_default_fit_leaves_no_checkpoint_and_the_next_fit_to_its_file_runs_afresh() {
    // cmaes-lm with the friction (the default) saves five checkpoints as it goes; a second fit
    // to the same --out on another trial must not meet the first one's.
    let dir = std::env::temp_dir().join(format!("fesknee-cli-ck-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("m.json");
    for (seed, release) in [("5", "60"), ("6", "45")] {
        let trial = dir.join(format!("trial-{seed}.csv"));
        let out = fesknee(&[
            "experiment",
            "pendulum",
            "--duration",
            "2",
            "--release-deg",
            release,
            "--seed",
            seed,
            "--out",
            trial.to_str().unwrap(),
        ]);
        assert!(out.status.success());
        let out = fesknee(&[
            "fit",
            "passive",
            "--data",
            trial.to_str().unwrap(),
            "--out",
            model.to_str().unwrap(),
            "--dynamics",
            "rigid",
            "--dt",
            "0.002",
            "--population",
            "4",
            "--generations",
            "2",
            "--lm-iterations",
            "1",
        ]);
        assert!(
            out.status.success(),
            "release {release}°: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(files_from(&dir, "m.json"), ["m.json"], "release {release}°");
        let fitted = ModelFile::load(&model).unwrap();
        let data = fitted.stage1.unwrap().data;
        assert!(data.ends_with(&format!("trial-{seed}.csv")), "{data}");
    }
}

#[test]
fn a_finished_default_stage_2_fit_leaves_no_checkpoint() {
    // `fit active` saves `<out>.checkpoint.json` every generation by default and removes it
    // when the fit ends.
    let dir = std::env::temp_dir().join(format!("fesknee-cli-ck2-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (trial, stage1, model) = (dir.join("fes.csv"), dir.join("s1.json"), dir.join("m.json"));
    complete_model().save(&stage1).unwrap();
    let out = fesknee(&["experiment", "fes", "--out", trial.to_str().unwrap()]);
    assert!(out.status.success());
    let out = fesknee(&[
        "fit",
        "active",
        "--data",
        trial.to_str().unwrap(),
        "--model",
        stage1.to_str().unwrap(),
        "--out",
        model.to_str().unwrap(),
        "--passive",
        "held",
        "--optimizer",
        "ga",
        "--population",
        "4",
        "--generations",
        "2",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(files_from(&dir, "m.json"), ["m.json"]);
    assert!(ModelFile::load(&model).unwrap().stage2.is_some());
    std::fs::remove_dir_all(&dir).ok();
}

/// The default files read outside the repository are the repository's own: a pendulum test
/// written there is the one written here, byte for byte, and the engine check's scene finds
/// its subject and URDF relative to it. A missing file that is not one of them is still
/// named.
#[test]
fn outside_the_repository_the_default_files_are_the_repositorys_own() {
    let outside = empty_folder("outside");
    let repository = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let written = |dir: &std::path::Path, name: &str| {
        let trial = tmp(name);
        let out = fesknee_in(
            dir,
            &["experiment", "pendulum", "--out", trial.to_str().unwrap()],
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        std::fs::read(trial).unwrap()
    };
    assert_eq!(
        written(&outside, "outside.csv"),
        written(repository, "inside.csv")
    );
    let out = fesknee_in(&outside, &["compare", "scenes/pendulum.toml"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = fesknee_in(
        &outside,
        &[
            "experiment",
            "pendulum",
            "--urdf",
            "leg.urdf",
            "--out",
            "x.csv",
        ],
    );
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("leg.urdf: cannot read URDF"), "{stderr}");
}
