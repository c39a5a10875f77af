//! The GA, MOGA and CMA-ES: toolbox operators by hand, benchmark functions, reproducibility.

use crate::common::StopAfter;

use fesknee::optim::encoding::bits_to_int;
use fesknee::optim::moga::{dominates, fitness, hypervolume_2d, pareto_ranks};
use fesknee::optim::operators::{cut_sites, ranking, sus, swap_segment};
use fesknee::optim::{
    CmaConfig, Encoding, GaConfig, Gene, GenerationStats, MogaConfig, MultiProblem, Problem,
    minimise, minimise_cma, minimise_multi,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn quiet(_: &GenerationStats) {}

#[test]
fn linear_ranking_by_hand() {
    // Worst → best: 3 (0), 2 and 2 (2/3 and 4/3, averaged to 1), 1 (2).
    assert_eq!(
        ranking(&[3.0, 1.0, 2.0, 2.0], 2.0),
        vec![0.0, 2.0, 1.0, 1.0]
    );
    // Pressure 1.5: 0.5 + p/3.
    let r = ranking(&[3.0, 1.0, 2.0, 2.0], 1.5);
    assert!(
        r.iter()
            .zip([0.5, 1.5, 1.0, 1.0])
            .all(|(a, b)| (a - b).abs() < 1e-12),
        "{r:?}"
    );
    // NaN and ∞ rank worst (and tie with each other).
    assert_eq!(
        ranking(&[f64::NAN, 1.0, f64::INFINITY, 0.5], 2.0),
        vec![1.0 / 3.0, 4.0 / 3.0, 1.0 / 3.0, 2.0]
    );
}

#[test]
fn sus_selects_in_proportion_to_fitness() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..20 {
        // Pointer spacing 1 over a total of 10: exactly 1, 2, 3, 4 copies whatever the offset.
        let chosen = sus(&[1.0, 2.0, 3.0, 4.0], 10, &mut rng);
        let counts: Vec<usize> = (0..4)
            .map(|i| chosen.iter().filter(|&&c| c == i).count())
            .collect();
        assert_eq!(counts, vec![1, 2, 3, 4]);
        // Expected 2.5 and 7.5 copies: 2 or 3, 7 or 8.
        let chosen = sus(&[0.5, 1.5], 10, &mut rng);
        let first = chosen.iter().filter(|&&c| c == 0).count();
        assert!(first == 2 || first == 3, "{first}");
        // Zero fitness is never selected.
        assert!(
            !sus(&[0.0, 1.0, 0.0, 1.0], 6, &mut rng)
                .iter()
                .any(|&c| c == 0 || c == 2)
        );
    }
}

#[test]
fn two_point_crossover_swaps_the_segment_between_the_cuts() {
    let (mut a, mut b) = (vec![0u8; 8], vec![1u8; 8]);
    swap_segment(&mut a, &mut b, (2, 5));
    assert_eq!(a, vec![0, 0, 1, 1, 1, 0, 0, 0]);
    assert_eq!(b, vec![1, 1, 0, 0, 0, 1, 1, 1]);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..1000 {
        let (x1, x2) = cut_sites(8, &mut rng);
        assert!(1 <= x1 && x1 < x2 && x2 <= 8, "{x1} {x2}");
    }
}

#[test]
fn binary_and_gray_decoding_by_hand() {
    assert_eq!(bits_to_int(&[1, 1, 0], false), 6);
    assert_eq!(bits_to_int(&[1, 1, 0], true), 4); // Gray 110 = binary 100
    assert_eq!(bits_to_int(&[1, 1, 1], true), 5); // Gray 111 = binary 101
    assert_eq!(bits_to_int(&[0, 1, 0], true), 3); // Gray 010 = binary 011
    let e = Encoding::new(
        vec![Gene::real(-2.0, 2.0), Gene::Integer { lo: 0, hi: 4 }],
        4,
        false,
    );
    assert_eq!(e.len(), 4 + 3);
    assert_eq!(e.decode(&[0, 0, 0, 0, 0, 0, 0]), vec![-2.0, 0.0]);
    assert_eq!(e.decode(&[1, 1, 1, 1, 1, 1, 1]), vec![2.0, 4.0]);
    // 0101 = 5 of 15 → −2 + 4·5/15; integer codes 0..7 map to 0 0 1 1 2 3 3 4.
    assert!((e.decode(&[0, 1, 0, 1, 0, 1, 1])[0] - (-2.0 + 4.0 / 3.0)).abs() < 1e-12);
    let ints: Vec<f64> = (0..8u8)
        .map(|v| e.decode(&[0, 0, 0, 0, v >> 2 & 1, v >> 1 & 1, v & 1])[1])
        .collect();
    assert_eq!(ints, vec![0.0, 0.0, 1.0, 1.0, 2.0, 3.0, 3.0, 4.0]);
    for gray in [false, true] {
        let e = Encoding::new(
            vec![Gene::real(-1.0, 3.0), Gene::Integer { lo: -3, hi: 9 }],
            10,
            gray,
        );
        for x in [[-1.0, -3.0], [3.0, 9.0], [0.5, 2.0]] {
            let back = e.decode(&e.encode(&x));
            assert!(
                (back[0] - x[0]).abs() <= 4.0 / 1023.0 && back[1] == x[1],
                "{back:?}"
            );
        }
    }
}

