//! Regression losses, mean-reduced as torch's defaults.
//!
//! For predictions `y` and targets `t` with `n` entries in all, `d = y - t`:
//! - MSE: `L = (1/n) sum d^2`, `dL/dy = 2 d / n`, `d2L/dy2 = 2 / n` (the authors' code);
//! - L1: `L = (1/n) sum |d|`, `dL/dy = sign(d) / n` (`sign(0) = 0`, as torch), second derivative 0
//!   (the paper's choice);
//! - Huber with threshold `delta`: `0.5 d^2` for `|d| < delta`, `delta (|d| - delta/2)` beyond; its
//!   gradient is `d` clamped to `[-delta, delta]` and its second derivative the indicator of
//!   `|d| < delta` (torch's `HuberLoss`).

use crate::error::{NnError, Result, Shape, check_finite};
use metampc_core::{InvalidSetting, Real};

/// A mean-reduced regression loss.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Loss {
    /// Mean squared error.
    #[default]
    Mse,
    /// Mean absolute error.
    L1,
    /// Huber loss with threshold `delta` (torch's default is 1.0).
    Huber {
        /// Where the loss turns from quadratic to linear.
        delta: f64,
    },
}

impl Loss {
    /// The name used in files and in Python (`"mse"`, `"l1"`, `"huber"`).
    pub fn name(&self) -> &'static str {
        match self {
            Loss::Mse => "mse",
            Loss::L1 => "l1",
            Loss::Huber { .. } => "huber",
        }
    }

    /// Checks the loss's own setting (Huber's `delta` must be positive and finite).
    pub fn validate(&self) -> Result<()> {
        if let Loss::Huber { delta } = *self {
            if !(delta.is_finite() && delta > 0.0) {
                return Err(NnError::from(InvalidSetting::value(
                    "huber delta",
                    delta.to_string(),
                    "must be positive and finite",
                )));
            }
        }
        Ok(())
    }

    /// Unscaled value, first and second derivative of one entry's loss at difference `d`.
    #[inline]
    pub(crate) fn pointwise<T: Real>(&self, d: T) -> (T, T, T) {
        let (zero, one, two, half) = (T::ZERO, T::ONE, T::from_f64(2.0), T::from_f64(0.5));
        match *self {
            Loss::Mse => (d * d, two * d, two),
            Loss::L1 => {
                let sign = if d > zero {
                    one
                } else if d < zero {
                    -one
                } else {
                    zero
                };
                (d.abs(), sign, zero)
            }
            Loss::Huber { delta } => {
                let delta = T::from_f64(delta);
                let a = d.abs();
                let sign = if d < zero { -one } else { one };
                if a < delta { (half * d * d, d, one) } else { (delta * (a - half * delta), delta * sign, zero) }
            }
        }
    }

    /// Second derivative of one entry's unscaled loss at difference `d`.
    #[inline]
    pub(crate) fn curvature<T: Real>(&self, d: T) -> T {
        self.pointwise(d).2
    }

    /// The mean loss of `predictions` against `targets` (same length).
    pub fn value<T: Real>(&self, predictions: &[T], targets: &[T]) -> Result<T> {
        self.check(predictions, targets)?;
        let mut sum = T::ZERO;
        for (&p, &t) in predictions.iter().zip(targets) {
            sum += self.pointwise(p - t).0;
        }
        Ok(sum / T::from_f64(predictions.len() as f64))
    }

    /// The mean loss, with its gradient with respect to the predictions written to `grad`.
    pub fn value_and_grad<T: Real>(&self, predictions: &[T], targets: &[T], grad: &mut [T]) -> Result<T> {
        self.check(predictions, targets)?;
        if grad.len() != predictions.len() {
            return Err(NnError::ShapeMismatch {
                what: "loss gradient",
                expected: Shape(vec![predictions.len()]),
                actual: Shape(vec![grad.len()]),
            });
        }
        let scale = T::ONE / T::from_f64(predictions.len() as f64);
        let mut sum = T::ZERO;
        for ((g, &p), &t) in grad.iter_mut().zip(predictions).zip(targets) {
            let (v, d1, _) = self.pointwise(p - t);
            sum += v;
            *g = d1 * scale;
        }
        Ok(sum * scale)
    }

    fn check<T: Real>(&self, predictions: &[T], targets: &[T]) -> Result<()> {
        self.validate()?;
        if predictions.is_empty() {
            return Err(NnError::EmptyBatch { what: "loss predictions" });
        }
        if predictions.len() != targets.len() {
            return Err(NnError::ShapeMismatch {
                what: "loss targets",
                expected: Shape(vec![predictions.len()]),
                actual: Shape(vec![targets.len()]),
            });
        }
        check_finite("loss predictions", predictions)?;
        check_finite("loss targets", targets)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradients_match_finite_differences() {
        let targets = [0.3, -1.2, 0.05, 2.0];
        let preds = [0.1, -0.3, 0.9, 3.7]; // no difference on the Huber kink |d| = 1
        for loss in [Loss::Mse, Loss::L1, Loss::Huber { delta: 1.0 }] {
            let mut grad = [0.0; 4];
            loss.value_and_grad(&preds, &targets, &mut grad).unwrap();
            for i in 0..4 {
                let h = 1e-6;
                let mut up = preds;
                let mut down = preds;
                up[i] += h;
                down[i] -= h;
                let fd = (loss.value(&up, &targets).unwrap() - loss.value(&down, &targets).unwrap()) / (2.0 * h);
                assert!((fd - grad[i]).abs() < 1e-8, "{loss:?} entry {i}: {fd} vs {}", grad[i]);
            }
        }
    }

    #[test]
    fn bad_inputs_are_errors() {
        let mut g = [0.0; 2];
        assert!(matches!(Loss::Mse.value::<f64>(&[], &[]), Err(NnError::EmptyBatch { .. })));
        assert!(matches!(Loss::Mse.value(&[1.0], &[1.0, 2.0]), Err(NnError::ShapeMismatch { .. })));
        assert!(matches!(Loss::L1.value_and_grad(&[f64::NAN, 1.0], &[0.0, 0.0], &mut g), Err(NnError::NonFinite(_))));
        assert!(matches!(Loss::Huber { delta: -1.0 }.value(&[1.0], &[0.0]), Err(NnError::InvalidSetting(_))));
    }
}
