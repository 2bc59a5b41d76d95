//! The paper's optimal control problems (docs/protocol.md, "Experiments"): the cart-pole's and
//! the quadrotor's (stabilization and tracking share it), as built problems and as builders to
//! add state boxes or change a setting.

use metampc_dynamics::QuadrotorParams;
use metampc_mpc::{Ocp, OcpBuilder, Result};

/// The paper's cart-pole problem: 20 shooting intervals of 0.05 s, `Q = diag(5, 0.1, 5, 0.1)` on
/// every stage and at the end, `R = 0.1`, `|F| <= 10 N`.
pub fn paper_cartpole() -> Result<Ocp> {
    paper_cartpole_builder().build()
}

/// The builder of [`paper_cartpole`], to add state boxes or change a setting.
pub fn paper_cartpole_builder() -> OcpBuilder {
    Ocp::builder(4, 1)
        .horizon(20)
        .dt(0.05)
        .state_weight_diag(&[5.0, 0.1, 5.0, 0.1])
        .input_weight_diag(&[0.1])
        .input_bounds(&[-10.0], &[10.0])
}

/// The paper's quadrotor problem (stabilization and tracking share it): 20 shooting intervals
/// of 0.05 s, `Q = diag(5, 0.1, 5, 0.1, 0.1, 0.1)` on every stage and at the end,
/// `R = diag(0.1, 0.1)`, each thrust within the limits of `params`.
pub fn paper_quadrotor(params: &QuadrotorParams) -> Result<Ocp> {
    paper_quadrotor_builder(params).build()
}

/// The builder of [`paper_quadrotor`], to add state boxes or change a setting.
pub fn paper_quadrotor_builder(params: &QuadrotorParams) -> OcpBuilder {
    Ocp::builder(6, 2)
        .horizon(20)
        .dt(0.05)
        .state_weight_diag(&[5.0, 0.1, 5.0, 0.1, 0.1, 0.1])
        .input_weight_diag(&[0.1, 0.1])
        .input_bounds(&[params.thrust_min; 2], &[params.thrust_max; 2])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The test suites below this crate pose these problems through `metampc-testing`, which
    /// cannot depend on this crate: its copies must stay the paper's.
    #[test]
    fn the_test_doubles_are_the_papers_problems() {
        assert_eq!(metampc_testing::cartpole_ocp(), paper_cartpole().unwrap());
        for params in [QuadrotorParams::default(), QuadrotorParams::nominal()] {
            assert_eq!(metampc_testing::quadrotor_ocp(&params), paper_quadrotor(&params).unwrap());
        }
    }
}
