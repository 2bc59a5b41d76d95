//! The authors' preset and the options it brings: trials from given initial states, weights
//! carried across trials (both modes, the same on any thread count), the authors' time to
//! stabilize, acados' first iterate, the data collected by the experiments' MPC, and the replay
//! of recorded trials.

use metampc::adapt::{AdapterConfig, LabelPairing, UpdateSchedule, Variant};
use metampc::experiments::dataset::CollectionMpc;
use metampc::experiments::paper::{PRESETS, PaperConfig, TrackingInit};
use metampc::experiments::progress::Quiet;
use metampc::experiments::robots::{
    self, CarryWeights, ControllerChoice, InitialStates, RecordedTrial, RobotExperimentConfig, StabilizeTime,
};
use metampc::experiments::systems::{CartPoleRobot, Robot};
use metampc::mpc::{InitialPlan, WarmStart};
use metampc::nn::{Activation, Mlp};

/// A short cart-pole experiment: `trials` trials of 1.2 s with updates every 0.2 s.
fn short(trials: usize) -> RobotExperimentConfig {
    let mut c = PaperConfig::default().cartpole;
    c.trials = trials;
    c.duration = 1.2;
    c.adaptation = AdapterConfig { schedule: UpdateSchedule::Period(0.2), epochs: 5, ..c.adaptation };
    c
}

fn init() -> Mlp {
    Mlp::new(&CartPoleRobot.mlp_sizes(), Activation::Relu, 7).unwrap()
}

fn bits(r: &robots::RobotExperimentResult) -> Vec<Vec<u64>> {
    r.controllers
        .iter()
        .map(|c| {
            c.trials
                .iter()
                .flat_map(|t| t.trajectory.as_ref().unwrap().iter().flatten().flatten().map(|v| v.to_bits()))
                .collect()
        })
        .collect()
}

#[test]
fn the_authors_preset_sets_their_choices_together() {
    let a = PaperConfig::authors();
    for r in [&a.cartpole, &a.quadrotor_stabilization, &a.quadrotor_tracking] {
        assert!(r.scale_stage_costs);
        assert_eq!((r.mpc.warm_start, r.mpc.initial_plan), (WarmStart::Keep, InitialPlan::Guess));
        assert_eq!((r.physics_substeps, r.gravity), (1, 9.8));
        assert_eq!(r.adaptation.label_pairing, LabelPairing::PostStep);
        assert_eq!(r.stabilize_time, StabilizeTime::Authors);
        assert_eq!(r.carry_weights, CarryWeights::Off);
        assert!(r.protocol.input_reference.as_ref().unwrap().iter().all(|&u| u == 0.0));
    }
    for r in [&a.quadrotor_stabilization, &a.quadrotor_tracking] {
        assert!(r.adaptation.aligned_to_period);
        assert_eq!(r.initial_iterate, Some(vec![0.0, 0.0, 0.75, 0.0, 0.0, 0.0]));
    }
    assert!(!a.quadrotor_tracking.protocol.velocity_references);
    assert_eq!((a.tracking_init, a.quadrotor_tracking_data.duration), (TrackingInit::Own, 15.0));
    // The data are collected by the experiments' MPC and plant, and the cache keys differ.
    assert_eq!(a.cartpole_data.mpc, CollectionMpc::of(&a.cartpole));
    assert_eq!(a.quadrotor_data.mpc, CollectionMpc::of(&a.quadrotor_stabilization));
    assert_eq!(a.quadrotor_tracking_data.mpc.gravity, 9.8);
    let d = PaperConfig::default();
    assert_ne!(serde_json::to_string(&a.cartpole_data).unwrap(), serde_json::to_string(&d.cartpole_data).unwrap());
    assert_eq!(d.cartpole_data.mpc, CollectionMpc::of(&d.cartpole), "the default's data MPC is its experiments'");
    // "as run" differs in the carried weights only.
    let mut as_run = PaperConfig::authors_as_run();
    assert_eq!(as_run.cartpole.carry_weights, CarryWeights::UntilFirstUpdate);
    as_run.robot_experiments_mut().into_iter().for_each(|r| r.carry_weights = CarryWeights::Off);
    assert_eq!(as_run, a);
    // Every preset round-trips through JSON; an unknown one is refused by name.
    for name in PRESETS {
        let c = PaperConfig::preset(name).unwrap();
        let back: PaperConfig = serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c, "{name}");
    }
    let err = PaperConfig::preset("paper").unwrap_err().to_string();
    assert!(err.contains("authors_as_run"), "{err}");
}

#[test]
fn carry_weights_reads_a_flag_or_a_mode() {
    let read = |s: &str| serde_json::from_str::<CarryWeights>(s);
    assert_eq!(read("false").unwrap(), CarryWeights::Off);
    assert_eq!(read("true").unwrap(), CarryWeights::Full);
    assert_eq!(read("\"until_first_update\"").unwrap(), CarryWeights::UntilFirstUpdate);
    assert_eq!(read("\"full\"").unwrap(), CarryWeights::Full);
    assert!(read("\"sometimes\"").unwrap_err().to_string().contains("until_first_update"));
    // Configs written before the option read as off.
    let mut json: serde_json::Value = serde_json::to_value(PaperConfig::default().cartpole).unwrap();
    json.as_object_mut().unwrap().remove("carry_weights");
    let c: RobotExperimentConfig = serde_json::from_value(json).unwrap();
    assert_eq!(c.carry_weights, CarryWeights::Off);
}

