//! The Mamdani engine against hand-computed cases and integrals (SPEC §3.1–3.3).

use fesknee::fuzzy::fis_file::{from_fis, to_fis};
use fesknee::fuzzy::{
    Clause, Connective, Defuzz, Fis, FisError, Inference, Mf, Rule, Term, Variable,
};
use fesknee::identify::genes::{active_genes, passive_genes};
use fesknee::model::moments::fuzzy::{ActiveModel, MfShape, PassiveModel, RuleBase};
use fesknee::model::moments::table::MomentTable;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn membership_functions_match_matlab_definitions() {
    let tri = |x, a, b, c| Mf::Trimf { a, b, c }.eval(x);
    assert_eq!(tri(0.25, 0.0, 0.5, 1.0), 0.5);
    assert_eq!(tri(0.5, 0.0, 0.5, 1.0), 1.0);
    assert_eq!(tri(-0.1, 0.0, 0.5, 1.0), 0.0);
    assert_eq!(tri(1.2, 0.0, 0.5, 1.0), 0.0);
    // Degenerate (a = b, b = c): vertical sides, MATLAB's trimf.m.
    assert_eq!(tri(0.0, 0.0, 0.0, 1.0), 1.0);
    assert_eq!(tri(0.5, 0.0, 0.0, 1.0), 0.5);
    assert_eq!(tri(-0.1, 0.0, 0.0, 1.0), 0.0);
    assert_eq!(tri(1.0, 0.0, 1.0, 1.0), 1.0);
    assert_eq!(tri(0.75, 0.0, 1.0, 1.0), 0.75);
    assert_eq!(tri(0.3, 0.3, 0.3, 0.3), 1.0);
    let g = Mf::Gaussmf { sigma: 1.0, c: 0.0 };
    assert_eq!(g.eval(0.0), 1.0);
    assert!(close(g.eval(1.0), (-0.5f64).exp(), 1e-15));
    assert!(close(
        Mf::Gaussmf { sigma: 0.5, c: 1.0 }.eval(0.0),
        (-2.0f64).exp(),
        1e-15
    ));
    let trap = |x| {
        Mf::Trapmf {
            a: 0.0,
            b: 1.0,
            c: 2.0,
            d: 3.0,
        }
        .eval(x)
    };
    assert_eq!(
        (trap(0.5), trap(1.5), trap(2.5), trap(3.5), trap(-1.0)),
        (0.5, 1.0, 0.5, 0.0, 0.0)
    );
    assert_eq!(
        Mf::Trapmf {
            a: 0.0,
            b: 0.0,
            c: 1.0,
            d: 2.0
        }
        .eval(0.0),
        1.0
    );
}

fn var(name: &str, range: [f64; 2], mfs: &[Mf]) -> Variable {
    Variable {
        name: name.into(),
        range,
        terms: mfs
            .iter()
            .enumerate()
            .map(|(i, &mf)| Term {
                name: format!("T{i}"),
                mf,
            })
            .collect(),
    }
}

/// One input with A = trimf(0, .5, 1); output [0, 1] with the ramp trimf(0, 0, 1).
fn one_rule(weight: f64) -> Fis {
    Fis::new(
        "t",
        vec![var(
            "x",
            [0.0, 1.0],
            &[Mf::Trimf {
                a: 0.0,
                b: 0.5,
                c: 1.0,
            }],
        )],
        var(
            "y",
            [0.0, 1.0],
            &[Mf::Trimf {
                a: 0.0,
                b: 0.0,
                c: 1.0,
            }],
        ),
        vec![Rule {
            antecedent: vec![Clause::Is(0)],
            connective: Connective::And,
            weight,
            consequent: 0,
        }],
    )
    .unwrap()
}

