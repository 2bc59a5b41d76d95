//! The Riccati interior-point method gives the same bits on every instruction set this CPU has:
//! the quadrotor's closed loop (nominal model, 200 steps) run with each path forced in turn.
//! (One test in its own binary: forcing a path is process-wide.)

use metampc_core::simd::{SimdPath, force_path};
use metampc_mpc::{QpForm, RtiSettings};
use metampc_testing::*;

fn closed_loop_bits() -> Vec<u64> {
    let mut solver = quadrotor_solver(RtiSettings::default());
    assert_eq!(solver.qp_form(), QpForm::Riccati);
    let params = metampc_dynamics::QuadrotorParams::default();
    let hover = params.hover_thrust();
    let x0 = [0.8, 0.05, 0.6, -0.05, 0.15, 0.0];
    solver.initialize(&x0, &[hover, hover]).unwrap();
    let mut plant = Simulator::new(metampc_dynamics::Quadrotor::new(params).unwrap(), &x0);
    let mut u = [0.0; 2];
    let mut bits = Vec::new();
    for _ in 0..200 {
        let report = solver.step(&plant.x.clone(), &mut u).unwrap();
        assert!(report.status.is_solved(), "{report:?}");
        plant.step(&u, 0.02);
        bits.extend(u.iter().chain(solver.predicted_states()).map(|v| v.to_bits()));
    }
    assert_eq!(solver.structured_fallbacks(), 0);
    bits
}

#[test]
fn every_path_gives_the_baseline_bits() {
    force_path(Some(SimdPath::Baseline)).unwrap();
    let reference = closed_loop_bits();
    for path in SimdPath::ALL.into_iter().filter(|p| p.is_available()) {
        force_path(Some(path)).unwrap();
        let bits = closed_loop_bits();
        let first = bits.iter().zip(&reference).position(|(a, b)| a != b);
        assert_eq!(first, None, "{path}: first differing value at {first:?}");
    }
    force_path(None).unwrap();
}
