//! Generates the default subject's two experiments (SPEC §4.4) into `out/trials/`: the pendulum
//! test from 70° (training) and 55° (validation), and the FES swinging-leg test at amplitudes
//! ×1.0 (training) and ×1.1 (validation). Run: `cargo run --release --example generate_trials`.

use std::path::Path;

use fesknee::apps::experiment::{Fes, Goniometer, Pendulum};
use fesknee::engine::LegModel;
use fesknee::formats::stimulation::PulseTrain;
use fesknee::model::subject::Subject;

fn main() -> anyhow::Result<()> {
    let truth = Subject::load(Path::new("scenes/subjects/s1-truth.toml"))?;
    let leg = LegModel::load(Path::new("urdf/leg.urdf"))?;
    let out = Path::new("out/trials");
    std::fs::create_dir_all(out)?;
    for (name, release_deg, seed) in [("pendulum-70", 70.0, 1), ("pendulum-55", 55.0, 2)] {
        let traj = Pendulum {
            release_deg,
            duration_s: 12.0,
        }
        .simulate(&truth, &leg)?;
        let mut trial = Goniometer {
            seed,
            ..Default::default()
        }
        .measure(&traj, false);
        trial.set_meta("protocol", "pendulum");
        trial.set_meta("release_deg", release_deg);
        trial.save(&out.join(format!("{name}.csv")))?;
        println!(
            "{name}: {} samples, min {:.1}°",
            trial.len(),
            trial
                .knee_angle_deg
                .iter()
                .cloned()
                .fold(f64::MAX, f64::min)
        );
    }
    for (name, scale, seed) in [("fes-1.0", 1.0, 3), ("fes-1.1", 1.1, 4)] {
        let traj = Fes {
            programme: PulseTrain::default_training(scale),
        }
        .simulate(&truth, &leg)?;
        let mut trial = Goniometer {
            seed,
            ..Default::default()
        }
        .measure(&traj, true);
        trial.set_meta("protocol", "fes");
        trial.set_meta("scale", scale);
        trial.save(&out.join(format!("{name}.csv")))?;
        println!(
            "{name}: {} samples, max {:.1}°",
            trial.len(),
            trial
                .knee_angle_deg
                .iter()
                .cloned()
                .fold(f64::MIN, f64::max)
        );
    }
    Ok(())
}