#[test]
fn centroid_of_a_ramp_by_hand() {
    // α = 1: Σ(1 − y)y / Σ(1 − y) over y = k/100 = 16.665 / 50.5 = 0.33; exactly 1/3.
    let f = one_rule(1.0);
    assert!(close(f.eval(&[0.5]), 0.33, 1e-12));
    assert!(close(
        f.with_defuzz(Defuzz::Exact).unwrap().eval(&[0.5]),
        1.0 / 3.0,
        1e-12
    ));
    // α = 0.5 (input at 0.25, or a weight of 0.5 at the peak): μ = min(0.5, 1 − y).
    // Sampled: 14.5825 / 37.75 = 0.386291…; exact: 0.1458333 / 0.375 = 7/18.
    let sampled = 14.5825 / 37.75;
    assert!(close(one_rule(1.0).eval(&[0.25]), sampled, 1e-12));
    assert!(
        close(one_rule(0.5).eval(&[0.5]), sampled, 1e-12),
        "firing = weight × antecedent"
    );
    let exact = one_rule(1.0).with_defuzz(Defuzz::Exact).unwrap();
    assert!(close(exact.eval(&[0.25]), 7.0 / 18.0, 1e-12));
}

#[test]
fn no_rule_firing_gives_the_middle_of_the_output_range() {
    let f = Fis::new(
        "t",
        vec![var(
            "x",
            [0.0, 1.0],
            &[Mf::Trimf {
                a: 0.0,
                b: 0.5,
                c: 1.0,
            }],
        )],
        var(
            "y",
            [0.0, 2.0],
            &[Mf::Trimf {
                a: 0.0,
                b: 0.0,
                c: 1.0,
            }],
        ),
        vec![Rule {
            antecedent: vec![Clause::Is(0)],
            connective: Connective::And,
            weight: 1.0,
            consequent: 0,
        }],
    )
    .unwrap();
    // Outside the input range MATLAB evaluates the term as given (here 0): nothing fires.
    assert_eq!(f.eval(&[2.0]), 1.0);
    assert_eq!(
        f.clone().with_defuzz(Defuzz::Exact).unwrap().eval(&[-3.0]),
        1.0
    );
    // A zero weight fires nothing either.
    assert_eq!(one_rule(0.0).eval(&[0.5]), 0.5);
}

/// Two inputs, terms A = trimf(0, 0, 1) on both; one rule with the given clauses.
fn two_input(clauses: [Clause; 2], connective: Connective) -> Fis {
    let a = [Mf::Trimf {
        a: 0.0,
        b: 0.0,
        c: 1.0,
    }];
    Fis::new(
        "t",
        vec![var("x1", [0.0, 1.0], &a), var("x2", [0.0, 1.0], &a)],
        var(
            "y",
            [0.0, 1.0],
            &[Mf::Trimf {
                a: 0.0,
                b: 0.0,
                c: 1.0,
            }],
        ),
        vec![Rule {
            antecedent: clauses.to_vec(),
            connective,
            weight: 1.0,
            consequent: 0,
        }],
    )
    .unwrap()
}

#[test]
fn connectives_dont_care_and_not() {
    // μ(x1 = 0.8) = 0.2, μ(x2 = 0.3) = 0.7.
    let x = [0.8, 0.3];
    let alpha = |f: &Fis| f.term_strengths(&x)[0];
    let (is, any, not) = (Clause::Is(0), Clause::Any, Clause::IsNot(0));
    assert!(close(
        alpha(&two_input([is, is], Connective::And)),
        0.2,
        1e-12
    ));
    assert!(close(
        alpha(&two_input([is, is], Connective::Or)),
        0.7,
        1e-12
    ));
    // Don't care: 1 in AND, 0 in OR.
    assert!(close(
        alpha(&two_input([is, any], Connective::And)),
        0.2,
        1e-12
    ));
    assert!(close(
        alpha(&two_input([any, is], Connective::Or)),
        0.7,
        1e-12
    ));
    assert!(close(
        alpha(&two_input([is, any], Connective::Or)),
        0.2,
        1e-12
    ));
    // NOT: 1 − μ.
    assert!(close(
        alpha(&two_input([not, is], Connective::And)),
        0.7,
        1e-12
    ));
    assert!(close(
        alpha(&two_input([not, not], Connective::Or)),
        0.8,
        1e-12
    ));
}

/// S1 = 1/100 deg, S2 = 1/200 deg/s, S3 = 10 Nm, regular triangles, weights 1.
fn passive_regular() -> PassiveModel {
    PassiveModel::regular(MfShape::Tri, 0.01, 0.005, 10.0, 1.0)
}

