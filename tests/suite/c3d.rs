//! C3D files: the reader against the values two independent readers give on real sample files
//! (ezc3d 1.7.2, the Python `c3d` package 0.6.0: `tests/data/c3d/README.md`), in every
//! processor format and data type; imports of points and analog channels against values
//! computed by hand from files written here from the format description.

use std::path::{Path, PathBuf};

use fesknee::formats::import::c3d::{C3dFile, Processor};
use fesknee::formats::import::{AngleFrom, ImportOptions};
use fesknee::formats::trial::Trial;

/// C3D files written from C3D.org's format description: a header block, a parameter section
/// (groups POINT and ANALOG), then the frames.
pub(crate) mod c3dw {
    use fesknee::formats::import::c3d::Processor;

    pub struct Point {
        pub label: &'static str,
        /// X, Y, Z per frame; `None`: invalid (residual −1).
        pub frames: Vec<Option<[f64; 3]>>,
    }

    pub struct Analog {
        pub label: &'static str,
        pub unit: &'static str,
        pub scale: f32,
        pub offset: i16,
        /// Stored values, `per_frame` a frame.
        pub raw: Vec<f64>,
    }

    pub struct Writer {
        pub processor: Processor,
        /// `POINT:SCALE`: positive for integer data, negative for floats.
        pub scale: f32,
        pub point_rate: f32,
        pub first_frame: u16,
        pub per_frame: usize,
        pub gen_scale: f32,
    }

    impl Writer {
        fn u16(&self, v: u16) -> [u8; 2] {
            match self.processor {
                Processor::Mips => v.to_be_bytes(),
                _ => v.to_le_bytes(),
            }
        }

        fn i16(&self, v: i16) -> [u8; 2] {
            self.u16(v as u16)
        }

        fn f32(&self, v: f32) -> [u8; 4] {
            match self.processor {
                Processor::Intel => v.to_le_bytes(),
                Processor::Mips => v.to_be_bytes(),
                // VAX F-floating: 4 × the IEEE value, 16-bit words swapped.
                Processor::Dec => {
                    let b = (v * 4.0).to_le_bytes();
                    [b[2], b[3], b[0], b[1]]
                }
            }
        }

        /// A parameter record: name, group id, the offset to the next record, type, dims,
        /// data, an empty description.
        fn parameter(&self, group: i8, name: &str, kind: i8, dims: &[u8], data: &[u8]) -> Vec<u8> {
            let mut r = vec![name.len() as u8, group as u8];
            r.extend(name.as_bytes());
            let next = 2 + 2 + dims.len() + data.len() + 1;
            r.extend(self.i16(next as i16));
            r.extend([kind as u8, dims.len() as u8]);
            r.extend(dims);
            r.extend(data);
            r.push(0);
            r
        }

        fn group(&self, id: i8, name: &str) -> Vec<u8> {
            let mut r = vec![name.len() as u8, (-id) as u8];
            r.extend(name.as_bytes());
            r.extend(self.i16(3));
            r.push(0);
            r
        }

        fn int(&self, group: i8, name: &str, v: i16) -> Vec<u8> {
            self.parameter(group, name, 2, &[], &self.i16(v))
        }

        fn float(&self, group: i8, name: &str, v: &[f32]) -> Vec<u8> {
            let data: Vec<u8> = v.iter().flat_map(|&x| self.f32(x)).collect();
            let dims = if v.len() == 1 {
                vec![]
            } else {
                vec![v.len() as u8]
            };
            self.parameter(group, name, 4, &dims, &data)
        }

        fn text(&self, group: i8, name: &str, v: &[&str]) -> Vec<u8> {
            let width = v.iter().map(|s| s.len()).max().unwrap_or(1).max(1);
            let data: Vec<u8> = v
                .iter()
                .flat_map(|s| format!("{s:width$}").into_bytes())
                .collect();
            self.parameter(group, name, -1, &[width as u8, v.len() as u8], &data)
        }

