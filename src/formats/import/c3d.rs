//! C3D motion-capture files (Vicon, Qualisys, BTS, dynamometers), read from C3D.org's format
//! description: 512-byte blocks; a header block; a parameter section of groups (`POINT`,
//! `ANALOG`, …) and their parameters; then the data, frame after frame: every point's
//! X, Y, Z and residual word, then the analog samples of that frame (sample after sample,
//! each with every channel in turn). Numbers are in the byte order and float format of the processor
//! that wrote the file (Intel and DEC little-endian, MIPS big-endian; DEC floats are VAX
//! F-floating), as integers (scaled by `POINT:SCALE`) or floats (a negative scale).
//!
//! Written here rather than taken from a crate (`c3dio` 0.8 panics on about 2 % of damaged
//! files) so that no damaged file can panic it: every offset, count and size is checked
//! against the bytes there are before it is used.
//! A knee angle comes from a point (a model output such as Vicon's `LKneeAngles`, whose X is
//! the flexion in degrees) at the point rate, or from an analog channel (a goniometer, a
//! dynamometer's angle) at the analog rate, converted to a trial like a `.mat` angle.

use std::path::Path;

use super::{Columns, ImportError, ImportOptions};
use crate::formats::trial::Trial;

const BLOCK: usize = 512;
/// The most frames or samples a trial holds from a file: an hour at 10 kHz.
const MAX_SAMPLES: u64 = 36_000_000;

/// The processor that wrote a file: its byte order and float format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Processor {
    Intel,
    Dec,
    Mips,
}

impl Processor {
    pub fn name(self) -> &'static str {
        match self {
            Processor::Intel => "intel",
            Processor::Dec => "dec",
            Processor::Mips => "mips",
        }
    }

    fn u16(self, b: [u8; 2]) -> u16 {
        match self {
            Processor::Mips => u16::from_be_bytes(b),
            _ => u16::from_le_bytes(b),
        }
    }

    fn f32(self, b: [u8; 4]) -> f32 {
        match self {
            Processor::Intel => f32::from_le_bytes(b),
            Processor::Mips => f32::from_be_bytes(b),
            // VAX F-floating: two little-endian 16-bit words, the sign, exponent and high
            // mantissa in the first; its exponent bias is 2 more than IEEE's (a factor 4).
            Processor::Dec => f32::from_le_bytes([b[2], b[3], b[0], b[1]]) / 4.0,
        }
    }
}

/// A float32 as the shortest decimal that gives it back: the file holds 7 digits, and a
/// scale of 0.01 is 0.01, not 0.009999999776.
fn decimal(v: f32) -> f64 {
    v.to_string().parse().unwrap_or(f64::NAN)
}

/// Checked reads from the file's bytes.
struct Bytes<'a> {
    b: &'a [u8],
    processor: Processor,
}

impl Bytes<'_> {
    fn get<const N: usize>(&self, at: usize, what: &str) -> Result<[u8; N], String> {
        at.checked_add(N)
            .and_then(|end| self.b.get(at..end))
            .and_then(|s| s.try_into().ok())
            .ok_or_else(|| {
                format!(
                    "cut short: {what} at byte {at} needs {N} bytes, the file has {}",
                    self.b.len()
                )
            })
    }

    fn u16(&self, at: usize, what: &str) -> Result<u16, String> {
        Ok(self.processor.u16(self.get(at, what)?))
    }

    fn i16(&self, at: usize, what: &str) -> Result<i16, String> {
        Ok(self.u16(at, what)? as i16)
    }

    fn f32(&self, at: usize, what: &str) -> Result<f64, String> {
        Ok(decimal(self.processor.f32(self.get(at, what)?)))
    }
}

/// A parameter's values.
#[derive(Debug, Clone, PartialEq)]
enum Values {
    /// Characters, as strings of the first dimension (one string for one dimension).
    Text(Vec<String>),
    Numbers(Vec<f64>),
}