#[test]
fn passive_table3_model_by_hand() {
    let m = passive_regular().moment().unwrap();
    // θ = 0, θ̇ = 0: only (ZO, ZO) → ZO fires; ZO is symmetric about 0.
    assert!(close(m.eval_deg(0.0, 0.0), 0.0, 1e-12));
    // θ = 25° → x = 0.25: angle ZO = PS = 0.5; θ̇ = 0: velocity ZO = 1. Rules (ZO,ZO) → ZO and
    // (PS,ZO) → NS fire at 0.5; the union of both clipped triangles is a trapezoid on
    // [−1, 0.5] symmetric about −0.25, so y_n = −0.25 and M = 10 · −0.25 = −2.5 Nm.
    assert!(close(m.eval_deg(25.0, 0.0), -2.5, 1e-9));
    // Mirror image: θ = −25° gives PS and ZO, +2.5 Nm; θ̇ = 50 deg/s (x = 0.25) gives (ZO,ZO)
    // and (ZO,PS) → NS, −2.5 Nm again.
    assert!(close(m.eval_deg(-25.0, 0.0), 2.5, 1e-9));
    assert!(close(m.eval_deg(0.0, 50.0), -2.5, 1e-9));
    // Inputs beyond ±1/S saturate (SPEC §3.1): 150° is 100°, where only PB → (PB,ZO) → NB.
    assert_eq!(m.eval_deg(150.0, 0.0), m.eval_deg(100.0, 0.0));
    let nb = Mf::Trimf {
        a: -1.5,
        b: -1.0,
        c: -0.5,
    };
    // NB clipped to [−1, 1]: samples y = −1 … −0.5 weigh 1 … 0; by hand Σμy/Σμ over 26 points.
    let (mut num, mut den) = (0.0, 0.0);
    for k in 0..=100 {
        let y = -1.0 + k as f64 / 50.0;
        num += nb.eval(y) * y;
        den += nb.eval(y);
    }
    assert!(close(m.eval_deg(100.0, 0.0), 10.0 * num / den, 1e-9));
    // A weight changes the firing strength: (PS,ZO) at 0.5 → NS fires at 0.25 only.
    let mut weighted = passive_regular();
    weighted.weights[3 * 5 + 2] = 0.5;
    assert!(weighted.moment().unwrap().eval_deg(25.0, 0.0) > -2.5);
}

#[test]
fn gene_counts_are_the_papers() {
    assert_eq!(passive_genes(MfShape::Tri, 70.0, 300.0).len(), 73);
    assert_eq!(passive_genes(MfShape::Gauss, 70.0, 300.0).len(), 58);
    assert_eq!(
        active_genes(RuleBase::Grid125, 300.0, 70.0, 300.0).len(),
        439
    );
    assert_eq!(
        active_genes(RuleBase::Full625, 300.0, 70.0, 300.0).len(),
        689
    );
    for shape in [MfShape::Tri, MfShape::Gauss] {
        let m = PassiveModel::regular(shape, 0.01, 0.005, 10.0, 0.9);
        assert_eq!(PassiveModel::from_genes(shape, &m.to_genes()), m);
    }
    for base in [RuleBase::Grid125, RuleBase::Full625] {
        let m = ActiveModel::regular(base, [0.003, 0.01, 0.005, 20.0], 0.5, |t| t[0]);
        assert_eq!(m.to_genes().len(), base.gene_count());
        assert_eq!(ActiveModel::from_genes(base, &m.to_genes()), m);
    }
}

fn random_mf(rng: &mut ChaCha8Rng, pl_only: bool) -> Mf {
    let mut p: Vec<f64> = (0..4).map(|_| rng.random_range(-1.3..1.3)).collect();
    p.sort_by(f64::total_cmp);
    match rng.random_range(0..if pl_only { 2 } else { 3 }) {
        0 => Mf::Trimf {
            a: p[0],
            b: p[1],
            c: p[2],
        },
        1 => Mf::Trapmf {
            a: p[0],
            b: p[1],
            c: p[2],
            d: p[3],
        },
        _ => Mf::Gaussmf {
            sigma: rng.random_range(0.05..0.8),
            c: p[0],
        },
    }
}