        fn value(&self, v: f64) -> Vec<u8> {
            if self.scale > 0.0 {
                self.i16(v.round() as i16).to_vec()
            } else {
                self.f32(v as f32).to_vec()
            }
        }

        pub fn file(&self, points: &[Point], analogs: &[Analog]) -> Vec<u8> {
            let frames = points
                .first()
                .map(|p| p.frames.len())
                .unwrap_or_else(|| analogs[0].raw.len() / self.per_frame);
            let analog_rate = self.point_rate * self.per_frame as f32;
            let labels: Vec<&str> = points.iter().map(|p| p.label).collect();
            let channels: Vec<&str> = analogs.iter().map(|a| a.label).collect();
            let units: Vec<&str> = analogs.iter().map(|a| a.unit).collect();
            let scales: Vec<f32> = analogs.iter().map(|a| a.scale).collect();
            let offsets: Vec<u8> = analogs.iter().flat_map(|a| self.i16(a.offset)).collect();
            let mut records = [
                self.group(1, "POINT"),
                self.int(1, "USED", points.len() as i16),
                self.float(1, "SCALE", &[self.scale]),
                self.float(1, "RATE", &[self.point_rate]),
                self.int(1, "FRAMES", frames as i16),
                self.text(1, "LABELS", &labels),
                self.group(2, "ANALOG"),
                self.int(2, "USED", analogs.len() as i16),
                self.float(2, "RATE", &[analog_rate]),
                self.float(2, "GEN_SCALE", &[self.gen_scale]),
                self.text(2, "LABELS", &channels),
                self.text(2, "UNITS", &units),
                self.float(2, "SCALE", &scales),
                self.parameter(2, "OFFSET", 2, &[analogs.len() as u8], &offsets),
            ]
            .concat();
            records.extend([0, 0]);
            let nblocks = (4 + records.len()).div_ceil(512);
            let processor = match self.processor {
                Processor::Intel => 84,
                Processor::Dec => 85,
                Processor::Mips => 86,
            };
            let mut parameters = vec![1, 0x50, nblocks as u8, processor];
            parameters.extend(records);
            parameters.resize(nblocks * 512, 0);
            let data_block = 2 + nblocks;
            let mut header = vec![0u8; 512];
            let mut put = |at: usize, b: &[u8]| header[at..at + b.len()].copy_from_slice(b);
            put(0, &[2, 0x50]);
            put(2, &self.u16(points.len() as u16));
            put(4, &self.u16((analogs.len() * self.per_frame) as u16));
            put(6, &self.u16(self.first_frame));
            put(8, &self.u16(self.first_frame + frames as u16 - 1));
            put(12, &self.f32(self.scale));
            put(16, &self.u16(data_block as u16));
            put(18, &self.u16(self.per_frame as u16));
            put(20, &self.f32(self.point_rate));
            let mut out = header;
            out.extend(parameters);
            for f in 0..frames {
                for p in points {
                    let (xyz, residual) = match p.frames[f] {
                        Some(xyz) => (xyz, 0.0),
                        None => ([0.0; 3], -1.0),
                    };
                    let unit = if self.scale > 0.0 {
                        f64::from(self.scale)
                    } else {
                        1.0
                    };
                    for v in xyz {
                        out.extend(self.value(v / unit));
                    }
                    out.extend(self.value(residual));
                }
                for k in 0..self.per_frame {
                    for a in analogs {
                        out.extend(self.value(a.raw[f * self.per_frame + k]));
                    }
                }
            }
            let padded = out.len().div_ceil(512) * 512;
            out.resize(padded, 0);
            out
        }
    }
}

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/c3d")
        .join(name)
}

/// Reference series of `reference/NAME.txt`: (`point` or `analog`, label, axis or step,
/// values; `None` where the point is invalid).
type Series = (String, String, String, Vec<Option<f64>>);