struct Sphere(Vec<Gene>);
impl Problem for Sphere {
    fn genes(&self) -> &[Gene] {
        &self.0
    }
    fn objective(&self, x: &[f64]) -> f64 {
        x.iter().map(|v| v * v).sum()
    }
}

struct Rastrigin(Vec<Gene>);
impl Problem for Rastrigin {
    fn genes(&self) -> &[Gene] {
        &self.0
    }
    fn objective(&self, x: &[f64]) -> f64 {
        10.0 * x.len() as f64
            + x.iter()
                .map(|v| v * v - 10.0 * (2.0 * std::f64::consts::PI * v).cos())
                .sum::<f64>()
    }
}

fn box10() -> Vec<Gene> {
    vec![Gene::real(-5.12, 5.12); 10]
}

#[test]
fn ga_solves_sphere_and_rastrigin_in_10_dimensions() {
    // Budget: population 50, 400 generations (≈18 000 evaluations), 20 bits per variable.
    let config = GaConfig {
        generations: 400,
        bits_per_real: 20,
        mutation: 0.005,
        seed: 3,
        ..Default::default()
    };
    let sphere = minimise(&Sphere(box10()), &config, &[], None, &mut quiet).unwrap();
    let rastrigin = minimise(&Rastrigin(box10()), &config, &[], None, &mut quiet).unwrap();
    println!(
        "sphere {:.2e}, rastrigin {:.3} after {} evaluations",
        sphere.best_f, rastrigin.best_f, sphere.evaluations
    );
    assert!(sphere.best_f < 1e-3, "{}", sphere.best_f);
    assert!(rastrigin.best_f < 5.0, "{}", rastrigin.best_f);
    // Elitism (fitness-based reinsertion keeps the best parents): the population's best never
    // gets worse from one generation to the next, and the run's best is the last one's.
    for out in [&sphere, &rastrigin] {
        assert!(out.history.windows(2).all(|w| w[1].best <= w[0].best));
        assert_eq!(out.history.last().unwrap().best, out.best_f);
    }
}

#[test]
fn ga_is_bit_identical_on_one_and_two_threads() {
    let config = GaConfig {
        generations: 30,
        seed: 9,
        ..Default::default()
    };
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| minimise(&Rastrigin(box10()), &config, &[], None, &mut quiet).unwrap())
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one, two);
    assert_eq!(one.best_f.to_bits(), two.best_f.to_bits());
}