/// A parameter record: where its values are, read only when asked for (a damaged section's
/// records can overlap, and decoding them all could cost the square of its size).
#[derive(Debug, Clone)]
struct Parameter {
    group: String,
    name: String,
    /// −1 characters, 1 bytes, 2 16-bit integers, 4 floats.
    kind: i8,
    /// The first dimension (a string's width).
    width: usize,
    data: std::ops::Range<usize>,
}

impl Parameter {
    fn values(&self, bytes: &Bytes) -> Values {
        let data = &bytes.b[self.data.clone()];
        let p = bytes.processor;
        match self.kind {
            -1 => Values::Text(data.chunks(self.width.max(1)).map(text).collect()),
            1 => Values::Numbers(data.iter().map(|&v| f64::from(v)).collect()),
            2 => Values::Numbers(
                data.chunks_exact(2)
                    .map(|c| f64::from(p.u16([c[0], c[1]]) as i16))
                    .collect(),
            ),
            _ => Values::Numbers(
                data.chunks_exact(4)
                    .map(|c| decimal(p.f32([c[0], c[1], c[2], c[3]])))
                    .collect(),
            ),
        }
    }
}

/// Characters as Latin-1 (C3D predates UTF-8: `°` is byte 0xB0), trailing blanks dropped.
fn text(bytes: &[u8]) -> String {
    let s: String = bytes.iter().map(|&b| char::from(b)).collect();
    s.trim_end_matches([' ', '\0']).trim_start().to_string()
}

/// The parameter section from byte `start`: groups and parameters, each record giving its
/// name and the offset of the next. It ends at a record of no name, an offset of 0, or the
/// blocks it spans: those its header counts, or up to the data at `data_start` when that is
/// further (Mega Electronics counts one block and writes two; AMASS's MIPS files end on an
/// offset written in the wrong byte order, which points past both).
fn parameters(bytes: &Bytes, start: usize, data_start: usize) -> Result<Vec<Parameter>, String> {
    let nblocks = bytes.get::<1>(start + 2, "the parameter section's block count")?[0];
    let end = (start + usize::from(nblocks) * BLOCK)
        .max(data_start)
        .min(bytes.b.len());
    let mut groups: Vec<(u8, String)> = Vec::new();
    let mut params: Vec<(u8, Parameter)> = Vec::new();
    let mut at = start + 4;
    while at + 2 <= end {
        let [len, id] = bytes.get::<2>(at, "a parameter record")?;
        let (len, id) = (len as i8, id as i8);
        if len == 0 || id == 0 {
            break;
        }
        let name_at = at + 2;
        let len = usize::from(len.unsigned_abs());
        let name = text(
            bytes
                .b
                .get(name_at..name_at + len)
                .ok_or_else(|| format!("cut short: a parameter name at byte {name_at}"))?,
        )
        .to_uppercase();
        let offset_at = name_at + len;
        let next = bytes.i16(offset_at, "a parameter record's offset")?;
        if id < 0 {
            groups.push((id.unsigned_abs(), name));
        } else {
            let what = format!("parameter {name}");
            let [kind, ndims] = bytes.get::<2>(offset_at + 2, &what)?;
            let kind = kind as i8;
            let size: usize = match kind {
                -1 | 1 => 1,
                2 => 2,
                4 => 4,
                k => return Err(format!("{what}: unknown data type {k}")),
            };
            let dims_at = offset_at + 4;
            let dims = bytes
                .b
                .get(dims_at..dims_at + usize::from(ndims))
                .ok_or_else(|| format!("cut short: {what}'s dimensions at byte {dims_at}"))?;
            let data_at = dims_at + dims.len();
            let data_end = dims
                .iter()
                .try_fold(size, |n, &d| n.checked_mul(usize::from(d)))
                .and_then(|n| data_at.checked_add(n))
                .filter(|&e| e <= bytes.b.len())
                .ok_or_else(|| {
                    format!(
                        "cut short: {what}'s values ({dims:?} of {size} bytes) at byte {data_at}"
                    )
                })?;
            params.push((
                id.unsigned_abs(),
                Parameter {
                    group: String::new(),
                    name,
                    kind,
                    width: dims.first().map_or(1, |&d| usize::from(d)),
                    data: data_at..data_end,
                },
            ));
        }
        if next <= 0 {
            break;
        }
        at = offset_at + next as usize;
    }
    Ok(params
        .into_iter()
        .filter_map(|(id, p)| {
            let group = groups.iter().find(|(g, _)| *g == id)?.1.clone();
            Some(Parameter { group, ..p })
        })
        .collect())
}

