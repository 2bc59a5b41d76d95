//! What the study reports: its results ([`PaperResults`]), the paper's reference numbers, and
//! the table of the two side by side.

use std::path::PathBuf;

use metampc_adapt::Variant;
use serde::Serialize;

use crate::claims::Claim;
use crate::config::PaperConfig;
use crate::metatrain::MetaTrainingOutcome;
use crate::robots::RobotExperimentResult;
pub use crate::stats::MeanStd;
use crate::vanderpol::VanDerPolResult;

/// How one meta-training went.
#[derive(Clone, Debug, Serialize)]
pub struct MetaSummary {
    /// Whether the data came from the cache.
    pub data_cached: bool,
    /// Samples in the dataset.
    pub samples: usize,
    /// Whether the weights came from the cache.
    pub weights_cached: bool,
    /// Where they are.
    pub path: PathBuf,
    /// Training time (0 if cached).
    pub seconds: f64,
    /// Final mean post-adaptation query loss (NaN if cached).
    pub final_meta_loss: f64,
}

impl MetaSummary {
    /// The summary of a meta-training on `samples` samples (`data_cached`: from the cache).
    pub(crate) fn new(samples: usize, data_cached: bool, m: &MetaTrainingOutcome) -> Self {
        Self {
            data_cached,
            samples,
            weights_cached: m.cached,
            path: m.path.clone(),
            seconds: m.seconds,
            final_meta_loss: m.final_meta_loss,
        }
    }
}

/// Everything the study produced.
#[derive(Clone, Debug, Serialize)]
pub struct PaperResults {
    /// Settings used.
    pub config: PaperConfig,
    /// Meta-training of each system.
    pub meta: Vec<(String, MetaSummary)>,
    /// Experiment 1.
    pub vanderpol: VanDerPolResult,
    /// Experiment 2.
    pub cartpole: RobotExperimentResult,
    /// Experiment 3.
    pub quadrotor_stabilization: RobotExperimentResult,
    /// Experiment 4.
    pub quadrotor_tracking: RobotExperimentResult,
    /// The paper's claims.
    pub claims: Vec<Claim>,
    /// Wall time per phase (s).
    pub timings: Vec<(String, f64)>,
    /// Total wall time (s).
    pub total_seconds: f64,
}

/// What the paper reports (docs/protocol.md (experiments)), for the tables.
pub mod paper {
    /// Van der Pol RMSE (mean, std): nominal, MLP, MetaMLP.
    pub const VDP_RMSE: [(f64, f64); 3] = [(0.0963, 0.0772), (0.0495, 0.0245), (0.0377, 0.0144)];
    /// Cart-pole success rate (%): nominal, MLP (98-99), MetaMLP.
    pub const CARTPOLE_SUCCESS: [&str; 3] = ["0 %", "98-99 %", "100 %"];
    /// Cart-pole time to stabilize (s): MLP, MetaMLP.
    pub const CARTPOLE_TIME: [&str; 3] = ["-", "3.72 +- 1.36", "2.55 +- 0.49"];
    /// Quadrotor stabilization mean x-z error (m).
    pub const QUAD_STABILIZE: [f64; 3] = [0.073, 0.050, 0.038];
    /// Quadrotor stabilization settling, in words.
    pub const QUAD_SETTLING: [&str; 3] = ["steady z error", "over 6 s", "within 4 s"];
    /// Quadrotor tracking mean x-z error (m).
    pub const QUAD_TRACK: [f64; 3] = [0.067, 0.042, 0.033];
}