fn reference(name: &str) -> Vec<Series> {
    std::fs::read_to_string(data(&format!("reference/{name}.txt")))
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let mut f = l.split(' ');
            let mut next = || f.next().unwrap().to_string();
            let (kind, label, which) = (next(), next().replace('_', " "), next());
            let values = f.map(|v| (v != "-").then(|| v.parse().unwrap())).collect();
            (kind, label, which, values)
        })
        .collect()
}

/// Every reference series read the same, to the file's float32 precision.
fn matches_reference(file: &C3dFile, series: &[Series], what: &str) {
    assert!(!series.is_empty());
    for (kind, label, which, want) in series {
        let got: Vec<Option<f64>> = if kind == "point" {
            let i = file.points.iter().position(|l| l == label).unwrap();
            let k = ["X", "Y", "Z"].iter().position(|a| a == which).unwrap();
            file.point(i).iter().map(|p| p.map(|p| p[k])).collect()
        } else {
            let c = file.analogs.iter().position(|l| l == label).unwrap();
            let step: usize = which.parse().unwrap();
            file.analog(c).into_iter().step_by(step).map(Some).collect()
        };
        assert_eq!(got.len(), want.len(), "{what}: {kind} {label} {which}");
        for (i, (g, w)) in got.iter().zip(want).enumerate() {
            let ok = match (g, w) {
                (Some(g), Some(w)) => (g - w).abs() <= 1e-6 * w.abs().max(1.0),
                (None, None) => true,
                _ => false,
            };
            assert!(
                ok,
                "{what}: {kind} {label} {which}[{i}]: {g:?}, reference {w:?}"
            );
        }
    }
}

#[test]
fn the_six_formats_of_one_trial_read_as_the_reference_readers_read_them() {
    for (file, processor, integer, reference_name) in [
        ("pc_int.c3d", Processor::Intel, true, "sample02_int"),
        ("sgi_int.c3d", Processor::Mips, true, "sample02_int"),
        ("dec_int.c3d", Processor::Dec, true, "sample02_dec_int"),
        ("pc_real.c3d", Processor::Intel, false, "sample02_real"),
        ("dec_real.c3d", Processor::Dec, false, "sample02_real"),
        ("sgi_real.c3d", Processor::Mips, false, "sample02_real"),
    ] {
        let bytes = std::fs::read(data(file)).unwrap();
        let c = C3dFile::parse(&bytes).unwrap();
        assert_eq!((c.processor, c.integer), (processor, integer), "{file}");
        // The readme of C3D.org's Sample02: 36 markers at 50 Hz, 16 channels at 200 Hz.
        assert_eq!((c.points.len(), c.analogs.len(), c.frames), (36, 16, 10));
        assert_eq!(
            (c.point_rate, c.analog_rate(), c.first_frame),
            (50.0, 200.0, 1)
        );
        assert_eq!(
            (c.points[0].as_str(), c.analogs[15].as_str()),
            ("RFT1", "CH16")
        );
        let series = reference(reference_name);
        // Every point and channel the file holds.
        assert_eq!(series.len(), 36 * 3 + 16, "{file}");
        matches_reference(&c, &series, file);
    }
}

#[test]
fn a_vicon_gait_trial_and_a_dynamometer_read_as_ezc3d_reads_them() {
    let bytes = std::fs::read(data("cgm24_walking_excerpt.c3d")).unwrap();
    let c = C3dFile::parse(&bytes).unwrap();
    assert_eq!((c.points.len(), c.analogs.len(), c.frames), (171, 6, 10));
    assert_eq!(
        (c.point_rate, c.analog_rate(), c.first_frame),
        (100.0, 1000.0, 63)
    );
    assert_eq!(c.angle_units.as_deref(), Some("deg"));
    matches_reference(&c, &reference("cgm24_walking"), "cgm24");
    let bytes = std::fs::read(data("mega_isokinetic_excerpt.c3d")).unwrap();
    let c = C3dFile::parse(&bytes).unwrap();
    assert_eq!((c.points.len(), c.frames, c.point_rate), (0, 2, 1.0));
    assert_eq!(c.analog_rate(), 1250.0);
    assert_eq!(
        c.analogs,
        ["Vastus medialis", "Vastus lateralis", "Angle", "Torque"]
    );
    // The file's Latin-1 degree sign.
    assert_eq!(c.analog_units, ["uV", "uV", "°", "Nm"]);
    matches_reference(&c, &reference("mega_isokinetic"), "mega");
}

