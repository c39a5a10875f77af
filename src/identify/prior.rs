//! The equation-error start of stage 2 (project method, SPEC §3.6: "the global search or a
//! physiological prior start matters"). From the measured angles alone, with the stage-1
//! body and passive model known, the active moment the knee needed is
//!
//! `M_a(t) = I_k θ̈ − M_g(θ) − M_p(θ, θ̇)` (SPEC §2.1),
//!
//! with `θ, θ̇, θ̈` from local quadratic fits of the samples (Savitzky–Golay). The muscle's
//! structure (SPEC §4.2's form, from the FES literature) is `M_a = a · F(θ, θ̇)`: the
//! activation times a map of angle and velocity. Given the activation stage, `F` on the grid of
//! the membership functions' centres is a linear least-squares problem (bilinear between nodes,
//! difference penalties across them); a grid search over the stage's parameters picks the one
//! that explains the data best. The simulation-based fit starts from the fuzzy model that
//! reproduces `a_j · F` at every node.

use nalgebra::{DMatrix, DVector};

use super::TrialSeries;
use crate::dynamics::RigidShankFoot;
use crate::formats::stimulation::PulseTrain;
use crate::model::moments::activation::Activation;
use crate::model::moments::passive::PassiveMoment;
use crate::model::moments::table::bilinear;
use crate::model::subject::BodyParams;

/// Samples on each side of the local quadratic fit (9 samples, 0.4 s at 20 Hz).
pub const HALF_WIDTH: usize = 4;

/// Angle (rad), velocity (rad/s) and acceleration (rad/s²) at each sample, from the least-
/// squares quadratic through the `2·HALF_WIDTH + 1` samples around it (fewer at the ends).
pub fn derivatives(trial: &TrialSeries) -> Vec<[f64; 3]> {
    let (t, y) = (&trial.time_s, &trial.angle_deg);
    let n = t.len();
    (0..n)
        .map(|i| {
            let lo = i
                .saturating_sub(HALF_WIDTH)
                .min(n.saturating_sub(2 * HALF_WIDTH + 1));
            let hi = (lo + 2 * HALF_WIDTH + 1).min(n);
            // Normal equations of y ≈ c0 + c1 s + c2 s², s = t − t_i.
            let mut a = nalgebra::Matrix3::<f64>::zeros();
            let mut b = nalgebra::Vector3::<f64>::zeros();
            for j in lo..hi {
                let s = t[j] - t[i];
                let p = nalgebra::Vector3::new(1.0, s, s * s);
                a += p * p.transpose();
                b += p * y[j].to_radians();
            }
            match a.cholesky() {
                Some(c) => {
                    let c = c.solve(&b);
                    [c[0], c[1], 2.0 * c[2]]
                }
                None => [y[i].to_radians(), 0.0, 0.0],
            }
        })
        .collect()
}

/// The active moment (Nm) the knee needed at each sample: `I_k θ̈ − M_g(θ) − M_p(θ, θ̇)`.
pub fn required_moment(body: &BodyParams, passive: &PassiveMoment, d: &[[f64; 3]]) -> Vec<f64> {
    let rigid = RigidShankFoot::new(*body);
    d.iter()
        .map(|&[theta, omega, alpha]| {
            body.knee_inertia() * alpha
                - rigid.gravity_moment(theta)
                - passive.eval_deg(theta.to_degrees(), omega.to_degrees())
        })
        .collect()
}

/// The activation `a = lag(r(PW(t − δ)))` (SPEC §3.6) at the sample times, integrated at `dt`
/// from rest; linear between the step boundaries around each time.
pub fn activation_at(programme: &PulseTrain, times: &[f64], a: &Activation, dt: f64) -> Vec<f64> {
    let mut lag = a.lag();
    let mut out = Vec::with_capacity(times.len());
    let (mut k, mut prev) = (0usize, 0.0);
    for &t in times {
        while (k as f64) * dt < t - 1e-12 {
            prev = lag.value();
            let tk = k as f64 * dt;
            lag.advance(tk, a.recruitment(programme.at(tk)), dt);
            k += 1;
        }
        let w = if k == 0 {
            1.0
        } else {
            1.0 - (k as f64 * dt - t) / dt
        };
        out.push(prev + w * (lag.value() - prev));
    }
    out
}

/// A grid of nodes over the normalised angle and velocity, at the membership functions'
/// centres; the map is `gain · F(angle, velocity)`, bilinear in `F` between the nodes.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeGrid {
    /// Increasing node positions of angle and velocity.
    pub nodes: [Vec<f64>; 2],
}

impl NodeGrid {
    fn size(&self) -> [usize; 2] {
        [self.nodes[0].len(), self.nodes[1].len()]
    }

    fn index(&self, i: [usize; 2]) -> usize {
        i[0] * self.nodes[1].len() + i[1]
    }

    /// The bilinear weights of the 4 nodes around `x` (clamped to the grid).
    fn weights(&self, x: [f64; 2]) -> [(usize, f64); 4] {
        bilinear([&self.nodes[0], &self.nodes[1]], x)
    }

    /// Node values `F` minimising `Σ (gain_i F(x_i) − b_i)² + λ₂ Σ (second differences)² +
    /// λ₁ Σ (first differences)²` along each axis, and the data part of that cost. The second
    /// differences keep the map smooth; the first ones make it level off, not run away, where
    /// no sample reaches.
    pub fn fit(
        &self,
        x: &[[f64; 2]],
        gain: &[f64],
        b: &[f64],
        (smoothness, flatness): (f64, f64),
    ) -> (Vec<f64>, f64) {
        let size = self.size();
        let n = size[0] * size[1];
        let mut ata = DMatrix::<f64>::zeros(n, n);
        let mut atb = DVector::<f64>::zeros(n);
        for ((xi, &g), &bi) in x.iter().zip(gain).zip(b) {
            let w = self.weights(*xi).map(|(j, w)| (j, g * w));
            for &(j, wj) in &w {
                atb[j] += wj * bi;
                for &(k, wk) in &w {
                    ata[(j, k)] += wj * wk;
                }
            }
        }
        let mut penalise = |row: &[(usize, f64)], weight: f64| {
            for &(j, wj) in row {
                for &(k, wk) in row {
                    ata[(j, k)] += weight * wj * wk;
                }
            }
        };
        for d in 0..2 {
            for i0 in 0..size[0] {
                for i1 in 0..size[1] {
                    let i = [i0, i1];
                    let step = |i: [usize; 2], by: usize| {
                        let mut j = i;
                        j[d] += by;
                        self.index(j)
                    };
                    if i[d] + 1 < size[d] {
                        penalise(&[(self.index(i), -1.0), (step(i, 1), 1.0)], flatness);
                    }
                    if i[d] + 2 < size[d] {
                        penalise(
                            &[(self.index(i), 1.0), (step(i, 1), -2.0), (step(i, 2), 1.0)],
                            smoothness,
                        );
                    }
                }
            }
        }
        // A faint ridge, so that nodes nothing constrains stay at zero.
        for j in 0..n {
            ata[(j, j)] += 1e-9 * (1.0 + smoothness);
        }
        let f = ata
            .cholesky()
            .map(|c| c.solve(&atb))
            .unwrap_or_else(|| DVector::zeros(n));
        let cost = x
            .iter()
            .zip(gain)
            .zip(b)
            .map(|((xi, g), bi)| {
                let m: f64 = self.weights(*xi).iter().map(|&(j, w)| w * f[j]).sum();
                (g * m - bi).powi(2)
            })
            .sum::<f64>();
        (f.iter().copied().collect(), cost)
    }
}
