//! Lab files in: OpenSim motion files (`.mot`, `.sto`) to trials, by hand-computed cases and
//! a round trip.

use std::path::Path;

use fesknee::import::{read_mot, to_mot};
use fesknee::trial::Trial;

fn read(text: &str, coordinate: Option<&str>) -> Result<Trial, String> {
    read_mot(text, Path::new("lab.mot"), coordinate).map_err(|e| e.to_string())
}

#[test]
fn opensim_knee_coordinates_become_angles_from_the_hanging_vertical() {
    // Flexion negative, 0 at full extension: hanging (−90°) is θ = 0, full extension θ = 90°.
    let mot = "pendulum\nversion=1\nnRows=3\nnColumns=3\ninDegrees=yes\nendheader\n\
time\thip_flexion_r\tknee_angle_r\n0\t10\t-20\n0.01\t10\t-90\n0.02\t10\t0\n";
    let t = read(mot, None).unwrap();
    assert_eq!(t.time_s, vec![0.0, 0.01, 0.02]);
    assert_eq!(t.knee_angle_deg, vec![70.0, 0.0, 90.0]);
    assert_eq!(t.meta("source"), Some("lab.mot"));
    assert_eq!(t.meta("coordinate"), Some("knee_angle_r"));
    // Radians are converted; the left knee is found when there is no right one.
    let rad = "s\ninDegrees=no\nendheader\ntime knee_angle_l\n0 -1.5707963267948966\n0.5 0\n";
    let t = read(rad, None).unwrap();
    assert!(
        (t.knee_angle_deg[0] - 0.0).abs() < 1e-12,
        "{:?}",
        t.knee_angle_deg
    );
    assert_eq!(t.knee_angle_deg[1], 90.0);
    assert_eq!(t.meta("coordinate"), Some("knee_angle_l"));
    // A coordinate named explicitly.
    let t = read(mot, Some("hip_flexion_r")).unwrap();
    assert_eq!(t.knee_angle_deg, vec![100.0; 3]);
}

#[test]
fn bad_motion_files_name_the_line_and_the_column() {
    let head = "s\ninDegrees=yes\nendheader\n";
    let cases = [
        (
            "s\ntime\tknee_angle_r\n0\t1\n",
            "lab.mot:3: no `endheader` line",
        ),
        (
            &format!("{head}time\thip\n0\t1\n") as &str,
            "lab.mot:4: no knee coordinate (knee_angle_r, knee_angle_l)",
        ),
        (
            &format!("{head}time\tknee_angle_r\n0\t1\n0.1\tx\n"),
            "lab.mot:6: knee_angle_r: `x` is not a finite number",
        ),
        (
            &format!("{head}time\tknee_angle_r\n0\t1\n0.1\n"),
            "lab.mot:6: expected 2 values, found 1",
        ),
        (
            &format!("{head}time\tknee_angle_r\n0\t1\n0\t2\n"),
            "lab.mot:6: time_s: 0 does not increase",
        ),
        (
            &format!("{head}time\tknee_angle_r\n0\t100\n"),
            "lab.mot:5: knee_angle_r + 90°: 190 is outside ±180°",
        ),
    ];
    for (text, want) in cases {
        let e = read(text, None).unwrap_err();
        assert!(e.starts_with(want), "{e}\nwanted: {want}");
    }
    let e = read(&format!("{head}time\tknee_angle_r\n0\t1\n"), Some("ankle")).unwrap_err();
    assert!(e.starts_with("lab.mot:4: missing column `ankle`"), "{e}");
}

#[test]
fn a_trial_round_trips_through_a_motion_file() {
    let trial = Trial {
        time_s: (0..50).map(|i| i as f64 * 0.05).collect(),
        knee_angle_deg: (0..50).map(|i| 70.0 * (-0.1 * i as f64).exp()).collect(),
        ..Default::default()
    };
    let back = read(&to_mot(&trial, "round trip"), None).unwrap();
    assert_eq!(back.time_s, trial.time_s);
    for (a, b) in back.knee_angle_deg.iter().zip(&trial.knee_angle_deg) {
        assert!((a - b).abs() < 1e-12, "{a} vs {b}");
    }
}
