//! A step's report carries the residuals of the QP iterate it took, as the backend that solved
//! it measured them: within the tolerance for a solved step on every form, none for a fallback.

use metampc_mpc::{QpFailure, QpForm, QpSettings, RtiSettings, SolverStatus};
use metampc_testing::*;

#[test]
fn a_solved_step_reports_residuals_within_its_tolerance_on_every_form() {
    let tolerance = QpSettings::real_time().tolerance;
    for form in [QpForm::Riccati, QpForm::Sparse, QpForm::Condensed] {
        let mut solver = cartpole_solver(RtiSettings { qp_form: form, ..RtiSettings::default() });
        let (x, mut u) = ([0.3, 0.0, 0.4, 0.0], [0.0]);
        solver.initialize(&x, &u).unwrap();
        for _ in 0..3 {
            solver.prepare().unwrap();
            let report = solver.feedback(&x, &mut u).unwrap();
            assert_eq!(report.status, SolverStatus::Solved, "{form:?}");
            assert_eq!(report.qp_form, form);
            let r = report.qp_residuals.unwrap_or_else(|| panic!("{form:?}: no residuals"));
            for (what, value) in [("primal", r.primal), ("dual", r.dual), ("gap", r.gap)] {
                assert!(value.is_finite() && (0.0..=tolerance).contains(&value), "{form:?} {what} = {value:e}");
            }
        }
    }
}

#[test]
fn a_fallback_reports_no_residuals() {
    let mut solver = cartpole_solver(RtiSettings::default());
    let (x, mut u) = ([0.3, 0.0, 0.4, 0.0], [0.0]);
    solver.initialize(&x, &u).unwrap();
    // No prepare() since the last feedback: there is no QP to solve.
    solver.prepare().unwrap();
    solver.feedback(&x, &mut u).unwrap();
    let report = solver.feedback(&x, &mut u).unwrap();
    assert_eq!(report.status, SolverStatus::Fallback(QpFailure::NotPrepared));
    assert_eq!(report.qp_residuals, None);
}
