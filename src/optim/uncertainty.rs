//! What the data pin down at a least-squares fit (Gauss–Newton; Bates & Watts 1988 §2.3): the
//! forward-difference Jacobian `J` of the residuals `r` at the fit `x̂` gives the covariance of
//! the genes. With errors independent from sample to sample it would be
//!
//! `C_white = s² (JᵀJ)⁺`, `s² = ‖r‖² / (m − n)`
//!
//! (`m` residuals, `n` free genes; the pseudo-inverse, taken with `J`'s columns scaled to unit
//! norm, leaves out directions the data do not see at all). A trajectory's errors are not
//! independent: what the model misses at one sample it misses at the next, so `C_white`
//! counts each sample as news and is too small by about the errors' correlation length. The
//! covariance reported is the sandwich robust to that (Newey & West 1987),
//!
//! `C = m/(m − n) · (JᵀJ)⁺ S (JᵀJ)⁺`, `S = Σ_series Σ_t Σ_|l|≤L (1 − |l|/(L+1)) g_t g_{t+l}ᵀ`,
//!
//! `g_t = r_t J_tᵀ` within each series of correlated samples ([`LeastSquares::series`]), with
//! the bandwidth `L` twice the first lag at which the series' residual autocorrelation
//! reaches zero (searched up to a quarter of the series and 2000 samples): a window as long
//! as the misfit stays correlated, which a plug-in rule from the lag-1 correlation alone
//! (Andrews 1991) can underestimate when white measurement noise lies over a slow misfit.
//! Standard errors are `√C_ii`, correlations `C_ij / √(C_ii C_jj)`, and by the delta method
//! the standard error of any function `g(x)` of them is `√(∇gᵀ C ∇g)`.

use nalgebra::{DMatrix, DVector};

use super::problem::LeastSquares;

/// Relative singular values below this count as directions the data do not see.
const RANK_TOLERANCE: f64 = 1e-10;

/// The covariance of the free genes at a fit.
#[derive(Debug, Clone, PartialEq)]
pub struct Uncertainty {
    /// Indices of the genes the covariance is over (the free ones).
    pub genes: Vec<usize>,
    /// The fit.
    pub x: Vec<f64>,
    /// `C`, robust to errors correlated within a series.
    pub covariance: DMatrix<f64>,
    /// `C_white`, which takes every sample's error as independent.
    pub white_covariance: DMatrix<f64>,
    /// `s²`, the residual variance.
    pub residual_variance: f64,
    /// The bandwidth `L` of each series, in samples.
    pub bandwidths: Vec<usize>,
}

impl Uncertainty {
    /// At `x` of `problem`, over every gene with a non-empty range; `step` is the forward
    /// difference in units of each gene's range. `None` if the residuals fail there, or there
    /// are no more residuals than free genes.
    pub fn at(problem: &dyn LeastSquares, x: &[f64], step: f64) -> Option<Self> {
        let genes: Vec<usize> = problem
            .genes()
            .iter()
            .enumerate()
            .filter(|(_, g)| g.hi() > g.lo())
            .map(|(i, _)| i)
            .collect();
        let mut xs = Vec::with_capacity(genes.len());
        let mut steps = Vec::with_capacity(genes.len());
        for &j in &genes {
            let g = problem.genes()[j];
            let mut h = step * (g.hi() - g.lo());
            if x[j] + h > g.hi() {
                h = -h;
            }
            let mut v = x.to_vec();
            v[j] += h;
            steps.push(h);
            xs.push(v);
        }
        let r0 = problem.residuals(&[x.to_vec()]).pop()??;
        let r = problem.moved((x, &r0), &xs);
        let (m, n) = (r0.len(), genes.len());
        if m <= n {
            return None;
        }
        let mut jac = DMatrix::zeros(m, n);
        for (c, (rj, h)) in r.into_iter().zip(&steps).enumerate() {
            let rj = rj?;
            for i in 0..m {
                jac[(i, c)] = (rj[i] - r0[i]) / h;
            }
        }
        let s2 = r0.iter().map(|v| v * v).sum::<f64>() / (m - n) as f64;
        // Columns scaled to unit norm first, so that the rank tolerance compares directions,
        // not the genes' units (seconds against newton-metres).
        let norms = DVector::from_iterator(
            n,
            jac.column_iter()
                .map(|c| Some(c.norm()).filter(|&v| v > 0.0).unwrap_or(1.0)),
        );
        for (mut c, d) in jac.column_iter_mut().zip(norms.iter()) {
            c /= *d;
        }
        let jtj = jac.transpose() * &jac;
        let eps = RANK_TOLERANCE * jtj.diagonal().max().max(f64::MIN_POSITIVE);
        let inverse = jtj.pseudo_inverse(eps).ok()?;
        let series = problem.series(m);
        if series.iter().sum::<usize>() != m {
            return None;
        }
        let (scores, bandwidths) = robust_scores(&jac, &r0, &series);
        let unscale = DMatrix::from_diagonal(&norms.map(|d| 1.0 / d));
        let sandwich = &inverse * scores * &inverse * (m as f64 / (m - n) as f64);
        Some(Self {
            genes,
            x: x.to_vec(),
            covariance: symmetric(&unscale * sandwich * &unscale),
            white_covariance: symmetric(&unscale * inverse * &unscale * s2),
            residual_variance: s2,
            bandwidths,
        })
    }

    /// The same fit with `C_white` as its covariance: every sample's error taken as
    /// independent.
    pub fn white(&self) -> Self {
        Self {
            covariance: self.white_covariance.clone(),
            ..self.clone()
        }
    }

    fn column(&self, gene: usize) -> Option<usize> {
        self.genes.iter().position(|&g| g == gene)
    }

