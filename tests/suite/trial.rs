//! Trial files (SPEC §6): round trip, and every rejection with its line and reason.

use std::path::Path;

use fesknee::formats::trial::{Trial, TrialError};

fn parse(text: &str) -> Result<Trial, TrialError> {
    Trial::parse(text, Path::new("lab.csv"))
}

fn rejects(text: &str, line: usize, reason: &str) {
    let e = parse(text).unwrap_err();
    assert_eq!(e.line(), Some(line), "{e}");
    assert!(e.reason().unwrap().contains(reason), "{e}");
    assert!(
        e.to_string().starts_with(&format!("lab.csv:{line}:")),
        "{e}"
    );
}

#[test]
fn round_trip_keeps_metadata_and_values() {
    let text = "# protocol=fes\n# operator notes: subject relaxed\ntime_s,knee_angle_deg,pulsewidth_us\n0,5.5,0\n0.05,5.61,200\n0.1,7.25,210\n";
    let t = parse(text).unwrap();
    assert_eq!(t.meta("protocol"), Some("fes"));
    assert_eq!(t.comments[1], "operator notes: subject relaxed");
    assert_eq!(t.knee_angle_deg, vec![5.5, 5.61, 7.25]);
    assert_eq!(t.pulsewidth_us.as_deref(), Some(&[0.0, 200.0, 210.0][..]));
    assert_eq!(parse(&t.to_csv()).unwrap(), t);
    assert_eq!(
        t.to_csv(),
        text,
        "values are written as they are held, to the file's own precision"
    );
}

#[test]
fn columns_may_come_in_any_order_with_windows_line_ends() {
    let t = parse("knee_angle_deg,time_s\r\n70,0\r\n69.5,0.05\r\n").unwrap();
    assert_eq!(t.time_s, vec![0.0, 0.05]);
    assert_eq!(t.knee_angle_deg, vec![70.0, 69.5]);
    assert!(t.pulsewidth_us.is_none());
}

#[test]
fn rejects_missing_and_repeated_columns() {
    rejects("time_s\n0\n", 1, "missing column `knee_angle_deg`");
    rejects("# c\nknee_angle_deg\n0\n", 2, "missing column `time_s`");
    rejects("time_s,knee_angle_deg,time_s\n0,1,2\n", 1, "appears twice");
}

#[test]
fn a_spreadsheet_export_with_bom_quotes_crlf_and_extra_columns_reads() {
    // As a spreadsheet writes a lab file: BOM, quoted header, CRLF, a marker and a hip channel.
    let text = "\u{feff}# protocol=pendulum\r\n\"marker\",\"time_s\",\"knee_angle_deg\",\"hip_deg\"\r\nA,0,70.00,-2.5\r\n,0.05,69.51,-2.4\r\n";
    let t = parse(text).unwrap();
    assert_eq!(t.time_s, vec![0.0, 0.05]);
    assert_eq!(t.knee_angle_deg, vec![70.0, 69.51]);
    assert_eq!(t.meta("protocol"), Some("pendulum"));
    assert_eq!(t.meta("ignored_columns"), Some("marker hip_deg"));
    // Comments may hold commas and unbalanced quotes; lines count as an editor shows them.
    rejects(
        "# operator: \"relaxed, ok\r\n\r\ntime_s,knee_angle_deg\r\n# mid-file note\r\n\r\n0,1\r\n0.05,y\r\n",
        7,
        "knee_angle_deg: `y` is not a number",
    );
    // Old Mac exports end lines with a lone CR; comments may be indented.
    let t = parse("  # indented note\rtime_s,knee_angle_deg\r0,1\r0.05,2\r").unwrap();
    assert_eq!(t.knee_angle_deg, vec![1.0, 2.0]);
    assert_eq!(t.comments, vec!["indented note"]);
    rejects(
        "time_s,knee_angle_deg\r0,1\r0.05,z\r",
        3,
        "`z` is not a number",
    );
    // A value the trial needs is still checked in an ignored column's neighbour.
    rejects(
        "time_s,knee_angle_deg,hip_deg\r\n0,x,1\r\n",
        2,
        "knee_angle_deg: `x` is not a number",
    );
}

