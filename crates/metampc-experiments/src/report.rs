//! Summary statistics and the paper's reference numbers.

use serde::Serialize;

/// Mean and (population) standard deviation of a sample, with its size.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct MeanStd {
    /// Mean (NaN for an empty sample).
    pub mean: f64,
    /// Standard deviation (NaN for an empty sample).
    pub std: f64,
    /// Sample size.
    pub count: usize,
}

impl MeanStd {
    /// The statistics of `values` (numpy's `mean` and `std`, `ddof = 0`).
    pub fn of(values: &[f64]) -> Self {
        if values.is_empty() {
            return Self { mean: f64::NAN, std: f64::NAN, count: 0 };
        }
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        Self { mean, std: var.sqrt(), count: values.len() }
    }
    /// `"0.0377 +- 0.0144"` with `digits` decimals.
    pub fn display(&self, digits: usize) -> String {
        if self.count == 0 {
            return "-".into();
        }
        format!("{:.*} +- {:.*}", digits, self.mean, digits, self.std)
    }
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
