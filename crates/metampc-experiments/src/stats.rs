//! Summary statistics of a sample.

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

/// The [`MeanStd`] of `values`.
pub fn mean_std(values: &[f64]) -> MeanStd {
    MeanStd::of(values)
}
