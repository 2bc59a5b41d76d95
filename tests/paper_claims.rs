//! The paper's claims on a few trials of each experiment (reduced meta-training), with the
//! deviation our reproduction shows documented where it is.

mod common;

use metampc::experiments::paper::{self};
use metampc::experiments::progress::Quiet;
use metampc::experiments::robots::{self, ControllerResult, RobotExperimentResult};
use metampc::experiments::systems::{CartPoleRobot, QuadrotorRobot, QuadrotorTask};
use metampc::experiments::vanderpol;

fn get<'a>(r: &'a RobotExperimentResult, name: &str) -> &'a ControllerResult {
    r.controllers.iter().find(|c| c.controller == name).unwrap()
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
/// x-z error in both quadrotor tasks. The MetaMLP's claims are printed, not asserted: with the
/// full meta-training of `scripts/main.sh` it beats the MLP in stabilization but not in
/// tracking (README, "Results"), and the reduced meta-training here (a tenth of the
/// iterations) is not enough for either (stabilization 0.073 m against the MLP's 0.057 m).
#[test]
fn quadrotor_mlp_beats_the_nominal_mpc() {
    let config = common::reduced();
    let (meta, _) = paper::quadrotor_init(&config, &common::cache_dir(), &Quiet).unwrap();
    let stab =
        robots::run(&QuadrotorRobot { task: QuadrotorTask::Stabilize }, &config.quadrotor_stabilization, &meta, &Quiet)
            .unwrap();
    let track =
        robots::run(&QuadrotorRobot { task: QuadrotorTask::Track }, &config.quadrotor_tracking, &meta, &Quiet).unwrap();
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
