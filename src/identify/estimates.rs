//! What a session pins down (project extension, SPEC §4.5): standard errors of the
//! identified parameters from each fit's Jacobian ([`crate::optim::Uncertainty`]), each fit's
//! correlation matrix, and the pairs the data cannot separate.

use super::muscle::MuscleProblem;
use super::stage1::PassiveProblem;
use crate::model::{Correlation, CorrelationMatrix, Estimate, Stage2Settings};

/// Whether gene `g` of `x` sits on a bound of its range.
fn at_bound(problem: &dyn crate::optim::LeastSquares, x: &[f64], g: usize) -> bool {
    let gene = problem.genes()[g];
    let slack = 1e-6 * (gene.hi() - gene.lo());
    x[g] <= gene.lo() + slack || x[g] >= gene.hi() - slack
}

/// The estimates of genes `named` (name, gene) of `problem` at its fit `x`.
fn gene_estimates(
    u: &crate::optim::Uncertainty,
    problem: &dyn crate::optim::LeastSquares,
    x: &[f64],
    named: &[(&str, usize)],
) -> Vec<Estimate> {
    let white = u.white();
    named
        .iter()
        .map(|&(name, g)| Estimate {
            name: name.into(),
            value: x[g],
            std_error: u.std_error(g),
            white_std_error: white.std_error(g),
            at_bound: at_bound(problem, x, g),
        })
        .collect()
}

/// Correlations at least this strong say the data cannot separate two parameters.
pub const INSEPARABLE: f64 = 0.9;

/// What the session pins down: standard errors of the body's identifiable combinations and
/// parameters (stage 1's Jacobian on the pendulum) and of the activation stage and fatigue
/// (stage 2's, on the smooth form with its ridges, at the fit), and the pairs of them the
/// data cannot separate (|correlation| ≥ [`INSEPARABLE`]).
pub(super) fn identified(
    stage1: Option<(&PassiveProblem, &[f64])>,
    (table, start, x2, settings): (&MuscleProblem<'_>, &[f64], &[f64], &Stage2Settings),
) -> (Vec<Estimate>, Vec<Correlation>, Vec<CorrelationMatrix>) {
    use crate::optim::{Anchored, Uncertainty};
    const STEP: f64 = 1e-3;
    let mut estimates = Vec::new();
    let mut correlated = Vec::new();
    let mut correlations = Vec::new();
    let mut pairs = |u: &Uncertainty, named: &[(&str, usize)]| {
        // One correlation per pair, written to both triangles.
        let mut matrix = vec![vec![1.0; named.len()]; named.len()];
        for (i, &(a, ga)) in named.iter().enumerate() {
            for (j, &(b, gb)) in named.iter().enumerate().skip(i + 1) {
                let r = match u.correlation(ga, gb) {
                    r if r.is_finite() => r.clamp(-1.0, 1.0),
                    _ => 0.0,
                };
                (matrix[i][j], matrix[j][i]) = (r, r);
                if r.abs() >= INSEPARABLE {
                    correlated.push(Correlation {
                        a: a.into(),
                        b: b.into(),
                        correlation: r,
                    });
                }
            }
        }
        correlations.push(CorrelationMatrix {
            names: named.iter().map(|(n, _)| n.to_string()).collect(),
            matrix,
        });
    };
    if let Some((stage1, x1, u)) =
        stage1.and_then(|(p, x)| Some((p, x, Uncertainty::at(p, x, STEP)?)))
    {
        let body = |x: &[f64]| stage1.decode(x).body;
        type Combination = (&'static str, fn(&crate::model::subject::BodyParams) -> f64);
        let combinations: [Combination; 3] = [
            ("I_k = I1 + m1 r1² + m2 (q2² + r2²) (kg m²)", |b| {
                b.knee_inertia()
            }),
            ("m1 r1 + m2 q2 (kg m)", |b| b.shank_lever()),
            ("m2 r2 (kg m)", |b| b.m2 * b.r2),
        ];
        for (name, f) in combinations {
            estimates.push(Estimate {
                name: name.into(),
                value: f(&body(x1)),
                std_error: u.of(|x| f(&body(x)), 1e-2),
                white_std_error: u.white().of(|x| f(&body(x)), 1e-2),
                at_bound: false,
            });
        }
        let named = [
            ("m1 (kg)", 0),
            ("m2 (kg)", 1),
            ("I1 (kg m²)", 2),
            ("r1 (m)", 3),
            ("r2 (m)", 4),
        ];
        estimates.extend(gene_estimates(&u, stage1, x1, &named));
        pairs(&u, &named);
    }
    // The Jacobian on the search step: its derivatives differ little from the fit's own, at
    // a quarter of the cost.
    let all = vec![true; x2.len()];
    let (problems, pendulum) = table.copies_at(settings.search_stepping());
    let searching = table.on(&problems, pendulum.as_ref());
    let anchored = Anchored::new(&searching, start.to_vec(), &all, table.ridges(settings));
    if let Some(u) = Uncertainty::at(&anchored, x2, STEP) {
        let stage = table.stage_genes();
        let fatigue = table.fatigue_genes();
        let mut named: Vec<(&str, usize)> = [
            "activation τ (s)",
            "activation δ (s)",
            "recruitment threshold (µs)",
            "recruitment scale (µs)",
            "deactivation τ_d (s)",
        ]
        .into_iter()
        .zip(stage)
        .collect();
        named.extend(crate::model::FATIGUE_ESTIMATES.into_iter().zip(fatigue));
        named.extend(
            table
                .friction_gene()
                .map(|g| ("passive friction c (Nm)", g)),
        );
        estimates.extend(gene_estimates(&u, table, x2, &named));
        pairs(&u, &named);
    }
    (estimates, correlated, correlations)
}
