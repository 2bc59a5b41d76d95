//! Full-batch fine-tuning: the online adaptation update of the paper, `E` optimizer steps on
//! the `K` newest samples, `theta <- step(theta, grad L_K(theta))`, from the weights in use
//! (online) or from the meta-learned ones; the optimizer's state is the caller's, so it persists
//! between updates. Also the samples view ([`Samples`]) that the meta-learner's task sets share.

use metampc_core::interrupt::{Interrupt, Never};
use metampc_core::{Real, limits};

use crate::error::{NnError, Result, Shape};
use crate::loss::Loss;
use crate::mlp::{Architecture, Mlp, Workspace};
use crate::optim::Optimizer;

/// A set of samples: row-major `inputs` (`(n, n_in)`) and `targets` (`(n, n_out)`).
#[derive(Clone, Copy, Debug)]
pub struct Samples<'a, T = f64> {
    /// Network inputs, one row per sample.
    pub inputs: &'a [T],
    /// Regression targets, one row per sample.
    pub targets: &'a [T],
}

impl<'a, T> Samples<'a, T> {
    /// A view of `inputs` and `targets`.
    pub fn new(inputs: &'a [T], targets: &'a [T]) -> Self {
        Self { inputs, targets }
    }

    /// Checks the shapes against `arch` and returns the number of samples.
    pub fn len_for(&self, arch: &Architecture, what: &'static str) -> Result<usize> {
        let (n_in, n_out) = (arch.input_dim(), arch.output_dim());
        if self.inputs.len() % n_in != 0 {
            return Err(NnError::RaggedBatch { what, len: self.inputs.len(), width: n_in });
        }
        let n = self.inputs.len() / n_in;
        if n == 0 {
            return Err(NnError::EmptyBatch { what });
        }
        if self.targets.len() != n * n_out {
            return Err(NnError::ShapeMismatch {
                what,
                expected: Shape(vec![n, n_out]),
                actual: Shape(vec![self.targets.len() / n_out.max(1), n_out]),
            });
        }
        Ok(n)
    }
}

/// Outcome of a fine-tuning run (losses as `f64` whatever the network's dtype: exact).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitReport {
    /// Loss on the batch before the first step.
    pub loss_before: f64,
    /// Loss on the batch after the last step.
    pub loss_after: f64,
    /// Optimizer steps taken.
    pub steps: usize,
}

/// Full-batch fine-tuning: `steps` optimizer steps on one batch, with preallocated buffers.
///
/// This is the online adaptation update of the paper (`E` Adam steps on the last `K` samples);
/// the optimizer's state persists between calls because the optimizer is the caller's.
#[derive(Clone, Debug)]
pub struct FineTuner<T: Real = f64> {
    ws: Workspace<T>,
    grads: Vec<T>,
    loss: Loss,
}

impl<T: Real> FineTuner<T> {
    /// Buffers for `arch`, batches of up to `capacity` samples and loss `loss`.
    pub fn new(arch: &Architecture, capacity: usize, loss: Loss) -> Self {
        Self { ws: Workspace::new(arch, capacity), grads: vec![T::ZERO; arch.num_params()], loss }
    }

    /// The loss being minimized.
    pub fn loss(&self) -> Loss {
        self.loss
    }

    /// Takes `steps` steps of `optimizer` on `mlp` over `samples`. On an error (bad samples or a
    /// refused step) the parameters are those of the last successful step.
    pub fn fit(
        &mut self,
        mlp: &mut Mlp<T>,
        optimizer: &mut dyn Optimizer<T>,
        samples: Samples<'_, T>,
        steps: usize,
    ) -> Result<FitReport> {
        let arch = mlp.architecture().clone();
        self.fit_params(&arch, mlp.params_mut(), optimizer, samples, steps)
    }

    /// As [`FineTuner::fit`], asking `interrupt` before every step: once it is requested the
    /// fit stops with [`NnError::Interrupted`], the parameters those of the last step taken.
    pub fn fit_interruptible(
        &mut self,
        mlp: &mut Mlp<T>,
        optimizer: &mut dyn Optimizer<T>,
        samples: Samples<'_, T>,
        steps: usize,
        interrupt: &dyn Interrupt,
    ) -> Result<FitReport> {
        let arch = mlp.architecture().clone();
        self.fit_inner(&arch, mlp.params_mut(), optimizer, samples, steps, None, interrupt)
    }

