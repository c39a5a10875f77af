//! Model files checked field by field on load: each bad field is refused with the file, the
//! field and what it must be.

use std::path::Path;

use fesknee::model::ModelFile;
use serde_json::{Value, json};

use crate::common::complete_model;

/// The complete model's JSON with `edit` applied, parsed.
fn parse_edited(edit: impl FnOnce(&mut Value)) -> Result<ModelFile, String> {
    let mut v = serde_json::to_value(complete_model()).unwrap();
    edit(&mut v);
    ModelFile::parse(&v.to_string(), Path::new("m.json")).map_err(|e| e.to_string())
}

/// An edit of a model file's JSON.
type Edit = Box<dyn FnOnce(&mut Value)>;

#[test]
fn a_complete_model_loads_and_every_bad_field_is_named_with_its_range() {
    parse_edited(|_| ()).unwrap();
    let cases: Vec<(Edit, &str)> = vec![
        (
            Box::new(|v| v["body"]["m1"] = json!(-3.4)),
            "m.json: field `body.m1`: must be a number in [0.5, 15] kg, got -3.4",
        ),
        (
            Box::new(|v| v["body"]["i1"] = json!(0.0)),
            "m.json: field `body.i1`: must be a number in [0.001, 3] kg m², got 0",
        ),
        (
            Box::new(|v| v["body"]["m2"] = json!(40.0)),
            "m.json: field `body.m2`: must be a number in [0.1, 5] kg, got 40",
        ),
        (
            Box::new(|v| v["body"]["r1"] = json!(0.5)),
            "m.json: field `body.r1`: the shank's centre of mass must lie on the shank, below \
             q2 = 0.4256 m, got 0.5 m",
        ),
        (
            Box::new(|v| v["body"]["q2"] = json!(0.39)),
            "m.json: field `body.q2`: must be segments.shank_length_m = 0.4256 m, got 0.39 m",
        ),
        (
            Box::new(|v| v["segments"]["foot_length_m"] = json!(-0.168)),
            "m.json: field `segments.foot_length_m`: must be a number in [0.1, 0.4] m, got \
             -0.168",
        ),
        (
            Box::new(|v| v["activation"]["time_constant_s"] = json!(-0.3)),
            "m.json: field `activation.time_constant_s`: must be a number in [0.001, 5] s, got \
             -0.3",
        ),
        (
            Box::new(|v| v["activation"]["deactivation_time_constant_s"] = json!(0.0)),
            "m.json: field `activation.deactivation_time_constant_s`: must be a number in \
             [0.001, 5] s, got 0",
        ),
        (
            Box::new(|v| v["activation"]["threshold_us"] = json!(900)),
            "m.json: field `activation.threshold_us`: must be a number in [0, 500] µs, got 900",
        ),
        (
            Box::new(|v| v["passive"]["weights"][3] = json!(1.5)),
            "m.json: field `passive`: ",
        ),
        (
            Box::new(|v| v["passive"]["s_moment"] = json!(-3)),
            "m.json: field `passive`: s_moment must be positive, got -3",
        ),
        (
            Box::new(|v| {
                v["passive_correction"] = json!({
                    "angle_deg": [0, 10],
                    "velocity_deg_s": [-50, 50],
                    "moment_nm": [0, 0, 0],
                })
            }),
            "m.json: field `passive_correction`: moment_nm: 4 values (angle nodes × velocity \
             nodes) expected, got 3",
        ),
        (
            Box::new(|v| v["passive_friction"] = json!({ "coulomb_nm": -0.1 })),
            "m.json: field `passive_friction.coulomb_nm`: must be a number in [0, 2] Nm, got -0.1",
        ),
        (
            Box::new(|v| v["passive_friction"] = json!({ "coulomb_nm": 0.1, "eps": 1 })),
            "m.json: ",
        ),
        (
            Box::new(|v| v["active"]["s_moment"] = json!(0)),
            "m.json: field `active`: ",
        ),
        (
            Box::new(|v| {
                v["active"]["rules"].as_array_mut().unwrap()[0]["terms"] = json!([9, 0, 0])
            }),
            "m.json: field `active`: ",
        ),
    ];
    for (edit, want) in cases {
        let err = parse_edited(edit).unwrap_err();
        assert!(err.starts_with(want), "got: {err}\nwant: {want}");
    }
}

