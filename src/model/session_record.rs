//! The record of a session fit in a model file (SPEC §4.5): every scored trial, what the
//! session pins down (estimates, their correlations) and the checks and questions on them.

use serde::{Deserialize, Serialize};

/// One trial's score.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialScore {
    pub name: String,
    pub kind: crate::formats::trial::Kind,
    pub role: crate::formats::trial::Role,
    /// Seconds from the session's start.
    pub start_s: f64,
    /// The model's fitness at the trial's start (1 without fatigue).
    pub fitness_start: f64,
    /// The sensor offset (deg) of an FES trial zeroed on its own rest (scored with it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset_deg: Option<f64>,
    /// deg²
    pub mse: f64,
    /// deg
    pub max_error_deg: f64,
    pub samples: usize,
    /// deg²: the MSE a model that followed the knee exactly would score, estimated from the
    /// trial's own samples (`identify::noise_floor`); none when too few are evenly spaced.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_floor: Option<f64>,
}

impl TrialScore {
    /// Its MSE, largest error and noise floor finite and ≥ 0; else which field and why.
    pub fn validate(&self) -> Result<(), String> {
        let fields = [
            ("mse", Some(self.mse)),
            ("max_error_deg", Some(self.max_error_deg)),
            ("noise_floor", self.noise_floor),
        ];
        match fields
            .iter()
            .find(|(_, v)| v.is_some_and(|v| !(v.is_finite() && v >= 0.0)))
        {
            Some((field, v)) => Err(format!(
                "{field} must be finite and ≥ 0, got {}",
                v.expect("found")
            )),
            None => Ok(()),
        }
    }
}

/// The record of a session fit, in the model file: the session and every trial's score.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionRecord {
    pub file: String,
    pub trials: Vec<TrialScore>,
    /// What the session pins down: identified values and their standard errors.
    #[serde(default)]
    pub estimates: Vec<Estimate>,
    /// Pairs of parameters the session cannot separate (strongly correlated estimates).
    #[serde(default)]
    pub correlated: Vec<Correlation>,
    /// The correlations of the parameters each fit identified (stage 1's body, stage 2's
    /// activation stage, fatigue and friction), robust as their standard errors.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub correlations: Vec<CorrelationMatrix>,
    /// With `fit session --restarts N` (N > 1): each whole fit, in seed order; the model is
    /// the one of the lowest [`Restart::fitting_mse`].
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub restarts: Vec<Restart>,
    /// The fatigue parameters (of [`FATIGUE_ESTIMATES`]) a first fit left unpinned, which the
    /// fit then drew towards the physiological prior (`identify::muscle::fatigue_prior`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub fatigue_prior: Vec<String>,
}

/// One of several whole fits of a session, from its own seed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Restart {
    pub seed: u64,
    /// The mean of its fitting trials' MSEs (deg²), pendulum and FES, each trial as its own.
    pub fitting_mse: f64,
}

impl Restart {
    /// A finite, non-negative MSE; else what is wrong.
    pub fn validate(&self) -> Result<(), String> {
        if self.fitting_mse.is_finite() && self.fitting_mse >= 0.0 {
            Ok(())
        } else {
            Err(format!(
                "fitting_mse must be a finite MSE ≥ 0 (deg²), got {}",
                self.fitting_mse
            ))
        }
    }
}

/// How far `matrix[i][j]` and `matrix[j][i]` may differ: rounding (files written before the
/// covariance was made exactly symmetric differ by ~1e-9), not an edit of one triangle.
pub const SYMMETRY_TOLERANCE: f64 = 1e-6;

/// The correlations of the estimates one least-squares fit identified: `matrix[i][j]` is
/// that of `names[i]` and `names[j]` (1 on the diagonal).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CorrelationMatrix {
    pub names: Vec<String>,
    pub matrix: Vec<Vec<f64>>,
}

impl CorrelationMatrix {
    /// Distinct names, a square matrix of as many rows, symmetric within
    /// [`SYMMETRY_TOLERANCE`], every entry finite within [−1, 1] and 1 on the diagonal; else
    /// what is wrong.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.names.len();
        if let Some(i) = (1..n).find(|&i| self.names[..i].contains(&self.names[i])) {
            return Err(format!("names[{i}] `{}` is named twice", self.names[i]));
        }
        if self.matrix.len() != n || self.matrix.iter().any(|row| row.len() != n) {
            return Err(format!("must be {n} × {n}, one row and column per name"));
        }
        for (i, row) in self.matrix.iter().enumerate() {
            for (j, &r) in row.iter().enumerate() {
                let (ok, must) = match i == j {
                    true => (r == 1.0, "1"),
                    false => (r.is_finite() && r.abs() <= 1.0, "a correlation in [-1, 1]"),
                };
                if !ok {
                    return Err(format!("matrix[{i}][{j}] must be {must}, got {r}"));
                }
                if (r - self.matrix[j][i]).abs() > SYMMETRY_TOLERANCE {
                    return Err(format!(
                        "matrix[{i}][{j}] is {r} but matrix[{j}][{i}] is {}: it must be symmetric (within {SYMMETRY_TOLERANCE:e})",
                        self.matrix[j][i]
                    ));
                }
            }
        }
        Ok(())
    }
}

