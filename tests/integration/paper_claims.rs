//! The paper's claims on a few trials of each experiment (reduced meta-training), with the
//! deviation our reproduction shows documented where it is.

use crate::common;

use metampc::experiments::paper::{self};
use metampc::experiments::progress::Quiet;
use metampc::experiments::robots::{self, ControllerResult, RobotExperimentResult};
use metampc::experiments::systems::{CartPoleRobot, QuadrotorRobot, QuadrotorTask};
use metampc::experiments::vanderpol;

fn get<'a>(r: &'a RobotExperimentResult, name: &str) -> &'a ControllerResult {
    r.controllers.iter().find(|c| c.controller == name).unwrap()
}

/// Both quadrotor experiments of `config` with its (cached) stabilization init.
fn quadrotor_experiments(config: &paper::PaperConfig) -> (RobotExperimentResult, RobotExperimentResult) {
    let (meta, _) = paper::quadrotor_init(config, &common::cache_dir(), &Quiet).unwrap();
    let stab =
        robots::run(&QuadrotorRobot { task: QuadrotorTask::Stabilize }, &config.quadrotor_stabilization, &meta, &Quiet)
            .unwrap();
    let track =
        robots::run(&QuadrotorRobot { task: QuadrotorTask::Track }, &config.quadrotor_tracking, &meta, &Quiet).unwrap();
    (stab, track)
}

#[test]
fn van_der_pol_meta_mlp_predicts_best() {
    let config = common::reduced();
    let (meta, _) = paper::vanderpol_init(&config, &common::cache_dir(), &Quiet).unwrap();
    let r = vanderpol::run(&config.vdp, &meta).unwrap();
    let rmse: Vec<f64> = r.variants.iter().map(|v| v.rmse.mean).collect();
    println!("Van der Pol RMSE nominal/mlp/meta: {rmse:?}");
    assert!(rmse[2] < rmse[1] && rmse[1] < rmse[0], "{rmse:?}");
}

#[test]
fn cartpole_meta_mlp_stabilizes_most_and_fastest() {
    let config = common::reduced();
    let (meta, _) = paper::cartpole_init(&config, &common::cache_dir(), &Quiet).unwrap();
    let r = robots::run(&CartPoleRobot, &config.cartpole, &meta, &Quiet).unwrap();
    let (n, m, mm) = (get(&r, "nominal"), get(&r, "mlp"), get(&r, "meta_mlp"));
    println!(
        "cart-pole success nominal/mlp/meta: {:.2} {:.2} {:.2}, times mlp {:?} meta {:?}",
        n.success_rate, m.success_rate, mm.success_rate, m.time_to_stabilize, mm.time_to_stabilize
    );
    assert!(mm.success_rate >= m.success_rate && m.success_rate > n.success_rate);
    assert!(mm.time_to_stabilize.mean < m.time_to_stabilize.mean);
}

/// The online-adapted MLP removes the nominal MPC's steady-state z error and beats it on the
/// x-z error in both quadrotor tasks. The MetaMLP needs the paper's meta-training for its
/// claims (the next test): a tenth of the iterations, as here, leaves it behind the MLP
/// (stabilization 0.063 m against 0.044 m on seeds 31-36), so its errors are only printed.
#[test]
fn quadrotor_mlp_beats_the_nominal_mpc() {
    let config = common::reduced();
    let (stab, track) = quadrotor_experiments(&config);
    for r in [&stab, &track] {
        let e = |name| get(r, name).mean_position_error.mean;
        println!(
            "{}: mean x-z error nominal {:.4}, mlp {:.4}, meta_mlp {:.4}",
            r.system,
            e("nominal"),
            e("mlp"),
            e("meta_mlp")
        );
        assert!(e("mlp") < e("nominal"), "{}", r.system);
    }
    let z = |name| get(&stab, name).steady_z_error.mean;
    assert!(z("nominal") > 0.02, "the nominal MPC keeps a steady-state z error: {}", z("nominal"));
    assert!(z("mlp") < 0.005, "{}", z("mlp"));
}

/// The method's claim on the quadrotor, with the meta-training of `scripts/main.sh` (the
/// authors' settings: 100 tasks x 3 episodes, 30 000 iterations; about a minute here) and the
/// experiments' full 20 trials: in stabilization the MetaMLP beats the MLP, which beats the
/// nominal MPC, with no crash, and it wins by adapting faster after its first update (the
/// error after the first second), as in the authors' result files. In tracking it beats the
/// nominal MPC but not the MLP (README, "Results"; docs/decisions.md, "The tracking
/// experiment"): that comparison is printed, and this test fails once it changes, so the
/// README can be updated.
#[test]
fn quadrotor_meta_mlp_stabilizes_best_with_the_papers_meta_training() {
    let config = paper::PaperConfig::default();
    let (stab, track) = quadrotor_experiments(&config);
    for r in [&stab, &track] {
        for c in &r.controllers {
            println!(
                "{} {}: mean x-z error {:.4} (median {:.4}), after 1 s {:.4}, crashes {}",
                r.system,
                c.controller,
                c.mean_position_error.mean,
                c.median_position_error,
                c.late_error.mean,
                c.crashes
            );
            assert_eq!(c.crashes, 0, "{} {} crashed", r.system, c.controller);
        }
    }
    let e = |r: &RobotExperimentResult, name| get(r, name).mean_position_error.mean;
    let late = |r: &RobotExperimentResult, name| get(r, name).late_error.mean;
    assert!(
        e(&stab, "meta_mlp") < e(&stab, "mlp") && e(&stab, "mlp") < e(&stab, "nominal"),
        "stabilization: MetaMLP {:.4} < MLP {:.4} < nominal {:.4}",
        e(&stab, "meta_mlp"),
        e(&stab, "mlp"),
        e(&stab, "nominal")
    );
    assert!(late(&stab, "meta_mlp") < late(&stab, "mlp"), "the MetaMLP adapts faster after its first update");
    assert!(e(&track, "meta_mlp") < e(&track, "nominal"), "tracking: the MetaMLP beats the nominal MPC");
    assert!(
        e(&track, "meta_mlp") > e(&track, "mlp"),
        "tracking: the MetaMLP now beats the MLP ({:.4} < {:.4}): the claim holds, update the README",
        e(&track, "meta_mlp"),
        e(&track, "mlp")
    );
}