#[test]
fn resume_from_checkpoint_equals_an_uninterrupted_run() {
    let dir = std::env::temp_dir().join(format!("fesknee-ck-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ga.json");
    let full = GaConfig {
        generations: 24,
        seed: 4,
        ..Default::default()
    };
    let straight = minimise(&Rastrigin(box10()), &full, &[], None, &mut quiet).unwrap();
    // "Killed" after 10 generations, then resumed with the same settings.
    let first = GaConfig {
        generations: 10,
        ..full.clone()
    };
    minimise(&Rastrigin(box10()), &first, &[], Some(&path), &mut quiet).unwrap();
    let resumed = minimise(&Rastrigin(box10()), &full, &[], Some(&path), &mut quiet).unwrap();
    assert_eq!(resumed, straight);
    // A checkpoint of another run is refused.
    let other = GaConfig { seed: 5, ..full };
    assert!(minimise(&Rastrigin(box10()), &other, &[], Some(&path), &mut quiet).is_err());
    let path = dir.join("moga.json");
    let cfg = MogaConfig {
        generations: 12,
        seed: 2,
        ..Default::default()
    };
    let straight = minimise_multi(&Zdt1, &cfg, &[], None, &mut quiet).unwrap();
    minimise_multi(
        &Zdt1,
        &MogaConfig {
            generations: 5,
            ..cfg.clone()
        },
        &[],
        Some(&path),
        &mut quiet,
    )
    .unwrap();
    assert_eq!(
        minimise_multi(&Zdt1, &cfg, &[], Some(&path), &mut quiet).unwrap(),
        straight
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Fails (NaN, ∞ or a panic) on a third of the domain.
struct Flaky(Vec<Gene>);
impl Problem for Flaky {
    fn genes(&self) -> &[Gene] {
        &self.0
    }
    fn objective(&self, x: &[f64]) -> f64 {
        match x[0] {
            v if v > 4.0 => panic!("simulated solver crash"),
            v if v > 3.0 => f64::NAN,
            v if v > 2.0 => f64::INFINITY,
            _ => x.iter().map(|v| v * v).sum(),
        }
    }
}

#[test]
fn failing_evaluations_rank_worst_and_do_not_poison_the_run() {
    let prev = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let config = GaConfig {
        generations: 100,
        seed: 2,
        ..Default::default()
    };
    let out = minimise(&Flaky(box10()), &config, &[], None, &mut quiet).unwrap();
    std::panic::set_hook(prev);
    assert!(out.best_f.is_finite() && out.best_f < 1.0, "{}", out.best_f);
    assert!(out.history.iter().all(|h| h.mean.is_finite()));
}

/// ZDT1 (Zitzler, Deb & Thiele 2000), 30 variables.
struct Zdt1;
impl MultiProblem for Zdt1 {
    fn genes(&self) -> &[Gene] {
        static GENES: [Gene; 30] = [Gene::Real { lo: 0.0, hi: 1.0 }; 30];
        &GENES
    }
    fn objective_count(&self) -> usize {
        2
    }
    fn objectives(&self, x: &[f64]) -> Vec<f64> {
        let g = 1.0 + 9.0 * x[1..].iter().sum::<f64>() / 29.0;
        vec![x[0], g * (1.0 - (x[0] / g).sqrt())]
    }
}

#[test]
fn pareto_ranking_and_hypervolume_by_hand() {
    assert!(dominates(&[1.0, 1.0], &[1.0, 2.0]) && !dominates(&[1.0, 2.0], &[2.0, 1.0]));
    let objs = vec![
        vec![1.0, 3.0],
        vec![2.0, 2.0],
        vec![3.0, 3.0],
        vec![4.0, 4.0],
    ];
    assert_eq!(pareto_ranks(&objs), vec![1, 1, 3, 4]);
    // Two points (1, 3), (2, 2) against (5, 5): 4·2 + 3·... = (2 − 1)·2 + (5 − 2)·3 = 11.
    assert!((hypervolume_2d(&objs, [5.0, 5.0]) - 11.0).abs() < 1e-12);
    // Sharing: in one rank two coincident points share, so each gets half of a lone point's.
    let f = fitness(&[vec![0.0, 1.0], vec![0.0, 1.0], vec![1.0, 0.0]], 0.5);
    assert!((f[0] - f[1]).abs() < 1e-12 && f[2] > 1.5 * f[0], "{f:?}");
}

#[test]
fn moga_reaches_the_zdt1_front() {
    // True front f2 = 1 − √f1: hypervolume to (1.1, 1.1) is 0.1 + 2/3 + 0.11 = 0.876667.
    let truth = 0.1 + 2.0 / 3.0 + 0.11;
    let config = MogaConfig {
        population: 100,
        generations: 800,
        mutation: 1.0 / 300.0,
        bits_per_real: 10,
        reference: Some([1.1, 1.1]),
        seed: 1,
        ..Default::default()
    };
    let out = minimise_multi(&Zdt1, &config, &[], None, &mut quiet).unwrap();
    let hv = out.history.last().unwrap().hypervolume.unwrap();
    println!(
        "ZDT1 hypervolume {hv:.4} of {truth:.4} ({} evaluations, front {})",
        out.evaluations,
        out.front.len()
    );
    assert!(hv >= 0.98 * truth, "{hv}");
}

#[test]
fn cmaes_solves_sphere_and_is_reproducible() {
    let config = CmaConfig {
        max_evaluations: 6_000,
        seed: 7,
        ..Default::default()
    };
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            minimise_cma(
                &Sphere(box10()),
                &config,
                Some(&[3.0; 10]),
                None,
                &mut quiet,
            )
            .unwrap()
        })
    };
    let (one, two) = (run(1), run(2));
    println!(
        "cmaes sphere {:.2e} after {} evaluations",
        one.best_f, one.evaluations
    );
    assert!(one.best_f < 1e-8, "{}", one.best_f);
    assert_eq!(one, two);
}

