//! One failure policy (issue 21): a knee moment that turns NaN mid-run ends every loop at that
//! step with the same typed error, and nothing is written past it.

use std::path::Path;

use fesknee::control::{self, OnlineGoniometer, Task};
use fesknee::dynamics::{Kane, LegGeometry, RigidShankFoot, Rk4Plant};
use fesknee::engine::{EngineLeg, LegModel};
use fesknee::model::moments::MomentSet;

use crate::common::FailsAt;
use fesknee::model::subject::Subject;
use fesknee::sim::{Diverged, simulate};

fn failing() -> MomentSet {
    MomentSet::new(vec![Box::new(FailsAt(0.5))])
}

fn subject() -> Subject {
    Subject::load(Path::new("scenes/subjects/s1.toml")).unwrap()
}

/// The failure every loop reports: a moment, at the step (1 ms) in which the moment turns NaN.
fn assert_moment_failure(e: Diverged) {
    match e {
        Diverged::Moment { t, theta_deg } => {
            assert!((t - 0.5).abs() <= 1e-3 + 1e-6, "t = {t}");
            assert!(theta_deg.is_finite());
        }
        e => panic!("{e}"),
    }
    assert!(e.to_string().contains("a knee moment is not finite"), "{e}");
}

#[test]
fn simulate_ends_at_a_nan_moment_on_every_backend() {
    let s = subject();
    let body = s.body();
    let leg = LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    let stepping = fesknee::sim::truth::STEPPING;
    // The rapier leg, which used to step on unactuated.
    let mut rapier = EngineLeg::new(&leg, &body, 0.5, 0.0, stepping).unwrap();
    let e = simulate(&mut rapier, &mut failing(), &|_| 0.0, 2000).unwrap_err();
    assert_moment_failure(e);
    let geometry = LegGeometry::of(&s);
    let mut rigid = Rk4Plant::new(RigidShankFoot::new(body), geometry, 0.5, 0.0, 0.001);
    assert_moment_failure(simulate(&mut rigid, &mut failing(), &|_| 0.0, 2000).unwrap_err());
    let mut kane = Rk4Plant::new(Kane::new(body), geometry, 0.5, 0.0, 0.001);
    assert_moment_failure(simulate(&mut kane, &mut failing(), &|_| 0.0, 2000).unwrap_err());
}

#[test]
fn control_ends_at_a_nan_moment() {
    let s = subject();
    let leg = LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    let mut plant =
        EngineLeg::new(&leg, &s.body(), 0.5, 0.0, fesknee::sim::truth::STEPPING).unwrap();
    let e = control::run(
        &mut plant,
        &mut failing(),
        &mut fesknee::formats::stimulation::PulseTrain::default_training(1.0),
        &Task::Hold { target: 30.0 },
        &mut OnlineGoniometer::new(0.0, 1),
        2.0,
    )
    .unwrap_err();
    assert_moment_failure(e);
}

#[test]
fn export_ends_at_a_nan_moment_and_samples_nothing() {
    let s = subject();
    let leg = LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    let mut plant =
        EngineLeg::new(&leg, &s.body(), 0.5, 0.0, fesknee::sim::truth::STEPPING).unwrap();
    match fesknee::apps::export::sample_run(&mut plant, &mut failing(), None, 2.0, 100.0) {
        Err(fesknee::apps::export::ExportError::Diverged(e)) => assert_moment_failure(e),
        other => panic!("{other:?}"),
    }
}

/// Counts the boundaries a run shows its observer, and the last one.
struct Seen(usize, usize);

impl<W: ?Sized> fesknee::sim::Observer<W> for Seen {
    fn observe(&mut self, _: &W, _: usize, k: usize, _: &fesknee::model::moments::KneeState) {
        self.0 += 1;
        self.1 = k;
    }
}

#[test]
fn the_loop_shows_its_observer_nothing_past_a_failure() {
    use fesknee::sim::{Leg, Unstimulated};
    let s = subject();
    let leg = LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    let mut plant =
        EngineLeg::new(&leg, &s.body(), 0.5, 0.0, fesknee::sim::truth::STEPPING).unwrap();
    let mut moments = failing();
    let mut seen = Seen(0, 0);
    let e = Leg::new(&mut plant, &mut moments)
        .run(&mut Unstimulated, &mut seen, 2000)
        .unwrap_err();
    assert_moment_failure(e);
    // The moment turns NaN at the midpoint of the step from t = 0.5 s (boundary 500): the
    // boundaries 0 to 500 are seen, and none after.
    assert_eq!((seen.0, seen.1), (501, 500));
    // A run that does not fail shows every boundary, the last one included.
    let mut plant =
        EngineLeg::new(&leg, &s.body(), 0.5, 0.0, fesknee::sim::truth::STEPPING).unwrap();
    let mut moments = MomentSet::new(vec![Box::new(FailsAt(10.0))]);
    let mut seen = Seen(0, 0);
    Leg::new(&mut plant, &mut moments)
        .run(&mut Unstimulated, &mut seen, 2000)
        .unwrap();
    assert_eq!((seen.0, seen.1), (2001, 2000));
}
