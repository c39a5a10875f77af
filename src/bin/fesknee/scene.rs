//! `fesknee simulate|compare`: run a scene file on one of the dynamics, or on all three.

use crate::check_rate;
use anyhow::{Context, Result, bail};
use fesknee::formats::stimulation::PulseTrain;
use fesknee::formats::trial::Trial;
use fesknee::sim::scene::Scene;
use fesknee::sim::{Backend, Trajectory, simulate};
use std::path::Path;

pub fn cmd_simulate(
    path: &Path,
    backend: Backend,
    rate: f64,
    (out, record): (Option<&Path>, Option<&Path>),
    stimulation: Option<&Path>,
) -> Result<()> {
    check_rate(rate)?;
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    if fesknee::sim::limb_scene::is_limb_scene(&text) {
        if out.is_some_and(fesknee::formats::import::is_motion_file) {
            bail!(
                "{}: a limb scene writes one column per joint as CSV, not an OpenSim motion file",
                path.display()
            );
        }
        if backend != Backend::Rapier || stimulation.is_some() {
            bail!(
                "{}: a limb scene runs on rapier only and names each joint's stimulation itself (no --dynamics, --stimulation)",
                path.display()
            );
        }
        return simulate_limb(path, rate, out, record);
    }
    let mut scene = Scene::load(path)?;
    if let Some(p) = stimulation {
        scene.stimulation = Some(PulseTrain::load_csv(p)?);
    }
    let mut plant = scene.plant(backend)?;
    let pw = |t: f64| scene.pulsewidth(t);
    let traj = simulate(plant.as_mut(), &mut scene.moments(), &pw, scene.steps())
        .with_context(|| format!("simulating {}", path.display()))?;
    let trial = to_trial(&scene, backend, &traj, rate);
    match out {
        Some(p) if fesknee::formats::import::is_motion_file(p) => {
            let name = format!("fesknee simulate {}", path.display());
            std::fs::write(p, fesknee::formats::import::to_mot(&trial, &name))
                .with_context(|| format!("cannot write {}", p.display()))?;
            eprintln!("wrote {} samples to {} (OpenSim)", trial.len(), p.display());
        }
        Some(p) => {
            trial.save(p)?;
            eprintln!("wrote {} samples to {}", trial.len(), p.display());
        }
        None => print!("{}", trial.to_csv()),
    }
    if let Some(p) = record {
        write_recording(p, &scene, &traj, rate)?;
        eprintln!("recorded {}", p.display());
    }
    Ok(())
}

/// `simulate` of a limb scene: one column per joint.
fn simulate_limb(path: &Path, rate: f64, out: Option<&Path>, record: Option<&Path>) -> Result<()> {
    let scene = fesknee::sim::limb_scene::LimbScene::load(path)?;
    let traj = scene
        .run()
        .with_context(|| format!("simulating {}", path.display()))?;
    let csv = traj.to_csv(rate);
    match out {
        Some(p) => {
            std::fs::write(p, &csv).with_context(|| format!("cannot write {}", p.display()))?;
            eprintln!("wrote {} to {}", traj.names.join(", "), p.display());
        }
        None => print!("{csv}"),
    }
    if let Some(p) = record {
        record_limb(p, &scene, &traj, rate)?;
        eprintln!("recorded {}", p.display());
    }
    Ok(())
}

#[cfg(feature = "record")]
fn record_limb(
    path: &Path,
    scene: &fesknee::sim::limb_scene::LimbScene,
    traj: &fesknee::sim::JointTrajectory,
    rate: f64,
) -> Result<()> {
    Ok(fesknee::apps::recordings::limb(path, scene, traj, rate)?)
}

#[cfg(not(feature = "record"))]
fn record_limb(
    _: &Path,
    _: &fesknee::sim::limb_scene::LimbScene,
    _: &fesknee::sim::JointTrajectory,
    _: f64,
) -> Result<()> {
    bail!("this build has no recordings: rebuild with the `record` feature (on by default)")
}

/// Samples a simulated trajectory at `rate` into a trial (with pulsewidth when stimulated).
fn to_trial(scene: &Scene, backend: Backend, traj: &Trajectory, rate: f64) -> Trial {
    let n = (scene.file.duration_s * rate).floor() as usize + 1;
    let times: Vec<f64> = (0..n).map(|i| i as f64 / rate).collect();
    let mut trial = Trial {
        knee_angle_deg: traj.angles_deg_at(&times),
        pulsewidth_us: scene
            .stimulation
            .as_ref()
            .map(|p| times.iter().map(|&t| p.at(t)).collect()),
        time_s: times,
        ..Default::default()
    };
    trial.set_meta("source", "fesknee simulate");
    trial.set_meta("scene", scene.path.display());
    trial.set_meta("dynamics", backend.name());
    trial
}

#[cfg(feature = "record")]
fn write_recording(path: &Path, scene: &Scene, traj: &Trajectory, rate: f64) -> Result<()> {
    let geometry = fesknee::dynamics::LegGeometry::of(&scene.subject);
    Ok(fesknee::apps::recordings::run(
        path, &geometry, traj, rate, None,
    )?)
}

#[cfg(not(feature = "record"))]
fn write_recording(_: &Path, _: &Scene, _: &Trajectory, _: f64) -> Result<()> {
    bail!("this build has no recordings: rebuild with the `record` feature (on by default)")
}

pub fn cmd_compare(path: &Path, json: bool) -> Result<()> {
    let scene = Scene::load(path)?;
    let rows = fesknee::apps::compare::compare(&scene)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    println!(
        "{}: differences from the exact rigid body (RK4 at the same dt)",
        path.display()
    );
    println!(
        "{:<8} {:>9} {:>9} {:>12} {:>10}",
        "dynamics", "dt (ms)", "substeps", "max |Δθ| °", "RMS °"
    );
    for r in rows {
        println!(
            "{:<8} {:>9.2} {:>9} {:>12.4} {:>10.4}",
            r.backend.name(),
            r.dt_s * 1e3,
            r.substeps,
            r.max_abs_deg,
            r.rms_deg
        );
    }
    Ok(())
}
