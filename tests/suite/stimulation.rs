//! Pulsewidth programmes (SPEC §4.4): 25 Hz pulses, 0 or 20–500 µs in 1 µs steps.

use std::path::Path;

use fesknee::formats::stimulation::{PulseTrain, deliverable};

#[test]
fn the_stimulator_delivers_whole_microseconds_zero_or_20_to_500() {
    assert_eq!(deliverable(19.4), 0.0);
    assert_eq!(deliverable(19.6), 20.0);
    assert_eq!(deliverable(250.4), 250.0);
    assert_eq!(deliverable(612.0), 500.0);
    assert_eq!(deliverable(-5.0), 0.0);
}

#[test]
fn default_training_input_is_four_trapezoids() {
    let p = PulseTrain::default_training(1.0);
    // 1 s rest + 4 × (1 s up, 2 s hold, 1 s down, 3 s rest) = 29 s of pulses at 25 Hz.
    assert_eq!(p.pulsewidths_us.len(), 29 * 25);
    assert!((p.duration() - 29.0).abs() < 1e-12);
    assert_eq!(p.at(0.5), 0.0);
    // Holds: 2–4 s, 9–11 s, 16–18 s, 23–25 s at 200, 250, 300, 250 µs.
    assert_eq!(
        [p.at(3.0), p.at(10.0), p.at(17.0), p.at(24.0)],
        [200.0, 250.0, 300.0, 250.0]
    );
    // 1.5 s lies in pulse 37, delivered at 1.48 s on the first ramp: 200 · 0.48 = 96 µs.
    assert_eq!(p.at(1.5), 96.0);
    assert_eq!(p.at(6.0), 0.0);
    // The first ramp's first pulses are below 20 µs and so delivered as 0.
    assert_eq!(p.at(1.04), 0.0);
    assert_eq!(PulseTrain::default_training(1.1).at(17.0), 330.0);
    // Piecewise constant over each 40 ms pulse period.
    assert_eq!(p.at(3.0), p.at(3.039));
    assert_eq!(p.at(40.0), 0.0);
}

#[test]
fn programme_from_csv_holds_each_value_until_the_next_row() {
    let text = "# lab export\ntime_s,knee_angle_deg,pulsewidth_us\n0,5,0\n0.1,5,150\n0.2,6,300.4\n0.3,7,0\n";
    let p = PulseTrain::parse_csv(text, Path::new("pw.csv")).unwrap();
    // Pulses at k/25 s: 0, 0.04, 0.08 → 0; 0.12, 0.16 → 150; 0.2, 0.24, 0.28 → 300.
    assert_eq!(
        p.pulsewidths_us,
        vec![0.0, 0.0, 0.0, 150.0, 150.0, 300.0, 300.0, 300.0]
    );
    let bad = PulseTrain::parse_csv("time_s,pulsewidth_us\n0,0\n0.1,800\n", Path::new("pw.csv"))
        .unwrap_err();
    assert!(
        bad.to_string().starts_with("pw.csv:3:") && bad.to_string().contains("outside 0–500"),
        "{bad}"
    );
    // Found by tests/robustness.rs: a time of 1e308 once asked for an impossible allocation.
    let bad = PulseTrain::parse_csv("time_s,pulsewidth_us\n0,0\n1e308,0\n", Path::new("pw.csv"))
        .unwrap_err();
    assert!(
        bad.to_string()
            .starts_with("pw.csv:3: time_s: 1e308 is more than 3600 s after the first row (0)"),
        "{bad}"
    );
    let bad = PulseTrain::parse_csv("time_s,angle\n0,0\n", Path::new("pw.csv")).unwrap_err();
    assert!(
        bad.to_string().contains("missing column `pulsewidth_us`"),
        "{bad}"
    );
}

#[test]
fn programme_reads_a_spreadsheet_export_with_bom_crlf_and_quotes() {
    let text = "\u{feff}\"time_s\",\"pulsewidth_us\"\r\n0,0\r\n0.1,\"150\"\r\n\r\n0.2,0\r\n";
    let p = PulseTrain::parse_csv(text, Path::new("pw.csv")).unwrap();
    assert_eq!(p.pulsewidths_us, vec![0.0, 0.0, 0.0, 150.0, 150.0]);
    // Line numbers count comments and blank lines, as an editor shows them.
    let bad = PulseTrain::parse_csv(
        "\u{feff}# exported\r\ntime_s,pulsewidth_us\r\n\r\n0,0\r\n0.1,x\r\n",
        Path::new("pw.csv"),
    )
    .unwrap_err();
    assert!(
        bad.to_string()
            .starts_with("pw.csv:5: pulsewidth_us: `x` is not a number"),
        "{bad}"
    );
}
