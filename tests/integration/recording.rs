//! Closed-loop runs recorded to MCAP: every channel is there and decodes, with its schema; a run
//! that stops early on an error still leaves a complete, readable file.

use std::collections::BTreeMap;

use metampc::adapt::{AdapterConfig, UpdateSchedule, Variant};
use metampc::experiments::closed_loop::{ControllerSpec, build_controller, run_episode};
use metampc::experiments::robots::TrialProtocol;
use metampc::experiments::systems::{QuadrotorRobot, QuadrotorTask, Robot};
use metampc::mpc::RtiSettings;
use metampc::record::{Recorder, TOPICS, read_recording, read_summary};
use metampc::sim::PlantSettings;

fn spec() -> ControllerSpec<'static> {
    ControllerSpec {
        variant: Variant::Mlp,
        meta_init: None,
        network_seed: 3,
        adapter: AdapterConfig {
            schedule: UpdateSchedule::Period(0.2),
            epochs: 5,
            batch_size: 10,
            ..AdapterConfig::default()
        },
        rti: RtiSettings::default(),
        scale_stage_costs: false,
        gravity: metampc::dynamics::GRAVITY,
    }
}

#[test]
fn a_recording_holds_every_channel() {
    let robot = QuadrotorRobot { task: QuadrotorTask::Track };
    let path = std::env::temp_dir().join(format!("metampc-recording-{}.mcap", std::process::id()));
    let settings = PlantSettings { noise_std: vec![1e-3; 6], noise_seed: 5, ..PlantSettings::default() };
    let mut plant = robot.plant(&robot.true_params(), settings).unwrap();
    let mut controller = build_controller(&robot, &spec(), 0.02).unwrap();
    let mut recorder = Recorder::create(&path, &BTreeMap::from([("test".to_string(), "yes".to_string())])).unwrap();
    let x0 = [0.5, 0.0, 1.0, 0.2, 0.0, 0.0];
    let log =
        run_episode(&robot, &TrialProtocol::default(), &mut controller, plant.as_mut(), &x0, 2.0, Some(&mut recorder))
            .unwrap();
    recorder.finish().unwrap();
    let messages = read_recording(&path).unwrap();
    let summary = read_summary(&path).unwrap().expect("a finished file has a summary");
    assert_eq!(summary.channels.len(), TOPICS.len());
    for (topic, schema) in TOPICS {
        let on: Vec<_> = messages.iter().filter(|m| m.topic == topic).collect();
        assert!(!on.is_empty(), "no message on {topic}");
        assert!(on.iter().all(|m| m.schema == schema), "{topic} schema");
        let steps = log.inputs.len();
        if topic != "/adaptation" {
            assert_eq!(on.len(), steps, "{topic}: one message per step");
        }
        let first = &on[0].value;
        match topic {
            "/plant/state" => assert_eq!(first["x"].as_array().unwrap().len(), 6),
            "/plant/measurement" => {
                let (x, y) = (
                    &on[10].value["x"],
                    &messages.iter().filter(|m| m.topic == "/plant/state").nth(10).unwrap().value["x"],
                );
                assert_ne!(x, y, "measurements carry noise");
            }
            "/control" => assert_eq!(first["u"].as_array().unwrap().len(), 2),
            "/reference" => assert_eq!(first["states"].as_array().unwrap().len(), 21),
            "/mpc/prediction" => {
                assert_eq!(first["states"].as_array().unwrap().len(), 21);
                assert_eq!(first["inputs"].as_array().unwrap().len(), 20);
            }
            "/mpc/status" => {
                assert_eq!(first["status"], "solved");
                assert!(first["qp_iterations"].as_u64().unwrap() > 0);
                assert!(first["total_us"].as_f64().unwrap() > 0.0);
            }
            _ => {
                let updates: Vec<_> = on.iter().filter(|m| m.value["outcome"].is_string()).collect();
                assert!(!updates.is_empty(), "adaptation events with losses");
                let u = &updates[0].value;
                assert_eq!(u["samples"], 10);
                assert!(u["loss_after"].as_f64().unwrap() <= u["loss_before"].as_f64().unwrap() * 2.0);
            }
        }
        let times: Vec<u64> = on.iter().map(|m| m.log_time).collect();
        assert!(times.windows(2).all(|w| w[0] <= w[1]), "{topic}: time-ordered");
    }
    let _ = std::fs::remove_file(&path);
}

#[test]
fn a_run_that_stops_early_still_leaves_a_complete_file() {
    let robot = QuadrotorRobot { task: QuadrotorTask::Stabilize };
    let path = std::env::temp_dir().join(format!("metampc-recording-early-{}.mcap", std::process::id()));
    {
        let mut plant = robot.plant(&robot.true_params(), PlantSettings::default()).unwrap();
        let mut controller = build_controller(&robot, &spec(), 0.02).unwrap();
        let mut recorder = Recorder::create(&path, &BTreeMap::new()).unwrap();
        run_episode(
            &robot,
            &TrialProtocol::default(),
            &mut controller,
            plant.as_mut(),
            &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            0.5,
            Some(&mut recorder),
        )
        .unwrap();
        // The run fails: an initial state with a NaN is an error...
        let err = run_episode(
            &robot,
            &TrialProtocol::default(),
            &mut controller,
            plant.as_mut(),
            &[f64::NAN; 6],
            0.5,
            Some(&mut recorder),
        );
        assert!(err.is_err());
        // ...and the recorder is dropped without `finish`.
    }
    let summary = read_summary(&path).unwrap().expect("the drop guard wrote the summary");
    assert_eq!(summary.channels.len(), TOPICS.len());
    let messages = read_recording(&path).unwrap();
    assert_eq!(messages.iter().filter(|m| m.topic == "/control").count(), 25);
    // Panicking mid-run unwinds through the drop guard too.
    let panicking = path.with_extension("panic.mcap");
    let p2 = panicking.clone();
    let result = std::thread::spawn(move || {
        let mut recorder = Recorder::create(&p2, &BTreeMap::new()).unwrap();
        recorder.control(0.0, &[1.0], false).unwrap();
        panic!("the run crashed");
    })
    .join();
    assert!(result.is_err());
    assert!(read_summary(&panicking).unwrap().is_some());
    assert_eq!(read_recording(&panicking).unwrap().len(), 1);
    let _ = std::fs::remove_file(&path);
    let _ = std::fs::remove_file(&panicking);
}
