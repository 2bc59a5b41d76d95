//! Issue 20's target: the cart-pole with stage costs x dt (acados' cost scaling), nominal MPC,
//! 100 trials of the paper's protocol, gives no fallback step (it gave 65 before the structured
//! QP path was fixed; every QP has input boxes only, so each is feasible). Release mode: about
//! 50,000 control steps.

use metampc::adapt::Variant;
use metampc::experiments::paper::PaperConfig;
use metampc::experiments::robots::{ControllerChoice, run_trial};
use metampc::experiments::systems::{CartPoleRobot, Robot};
use metampc::nn::{Activation, Mlp};

#[test]
#[cfg_attr(debug_assertions, ignore = "50,000 MPC steps: run in release mode")]
fn the_scaled_cartpole_never_falls_back() {
    let mut config = PaperConfig::default().cartpole;
    config.scale_stage_costs = true;
    let unused = Mlp::new(&CartPoleRobot.mlp_sizes(), Activation::Relu, 0).unwrap();
    let choice = ControllerChoice { variant: Variant::Nominal, every_step: false };
    let (mut fallbacks, mut handed) = (0, 0);
    for seed in config.first_seed..config.first_seed + 100 {
        let (log, _) = run_trial(&CartPoleRobot, &config, choice, seed, &unused).unwrap();
        fallbacks += log.fallback_steps;
        handed += log.structured_failures.values().sum::<usize>();
        assert_eq!(log.fallback_steps, log.fallback_reasons.values().sum::<usize>());
    }
    println!("100 trials: {fallbacks} fallback steps, {handed} QPs handed to Clarabel");
    assert_eq!(fallbacks, 0);
}
