//! The command line end to end on small inputs.

use std::path::PathBuf;
use std::process::Command;

use fesknee::model::ModelFile;
use fesknee::moments::fuzzy::{MfShape, PassiveModel};

fn fesknee(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_fesknee"))
        .args(args)
        .output()
        .unwrap()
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
    let trial = fesknee::trial::Trial::load(&csv).unwrap();
    assert_eq!(trial.len(), 201);
    assert_eq!(trial.knee_angle_deg[0], 70.0);
    assert!((trial.time_s[200] - 10.0).abs() < 1e-9);
    assert_eq!(trial.meta("dynamics"), Some("rigid"));
    let out = fesknee(&["simulate", "scenes/no-such-scene.toml"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no-such-scene.toml"));
}