/// The names of the fatigue parameters among a session record's estimates.
pub const FATIGUE_ESTIMATES: [&str; 3] =
    ["fatigue f_min", "fatigue T_fat (s)", "fatigue T_rec (s)"];

impl SessionRecord {
    /// The mean of the fitting trials' MSEs (deg²), each trial as its own: what the session
    /// fit minimises, and how [`Restart`]s are compared.
    pub fn fitting_mse(&self) -> f64 {
        let fit: Vec<f64> = self
            .trials
            .iter()
            .filter(|t| t.role == crate::formats::trial::Role::Fit)
            .map(|t| t.mse)
            .collect();
        fit.iter().sum::<f64>() / fit.len() as f64
    }

    /// The mean of the fitting trials' noise floors (deg²), to read [`Self::fitting_mse`]
    /// against; `None` when one of them has none.
    pub fn fitting_noise_floor(&self) -> Option<f64> {
        let fit: Option<Vec<f64>> = self
            .trials
            .iter()
            .filter(|t| t.role == crate::formats::trial::Role::Fit)
            .map(|t| t.noise_floor)
            .collect();
        let fit = fit.filter(|f| !f.is_empty())?;
        Some(fit.iter().sum::<f64>() / fit.len() as f64)
    }

    /// The correlation of estimates `a` and `b`, from the fit that identified both.
    pub fn correlation(&self, a: &str, b: &str) -> Option<f64> {
        self.correlations.iter().find_map(|c| {
            let at = |n: &str| c.names.iter().position(|m| m == n);
            c.matrix.get(at(a)?)?.get(at(b)?).copied()
        })
    }

    /// The squared Mahalanobis distance `d² = (v − x̂)ᵀ C⁻¹ (v − x̂)` of `values` (estimate
    /// name, value) from the session's estimates `x̂`, `C` their joint covariance (their
    /// standard errors and the correlations of the fit that identified them all): how far,
    /// in the fit's own errors, a set of values (a truth, another session's) lies. Under the
    /// fit's errors it is χ² with as many degrees of freedom as values (95 %: 3.84, 5.99,
    /// 7.81 for 1, 2, 3). `None` when `values` is empty, a name is not among one fit's
    /// estimates or sits on a bound of its range (it has no standard error), or `C` is not
    /// positive definite.
    pub fn distance2(&self, values: &[(&str, f64)]) -> Option<f64> {
        if values.is_empty() {
            return None;
        }
        let (block, index) = self.correlations.iter().find_map(|c| {
            let index: Option<Vec<usize>> = values
                .iter()
                .map(|(name, _)| c.names.iter().position(|n| n == name))
                .collect();
            Some((c, index?))
        })?;
        let k = values.len();
        let estimate = |name: &str| self.estimates.iter().find(|e| e.name == name);
        let (mut delta, mut se) = (nalgebra::DVector::zeros(k), vec![0.0; k]);
        for (i, (name, v)) in values.iter().enumerate() {
            let e = estimate(name).filter(|e| !e.at_bound)?;
            delta[i] = v - e.value;
            se[i] = e.std_error;
        }
        let c = nalgebra::DMatrix::from_fn(k, k, |i, j| {
            let r = block.matrix.get(index[i]).and_then(|row| row.get(index[j]));
            se[i] * se[j] * r.copied().unwrap_or(f64::NAN)
        });
        let d2 = delta.dot(&c.cholesky()?.solve(&delta));
        d2.is_finite().then_some(d2)
    }

    /// The fatigue parameters the session does not pin ([`Estimate::pinned`]): the fitness
    /// the model predicts for later trials is then not identified.
    pub fn unpinned_fatigue(&self) -> Vec<&str> {
        self.estimates
            .iter()
            .filter(|e| FATIGUE_ESTIMATES.contains(&e.name.as_str()) && !e.pinned())
            .map(|e| e.name.as_str())
            .collect()
    }
}

/// An identified value and its standard error (from the fit's Jacobian).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Estimate {
    pub name: String,
    pub value: f64,
    /// From the Jacobian as if the parameter were free, robust to errors correlated from
    /// sample to sample (`optim::Uncertainty`): meaningless at a bound.
    pub std_error: f64,
    /// The same taking every sample's error as independent: smaller by about the square root
    /// of the errors' correlation length (0 in files written before it was kept).
    #[serde(default)]
    pub white_std_error: f64,
    /// The parameter ended at a bound of its search range: the data pushed it out of the
    /// range (or do not pin it), and its standard error says nothing.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub at_bound: bool,
}

impl Estimate {
    /// Whether the session pins the parameter: it ended inside its range, and its standard
    /// error is positive and at most half its value (a zero one is a Jacobian column the data
    /// left at zero: the trials do not move with the parameter at all).
    pub fn pinned(&self) -> bool {
        !self.at_bound && self.std_error > 0.0 && self.std_error <= 0.5 * self.value.abs()
    }
}

/// Two estimates the data cannot tell apart, and their correlation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Correlation {
    pub a: String,
    pub b: String,
    pub correlation: f64,
}
