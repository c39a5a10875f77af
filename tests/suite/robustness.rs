//! Randomised robustness: every reader fed mutated versions of a valid file (numbers replaced
//! by NaN, ∞, huge, negative or garbage values, and huge whole numbers where counts and sizes
//! are read; lines deleted, duplicated, swapped; the text cut short; stray characters) returns
//! a typed error or a value that can be used — never a panic, nor an abort on an allocation a
//! count asked for.
//! Seeded and bounded (a thousand cases per reader), so CI stays fast and failures replay.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use fesknee::control::{ControllerKind, Design};
use fesknee::engine::{LegModel, LimbModel, LimbSetup, SideBody, Stepping};
use fesknee::formats::stimulation::PulseTrain;
use fesknee::formats::trial::Trial;
use fesknee::fuzzy::fis_file::from_fis;
use fesknee::model::ModelFile;
use fesknee::model::moments::KneeState;
use fesknee::model::moments::fuzzy::{MfShape, PassiveModel};
use fesknee::model::subject::Subject;
use fesknee::sim::limb_scene::LimbScene;
use fesknee::sim::scene::Scene;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const CASES: usize = 1000;

const VALUES: [&str; 15] = [
    "NaN",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e308",
    "-1e308",
    "1e-320",
    "99999",
    "",
    "abc",
    "\"x\"",
    // Counts and sizes: a whole number an allocation of that many would abort on, u64::MAX,
    // and one past it.
    "999999999999999",
    "18446744073709551615",
    "18446744073709551616",
];

/// Byte ranges of the numbers in `text`.
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() {
            let start = i;
            while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.' || b[i] == b'e') {
                i += 1;
            }
            out.push((start, i));
        } else {
            i += 1;
        }
    }
    out
}

/// One to three random edits of `text`.
fn mutate(text: &str, rng: &mut ChaCha8Rng) -> String {
    let mut t = text.to_string();
    for _ in 0..rng.random_range(1..=3) {
        match rng.random_range(0..6) {
            0 | 1 => {
                let nums = numbers(&t);
                if !nums.is_empty() {
                    let (a, b) = nums[rng.random_range(0..nums.len())];
                    t.replace_range(a..b, VALUES[rng.random_range(0..VALUES.len())]);
                }
            }
            2 => {
                let mut lines: Vec<&str> = t.lines().collect();
                if !lines.is_empty() {
                    lines.remove(rng.random_range(0..lines.len()));
                }
                t = lines.join("\n");
            }
            3 => {
                let mut lines: Vec<String> = t.lines().map(String::from).collect();
                if lines.len() > 1 {
                    let (i, j) = (
                        rng.random_range(0..lines.len()),
                        rng.random_range(0..lines.len()),
                    );
                    if rng.random_bool(0.5) {
                        lines.swap(i, j);
                    } else {
                        let l = lines[i].clone();
                        lines.insert(j, l);
                    }
                }
                t = lines.join("\n");
            }
            4 => {
                let mut cut = rng.random_range(0..=t.len());
                while !t.is_char_boundary(cut) {
                    cut -= 1;
                }
                t.truncate(cut);
            }
            _ => {
                let mut at = rng.random_range(0..=t.len());
                while !t.is_char_boundary(at) {
                    at -= 1;
                }
                let c = ['\u{feff}', ',', '"', '#', '=', '[', '\r', '\0', 'é', '-'];
                t.insert(at, c[rng.random_range(0..c.len())]);
            }
        }
    }
    t
}

/// Feeds `CASES` mutations of `valid` to `read` (which says whether it accepted the text); a
/// panic fails the test with the case's text. The valid file must be accepted, and the
/// mutations must reach both the accepting and the rejecting paths.
fn never_panics(name: &str, valid: &str, seed: u64, read: impl Fn(&str) -> bool) {
    assert!(read(valid), "{name}: the valid file is refused");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut accepted = 0;
    for case in 0..CASES {
        let text = mutate(valid, &mut rng);
        match catch_unwind(AssertUnwindSafe(|| read(&text))) {
            Ok(ok) => accepted += usize::from(ok),
            Err(_) => panic!("{name}: case {case} (seed {seed}) panicked on:\n{text}"),
        }
    }
    println!("{name}: {accepted} of {CASES} mutations accepted");
    assert!(
        accepted > 0 && accepted < CASES,
        "{name}: {accepted} accepted"
    );
}

