//! Kane (paper) vs rigid body vs the rapier engine on one scene (SPEC §2.1–2.3).

use serde::Serialize;

use crate::engine::Stepping;
use crate::sim::scene::{Scene, SceneError};
use crate::sim::{Backend, Diverged, simulate_angles};

/// Differences of one backend from the exact rigid body at one stepping.
#[derive(Debug, Clone, Serialize)]
pub struct Difference {
    pub backend: Backend,
    pub dt_s: f64,
    pub substeps: usize,
    pub max_abs_deg: f64,
    pub rms_deg: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error("{backend:?} at dt = {dt_s} s: {source}")]
    Diverged {
        backend: Backend,
        dt_s: f64,
        source: Diverged,
    },
}

/// The steppings compared besides the scene's own: the fits' accurate step (1 ms, 1 substep),
/// their coarse search step (4 ms), and others.
pub const EXTRA_STEPPINGS: [Stepping; 4] = [
    Stepping {
        dt: 0.001,
        substeps: 1,
    },
    Stepping {
        dt: 0.004,
        substeps: 1,
    },
    Stepping {
        dt: 0.005,
        substeps: 1,
    },
    Stepping {
        dt: 0.0005,
        substeps: 4,
    },
];

fn angles(scene: &Scene, backend: Backend, stepping: Stepping) -> Result<Vec<f64>, CompareError> {
    let mut plant = scene.plant_with(backend, &scene.body, stepping)?;
    let steps = (scene.file.duration_s / stepping.dt).round() as usize;
    let pw = |t: f64| scene.pulsewidth(t);
    simulate_angles(plant.as_mut(), &mut scene.moments(), &pw, steps).map_err(|source| {
        CompareError::Diverged {
            backend,
            dt_s: stepping.dt,
            source,
        }
    })
}

fn difference(backend: Backend, stepping: Stepping, a: &[f64], reference: &[f64]) -> Difference {
    let d: Vec<f64> = a
        .iter()
        .zip(reference)
        .map(|(x, y)| (x - y).to_degrees())
        .collect();
    Difference {
        backend,
        dt_s: stepping.dt,
        substeps: stepping.substeps,
        max_abs_deg: d.iter().fold(0.0, |m, x| m.max(x.abs())),
        rms_deg: (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt(),
    }
}

/// rapier and Kane against the rigid body (RK4 at the same step), for the scene's stepping
/// and [`EXTRA_STEPPINGS`].
pub fn compare(scene: &Scene) -> Result<Vec<Difference>, CompareError> {
    let mut steppings = vec![scene.stepping()];
    steppings.extend(EXTRA_STEPPINGS.iter().filter(|s| **s != scene.stepping()));
    let mut out = Vec::new();
    for stepping in steppings {
        let reference = angles(scene, Backend::Rigid, stepping)?;
        for backend in [Backend::Rapier, Backend::Kane] {
            let a = angles(scene, backend, stepping)?;
            out.push(difference(backend, stepping, &a, &reference));
        }
    }
    Ok(out)
}
