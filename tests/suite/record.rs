//! Recordings are real `.rrd` files that hold the leg and the knee series, and a blueprint
//! that lays them out (read back here: each view's class, name, origin and contents).

use std::collections::{BTreeMap, BTreeSet};
use std::io::BufReader;
use std::path::Path;

use fesknee::dynamics::LegGeometry;
use fesknee::model::moments::{MomentSet, SpringDamper};
use fesknee::record::{LINKS, Recorder};
use fesknee::sim::scene::Scene;
use fesknee::sim::{Backend, simulate};
use re_sdk::StoreKind;
use re_sdk::log::{Chunk, LogMsg};
use re_sdk_types::blueprint::archetypes::{TimePanelBlueprint, ViewBlueprint, ViewContents};
use re_sdk_types::blueprint::components::{QueryExpression, TimelineName, ViewClass, ViewOrigin};
use re_sdk_types::components::Name;

/// The chunks of one store kind in an `.rrd` file.
fn chunks(path: &Path, kind: StoreKind) -> Vec<Chunk> {
    let file = BufReader::new(std::fs::File::open(path).unwrap());
    re_log_encoding::DecoderApp::decode_lazy(file)
        .filter_map(|msg| match msg.unwrap() {
            LogMsg::ArrowMsg(store, arrow) if store.kind() == kind => {
                Some(Chunk::from_arrow_msg(&arrow).unwrap())
            }
            _ => None,
        })
        .collect()
}

/// Entity paths and the number of rows logged for each, decoded from an `.rrd` file.
fn entities(path: &Path) -> Vec<(String, usize)> {
    let mut rows = BTreeMap::new();
    for chunk in chunks(path, StoreKind::Recording) {
        *rows.entry(chunk.entity_path().to_string()).or_insert(0) += chunk.num_rows();
    }
    rows.into_iter().collect()
}

/// One view of a blueprint as the viewer reads it.
#[derive(Debug, Default, Clone, PartialEq)]
struct View {
    class: String,
    name: String,
    origin: String,
    contents: Vec<String>,
}

/// The timeline the blueprint opens on, and its views by name.
fn blueprint(path: &Path) -> (Option<String>, BTreeMap<String, View>) {
    let mut views: BTreeMap<String, View> = BTreeMap::new();
    let mut timeline = None;
    for chunk in chunks(path, StoreKind::Blueprint) {
        let entity = chunk.entity_path().to_string();
        if let Some(view) = entity.strip_suffix("/ViewContents") {
            let q = ViewContents::descriptor_query().component;
            views.entry(view.to_string()).or_default().contents = chunk
                .iter_component::<QueryExpression>(q)
                .flat_map(|b| {
                    b.iter()
                        .map(|q| q.0.as_str().to_string())
                        .collect::<Vec<_>>()
                })
                .collect();
        } else if entity.starts_with("/view/") {
            let v = views.entry(entity.clone()).or_default();
            for b in chunk
                .iter_component::<ViewClass>(ViewBlueprint::descriptor_class_identifier().component)
            {
                v.class = b[0].0.as_str().to_string();
            }
            for b in
                chunk.iter_component::<Name>(ViewBlueprint::descriptor_display_name().component)
            {
                v.name = b[0].0.as_str().to_string();
            }
            for b in chunk
                .iter_component::<ViewOrigin>(ViewBlueprint::descriptor_space_origin().component)
            {
                v.origin = b[0].0.as_str().to_string();
            }
        } else if entity == "/time_panel" {
            for b in chunk
                .iter_component::<TimelineName>(TimePanelBlueprint::descriptor_timeline().component)
            {
                timeline = Some(b[0].0.as_str().to_string());
            }
        }
    }
    let by_name = views.into_values().map(|v| (v.name.clone(), v)).collect();
    (timeline, by_name)
}

