//! The protocol options of the experiments: the authors' tracking protocol (stabilization start
//! distribution, zero velocity references, zero input reference), the tracking tasks and their
//! data, and crashes held to the end of the run.

use metampc::adapt::Variant;
use metampc::experiments::closed_loop::{ControllerSpec, build_controller, run_episode};
use metampc::experiments::dataset::{CollectionConfig, CollectionTask, collect_robot_tasks};
use metampc::experiments::paper::tracking_tasks;
use metampc::experiments::progress::Quiet;
use metampc::experiments::robots::TrialProtocol;
use metampc::experiments::systems::{QuadrotorRobot, QuadrotorTask, Robot, circle_reference};
use metampc::mpc::RtiSettings;
use metampc::sim::PlantSettings;
use metampc::sim::tasks::{InitialStateDistribution, Trial};

fn nominal_spec() -> ControllerSpec<'static> {
    ControllerSpec {
        variant: Variant::Nominal,
        meta_init: None,
        network_seed: 0,
        adapter: Default::default(),
        rti: RtiSettings::default(),
        scale_stage_costs: false,
        gravity: metampc::dynamics::GRAVITY,
    }
}

#[test]
fn the_authors_tracking_references_have_zero_velocities_and_thrust() {
    let robot = QuadrotorRobot { task: QuadrotorTask::Track };
    let protocol = TrialProtocol::authors_tracking();
    let mut plant = robot.plant(&robot.true_params(), PlantSettings::default()).unwrap();
    let mut controller = build_controller(&robot, &nominal_spec(), 0.02).unwrap();
    let x0 = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
    let steps = 3;
    let log = run_episode(&robot, &protocol, &mut controller, plant.as_mut(), &x0, steps as f64 * 0.02, None).unwrap();
    // The MPC's references are those of the last step, t = 0.04 s: the circle's positions at
    // zero velocity, and zero thrust.
    let solver = controller.solver();
    let t_last = (steps - 1) as f64 * 0.02;
    let mut circle = [0.0; 6];
    for (k, stage) in solver.state_reference().chunks(6).enumerate() {
        circle_reference(t_last + k as f64 * 0.05, &mut circle);
        let expected = [circle[0], 0.0, circle[2], 0.0, circle[4], 0.0];
        assert_eq!(stage, &expected, "stage {k}");
    }
    assert!(solver.input_reference().iter().all(|&u| u == 0.0));
    // The error is still measured against the robot's own reference (the circle, velocities
    // and all, but only x and z enter it).
    let mut r0 = [0.0; 6];
    circle_reference(0.0, &mut r0);
    assert_eq!(log.references[0], r0.to_vec());
}

#[test]
fn the_default_protocol_tracks_the_circle_with_its_velocities() {
    let robot = QuadrotorRobot { task: QuadrotorTask::Track };
    let mut plant = robot.plant(&robot.true_params(), PlantSettings::default()).unwrap();
    let mut controller = build_controller(&robot, &nominal_spec(), 0.02).unwrap();
    let x0 = [0.5, 0.0, 1.0, 0.0, 0.0, 0.0];
    run_episode(&robot, &TrialProtocol::default(), &mut controller, plant.as_mut(), &x0, 0.02, None).unwrap();
    let mut circle = [0.0; 6];
    circle_reference(0.05, &mut circle);
    assert_eq!(&controller.solver().state_reference()[6..12], &circle);
    assert!(circle[1] != 0.0 || circle[3] != 0.0, "the circle moves");
    let hover = robot.input_reference();
    assert!(controller.solver().input_reference().chunks(2).all(|u| u == hover.as_slice()));
}

#[test]
fn the_authors_tracking_trials_start_from_the_stabilization_distribution() {
    let robot = QuadrotorRobot { task: QuadrotorTask::Track };
    let stabilization = InitialStateDistribution::quadrotor_stabilization();
    let authors = TrialProtocol::authors_tracking().distribution(&robot);
    assert_eq!((authors.lower.clone(), authors.upper.clone()), (stabilization.lower.clone(), stabilization.upper));
    let own = TrialProtocol::default().distribution(&robot);
    assert_eq!(own, InitialStateDistribution::quadrotor_tracking());
    assert_ne!(Trial::new(31).initial_state(&authors), Trial::new(31).initial_state(&own));
}

#[test]
fn the_tracking_tasks_are_the_authors_grid_times_four_targets() {
    let tasks = tracking_tasks();
    assert_eq!(tasks.len(), 200);
    let nominal = metampc::dynamics::QuadrotorParams::nominal();
    assert_eq!(tasks[0].params, nominal.scaled(0.75, 0.75));
    assert_eq!(tasks[199].params, nominal.scaled(2.0, 2.0));
    let targets: Vec<[f64; 2]> = tasks[..4].iter().map(|t| t.target.as_ref().map(|x| [x[0], x[2]]).unwrap()).collect();
    assert_eq!(targets, vec![[1.0, 1.0], [0.0, 1.5], [-1.0, 1.0], [0.0, 0.5]]);
    // The inertia ratio varies over 5 values inside each mass ratio.
    assert_eq!(tasks[4].params, nominal.scaled(0.75, 1.0625));
}

