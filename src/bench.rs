//! Timings for `fesknee bench` (measured, never asserted in tests).

use std::time::Instant;

use crate::engine::EngineLeg;
use crate::scene::{Scene, SceneError};
use crate::sim::{Backend, simulate_angles};

/// One measured figure.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Timing {
    pub what: String,
    pub value: f64,
    pub unit: &'static str,
}

fn timing(what: impl Into<String>, value: f64, unit: &'static str) -> Timing {
    Timing {
        what: what.into(),
        value,
        unit,
    }
}

/// Best of `repeats` wall times of `f` (s).
pub fn best_of(repeats: usize, mut f: impl FnMut()) -> f64 {
    (0..repeats)
        .map(|_| {
            let t0 = Instant::now();
            f();
            t0.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// µs per simulated step of each backend on `scene`, and world construction per evaluation.
pub fn dynamics(scene: &Scene) -> Result<Vec<Timing>, SceneError> {
    let steps = scene.steps();
    let mut out = Vec::new();
    for backend in Backend::ALL {
        // Build once outside the timing to surface errors, then time fresh plants.
        scene.plant(backend)?;
        let seconds = best_of(3, || {
            let mut plant = scene.plant(backend).expect("built above");
            let _ = simulate_angles(plant.as_mut(), &mut scene.moments(), &|_| 0.0, steps);
        });
        out.push(timing(
            format!(
                "{} step (dt {} s, {} substeps)",
                backend.name(),
                scene.file.dt_s,
                scene.file.substeps
            ),
            seconds / steps as f64 * 1e6,
            "µs/step",
        ));
    }
    let body = scene.subject.body();
    let n = 2000;
    let seconds = best_of(3, || {
        for _ in 0..n {
            let leg = EngineLeg::new(&scene.leg, &body, 1.0, 0.0, scene.stepping());
            std::hint::black_box(leg.is_ok());
        }
    });
    out.push(timing(
        "rapier world construction per evaluation",
        seconds / n as f64 * 1e6,
        "µs",
    ));
    Ok(out)
}