#[test]
fn ga_stops_on_stall_or_target() {
    let stall = GaConfig {
        generations: 500,
        stall_generations: Some(5),
        seed: 1,
        ..Default::default()
    };
    let out = minimise(&Sphere(box10()), &stall, &[], None, &mut quiet).unwrap();
    assert_eq!(out.stop, fesknee::optim::StopReason::Stalled);
    let h = &out.history;
    assert!(
        h[h.len() - 6..]
            .windows(2)
            .all(|w| w[0].best_ever == w[1].best_ever)
    );
    let target = GaConfig {
        generations: 500,
        target: Some(5.0),
        seed: 1,
        ..Default::default()
    };
    let out = minimise(&Sphere(box10()), &target, &[], None, &mut quiet).unwrap();
    assert_eq!(out.stop, fesknee::optim::StopReason::Target);
    assert!(out.best_f <= 5.0 && out.history[out.history.len() - 2].best_ever > 5.0);
}

#[test]
fn moga_is_bit_identical_on_one_and_two_threads() {
    let config = MogaConfig {
        generations: 20,
        seed: 5,
        reference: Some([1.1, 1.1]),
        ..Default::default()
    };
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| minimise_multi(&Zdt1, &config, &[], None, &mut quiet).unwrap())
    };
    assert_eq!(run(1), run(2));
}

/// Residuals of `y = a e^(b t) + c` at 30 points: a nonlinear least-squares problem whose
/// solution is known (noise-free data from a = 2, b = −1.3, c = 0.5).
struct Exponential(Vec<Gene>);

impl fesknee::optim::LeastSquares for Exponential {
    fn genes(&self) -> &[Gene] {
        &self.0
    }
    fn residuals(&self, xs: &[Vec<f64>]) -> Vec<Option<Vec<f64>>> {
        xs.iter()
            .map(|x| {
                Some(
                    (0..30)
                        .map(|i| {
                            let t = i as f64 * 0.1;
                            x[0] * (x[1] * t).exp() + x[2] - (2.0 * (-1.3 * t).exp() + 0.5)
                        })
                        .collect(),
                )
            })
            .collect()
    }
}

#[test]
fn levenberg_marquardt_solves_a_nonlinear_fit_and_reports_each_iteration() {
    let problem = Exponential(vec![
        Gene::real(0.0, 5.0),
        Gene::real(-3.0, 0.0),
        Gene::real(-1.0, 1.0),
    ]);
    let mut seen = Vec::new();
    let config = fesknee::optim::LmConfig {
        max_iterations: 60,
        tolerance: 1e-12,
        ..Default::default()
    };
    let out = fesknee::optim::polish(
        &problem,
        &config,
        &[1.0, -0.5, 0.0],
        (7, 100),
        None,
        &mut |s: &GenerationStats| seen.push((s.generation, s.best)),
    )
    .unwrap();
    println!("LM: {:?} after {} evaluations", out.best_x, out.evaluations);
    for (got, want) in out.best_x.iter().zip([2.0, -1.3, 0.5]) {
        assert!((got - want).abs() < 1e-4, "{:?}", out.best_x);
    }
    assert!(out.best_f < 1e-10, "{}", out.best_f);
    // Generations continue the given count; the objective never rises between iterations.
    assert_eq!(seen.first().map(|s| s.0), Some(8));
    assert!(seen.windows(2).all(|w| w[1].1 <= w[0].1));
    assert!(out.evaluations > 100);
}

