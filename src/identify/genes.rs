//! The gene layouts of the identification problems: the bounds an optimiser searches within
//! for each parameter of the fuzzy knee models (SPEC §3.2–3.3, §5). The models themselves
//! (`moments::fuzzy`) only read and write their flat parameter vectors.

use crate::model::moments::fuzzy::{MfShape, RuleBase};
use crate::optim::Gene;

/// Bounds of one membership function's genes: three breakpoints in [−1.5, 1.5], or a centre
/// in [−1, 1] and a width in [0.02, 1].
pub fn mf_genes(shape: MfShape) -> Vec<Gene> {
    match shape {
        MfShape::Tri => vec![Gene::real(-1.5, 1.5); 3],
        MfShape::Gauss => vec![Gene::real(-1.0, 1.0), Gene::real(0.02, 1.0)],
    }
}

/// Gene bounds of an input scaling factor: `[0.5, 2] / max|x|` of the training data (SPEC §5).
pub fn input_scale_gene(max_abs: f64) -> Gene {
    Gene::real(0.5 / max_abs, 2.0 / max_abs)
}

/// The passive model's 73 (triangular) or 58 (Gaussian) genes: 15 membership functions, 25
/// weights in [0, 1], input scales from the training data's `max |θ|` (deg) and `max |θ̇|`
/// (deg/s), `S3 ∈ [1, 50]` Nm (SPEC §3.2, §5). The order of `PassiveModel::to_genes`.
pub fn passive_genes(shape: MfShape, max_angle_deg: f64, max_velocity_deg_s: f64) -> Vec<Gene> {
    let mut g: Vec<Gene> = (0..15).flat_map(|_| mf_genes(shape)).collect();
    g.extend([Gene::real(0.0, 1.0); 25]);
    g.push(input_scale_gene(max_angle_deg));
    g.push(input_scale_gene(max_velocity_deg_s));
    g.push(Gene::real(1.0, 50.0));
    g
}

/// The active model's 439 (grid125: consequent, AND/OR, weight per rule) or 689 (full625:
/// a weight per rule) genes: 20 triangular membership functions, the rules, input scales
/// from the training data's `max` pulsewidth (µs), `max |θ|` (deg) and `max |θ̇|` (deg/s),
/// `S4 ∈ [1, 100]` Nm (SPEC §3.3, §5). The order of `ActiveModel::to_genes`.
pub fn active_genes(
    rule_base: RuleBase,
    max_pw: f64,
    max_angle: f64,
    max_velocity: f64,
) -> Vec<Gene> {
    let mut g: Vec<Gene> = (0..20).flat_map(|_| mf_genes(MfShape::Tri)).collect();
    match rule_base {
        RuleBase::Grid125 => {
            for _ in 0..125 {
                g.push(Gene::Integer { lo: 0, hi: 4 });
                g.push(Gene::Integer { lo: 0, hi: 1 });
                g.push(Gene::real(0.0, 1.0));
            }
        }
        RuleBase::Full625 => g.extend([Gene::real(0.0, 1.0); 625]),
    }
    g.push(input_scale_gene(max_pw));
    g.push(input_scale_gene(max_angle));
    g.push(input_scale_gene(max_velocity));
    g.push(Gene::real(1.0, 100.0));
    g
}
