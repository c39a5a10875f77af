//! How a recording opens in the viewer: a blueprint built from what was logged, so that every
//! view has data, series of one quantity share a plot, and nothing irrelevant is shown (no
//! pulsewidth plot for a pendulum).
//!
//! A trial recording opens on the `sim_time` timeline: the leg in 3D beside the plots. A fit
//! recording opens on the `generation` timeline, its "Fit" tab first: convergence, the
//! membership functions as lines, the fitted surfaces and (MOGA) the Pareto front; the trial the
//! fit simulated is in a second tab, on `sim_time`.

use re_sdk::blueprint::{
    Blueprint, ContainerLike, Grid, Horizontal, Spatial2DView, Spatial3DView, Tabs, TimePanel,
    TimeSeriesView, Vertical,
};

use super::TIMELINE;

/// The timeline of a fit's convergence.
pub const GENERATION: &str = "generation";

/// What has been logged, plot by plot (entity paths, without the leading `/`).
#[derive(Debug, Default)]
pub(super) struct Shown {
    /// Root of the links shown in 3D: `leg` (one leg) or `body` (a limb scene).
    pub scene: Option<&'static str>,
    /// Angle series plotted together (deg): simulated, measured, reference.
    pub angles: Vec<String>,
    pub velocity: bool,
    /// Knee moments (`moments/**`).
    pub moments: bool,
    /// Pulsewidth series, only when some pulse was delivered (µs).
    pub pulsewidths: Vec<String>,
    /// Activation and other muscle states (dimensionless).
    pub activations: Vec<String>,
    /// A limb scene's joint angles (`joints/**`).
    pub joints: bool,
    /// A fit's convergence (`fit/best_mse`, `fit/mean_mse`) on the `generation` timeline.
    pub convergence: bool,
    /// Static 2D plots: (entity, title) of membership functions and the Pareto front.
    pub plots2d: Vec<(String, String)>,
    /// Static 3D surfaces: (entity, title).
    pub surfaces: Vec<(String, String)>,
}

fn push_unique(list: &mut Vec<String>, path: &str) {
    if !list.iter().any(|p| p == path) {
        list.push(path.to_string());
    }
}

fn series(name: &str, paths: &[String]) -> ContainerLike {
    TimeSeriesView::new(name)
        .with_contents(paths.iter().map(|p| format!("/{p}")))
        .into()
}

impl Shown {
    pub fn angle(&mut self, path: &str) {
        push_unique(&mut self.angles, path);
    }

    pub fn pulsewidth(&mut self, path: &str) {
        push_unique(&mut self.pulsewidths, path);
    }

    pub fn activation(&mut self, path: &str) {
        push_unique(&mut self.activations, path);
    }

    /// The plots of quantities over `sim_time`, in reading order.
    fn trial_plots(&self) -> Vec<ContainerLike> {
        let mut plots = Vec::new();
        if !self.angles.is_empty() {
            plots.push(series("Knee angle (deg)", &self.angles));
        }
        if self.joints {
            plots.push(series("Joint angles (deg)", &["joints/**".into()]));
        }
        if self.velocity {
            plots.push(series(
                "Knee velocity (deg/s)",
                &["knee/velocity_deg_s".into()],
            ));
        }
        if self.moments {
            plots.push(series("Knee moments (Nm)", &["moments/**".into()]));
        }
        if !self.pulsewidths.is_empty() {
            plots.push(series("Pulsewidth (µs)", &self.pulsewidths));
        }
        if !self.activations.is_empty() {
            plots.push(series("Activation", &self.activations));
        }
        plots
    }

    /// The trial: the links in 3D beside its plots; `None` if nothing was logged on `sim_time`.
    fn trial(&self) -> Option<ContainerLike> {
        let plots = self.trial_plots();
        let scene = self
            .scene
            .map(|root| Spatial3DView::new("Leg").with_origin(format!("/{root}")));
        match (scene, plots.is_empty()) {
            (None, true) => None,
            (None, false) => Some(Vertical::new(plots).into()),
            (Some(scene), true) => Some(scene.into()),
            (Some(scene), false) => {
                Some(Horizontal::new([scene.into(), Vertical::new(plots).into()]).into())
            }
        }
    }

    /// The fit: convergence, 2D plots and surfaces; `None` if this is no fit.
    fn fit(&self) -> Option<ContainerLike> {
        if !self.convergence {
            return None;
        }
        // Apart: the population's mean starts orders of magnitude above the best.
        let mut views = vec![
            series("Convergence: best MSE (deg²)", &["fit/best_mse".into()]),
            series("Population mean MSE (deg²)", &["fit/mean_mse".into()]),
        ];
        for (path, title) in &self.plots2d {
            views.push(
                Spatial2DView::new(title.as_str())
                    .with_origin(format!("/{path}"))
                    .into(),
            );
        }
        for (path, title) in &self.surfaces {
            views.push(
                Spatial3DView::new(title.as_str())
                    .with_origin(format!("/{path}"))
                    .into(),
            );
        }
        Some(Grid::new(views).into())
    }

    /// The recording's blueprint; `None` for an empty recording.
    pub fn blueprint(&self) -> Option<Blueprint> {
        let (root, timeline) = match (self.fit(), self.trial()) {
            (None, None) => return None,
            (None, Some(trial)) => (trial, TIMELINE),
            (Some(fit), None) => (fit, GENERATION),
            (Some(fit), Some(trial)) => (
                Tabs::new([name(fit, "Fit"), name(trial, "Trial (timeline sim_time)")]).into(),
                GENERATION,
            ),
        };
        Some(
            Blueprint::new(root)
                .with_auto_views(false)
                .with_time_panel(TimePanel::new().with_timeline(timeline)),
        )
    }
}

/// A container with a tab title (a bare view keeps its own name).
fn name(c: ContainerLike, title: &str) -> ContainerLike {
    match c {
        ContainerLike::Horizontal(h) => h.with_name(title).into(),
        ContainerLike::Vertical(v) => v.with_name(title).into(),
        ContainerLike::Grid(g) => g.with_name(title).into(),
        ContainerLike::Tabs(t) => t.with_name(title).into(),
        other => other,
    }
}
