//! QPs that the structured path failed on before issue 20, recorded from the cart-pole trials
//! with stage costs x dt (nominal and MLP, `examples/dump_failing_qps.rs`) and with unscaled
//! costs: input boxes only, so each is feasible. Each must now give a usable step that agrees
//! with Clarabel solved to 1e-12, at the recorded real-time settings and at the accurate ones.
//! QPs linearized along a plan that had blown up (`|A|` up to 1e21) are not here: no solver
//! solves those in double precision, and the solver retries them from a held plan
//! (`tests/integration/cartpole_scaled.rs` in the workspace root covers that).
//!
//! A second file holds the 7 QPs (of 50 000) that the nominal cart-pole MPC with unscaled costs
//! still handed to Clarabel after those fixes: the step stalled at `alpha ~ 1e-3` because no
//! step along the corrector stayed centred. A pure centring step now recovers them.

use metampc_mpc::{QpForm, QpSettings, QpSnapshot};

const FIXTURE: &str = include_str!("fixtures/cartpole_failed_qps.txt");
const STALLED: &str = include_str!("fixtures/cartpole_stalled_qps.txt");

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max)
}

#[test]
fn every_recorded_qp_agrees_with_clarabel() {
    let snapshots = QpSnapshot::from_text(FIXTURE).unwrap();
    assert_eq!(snapshots.len(), 18);
    let tight = QpSettings { tolerance: 1e-12, max_iterations: 200, ..QpSettings::accurate() };
    let (mut structured, mut worst_rt, mut worst_acc) = (0, 0.0f64, 0.0f64);
    for (i, s) in snapshots.iter().enumerate() {
        let reference = QpSnapshot { settings: tight, ..s.clone() }.solve(QpForm::Sparse).unwrap();
        assert!(reference.status.is_solved(), "{i}: Clarabel at 1e-12: {:?}", reference.status);
        let rt = s.solve(QpForm::Riccati).unwrap();
        assert!(rt.status.is_solved(), "{i}: {:?}", rt.status);
        structured += usize::from(rt.structured_failure.is_none());
        let d = max_diff(&rt.du, &reference.du);
        worst_rt = worst_rt.max(d);
        assert!(d <= 5e-3, "{i}: the real-time step's inputs are {d:e} N from Clarabel's");
        let acc = QpSnapshot { settings: QpSettings::accurate(), ..s.clone() }.solve(QpForm::Riccati).unwrap();
        assert!(acc.status.is_solved(), "{i}: accurate: {:?}", acc.status);
        let d = max_diff(&acc.du, &reference.du);
        worst_acc = worst_acc.max(d);
        assert!(d <= 1e-6, "{i}: the accurate step's inputs are {d:e} N from Clarabel's");
    }
    println!(
        "{structured} of {} solved by the structured path itself; inputs within {worst_rt:.1e} N (real time), {worst_acc:.1e} N (accurate)",
        snapshots.len()
    );
    // Before the centred start and the centrality safeguard it solved none of them, before the
    // centring step 11.
    assert_eq!(structured, snapshots.len(), "solved by the structured path itself");
}

#[test]
fn stalled_qps_are_solved_by_the_structured_path_itself() {
    let snapshots = QpSnapshot::from_text(STALLED).unwrap();
    assert_eq!(snapshots.len(), 7);
    let tight = QpSettings { tolerance: 1e-12, max_iterations: 200, ..QpSettings::accurate() };
    for (i, s) in snapshots.iter().enumerate() {
        let reference = QpSnapshot { settings: tight, ..s.clone() }.solve(QpForm::Sparse).unwrap();
        assert!(reference.status.is_solved(), "{i}: Clarabel at 1e-12: {:?}", reference.status);
        let rt = s.solve(QpForm::Riccati).unwrap();
        assert!(rt.status.is_solved(), "{i}: {:?}", rt.status);
        assert_eq!(rt.structured_failure, None, "{i}: handed to Clarabel");
        // They stalled for the whole budget of 50 before; now they converge in 10-21.
        assert!(rt.iterations <= 30, "{i}: {} iterations", rt.iterations);
        let d = max_diff(&rt.du, &reference.du);
        assert!(d <= 5e-3, "{i}: the real-time step's inputs are {d:e} N from Clarabel's");
        let acc = QpSnapshot { settings: QpSettings::accurate(), ..s.clone() }.solve(QpForm::Riccati).unwrap();
        assert_eq!(acc.structured_failure, None, "{i}: accurate: handed to Clarabel");
        let d = max_diff(&acc.du, &reference.du);
        assert!(d <= 1e-6, "{i}: the accurate step's inputs are {d:e} N from Clarabel's");
    }
}

#[test]
fn a_corrupted_fixture_is_refused() {
    let flipped = FIXTURE.replacen("dims 4.0 1.0 20.0", "dims 4.0 1.0 21.0", 1);
    assert_ne!(flipped, FIXTURE);
    let Err(err) = QpSnapshot::from_text(&flipped) else { panic!("a corrupted file was read") };
    assert!(err.to_string().contains("checksum"), "{err}");
    let round = QpSnapshot::to_text(&QpSnapshot::from_text(FIXTURE).unwrap()).unwrap();
    assert_eq!(round, FIXTURE, "the text form round-trips bit for bit");
}
