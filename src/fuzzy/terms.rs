//! Membership functions, MATLAB Fuzzy Logic Toolbox semantics (SPEC §3.1).

use serde::{Deserialize, Serialize};

/// A membership function. Parameters follow MATLAB's order (`trimf [a b c]`, `gaussmf [σ c]`,
/// `trapmf [a b c d]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum Mf {
    Trimf { a: f64, b: f64, c: f64 },
    Gaussmf { sigma: f64, c: f64 },
    Trapmf { a: f64, b: f64, c: f64, d: f64 },
}

impl Mf {
    /// Membership degree at `x`, as MATLAB computes it.
    pub fn eval(&self, x: f64) -> f64 {
        match *self {
            Mf::Trimf { a, b, c } => trimf(x, a, b, c),
            Mf::Gaussmf { sigma, c } => gaussmf(x, sigma, c),
            Mf::Trapmf { a, b, c, d } => trapmf(x, a, b, c, d),
        }
    }

    /// MATLAB's name of the type.
    pub fn matlab_name(&self) -> &'static str {
        match self {
            Mf::Trimf { .. } => "trimf",
            Mf::Gaussmf { .. } => "gaussmf",
            Mf::Trapmf { .. } => "trapmf",
        }
    }

    /// Parameters in MATLAB's order.
    pub fn params(&self) -> Vec<f64> {
        match *self {
            Mf::Trimf { a, b, c } => vec![a, b, c],
            Mf::Gaussmf { sigma, c } => vec![sigma, c],
            Mf::Trapmf { a, b, c, d } => vec![a, b, c, d],
        }
    }

    /// Builds from MATLAB's name and parameters; `Err` names what is wrong.
    pub fn from_matlab(name: &str, p: &[f64]) -> Result<Self, String> {
        let mf = match (name, p) {
            ("trimf", &[a, b, c]) => Mf::Trimf { a, b, c },
            ("gaussmf", &[sigma, c]) => Mf::Gaussmf { sigma, c },
            ("trapmf", &[a, b, c, d]) => Mf::Trapmf { a, b, c, d },
            ("trimf" | "gaussmf" | "trapmf", _) => {
                return Err(format!(
                    "{name} takes {} parameters, got {}",
                    Self::arity(name),
                    p.len()
                ));
            }
            _ => {
                return Err(format!(
                    "unsupported membership function `{name}` (trimf, gaussmf, trapmf)"
                ));
            }
        };
        mf.validate()?;
        Ok(mf)
    }

    fn arity(name: &str) -> usize {
        match name {
            "gaussmf" => 2,
            "trimf" => 3,
            _ => 4,
        }
    }

    /// Parameters are finite, ordered, and a Gaussian is not degenerate.
    pub fn validate(&self) -> Result<(), String> {
        let p = self.params();
        if p.iter().any(|v| !v.is_finite()) {
            return Err(format!(
                "{} parameters must be finite: {p:?}",
                self.matlab_name()
            ));
        }
        match *self {
            Mf::Gaussmf { sigma, .. } if sigma <= 0.0 => {
                Err(format!("gaussmf sigma must be > 0, got {sigma}"))
            }
            Mf::Trimf { a, b, c } if !(a <= b && b <= c) => {
                Err(format!("trimf needs a <= b <= c, got [{a} {b} {c}]"))
            }
            Mf::Trapmf { a, b, c, d } if !(a <= b && b <= c && c <= d) => Err(format!(
                "trapmf needs a <= b <= c <= d, got [{a} {b} {c} {d}]"
            )),
            _ => Ok(()),
        }
    }

    /// The breakpoints between which the function is linear, for piecewise-linear types.
    pub fn breakpoints(&self) -> Option<Vec<f64>> {
        match *self {
            Mf::Trimf { a, b, c } => Some(vec![a, b, c]),
            Mf::Trapmf { a, b, c, d } => Some(vec![a, b, c, d]),
            Mf::Gaussmf { .. } => None,
        }
    }
}

/// `trimf(x; a, b, c)`: rises on (a, b), 1 at b, falls on (b, c), 0 elsewhere. With `a = b`
/// or `b = c` the side is vertical (a shoulder), exactly as MATLAB's `trimf.m`.
pub fn trimf(x: f64, a: f64, b: f64, c: f64) -> f64 {
    if x == b {
        1.0
    } else if a < x && x < b {
        (x - a) / (b - a)
    } else if b < x && x < c {
        (c - x) / (c - b)
    } else {
        0.0
    }
}

/// `gaussmf(x; σ, c) = exp(−(x − c)² / (2σ²))`.
pub fn gaussmf(x: f64, sigma: f64, c: f64) -> f64 {
    let d = x - c;
    (-d * d / (2.0 * sigma * sigma)).exp()
}

/// `trapmf(x; a, b, c, d) = min(rise, fall)`, as MATLAB's `trapmf.m`.
pub fn trapmf(x: f64, a: f64, b: f64, c: f64, d: f64) -> f64 {
    let rise = if x >= b {
        1.0
    } else if x >= a {
        (x - a) / (b - a)
    } else {
        0.0
    };
    let fall = if x <= c {
        1.0
    } else if x <= d {
        (d - x) / (d - c)
    } else {
        0.0
    };
    rise.min(fall)
}
