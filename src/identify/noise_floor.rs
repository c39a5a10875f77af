//! A trial's noise floor (project extension): the MSE (deg²) a model that followed the knee
//! exactly would score, estimated from the measured samples alone, so that a fit's score can
//! be read against it (a fit at σ = 1° scores about 1 deg² plus its model error).
//!
//! Through every 7 consecutive samples a cubic in time is fitted by least squares (the
//! samples' own times: irregular sampling is fine); the middle sample's residual
//! `r = y₀ − ŷ₀` has the variance `σ² (1 − h₀₀)`, `h₀₀` the hat matrix's middle entry
//! (`1/3` at even spacing). The knee moves smoothly over the window's span (0.3 s at 20 Hz),
//! the sensor's white noise does not, so `σ̂²` is the mean of `r² / (1 − h₀₀)` over the
//! windows. Those beyond 16 times the median's estimate (`median / m₁`, `m₁ ≈ 0.4549` the
//! median of χ²₁) are left out, so that a fast transient or a spike does not count, and the
//! mean is corrected for the χ²₁ tail they would have held. Over the median alone, the mean
//! has 2.7 times less variance: on the six synthetic sessions of σ = 1°, trial by trial 0.90
//! –1.10 deg² against 0.78–1.18. It is the floor of the white part of the error: an error
//! correlated from sample to sample (an IMU's drift) is not in it.

use nalgebra::{Matrix4, Vector4};

/// Samples per window: a cubic and three degrees of freedom left.
const WINDOW: usize = 7;
/// The median of the χ² distribution with one degree of freedom.
const MEDIAN_CHI2_1: f64 = 0.454_936_423_119_572_7;
/// Windows whose `r² / (1 − h₀₀)` exceeds this many times the median's estimate are left out
/// of the mean (4 σ).
const CUTOFF: f64 = 16.0;
/// The mean of `χ²₁` below [`CUTOFF`]: `P(χ²₃ ≤ 16) / P(χ²₁ ≤ 16)` (`x f₁(x) = f₃(x)`).
const KEPT_MEAN: f64 = 0.998_929_290_372_473_9;
/// A window whose mean spacing exceeds this many times the trial's median spacing spans a gap
/// and is skipped.
const GAP: f64 = 3.0;
/// Windows needed at least for an estimate.
const MIN_WINDOWS: usize = 20;

/// The noise floor (deg²) of a trial's angles at `time_s`; `None` when fewer than 20 windows
/// of 7 samples are evenly enough spaced to tell.
pub fn noise_floor(time_s: &[f64], angle_deg: &[f64]) -> Option<f64> {
    let n = time_s.len().min(angle_deg.len());
    if n < WINDOW {
        return None;
    }
    let mut spacing: Vec<f64> = time_s[..n].windows(2).map(|w| w[1] - w[0]).collect();
    spacing.sort_by(f64::total_cmp);
    let typical = spacing[spacing.len() / 2];
    if typical.is_nan() || typical <= 0.0 {
        return None;
    }
    let half = WINDOW / 2;
    let mut scaled: Vec<f64> = (half..n - half)
        .filter_map(|i| {
            let (t, y) = (
                &time_s[i - half..=i + half],
                &angle_deg[i - half..=i + half],
            );
            let span = t[WINDOW - 1] - t[0];
            (span > 0.0 && span <= GAP * typical * (WINDOW - 1) as f64)
                .then(|| middle_residual(t, y, span / 2.0))
                .flatten()
        })
        .collect();
    if scaled.len() < MIN_WINDOWS {
        return None;
    }
    let mid = scaled.len() / 2;
    let (_, median, _) = scaled.select_nth_unstable_by(mid, f64::total_cmp);
    let rough = *median / MEDIAN_CHI2_1;
    let kept: Vec<f64> = scaled
        .iter()
        .copied()
        .filter(|&v| v <= CUTOFF * rough)
        .collect();
    Some(kept.iter().sum::<f64>() / kept.len() as f64 / KEPT_MEAN)
}

/// A floor (deg²) as the tables and warnings write it: 3 decimals, or 2 significant digits
/// below 10⁻³ (a filtered IMU's, 8e-7 on a real recruitment curve, is not 0.000).
pub fn text(floor: f64) -> String {
    if floor >= 1e-3 {
        format!("{floor:.3}")
    } else {
        format!("{floor:.1e}")
    }
}

/// `r² / (1 − h₀₀)` of the window `(t, y)`'s middle sample, times taken from it and scaled by
/// `scale`; `None` when the window's times do not determine a cubic.
fn middle_residual(t: &[f64], y: &[f64], scale: f64) -> Option<f64> {
    let (t0, y0) = (t[WINDOW / 2], y[WINDOW / 2]);
    let mut vtv = Matrix4::<f64>::zeros();
    let mut vty = Vector4::<f64>::zeros();
    for (&tk, &yk) in t.iter().zip(y) {
        let u = (tk - t0) / scale;
        let row = Vector4::new(1.0, u, u * u, u * u * u);
        vtv += row * row.transpose();
        vty += row * yk;
    }
    let inverse = vtv.try_inverse()?;
    // The middle row of the design is (1, 0, 0, 0): ŷ₀ = β₀ and h₀₀ = (VᵀV)⁻¹₀₀.
    let fitted = (inverse * vty)[0];
    let leverage = inverse[(0, 0)];
    let r = y0 - fitted;
    (leverage < 1.0 - 1e-9).then(|| r * r / (1.0 - leverage))
}