    /// As [`FineTuner::fit`], on a bare parameter vector of architecture `arch`.
    pub fn fit_params(
        &mut self,
        arch: &Architecture,
        params: &mut [T],
        optimizer: &mut dyn Optimizer<T>,
        samples: Samples<'_, T>,
        steps: usize,
    ) -> Result<FitReport> {
        self.fit_inner(arch, params, optimizer, samples, steps, None, &Never)
    }

    /// As [`FineTuner::fit_params`], but `params` end at the iterate of the lowest batch loss
    /// among the start, every step and the end (so never above `loss_before`); `best` is the
    /// caller's buffer of `params`' length, so nothing allocates. For a batch already fit to its
    /// noise floor, where Adam's steps of about `lr` each (whatever the gradient's size) make
    /// the fit worse, the update keeps what helped and drops the rest. `loss_after` is the
    /// kept iterate's loss.
    pub fn fit_params_keeping_best(
        &mut self,
        arch: &Architecture,
        params: &mut [T],
        optimizer: &mut dyn Optimizer<T>,
        samples: Samples<'_, T>,
        steps: usize,
        best: &mut [T],
    ) -> Result<FitReport> {
        if best.len() != params.len() {
            return Err(NnError::ShapeMismatch {
                what: "best-iterate buffer",
                expected: Shape(vec![params.len()]),
                actual: Shape(vec![best.len()]),
            });
        }
        self.fit_inner(arch, params, optimizer, samples, steps, Some(best), &Never)
    }

    /// `steps` optimizer steps; with `best`, the lowest-loss iterate is kept there and restored.
    #[expect(
        clippy::too_many_arguments,
        reason = "the operands of one fit (weights, optimizer, samples, steps, best iterate, interrupt)"
    )]
    fn fit_inner(
        &mut self,
        arch: &Architecture,
        params: &mut [T],
        optimizer: &mut dyn Optimizer<T>,
        samples: Samples<'_, T>,
        steps: usize,
        mut best: Option<&mut [T]>,
        interrupt: &dyn Interrupt,
    ) -> Result<FitReport> {
        limits::iterations("steps", steps)?;
        let loss_before =
            arch.loss_and_gradient(params, &mut self.ws, samples.inputs, samples.targets, self.loss, &mut self.grads)?;
        let batch = samples.inputs.len() / arch.input_dim();
        let mut best_loss = loss_before;
        if let Some(b) = best.as_deref_mut() {
            b.copy_from_slice(params);
        }
        for step in 0..steps {
            interrupt.check()?;
            if step > 0 {
                let loss = arch.loss_and_gradient_unchecked(
                    params,
                    &mut self.ws,
                    samples.inputs,
                    samples.targets,
                    batch,
                    self.loss,
                    &mut self.grads,
                );
                if let Some(b) = best.as_deref_mut().filter(|_| loss < best_loss) {
                    best_loss = loss;
                    b.copy_from_slice(params);
                }
            }
            optimizer.step(params, &self.grads)?;
        }
        arch.forward_pass(params, &mut self.ws, samples.inputs, batch);
        let last = arch.loss_unchecked(&mut self.ws, samples.targets, batch, self.loss);
        let loss_after = match best {
            Some(b) if last >= best_loss => {
                params.copy_from_slice(b);
                best_loss
            }
            _ => last,
        };
        Ok(FitReport { loss_before: loss_before.to_f64(), loss_after: loss_after.to_f64(), steps })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optim::{Adam, AdamConfig};

    #[test]
    fn an_interrupted_fit_stops_with_the_weights_of_its_last_step() {
        let mut mlp = Mlp::new(&[2, 8, 1], crate::Activation::Tanh, 0).unwrap();
        let before = mlp.params().to_vec();
        let (x, y) = (vec![0.1, 0.2, 0.3, 0.4], vec![1.0, -1.0]);
        let mut tuner = FineTuner::new(mlp.architecture(), 2, Loss::Mse);
        let mut adam = Adam::new(AdamConfig::with_lr(1e-2)).unwrap();
        let flag = metampc_core::interrupt::Flag::new();
        flag.set();
        let err = tuner.fit_interruptible(&mut mlp, &mut adam, Samples::new(&x, &y), 1000, &flag).unwrap_err();
        assert!(matches!(err, NnError::Interrupted(_)), "{err}");
        assert_eq!(mlp.params(), &before[..]);
        let report = tuner.fit_interruptible(&mut mlp, &mut adam, Samples::new(&x, &y), 3, &Never).unwrap();
        assert_eq!(report.steps, 3);
        assert_ne!(mlp.params(), &before[..]);
    }
}