fn here(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn file(p: &str) -> String {
    std::fs::read_to_string(here(p)).unwrap()
}

#[test]
fn data_file_readers_never_panic() {
    let trial = "# protocol=fes\ntime_s,knee_angle_deg,pulsewidth_us\n0,5.5,0\n0.05,5.61,200\n0.1,7.25,210\n0.15,9.5,300\n";
    never_panics("trial", trial, 1, |t| {
        Trial::parse(t, Path::new("t.csv")).is_ok()
    });
    let programme = "time_s,pulsewidth_us\n0,0\n0.04,150\n0.08,300.5\n0.5,0\n";
    never_panics("programme", programme, 2, |t| {
        PulseTrain::parse_csv(t, Path::new("pw.csv"))
            .map(|p| p.at(0.1))
            .is_ok()
    });
    never_panics("subject", &file("scenes/subjects/s1-truth.toml"), 3, |t| {
        Subject::from_toml(t, Path::new("s.toml"))
            .map(|s| s.body().knee_inertia())
            .is_ok()
    });
    let mot = "pendulum\nversion=1\nnRows=3\ninDegrees=yes\nendheader\ntime\thip_flexion_r\tknee_angle_r\n0\t10\t-20\n0.05\t10\t-21.5\n0.1\t10\t-25\n";
    never_panics("opensim motion", mot, 8, |t| {
        fesknee::formats::import::read_mot(t, Path::new("lab.mot"), None).is_ok()
    });
    never_panics("urdf", &file("urdf/leg.urdf"), 4, |t| {
        LegModel::from_str(t, Path::new("leg.urdf")).is_ok()
    });
    never_panics(
        "controller gains",
        r#"{"kp": 1.5, "ki": 2, "kd": 0.5, "derivative_tau_s": 0.1, "bias_us": 150}"#,
        9,
        |t| Design::from_json(ControllerKind::FfPid, t).is_ok(),
    );
    never_panics(
        "fuzzy PD gains",
        r#"{"s_error": 0.05, "s_rate": 0.01, "s_output_us": 200, "bias_us": 150, "derivative_tau_s": 0.1}"#,
        10,
        |t| Design::from_json(ControllerKind::Fuzzy, t).is_ok(),
    );
}

#[test]
fn limb_readers_never_panic() {
    // The lower-limb URDF, parsed and built into a world with the default subject.
    let s1 = Subject::load(&here("scenes/subjects/s1.toml")).unwrap();
    let side = SideBody {
        thigh_length_m: 0.42,
        thigh: fesknee::model::anthropometry::THIGH.segment(80.0, 0.42),
        shank_foot: s1.body(),
    };
    let setup = LimbSetup {
        left: side,
        right: side,
        locked: vec![("right_hip".into(), 0.3)],
        placement: rapier3d::prelude::Pose::IDENTITY,
        pelvis_mass_kg: 9.0,
    };
    never_panics("lower-limb urdf", &file("urdf/lower_limb.urdf"), 11, |t| {
        let Ok(limb) = LimbModel::from_str(t, Path::new("limb.urdf")) else {
            return false;
        };
        let mut world = Stepping {
            dt: 0.001,
            substeps: 1,
        }
        .world();
        limb.insert_into(&mut world, &setup).is_ok() && limb.visual_boxes(&setup).is_ok()
    });
    // A limb scene, built and stepped a little.
    let dir = std::env::temp_dir().join(format!("fesknee-robust-limb-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let valid = file("scenes/harness.toml")
        .replace(
            "\"subjects/s1-truth.toml\"",
            &format!("{:?}", here("scenes/subjects/s1-truth.toml")),
        )
        .replace(
            "\"../urdf/lower_limb.urdf\"",
            &format!("{:?}", here("urdf/lower_limb.urdf")),
        );
    let path = dir.join("limb.toml");
    never_panics("limb scene", &valid, 12, |t| {
        std::fs::write(&path, t).unwrap();
        let Ok(scene) = LimbScene::load(&path) else {
            return false;
        };
        let Ok(mut w) = scene.world() else {
            return false;
        };
        (0..20).all(|_| w.step().is_ok())
    });
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn scene_reader_never_panics() {
    let dir = std::env::temp_dir().join(format!("fesknee-robust-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let valid = file("scenes/fes-test.toml")
        .replace(
            "\"subjects/s1-truth.toml\"",
            &format!("{:?}", here("scenes/subjects/s1-truth.toml")),
        )
        .replace(
            "\"../urdf/leg.urdf\"",
            &format!("{:?}", here("urdf/leg.urdf")),
        );
    let path = dir.join("scene.toml");
    never_panics("scene", &valid, 5, |t| {
        std::fs::write(&path, t).unwrap();
        Scene::load(&path)
            .map(|s| (s.steps(), s.pulsewidth(2.0), s.moments().len()))
            .is_ok()
    });
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A complete model file as `fit active` writes one.
fn model_json() -> String {
    serde_json::to_string_pretty(&crate::common::complete_model()).unwrap()
}

#[test]
fn model_and_fis_readers_never_panic_and_what_they_accept_evaluates() {
    let state = KneeState {
        t: 0.5,
        theta: 0.6,
        omega: 1.0,
        pulsewidth_us: 250.0,
    };
    never_panics("model", &model_json(), 6, |t| {
        let Ok(m) = ModelFile::parse(t, Path::new("m.json")) else {
            return false;
        };
        if let Some(Ok(p)) = m.passive.as_ref().map(PassiveModel::moment) {
            let _ = fesknee::model::moments::KneeMoment::moment(&p, &state);
        }
        if let Some(Ok(a)) = m
            .active
            .as_ref()
            .map(|a| a.knee_moment(m.activation.as_ref()))
        {
            let _ = fesknee::model::moments::KneeMoment::moment(&a, &state);
        }
        if let Some(p) = &m.passive {
            let _ = p.fis().map(|f| fesknee::fuzzy::fis_file::to_fis(&f));
        }
        true
    });
    let passive = PassiveModel::regular(MfShape::Tri, 1.0 / 70.0, 1.0 / 300.0, 10.0, 0.9);
    let fis = fesknee::fuzzy::fis_file::to_fis(&passive.physical_fis().unwrap());
    never_panics("fis", &fis, 7, |t| {
        let Ok(f) = from_fis(t, "m.fis") else {
            return false;
        };
        let x = vec![10.0; f.inputs().len()];
        let _ = f.eval(&x);
        let cases = "angle,velocity\n1,2\n";
        let _ = fesknee::fuzzy::cases::parse_cases(cases, "in.csv", &f);
        true
    });
}

/// One to three random edits of binary `bytes`: a byte set to a random or extreme value, a
/// 32-bit or 16-bit field (tags, sizes, counts, dimensions, offsets) set to 0, −1 or a huge
/// count (either byte order), the file cut short, a range duplicated.
fn mutate_bytes(bytes: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut b = bytes.to_vec();
    for _ in 0..rng.random_range(1..=3) {
        if b.is_empty() {
            break;
        }
        let at = rng.random_range(0..b.len());
        match rng.random_range(0..5) {
            0 => b[at] = rng.random(),
            1 => {
                let word = [0u32, u32::MAX, 0x7fff_ffff, 1 << 20][rng.random_range(0..4)];
                let at = at & !3;
                if at + 4 <= b.len() {
                    b[at..at + 4].copy_from_slice(&word.to_le_bytes());
                }
            }
            2 => {
                let word = [0u16, u16::MAX, 0x7fff, 0x8000, 0x0100][rng.random_range(0..5)];
                let at = at & !1;
                if at + 2 <= b.len() {
                    let bytes = if rng.random_bool(0.5) {
                        word.to_le_bytes()
                    } else {
                        word.to_be_bytes()
                    };
                    b[at..at + 2].copy_from_slice(&bytes);
                }
            }
            3 => b.truncate(at),
            _ => {
                let end = (at + rng.random_range(1..64)).min(b.len());
                let piece = b[at..end].to_vec();
                b.splice(at..at, piece);
            }
        }
    }
    b
}

/// Feeds `CASES` mutations of `valid` to `read`, as [`never_panics`] does for text.
fn bytes_never_panic(name: &str, valid: &[u8], seed: u64, read: impl Fn(&[u8]) -> bool) {
    assert!(read(valid), "{name}: the valid file is refused");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut accepted = 0;
    for case in 0..CASES {
        let bytes = mutate_bytes(valid, &mut rng);
        match catch_unwind(AssertUnwindSafe(|| read(&bytes))) {
            Ok(ok) => accepted += usize::from(ok),
            Err(_) => panic!("{name}: case {case} (seed {seed}) panicked on {bytes:?}"),
        }
    }
    println!("{name}: {accepted} of {CASES} mutations accepted");
    assert!(
        accepted > 0 && accepted < CASES,
        "{name}: {accepted} accepted"
    );
}

#[test]
fn the_c3d_reader_never_panics() {
    use fesknee::formats::import::ImportOptions;
    use fesknee::formats::import::c3d::{C3dFile, read_c3d};
    // Real files of each processor and data type: every point and channel read, and a point
    // and a channel imported as a trial (markers in mm are no knee angle: those imports are
    // errors, which must not panic either).
    for (seed, file, angle, analog) in [
        (15, "pc_int.c3d", "RTH1:Z", "FX1"),
        (16, "dec_real.c3d", "LSK2:Y", "CH8"),
        (17, "sgi_real.c3d", "RTH3", "FZ1"),
        (18, "sgi_int.c3d", "LFT2:X", "CH7"),
    ] {
        let valid = std::fs::read(here("tests/data/c3d").join(file)).unwrap();
        let imports = [
            ImportOptions {
                angle: Some(angle.into()),
                ..Default::default()
            },
            ImportOptions {
                analog: Some(analog.into()),
                pulsewidth: Some("CH16".into()),
                ..Default::default()
            },
        ];
        bytes_never_panic(file, &valid, seed, |b| {
            for options in &imports {
                let _ = read_c3d(b, Path::new("lab.c3d"), options);
            }
            let Ok(c) = C3dFile::parse(b) else {
                return false;
            };
            for i in 0..c.points.len() {
                let _ = c.point(i);
            }
            for k in 0..c.analogs.len() {
                let _ = c.analog(k);
            }
            true
        });
    }
}

#[test]
fn the_mat_reader_never_panics() {
    use crate::import::mat5;
    use fesknee::formats::import::ImportOptions;
    let time: Vec<f64> = (0..6).map(|i| i as f64 * 0.05).collect();
    let values: Vec<f64> = time
        .iter()
        .chain(&[1.0, 2.0, 4.0, 8.0, 9.0, 9.5])
        .copied()
        .collect();
    let read = |b: &[u8]| {
        fesknee::formats::import::mat::read_mat(b, Path::new("lab.mat"), &ImportOptions::default())
            .is_ok()
    };
    for (seed, compressed) in [(13, false), (14, true)] {
        let w = mat5::Writer {
            big_endian: false,
            compressed,
        };
        let valid = w.file(&[w.text("who", "S1"), w.array("data", &[6, 2], &values)]);
        bytes_never_panic(
            &format!("mat (compressed {compressed})"),
            &valid,
            seed,
            read,
        );
    }
}

#[test]
fn the_stimulator_log_reader_never_panics() {
    use crate::import::mat5;
    use fesknee::formats::import::mat::read_columns;
    // time, current, pulsewidth: a log's repeated first time, a channel switched off.
    let log: Vec<f64> = [0.0, 0.0, 1.0, 2.0, 3.0, 4.0]
        .into_iter()
        .chain([0.0, 30.0, 30.0, 0.0, 30.0, 30.0])
        .chain([300.0, 0.0, 200.0, 250.0, 150.0, 0.0])
        .collect();
    let requests = [
        ("time", "stim:1"),
        ("pulsewidth", "stim:3"),
        ("current", "stim:2"),
    ];
    let read = |b: &[u8]| {
        read_columns(b, Path::new("log.mat"), &requests).is_ok_and(|c| {
            let log = fesknee::formats::stimulation::Log {
                times: &c[0].1,
                pulsewidths_us: &c[1].1,
                currents: Some(&c[2].1),
            };
            PulseTrain::from_log(&log, None).is_ok() && log.to_csv("log.mat").is_ok()
        })
    };
    let valid = mat5::file(&[mat5::double("stim", 6, 3, &log)]);
    bytes_never_panic("stimulator log", &valid, 15, read);
}

#[test]
fn session_reader_never_panics() {
    let dir = std::env::temp_dir().join(format!("fesknee-fuzz-session-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("p.csv"),
        "time_s,knee_angle_deg\n0,70\n0.05,69.5\n0.1,68\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("f.csv"),
        "time_s,knee_angle_deg,pulsewidth_us\n0,5,0\n0.05,5,200\n0.1,6,200\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("prog.csv"),
        "time_s,pulsewidth_us\n0,0\n1,300\n9,0\n",
    )
    .unwrap();
    let valid = "subject = \"S1\"\n[[trial]]\nkind = \"pendulum\"\nrole = \"fit\"\nfile = \"p.csv\"\nstart_s = 0\n[[trial]]\nkind = \"fes\"\nrole = \"history\"\nprogramme = \"prog.csv\"\nstart_s = 30\n[[trial]]\nname = \"later\"\nkind = \"fes\"\nrole = \"validate\"\nfile = \"f.csv\"\nstart_s = 90.5\n";
    let path = dir.join("session.toml");
    never_panics("session", valid, 11, |t| {
        fesknee::formats::session::Session::parse(t, &path)
            .map(|s| s.trials.iter().map(|t| t.end_s()).sum::<f64>())
            .is_ok()
    });
}
