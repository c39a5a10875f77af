//! Where the muscle fit starts: the equation-error map whose simulation fits best, the
//! fatigue of a grid by equation error, the passive correction at zero.

use super::{CORRECTION_NODES, FesTrial, MuscleProblem, PendulumTrial, Rendering, trial_weights};
use crate::identify::active_problem::{ActiveProblem, PRIOR_SMOOTHNESS};
use crate::identify::schedule::Schedule;
use crate::identify::stage1::RELEASE_WINDOW_DEG;
use crate::identify::{Evaluator, prior};
use crate::model::ActivationMode;
use crate::model::Stage2Settings;
use crate::model::moments::fatigue::{self, Fatigue};
use crate::model::moments::friction;
use crate::model::subject::Subject;
use crate::optim::problem::MeanSquare;
use crate::optim::{Gene, Problem};
use rayon::prelude::*;

/// The fitness parameters' start (`f_min`, `T_fat`, `T_rec`) before the grid.
const FATIGUE_START: [f64; 3] = [0.5, 120.0, 600.0];
/// The grid over SPEC §4.5's fatigue ranges the start is chosen from.
const FATIGUE_GRID: [[f64; 3]; 3] = [
    [0.2, 0.5, 0.8],
    [30.0, 120.0, 480.0],
    [120.0, 600.0, 2400.0],
];

/// The equation-error starts simulated to choose the start (of `prior_grid`'s 1440): on a
/// 90 s trial the best simulated one ranks 54th in equation error.
const SHORTLIST: usize = 128;

/// The correction's node moments stay within ±this (Nm).
const CORRECTION_RANGE_NM: f64 = 5.0;
/// Margin of the correction's angle nodes beyond the trials' angles (deg).
const ANGLE_MARGIN_DEG: f64 = 10.0;

impl<'a> MuscleProblem<'a> {
    /// The problem and its start: the equation-error candidate (one per activation stage of
    /// `settings.prior_grid`) whose simulated FES trial (smooth form, coarse step) fits best,
    /// correction 0; the FES trial and the pendulum each weighted as its own MSE
    /// ([`trial_weights`]).
    pub fn new(
        problem: &'a ActiveProblem,
        pendulum: Option<&'a PendulumTrial>,
        subject: &Subject,
        settings: &Stage2Settings,
    ) -> (Self, Vec<f64>) {
        let counts: Vec<usize> = std::iter::once(&problem.evaluator)
            .chain(pendulum.map(|p| &p.evaluator))
            .map(|e| e.trial.time_s.len())
            .collect();
        let weights = trial_weights(&counts);
        let trials = vec![FesTrial {
            problem,
            weight: weights[0],
            entry: 0,
        }];
        Self::with_trials(
            trials,
            (pendulum.map(|p| (p, weights[1])), pendulum.is_some()),
            None,
            subject,
            settings,
        )
    }