#[test]
fn a_fit_record_with_an_impossible_mse_or_angle_is_refused() {
    use fesknee::model::{Optimizer, Stage1Fit, Stage1Settings};
    let with = |mse: f64, release_deg: f64| {
        let model = ModelFile {
            stage1: Some(Stage1Fit {
                settings: Stage1Settings::defaults(Optimizer::CmaesLm, 1),
                data: "pendulum.csv".into(),
                mse,
                release_deg,
                evaluations: 1,
                history: Vec::new(),
            }),
            ..complete_model()
        };
        let text = serde_json::to_string(&model).unwrap();
        ModelFile::parse(&text, Path::new("m.json")).map_err(|e| e.to_string())
    };
    with(1.9, 70.0).unwrap();
    assert_eq!(
        with(-1.0, 70.0).unwrap_err(),
        "m.json: field `stage1.mse`: must be a finite number >= 0 deg², got -1"
    );
    assert_eq!(
        with(1.9, 400.0).unwrap_err(),
        "m.json: field `stage1.release_deg`: must be within ±180°, got 400"
    );
}

#[test]
fn the_passive_correction_is_its_own_moment_and_old_files_keep_theirs() {
    use fesknee::engine::knee::KneeModel;
    use fesknee::model::moments::KneeState;
    let table = json!({
        "angle_deg": [-90, 90],
        "velocity_deg_s": [-500, 500],
        "moment_nm": [0.5, 0.5, 0.5, 0.5],
    });
    // A file of before: the table inside the passive part is read as `passive_correction`.
    let old = parse_edited(|v| v["passive"]["correction"] = table.clone()).unwrap();
    let new = parse_edited(|v| v["passive_correction"] = table.clone()).unwrap();
    assert_eq!(old, new);
    assert_eq!(
        serde_json::to_value(&new).unwrap()["passive_correction"]["moment_nm"],
        json!([0.5, 0.5, 0.5, 0.5])
    );
    assert!(
        serde_json::to_value(&new).unwrap()["passive"]
            .get("correction")
            .is_none()
    );
    // An old file's bad table is named where it now lives.
    let err = parse_edited(|v| {
        v["passive"]["correction"] = json!({
            "angle_deg": [0, 10], "velocity_deg_s": [-50, 50], "moment_nm": [0, 0, 0]
        })
    })
    .unwrap_err();
    assert!(err.contains("passive_correction"), "{err}");
    // The knee's moments: the fuzzy one, the constant +0.5 Nm correction under its own name,
    // then the active one; the sum is their sum.
    let knee = KneeModel::from_file(new).unwrap();
    let plain = KneeModel::from_file(complete_model()).unwrap();
    let moments = knee.moments();
    assert_eq!(
        moments.names(),
        ["fuzzy_passive", "passive_correction", "fuzzy_active"]
    );
    let s = KneeState {
        theta: 0.3,
        omega: -0.5,
        ..Default::default()
    };
    let mut each = Vec::new();
    moments.each(&s, &mut each);
    assert_eq!(each[1], 0.5);
    assert!((moments.total(&s) - plain.moments().total(&s) - 0.5).abs() < 1e-12);
    // The extending correction raises the rest angle.
    assert!(knee.rest_angle() > plain.rest_angle());
}

#[test]
fn the_passive_friction_is_its_own_moment_against_the_motion() {
    use fesknee::engine::knee::KneeModel;
    use fesknee::model::moments::KneeState;
    let model = parse_edited(|v| v["passive_friction"] = json!({ "coulomb_nm": 0.2 })).unwrap();
    let saved = serde_json::to_value(&model).unwrap();
    assert_eq!(saved["passive_friction"], json!({ "coulomb_nm": 0.2 }));
    let knee = KneeModel::from_file(model).unwrap();
    let plain = KneeModel::from_file(complete_model()).unwrap();
    let moments = knee.moments();
    assert_eq!(
        moments.names(),
        ["fuzzy_passive", "passive_friction", "fuzzy_active"]
    );
    // −c tanh(θ̇/ε), ε = 0.05 rad/s: against the motion, its full size once the knee moves
    // faster than a few ε, nothing at rest (which therefore does not move).
    for (omega, expected) in [
        (-0.5, 0.2 * 10f64.tanh()),
        (0.025, -0.2 * 0.5f64.tanh()),
        (0.0, 0.0),
    ] {
        let s = KneeState {
            theta: 0.3,
            omega,
            ..Default::default()
        };
        let mut each = Vec::new();
        moments.each(&s, &mut each);
        assert!((each[1] - expected).abs() < 1e-15, "{} at {omega}", each[1]);
        assert!((moments.total(&s) - plain.moments().total(&s) - expected).abs() < 1e-12);
    }
    assert_eq!(knee.rest_angle(), plain.rest_angle());
}
