//! The same seeds give the same numbers on any thread count: an experiment table computed on
//! one thread and on two is bitwise identical, meta-training included, with the networks in
//! `f64` and in `f32`.

use metampc::adapt::{AdapterConfig, UpdateSchedule};
use metampc::experiments::dataset::{CollectionConfig, collect_robot};
use metampc::experiments::metatrain::{MetaTrainingConfig, meta_train};
use metampc::experiments::progress::Quiet;
use metampc::experiments::robots::{self, ControllerChoice, RobotExperimentConfig};
use metampc::experiments::systems::CartPoleRobot;
use metampc::nn::{Dtype, TaskSplit};
use metampc::sim::tasks::{TaskSampling, cartpole_tasks};

fn run_on(threads: usize, cache: &std::path::Path, network_dtype: Dtype) -> (Vec<u64>, String) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let tasks: Vec<_> = cartpole_tasks(TaskSampling::Grid).into_iter().take(4).collect();
        let data = collect_robot(
            &CartPoleRobot,
            &tasks,
            &CollectionConfig {
                episodes_per_task: 1,
                duration: 4.0,
                seed: 3,
                noise_std: vec![],
                end_beyond: None,
                mpc: Default::default(),
            },
            &Quiet,
        )
        .unwrap();
        let meta = MetaTrainingConfig {
            layer_sizes: vec![5, 64, 64, 64, 2],
            inner_lr: 1e-3,
            outer_lr: 1e-3,
            iterations: 50,
            k: 10,
            tasks_per_batch: 3,
            inner_steps: 1,
            second_order: true,
            seed: 1,
            split: TaskSplit::Random,
            network_dtype,
        };
        let dir = cache.join(format!("threads-{threads}-{network_dtype}"));
        let trained = meta_train("determinism", &data, &meta, &dir, &Quiet).unwrap();
        let config = RobotExperimentConfig {
            trials: 4,
            first_seed: 1,
            duration: 3.0,
            controllers: ControllerChoice::paper(),
            adaptation: AdapterConfig {
                schedule: UpdateSchedule::Period(0.2),
                epochs: 5,
                batch_size: 10,
                ..AdapterConfig::default()
            },
            noise_std: vec![0.001; 4],
            success_norm: 0.05,
            settle_threshold: 0.05,
            record_dir: None,
            mpc: Default::default(),
            nominal_fallback: true,
            protocol: Default::default(),
            scale_stage_costs: false,
            physics_substeps: 5,
            gravity: metampc::dynamics::GRAVITY,
            plant: "rapier".into(),
            initial_iterate: None,
            carry_weights: Default::default(),
            stabilize_time: Default::default(),
            keep_trajectories: false,
            network_dtype,
        };
        let r = robots::run(&CartPoleRobot, &config, &trained.mlp, &Quiet).unwrap();
        let mut bits: Vec<u64> = trained.mlp.params().iter().map(|v| v.to_bits()).collect();
        for c in &r.controllers {
            for s in &c.example_states {
                bits.extend(s.iter().map(|v| v.to_bits()));
            }
            bits.extend(c.error_curve_mean.iter().map(|v| v.to_bits()));
        }
        (
            bits,
            serde_json::to_string(
                &r.controllers.iter().map(|c| (c.success_rate, c.time_to_stabilize.mean)).collect::<Vec<_>>(),
            )
            .unwrap(),
        )
    })
}

#[test]
fn one_and_two_threads_give_the_same_bits() {
    let cache =
        std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("determinism-{}", std::process::id()));
    let (a, ta) = run_on(1, &cache, Dtype::Float64);
    let (b, tb) = run_on(2, &cache, Dtype::Float64);
    assert_eq!(ta, tb);
    assert!(a == b, "results differ between 1 and 2 threads");
    let _ = std::fs::remove_dir_all(&cache);
}

/// The same with `f32` networks: meta-trained, fine-tuned and run in `f32`, bitwise the same on
/// one thread and on two, and not the `f64` run's numbers (the `f32` path really ran).
#[test]
fn f32_networks_give_the_same_bits_on_one_and_two_threads() {
    let cache =
        std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("determinism-f32-{}", std::process::id()));
    let (a, ta) = run_on(1, &cache, Dtype::Float32);
    let (b, tb) = run_on(2, &cache, Dtype::Float32);
    assert_eq!(ta, tb);
    assert!(a == b, "f32 results differ between 1 and 2 threads");
    // The weights (the first values) are f32 numbers widened, and not the f64 training's.
    let p = 5 * 64 + 64 + 2 * (64 * 64 + 64) + 64 * 2 + 2;
    assert!(a[..p].iter().all(|&bits| f64::from(f64::from_bits(bits) as f32) == f64::from_bits(bits)));
    let (double, _) = run_on(2, &cache, Dtype::Float64);
    assert_ne!(a[..p], double[..p]);
    let _ = std::fs::remove_dir_all(&cache);
}