/// A C3D file's points and analog channels, read and checked; samples on request.
#[derive(Debug)]
pub struct C3dFile<'a> {
    bytes: &'a [u8],
    pub processor: Processor,
    /// Integer data (scaled by `point_scale`); otherwise floats.
    pub integer: bool,
    point_scale: f64,
    /// Point labels, in data order (as many as the data holds; unnamed ones are empty).
    pub points: Vec<String>,
    /// Analog channel labels, in data order.
    pub analogs: Vec<String>,
    /// Analog channel units (`ANALOG:UNITS`; empty when absent).
    pub analog_units: Vec<String>,
    /// `POINT:ANGLE_UNITS`, when present.
    pub angle_units: Option<String>,
    /// Frames per second.
    pub point_rate: f64,
    /// Analog samples per frame, per channel.
    pub analog_per_frame: usize,
    /// The number of the first frame.
    pub first_frame: usize,
    pub frames: usize,
    /// Byte of the first frame.
    data_start: usize,
    analog_scale: Vec<f64>,
    analog_offset: Vec<f64>,
    analog_unsigned: bool,
}

impl<'a> C3dFile<'a> {
    /// Reads a C3D file's header and parameters and checks that the data they describe is
    /// there: a damaged or cut-short file is an error naming what is wrong.
    pub fn parse(b: &'a [u8]) -> Result<Self, String> {
        if b.len() < BLOCK || b[1] != 0x50 {
            return Err(
                "not a C3D file (its first block must be a 512-byte header with key 0x50)".into(),
            );
        }
        let parameter_block = usize::from(b[0]);
        if parameter_block == 0 {
            return Err("header: the parameter section starts at block 0".into());
        }
        let start = (parameter_block - 1) * BLOCK;
        let processor = match b.get(start + 3) {
            Some(84) => Processor::Intel,
            Some(85) => Processor::Dec,
            Some(86) => Processor::Mips,
            Some(p) => {
                return Err(format!(
                    "parameter section: processor type {p} (84 Intel, 85 DEC, 86 MIPS expected)"
                ));
            }
            None => {
                return Err(format!(
                    "cut short: the parameter section starts at byte {start}, the file has {}",
                    b.len()
                ));
            }
        };
        let bytes = Bytes { b, processor };
        let word = |w: usize, what: &str| bytes.u16(2 * (w - 1), what);
        let header_points = usize::from(word(2, "header: points")?);
        let header_analog = usize::from(word(3, "header: analog samples")?);
        let first = usize::from(word(4, "header: first frame")?);
        let last = usize::from(word(5, "header: last frame")?);
        let header_scale = bytes.f32(12, "header: scale")?;
        let data_block = usize::from(word(9, "header: data start")?);
        let header_per_frame = usize::from(word(10, "header: analog samples per frame")?);
        let header_rate = bytes.f32(20, "header: frame rate")?;

        if data_block == 0 {
            return Err("header: the data starts at block 0".into());
        }
        let data_start = (data_block - 1) * BLOCK;
        let params = parameters(&bytes, start, data_start)?;
        let find = |group: &str, name: &str| {
            params
                .iter()
                .find(|p| p.group == group && p.name == name)
                .map(|p| p.values(&bytes))
        };
        let numbers = |group: &str, name: &str| -> Result<Option<Vec<f64>>, String> {
            match find(group, name) {
                None => Ok(None),
                Some(Values::Numbers(v)) => Ok(Some(v)),
                Some(Values::Text(_)) => Err(format!("{group}:{name} is text, not numbers")),
            }
        };
        let number = |group: &str, name: &str| -> Result<Option<f64>, String> {
            Ok(numbers(group, name)?.and_then(|v| v.first().copied()))
        };
        // Labels and units, continued in LABELS2, LABELS3, … past 255 entries.
        let texts = |group: &str, name: &str| -> Vec<String> {
            let mut out = Vec::new();
            for k in 1.. {
                let key = if k == 1 {
                    name.to_string()
                } else {
                    format!("{name}{k}")
                };
                match find(group, &key) {
                    Some(Values::Text(t)) => out.extend(t),
                    _ => break,
                }
            }
            out
        };

        if last < first {
            return Err(format!(
                "header: frames {first} to {last} (the last must not come before the first)"
            ));
        }
        let mut frames = last - first + 1;
        // Past 65 535 frames the header's 16-bit word is full and POINT:FRAMES counts them.
        if last == usize::from(u16::MAX)
            && let Some(f) = number("POINT", "FRAMES")?
        {
            let f = if f < 0.0 { f + 65536.0 } else { f };
            if f.is_finite() && f >= frames as f64 && f <= MAX_SAMPLES as f64 {
                frames = f as usize;
            }
        }
        let point_scale = number("POINT", "SCALE")?.unwrap_or(header_scale);
        if !(point_scale.is_finite() && point_scale != 0.0) {
            return Err(format!(
                "POINT:SCALE must be a finite, non-zero number, got {point_scale}"
            ));
        }
        let integer = point_scale > 0.0;
        let point_rate = number("POINT", "RATE")?.unwrap_or(header_rate);
        if !(point_rate.is_finite() && point_rate > 0.0 && point_rate <= 1e6) {
            return Err(format!(
                "POINT:RATE must be in (0, 1000000] frames/s, got {point_rate}"
            ));
        }
        // Counts as unsigned 16-bit words (a file may hold more than 32 767 of them).
        let count = |v: f64| (if v < 0.0 { v + 65536.0 } else { v }) as usize;
        let channels = match number("ANALOG", "USED")? {
            Some(c) => count(c),
            None if header_per_frame > 0 => header_analog / header_per_frame,
            None => 0,
        };
        let analog_per_frame = if channels == 0 || channels > header_analog {
            0
        } else {
            header_analog / channels
        };
        if analog_per_frame * channels != header_analog || channels > header_analog {
            return Err(format!(
                "header: {header_analog} analog samples per frame are not a whole number per \
                 channel of ANALOG:USED = {channels}"
            ));
        }
        if channels > 0
            && let Some(rate) = number("ANALOG", "RATE")?
        {
            let want = point_rate * analog_per_frame as f64;
            if !rate.is_finite() || (rate - want).abs() > 1e-3 * want {
                return Err(format!(
                    "ANALOG:RATE {rate} Hz is not POINT:RATE × analog samples per frame \
                     ({point_rate} × {analog_per_frame})"
                ));
            }
        }
        let value = if integer { 2u64 } else { 4 };
        let frame_bytes = (4 * header_points as u64 + header_analog as u64) * value;
        let need = frame_bytes * frames as u64;
        let have = b.len().saturating_sub(data_start) as u64;
        if data_start > b.len() || need > have {
            return Err(format!(
                "cut short: {frames} frames of {frame_bytes} bytes need {need} bytes from byte \
                 {data_start}, the file has {have}"
            ));
        }
        if frames as u64 * analog_per_frame.max(1) as u64 > MAX_SAMPLES {
            return Err(format!(
                "{frames} frames of {analog_per_frame} analog samples: more than {MAX_SAMPLES} \
                 samples"
            ));
        }
        let mut points = texts("POINT", "LABELS");
        points.resize(header_points, String::new());
        let mut analogs = texts("ANALOG", "LABELS");
        analogs.resize(channels, String::new());
        let mut analog_units = texts("ANALOG", "UNITS");
        analog_units.resize(channels, String::new());
        let per_channel = |name: &str, default: f64| -> Result<Vec<f64>, String> {
            let v = numbers("ANALOG", name)?.unwrap_or_default();
            Ok((0..channels)
                .map(|c| v.get(c).copied().unwrap_or(default))
                .collect())
        };
        let general = number("ANALOG", "GEN_SCALE")?.unwrap_or(1.0);
        let analog_scale: Vec<f64> = per_channel("SCALE", 1.0)?
            .into_iter()
            .map(|s| s * general)
            .collect();
        let analog_unsigned = matches!(
            find("ANALOG", "FORMAT"),
            Some(Values::Text(t)) if t.first().is_some_and(|f| f.eq_ignore_ascii_case("UNSIGNED"))
        );
        let mut analog_offset = per_channel("OFFSET", 0.0)?;
        if analog_unsigned {
            for o in &mut analog_offset {
                *o = count(*o) as f64;
            }
        }
        if let Some((c, s)) = analog_scale
            .iter()
            .enumerate()
            .find(|(_, s)| !s.is_finite())
        {
            return Err(format!(
                "ANALOG:SCALE × GEN_SCALE of channel {} is {s}",
                c + 1
            ));
        }
        let angle_units = match find("POINT", "ANGLE_UNITS") {
            Some(Values::Text(t)) => t.first().cloned(),
            _ => None,
        };
        Ok(Self {
            bytes: b,
            processor,
            integer,
            point_scale,
            points,
            analogs,
            analog_units,
            angle_units,
            point_rate,
            analog_per_frame,
            first_frame: first,
            frames,
            data_start,
            analog_scale,
            analog_offset,
            analog_unsigned,
        })
    }

