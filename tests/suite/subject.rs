//! Subject files (SPEC §5): the schema round-trips and bad files name the field.

use std::path::Path;

use fesknee::model::subject::{Subject, SubjectError};

const S1: &str = "scenes/subjects/s1.toml";

fn text() -> String {
    std::fs::read_to_string(S1).unwrap()
}

fn parse(t: &str) -> Result<Subject, SubjectError> {
    Subject::from_toml(t, Path::new("bad.toml"))
}

#[test]
fn default_subject_reads_the_spec_values_and_round_trips() {
    let s = Subject::load(Path::new(S1)).unwrap();
    let b = s.body();
    assert_eq!(
        (b.m1, b.m2, b.i1, b.r1, b.r2, b.q2),
        (3.42, 1.06, 0.45, 0.213, 0.084, 0.4256)
    );
    assert_eq!(s.inertia.shank_com_m.range, [0.1917, 0.2343]);
    // I_k = 0.45 + 3.42·0.213² + 1.06·(0.4256² + 0.084²), by hand: 0.605162 + 0.199483 = 0.804645
    let ik = 0.45 + 3.42 * 0.213f64.powi(2) + 1.06 * (0.4256f64.powi(2) + 0.084f64.powi(2));
    assert!((b.knee_inertia() - ik).abs() < 1e-12 && (ik - 0.804645).abs() < 1e-6);
    let again = parse(&s.to_toml()).unwrap();
    assert_eq!(again, s);
}

#[test]
fn truth_subject_carries_the_reference_plant() {
    let s = Subject::load(Path::new("scenes/subjects/s1-truth.toml")).unwrap();
    assert_eq!(s.passive_reference.unwrap().lambda_nm_per_rad, 41.208);
    assert_eq!(s.active_reference.unwrap().activation_time_s, 0.30);
    assert_eq!(parse(&s.to_toml()).unwrap(), s);
}

#[test]
fn missing_field_is_named() {
    let t = text().replace("foot_com_m ", "# foot_com_m ");
    let e = parse(&t).unwrap_err();
    assert!(matches!(e, SubjectError::Parse { .. }), "{e}");
    assert!(e.to_string().contains("foot_com_m"), "{e}");
}

#[test]
fn unknown_field_is_named_with_its_line() {
    let t = text().replace("[segments]", "[segments]\nshin_length_m = 0.4");
    let e = parse(&t).unwrap_err().to_string();
    assert!(e.contains("shin_length_m") && e.contains("line"), "{e}");
}

#[test]
fn wrong_type_is_named() {
    let t = text().replace("mass_kg = 80.0", "mass_kg = \"eighty\"");
    let e = parse(&t).unwrap_err().to_string();
    assert!(e.contains("mass_kg"), "{e}");
}

#[test]
fn value_outside_its_range_is_invalid() {
    let t = text().replace("value = 3.42,", "value = 3.90,");
    match parse(&t).unwrap_err() {
        SubjectError::Invalid { field, .. } => assert_eq!(field, "inertia.shank_mass_kg"),
        e => panic!("{e}"),
    }
}

#[test]
fn inverted_range_and_negative_length_are_invalid() {
    let t = text().replace("range = [0.95, 1.17]", "range = [1.17, 0.95]");
    assert!(
        matches!(parse(&t).unwrap_err(), SubjectError::Invalid { field, .. } if field == "inertia.foot_mass_kg")
    );
    let t = text().replace("foot_length_m = 0.168", "foot_length_m = -0.168");
    assert!(
        matches!(parse(&t).unwrap_err(), SubjectError::Invalid { field, .. } if field == "segments.foot_length_m")
    );
}

#[test]
fn missing_file_names_the_path() {
    let e = Subject::load(Path::new("scenes/subjects/nobody.toml")).unwrap_err();
    assert!(matches!(e, SubjectError::Io { .. }) && e.to_string().contains("nobody.toml"));
}

#[test]
fn the_activation_table_is_optional_and_checked_field_by_field() {
    // Absent: SPEC §5's defaults.
    let s = parse(&text()).unwrap();
    let r = s.activation_ranges();
    assert_eq!(
        (r.time_constant_s.value, r.time_constant_s.range),
        (0.30, [0.05, 0.60])
    );
    assert_eq!((r.delay_s.value, r.delay_s.range), (0.05, [0.0, 0.12]));
    // τ_d (project extension): τ's value, up to 2 s.
    assert_eq!(
        (
            r.deactivation_time_constant_s.value,
            r.deactivation_time_constant_s.range
        ),
        (0.30, [0.05, 2.0])
    );
    // Present in part: the given entries, defaults for the others.
    let t = format!(
        "{}\n[activation]\ndelay_s = {{ value = 0.02, range = [0.0, 0.05] }}\n",
        text()
    );
    let r = parse(&t).unwrap().activation_ranges();
    assert_eq!(r.delay_s.range, [0.0, 0.05]);
    assert_eq!(r.time_constant_s.range, [0.05, 0.60]);
    // A time constant range reaching 0, and a value outside its range, name the field.
    for (entry, field) in [
        (
            "time_constant_s = { value = 0.3, range = [0.0, 0.6] }",
            "activation.time_constant_s",
        ),
        (
            "threshold_us = { value = 400.0, range = [20.0, 300.0] }",
            "activation.threshold_us",
        ),
        (
            "deactivation_time_constant_s = { value = 0.3, range = [0.0, 2.0] }",
            "activation.deactivation_time_constant_s",
        ),
    ] {
        let t = format!("{}\n[activation]\n{entry}\n", text());
        match parse(&t) {
            Err(SubjectError::Invalid { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{entry}: {other:?}"),
        }
    }
}

#[test]
fn a_model_refuses_a_subject_of_other_segment_lengths() {
    use fesknee::model::ModelFile;
    let s1 = Subject::load(Path::new("scenes/subjects/s1.toml")).unwrap();
    let model = ModelFile {
        subject: s1.name.clone(),
        segments: Some(s1.segments.clone()),
        ..Default::default()
    };
    assert!(model.check_subject(&s1).is_ok());
    let mut other = s1.clone();
    other.segments.shank_length_m = 0.39;
    let e = model.check_subject(&other).unwrap_err().to_string();
    assert!(
        e.contains("shank_length_m = 0.4256 m") && e.contains("has 0.39 m"),
        "{e}"
    );
    // Files written before the record carry no lengths and pass.
    let old = ModelFile {
        segments: None,
        ..model
    };
    assert!(old.check_subject(&other).is_ok());
}

/// A shipped file's path read where there is no such file (a folder that does not exist,
/// then `..`) gives its compiled-in copy, the repository's file; one `..` too many, or any
/// other missing file, the error.
#[test]
fn a_shipped_path_reads_its_compiled_in_copy_however_it_is_written() {
    use fesknee::formats::shipped;
    let urdf = std::fs::read_to_string(shipped::URDF).unwrap();
    let read = |p: &str| shipped::read(Path::new(p));
    assert_eq!(read("no-such-folder/../urdf/leg.urdf").unwrap(), urdf);
    assert_eq!(read("./no-such-folder/.././urdf/leg.urdf").unwrap(), urdf);
    for missing in [
        "no-such-folder/../../urdf/leg.urdf",
        "no-such-folder/leg.urdf",
        "urdf/no-such-leg.urdf",
    ] {
        let err = read(missing).unwrap_err();
        assert_eq!(err.kind(), std::io::ErrorKind::NotFound, "{missing}");
    }
}
