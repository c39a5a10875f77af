//! A controller design: which controller, with which gains, and the stimulator it makes for a
//! task on an identified model. Gains files hold the controller's gains as JSON.

use super::feedforward::FeedForward;
use super::{
    ControlCalibration, ControlError, FuzzyPd, FuzzyPdGains, Offset, Pid, PidGains, Stimulator,
    Task,
};
use crate::model::ModelFile;

/// The controllers (issue 13).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ControllerKind {
    /// PID with a filtered derivative and anti-windup.
    Pid,
    /// Fuzzy PD on the Mamdani engine.
    Fuzzy,
    /// Inverse-model feedforward from the identified model plus PID feedback.
    #[value(name = "ffpid")]
    FfPid,
}

impl ControllerKind {
    pub const ALL: [ControllerKind; 3] = [Self::Pid, Self::Fuzzy, Self::FfPid];

    pub fn name(self) -> &'static str {
        match self {
            Self::Pid => "pid",
            Self::Fuzzy => "fuzzy",
            Self::FfPid => "ffpid",
        }
    }
}

/// A controller and its gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Design {
    Pid(PidGains),
    Fuzzy(FuzzyPdGains),
    /// The feedback part's gains; its bias adds to the feedforward.
    FfPid(PidGains),
}

/// Tuning ranges: Kp, Ki (µs/deg, µs/(deg·s)), Kd (µs·s/deg), bias (µs).
const PID_RANGES: [(f64, f64); 4] = [(0.0, 10.0), (0.0, 10.0), (0.0, 3.0), (0.0, 300.0)];
/// The feedback on top of a feedforward needs no large bias.
const FFPID_RANGES: [(f64, f64); 4] = [(0.0, 10.0), (0.0, 10.0), (0.0, 3.0), (0.0, 100.0)];
/// `S_e` (1/deg), `S_ė` (1/(deg/s)), `S_u` (µs), bias (µs).
const FUZZY_RANGES: [(f64, f64); 4] = [
    (1.0 / 90.0, 0.5),
    (1.0 / 500.0, 0.2),
    (0.0, 500.0),
    (0.0, 300.0),
];

impl Design {
    /// Built-in starting gains of each controller.
    pub fn default_for(kind: ControllerKind) -> Self {
        match kind {
            ControllerKind::Pid => Self::Pid(PidGains::default()),
            ControllerKind::Fuzzy => Self::Fuzzy(FuzzyPdGains::default()),
            ControllerKind::FfPid => Self::FfPid(PidGains {
                bias_us: 0.0,
                ..PidGains::default()
            }),
        }
    }

    pub fn kind(&self) -> ControllerKind {
        match self {
            Self::Pid(_) => ControllerKind::Pid,
            Self::Fuzzy(_) => ControllerKind::Fuzzy,
            Self::FfPid(_) => ControllerKind::FfPid,
        }
    }

    /// The gains of a `kind` controller from a gains file's JSON, checked.
    pub fn from_json(kind: ControllerKind, text: &str) -> Result<Self, String> {
        let design = match kind {
            ControllerKind::Pid => Self::Pid(parse(text)?),
            ControllerKind::Fuzzy => Self::Fuzzy(parse(text)?),
            ControllerKind::FfPid => Self::FfPid(parse(text)?),
        };
        design.check()?;
        Ok(design)
    }

    pub fn to_json(&self) -> String {
        let value = match self {
            Self::Pid(g) | Self::FfPid(g) => serde_json::to_value(g),
            Self::Fuzzy(g) => serde_json::to_value(g),
        };
        serde_json::to_string_pretty(&value.expect("gains serialise")).expect("JSON")
    }

    pub fn check(&self) -> Result<(), String> {
        match self {
            Self::Pid(g) | Self::FfPid(g) => g.check(),
            Self::Fuzzy(g) => g.check(),
        }
    }

    /// The tuned parameters, in the order of [`Design::ranges`].
    pub fn params(&self) -> [f64; 4] {
        match *self {
            Self::Pid(g) | Self::FfPid(g) => [g.kp, g.ki, g.kd, g.bias_us],
            Self::Fuzzy(g) => [g.s_error, g.s_rate, g.s_output_us, g.bias_us],
        }
    }

