//! The paper's claims look their controllers up by variant: a claim about a controller that was
//! not run is reported as failed, with what is missing, instead of being dropped.

use metampc::adapt::Variant;
use metampc::experiments::paper::{self, PaperConfig};
use metampc::experiments::progress::Quiet;
use metampc::experiments::robots::{self, ControllerChoice};
use metampc::experiments::systems::{CartPoleRobot, QuadrotorRobot, QuadrotorTask};
use metampc::experiments::vanderpol;
use metampc::nn::{Activation, Mlp};

fn only(variants: &[Variant]) -> Vec<ControllerChoice> {
    variants.iter().map(|&variant| ControllerChoice { variant, every_step: false }).collect()
}

#[test]
fn a_claim_about_a_controller_that_did_not_run_fails() {
    let c = PaperConfig::default();
    let mut vdp = c.vdp.clone();
    (vdp.trials, vdp.duration) = (1, 2.0);
    let v = vanderpol::run(&vdp, &Mlp::new(&[2, 64, 64, 1], Activation::Relu, 0).unwrap()).unwrap();
    let short = |mut e: robots::RobotExperimentConfig, variants: &[Variant]| {
        (e.trials, e.duration, e.controllers) = (1, 0.2, only(variants));
        e
    };
    let quad_init = Mlp::new(&[8, 64, 64, 64, 3], Activation::Relu, 0).unwrap();
    let cart = short(c.cartpole.clone(), &[Variant::Nominal, Variant::Mlp]);
    let cart = robots::run(&CartPoleRobot, &cart, &Mlp::new(&[5, 64, 64, 64, 2], Activation::Relu, 0).unwrap(), &Quiet);
    let stab = short(c.quadrotor_stabilization.clone(), &Variant::ALL);
    let stab = robots::run(&QuadrotorRobot { task: QuadrotorTask::Stabilize }, &stab, &quad_init, &Quiet).unwrap();
    let track = short(c.quadrotor_tracking.clone(), &[Variant::Nominal]);
    let track = robots::run(&QuadrotorRobot { task: QuadrotorTask::Track }, &track, &quad_init, &Quiet).unwrap();
    let claims = paper::claims(&v, &cart.unwrap(), &stab, &track);
    assert_eq!(claims.len(), 6, "every claim is reported: {claims:#?}");
    let claim = |text: &str| claims.iter().find(|c| c.claim.contains(text)).unwrap();
    for text in ["cart-pole success", "cart-pole: MetaMLP stabilizes faster"] {
        let c = claim(text);
        assert!(!c.holds && c.detail == "not run: meta_mlp", "{c:?}");
    }
    let c = claim("quadrotor tracking");
    assert!(!c.holds && c.detail == "not run: mlp, meta_mlp", "{c:?}");
    // The stabilization claims had every controller: judged on their numbers.
    let c = claim("quadrotor stabilization: mean x-z error");
    assert!(c.detail.ends_with(" m"), "{c:?}");
}