fn random_fis(rng: &mut ChaCha8Rng, pl_output: bool) -> Fis {
    let n_in = rng.random_range(1..=3);
    let terms = |rng: &mut ChaCha8Rng, pl| -> Vec<Mf> {
        (0..rng.random_range(2..=5))
            .map(|_| random_mf(rng, pl))
            .collect()
    };
    let inputs: Vec<Variable> = (0..n_in)
        .map(|i| var(&format!("in{i}"), [-1.0, 1.0], &terms(rng, false)))
        .collect();
    let output = var("out", [-1.0, 1.0], &terms(rng, pl_output));
    let rules = (0..rng.random_range(1..=12))
        .map(|_| Rule {
            antecedent: inputs
                .iter()
                .map(|v| match rng.random_range(0..6) {
                    0 => Clause::Any,
                    1 => Clause::IsNot(rng.random_range(0..v.terms.len())),
                    _ => Clause::Is(rng.random_range(0..v.terms.len())),
                })
                .collect(),
            connective: if rng.random_bool(0.3) {
                Connective::Or
            } else {
                Connective::And
            },
            weight: rng.random_range(0.0..=1.0),
            consequent: rng.random_range(0..output.terms.len()),
        })
        .collect();
    Fis::new("random", inputs, output, rules).unwrap()
}

/// Brute-force `∫ y μ / ∫ μ` with the midpoint rule on `n` cells.
fn brute_centroid(fis: &Fis, x: &[f64], n: usize) -> f64 {
    let alpha = fis.term_strengths(x);
    let out = fis.output();
    let [lo, hi] = out.range;
    let h = (hi - lo) / n as f64;
    let (mut num, mut den) = (0.0, 0.0);
    for k in 0..n {
        let y = lo + (k as f64 + 0.5) * h;
        let mu = out
            .terms
            .iter()
            .zip(alpha)
            .fold(0.0f64, |m, (t, a)| m.max(a.min(t.mf.eval(y))));
        num += mu * y;
        den += mu;
    }
    if den == 0.0 {
        (lo + hi) / 2.0
    } else {
        num / den
    }
}

#[test]
fn exact_centroid_matches_a_million_point_integral_and_sampled_is_within_1_5_percent() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut worst_sampled: f64 = 0.0;
    for _ in 0..60 {
        let fis = random_fis(&mut rng, true);
        let exact = fis.clone().with_defuzz(Defuzz::Exact).unwrap();
        for _ in 0..5 {
            let x: Vec<f64> = (0..fis.inputs().len())
                .map(|_| rng.random_range(-1.0..1.0))
                .collect();
            let e = exact.eval(&x);
            let b = brute_centroid(&fis, &x, 1_000_000);
            assert!(close(e, b, 1e-5), "exact {e} vs brute {b}");
            // 1.5 % of the output range [−1, 1].
            let s = fis.eval(&x);
            worst_sampled = worst_sampled.max((s - e).abs() / 2.0);
        }
    }
    println!(
        "worst |sampled − exact| = {:.3} % of the range",
        100.0 * worst_sampled
    );
    assert!(worst_sampled <= 0.015, "{worst_sampled}");
}

#[test]
fn exact_mode_refuses_gaussian_outputs() {
    let m = PassiveModel::regular(MfShape::Gauss, 0.01, 0.005, 10.0, 1.0);
    assert!(matches!(
        m.fis().unwrap().with_defuzz(Defuzz::Exact),
        Err(FisError::Invalid(_))
    ));
}

#[test]
fn fis_export_import_round_trips_bit_for_bit() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..50 {
        let fis = random_fis(&mut rng, false);
        let text = to_fis(&fis);
        let back = from_fis(&text, "random.fis").unwrap();
        assert_eq!(back, fis, "{text}");
        for _ in 0..20 {
            let x: Vec<f64> = (0..fis.inputs().len())
                .map(|_| rng.random_range(-1.5..1.5))
                .collect();
            assert_eq!(back.eval(&x).to_bits(), fis.eval(&x).to_bits());
        }
    }
}