    /// Analog samples per second.
    pub fn analog_rate(&self) -> f64 {
        self.point_rate * self.analog_per_frame as f64
    }

    fn value_bytes(&self) -> usize {
        if self.integer { 2 } else { 4 }
    }

    fn frame_bytes(&self) -> usize {
        (4 * self.points.len() + self.analog_per_frame * self.analogs.len()) * self.value_bytes()
    }

    /// The stored number at `at` (in the data [`C3dFile::parse`] checked is there): an
    /// integer, or a float as its shortest decimal.
    fn raw(&self, at: usize) -> f64 {
        let b = &self.bytes[at..at + self.value_bytes()];
        if self.integer {
            f64::from(self.processor.u16([b[0], b[1]]) as i16)
        } else {
            decimal(self.processor.f32([b[0], b[1], b[2], b[3]]))
        }
    }

    /// Point `index`'s X, Y, Z in every frame, `None` where the file marks it invalid (a
    /// negative residual word); nothing for an index past [`C3dFile::points`].
    pub fn point(&self, index: usize) -> Vec<Option<[f64; 3]>> {
        if index >= self.points.len() {
            return Vec::new();
        }
        let (v, frame) = (self.value_bytes(), self.frame_bytes());
        let scale = if self.integer { self.point_scale } else { 1.0 };
        (0..self.frames)
            .map(|f| {
                let at = self.data_start + f * frame + index * 4 * v;
                let residual = self.raw(at + 3 * v);
                (residual >= 0.0).then(|| [0, 1, 2].map(|k| self.raw(at + k * v) * scale))
            })
            .collect()
    }

