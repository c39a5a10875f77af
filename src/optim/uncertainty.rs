//! What the data pin down at a least-squares fit (Gauss–Newton; Bates & Watts 1988 §2.3): the
//! forward-difference Jacobian `J` of the residuals at the fit `x̂` gives the covariance of the
//! genes
//!
//! `C = s² (JᵀJ)⁺`, `s² = ‖r‖² / (m − n)`,
//!
//! (`m` residuals, `n` free genes; the pseudo-inverse, taken with `J`'s columns scaled to unit
//! norm, leaves out directions the data do not see at all), their standard errors `√C_ii`, correlations `C_ij / √(C_ii C_jj)`, and by the
//! delta method the standard error of any function `g(x)` of them: `√(∇gᵀ C ∇g)`.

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
    pub covariance: DMatrix<f64>,
    /// `s²`, the residual variance.
    pub residual_variance: f64,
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
        let mut xs = vec![x.to_vec()];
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
        let mut r = problem.residuals(&xs).into_iter();
        let r0 = r.next()??;
        let (m, n) = (r0.len(), genes.len());
        if m <= n {
            return None;
        }
        let mut jac = DMatrix::zeros(m, n);
        for (c, (rj, h)) in r.zip(&steps).enumerate() {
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
        let unscale = DMatrix::from_diagonal(&norms.map(|d| 1.0 / d));
        Some(Self {
            genes,
            x: x.to_vec(),
            covariance: &unscale * inverse * &unscale * s2,
            residual_variance: s2,
        })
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