#[test]
fn exported_knee_models_evaluate_like_the_models_in_physical_units() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for shape in [MfShape::Tri, MfShape::Gauss] {
        let genes = passive_genes(shape, 70.0, 300.0);
        for _ in 0..10 {
            let g: Vec<f64> = genes
                .iter()
                .map(|b| rng.random_range(b.lo()..=b.hi()))
                .collect();
            let model = PassiveModel::from_genes(shape, &g);
            let fis = from_fis(&to_fis(&model.physical_fis().unwrap()), "p.fis").unwrap();
            let moment = model.moment().unwrap();
            for _ in 0..20 {
                let a = rng.random_range(-0.99..0.99) / model.s_angle;
                let v = rng.random_range(-0.99..0.99) / model.s_velocity;
                let (m1, m2) = (moment.eval_deg(a, v), fis.eval(&[a, v]));
                assert!(close(m1, m2, 1e-9 * model.s_moment), "{m1} vs {m2}");
            }
        }
    }
    let genes = active_genes(RuleBase::Grid125, 400.0, 70.0, 300.0);
    let g: Vec<f64> = genes
        .iter()
        .map(|b| b.clamp(rng.random_range(b.lo()..=b.hi())))
        .collect();
    let model = ActiveModel::from_genes(RuleBase::Grid125, &g);
    let fis = from_fis(&to_fis(&model.physical_fis(false).unwrap()), "a.fis").unwrap();
    let moment = model.moment().unwrap();
    for _ in 0..50 {
        let pw = rng.random_range(0.0..0.99) / model.s_pulsewidth;
        let a = rng.random_range(-0.99..0.99) / model.s_angle;
        let v = rng.random_range(-0.99..0.99) / model.s_velocity;
        assert!(close(
            moment.eval_units(pw, a, v),
            fis.eval(&[pw, a, v]),
            1e-9 * model.s_moment
        ));
    }
}

#[test]
fn pruning_deletes_rules_below_the_average_weight() {
    let mut m = ActiveModel::regular(RuleBase::Grid125, [0.003, 0.01, 0.005, 20.0], 0.0, |t| t[1]);
    for (i, r) in m.rules.iter_mut().enumerate() {
        r.weight = if i % 5 == 0 { 0.9 } else { 0.1 };
    }
    // 25 rules at 0.9, 100 at 0.1: w_ave = (22.5 + 10) / 125 = 0.26.
    let w_ave = m.prune();
    assert!(close(w_ave, 0.26, 1e-12));
    assert_eq!(m.rules.len(), 25);
}

#[test]
fn malformed_fis_files_name_the_line() {
    let good = to_fis(&passive_regular().physical_fis().unwrap());
    let cases = [
        (good.replace("Type='mamdani'", "Type='sugeno'"), "sugeno"),
        (good.replace("'trimf',[", "'bellmf',["), "bellmf"),
        (good.replacen("(1) : 1", "(1) : 3", 1), "connective"),
        (good.replace("NumMFs=5", "NumMFs=five"), "NumMFs"),
        (
            good.replacen("1 1, 5 (1) : 1", "1 9, 5 (1) : 1", 1),
            "no term 9",
        ),
        // Counts larger than what the file holds are refused before anything is allocated.
        (
            good.replacen("NumMFs=5", "NumMFs=999999999999999", 1),
            "NumMFs=999999999999999, but a variable has 1 to 16 terms and [Input1] has 5 MF lines",
        ),
        (
            good.replace("NumInputs=2", "NumInputs=18446744073709551615"),
            "NumInputs=18446744073709551615, but a system has 1 to 8 inputs and the file has 2 \
             [Input] sections",
        ),
        (
            good.replace("NumRules=25", "NumRules=999999999999999"),
            "NumRules=999999999999999 but [Rules] has 25",
        ),
        (
            good.replacen("1 1, 5 (1) : 1", "-9223372036854775808 1, 5 (1) : 1", 1),
            "no term",
        ),
    ];
    for (text, what) in cases {
        let e = from_fis(&text, "bad.fis").unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("bad.fis:") && msg.contains(what),
            "{what}: {msg}"
        );
        if let FisError::File { line, .. } = e {
            assert!(line >= 1);
        } else {
            panic!("{e:?}");
        }
    }
}

