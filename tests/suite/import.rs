//! Lab files in: OpenSim motion files (`.mot`, `.sto`) and MATLAB `.mat` files to trials, by
//! hand-computed cases and a round trip.

use std::path::Path;

use fesknee::formats::import::{AngleFrom, ImportOptions, read_mot, to_mot};
use fesknee::formats::trial::Trial;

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

/// A MATLAB level-5 `.mat` file, encoded here from the MathWorks format description ("MAT-File
/// Format", level 5): a 128-byte header, then one `miMATRIX` element per variable (array
/// flags, dimensions, name, real part), each sub-element padded to 8 bytes; little- or
/// big-endian, each variable optionally zlib-compressed into an `miCOMPRESSED` element (as
/// MATLAB's default `save -v7` writes). Independent of the reader under test (`matfile` only
/// reads).
pub(crate) mod mat5 {
    use std::io::Write as _;

    const MI_INT8: u32 = 1;
    const MI_UINT16: u32 = 4;
    const MI_INT32: u32 = 5;
    const MI_UINT32: u32 = 6;
    const MI_DOUBLE: u32 = 9;
    const MI_MATRIX: u32 = 14;
    const MI_COMPRESSED: u32 = 15;
    const MX_CHAR_CLASS: u32 = 4;
    const MX_DOUBLE_CLASS: u32 = 6;

    /// Byte order and compression of a file.
    #[derive(Clone, Copy)]
    pub struct Writer {
        pub big_endian: bool,
        pub compressed: bool,
    }

    pub const PLAIN: Writer = Writer {
        big_endian: false,
        compressed: false,
    };

    impl Writer {
        fn u32(self, v: u32) -> [u8; 4] {
            if self.big_endian {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        }

        fn element(self, kind: u32, data: &[u8]) -> Vec<u8> {
            let mut e = Vec::new();
            e.extend(self.u32(kind));
            e.extend(self.u32(data.len() as u32));
            e.extend(data);
            e.resize(e.len().div_ceil(8) * 8, 0);
            e
        }

        fn matrix(self, class: u32, name: &str, dims: &[usize], real: (u32, Vec<u8>)) -> Vec<u8> {
            let mut flags = self.u32(class).to_vec();
            flags.extend(self.u32(0));
            let dims: Vec<u8> = dims.iter().flat_map(|&d| self.u32(d as u32)).collect();
            let mut body = self.element(MI_UINT32, &flags);
            body.extend(self.element(MI_INT32, &dims));
            body.extend(self.element(MI_INT8, name.as_bytes()));
            body.extend(self.element(real.0, &real.1));
            let matrix = self.element(MI_MATRIX, &body);
            if !self.compressed {
                return matrix;
            }
            let mut z = libflate::zlib::Encoder::new(Vec::new()).unwrap();
            z.write_all(&matrix).unwrap();
            let z = z.finish().into_result().unwrap();
            let mut e = self.u32(MI_COMPRESSED).to_vec();
            e.extend(self.u32(z.len() as u32));
            e.extend(z);
            e
        }

        /// A double array of size `dims` from its values in column-major order.
        pub fn array(self, name: &str, dims: &[usize], column_major: &[f64]) -> Vec<u8> {
            assert_eq!(dims.iter().product::<usize>(), column_major.len());
            let real = column_major
                .iter()
                .flat_map(|v| {
                    if self.big_endian {
                        v.to_be_bytes()
                    } else {
                        v.to_le_bytes()
                    }
                })
                .collect();
            self.matrix(MX_DOUBLE_CLASS, name, dims, (MI_DOUBLE, real))
        }

        /// A text (char) row vector.
        pub fn text(self, name: &str, s: &str) -> Vec<u8> {
            let real = s
                .encode_utf16()
                .flat_map(|c| {
                    if self.big_endian {
                        c.to_be_bytes()
                    } else {
                        c.to_le_bytes()
                    }
                })
                .collect();
            self.matrix(MX_CHAR_CLASS, name, &[1, s.len()], (MI_UINT16, real))
        }

        /// The file: header, then the variables.
        pub fn file(self, variables: &[Vec<u8>]) -> Vec<u8> {
            let mut header = b"MATLAB 5.0 MAT-file, written by fesknee's tests".to_vec();
            header.resize(116, b' ');
            header.extend([0u8; 8]);
            // Version 0x0100 and the endian indicator "IM", in the writer's byte order.
            if self.big_endian {
                header.extend([0x01, 0x00, b'M', b'I']);
            } else {
                header.extend([0x00, 0x01, b'I', b'M']);
            }
            for v in variables {
                header.extend(v);
            }
            header
        }
    }