    /// The problem over several FES trials fitted jointly (each with its residual weight) and
    /// the pendulum (with its weight), the passive model corrected with `refine` (on the FES
    /// trials alone without a pendulum), the fitness carried through `fatigue`'s schedule when
    /// given; the start as [`MuscleProblem::new`]'s, on the first trial, then the fatigue of a
    /// small grid over SPEC §4.5's ranges that simulates every trial best.
    pub fn with_trials(
        trials: Vec<FesTrial<'a>>,
        (pendulum, refine): (Option<(&'a PendulumTrial, f64)>, bool),
        fatigue: Option<&'a Schedule>,
        subject: &Subject,
        settings: &Stage2Settings,
    ) -> (Self, Vec<f64>) {
        let problem = trials[0].problem;
        let pendulum_weight = pendulum.map_or(1.0, |p| p.1);
        let pendulum = pendulum.map(|p| p.0);
        let (frame, nodes) = problem.prior_nodes(subject, PRIOR_SMOOTHNESS, settings.prior_grid);
        let dynamic = problem.activation == ActivationMode::Dynamic;
        let f_max = 0.8 * frame.s_moment;
        let mut genes = vec![Gene::real(-f_max, f_max); nodes[0].1.len()];
        let r = subject.activation_ranges();
        let stage_params = if dynamic {
            vec![
                r.time_constant_s,
                r.delay_s,
                r.threshold_us,
                r.scale_us,
                r.deactivation_time_constant_s,
            ]
        } else {
            vec![r.threshold_us, r.scale_us]
        };
        genes.extend(
            stage_params
                .iter()
                .map(|p| Gene::real(p.range[0], p.range[1])),
        );
        let mut tail = Vec::new();
        if fatigue.is_some() {
            genes.extend(fatigue::RANGES.iter().map(|(_, r)| Gene::real(r[0], r[1])));
            tail.extend(FATIGUE_START);
        }
        let mut correction_nodes = [Vec::new(), Vec::new()];
        if refine {
            let mut evaluators: Vec<&Evaluator> =
                trials.iter().map(|t| &t.problem.evaluator).collect();
            evaluators.extend(pendulum.map(|p| &p.evaluator));
            correction_nodes = correction_grid(&evaluators);
            genes.extend(vec![
                Gene::real(-CORRECTION_RANGE_NM, CORRECTION_RANGE_NM);
                CORRECTION_NODES * CORRECTION_NODES
            ]);
            tail.extend(vec![0.0; CORRECTION_NODES * CORRECTION_NODES]);
        }
        // The friction stage 1 fitted, from its value.
        if let Some(f) = problem.passive.friction.filter(|_| refine) {
            let [lo, hi] = friction::COULOMB_RANGE_NM;
            genes.push(Gene::real(lo, hi));
            tail.push(f.coulomb_nm);
        }
        if let Some(p) = pendulum.filter(|_| refine) {
            let a0 = p.evaluator.trial.angle_deg[0];
            genes.push(Gene::real(a0 - RELEASE_WINDOW_DEG, a0 + RELEASE_WINDOW_DEG));
            tail.push(p.release_deg);
        }
        let this = Self {
            problem,
            trials: trials.clone(),
            rendering: Rendering::Table,
            pendulum,
            pendulum_weight,
            refine,
            fatigue,
            fatigue_prior: None,
            frame,
            correction_nodes,
            genes,
        };
        let candidates: Vec<Vec<f64>> = nodes
            .iter()
            .map(|(stage, f, _)| {
                let mut x = f.clone();
                if dynamic {
                    x.extend([stage.time_constant_s, stage.delay_s]);
                }
                x.extend([stage.threshold_us, stage.scale_us]);
                if dynamic {
                    // One lag, as the equation error picked it.
                    x.push(stage.deactivation());
                }
                x.extend(&tail);
                x.iter()
                    .zip(&this.genes)
                    .map(|(&v, g)| g.clamp(v))
                    .collect()
            })
            .collect();
        // The first trial alone at the search step, the passive model held.
        let first = [problem.with_stepping(settings.search_stepping())];
        let search = MuscleProblem {
            refine: false,
            ..this.on(&first, None)
        };
        // The candidates of the smallest equation error, simulated.
        let mut order: Vec<usize> = (0..nodes.len()).collect();
        order.sort_by(|&a, &b| nodes[a].2.total_cmp(&nodes[b].2));
        let shortlist: Vec<Vec<f64>> = order
            .iter()
            .take(SHORTLIST)
            .map(|&i| candidates[i].clone())
            .collect();
        let scores = MeanSquare(&search).objectives(&shortlist);
        let best = (0..shortlist.len())
            .min_by(|&a, &b| scores[a].total_cmp(&scores[b]))
            .expect("at least one candidate");
        let mut start = shortlist[best].clone();

        if let Some(schedule) = fatigue {
            this.fatigue_start(&mut start, schedule, PRIOR_SMOOTHNESS);
        }
        (this, start)
    }

    /// The fatigue start by equation error (as [`super::prior`] picks the activation stage):
    /// on every FES trial, the moment the data needed `M = f(t) a(t) F(θ, θ̇)`, `a` under the
    /// start's activation stage and `f` walked through the session; for each point of a grid
    /// over SPEC §4.5's ranges the map `F` fitted to all trials at once (each weighted as in
    /// the fit); the fatigue with the smallest cost goes into `start` (the map stays the one
    /// whose simulation fitted best).
    fn fatigue_start(
        &self,
        start: &mut [f64],
        schedule: &Schedule,
        (smoothness, flatness): (f64, f64),
    ) {
        let stage = self.stage(start);
        let dt = 0.001;
        let passive = self
            .problem
            .passive
            .moment()
            .expect("checked in ActiveProblem::new");
        let frame = &self.frame;
        let data: Vec<_> = self
            .trials
            .iter()
            .map(|t| {
                let trial = &t.problem.evaluator.trial;
                let d = prior::derivatives(trial);
                let needed = prior::required_moment(&self.problem.body, &passive, &d);
                let x: Vec<[f64; 2]> = d
                    .iter()
                    .map(|&[theta, omega, _]| {
                        [
                            (frame.s_angle * theta.to_degrees()).clamp(-1.0, 1.0),
                            (frame.s_velocity * omega.to_degrees()).clamp(-1.0, 1.0),
                        ]
                    })
                    .collect();
                let a = prior::activation_at(&t.problem.programme, &trial.time_s, &stage, dt);
                (t, x, a, needed)
            })
            .collect();
        let samples: usize = data.iter().map(|d| d.1.len()).sum();
        let per_node = samples as f64 / 25.0;
        let grid: Vec<[f64; 3]> = FATIGUE_GRID[0]
            .iter()
            .flat_map(|&f| FATIGUE_GRID[1].iter().map(move |&t| (f, t)))
            .flat_map(|(f, t)| FATIGUE_GRID[2].iter().map(move |&r| [f, t, r]))
            .collect();
        let costs: Vec<f64> = grid
            .par_iter()
            .map(|&p| {
                let fatigue = Fatigue::from_array(p);
                let (mut x, mut gain, mut b) = (Vec::new(), Vec::new(), Vec::new());
                for (t, xi, a, needed) in &data {
                    let f = schedule.fitness_during(
                        t.entry,
                        &t.problem.evaluator.trial.time_s,
                        (&stage, &fatigue),
                        dt,
                    );
                    x.extend(xi);
                    gain.extend(f.iter().zip(a).map(|(f, a)| t.weight * f * a));
                    b.extend(needed.iter().map(|m| t.weight * m));
                }
                frame
                    .grid
                    .fit(&x, &gain, &b, (smoothness * per_node, flatness * per_node))
                    .1
            })
            .collect();
        let best = (0..grid.len())
            .min_by(|&i, &j| costs[i].total_cmp(&costs[j]))
            .expect("a grid");
        let at = self.fatigue_genes().start;
        start[at..at + 3].copy_from_slice(&grid[best]);
    }
}

/// Nodes of the passive correction: angles from the trials' lowest to highest sample, a margin
/// beyond, velocities ±1.1 × the fastest sample.
fn correction_grid(evaluators: &[&Evaluator]) -> [Vec<f64>; 2] {
    let angles = evaluators.iter().flat_map(|e| e.trial.angle_deg.iter());
    let (lo, hi) = angles.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &a| {
        (lo.min(a), hi.max(a))
    });
    let v = 1.1
        * evaluators
            .iter()
            .map(|e| e.trial.max_abs_velocity())
            .fold(0.0, f64::max);
    let spaced = |lo: f64, hi: f64| -> Vec<f64> {
        (0..CORRECTION_NODES)
            .map(|j| lo + (hi - lo) * j as f64 / (CORRECTION_NODES - 1) as f64)
            .collect()
    };
    [
        spaced(lo - ANGLE_MARGIN_DEG, hi + ANGLE_MARGIN_DEG),
        spaced(-v, v),
    ]
}