    /// The standard error of gene `gene` (0 if it was held).
    pub fn std_error(&self, gene: usize) -> f64 {
        self.column(gene)
            .map_or(0.0, |c| self.covariance[(c, c)].max(0.0).sqrt())
    }

    /// The correlation of two genes (0 if either was held or has no variance).
    pub fn correlation(&self, a: usize, b: usize) -> f64 {
        match (self.column(a), self.column(b)) {
            (Some(i), Some(j)) => {
                let d = (self.covariance[(i, i)] * self.covariance[(j, j)]).sqrt();
                if d > 0.0 {
                    self.covariance[(i, j)] / d
                } else {
                    0.0
                }
            }
            _ => 0.0,
        }
    }

    /// The standard error of `g(x)` by the delta method, its gradient by central differences
    /// of `rel` times each gene's standard error (0 where that is 0).
    pub fn of(&self, g: impl Fn(&[f64]) -> f64, rel: f64) -> f64 {
        let grad = DVector::from_iterator(
            self.genes.len(),
            self.genes.iter().map(|&j| {
                let h = rel * self.std_error(j);
                if h <= 0.0 {
                    return 0.0;
                }
                let (mut up, mut down) = (self.x.clone(), self.x.clone());
                up[j] += h;
                down[j] -= h;
                (g(&up) - g(&down)) / (2.0 * h)
            }),
        );
        (grad.transpose() * &self.covariance * &grad)[(0, 0)]
            .max(0.0)
            .sqrt()
    }
}

/// `(C + Cᵀ)/2`: a covariance is symmetric, and the products that make one are so only to
/// rounding (a correlation read either way round must be the same number). The diagonal is
/// unchanged bit for bit.
fn symmetric(c: DMatrix<f64>) -> DMatrix<f64> {
    (&c + c.transpose()) * 0.5
}

/// The longest lag searched for the residuals' autocorrelation to reach zero: 10 s at 200 Hz
/// (it bounds the search's cost on an hour-long trial).
const MAX_LAG: usize = 2000;

/// The bandwidth of a series of residuals `r`: twice the first lag `k ≥ 1` at which
/// `Σ_t r_t r_{t+k} ≤ 0`, searched up to a quarter of the series and [`MAX_LAG`] (0 for a
/// single sample).
fn bandwidth(r: &[f64]) -> usize {
    let len = r.len();
    let limit = (len / 4).clamp(1, MAX_LAG);
    let zero = (1..=limit)
        .find(|&k| {
            r.iter()
                .zip(&r[k.min(len)..])
                .map(|(a, b)| a * b)
                .sum::<f64>()
                <= 0.0
        })
        .unwrap_or(limit);
    (2 * zero).min(len.saturating_sub(1))
}

/// The long-run variance of a series `d` (Newey & West 1987): `γ_0 + 2 Σ_{l=1}^{L} (1 − l/(L+1)) γ_l`,
/// `γ_l = Σ_t (d_t − d̄)(d_{t+l} − d̄) / m`, at the bandwidth's `L`, so that `√(σ²_LR / m)` is
/// the standard error of the mean `d̄` of correlated samples (0 for fewer than two).
pub fn long_run_variance(d: &[f64]) -> f64 {
    let m = d.len();
    if m < 2 {
        return 0.0;
    }
    let mean = d.iter().sum::<f64>() / m as f64;
    let r: Vec<f64> = d.iter().map(|v| v - mean).collect();
    let l = bandwidth(&r);
    let gamma = |k: usize| r.iter().zip(&r[k..]).map(|(a, b)| a * b).sum::<f64>() / m as f64;
    let weighted: f64 = (1..=l)
        .map(|k| (1.0 - k as f64 / (l + 1) as f64) * gamma(k))
        .sum();
    (gamma(0) + 2.0 * weighted).max(0.0)
}

/// `S` of the module's sandwich and each series' bandwidth. Within a series the Bartlett sum
/// `h_t = Σ_|l|≤L (1 − |l|/K) g_{t+l}`, `K = L + 1`, is two running boxes of `K` samples
/// (`(K − |l|)/K` is a box convolved with itself), so `S = Σ_t g_t h_tᵀ` costs `O(m n²)`.
fn robust_scores(jac: &DMatrix<f64>, r: &[f64], series: &[usize]) -> (DMatrix<f64>, Vec<usize>) {
    let n = jac.ncols();
    let mut s = DMatrix::zeros(n, n);
    let mut bandwidths = Vec::with_capacity(series.len());
    let mut from = 0;
    for &len in series {
        let (rs, span) = (&r[from..from + len], from..from + len);
        let l = bandwidth(rs);
        bandwidths.push(l);
        let g = DMatrix::from_fn(len, n, |t, c| rs[t] * jac[(span.start + t, c)]);
        let k = l + 1;
        // Forward box b_t = Σ_{u=t}^{t+K−1} g_u, then backward box h_t = Σ_{s=t−K+1}^{t} b_s / K.
        let mut b = DMatrix::zeros(len, n);
        let mut run = DVector::zeros(n);
        for t in (0..len).rev() {
            run += g.row(t).transpose();
            if t + k < len {
                run -= g.row(t + k).transpose();
            }
            b.set_row(t, &run.transpose());
        }
        let mut h = DMatrix::zeros(len, n);
        run.fill(0.0);
        for t in 0..len {
            run += b.row(t).transpose();
            if t >= k {
                run -= b.row(t - k).transpose();
            }
            h.set_row(t, &(&run / k as f64).transpose());
        }
        s += g.transpose() * h;
        from += len;
    }
    ((&s + s.transpose()) * 0.5, bandwidths)
}