#[test]
fn anchored_problems_hold_frozen_genes_and_add_the_ridge() {
    use fesknee::optim::{Anchored, LeastSquares};
    let problem = Exponential(vec![
        Gene::real(0.0, 5.0),
        Gene::real(-3.0, 0.0),
        Gene::real(-1.0, 1.0),
    ]);
    let prior = vec![1.0, -1.0, 0.5];
    let anchored = Anchored::new(&problem, prior.clone(), &[true, true, false], vec![4.0; 3]);
    // The frozen gene's bounds collapse onto the prior.
    assert_eq!(
        (anchored.genes()[2].lo(), anchored.genes()[2].hi()),
        (0.5, 0.5)
    );
    // Two ridge residuals 2 (x − prior)/(hi − lo) after the 30 data residuals.
    let r = anchored
        .residuals(&[vec![2.0, -1.6, 0.5]])
        .pop()
        .flatten()
        .unwrap();
    assert_eq!(r.len(), 32);
    assert!((r[30] - 2.0 * 1.0 / 5.0).abs() < 1e-12);
    assert!((r[31] - 2.0 * -0.6 / 3.0).abs() < 1e-12);
}

#[test]
fn interrupted_cmaes_and_lm_resume_bit_identical_to_uninterrupted_runs() {
    use fesknee::optim::{LmConfig, StopReason, polish};
    let dir = std::env::temp_dir().join(format!("fesknee-ck-cma-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("cma.json");
    let _ = std::fs::remove_file(&path);
    let config = CmaConfig {
        max_evaluations: 1_500,
        seed: 11,
        ..Default::default()
    };
    let start = Some(&[3.0; 10][..]);
    let straight = minimise_cma(&Rastrigin(box10()), &config, start, None, &mut quiet).unwrap();
    // Stopped after 30 generations (the initial point is report 1), then resumed.
    let mut stop = StopAfter { seen: 0, after: 31 };
    let first = minimise_cma(&Rastrigin(box10()), &config, start, Some(&path), &mut stop).unwrap();
    assert_eq!(first.stop, StopReason::Interrupted);
    assert_eq!(first.generations, 30);
    assert!(first.evaluations < straight.evaluations);
    let resumed =
        minimise_cma(&Rastrigin(box10()), &config, start, Some(&path), &mut quiet).unwrap();
    assert_eq!(resumed, straight);
    assert_eq!(resumed.best_f.to_bits(), straight.best_f.to_bits());
    // A checkpoint of another run is refused, naming the file: other settings, or the same
    // settings on another problem (as another trial would be).
    let other = CmaConfig { seed: 12, ..config };
    let e = minimise_cma(&Rastrigin(box10()), &other, start, Some(&path), &mut quiet).unwrap_err();
    assert!(e.to_string().contains("cma.json"), "{e}");
    let e = minimise_cma(&Sphere(box10()), &config, start, Some(&path), &mut quiet).unwrap_err();
    assert!(
        e.to_string().contains("cma.json") && e.to_string().contains("the trial or the settings"),
        "{e}"
    );

    let problem = Exponential(vec![
        Gene::real(0.0, 5.0),
        Gene::real(-3.0, 0.0),
        Gene::real(-1.0, 1.0),
    ]);
    let lm = LmConfig {
        max_iterations: 12,
        tolerance: 1e-12,
        ..Default::default()
    };
    let path = dir.join("lm.json");
    let _ = std::fs::remove_file(&path);
    let x0 = [1.0, -0.5, 0.0];
    let straight = polish(&problem, &lm, &x0, (3, 40), None, &mut quiet).unwrap();
    let mut stop = StopAfter { seen: 0, after: 4 };
    let first = polish(&problem, &lm, &x0, (3, 40), Some(&path), &mut stop).unwrap();
    assert_eq!(
        (first.stop, first.generations),
        (StopReason::Interrupted, 7)
    );
    let resumed = polish(&problem, &lm, &x0, (3, 40), Some(&path), &mut quiet).unwrap();
    assert_eq!(resumed, straight);
    // The counts of the search before it are part of the run.
    let e = polish(&problem, &lm, &x0, (4, 40), Some(&path), &mut quiet).unwrap_err();
    assert!(e.to_string().contains("lm.json"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `y = a + b x` with residuals `a + b xᵢ − yᵢ`.
struct Line {
    x: Vec<f64>,
    y: Vec<f64>,
    genes: Vec<fesknee::optim::Gene>,
}

impl fesknee::optim::LeastSquares for Line {
    fn genes(&self) -> &[fesknee::optim::Gene] {
        &self.genes
    }
    fn residuals(&self, xs: &[Vec<f64>]) -> Vec<Option<Vec<f64>>> {
        xs.iter()
            .map(|p| {
                Some(
                    self.x
                        .iter()
                        .zip(&self.y)
                        .map(|(x, y)| p[0] + p[1] * x - y)
                        .collect(),
                )
            })
            .collect()
    }
}

#[test]
fn standard_errors_of_a_straight_line_fit_are_the_textbook_ones() {
    use fesknee::optim::{Gene, Uncertainty};
    // Five points, least-squares line y = 0.7 + 1.9 x (by hand: x̄ = 2, Sxx = 10,
    // b = Sxy/Sxx = 19/10, a = ȳ − b x̄ = 4.5 − 3.8).
    let x = vec![0.0, 1.0, 2.0, 3.0, 4.0];
    let y = vec![1.0, 2.5, 4.0, 6.5, 8.5];
    let line = Line {
        x,
        y,
        genes: vec![Gene::real(-10.0, 10.0), Gene::real(-10.0, 10.0)],
    };
    let u = Uncertainty::at(&line, &[0.7, 1.9], 1e-4).unwrap().white();
    // Residuals −0.3, 0.1, 0.5, −0.1, −0.2 (sum of squares 0.40): s² = 0.40/3.
    let s2 = 0.40 / 3.0;
    assert!((u.residual_variance - s2).abs() < 1e-9);
    // SE(b) = s/√Sxx, SE(a) = s √(1/n + x̄²/Sxx), corr(a, b) = −x̄/√(Sxx/n + x̄²).
    assert!((u.std_error(1) - (s2 / 10.0).sqrt()).abs() < 1e-7);
    assert!((u.std_error(0) - (s2 * (0.2 + 0.4)).sqrt()).abs() < 1e-7);
    assert!((u.correlation(0, 1) + 2.0 / (2.0f64 + 4.0).sqrt()).abs() < 1e-7);
    // The delta method on a linear function: SE(a + 2b)² = Var a + 4 Cov + 4 Var b.
    let var_a = s2 * 0.6;
    let var_b = s2 / 10.0;
    let cov = -2.0 * s2 / 10.0;
    let want = (var_a + 4.0 * cov + 4.0 * var_b).sqrt();
    assert!((u.of(|p| p[0] + 2.0 * p[1], 1e-2) - want).abs() < 1e-7);
}

#[test]
fn standard_errors_do_not_depend_on_the_genes_units() {
    use fesknee::optim::{Gene, Uncertainty};
    // The line of the textbook test with x in micro-units (x' = 10⁶ x): the slope is then
    // b' = b/10⁶ with SE(b') = SE(b)/10⁶, the intercept and the correlation unchanged. JᵀJ's
    // diagonal spans 13 orders of magnitude: a rank cut on it unscaled drops a direction.
    let line = Line {
        x: vec![0.0, 1e6, 2e6, 3e6, 4e6],
        y: vec![1.0, 2.5, 4.0, 6.5, 8.5],
        genes: vec![Gene::real(-10.0, 10.0), Gene::real(-1e-5, 1e-5)],
    };
    let u = Uncertainty::at(&line, &[0.7, 1.9e-6], 1e-4)
        .unwrap()
        .white();
    let s2: f64 = 0.40 / 3.0;
    let se_b = (s2 / 10.0).sqrt() / 1e6;
    assert!(
        (u.std_error(1) - se_b).abs() < 1e-7 * se_b,
        "{}",
        u.std_error(1)
    );
    assert!((u.std_error(0) - (s2 * 0.6).sqrt()).abs() < 1e-7);
    assert!((u.correlation(0, 1) + 2.0 / 6.0f64.sqrt()).abs() < 1e-7);
}

/// `n` samples of a stationary AR(1) error `e_t = ρ e_{t−1} + w_t`, `w ~ N(0, 1)`, seeded.
fn ar1(n: usize, rho: f64, seed: u64) -> Vec<f64> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut normal = || rng.sample::<f64, _>(rand_distr::StandardNormal);
    let mut e = normal() / (1.0 - rho * rho).sqrt();
    (0..n)
        .map(|_| {
            let v = e;
            e = rho * e + normal();
            v
        })
        .collect()
}

/// The least-squares line through `y = 0.5 + 2x + e` at `m` points `x = i/m`, `e` AR(1) of
/// correlation `rho`: its uncertainty, and the points' `x̄` and `Sxx`.
fn line_with_ar1_errors(m: usize, rho: f64, seed: u64) -> (fesknee::optim::Uncertainty, Vec<f64>) {
    use fesknee::optim::{Gene, Uncertainty};
    let x: Vec<f64> = (0..m).map(|i| i as f64 / m as f64).collect();
    let xbar = x.iter().sum::<f64>() / m as f64;
    let sxx = x.iter().map(|v| (v - xbar).powi(2)).sum::<f64>();
    let e = ar1(m, rho, seed);
    let y: Vec<f64> = x.iter().zip(&e).map(|(x, e)| 0.5 + 2.0 * x + e).collect();
    let b = x.iter().zip(&y).map(|(x, y)| (x - xbar) * y).sum::<f64>() / sxx;
    let a = y.iter().sum::<f64>() / m as f64 - b * xbar;
    let line = Line {
        x: x.clone(),
        y,
        genes: vec![Gene::real(-100.0, 100.0), Gene::real(-100.0, 100.0)],
    };
    (Uncertainty::at(&line, &[a, b], 1e-6).unwrap(), x)
}

#[test]
fn standard_errors_under_correlated_errors_match_the_exact_sandwich() {
    // A line through m = 2000 samples whose errors are AR(1), ρ = 0.95 (unit innovations): the
    // least-squares slope's exact variance is [(XᵀX)⁻¹ Xᵀ Σ X (XᵀX)⁻¹]₁₁ with
    // Σ_ij = ρ^|i−j| / (1 − ρ²), summed here over every pair. The white formula is too small
    // by about √((1 + ρ)/(1 − ρ)) = 6.2; the robust one must land within 35 % of the truth.
    let (m, rho) = (2000, 0.95_f64);
    let (u, x) = line_with_ar1_errors(m, rho, 7);
    let xbar = x.iter().sum::<f64>() / m as f64;
    let sxx = x.iter().map(|v| (v - xbar).powi(2)).sum::<f64>();
    let mut var_b = 0.0;
    for i in 0..m {
        for j in 0..m {
            let cov = rho.powi((i as i32 - j as i32).abs()) / (1.0 - rho * rho);
            var_b += (x[i] - xbar) * (x[j] - xbar) * cov;
        }
    }
    let truth = (var_b / (sxx * sxx)).sqrt();
    let (robust, white) = (u.std_error(1), u.white().std_error(1));
    assert!(
        (robust / truth - 1.0).abs() < 0.35,
        "robust {robust}, white {white}, truth {truth}"
    );
    assert!(truth / white > 4.0, "white {white}, truth {truth}");
}

#[test]
fn standard_errors_under_independent_errors_stay_the_white_ones() {
    // The same line with independent errors (ρ = 0): the robust standard error of the slope
    // is the textbook σ/√Sxx = 1/√(m/12) ≈ 0.0775 within 15 %.
    let m = 2000;
    let (u, x) = line_with_ar1_errors(m, 0.0, 11);
    let xbar = x.iter().sum::<f64>() / m as f64;
    let truth = 1.0 / x.iter().map(|v| (v - xbar).powi(2)).sum::<f64>().sqrt();
    assert!(
        (u.std_error(1) / truth - 1.0).abs() < 0.15,
        "{} vs {truth}",
        u.std_error(1)
    );
}

#[test]
fn the_long_run_variance_is_the_hand_computed_one_and_an_ar1_ones() {
    use fesknee::optim::long_run_variance;
    // d = 1, −1, 1, −1 (mean 0): the lag-1 sum −3 ≤ 0, so L = 2; γ₀ = 1, γ₁ = −3/4, γ₂ = 2/4:
    // 1 + 2 (2/3 · −3/4 + 1/3 · 1/2) = 1/3.
    let v = long_run_variance(&[1.0, -1.0, 1.0, -1.0]);
    assert!((v - 1.0 / 3.0).abs() < 1e-12, "{v}");
    assert_eq!(long_run_variance(&[2.0]), 0.0);
    // An AR(1) of ρ = 0.5 with unit innovations: σ²_LR = 1/(1 − ρ)² = 4 (its variance is only
    // 4/3); the Bartlett window's estimate within 15 % on 50 000 samples.
    let v = long_run_variance(&ar1(50_000, 0.5, 5));
    assert!((v / 4.0 - 1.0).abs() < 0.15, "{v}");
}
