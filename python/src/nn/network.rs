//! The `Mlp` class's data, the Rust network and its workspace, below both the class's methods
//! (mlp.rs) and the optimizers that step it (optim.rs), which use each other.

use metampc::nn::{Mlp, Workspace};
use pyo3::prelude::*;

use crate::convert::{Matrix, expect_rows, matrix};
use crate::errors::nn_error;

/// A multilayer perceptron `Linear, act, ..., Linear` whose parameters are one flat float64
/// vector in the layout of torch's `nn.Sequential` state_dict (per layer the weight `(out, in)`
/// row-major, then the bias), initialized like torch's `nn.Linear` (uniform in
/// `+-1/sqrt(fan_in)`) from `seed`.
///
/// Threads: one Mlp serves one thread at a time. Its long calls release the GIL, so another
/// thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
/// thread its own Mlp, or put a lock around a shared one.
///
/// Arguments:
///     layer_sizes: Widths, input first: `[8, 64, 64, 64, 3]` is three hidden layers of 64.
///         At least two entries, none zero.
///     activation: Hidden activation, an `Activation` or its name. Default `Activation.RELU`.
///     seed: Seed of the initialization; equal seeds give equal weights on any machine.
///         Default 0.
///
/// Raises:
///     ConfigurationError: If `layer_sizes` has fewer than two entries or a zero, or the
///         activation is unknown.
#[pyclass(module = "metampc._metampc", name = "Mlp")]
pub struct PyMlp {
    pub(crate) inner: Mlp,
    pub(super) ws: Workspace,
}

impl PyMlp {
    pub(crate) fn wrap(inner: Mlp) -> Self {
        let ws = inner.workspace(1);
        Self { inner, ws }
    }

    pub(super) fn ensure_capacity(&mut self, batch: usize) -> PyResult<()> {
        if self.ws.capacity() < batch {
            self.inner.architecture().check_batch(batch).map_err(nn_error)?;
            self.ws = self.inner.workspace(batch);
        }
        Ok(())
    }

    pub(super) fn inputs(&self, x: &Bound<'_, PyAny>) -> PyResult<Matrix> {
        matrix(x, "x", Some(self.inner.architecture().input_dim()))
    }

    pub(super) fn supervised(&self, x: &Bound<'_, PyAny>, y: &Bound<'_, PyAny>) -> PyResult<(Matrix, Matrix)> {
        let xm = self.inputs(x)?;
        let ym = matrix(y, "y", Some(self.inner.architecture().output_dim()))?;
        expect_rows(&ym, "y", xm.rows)?;
        Ok((xm, ym))
    }
}