#[test]
fn data_flown_to_a_target_go_there() {
    let robot = QuadrotorRobot { task: QuadrotorTask::Stabilize };
    let params = metampc::dynamics::QuadrotorParams::nominal();
    let tasks = [
        CollectionTask { params, target: Some(vec![1.0, 0.0, 1.5, 0.0, 0.0, 0.0]) },
        CollectionTask { params, target: None },
    ];
    let config = CollectionConfig {
        episodes_per_task: 1,
        duration: 4.0,
        seed: 3,
        noise_std: Vec::new(),
        end_beyond: None,
        mpc: Default::default(),
    };
    let d = collect_robot_tasks(&robot, &tasks, &config, &Quiet).unwrap();
    assert!(d.tasks[0].description.contains("target") && !d.tasks[1].description.contains("target"));
    // The last sample's position: near (1, 1.5) with the target, near (0, 1) without.
    let last = |t: usize| {
        let x = &d.tasks[t].inputs;
        let row = &x[x.len() - 8..];
        (row[0], row[2])
    };
    let (x, z) = last(0);
    assert!((x - 1.0).abs() < 0.15 && (z - 1.5).abs() < 0.15, "{x}, {z}");
    let (x, z) = last(1);
    assert!(x.abs() < 0.15 && (z - 1.0).abs() < 0.15, "{x}, {z}");
}

#[test]
fn a_data_episode_ends_where_its_state_leaves_the_band() {
    use metampc::experiments::dataset::StateLimit;
    let robot = QuadrotorRobot { task: QuadrotorTask::Stabilize };
    let params = metampc::dynamics::QuadrotorParams::nominal();
    // Flying to x = 1.5 from |x| <= 1: the band |x| <= 1.2 ends each episode on the way.
    let tasks = [CollectionTask { params, target: Some(vec![1.5, 0.0, 1.0, 0.0, 0.0, 0.0]) }];
    let config = |end_beyond| CollectionConfig {
        episodes_per_task: 2,
        duration: 4.0,
        seed: 1,
        noise_std: Vec::new(),
        end_beyond,
        mpc: Default::default(),
    };
    let full = collect_robot_tasks(&robot, &tasks, &config(None), &Quiet).unwrap();
    let band = StateLimit { index: 0, limit: 1.2, keep_crossing_step: false };
    let cut = collect_robot_tasks(&robot, &tasks, &config(Some(band)), &Quiet).unwrap();
    let (n_full, n_cut) = (full.samples(0), cut.samples(0));
    assert_eq!(n_full, 2 * 200, "two 4-s episodes at 50 Hz, every step a sample");
    assert!(n_cut < n_full / 2, "{n_cut} of {n_full}");
    // No kept sample's next state is beyond the band, so every kept state is within it too.
    assert!(cut.tasks[0].inputs.chunks(8).all(|row| row[0].abs() <= 1.2));
    assert!(full.tasks[0].inputs.chunks(8).any(|row| row[0] > 1.2));
    // Keeping the crossing step adds one sample to each episode (both cross on the way), whose
    // state is still within the band; the other samples are those of `cut`, in order.
    let band = StateLimit { keep_crossing_step: true, ..band };
    let kept = collect_robot_tasks(&robot, &tasks, &config(Some(band)), &Quiet).unwrap();
    assert_eq!(kept.samples(0), n_cut + 2, "one more sample per crossing episode");
    assert!(kept.tasks[0].inputs.chunks(8).all(|row| row[0].abs() <= 1.2));
    let mut cut_rows = cut.tasks[0].inputs.chunks(8).peekable();
    let extra = kept.tasks[0].inputs.chunks(8).filter(|row| cut_rows.next_if_eq(row).is_none()).count();
    assert_eq!((extra, cut_rows.next()), (2, None), "cut's samples, in order, and two more");
    let fallen = StateLimit { index: 2, limit: std::f64::consts::FRAC_PI_2, keep_crossing_step: false };
    assert_eq!(StateLimit::fallen_pole(), fallen);
}

/// The experiments' `gravity` (the authors' PyBullet scene uses 9.8) reaches the plant, whose
/// vertical acceleration in the log gives it back, the nominal model, and the hover input
/// reference; 9.81 is the default.
#[test]
fn gravity_reaches_the_plant_the_model_and_the_reference() {
    use metampc::dynamics::{GRAVITY, QuadrotorParams};
    use metampc::experiments::paper::PaperConfig;
    use metampc::experiments::robots::{ControllerChoice, RobotExperimentConfig, run_trial};
    let robot = QuadrotorRobot { task: QuadrotorTask::Stabilize };
    let base = PaperConfig::default().quadrotor_stabilization;
    assert_eq!(base.gravity, GRAVITY);
    let mass = robot.true_params().mass;
    let unused_init = metampc::nn::Mlp::new(&robot.mlp_sizes(), metampc::nn::Activation::Relu, 0).unwrap();
    for gravity in [GRAVITY, 6.0] {
        let spec = ControllerSpec { gravity, ..nominal_spec() };
        let controller = build_controller(&robot, &spec, 0.02).unwrap();
        assert_eq!(controller.solver().dynamics().nominal().params().gravity, gravity);
        let hover = 0.5 * QuadrotorParams::nominal().mass * gravity;
        assert_eq!(robot.input_reference_with_gravity(gravity), vec![hover; 2]);

        let config = RobotExperimentConfig { gravity, duration: 3.0, ..base.clone() };
        let choice = ControllerChoice { variant: Variant::Nominal, every_step: false };
        let (log, _) = run_trial(&robot, &config, choice, 1, &unused_init).unwrap();
        // Over each control period the thrust is held: a_z = cos(th) (u1 + u2) / m - g.
        let dt = log.control_period;
        let mut estimates: Vec<f64> = (0..log.inputs.len())
            .map(|k| {
                let (x, next, u) = (&log.states[k], &log.states[k + 1], &log.inputs[k]);
                let theta = 0.5 * (x[4] + next[4]);
                theta.cos() * (u[0] + u[1]) / mass - (next[3] - x[3]) / dt
            })
            .collect();
        estimates.sort_by(f64::total_cmp);
        let median = estimates[estimates.len() / 2];
        assert!((median - gravity).abs() < 0.01 * gravity, "g = {gravity}: the log says {median}");
    }
}