/// The table beside the paper's numbers.
pub fn table(r: &PaperResults) -> String {
    let mut s = String::new();
    let line = |s: &mut String, text: String| {
        s.push_str(&text);
        s.push('\n');
    };
    line(
        &mut s,
        "metampc reproduction of \"Fast Online Adaptive Neural MPC via Meta-Learning\" (paper in brackets)".into(),
    );
    line(&mut s, String::new());
    line(
        &mut s,
        format!(
            "1. Van der Pol prediction RMSE ({} trials x {} one-second segments)",
            r.config.vdp.trials,
            r.vanderpol.variants[0].segment_rmse.first().map_or(0, Vec::len)
        ),
    );
    for (i, v) in r.vanderpol.variants.iter().enumerate() {
        let (pm, ps) = paper::VDP_RMSE[i];
        line(&mut s, format!("   {:<24} {:<20} [{pm:.4} +- {ps:.4}]", v.variant, v.rmse.display(4)));
    }
    line(&mut s, String::new());
    line(
        &mut s,
        format!("2. Cart-pole stabilization ({} trials, {} s)", r.config.cartpole.trials, r.config.cartpole.duration),
    );
    line(
        &mut s,
        format!(
            "   {:<24} {:>8}  {:<20} {}",
            "controller", "success", "time to stabilize (s)", "[paper success, time]"
        ),
    );
    for c in &r.cartpole.controllers {
        let i = paper_index(&c.controller);
        let reference =
            i.map_or(String::new(), |i| format!("[{}, {}]", paper::CARTPOLE_SUCCESS[i], paper::CARTPOLE_TIME[i]));
        line(
            &mut s,
            format!(
                "   {:<24} {:>7.0}%  {:<20} {reference}{}",
                c.controller,
                100.0 * c.success_rate,
                c.time_to_stabilize.display(2),
                c.acceptance.map_or(String::new(), |a| format!("  (updates accepted: {:.0} %)", 100.0 * a))
            ),
        );
    }
    for (title, res, refs, settle) in [
        ("3. Quadrotor stabilization", &r.quadrotor_stabilization, paper::QUAD_STABILIZE, true),
        ("4. Quadrotor circle tracking", &r.quadrotor_tracking, paper::QUAD_TRACK, false),
    ] {
        line(&mut s, String::new());
        line(&mut s, format!("{title} ({} trials, {} s)", res.config.trials, res.config.duration));
        if settle {
            line(
                &mut s,
                format!(
                    "   {:<24} {:<18} {:<16} {:<18} {}",
                    "controller", "mean x-z err (m)", "settled (s)", "steady z err (m)", "[paper err, settling]"
                ),
            );
        } else {
            line(&mut s, format!("   {:<24} {:<18} {}", "controller", "mean x-z err (m)", "[paper err]"));
        }
        for c in &res.controllers {
            let i = paper_index(&c.controller);
            if settle {
                let settled = format!("{} ({}/{})", c.settling_time.display(1), c.settled_trials, res.config.trials);
                let reference = i.map_or(String::new(), |i| format!("[{:.3}, {}]", refs[i], paper::QUAD_SETTLING[i]));
                line(
                    &mut s,
                    format!(
                        "   {:<24} {:<18} {:<16} {:<18} {reference}",
                        c.controller,
                        c.mean_position_error.display(4),
                        settled,
                        c.steady_z_error.display(4)
                    ),
                );
            } else {
                let reference = i.map_or(String::new(), |i| format!("[{:.3}]", refs[i]));
                line(&mut s, format!("   {:<24} {:<18} {reference}", c.controller, c.mean_position_error.display(4)));
            }
        }
        line(
            &mut s,
            format!(
                "   {:<24} {:<10} {:<8} {:<18} {:<18} {}",
                "  (same trials)", "median", "crashes", "first 1 s", "after 1 s", "updates accepted"
            ),
        );
        for c in &res.controllers {
            line(
                &mut s,
                format!(
                    "   {:<24} {:<10.4} {:<8} {:<18} {:<18} {}",
                    c.controller,
                    c.median_position_error,
                    c.crashes,
                    c.early_error.display(4),
                    c.late_error.display(4),
                    c.acceptance.map_or("-".to_string(), |a| format!("{:.0} %", 100.0 * a))
                ),
            );
        }
    }
    line(
        &mut s,
        "   (errors: means over every control instant; a crashed trial's error is held at its last value)".into(),
    );
    line(&mut s, String::new());
    line(&mut s, "Claims of the paper:".into());
    for c in &r.claims {
        line(&mut s, format!("   [{}] {} ({})", if c.holds { "holds" } else { "FAILS" }, c.claim, c.detail));
    }
    line(&mut s, String::new());
    line(&mut s, "Meta-training:".into());
    for (name, m) in &r.meta {
        let how = if m.weights_cached {
            "cached".to_string()
        } else {
            format!("trained in {:.1} s, final meta-loss {:.3e}", m.seconds, m.final_meta_loss)
        };
        line(
            &mut s,
            format!(
                "   {name:<10} {} samples{}; weights {how}",
                m.samples,
                if m.data_cached { " (cached)" } else { "" }
            ),
        );
    }
    line(&mut s, "Controller step time (mean, us):".into());
    for res in [&r.cartpole, &r.quadrotor_stabilization, &r.quadrotor_tracking] {
        let times: Vec<String> =
            res.controllers.iter().map(|c| format!("{} {:.0}", c.controller, c.mean_step_us)).collect();
        line(&mut s, format!("   {:<24} {}", res.system, times.join(", ")));
    }
    line(&mut s, format!("Total time: {:.1} s", r.total_seconds));
    s
}

/// Where a controller's numbers stand in the paper's tables (the periodic-update controllers).
fn paper_index(label: &str) -> Option<usize> {
    Variant::ALL.iter().position(|v| v.name() == label)
}
