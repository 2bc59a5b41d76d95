//! The `Mlp` class's data, the Rust network and its workspace, below both the class's methods
//! (mlp.rs) and the optimizers that step it (optim.rs), which use each other.

use metampc::nn::{Architecture, Mlp, Workspace};
use pyo3::prelude::*;

use super::dtype::{ByDtype, Family, NetReal, dispatch};
use crate::convert::{Float, Matrix, expect_rows, matrix_of};
use crate::errors::{bad_input, nn_error};

/// A multilayer perceptron `Linear, act, ..., Linear` whose parameters are one flat vector in
/// the layout of torch's `nn.Sequential` state_dict (per layer the weight `(out, in)`
/// row-major, then the bias), initialized like torch's `nn.Linear` (uniform in
/// `+-1/sqrt(fan_in)`) from `seed`.
///
/// Dtype: float64 by default. A float32 network (`dtype="float32"`, torch's default dtype)
/// computes in float32: it takes float32 arrays (lists are converted to float32, arrays of the
/// other dtype refused) and returns float32 arrays; losses are Python floats either way. The
/// MPC, `ResidualDynamics` and the experiments take float64 networks only (`astype` converts).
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
///     dtype: `Dtype.FLOAT32` or `Dtype.FLOAT64`, or its name. Default float64. A float32
///         network's weights are the float64 initialization rounded to float32.
///
/// Raises:
///     ConfigurationError: If `layer_sizes` has fewer than two entries or a zero, or the
///         activation or dtype is unknown.
#[pyclass(module = "metampc._metampc", name = "Mlp")]
pub struct PyMlp {
    pub(crate) net: ByDtype<Nets>,
}

/// A network and its workspace, in one dtype.
pub(crate) struct Typed<T: Float> {
    pub(crate) mlp: Mlp<T>,
    pub(super) ws: Workspace<T>,
}

impl<T: Float> Typed<T> {
    pub(crate) fn new(mlp: Mlp<T>) -> Self {
        let ws = mlp.workspace(1);
        Self { mlp, ws }
    }
}

impl<T: Float> Clone for Typed<T> {
    /// The network, with a new workspace.
    fn clone(&self) -> Self {
        Self::new(self.mlp.clone())
    }
}

/// `Typed<T>`: what an `Mlp` holds.
pub(crate) struct Nets;
impl Family for Nets {
    type Of<T: Float> = Typed<T>;
}

impl PyMlp {
    pub(crate) fn wrap<T: NetReal>(mlp: Mlp<T>) -> Self {
        Self { net: T::wrap(Typed::new(mlp)) }
    }

    /// The network, for the consumers that compute in float64 (the MPC and what runs it),
    /// which refuse a float32 one rather than convert it behind the caller's back.
    pub(crate) fn float64(&self) -> PyResult<&Mlp> {
        match &self.net {
            ByDtype::F64(t) => Ok(&t.mlp),
            ByDtype::F32(_) => Err(bad_input(
                "expected a float64 Mlp (the MPC computes in float64), got a float32 one: pass \
                 mlp.astype(\"float64\")",
            )),
        }
    }

    pub(super) fn architecture(&self) -> &Architecture {
        dispatch!(&self.net, t => t.mlp.architecture())
    }
}

impl<T: NetReal> Typed<T> {
    pub(super) fn ensure_capacity(&mut self, batch: usize) -> PyResult<()> {
        if self.ws.capacity() < batch {
            self.mlp.architecture().check_batch(batch).map_err(nn_error)?;
            self.ws = self.mlp.workspace(batch);
        }
        Ok(())
    }

    pub(super) fn inputs(&self, x: &Bound<'_, PyAny>) -> PyResult<Matrix<T>> {
        matrix_of(x, "x", Some(self.mlp.architecture().input_dim()))
    }

    pub(super) fn supervised(&self, x: &Bound<'_, PyAny>, y: &Bound<'_, PyAny>) -> PyResult<(Matrix<T>, Matrix<T>)> {
        let xm = self.inputs(x)?;
        let ym = matrix_of(y, "y", Some(self.mlp.architecture().output_dim()))?;
        expect_rows(&ym, "y", xm.rows)?;
        Ok((xm, ym))
    }
}
