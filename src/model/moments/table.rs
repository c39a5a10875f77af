//! A knee moment tabulated on an angle × velocity grid (project extension, not in the papers):
//! bilinear between the nodes, held at the edge values beyond them,
//!
//! `M(θ, θ̇) = Σ_{corners c} w_c(θ, θ̇) · M_c`, `w_c` the bilinear weights of the cell around
//! `(θ, θ̇)`.
//!
//! Stage 2 fits one as the correction of the stage-1 passive moment where the pendulum did not
//! reach (held, extended positions), see `identify::muscle`.

use serde::{Deserialize, Serialize};

/// The four nodes around `x` on the increasing node lists `nodes` (x clamped to the grid),
/// as (index in row-major order, bilinear weight); the weights sum to 1.
pub fn bilinear(nodes: [&[f64]; 2], x: [f64; 2]) -> [(usize, f64); 4] {
    let mut lower = [0usize; 2];
    let mut frac = [0.0f64; 2];
    for d in 0..2 {
        let n = nodes[d];
        let v = x[d].clamp(n[0], n[n.len() - 1]);
        let j = n.partition_point(|&c| c <= v).clamp(1, n.len() - 1) - 1;
        lower[d] = j;
        frac[d] = (v - n[j]) / (n[j + 1] - n[j]);
    }
    std::array::from_fn(|c| {
        let mut w = 1.0;
        let mut i = [0usize; 2];
        for d in 0..2 {
            let up = (c >> d) & 1 == 1;
            i[d] = lower[d] + usize::from(up);
            w *= if up { frac[d] } else { 1.0 - frac[d] };
        }
        (i[0] * nodes[1].len() + i[1], w)
    })
}

/// A moment (Nm) on nodes of angle (deg) × velocity (deg/s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MomentTable {
    /// Increasing angle nodes (deg), at least two.
    pub angle_deg: Vec<f64>,
    /// Increasing velocity nodes (deg/s), at least two.
    pub velocity_deg_s: Vec<f64>,
    /// Node moments (Nm), row-major: angle node × velocity nodes + velocity node.
    pub moment_nm: Vec<f64>,
}

impl MomentTable {
    /// Zero on the given nodes.
    pub fn zero(angle_deg: Vec<f64>, velocity_deg_s: Vec<f64>) -> Self {
        let n = angle_deg.len() * velocity_deg_s.len();
        Self {
            angle_deg,
            velocity_deg_s,
            moment_nm: vec![0.0; n],
        }
    }

    /// Nodes increasing and finite, at least two per axis, one finite moment per node.
    pub fn validate(&self) -> Result<(), String> {
        for (name, n) in [
            ("angle_deg", &self.angle_deg),
            ("velocity_deg_s", &self.velocity_deg_s),
        ] {
            if n.len() < 2 {
                return Err(format!("{name}: at least 2 nodes, got {}", n.len()));
            }
            if !n.iter().all(|v| v.is_finite()) || n.windows(2).any(|w| w[1] <= w[0]) {
                return Err(format!("{name}: nodes must be finite and increasing"));
            }
        }
        let want = self.angle_deg.len() * self.velocity_deg_s.len();
        if self.moment_nm.len() != want {
            return Err(format!(
                "moment_nm: {want} values (angle nodes × velocity nodes) expected, got {}",
                self.moment_nm.len()
            ));
        }
        if !self.moment_nm.iter().all(|v| v.is_finite()) {
            return Err("moment_nm: values must be finite".into());
        }
        Ok(())
    }

    /// The moment (Nm) at `angle_deg`, `velocity_deg_s`, of a valid table
    /// ([`MomentTable::validate`]; model files are checked when read).
    pub fn eval_deg(&self, angle_deg: f64, velocity_deg_s: f64) -> f64 {
        bilinear(
            [&self.angle_deg, &self.velocity_deg_s],
            [angle_deg, velocity_deg_s],
        )
        .iter()
        .map(|&(k, w)| w * self.moment_nm[k])
        .sum()
    }
}

/// `M_a = a · F(θ, θ̇)` (SPEC §4.2's form, project method): the muscle's activation `a` times
/// a tabulated map `F`. With an activation stage, `a` is its lagged recruitment (SPEC §3.6);
/// without, `a = r(PW)` now. Stage 2 fits this smooth form before rendering it as the fuzzy
/// model that reproduces it at the nodes.
#[derive(Debug, Clone)]
pub struct ActivatedTable {
    pub map: MomentTable,
    stage: crate::model::moments::activation::Activation,
    lag: Option<crate::model::moments::activation::DelayedLag>,
}

impl ActivatedTable {
    /// `dynamic`: through the stage's lag and delay; else its recruitment of the pulse now.
    pub fn new(
        map: MomentTable,
        stage: crate::model::moments::activation::Activation,
        dynamic: bool,
    ) -> Self {
        Self {
            map,
            stage,
            lag: dynamic.then(|| stage.lag()),
        }
    }
}

impl crate::model::moments::KneeMoment for ActivatedTable {
    fn name(&self) -> &str {
        "activated_table"
    }

    fn moment(&self, s: &crate::model::moments::KneeState) -> f64 {
        let a = match &self.lag {
            Some(lag) => lag.value(),
            None => self.stage.recruitment(s.pulsewidth_us),
        };
        if a <= 0.0 {
            return 0.0;
        }
        a * self
            .map
            .eval_deg(s.theta.to_degrees(), s.omega.to_degrees())
    }

    fn activation(&self) -> Option<f64> {
        self.lag.as_ref().map(|lag| lag.value())
    }

    fn advance(&mut self, s: &crate::model::moments::KneeState, dt: f64) {
        if let Some(lag) = &mut self.lag {
            lag.advance(s.t, self.stage.recruitment(s.pulsewidth_us), dt);
        }
    }
}
