//! Recordings are real `.rrd` files that hold the leg and the knee series.

use std::collections::BTreeSet;
use std::io::BufReader;
use std::path::Path;

use fesknee::dynamics::LegGeometry;
use fesknee::moments::{MomentSet, SpringDamper};
use fesknee::record::{LINKS, Recorder};
use fesknee::scene::Scene;
use fesknee::sim::{Backend, simulate};
use re_sdk::log::{Chunk, LogMsg};

/// Entity paths and the number of rows logged for each, decoded from an `.rrd` file.
fn entities(path: &Path) -> Vec<(String, usize)> {
    let file = BufReader::new(std::fs::File::open(path).unwrap());
    let mut rows = std::collections::BTreeMap::new();
    for msg in re_log_encoding::DecoderApp::decode_lazy(file) {
        if let LogMsg::ArrowMsg(_, arrow) = msg.unwrap() {
            let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
            *rows.entry(chunk.entity_path().to_string()).or_insert(0) += chunk.num_rows();
        }
    }
    rows.into_iter().collect()
}

#[test]
fn rrd_file_holds_the_leg_boxes_transforms_and_knee_series() {
    let scene = Scene::load(Path::new("scenes/pendulum.toml")).unwrap();
    let mut plant = scene.plant(Backend::Rapier).unwrap();
    let mut moments = MomentSet::new(vec![Box::new(SpringDamper {
        stiffness: 1.0,
        damping: 0.2,
        rest_angle: 0.0,
    })]);
    let traj = simulate(plant.as_mut(), &mut moments, &|_| 0.0, 2_000).unwrap();
    let dir = std::env::temp_dir().join(format!("fesknee-record-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("swing.rrd");
    let rec = Recorder::create(&path).unwrap();
    rec.leg_geometry(&LegGeometry::of(&scene.subject)).unwrap();
    rec.trajectory(&traj, 50.0).unwrap();
    rec.finish().unwrap();

    let found = entities(&path);
    let names: BTreeSet<&str> = found.iter().map(|(e, _)| e.as_str()).collect();
    for link in LINKS {
        assert!(
            names.contains(format!("/{link}").as_str()),
            "{link} missing in {names:?}"
        );
        assert!(
            names.contains(format!("/{link}/box").as_str()),
            "{link}/box missing"
        );
    }
    for series in [
        "/knee/angle_deg",
        "/knee/velocity_deg_s",
        "/moments/spring_damper",
        "/moments/total",
    ] {
        assert!(names.contains(series), "{series} missing in {names:?}");
    }
    // 2 s at 50 Hz: 101 frames of angle (t = 0 .. 2 s inclusive).
    let angle_rows = found
        .iter()
        .find(|(e, _)| e == "/knee/angle_deg")
        .unwrap()
        .1;
    assert_eq!(angle_rows, 101);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_control_recording_holds_the_angles_pulsewidth_activation_and_leg() {
    use fesknee::control::{self, OnlineGoniometer, Pid, PidGains, Task};
    let truth =
        fesknee::subject::Subject::load(Path::new("scenes/subjects/s1-truth.toml")).unwrap();
    let leg = fesknee::engine::LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    let mut plant = control::truth_plant(&truth, &leg, fesknee::experiment::STEPPING).unwrap();
    let task = Task::Hold { target: 40.0 };
    let run = control::run(
        &mut plant.leg,
        &mut plant.moments,
        &mut Pid::new(PidGains::default()),
        &task,
        &mut OnlineGoniometer::new(1.0, 1),
        2.0,
    )
    .unwrap();
    // 2 s at 25 Hz; the reference plant's activation rises once the PID stimulates.
    assert_eq!(run.time_s.len(), 50);
    assert!(run.activation[0] == 0.0 && *run.activation.last().unwrap() > 0.05);
    let dir = std::env::temp_dir().join(format!("fesknee-record-ctl-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("control.rrd");
    let rec = Recorder::create(&path).unwrap();
    rec.control_run(&run, Some(&LegGeometry::of(&truth)))
        .unwrap();
    rec.finish().unwrap();
    let found = entities(&path);
    for series in [
        "/control/reference_deg",
        "/control/measured_deg",
        "/control/true_deg",
        "/control/pulsewidth_us",
        "/control/activation",
    ] {
        let rows = found.iter().find(|(e, _)| e == series).map(|(_, n)| *n);
        assert_eq!(rows, Some(50), "{series} in {found:?}");
    }
    assert!(found.iter().any(|(e, _)| e == "/leg/shank"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_limb_recording_holds_every_body_its_boxes_and_every_joint() {
    let scene = fesknee::limb_scene::LimbScene::load(Path::new("scenes/harness.toml")).unwrap();
    let traj = scene.run().unwrap();
    let dir = std::env::temp_dir().join(format!("fesknee-record-limb-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("harness.rrd");
    let rec = Recorder::create(&path).unwrap();
    let boxes = scene.limb.visual_boxes(&scene.setup).unwrap();
    // Pelvis, and per side a thigh, a shank and a foot riding on the shank.
    assert_eq!(boxes.len(), 7);
    assert_eq!(boxes.iter().filter(|b| b.body == "left_shank").count(), 2);
    rec.limb(&boxes, &traj, 20.0).unwrap();
    rec.finish().unwrap();
    let found = entities(&path);
    let rows = |e: &str| found.iter().find(|(n, _)| n == e).map(|(_, r)| *r);
    // 29 s at 20 frames/s, both ends included.
    for joint in ["left_knee", "right_knee", "left_hip", "right_hip"] {
        assert_eq!(
            rows(&format!("/joints/{joint}_deg")),
            Some(581),
            "{found:?}"
        );
    }
    for link in [
        "pelvis",
        "left_thigh",
        "left_shank",
        "right_thigh",
        "right_shank",
    ] {
        assert_eq!(rows(&format!("/body/{link}")), Some(581), "{link}");
        assert!(rows(&format!("/body/{link}/box")).is_some(), "{link}/box");
    }
    std::fs::remove_dir_all(&dir).ok();
}