    /// A little-endian, uncompressed double matrix `rows × cols`.
    pub fn double(name: &str, rows: usize, cols: usize, column_major: &[f64]) -> Vec<u8> {
        PLAIN.array(name, &[rows, cols], column_major)
    }

    pub fn text(name: &str, s: &str) -> Vec<u8> {
        PLAIN.text(name, s)
    }

    pub fn file(variables: &[Vec<u8>]) -> Vec<u8> {
        PLAIN.file(variables)
    }
}

/// A two-column matrix `[time, q]` (column-major).
fn two_columns(name: &str, time: &[f64], q: &[f64]) -> Vec<u8> {
    let values: Vec<f64> = time.iter().chain(q).copied().collect();
    mat5::double(name, time.len(), 2, &values)
}

fn read_mat(bytes: &[u8], options: &ImportOptions) -> Result<Trial, String> {
    fesknee::formats::import::mat::read_mat(bytes, Path::new("lab.mat"), options)
        .map_err(|e| e.to_string())
}

#[test]
fn a_two_column_mat_matrix_measured_from_the_horizontal_becomes_a_trial() {
    let time = [0.0, 0.05, 0.1, 0.15];
    // From the horizontal, extension positive: released 20° below horizontal, swinging down.
    let q = [-20.0, -25.5, -40.25, -90.0];
    let bytes = mat5::file(&[
        mat5::text("subject", "S7"),
        two_columns("pendulum", &time, &q),
    ]);
    let options = ImportOptions {
        angle_from: AngleFrom::Horizontal,
        ..Default::default()
    };
    let t = read_mat(&bytes, &options).unwrap();
    assert_eq!(t.time_s, time.to_vec());
    // θ = q + 90°: 20° below horizontal is 70° from the hanging vertical.
    assert_eq!(t.knee_angle_deg, vec![70.0, 64.5, 49.75, 0.0]);
    assert_eq!(t.pulsewidth_us, None);
    assert_eq!(t.meta("source"), Some("lab.mat"));
    assert_eq!(t.meta("time"), Some("pendulum:1"));
    assert_eq!(t.meta("angle"), Some("pendulum:2"));
    assert_eq!(t.meta("angle_from"), Some("horizontal"));
    // Flexion positive from the horizontal: hanging is +90° of flexion, θ = 90° − q.
    let flexion: Vec<f64> = q.iter().map(|v| -v).collect();
    let bytes = mat5::file(&[two_columns("pendulum", &time, &flexion)]);
    let t = read_mat(
        &bytes,
        &ImportOptions {
            flexion_positive: true,
            ..options.clone()
        },
    )
    .unwrap();
    assert_eq!(t.knee_angle_deg, vec![70.0, 64.5, 49.75, 0.0]);
}

#[test]
fn an_imported_recording_keeps_its_four_decimals() {
    // A real pendulum recording's precision: 4 decimals, from the horizontal, at 1 kHz.
    let time = [0.0, 0.001, 0.002, 0.003, 0.004];
    let q = [-12.3456, 23.4561, 33.3333, -0.0001, 45.6789];
    let bytes = mat5::file(&[two_columns("pendulum", &time, &q)]);
    let options = ImportOptions {
        angle_from: AngleFrom::Horizontal,
        ..Default::default()
    };
    let csv = read_mat(&bytes, &options).unwrap().to_csv();
    // θ = q + 90°, by hand: the file's decimals and no others (23.4561 + 90 is
    // 113.45609999999999 in binary floating point, and 0.01° would round every one).
    let rows: Vec<&str> = csv.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(
        rows,
        [
            "time_s,knee_angle_deg",
            "0,77.6544",
            "0.001,113.4561",
            "0.002,123.3333",
            "0.003,89.9999",
            "0.004,135.6789",
        ]
    );
}

#[test]
fn mat_columns_come_from_named_vectors_rows_or_columns() {
    let t = [0.0, 0.04, 0.08, 0.12];
    // Named row and column vectors, a pulsewidth among them.
    let bytes = mat5::file(&[
        mat5::double("t", 1, 4, &t),
        mat5::double("knee", 4, 1, &[5.0, 12.0, 30.0, 41.0]),
        mat5::double("pw", 1, 4, &[0.0, 150.0, 250.0, 250.0]),
    ]);
    let options = ImportOptions {
        time: Some("t".into()),
        angle: Some("knee".into()),
        pulsewidth: Some("pw".into()),
        ..Default::default()
    };
    let trial = read_mat(&bytes, &options).unwrap();
    assert_eq!(trial.knee_angle_deg, vec![5.0, 12.0, 30.0, 41.0]);
    assert_eq!(trial.pulsewidth_us, Some(vec![0.0, 150.0, 250.0, 250.0]));
    // A 3×4 matrix saved as [t; q; pw] holds rows; columns picked by VAR:K.
    let rows = mat5::double(
        "d",
        3,
        4,
        // column-major of [[0, .04, .08, .12], [5, 12, 30, 41], [0, 150, 250, 250]]
        &[
            0.0, 5.0, 0.0, 0.04, 12.0, 150.0, 0.08, 30.0, 250.0, 0.12, 41.0, 250.0,
        ],
    );
    let options = ImportOptions {
        time: Some("d:1".into()),
        angle: Some("d:2".into()),
        pulsewidth: Some("d:3".into()),
        ..Default::default()
    };
    let from_rows = read_mat(&mat5::file(&[rows]), &options).unwrap();
    assert_eq!(from_rows.time_s, trial.time_s);
    assert_eq!(from_rows.knee_angle_deg, trial.knee_angle_deg);
    assert_eq!(from_rows.pulsewidth_us, trial.pulsewidth_us);
}

#[test]
fn bad_mat_files_name_the_file_and_the_variable() {
    let time = [0.0, 0.05, 0.1];
    let good = two_columns("data", &time, &[1.0, 2.0, 3.0]);
    let named = |angle: &str| ImportOptions {
        angle: Some(angle.into()),
        ..Default::default()
    };
    let cases: Vec<(Vec<u8>, ImportOptions, &str)> = vec![
        (
            mat5::file(std::slice::from_ref(&good)),
            named("knee"),
            "lab.mat: option `angle`: no numeric variable `knee` (its numeric variables: data (3×2)",
        ),
        (
            mat5::file(&[good.clone(), mat5::text("label", "left knee")]),
            named("label"),
            "lab.mat: option `angle`: no numeric variable `label` (its numeric variables: data (3×2); \
             text, cell and struct variables are not read)",
        ),
        (
            mat5::file(std::slice::from_ref(&good)),
            named("data"),
            "lab.mat: option `angle`: variable `data` is a 3×2 matrix; name one of its 2 columns, e.g. \
             option `angle` data:1",
        ),
        (
            mat5::file(std::slice::from_ref(&good)),
            named("data:3"),
            "lab.mat: option `angle`: variable `data` (3×2) has 2 columns, not 3",
        ),
        (
            mat5::file(std::slice::from_ref(&good)),
            named("data:0"),
            "lab.mat: option `angle` `data:0`: the column must be a whole number from 1, got `0`",
        ),
        (
            mat5::file(&[
                mat5::double("t", 1, 3, &time),
                mat5::double("q", 1, 3, &time),
            ]),
            ImportOptions::default(),
            "lab.mat: option `time` (default 1): no matrix of two or more columns to read by column \
             number; name the variables with option `time` and option `angle` (its numeric variables: t \
             (1×3), q (1×3))",
        ),
        (
            mat5::file(&[two_columns("data", &[0.0, 0.1, 0.1], &[1.0, 2.0, 3.0])]),
            ImportOptions::default(),
            "lab.mat: sample 3 (time 0.1): time_s: 0.1 does not increase (previous 0.1)",
        ),
        (
            b"time,angle\n0,1\n".to_vec(),
            ImportOptions::default(),
            "lab.mat: not a MATLAB level-5 .mat file",
        ),
        (
            mat5::file(std::slice::from_ref(&good))[..170].to_vec(),
            ImportOptions::default(),
            "lab.mat: cut short: variable 1 (at byte 128) needs 112 bytes, the file has 42",
        ),
    ];
    for (bytes, options, want) in cases {
        let err = read_mat(&bytes, &options).unwrap_err();
        assert!(err.starts_with(want), "got: {err}\nwant: {want}");
    }
}

#[test]
fn options_that_do_not_apply_are_refused_by_name() {
    let dir = std::env::temp_dir().join(format!("fesknee-import-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("trial.csv");
    std::fs::write(&csv, "time_s,knee_angle_deg\n0,10\n0.05,11\n").unwrap();
    let err = fesknee::formats::import::load_trial(
        &csv,
        &ImportOptions {
            angle_from: AngleFrom::Horizontal,
            ..Default::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.ends_with(
            "trial.csv: option `angle_from` does not apply to trial CSV files (it is already a trial)"
        ),
        "{err}"
    );
    let c3d = dir.join("gait.c3d");
    std::fs::write(&c3d, [0u8; 512]).unwrap();
    let err = fesknee::formats::import::load_trial(
        &c3d,
        &ImportOptions {
            time: Some("1".into()),
            ..Default::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.ends_with(
            "gait.c3d: option `time` does not apply to C3D files (its time comes from the file's point \
             and analog rates)"
        ),
        "{err}"
    );
    let err = fesknee::formats::import::load_trial(&c3d, &ImportOptions::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("gait.c3d: not a C3D file"), "{err}");
    let mat = dir.join("lab.mat");
    let err = fesknee::formats::import::load_trial(
        &mat,
        &ImportOptions {
            analog: Some("Angle".into()),
            ..Default::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.ends_with("lab.mat: option `analog` does not apply to MATLAB files (it holds variables, not channels; option `angle` names the variable or column)"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn compressed_and_big_endian_mat_files_read_the_same() {
    let time = [0.0, 0.05, 0.1, 0.15];
    let q = [-20.0, -25.5, -40.25, -90.0];
    let values: Vec<f64> = time.iter().chain(&q).copied().collect();
    let options = ImportOptions {
        angle_from: AngleFrom::Horizontal,
        ..Default::default()
    };
    for (big_endian, compressed) in [(false, true), (true, false), (true, true)] {
        let w = mat5::Writer {
            big_endian,
            compressed,
        };
        let bytes = w.file(&[w.text("who", "S7"), w.array("pendulum", &[4, 2], &values)]);
        let t = read_mat(&bytes, &options).unwrap();
        assert_eq!(
            t.time_s,
            time.to_vec(),
            "big-endian {big_endian}, compressed {compressed}"
        );
        assert_eq!(t.knee_angle_deg, vec![70.0, 64.5, 49.75, 0.0]);
    }
}

#[test]
fn a_mat_variable_without_columns_matters_only_when_named() {
    let time = [0.0, 0.05, 0.1];
    let bytes = mat5::file(&[
        mat5::PLAIN.array("cube", &[2, 2, 2], &[0.0; 8]),
        two_columns("data", &time, &[0.5, 0.6, 0.7]),
    ]);
    // In radians, converted: 0.5 rad = 28.6479°.
    let t = read_mat(
        &bytes,
        &ImportOptions {
            radians: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert!((t.knee_angle_deg[0] - 0.5f64.to_degrees()).abs() < 1e-12);
    assert_eq!(t.meta("angle_unit"), Some("rad"));
    let err = read_mat(
        &bytes,
        &ImportOptions {
            angle: Some("cube".into()),
            ..Default::default()
        },
    )
    .unwrap_err();
    assert_eq!(
        err,
        "lab.mat: option `angle`: variable `cube` is 2×2×2: only vectors and matrices hold columns"
    );
    // The defaults are named when they fail.
    let vectors = mat5::file(&[mat5::double("t", 1, 3, &time)]);
    let err = read_mat(
        &vectors,
        &ImportOptions {
            time: Some("t".into()),
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(
        err.starts_with("lab.mat: option `angle` (default 2): no matrix of two or more columns"),
        "{err}"
    );
    // A converted angle out of range names its source.
    let wild = mat5::file(&[two_columns("data", &time, &[10.0, 120.0, 150.0])]);
    let err = read_mat(
        &wild,
        &ImportOptions {
            angle_from: AngleFrom::Horizontal,
            ..Default::default()
        },
    )
    .unwrap_err();
    assert_eq!(
        err,
        "lab.mat: sample 2 (time 0.05): the knee angle from `data:2`: 210 is outside ±180°"
    );
}