#[test]
fn knee_angles_import_from_a_point_or_an_analog_channel() {
    // LKneeAngles X is the flexion: θ = 90° − X (flexion positive, from the horizontal).
    let options = ImportOptions {
        angle: Some("LKneeAngles".into()),
        angle_from: AngleFrom::Horizontal,
        flexion_positive: true,
        ..Default::default()
    };
    let trial =
        fesknee::formats::import::load_trial(&data("cgm24_walking_excerpt.c3d"), &options).unwrap();
    let flexion = &reference("cgm24_walking")
        .into_iter()
        .find(|(k, l, a, _)| k == "point" && l == "LKneeAngles" && a == "X")
        .unwrap()
        .3;
    assert_eq!(trial.len(), 10);
    for (i, (t, a)) in trial.time_s.iter().zip(&trial.knee_angle_deg).enumerate() {
        assert_eq!(*t, i as f64 / 100.0);
        // To the file's float32 precision (7 digits).
        let want = 90.0 - flexion[i].unwrap();
        assert!(
            (a - want).abs() <= 1e-6 * want.abs(),
            "sample {i}: {a} vs {want}"
        );
    }
    assert_eq!(trial.meta("angle"), Some("point LKneeAngles:X"));
    assert_eq!(trial.meta("c3d"), Some("intel float"));
    assert_eq!(trial.meta("first_frame"), Some("63"));
    assert_eq!(trial.meta("file_units"), Some("deg"));
    // The dynamometer's angle channel at its 1250 Hz, as the file has it.
    let options = ImportOptions {
        analog: Some("Angle".into()),
        ..Default::default()
    };
    let trial =
        fesknee::formats::import::load_trial(&data("mega_isokinetic_excerpt.c3d"), &options)
            .unwrap();
    let angle = &reference("mega_isokinetic")
        .into_iter()
        .find(|(_, l, _, _)| l == "Angle")
        .unwrap()
        .3;
    assert_eq!(trial.len(), 2500);
    for (i, (t, a)) in trial.time_s.iter().zip(&trial.knee_angle_deg).enumerate() {
        assert_eq!(*t, i as f64 / 1250.0);
        let want = angle[i].unwrap();
        assert!(
            (a - want).abs() <= 1e-6 * want.abs(),
            "sample {i}: {a} vs {want}"
        );
    }
    assert_eq!(trial.meta("angle"), Some("analog Angle"));
    assert_eq!(trial.meta("analog_rate_hz"), Some("1250"));
    // Written out, a float32 sample keeps its 7 digits, not the binary expansion.
    let csv = trial.to_csv();
    assert!(csv.contains("\n0.0008,"), "{}", &csv[..400]);
    let back = Trial::parse(&csv, Path::new("back.csv")).unwrap();
    assert_eq!(back.knee_angle_deg, trial.knee_angle_deg);
}

/// `got` is `want` to rounding (scales such as 0.05 have no exact binary value).
fn close(got: &[f64], want: &[f64], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: {got:?} vs {want:?}");
    for (g, w) in got.iter().zip(want) {
        assert!(
            (g - w).abs() <= 1e-9 * w.abs().max(1.0),
            "{what}: {got:?} vs {want:?}"
        );
    }
}

