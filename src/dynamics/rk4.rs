use super::{KneePlant, LegGeometry, LinkPose, SegmentModel};
use crate::model::moments::{KneeState, MomentSet};

/// Classic fixed-step fourth-order Runge–Kutta on `(θ, θ̇)` for a [`SegmentModel`].
/// The pulsewidth is held over the step; the moments are evaluated at every stage.
pub struct Rk4Plant<M> {
    pub model: M,
    pub geometry: LegGeometry,
    t: f64,
    theta: f64,
    omega: f64,
    dt: f64,
}

impl<M: SegmentModel> Rk4Plant<M> {
    pub fn new(model: M, geometry: LegGeometry, theta0: f64, omega0: f64, dt: f64) -> Self {
        Self {
            model,
            geometry,
            t: 0.0,
            theta: theta0,
            omega: omega0,
            dt,
        }
    }

    fn derivative(
        &self,
        moments: &MomentSet,
        t: f64,
        theta: f64,
        omega: f64,
        pw: f64,
    ) -> (f64, f64) {
        let s = KneeState {
            t,
            theta,
            omega,
            pulsewidth_us: pw,
        };
        let m = moments.total(&s);
        (omega, self.model.acceleration(theta, omega, m))
    }
}

impl<M: SegmentModel> KneePlant for Rk4Plant<M> {
    fn state(&self) -> KneeState {
        KneeState {
            t: self.t,
            theta: self.theta,
            omega: self.omega,
            pulsewidth_us: 0.0,
        }
    }

    fn step(&mut self, moments: &MomentSet, start: &KneeState) -> bool {
        let (h, t, x, v, pw) = (
            self.dt,
            start.t,
            start.theta,
            start.omega,
            start.pulsewidth_us,
        );
        let k1 = self.derivative(moments, t, x, v, pw);
        let k2 = self.derivative(
            moments,
            t + h / 2.0,
            x + h / 2.0 * k1.0,
            v + h / 2.0 * k1.1,
            pw,
        );
        let k3 = self.derivative(
            moments,
            t + h / 2.0,
            x + h / 2.0 * k2.0,
            v + h / 2.0 * k2.1,
            pw,
        );
        let k4 = self.derivative(moments, t + h, x + h * k3.0, v + h * k3.1, pw);
        self.theta = x + h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
        self.omega = v + h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        self.t = t + h;
        // A moment that is not finite makes every stage's acceleration so.
        [k1.1, k2.1, k3.1, k4.1].iter().all(|a| a.is_finite())
    }

    fn dt(&self) -> f64 {
        self.dt
    }

    fn link_poses(&self) -> [LinkPose; 3] {
        self.geometry.link_poses(self.theta)
    }
}
