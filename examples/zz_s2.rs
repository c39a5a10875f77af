use fesknee::engine::{LegModel, Stepping};
use fesknee::identify::TrialSeries;
use fesknee::identify::stage2::{ActivationMode, ActiveOptimizer, ActiveProblem, PRIOR_SMOOTHNESS};
use fesknee::model::{ModelFile, Stage2Settings};
use fesknee::optim::{Anchored, LmConfig, polish};
use fesknee::stimulation::PulseTrain;
use fesknee::subject::Subject;
use fesknee::trial::Trial;
use std::path::Path;

fn env<T: std::str::FromStr>(k: &str, d: T) -> T {
    std::env::var(k)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(d)
}

fn main() {
    let mut subject = Subject::load(Path::new("scenes/subjects/s1.toml")).unwrap();
    let leg = LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    let stage1 = ModelFile::load(Path::new(&env("MODEL", "out/passive.json".to_string()))).unwrap();
    if env("ORACLE", 0) == 1 {
        let mut r = subject.activation_ranges();
        r.time_constant_s.range = [0.3, 0.3];
        r.delay_s.range = [0.05, 0.05];
        r.threshold_us.range = [131.4, 131.4];
        r.scale_us.range = [194.1, 194.1];
        subject.activation = Some(r);
    }
    let settings = Stage2Settings::defaults(ActiveOptimizer::Lm, ActivationMode::Dynamic, 1);
    let load = |t: &str, p: &str| {
        ActiveProblem::new(
            TrialSeries::of(&Trial::load(Path::new(t)).unwrap()),
            PulseTrain::load_csv(Path::new(p)).unwrap(),
            &subject,
            leg.clone(),
            &stage1,
            &settings,
        )
        .unwrap()
    };
    let train = load("out/fes-train.csv", "out/fes-train-programme.csv");
    let valid = load("out/fes-validation.csv", "out/fes-validation-programme.csv");
    let report = |name: &str, x: &[f64]| {
        let (a, act) = train.decode(x);
        println!(
            "{name}: train {:.3} valid {:.3} act {:?}",
            train.mse(&a, act.as_ref()),
            valid.mse(&a, act.as_ref()),
            act.map(|a| (a.time_constant_s, a.delay_s, a.threshold_us, a.scale_us)),
        );
    };
    let search = train.with_stepping(Stepping {
        dt: env("SEARCH_DT", 0.004),
        substeps: 1,
    });
    let t0 = std::time::Instant::now();
    let start = train.prior(&subject, PRIOR_SMOOTHNESS, settings.prior_grid, &search);
    report(
        &format!("prior ({:.0}s)", t0.elapsed().as_secs_f64()),
        &start,
    );
    let mut free = train.visited(&start);
    let n = free.len();
    if env("FREEZE_MF", 0) == 1 {
        for f in free.iter_mut().take(60) {
            *f = false;
        }
    }
    if env("FREEZE_SCALES", 0) == 1 {
        for f in free.iter_mut().skip(n - 8).take(4) {
            *f = false;
        }
    }
    let ridge = vec![env("RIDGE", 500.0); n];
    let cfg = |i| LmConfig {
        max_iterations: i,
        ..Default::default()
    };
    let quiet = &mut |_: &fesknee::optim::GenerationStats| {};
    let t0 = std::time::Instant::now();
    let coarse = polish(
        &Anchored::new(&search, start.clone(), &free, ridge.clone()),
        &cfg(env("COARSE", 20)),
        &start,
        (0, 0),
        None,
        quiet,
    )
    .unwrap();
    report(
        &format!(
            "coarse {} ({:.0}s)",
            coarse.generations,
            t0.elapsed().as_secs_f64()
        ),
        &coarse.best_x,
    );
    let t0 = std::time::Instant::now();
    let fine = polish(
        &Anchored::new(&train, start.clone(), &free, ridge),
        &cfg(env("FINE", 8)),
        &coarse.best_x,
        (0, 0),
        None,
        quiet,
    )
    .unwrap();
    report(
        &format!(
            "fine {} ({:.0}s)",
            fine.generations,
            t0.elapsed().as_secs_f64()
        ),
        &fine.best_x,
    );
}
