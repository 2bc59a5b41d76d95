//! The paper's claims, checked on the results of the four experiments.

use metampc_adapt::Variant;
use serde::Serialize;

use crate::robots::{ControllerChoice, ControllerResult, RobotExperimentResult};
use crate::vanderpol::VanDerPolResult;

/// One of the paper's claims, checked.
#[derive(Clone, Debug, Serialize)]
pub struct Claim {
    /// What is claimed.
    pub claim: String,
    /// Whether our run shows it.
    pub holds: bool,
    /// The numbers behind it.
    pub detail: String,
}

/// The paper's three controllers (periodic updates) of one experiment, looked up by variant, or
/// the variants that are missing.
fn paper_controllers(r: &RobotExperimentResult) -> std::result::Result<[&ControllerResult; 3], String> {
    let find = |v: Variant| {
        r.controllers.iter().find(|c| c.controller == ControllerChoice { variant: v, every_step: false }.label())
    };
    match Variant::ALL.map(find) {
        [Some(n), Some(m), Some(mm)] => Ok([n, m, mm]),
        found => {
            let missing: Vec<&str> =
                Variant::ALL.iter().zip(found).filter(|(_, f)| f.is_none()).map(|(v, _)| v.name()).collect();
            Err(format!("not run: {}", missing.join(", ")))
        }
    }
}

/// A claim over the three controllers of `r`; a controller that was not run fails it.
fn claim_over(
    claims: &mut Vec<Claim>,
    claim: String,
    r: &RobotExperimentResult,
    check: impl Fn([&ControllerResult; 3]) -> (bool, String),
) {
    let (holds, detail) = match paper_controllers(r) {
        Ok(c) => check(c),
        Err(missing) => (false, missing),
    };
    claims.push(Claim { claim, holds, detail });
}

/// The paper's claims, checked on our results (docs/protocol.md). A claim about a controller
/// that was not run fails.
pub fn claims(
    vdp: &VanDerPolResult,
    cart: &RobotExperimentResult,
    stab: &RobotExperimentResult,
    track: &RobotExperimentResult,
) -> Vec<Claim> {
    let mut out = Vec::new();
    let rmse = |v: Variant| vdp.variants.iter().find(|r| r.variant == v).map(|r| r.rmse.mean);
    let (holds, detail) = match Variant::ALL.map(rmse) {
        [Some(n), Some(m), Some(mm)] => (mm < m && m < n, format!("{mm:.4} < {m:.4} < {n:.4}")),
        _ => (false, "not run: a Van der Pol model".into()),
    };
    out.push(Claim { claim: "Van der Pol RMSE: MetaMLP < MLP < nominal".into(), holds, detail });
    claim_over(&mut out, "cart-pole success: MetaMLP >= MLP > nominal".into(), cart, |[n, m, mm]| {
        (
            mm.success_rate >= m.success_rate && m.success_rate > n.success_rate,
            format!(
                "{:.0} % >= {:.0} % > {:.0} %",
                100.0 * mm.success_rate,
                100.0 * m.success_rate,
                100.0 * n.success_rate
            ),
        )
    });
    claim_over(&mut out, "cart-pole: MetaMLP stabilizes faster than MLP".into(), cart, |[_, m, mm]| {
        (
            mm.time_to_stabilize.mean < m.time_to_stabilize.mean,
            format!("{:.2} s < {:.2} s", mm.time_to_stabilize.mean, m.time_to_stabilize.mean),
        )
    });
    for (name, r) in [("stabilization", stab), ("tracking", track)] {
        let claim = format!("quadrotor {name}: mean x-z error MetaMLP < MLP < nominal");
        claim_over(&mut out, claim, r, |[n, m, mm]| {
            let e = |c: &ControllerResult| c.mean_position_error.mean;
            (e(mm) < e(m) && e(m) < e(n), format!("{:.4} < {:.4} < {:.4} m", e(mm), e(m), e(n)))
        });
    }
    let claim = "quadrotor stabilization: the nominal MPC keeps a steady-state z error (MetaMLP removes it)";
    claim_over(&mut out, claim.into(), stab, |[n, m, mm]| {
        (
            n.steady_z_error.mean > 5.0 * mm.steady_z_error.mean && n.steady_z_error.mean > 0.01,
            format!(
                "nominal {:.4} m vs MetaMLP {:.4} m (MLP {:.4} m) over the last 2 s",
                n.steady_z_error.mean, mm.steady_z_error.mean, m.steady_z_error.mean
            ),
        )
    });
    out
}