/// A fit's two convergence plots on the `generation` timeline: the best and, apart, the
/// population's mean.
fn assert_convergence_views(views: &BTreeMap<String, View>) {
    let best = "Convergence: best MSE (deg²)";
    assert_view(views, best, "TimeSeries", &["/fit/best_mse"]);
    let mean = "Population mean MSE (deg²)";
    assert_view(views, mean, "TimeSeries", &["/fit/mean_mse"]);
}

/// The view named `name`, of class `class`, showing exactly `contents`.
fn assert_view(views: &BTreeMap<String, View>, name: &str, class: &str, contents: &[&str]) {
    let v = views
        .get(name)
        .unwrap_or_else(|| panic!("no view {name:?} in {:?}", views.keys()));
    assert_eq!(v.class, class, "{name}");
    let mut got = v.contents.clone();
    got.sort();
    let mut want: Vec<String> = contents.iter().map(|s| s.to_string()).collect();
    want.sort();
    assert_eq!(got, want, "{name}");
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
    let mut rec = Recorder::create(&path).unwrap();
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
    // A pendulum was never stimulated: no pulsewidth series, no pulsewidth plot.
    assert!(!names.contains("/knee/pulsewidth_us"), "{names:?}");
    let (timeline, views) = blueprint(&path);
    assert_eq!(timeline.as_deref(), Some("sim_time"));
    assert_eq!(views.len(), 4, "{views:?}");
    assert_eq!(views["Leg"].class, "3D");
    assert_eq!(views["Leg"].origin, "/leg");
    assert_view(
        &views,
        "Knee angle (deg)",
        "TimeSeries",
        &["/knee/angle_deg"],
    );
    assert_view(
        &views,
        "Knee velocity (deg/s)",
        "TimeSeries",
        &["/knee/velocity_deg_s"],
    );
    assert_view(&views, "Knee moments (Nm)", "TimeSeries", &["/moments/**"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_fit_recording_opens_on_its_convergence_with_the_membership_functions_as_lines() {
    use fesknee::identify::TrialSeries;
    use fesknee::model::Generation;
    use fesknee::model::moments::fuzzy::{MfShape, PassiveModel};
    let history: Vec<Generation> = (0..5)
        .map(|g| Generation {
            generation: g,
            evaluations: 10 * (g + 1),
            best: Some(10.0 / (g + 1) as f64),
            mean: Some(20.0 / (g + 1) as f64),
            worst: Some(40.0),
            best_ever: Some(10.0 / (g + 1) as f64),
            front_size: None,
            hypervolume: None,
        })
        .collect();
    let measured = TrialSeries {
        time_s: (0..50).map(|i| i as f64 * 0.05).collect(),
        angle_deg: (0..50).map(|i| 70.0 - i as f64).collect(),
    };
    let simulated: Vec<f64> = measured.angle_deg.iter().map(|a| a + 0.5).collect();
    let passive = PassiveModel::regular(MfShape::Tri, 1.0 / 90.0, 1.0 / 400.0, 10.0, 0.5);
    let dir = std::env::temp_dir().join(format!("fesknee-record-fit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("fit.rrd");
    fesknee::apps::recordings::stage1_fit(&path, &history, &measured, &simulated, &passive)
        .unwrap();

    let (timeline, views) = blueprint(&path);
    assert_eq!(timeline.as_deref(), Some("generation"));
    // One application per file, so each recording opened beside others keeps its layout.
    let file = BufReader::new(std::fs::File::open(&path).unwrap());
    let apps: BTreeSet<String> = re_log_encoding::DecoderApp::decode_lazy(file)
        .filter_map(|m| match m.unwrap() {
            LogMsg::ArrowMsg(store, _) => Some(store.application_id().to_string()),
            _ => None,
        })
        .collect();
    assert_eq!(apps, BTreeSet::from(["fesknee-fit".to_string()]));
    assert_convergence_views(&views);
    // Measured and simulated angle in one plot.
    assert_view(
        &views,
        "Knee angle (deg)",
        "TimeSeries",
        &["/fit/measured_deg", "/fit/simulated_deg"],
    );
    for var in ["angle", "velocity", "moment"] {
        let v = &views[&format!("Membership functions: {var} (normalised)")];
        assert_eq!(
            (v.class.as_str(), v.origin.as_str()),
            ("2D", &*format!("/fit/mf/{var}"))
        );
    }
    assert_eq!(views["Passive moment (normalised, 001 Fig. 9)"].class, "3D");
    assert_eq!(views.len(), 7, "{:?}", views.keys());
    // The membership functions are five lines of one static entity per variable, on no
    // timeline (the first version put them on a fake `mf_x` timeline).
    let recording = chunks(&path, StoreKind::Recording);
    let mf: Vec<&Chunk> = recording
        .iter()
        .filter(|c| c.entity_path().to_string() == "/fit/mf/angle")
        .collect();
    assert_eq!(mf.len(), 1);
    assert!(mf[0].is_static());
    use re_sdk_types::archetypes::LineStrips2D;
    use re_sdk_types::components::LineStrip2D;
    let strips: Vec<usize> = mf[0]
        .iter_component::<LineStrip2D>(LineStrips2D::descriptor_strips().component)
        .map(|b| b.len())
        .collect();
    assert_eq!(strips, vec![5]);
    assert!(
        recording
            .iter()
            .all(|c| !c.timelines().keys().any(|t| t.as_str() == "mf_x"))
    );
    // The convergence is on the generation timeline: one row per generation.
    let best: usize = recording
        .iter()
        .filter(|c| c.entity_path().to_string() == "/fit/best_mse")
        .map(|c| c.num_rows())
        .sum();
    assert_eq!(best, 5);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_control_recording_holds_the_angles_pulsewidth_activation_and_leg() {
    use fesknee::control::{self, OnlineGoniometer, Pid, PidGains, Task};
    let truth =
        fesknee::model::subject::Subject::load(Path::new("scenes/subjects/s1-truth.toml")).unwrap();
    let leg = fesknee::engine::LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    let mut plant = control::truth_plant(&truth, &leg, fesknee::sim::truth::STEPPING).unwrap();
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
    fesknee::apps::recordings::control_run(&path, &run, Some(&LegGeometry::of(&truth))).unwrap();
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
    let (timeline, views) = blueprint(&path);
    assert_eq!(timeline.as_deref(), Some("sim_time"));
    assert_view(
        &views,
        "Knee angle (deg)",
        "TimeSeries",
        &[
            "/control/reference_deg",
            "/control/measured_deg",
            "/control/true_deg",
        ],
    );
    assert_view(
        &views,
        "Pulsewidth (µs)",
        "TimeSeries",
        &["/control/pulsewidth_us"],
    );
    assert_view(&views, "Activation", "TimeSeries", &["/control/activation"]);
    assert_eq!(views["Leg"].origin, "/leg");
    assert_eq!(views.len(), 4, "{:?}", views.keys());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_limb_recording_holds_every_body_its_boxes_and_every_joint() {
    let scene =
        fesknee::sim::limb_scene::LimbScene::load(Path::new("scenes/harness.toml")).unwrap();
    let traj = scene.run().unwrap();
    let dir = std::env::temp_dir().join(format!("fesknee-record-limb-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("harness.rrd");
    let mut rec = Recorder::create(&path).unwrap();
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
    let (timeline, views) = blueprint(&path);
    assert_eq!(timeline.as_deref(), Some("sim_time"));
    assert_eq!(views["Leg"].origin, "/body");
    assert_view(&views, "Joint angles (deg)", "TimeSeries", &["/joints/**"]);
    assert_eq!(views.len(), 2, "{:?}", views.keys());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_stage2_fit_recording_shows_the_front_the_slices_and_the_trial_in_its_own_tab() {
    let (problem, result) = crate::stage2::small_moga_fit();
    let dir = std::env::temp_dir().join(format!("fesknee-record-fit2-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("fit-active.rrd");
    fesknee::apps::recordings::stage2_fit(&path, &problem, &result).unwrap();
    let (timeline, views) = blueprint(&path);
    assert_eq!(timeline.as_deref(), Some("generation"));
    assert_convergence_views(&views);
    let front = &views["Pareto front: MSE (right) vs Σ weights (up), normalised"];
    assert_eq!(
        (front.class.as_str(), front.origin.as_str()),
        ("2D", "/fit/pareto_front")
    );
    // The papers' static model: its first input is the pulsewidth.
    for var in ["pulsewidth", "angle", "velocity", "moment"] {
        let v = &views[&format!("Membership functions: {var} (normalised)")];
        assert_eq!(v.origin, format!("/fit/mf/{var}"));
    }
    let slices: Vec<&View> = views
        .values()
        .filter(|v| v.origin.starts_with("/fit/active_surface/"))
        .collect();
    assert_eq!(slices.len(), 3);
    assert!(slices.iter().all(|v| v.class == "3D"));
    // The trial tab: measured over simulated, the pulsewidth, the leg; no activation plot
    // for the static model.
    assert_view(
        &views,
        "Knee angle (deg)",
        "TimeSeries",
        &["/knee/angle_deg", "/fit/measured_deg"],
    );
    assert_view(
        &views,
        "Pulsewidth (µs)",
        "TimeSeries",
        &["/knee/pulsewidth_us"],
    );
    assert_eq!(views["Leg"].origin, "/leg");
    assert!(!views.contains_key("Activation"));
    assert_eq!(views.len(), 15, "{:?}", views.keys());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_session_recording_holds_every_trial_measured_and_predicted_and_the_fitness() {
    use fesknee::model::Generation;
    use fesknee::record::SessionTrace;
    let history: Vec<Generation> = (0..3)
        .map(|g| Generation {
            generation: g,
            evaluations: 10 * (g + 1),
            best: Some(3.0 - g as f64),
            best_ever: Some(3.0 - g as f64),
            mean: Some(4.0 - g as f64),
            worst: Some(5.0),
            front_size: None,
            hypervolume: None,
        })
        .collect();
    let time_s = [0.0, 0.5, 1.0, 1.5];
    let traces = [
        SessionTrace {
            name: "recruitment",
            start_s: 60.0,
            time_s: &time_s,
            measured_deg: &[1.0, 2.0, 3.0, 4.0],
            predicted_deg: &[1.1, 2.1, 3.1, 4.1],
        },
        SessionTrace {
            name: "later",
            start_s: 600.0,
            time_s: &time_s[..3],
            measured_deg: &[5.0, 6.0, 7.0],
            predicted_deg: &[5.2, 6.2, 7.2],
        },
    ];
    let fitness = [[60.0, 1.0], [61.0, 0.95], [600.0, 0.97]];
    let dir = std::env::temp_dir().join(format!("fesknee-record-session-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("session.rrd");
    let mut rec = Recorder::create(&path).unwrap();
    rec.session_fit(&history, &traces, &fitness).unwrap();
    rec.finish().unwrap();
    let found = entities(&path);
    for (series, n) in [
        ("/session/recruitment/measured_deg", 4),
        ("/session/recruitment/predicted_deg", 4),
        ("/session/later/measured_deg", 3),
        ("/session/later/predicted_deg", 3),
        ("/session/fitness", 3),
        ("/fit/best_mse", 3),
    ] {
        let rows = found.iter().find(|(e, _)| e == series).map(|(_, n)| *n);
        assert_eq!(rows, Some(n), "{series} in {found:?}");
    }
    let (_, views) = blueprint(&path);
    assert_view(
        &views,
        "Knee angle (deg)",
        "TimeSeries",
        &[
            "/session/recruitment/measured_deg",
            "/session/recruitment/predicted_deg",
            "/session/later/measured_deg",
            "/session/later/predicted_deg",
        ],
    );
    assert_view(&views, "Activation", "TimeSeries", &["/session/fitness"]);
    std::fs::remove_dir_all(&dir).ok();
}