#[test]
fn rejects_bad_values() {
    rejects(
        "time_s,knee_angle_deg\n0,1\n0.05,abc\n",
        3,
        "knee_angle_deg: `abc` is not a number",
    );
    rejects("time_s,knee_angle_deg\n0,1\n0.05,inf\n", 3, "not finite");
    rejects("time_s,knee_angle_deg\nNaN,1\n", 2, "not finite");
    rejects(
        "time_s,knee_angle_deg\n0,1\n0.05\n",
        3,
        "expected 2 values, found 1",
    );
}

#[test]
fn rejects_time_that_does_not_increase() {
    rejects(
        "time_s,knee_angle_deg\n0,1\n0.05,2\n0.05,3\n",
        4,
        "does not increase",
    );
    rejects(
        "time_s,knee_angle_deg\n0,1\n-0.05,2\n",
        3,
        "does not increase",
    );
    // A lab clock may start anywhere, but a record spans at most an hour.
    assert!(parse("time_s,knee_angle_deg\n3600,1\n3600.05,2\n").is_ok());
    rejects(
        "time_s,knee_angle_deg\n0,1\n1e308,2\n",
        3,
        "more than 3600 s after the first sample",
    );
}

#[test]
fn rejects_out_of_range_angles_and_pulsewidths() {
    rejects("time_s,knee_angle_deg\n0,180.5\n", 2, "outside ±180°");
    rejects("time_s,knee_angle_deg\n0,-181\n", 2, "outside ±180°");
    rejects(
        "time_s,knee_angle_deg,pulsewidth_us\n0,1,501\n",
        2,
        "outside 0–500 µs",
    );
    rejects(
        "time_s,knee_angle_deg,pulsewidth_us\n0,1,-1\n",
        2,
        "outside 0–500 µs",
    );
}

#[test]
fn rejects_files_without_header_or_data() {
    rejects("", 1, "no header row");
    rejects("# only comments\n", 1, "no header row");
    rejects("time_s,knee_angle_deg\n", 1, "no data rows");
}

#[test]
fn missing_file_names_the_path() {
    let e = Trial::load(Path::new("no/such/trial.csv")).unwrap_err();
    assert!(matches!(e, TrialError::Io { .. }) && e.to_string().contains("no/such/trial.csv"));
}

#[test]
fn arrays_make_a_trial_checked_as_a_file_is() {
    use fesknee::formats::trial::{ANGLE, PULSEWIDTH, TIME, Trial};
    let t = Trial::from_arrays(vec![0.0, 0.05, 0.1], vec![10.0, 11.0, 12.0], None).unwrap();
    assert_eq!((t.len(), t.knee_angle_deg[2]), (3, 12.0));
    let refused = |time: Vec<f64>, angle: Vec<f64>, pw: Option<Vec<f64>>| {
        let e = Trial::from_arrays(time, angle, pw).unwrap_err();
        (e.column, e.index, e.to_string())
    };
    let (column, index, message) = refused(vec![0.0, 0.2, 0.1], vec![0.0; 3], None);
    assert_eq!((column, index), (TIME, Some(2)));
    assert_eq!(message, "time_s[2]: 0.1 does not increase (previous 0.2)");
    let (column, index, _) = refused(vec![0.0, 0.1], vec![0.0, f64::NAN], None);
    assert_eq!((column, index), (ANGLE, Some(1)));
    let (column, index, _) = refused(vec![0.0, 0.1], vec![0.0, 0.0], Some(vec![0.0, 501.0]));
    assert_eq!((column, index), (PULSEWIDTH, Some(1)));
    let (column, index, message) = refused(vec![0.0, 0.1], vec![0.0], None);
    assert_eq!((column, index), (ANGLE, None));
    assert_eq!(message, "knee_angle_deg: 1 samples, time_s has 2");
    let (_, _, message) = refused(vec![0.0, 4000.0], vec![0.0, 0.0], None);
    assert!(
        message.contains("more than 3600 s after the first sample"),
        "{message}"
    );
}