#[test]
fn compiled_rule_tables_agree_with_the_rule_by_rule_evaluation() {
    // Grid rule bases (every clause names a term) take the compiled path; the generic one is
    // the reference. Random knee models of each structure, random inputs, including inputs
    // where no term of an input fires.
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut checked = 0;
    for base in [None, Some(RuleBase::Grid125), Some(RuleBase::Full625)] {
        for _ in 0..20 {
            let fis = match base {
                None => {
                    let genes = passive_genes(MfShape::Tri, 70.0, 300.0);
                    let g: Vec<f64> = genes
                        .iter()
                        .map(|b| rng.random_range(b.lo()..=b.hi()))
                        .collect();
                    PassiveModel::from_genes(MfShape::Tri, &g).fis().unwrap()
                }
                Some(base) => {
                    let genes = active_genes(base, 400.0, 70.0, 300.0);
                    let g: Vec<f64> = genes
                        .iter()
                        .map(|b| b.clamp(rng.random_range(b.lo()..=b.hi())))
                        .collect();
                    ActiveModel::from_genes(base, &g).fis().unwrap()
                }
            };
            assert!(fis.is_compiled());
            for _ in 0..200 {
                let x: Vec<f64> = (0..fis.inputs().len())
                    .map(|_| rng.random_range(-1.2..1.2))
                    .collect();
                let (a, b) = (fis.eval(&x), fis.eval_generic(&x));
                assert!((a - b).abs() <= 1e-12, "{a} vs {b} at {x:?}");
                let (sa, sb) = (fis.term_strengths(&x), fis.term_strengths_generic(&x));
                assert!(sa.iter().zip(&sb).all(|(p, q)| (p - q).abs() <= 1e-12));
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 3 * 20 * 200);
    // A rule with a "don't care" clause keeps the generic path.
    let fis = two_input([Clause::Is(0), Clause::Any], Connective::And);
    assert!(!fis.is_compiled());
}

/// One input over [0, 1] with A0 = trimf(−1, 0, 1), A1 = trimf(0, 1, 2) (a partition of
/// unity); output [0, 1] with B0 = trimf(.1, .3, .5), B1 = trimf(.5, .7, .9); A_j → B_j.
fn two_cells(weights: [f64; 2], inference: Inference) -> Fis {
    let t = |a, b, c| Mf::Trimf { a, b, c };
    Fis::new(
        "cells",
        vec![var("x", [0.0, 1.0], &[t(-1.0, 0.0, 1.0), t(0.0, 1.0, 2.0)])],
        var("y", [0.0, 1.0], &[t(0.1, 0.3, 0.5), t(0.5, 0.7, 0.9)]),
        (0..2)
            .map(|j| Rule {
                antecedent: vec![Clause::Is(j)],
                connective: Connective::And,
                weight: weights[j],
                consequent: j,
            })
            .collect(),
    )
    .unwrap()
    .with_inference(inference)
    .unwrap()
}

#[test]
fn product_inference_interpolates_the_cells_by_hand() {
    // prod/prod/sum: α = (1 − x, x) and both output terms have the same area and their
    // centroids at 0.3 and 0.7, so y = 0.3 + 0.4 x exactly.
    let f = two_cells([1.0, 1.0], Inference::Product);
    for x in [0.0, 0.1, 0.25, 0.5, 0.8, 1.0] {
        assert!(close(f.eval(&[x]), 0.3 + 0.4 * x, 1e-12), "{x}");
    }
    // Weighted: y = (0.3 (1 − x) + 0.7 · 0.5 x) / ((1 − x) + 0.5 x).
    let g = two_cells([1.0, 0.5], Inference::Product);
    let x: f64 = 0.4;
    let want = (0.3 * (1.0 - x) + 0.35 * x) / ((1.0 - x) + 0.5 * x);
    assert!(close(g.eval(&[x]), want, 1e-12));
    // min/max clips instead: at x = 0.25, B0 clipped at 0.75 is a trapezoid of area
    // 0.75 (0.4 + 0.1)/2 = 0.1875 about 0.3, B1 clipped at 0.25 one of 0.25 (0.4 + 0.3)/2 =
    // 0.0875 about 0.7, so y = 0.1175/0.275 = 0.4273, not the linear 0.4.
    let m = two_cells([1.0, 1.0], Inference::MinMax);
    assert!(
        close(m.eval(&[0.25]), 0.1175 / 0.275, 1e-12),
        "{}",
        m.eval(&[0.25])
    );
    // Sum aggregation: two rules on one term add.
    let mut rules = f.rules().to_vec();
    rules.push(Rule {
        consequent: 1,
        ..rules[1].clone()
    });
    let twice = Fis::new("t", f.inputs().to_vec(), f.output().clone(), rules)
        .unwrap()
        .with_inference(Inference::Product)
        .unwrap();
    assert!(close(twice.term_strengths(&[0.5])[1], 1.0, 1e-15));
    // Product inference takes the sampled centroid only.
    assert!(f.clone().with_defuzz(Defuzz::Exact).is_err());
    assert!(
        two_cells([1.0, 1.0], Inference::MinMax)
            .with_defuzz(Defuzz::Exact)
            .unwrap()
            .with_inference(Inference::Product)
            .is_err()
    );
}

#[test]
fn product_inference_round_trips_through_fis_files_and_compiles() {
    let f = two_cells([1.0, 0.5], Inference::Product);
    let text = to_fis(&f);
    for line in ["AndMethod='prod'", "ImpMethod='prod'", "AggMethod='sum'"] {
        assert!(text.contains(line), "{text}");
    }
    let back = from_fis(&text, "cells.fis").unwrap();
    assert_eq!(back, f);
    assert_eq!(back.eval(&[0.3]).to_bits(), f.eval(&[0.3]).to_bits());
    // A mixed operator set is refused with its line.
    let mixed = text.replace("AggMethod='sum'", "AggMethod='max'");
    let err = from_fis(&mixed, "mixed.fis").unwrap_err().to_string();
    assert!(
        err.starts_with("mixed.fis:") && err.contains("'prod'/'prod'/'max'"),
        "{err}"
    );
    // The compiled full625 tables under product inference agree with the rules one by one.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let genes = active_genes(RuleBase::Full625, 400.0, 70.0, 300.0);
    for _ in 0..10 {
        let g: Vec<f64> = genes
            .iter()
            .map(|b| b.clamp(rng.random_range(b.lo()..=b.hi())))
            .collect();
        let mut model = ActiveModel::from_genes(RuleBase::Full625, &g);
        model.inference = Inference::Product;
        let fis = model.fis().unwrap();
        assert!(fis.is_compiled() && fis.inference() == Inference::Product);
        for _ in 0..100 {
            let x: Vec<f64> = (0..3).map(|_| rng.random_range(-1.2..1.2)).collect();
            let (a, b) = (fis.eval(&x), fis.eval_generic(&x));
            assert!((a - b).abs() <= 1e-12, "{a} vs {b} at {x:?}");
        }
    }
}

#[test]
fn a_moment_table_is_bilinear_between_its_nodes_and_held_beyond() {
    let t = MomentTable {
        angle_deg: vec![0.0, 10.0],
        velocity_deg_s: vec![0.0, 100.0],
        // (0°, 0), (0°, 100), (10°, 0), (10°, 100)
        moment_nm: vec![0.0, 1.0, 2.0, 3.0],
    };
    assert!(t.validate().is_ok());
    assert!(close(t.eval_deg(5.0, 50.0), 1.5, 1e-15));
    assert!(close(t.eval_deg(2.5, 100.0), 1.5, 1e-15));
    assert_eq!(t.eval_deg(10.0, 0.0), 2.0);
    assert_eq!(t.eval_deg(20.0, 200.0), 3.0);
    assert_eq!(t.eval_deg(-5.0, -50.0), 0.0);
    let bad = MomentTable {
        angle_deg: vec![10.0, 0.0],
        ..t.clone()
    };
    assert!(bad.validate().unwrap_err().contains("angle_deg"));
    let short = MomentTable {
        moment_nm: vec![0.0; 3],
        ..t
    };
    assert!(short.validate().unwrap_err().contains("4 values"));
}
