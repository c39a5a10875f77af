//! Centroid defuzzification of the clipped, max-aggregated output terms (SPEC §3.1).

use serde::{Deserialize, Serialize};

use super::{MAX_TERMS, SAMPLES, Variable};

/// How the centroid is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Defuzz {
    /// MATLAB's default: `Σ μ_k y_k / Σ μ_k` over 101 evenly spaced points of the range.
    #[default]
    Sampled,
    /// The exact integral `∫ y μ / ∫ μ` of the piecewise-linear aggregate (trimf/trapmf outputs).
    Exact,
}

/// Middle of the range: the output when no rule fires (SPEC §3.1).
fn middle([lo, hi]: [f64; 2]) -> f64 {
    (lo + hi) / 2.0
}

/// MATLAB's sampled centroid; `table[j][k]` is output term `j` at sample point `points[k]`,
/// zero outside `support[j]`. Only the firing terms' supports are visited, and the sums run over
/// four interleaved partial sums (a fixed order, so results are reproducible).
pub fn sampled_centroid(
    range: [f64; 2],
    points: &[f64; SAMPLES],
    table: &[[f64; SAMPLES]],
    support: &[(usize, usize)],
    alpha: &[f64],
) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { sampled_centroid_avx2(range, points, table, support, alpha) };
    }
    sampled_centroid_portable(range, points, table, support, alpha)
}

/// [`sampled_centroid`] compiled for AVX2 (4 lanes of f64 instead of 2): the same operations
/// in the same order, so the same result to the bit.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn sampled_centroid_avx2(
    range: [f64; 2],
    points: &[f64; SAMPLES],
    table: &[[f64; SAMPLES]],
    support: &[(usize, usize)],
    alpha: &[f64],
) -> f64 {
    sampled_centroid_portable(range, points, table, support, alpha)
}

#[inline(always)]
fn sampled_centroid_portable(
    range: [f64; 2],
    points: &[f64; SAMPLES],
    table: &[[f64; SAMPLES]],
    support: &[(usize, usize)],
    alpha: &[f64],
) -> f64 {
    let mut firing = [(0usize, 0.0f64); MAX_TERMS];
    let mut n = 0;
    let (mut first, mut last) = (SAMPLES, 0);
    for (j, (&(lo, hi), &a)) in support.iter().zip(alpha).enumerate() {
        if a > 0.0 && lo < hi {
            firing[n] = (j, a);
            n += 1;
            first = first.min(lo);
            last = last.max(hi);
        }
    }
    if n == 0 {
        return middle(range);
    }
    // The aggregate over the firing terms' supports only. Plain comparisons (α and the table
    // are finite: no NaN handling needed) vectorise.
    let mut agg = [0.0f64; SAMPLES];
    for &(j, a) in &firing[..n] {
        let (lo, hi) = support[j];
        for (m, &v) in agg[lo..hi].iter_mut().zip(&table[j][lo..hi]) {
            let clipped = if v < a { v } else { a };
            *m = if clipped > *m { clipped } else { *m };
        }
    }
    let (agg, ys) = (&agg[first..last], &points[first..last]);
    let (mut num, mut den) = ([0.0f64; 4], [0.0f64; 4]);
    let mut chunks = agg.chunks_exact(4).zip(ys.chunks_exact(4));
    for (m, y) in &mut chunks {
        for l in 0..4 {
            num[l] += m[l] * y[l];
            den[l] += m[l];
        }
    }
    let tail = agg.len() - agg.len() % 4;
    for (l, (&m, &y)) in agg[tail..].iter().zip(&ys[tail..]).enumerate() {
        num[l] += m * y;
        den[l] += m;
    }
    let num = (num[0] + num[1]) + (num[2] + num[3]);
    let den = (den[0] + den[1]) + (den[2] + den[3]);
    if den == 0.0 { middle(range) } else { num / den }
}

/// Aggregate `max_j min(α_j, μ_j(y))`.
fn aggregate(output: &Variable, alpha: &[f64], y: f64) -> f64 {
    output
        .terms
        .iter()
        .zip(alpha)
        .fold(0.0, |m, (t, &a)| m.max(a.min(t.mf.eval(y))))
}

/// Straight pieces of a piecewise-linear term: `(x0, y0, x1, y1)`.
fn pieces(bp: &[f64], out: &mut Vec<(f64, f64, f64, f64)>) {
    let heights: &[f64] = if bp.len() == 3 {
        &[0.0, 1.0, 0.0]
    } else {
        &[0.0, 1.0, 1.0, 0.0]
    };
    for i in 0..bp.len() - 1 {
        if bp[i + 1] > bp[i] {
            out.push((bp[i], heights[i], bp[i + 1], heights[i + 1]));
        }
    }
}

/// Exact centroid. Between consecutive kinks (breakpoints, crossings of a piece with a clip
/// level, crossings of two pieces) the aggregate is linear, so each interval integrates in
/// closed form from its one-sided end values.
pub fn exact_centroid(output: &Variable, alpha: &[f64]) -> f64 {
    let [lo, hi] = output.range;
    let mut segs = Vec::with_capacity(4 * MAX_TERMS);
    for t in &output.terms {
        pieces(
            &t.mf.breakpoints().expect("checked by Fis::with_defuzz"),
            &mut segs,
        );
    }
    let mut xs = vec![lo, hi];
    let line = |&(x0, y0, x1, y1): &(f64, f64, f64, f64)| ((y1 - y0) / (x1 - x0), x0, y0);
    for s in &segs {
        xs.extend([s.0, s.2]);
        let (slope, x0, y0) = line(s);
        for &a in alpha {
            if slope != 0.0 {
                xs.push(x0 + (a - y0) / slope);
            }
        }
    }
    for (i, s) in segs.iter().enumerate() {
        let (m1, x1, y1) = line(s);
        for r in &segs[i + 1..] {
            let (m2, x2, y2) = line(r);
            if m1 != m2 {
                // y1 + m1 (x − x1) = y2 + m2 (x − x2)
                xs.push((y2 - y1 + m1 * x1 - m2 * x2) / (m1 - m2));
            }
        }
    }
    xs.retain(|x| x.is_finite() && *x >= lo && *x <= hi);
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let (mut area, mut moment) = (0.0, 0.0);
    for w in xs.windows(2) {
        let (u, v) = (w[0], w[1]);
        let h = v - u;
        if h <= 0.0 {
            continue;
        }
        // Linear inside (u, v): two interior values give the one-sided end values.
        let p = aggregate(output, alpha, u + h / 3.0);
        let q = aggregate(output, alpha, u + 2.0 * h / 3.0);
        let (mu_u, mu_v) = (2.0 * p - q, 2.0 * q - p);
        area += h * (mu_u + mu_v) / 2.0;
        moment += h / 6.0 * (u * (2.0 * mu_u + mu_v) + v * (mu_u + 2.0 * mu_v));
    }
    if area <= 0.0 {
        middle(output.range)
    } else {
        moment / area
    }
}