#[test]
fn trials_start_from_given_states_and_bad_lists_are_refused() {
    let mut c = short(2);
    c.controllers = vec![ControllerChoice { variant: Variant::Nominal, every_step: false }];
    c.keep_trajectories = true;
    let states = vec![vec![0.3, 0.0, 0.1, 0.0], vec![-1.0, 0.05, -0.15, 0.02]];
    c.protocol.initial_states = Some(InitialStates::List { states: states.clone() });
    let r = robots::run(&CartPoleRobot, &c, &init(), &Quiet).unwrap();
    for (t, x0) in r.controllers[0].trials.iter().zip(&states) {
        assert_eq!(&t.trajectory.as_ref().unwrap()[0][0], x0);
    }
    // The JSON form is {"states": [...]}; a box stays [lower, upper].
    let json = serde_json::to_value(&c.protocol).unwrap();
    assert_eq!(json["initial_states"]["states"][1][0], -1.0);
    let boxed: robots::TrialProtocol = serde_json::from_str(
        r#"{"initial_states": [[0, 0, 0, 0], [1, 1, 1, 1]], "velocity_references": true, "input_reference": null}"#,
    )
    .unwrap();
    assert!(matches!(boxed.initial_states, Some(InitialStates::Box(_))));
    let refused = |states: Vec<Vec<f64>>, what: &str| {
        let mut bad = c.clone();
        bad.protocol.initial_states = Some(InitialStates::List { states });
        let err = robots::run(&CartPoleRobot, &bad, &init(), &Quiet).unwrap_err().to_string();
        assert!(err.contains(what), "{err}");
    };
    refused(vec![vec![0.0; 4]], "1 states given for 2 trials");
    refused(vec![vec![0.0; 4], vec![0.0; 3]], "state 1 has 3 components (expected 4");
    refused(vec![vec![0.0; 4], vec![0.0, f64::NAN, 0.0, 0.0]], "state 1");
    let mut bad = c.clone();
    bad.initial_iterate = Some(vec![0.0; 4]);
    let err = robots::run(&CartPoleRobot, &bad, &init(), &Quiet).unwrap_err().to_string();
    assert!(err.contains("initial_plan"), "{err}");
}

/// Carried trials depend on their predecessors, so they run in sequence; the result is the
/// same on one and two threads, and differs from fresh trials after the first.
#[test]
fn carried_weights_run_in_sequence_the_same_on_any_thread_count() {
    let run = |carry: CarryWeights, threads: usize| {
        let mut c = short(3);
        c.controllers = ControllerChoice::paper();
        c.carry_weights = carry;
        c.keep_trajectories = true;
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| robots::run(&CartPoleRobot, &c, &init(), &Quiet).unwrap())
    };
    let fresh = bits(&run(CarryWeights::Off, 2));
    for carry in [CarryWeights::Full, CarryWeights::UntilFirstUpdate] {
        let (one, two) = (run(carry, 1), run(carry, 2));
        assert_eq!(bits(&one), bits(&two), "{carry:?}");
        let carried = bits(&one);
        // The nominal controller has nothing to carry.
        assert_eq!(carried[0], fresh[0]);
        for c in 1..3 {
            let per_trial = carried[c].len() / 3;
            assert_eq!(carried[c][..per_trial], fresh[c][..per_trial], "{carry:?}: the first trial is fresh");
            assert_ne!(carried[c][per_trial..], fresh[c][per_trial..], "{carry:?}: later trials carry");
        }
    }
}

/// Replaying our own noise-free trials gives back our inputs, our updates, and our plant's
/// next states: the replay is the closed loop with the record in the plant's place.
#[test]
fn a_replay_of_our_own_trials_reproduces_them() {
    let mut c = short(2);
    c.controllers = vec![ControllerChoice { variant: Variant::Mlp, every_step: false }];
    c.keep_trajectories = true;
    for carry in [CarryWeights::Off, CarryWeights::UntilFirstUpdate] {
        c.carry_weights = carry;
        let r = robots::run(&CartPoleRobot, &c, &init(), &Quiet).unwrap();
        let records: Vec<RecordedTrial> = r.controllers[0]
            .trials
            .iter()
            .map(|t| {
                let [states, inputs] = t.trajectory.clone().unwrap();
                RecordedTrial { states, inputs }
            })
            .collect();
        let choice = ControllerChoice { variant: Variant::Mlp, every_step: false };
        let logs = robots::replay(&CartPoleRobot, &c, choice, &init(), &records).unwrap();
        for (i, (log, rec)) in logs.iter().zip(&records).enumerate() {
            assert_eq!(log.inputs, rec.inputs, "{carry:?} trial {i}: the same inputs at the same states");
            let accepted = log.updates.iter().filter(|(_, o)| o == "accepted").count();
            assert_eq!(accepted as u64, r.controllers[0].trials[i].adaptation.unwrap().accepted);
            for (k, next) in log.plant_next.iter().enumerate() {
                for (a, b) in next.iter().zip(&rec.states[k + 1]) {
                    assert!(
                        (a - b).abs() < 1e-9 * (1.0 + b.abs()),
                        "trial {i} step {k}: {next:?} vs {:?}",
                        rec.states[k + 1]
                    );
                }
            }
        }
    }
    let bad = vec![RecordedTrial { states: vec![vec![0.0; 4]; 3], inputs: vec![vec![0.0]] }];
    let err = robots::replay(
        &CartPoleRobot,
        &c,
        ControllerChoice { variant: Variant::Mlp, every_step: false },
        &init(),
        &bad,
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("K + 1"), "{err}");
}