/// Files of every processor and data type with an invalid frame, an offset channel and a
/// pulsewidth channel, and what each sample must read as, computed by hand.
#[test]
fn written_files_read_as_computed_by_hand() {
    use c3dw::{Analog, Point, Writer};
    for processor in [Processor::Intel, Processor::Dec, Processor::Mips] {
        for scale in [0.01f32, -1.0] {
            let w = Writer {
                processor,
                scale,
                point_rate: 20.0,
                first_frame: 5,
                per_frame: 2,
                gen_scale: 2.0,
            };
            // Flexion 30.25°, 31.5° (invalid), 33°, 36.75°.
            let flexion = [Some(30.25), None, Some(33.0), Some(36.75)];
            let point = Point {
                label: "RKneeAngles",
                frames: flexion.iter().map(|f| f.map(|f| [f, 1.5, -2.0])).collect(),
            };
            // Goniometer: raw 2048 + 100 k, scale 0.05, offset 2048, gen_scale 2: 10 k degrees.
            let gonio = Analog {
                label: "Gonio",
                unit: "deg",
                scale: 0.05,
                offset: 2048,
                raw: (0..8).map(|k| 2048.0 + 100.0 * k as f64).collect(),
            };
            // Pulsewidth: raw 25 k, scale 1, gen_scale 2: 50 k µs.
            let pw = Analog {
                label: "PW",
                unit: "us",
                scale: 1.0,
                offset: 0,
                raw: (0..8).map(|k| 25.0 * k as f64).collect(),
            };
            let bytes = w.file(&[point], &[gonio, pw]);
            let what = format!("{processor:?}, scale {scale}");
            let file = C3dFile::parse(&bytes).unwrap();
            let tens = [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0];
            close(&file.analog(0), &tens, &what);
            assert!(file.analog(2).is_empty() && file.point(1).is_empty());
            let dir = std::env::temp_dir().join(format!("fesknee-c3d-{}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap();
            let path = dir.join("written.c3d");
            std::fs::write(&path, &bytes).unwrap();
            let point_options = ImportOptions {
                angle: Some("RKneeAngles:X".into()),
                pulsewidth: Some("PW".into()),
                flexion_positive: true,
                angle_from: AngleFrom::Horizontal,
                ..Default::default()
            };
            let t = fesknee::formats::import::load_trial(&path, &point_options).unwrap();
            // Frames 0, 2, 3 at 20 Hz, from the first kept; θ = 90 − flexion; the pulsewidth
            // at each frame's first analog sample (2 k of frame k).
            assert_eq!(t.time_s, [0.0, 0.1, 0.15], "{what}");
            close(&t.knee_angle_deg, &[59.75, 57.0, 53.25], &what);
            close(
                t.pulsewidth_us.as_ref().unwrap(),
                &[0.0, 200.0, 300.0],
                &what,
            );
            assert_eq!(t.meta("invalid_frames"), Some("1"));
            assert_eq!(t.meta("first_frame"), Some("5"));
            let options = ImportOptions {
                angle: Some("RKneeAngles:Z".into()),
                ..Default::default()
            };
            let t = fesknee::formats::import::load_trial(&path, &options).unwrap();
            close(&t.knee_angle_deg, &[-2.0, -2.0, -2.0], &what);
            let options = ImportOptions {
                analog: Some("Gonio".into()),
                ..Default::default()
            };
            let t = fesknee::formats::import::load_trial(&path, &options).unwrap();
            let times: Vec<f64> = (0..8).map(|k| k as f64 / 40.0).collect();
            assert_eq!(t.time_s, times, "{what}");
            close(&t.knee_angle_deg, &tens, &what);
            // The channel's unit is deg.
            let options = ImportOptions {
                radians: true,
                ..options
            };
            let err = fesknee::formats::import::load_trial(&path, &options).unwrap_err();
            assert!(
                err.to_string().ends_with(
                    "written.c3d: option `radians`: `Gonio` is in deg (the file says so)"
                ),
                "{err}"
            );
            std::fs::remove_dir_all(&dir).ok();
        }
    }
}

#[test]
fn bad_c3d_files_and_names_are_errors_that_say_why() {
    let path = data("cgm24_walking_excerpt.c3d");
    let bytes = std::fs::read(&path).unwrap();
    let read = |bytes: &[u8], options: &ImportOptions| {
        fesknee::formats::import::c3d::read_c3d(bytes, Path::new("gait.c3d"), options)
            .unwrap_err()
            .to_string()
    };
    let named = |angle: &str| ImportOptions {
        angle: Some(angle.into()),
        ..Default::default()
    };
    let cases: Vec<(Vec<u8>, ImportOptions, &str)> = vec![
        (
            bytes.clone(),
            ImportOptions::default(),
            "gait.c3d: name the knee angle: option `angle` POINT[:AXIS] (points with angles: \
             LHipAngles, ",
        ),
        (
            bytes.clone(),
            named("LKneeAngle"),
            "gait.c3d: option `angle`: no point `LKneeAngle` (points with angles: LHipAngles, ",
        ),
        (
            bytes.clone(),
            named("LKneeAngles:W"),
            "gait.c3d: option `angle` `LKneeAngles:W`: the axis must be X, Y or Z (or 1, 2, 3), got `W`",
        ),
        (
            bytes.clone(),
            ImportOptions {
                analog: Some("Angle".into()),
                ..Default::default()
            },
            "gait.c3d: option `analog`: no analog channel `Angle` (its channels: Force.Fx1, Force.Fy1, \
             Force.Fz1, Moment.Mx1, Moment.My1, Moment.Mz1)",
        ),
        (
            bytes[..bytes.len() - 3000].to_vec(),
            named("LKneeAngles"),
            "gait.c3d: cut short: 10 frames of 2976 bytes need 29760 bytes from byte 32768, \
             the file has 27208",
        ),
        (
            bytes[..600].to_vec(),
            named("LKneeAngles"),
            "gait.c3d: cut short: ",
        ),
        (
            b"MATLAB 5.0".to_vec(),
            named("LKneeAngles"),
            "gait.c3d: not a C3D file",
        ),
        // POINT:ANGLE_UNITS says deg.
        (
            bytes.clone(),
            ImportOptions {
                radians: true,
                ..named("LKneeAngles")
            },
            "gait.c3d: option `radians`: `LKneeAngles:X` is in deg (the file says so)",
        ),
    ];
    for (bytes, options, want) in cases {
        let err = read(&bytes, &options);
        assert!(err.starts_with(want), "got: {err}\nwant: {want}");
    }
}

#[test]
fn a_point_is_found_with_or_without_the_subject_vicon_prefixes() {
    use c3dw::{Point, Writer};
    let w = Writer {
        processor: Processor::Intel,
        scale: -1.0,
        point_rate: 100.0,
        first_frame: 1,
        per_frame: 1,
        gen_scale: 1.0,
    };
    let point = |label| Point {
        label,
        frames: vec![Some([20.0, 1.0, 2.0]), Some([21.0, 1.0, 2.0])],
    };
    let bytes = w.file(&[point("S1:LKneeAngles"), point("S1:RKneeAngles")], &[]);
    let read = |angle: &str| {
        let options = ImportOptions {
            angle: Some(angle.into()),
            ..Default::default()
        };
        fesknee::formats::import::c3d::read_c3d(&bytes, Path::new("s1.c3d"), &options)
            .map(|t| t.knee_angle_deg)
            .map_err(|e| e.to_string())
    };
    for angle in [
        "S1:LKneeAngles",
        "S1:LKneeAngles:X",
        "LKneeAngles",
        "LKneeAngles:1",
    ] {
        assert_eq!(read(angle).unwrap(), [20.0, 21.0], "{angle}");
    }
    assert_eq!(read("LKneeAngles:Y").unwrap(), [1.0, 1.0]);
    assert!(
        read("KneeAngles")
            .unwrap_err()
            .starts_with("s1.c3d: option `angle`: no point `KneeAngles` (points with angles: S1:LKneeAngles, S1:RKneeAngles;")
    );
}