    /// Analog channel `channel`'s samples, in its units: `(raw − OFFSET) × SCALE × GEN_SCALE`;
    /// nothing for a channel past [`C3dFile::analogs`].
    pub fn analog(&self, channel: usize) -> Vec<f64> {
        if channel >= self.analogs.len() {
            return Vec::new();
        }
        let (v, frame) = (self.value_bytes(), self.frame_bytes());
        let channels = self.analogs.len();
        let points = 4 * self.points.len() * v;
        let (scale, offset) = (self.analog_scale[channel], self.analog_offset[channel]);
        (0..self.frames * self.analog_per_frame)
            .map(|s| {
                let (f, k) = (s / self.analog_per_frame, s % self.analog_per_frame);
                let at = self.data_start + f * frame + points + (k * channels + channel) * v;
                let mut raw = self.raw(at);
                if self.integer && self.analog_unsigned && raw < 0.0 {
                    raw += 65536.0;
                }
                (raw - offset) * scale
            })
            .collect()
    }
}

/// Where the knee angle comes from: a point's axis, or an analog channel.
enum AngleSource<'a> {
    Point(&'a str, usize),
    Analog(&'a str),
}

fn axis(text: &str) -> Option<usize> {
    match text.to_ascii_uppercase().as_str() {
        "X" | "1" => Some(0),
        "Y" | "2" => Some(1),
        "Z" | "3" => Some(2),
        _ => None,
    }
}

/// Refuses an angle in radians read as degrees, or the other way round, when the file names
/// its unit (`POINT:ANGLE_UNITS`, a channel's `ANALOG:UNITS`); other units pass.
fn units(source: &str, unit: &str, radians: bool) -> Result<(), String> {
    let u = unit.to_ascii_lowercase();
    let (is_rad, is_deg) = (u.starts_with("rad"), u.starts_with("deg") || unit == "°");
    if is_rad && !radians {
        Err(format!(
            "`{source}` is in {unit} (the file says so): give option `radians`"
        ))
    } else if is_deg && radians {
        Err(format!(
            "option `radians`: `{source}` is in {unit} (the file says so)"
        ))
    } else {
        Ok(())
    }
}

/// The point labelled `name`, or the one labelled `SUBJECT:name` (Vicon prefixes the
/// subject's name) when only one is.
fn point_index(points: &[String], name: &str) -> Option<usize> {
    points.iter().position(|l| l == name).or_else(|| {
        let mut prefixed = points
            .iter()
            .enumerate()
            .filter(|(_, l)| l.rsplit_once(':').is_some_and(|(_, n)| n == name));
        match (prefixed.next(), prefixed.next()) {
            (Some((i, _)), None) => Some(i),
            _ => None,
        }
    })
}

/// A listing of names for messages: the first `n` and how many more.
fn listing(names: &[String], n: usize) -> String {
    let named: Vec<&str> = names
        .iter()
        .filter(|s| !s.is_empty())
        .map(String::as_str)
        .collect();
    if named.is_empty() {
        return "none".into();
    }
    let mut s = named[..named.len().min(n)].join(", ");
    if named.len() > n {
        s += &format!(" and {} more", named.len() - n);
    }
    s
}

/// Reads a C3D file's `bytes` into a trial: the knee angle from `--angle POINT[:AXIS]` (axis
/// X, Y or Z, default X) at the point rate or from `--analog CHANNEL` at the analog rate, and
/// `--pulsewidth CHANNEL` (an analog channel, µs) at the same samples; `path` names it in
/// errors. Frames where the point is invalid are left out (counted in `invalid_frames=`).
pub fn read_c3d(bytes: &[u8], path: &Path, options: &ImportOptions) -> Result<Trial, ImportError> {
    let content = |reason: String| ImportError::Content {
        path: path.to_path_buf(),
        reason,
    };
    let file = C3dFile::parse(bytes).map_err(content)?;
    let points_with_angles: Vec<String> = file
        .points
        .iter()
        .filter(|p| p.to_ascii_lowercase().contains("angle"))
        .cloned()
        .collect();
    let source = match (options.angle.as_deref(), options.analog.as_deref()) {
        (Some(_), Some(_)) => {
            return Err(content(
                "option `angle` (a point) and option `analog` (a channel) both name the knee angle: give one"
                    .into(),
            ));
        }
        // A label may itself hold a colon (Vicon's `Subject:LKneeAngles`).
        (Some(a), None) => match a.rsplit_once(':') {
            Some(_) if point_index(&file.points, a).is_some() => AngleSource::Point(a, 0),
            Some((name, k)) => AngleSource::Point(
                name,
                axis(k).ok_or_else(|| {
                    content(format!(
                        "option `angle` `{a}`: the axis must be X, Y or Z (or 1, 2, 3), got `{k}`"
                    ))
                })?,
            ),
            None => AngleSource::Point(a, 0),
        },
        (None, Some(c)) => AngleSource::Analog(c),
        (None, None) => {
            return Err(content(format!(
                "name the knee angle: option `angle` POINT[:AXIS] (points with angles: {}) or \
                 option `analog` CHANNEL (channels: {})",
                listing(&points_with_angles, 12),
                listing(&file.analogs, 12)
            )));
        }
    };
    let channel = |option: &str, name: &str| -> Result<usize, ImportError> {
        file.analogs.iter().position(|l| l == name).ok_or_else(|| {
            content(format!(
                "{option}: no analog channel `{name}` (its channels: {})",
                listing(&file.analogs, 40)
            ))
        })
    };
    let mut comments = vec![
        format!(
            "c3d={} {}",
            file.processor.name(),
            if file.integer { "integer" } else { "float" }
        ),
        format!("point_rate_hz={}", file.point_rate),
    ];
    // Samples kept: (index at the source's rate, angle); the source's samples per frame, and
    // analog samples per source sample (a point's frame k starts at analog sample k × that).
    let (rate, per_frame, stride, kept, angle_source, invalid) = match source {
        AngleSource::Point(name, k) => {
            let index = point_index(&file.points, name).ok_or_else(|| {
                content(format!(
                    "option `angle`: no point `{name}` (points with angles: {}; {} points in all)",
                    listing(&points_with_angles, 40),
                    file.points.len()
                ))
            })?;
            let samples = file.point(index);
            let invalid = samples.iter().filter(|s| s.is_none()).count();
            let kept: Vec<(usize, f64)> = samples
                .iter()
                .enumerate()
                .filter_map(|(f, s)| s.map(|s| (f, s[k])))
                .collect();
            let source = format!("{name}:{}", ["X", "Y", "Z"][k]);
            if let Some(u) = &file.angle_units {
                units(&source, u, options.radians).map_err(content)?;
                comments.push(format!("file_units={u}"));
            }
            comments.push(format!("angle=point {source}"));
            (
                file.point_rate,
                1,
                file.analog_per_frame,
                kept,
                source,
                invalid,
            )
        }
        AngleSource::Analog(name) => {
            let c = channel("option `analog`", name)?;
            comments.push(format!("angle=analog {name}"));
            let unit = &file.analog_units[c];
            if !unit.is_empty() {
                units(name, unit, options.radians).map_err(content)?;
                comments.push(format!("file_units={unit}"));
            }
            comments.push(format!("analog_rate_hz={}", file.analog_rate()));
            let kept = file.analog(c).into_iter().enumerate().collect();
            (
                file.analog_rate(),
                file.analog_per_frame,
                1,
                kept,
                name.to_string(),
                0,
            )
        }
    };
    if kept.is_empty() {
        return Err(content(format!(
            "point `{angle_source}` is invalid in all {} frames",
            file.frames
        )));
    }
    if invalid > 0 {
        comments.push(format!("invalid_frames={invalid}"));
    }
    let first = kept[0].0;
    comments.push(format!(
        "first_frame={}",
        file.first_frame + first / per_frame
    ));
    let pulsewidth = options
        .pulsewidth
        .as_deref()
        .map(|p| -> Result<Vec<f64>, ImportError> {
            let samples = file.analog(channel("option `pulsewidth`", p)?);
            comments.push(format!("pulsewidth=analog {p}"));
            Ok(kept.iter().map(|&(i, _)| samples[i * stride]).collect())
        })
        .transpose()?;
    Columns {
        comments,
        time_s: kept
            .iter()
            .map(|&(i, _)| (i - first) as f64 / rate)
            .collect(),
        angle_source,
        angle: kept.iter().map(|&(_, a)| a).collect(),
        pulsewidth_us: pulsewidth,
    }
    .into_trial(path, options)
}