    /// The search range of each tuned parameter.
    pub fn ranges(&self) -> [(f64, f64); 4] {
        match self {
            Self::Pid(_) => PID_RANGES,
            Self::FfPid(_) => FFPID_RANGES,
            Self::Fuzzy(_) => FUZZY_RANGES,
        }
    }

    /// The same controller with the tuned parameters `x`; the filter constants are kept.
    pub fn with_params(&self, x: &[f64]) -> Self {
        let pid = |g: PidGains| PidGains {
            kp: x[0],
            ki: x[1],
            kd: x[2],
            bias_us: x[3],
            ..g
        };
        match *self {
            Self::Pid(g) => Self::Pid(pid(g)),
            Self::FfPid(g) => Self::FfPid(pid(g)),
            Self::Fuzzy(g) => Self::Fuzzy(FuzzyPdGains {
                s_error: x[0],
                s_rate: x[1],
                s_output_us: x[2],
                bias_us: x[3],
                ..g
            }),
        }
    }

    /// The stimulator for `task`; the feedforward is computed from `model` (the design side,
    /// whatever plant the controller then runs on).
    pub fn stimulator(
        &self,
        model: &ModelFile,
        task: Task,
    ) -> Result<Box<dyn Stimulator>, ControlError> {
        Ok(match *self {
            Self::Pid(g) => Box::new(Pid::new(g)),
            Self::Fuzzy(g) => Box::new(FuzzyPd::new(g)),
            Self::FfPid(g) => Box::new(FfPid {
                feedforward: FeedForward::new(model, task)?,
                pid: Pid::new(g),
            }),
        })
    }

    /// The stimulator for `task` after a calibration: the feedforward starts from the
    /// calibrated fitness with the probe's pulses delivered (and tires at the fatigue time the
    /// probe pinned, if it pinned one), and every controller reads the
    /// goniometer less the calibrated offset.
    pub fn calibrated_stimulator(
        &self,
        model: &ModelFile,
        task: Task,
        calibration: &ControlCalibration,
    ) -> Result<Box<dyn Stimulator>, ControlError> {
        let inner: Box<dyn Stimulator> = match *self {
            Self::FfPid(g) => Box::new(FfPid {
                feedforward: FeedForward::calibrated(
                    &calibration.state.model(model),
                    task,
                    calibration.state.fitness,
                    &calibration.probe,
                )?,
                pid: Pid::new(g),
            }),
            _ => self.stimulator(model, task)?,
        };
        Ok(Box::new(Offset {
            inner,
            offset_deg: calibration.state.offset_deg,
        }))
    }

    /// One line for the terminal.
    pub fn describe(&self) -> String {
        match self {
            Self::Pid(g) | Self::FfPid(g) => format!(
                "{}: kp {:.3}, ki {:.3}, kd {:.3}, bias {:.1} µs",
                self.kind().name(),
                g.kp,
                g.ki,
                g.kd,
                g.bias_us
            ),
            Self::Fuzzy(g) => format!(
                "fuzzy: S_e {:.4}/°, S_ė {:.5}/(°/s), S_u {:.1} µs, bias {:.1} µs",
                g.s_error, g.s_rate, g.s_output_us, g.bias_us
            ),
        }
    }
}

fn parse<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, String> {
    serde_json::from_str(text).map_err(|e| e.to_string())
}

/// Inverse-model feedforward plus PID feedback: `u = u_ff(t) + PID`, the anti-windup on the
/// total.
pub struct FfPid {
    pub feedforward: FeedForward,
    pub pid: Pid,
}

impl Stimulator for FfPid {
    fn next(&mut self, t: f64, measured_deg: f64, reference_deg: f64) -> f64 {
        let ff = self.feedforward.pulsewidth(t);
        let pw = self.pid.update_with(t, measured_deg, reference_deg, ff);
        self.feedforward
            .delivered(t, crate::formats::stimulation::deliverable(pw));
        pw
    }
}
