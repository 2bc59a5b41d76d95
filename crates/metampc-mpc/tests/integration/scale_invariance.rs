//! Multiplying the objective by `c > 0` does not change the structured path's solution or its
//! iteration count (riccati.rs, "Start and scale"): on recorded cart-pole QPs, for `c` in
//! [1e-3, 1e3], the primal steps agree to 1e-8 and the iterations to +-1.

use metampc_mpc::{QpForm, QpSnapshot};
use proptest::prelude::*;

const FIXTURE: &str = include_str!("fixtures/cartpole_failed_qps.txt");

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]
    #[test]
    fn scaling_the_cost_leaves_the_solution(index in 0usize..9, log_c in -3.0f64..3.0) {
        let snapshot = &QpSnapshot::from_text(FIXTURE).unwrap()[index];
        let base = snapshot.solve(QpForm::Riccati).unwrap();
        prop_assert!(base.structured_failure.is_none());
        let mut scaled = snapshot.clone();
        scaled.scale_cost(10f64.powf(log_c)).unwrap();
        let other = scaled.solve(QpForm::Riccati).unwrap();
        prop_assert!(other.structured_failure.is_none(), "{:?}", other);
        prop_assert!(base.iterations.abs_diff(other.iterations) <= 1, "{} vs {}", base.iterations, other.iterations);
        let scale = base.dx.iter().chain(&base.du).fold(1.0f64, |a, v| a.max(v.abs()));
        for (p, q) in base.dx.iter().chain(&base.du).zip(other.dx.iter().chain(&other.du)) {
            prop_assert!((p - q).abs() <= 1e-8 * scale, "{p} vs {q}");
        }
    }
}
