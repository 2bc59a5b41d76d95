//! Multilayer perceptrons: layout, initialization, and the exact passes through them.
//!
//! An MLP with layer sizes `[n_0, n_1, ..., n_L]` maps `a_0 = x` through
//! `z_l = W_l a_{l-1} + b_l`, `a_l = sigma(z_l)` for hidden layers and `y = z_L` (linear output).
//! Its parameters are ONE flat vector laid out exactly as the `state_dict` of torch's
//! `nn.Sequential(nn.Linear, act, ..., nn.Linear)`: for each layer, `W_l` (`n_l x n_{l-1}`,
//! row-major) followed by `b_l`. Weights therefore move to and from torch without reshuffling.
//!
//! Batches are row-major `(batch, features)` arrays, like numpy and torch, and stay so inside:
//! a layer is `Z = A W^T + 1 b^T`, its gradients `dW = D^T A`, `db = D^T 1` and `E = D W`, each one
//! matrix product with unit stride along the features (see `kernels`).
//!
//! With `d_l = dL/dz_l` and `e_{l-1} = W_l^T d_l`, the backward pass is
//! `dL/dW_l = d_l a_{l-1}^T`, `dL/db_l = d_l 1`, `d_{l-1} = e_{l-1} * sigma'(z_{l-1})`, and
//! `dL/dx = e_0`. The input Jacobian of one sample is
//! `J = W_L diag(sigma'(z_{L-1})) W_{L-1} ... diag(sigma'(z_1)) W_1`, built from the output side
//! because the outputs are few.
//!
//! Hessian-vector products `H v = d/dr grad L(theta + r v)` at `r = 0` use Pearlmutter's
//! R-operator (forward-mode differentiation of the backward pass): with `R{.}` the directional
//! derivative along `v = (V_l, v_l)`,
//! `R{z_l} = V_l a_{l-1} + W_l R{a_{l-1}} + v_l`, `R{a_l} = sigma'(z_l) R{z_l}`,
//! `R{d_L} = L''(y) R{y}`, `R{dL/dW_l} = R{d_l} a_{l-1}^T + d_l R{a_{l-1}}^T`,
//! `R{e_{l-1}} = V_l^T d_l + W_l^T R{d_l}` and
//! `R{d_{l-1}} = R{e_{l-1}} sigma'(z_{l-1}) + e_{l-1} sigma''(z_{l-1}) R{z_{l-1}}`.
//! It costs about two gradients and is exact: no finite differences anywhere.

use std::ops::Range;

use metampc_core::{InvalidSetting, Real, Rng, copy_checked, limits};

use crate::activation::Activation;
use crate::error::{NnError, Result, Shape, check_finite};
use crate::kernels::{MatA, gemm, gemm_bias, transpose};
use crate::loss::Loss;
use crate::simd::{Kernel, active_path, run_on};

/// Offsets of one layer's weight and bias inside the flat parameter vector.
#[derive(Clone, Debug, PartialEq, Eq)]
struct LayerLayout {
    fan_in: usize,
    fan_out: usize,
    weight: usize,
    bias: usize,
}

/// The shape of an MLP: layer sizes, hidden activation, and the parameter layout they imply.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Architecture {
    sizes: Vec<usize>,
    activation: Activation,
    layers: Vec<LayerLayout>,
    num_params: usize,
}

impl Architecture {
    /// An architecture with layer sizes `sizes` (input first, output last) and hidden activation.
    ///
    /// Needs at least two sizes (one linear layer), all positive, each at most
    /// [`limits::MAX_LAYER_WIDTH`], at most [`limits::MAX_LAYERS`] layers and
    /// [`limits::MAX_PARAMS`] parameters.
    pub fn new(sizes: &[usize], activation: Activation) -> Result<Self> {
        if sizes.len() < 2 {
            return Err(
                InvalidSetting::new("sizes", format!("{sizes:?} needs at least an input and an output size")).into()
            );
        }
        if sizes.contains(&0) {
            return Err(
                InvalidSetting::new("sizes", format!("{sizes:?}: every layer must have at least one unit")).into()
            );
        }
        limits::at_most("number of linear layers", sizes.len() - 1, "MAX_LAYERS", limits::MAX_LAYERS)?;
        for &size in sizes {
            limits::width("layer size", size)?;
        }
        // Each product is below 2^32 and there are at most 64 of them: no overflow below.
        let total: usize = sizes.windows(2).map(|p| p[0] * p[1] + p[1]).sum();
        limits::at_most("number of parameters", total, "MAX_PARAMS", limits::MAX_PARAMS)?;
        let mut layers = Vec::with_capacity(sizes.len() - 1);
        let mut offset = 0;
        for pair in sizes.windows(2) {
            let (fan_in, fan_out) = (pair[0], pair[1]);
            let weight = offset;
            let bias = weight + fan_in * fan_out;
            offset = bias + fan_out;
            layers.push(LayerLayout { fan_in, fan_out, weight, bias });
        }
        Ok(Self { sizes: sizes.to_vec(), activation, layers, num_params: offset })
    }

    /// Layer sizes, input first.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }
    /// Hidden activation.
    pub fn activation(&self) -> Activation {
        self.activation
    }
    /// Input width.
    pub fn input_dim(&self) -> usize {
        self.sizes[0]
    }
    /// Output width.
    pub fn output_dim(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }
    /// Number of linear layers.
    pub fn num_layers(&self) -> usize {
        self.layers.len()
    }
    /// Length of the flat parameter vector.
    pub fn num_params(&self) -> usize {
        self.num_params
    }
    /// Range of layer `layer`'s weight (`fan_out x fan_in`, row-major) in the parameter vector.
    pub fn weight_range(&self, layer: usize) -> Range<usize> {
        let l = &self.layers[layer];
        l.weight..l.bias
    }
    /// Range of layer `layer`'s bias in the parameter vector.
    pub fn bias_range(&self, layer: usize) -> Range<usize> {
        let l = &self.layers[layer];
        l.bias..l.bias + l.fan_out
    }
    /// `Err` unless a [`Workspace`] for batches of `capacity` samples stays within
    /// [`limits::MAX_ELEMENTS`] numbers per buffer; check before [`Workspace::new`] with a batch
    /// size from a caller.
    pub fn check_batch(&self, capacity: usize) -> Result<()> {
        let widest = self.widest();
        limits::elements("batch x widest layer", &[capacity, widest])?;
        limits::elements("batch x outputs x widest layer (Jacobian buffers)", &[capacity, self.output_dim(), widest])?;
        Ok(())
    }
    fn widest(&self) -> usize {
        self.sizes.iter().copied().max().unwrap_or(1)
    }

    /// Writes torch's default `nn.Linear` initialization into `params`: every weight and bias of
    /// a layer uniform in `[-1/sqrt(fan_in), 1/sqrt(fan_in))`, drawn layer by layer (weights
    /// row-major, then biases) from the stream of `seed`.
    pub fn init_params<T: Real>(&self, seed: u64, params: &mut [T]) -> Result<()> {
        self.check_params(params)?;
        let mut rng = Rng::new(seed);
        for l in &self.layers {
            let bound = 1.0 / (l.fan_in as f64).sqrt();
            for p in &mut params[l.weight..l.bias + l.fan_out] {
                *p = T::from_f64(rng.uniform_in(-bound, bound));
            }
        }
        Ok(())
    }

    /// A short description such as `[8, 64, 64, 64, 3] relu`.
    pub fn describe(&self) -> String {
        format!("{:?} {}", self.sizes, self.activation)
    }

    pub(crate) fn check_params<T>(&self, params: &[T]) -> Result<()> {
        if params.len() != self.num_params {
            return Err(NnError::ShapeMismatch {
                what: "parameters",
                expected: Shape(vec![self.num_params]),
                actual: Shape(vec![params.len()]),
            });
        }
        Ok(())
    }

    fn check_workspace<T: Real>(&self, ws: &Workspace<T>) -> Result<()> {
        if ws.sizes != self.sizes {
            return Err(NnError::ArchitectureMismatch {
                expected: format!("{:?}", self.sizes),
                actual: format!("workspace for {:?}", ws.sizes),
            });
        }
        Ok(())
    }

    /// Validates a row-major `(batch, width)` array and returns its batch size.
    fn batch_of<T: Real>(&self, what: &'static str, data: &[T], width: usize, ws: &Workspace<T>) -> Result<usize> {
        if data.is_empty() {
            return Err(NnError::EmptyBatch { what });
        }
        if data.len() % width != 0 {
            return Err(NnError::RaggedBatch { what, len: data.len(), width });
        }
        let batch = data.len() / width;
        if batch > ws.capacity {
            return Err(NnError::BatchTooLarge { what, actual: batch, capacity: ws.capacity });
        }
        Ok(batch)
    }

    fn check_len<T>(what: &'static str, data: &[T], batch: usize, width: usize) -> Result<()> {
        if data.len() != batch * width {
            return Err(NnError::ShapeMismatch {
                what,
                expected: Shape(vec![batch, width]),
                actual: shape_of(data.len(), width),
            });
        }
        Ok(())
    }

    /// Forward pass of `inputs` (`(batch, n_0)`) with `params`, outputs to `outputs`
    /// (`(batch, n_L)`). Keeps the activations in `ws` for a following backward pass.
    pub fn forward<T: Real>(&self, params: &[T], ws: &mut Workspace<T>, inputs: &[T], outputs: &mut [T]) -> Result<()> {
        self.forward_with(params, ws, inputs, outputs, None)
    }

    /// [`Self::forward`] for parameters of a known generation (see `forward_pass_tagged`).
    fn forward_with<T: Real>(
        &self,
        params: &[T],
        ws: &mut Workspace<T>,
        inputs: &[T],
        outputs: &mut [T],
        generation: Option<u64>,
    ) -> Result<()> {
        self.check_params(params)?;
        self.check_workspace(ws)?;
        let batch = self.batch_of("inputs", inputs, self.input_dim(), ws)?;
        Self::check_len("outputs", outputs, batch, self.output_dim())?;
        self.load_inputs(ws, inputs, batch)?;
        self.forward_pass_tagged(params, ws, None, batch, generation, Some(outputs));
        Ok(())
    }

    /// Backward pass for the last forward pass in `ws`: given `dL/dy` (`(batch, n_L)`), writes
    /// `dL/dtheta` to `param_grads` and, if asked, `dL/dx` (`(batch, n_0)`) to `input_grads`.
    /// `params` must be the ones the forward pass used.
    pub fn backward<T: Real>(
        &self,
        params: &[T],
        ws: &mut Workspace<T>,
        grad_outputs: &[T],
        param_grads: &mut [T],
        input_grads: Option<&mut [T]>,
    ) -> Result<()> {
        self.check_params(params)?;
        self.check_workspace(ws)?;
        self.check_params(param_grads).map_err(|_| NnError::ShapeMismatch {
            what: "parameter gradients",
            expected: Shape(vec![self.num_params]),
            actual: Shape(vec![param_grads.len()]),
        })?;
        let batch = ws.batch;
        if batch == 0 {
            return Err(NnError::EmptyBatch { what: "backward (no forward pass in this workspace)" });
        }
        Self::check_len("output gradients", grad_outputs, batch, self.output_dim())?;
        if let Some(g) = input_grads.as_deref() {
            Self::check_len("input gradients", g, batch, self.input_dim())?;
        }
        check_finite("output gradients", grad_outputs)?;
        let last = self.num_layers() - 1;
        ws.delta[last][..grad_outputs.len()].copy_from_slice(grad_outputs);
        self.backward_pass(params, ws, batch, param_grads, input_grads);
        Ok(())
    }

    /// Mean loss of the network's predictions on `inputs` against `targets`, with its gradient
    /// with respect to the parameters written to `param_grads`. Fused: no intermediate copies.
    pub fn loss_and_gradient<T: Real>(
        &self,
        params: &[T],
        ws: &mut Workspace<T>,
        inputs: &[T],
        targets: &[T],
        loss: Loss,
        param_grads: &mut [T],
    ) -> Result<T> {
        self.check_params(params)?;
        self.check_params(param_grads).map_err(|_| NnError::ShapeMismatch {
            what: "parameter gradients",
            expected: Shape(vec![self.num_params]),
            actual: Shape(vec![param_grads.len()]),
        })?;
        let batch = self.check_supervised(ws, inputs, targets, loss)?;
        Ok(self.loss_and_gradient_unchecked(params, ws, inputs, targets, batch, loss, param_grads))
    }

    /// Mean loss only (a forward pass).
    pub fn loss<T: Real>(
        &self,
        params: &[T],
        ws: &mut Workspace<T>,
        inputs: &[T],
        targets: &[T],
        loss: Loss,
    ) -> Result<T> {
        self.check_params(params)?;
        let batch = self.check_supervised(ws, inputs, targets, loss)?;
        self.forward_pass(params, ws, inputs, batch);
        Ok(self.output_loss(ws, targets, batch, loss, false))
    }

    /// Hessian-vector product `H v` of the mean loss on (`inputs`, `targets`) with respect to the
    /// parameters, written to `out`; returns the loss. Leaves the gradient's passes in `ws`.
    #[expect(
        clippy::too_many_arguments,
        reason = "the operands of one pass over a batch (weights, workspace, data, sizes, loss, output)"
    )]
    pub fn hessian_vector_product<T: Real>(
        &self,
        params: &[T],
        ws: &mut Workspace<T>,
        inputs: &[T],
        targets: &[T],
        loss: Loss,
        direction: &[T],
        out: &mut [T],
    ) -> Result<T> {
        self.check_params(params)?;
        self.check_params(direction).map_err(|_| NnError::ShapeMismatch {
            what: "direction",
            expected: Shape(vec![self.num_params]),
            actual: Shape(vec![direction.len()]),
        })?;
        self.check_params(out).map_err(|_| NnError::ShapeMismatch {
            what: "Hessian-vector product",
            expected: Shape(vec![self.num_params]),
            actual: Shape(vec![out.len()]),
        })?;
        check_finite("direction", direction)?;
        let batch = self.check_supervised(ws, inputs, targets, loss)?;
        let value = self.loss_and_gradient_unchecked(params, ws, inputs, targets, batch, loss, out);
        self.hvp_pass(params, ws, targets, batch, loss, direction, out);
        Ok(value)
    }

    /// Input Jacobian `dy/dx` (`(n_L, n_0)`, row-major) of one sample `x`; the output `y` is
    /// written too when asked.
    pub fn input_jacobian<T: Real>(
        &self,
        params: &[T],
        ws: &mut Workspace<T>,
        x: &[T],
        y: Option<&mut [T]>,
        jacobian: &mut [T],
    ) -> Result<()> {
        if x.len() != self.input_dim() {
            return Err(NnError::ShapeMismatch {
                what: "x",
                expected: Shape(vec![self.input_dim()]),
                actual: Shape(vec![x.len()]),
            });
        }
        self.input_jacobians(params, ws, x, y, jacobian)
    }

    /// Input Jacobians of a batch: for `inputs` `(batch, n_0)`, writes `dy_b/dx_b` for every
    /// sample to `jacobians` (`(batch, n_L, n_0)`, row-major) and, when asked, the outputs
    /// `(batch, n_L)`. The samples share the weights, so the whole batch is one matrix product per
    /// layer: the stacked `(batch n_L, n_l)` partial Jacobians times `W_l`.
    pub fn input_jacobians<T: Real>(
        &self,
        params: &[T],
        ws: &mut Workspace<T>,
        inputs: &[T],
        outputs: Option<&mut [T]>,
        jacobians: &mut [T],
    ) -> Result<()> {
        self.input_jacobians_with(params, ws, inputs, outputs, jacobians, None)
    }

    /// [`Self::input_jacobians`] for parameters of a known generation.
    fn input_jacobians_with<T: Real>(
        &self,
        params: &[T],
        ws: &mut Workspace<T>,
        inputs: &[T],
        outputs: Option<&mut [T]>,
        jacobians: &mut [T],
        generation: Option<u64>,
    ) -> Result<()> {
        self.check_params(params)?;
        self.check_workspace(ws)?;
        let (n_in, n_out) = (self.input_dim(), self.output_dim());
        let batch = self.batch_of("inputs", inputs, n_in, ws)?;
        if jacobians.len() != batch * n_out * n_in {
            return Err(NnError::ShapeMismatch {
                what: "jacobians",
                expected: Shape(vec![batch, n_out, n_in]),
                actual: Shape(vec![jacobians.len()]),
            });
        }
        if let Some(y) = outputs.as_deref() {
            Self::check_len("outputs", y, batch, n_out)?;
        }
        self.load_inputs(ws, inputs, batch)?;
        self.forward_pass_tagged(params, ws, None, batch, generation, outputs);
        self.jacobian_pass(params, ws, batch, jacobians);
        Ok(())
    }

    fn check_supervised<T: Real>(&self, ws: &Workspace<T>, inputs: &[T], targets: &[T], loss: Loss) -> Result<usize> {
        self.check_workspace(ws)?;
        loss.validate()?;
        let batch = self.batch_of("inputs", inputs, self.input_dim(), ws)?;
        Self::check_len("targets", targets, batch, self.output_dim())?;
        check_finite("inputs", inputs)?;
        check_finite("targets", targets)?;
        Ok(batch)
    }

    /// Loss and parameter gradient without validation (callers have validated).
    #[expect(
        clippy::too_many_arguments,
        reason = "the operands of one pass over a batch (weights, workspace, data, sizes, loss, output)"
    )]
    pub(crate) fn loss_and_gradient_unchecked<T: Real>(
        &self,
        params: &[T],
        ws: &mut Workspace<T>,
        inputs: &[T],
        targets: &[T],
        batch: usize,
        loss: Loss,
        param_grads: &mut [T],
    ) -> T {
        self.forward_pass(params, ws, inputs, batch);
        let value = self.output_loss(ws, targets, batch, loss, true);
        self.backward_pass(params, ws, batch, param_grads, None);
        value
    }

    /// Loss of the last forward pass in `ws` against `targets` (no validation).
    pub(crate) fn loss_unchecked<T: Real>(&self, ws: &mut Workspace<T>, targets: &[T], batch: usize, loss: Loss) -> T {
        self.output_loss(ws, targets, batch, loss, false)
    }

    /// Hessian-vector product after [`Architecture::loss_and_gradient_unchecked`] on the same
    /// workspace, parameters and targets (no validation).
    #[expect(
        clippy::too_many_arguments,
        reason = "the operands of one pass over a batch (weights, workspace, data, sizes, loss, output)"
    )]
    pub(crate) fn hvp_after_gradient<T: Real>(
        &self,
        params: &[T],
        ws: &mut Workspace<T>,
        targets: &[T],
        batch: usize,
        loss: Loss,
        direction: &[T],
        out: &mut [T],
    ) {
        self.hvp_pass(params, ws, targets, batch, loss, direction, out);
    }

    /// Mean loss of the output layer in `ws` against `targets` (same layout); with `grad`, also
    /// writes `dL/dy` into the last layer's delta.
    fn output_loss<T: Real>(&self, ws: &mut Workspace<T>, targets: &[T], batch: usize, loss: Loss, grad: bool) -> T {
        let last = self.num_layers() - 1;
        let count = batch * self.output_dim();
        let scale = T::ONE / T::from_f64(count as f64);
        let (z, delta) = (&ws.z[last][..count], &mut ws.delta[last][..count]);
        let mut sum = T::ZERO;
        if grad {
            for ((d, &y), &t) in delta.iter_mut().zip(z).zip(&targets[..count]) {
                let (v, d1, _) = loss.pointwise(y - t);
                sum += v;
                *d = d1 * scale;
            }
        } else {
            for (&y, &t) in z.iter().zip(&targets[..count]) {
                sum += loss.pointwise(y - t).0;
            }
        }
        sum * scale
    }

    /// The forward pass proper: `ws.a`, `ws.z` and the packed `W^T` of every layer.
    pub(crate) fn forward_pass<T: Real>(&self, params: &[T], ws: &mut Workspace<T>, inputs: &[T], batch: usize) {
        self.forward_pass_tagged(params, ws, Some(inputs), batch, None, None);
    }

    /// Copies the batch into `ws.a[0]` and checks it in the same pass. A batch that is not
    /// finite leaves the workspace without a forward pass, so a later `backward` refuses
    /// instead of using it.
    fn load_inputs<T: Real>(&self, ws: &mut Workspace<T>, inputs: &[T], batch: usize) -> Result<()> {
        let count = batch * self.input_dim();
        copy_checked("inputs", &inputs[..count], &mut ws.a[0][..count]).inspect_err(|_| ws.batch = 0)?;
        Ok(())
    }

    /// [`Self::forward_pass`], reusing the `W^T` already in `ws` when it was packed from
    /// parameters of the same `generation` ([`Mlp`]'s, which changes with every mutation);
    /// `None` (raw parameters, whose history is unknown) always packs. `inputs: None` means the
    /// batch is already in `ws.a[0]` ([`Self::load_inputs`]). With `outputs`, the last
    /// layer is written there instead of to `ws.z[last]` (saving a copy of the batch's
    /// outputs), for callers that do not read `ws.z[last]` afterwards: the backward and
    /// Jacobian passes never do (the output layer is linear).
    fn forward_pass_tagged<T: Real>(
        &self,
        params: &[T],
        ws: &mut Workspace<T>,
        inputs: Option<&[T]>,
        batch: usize,
        generation: Option<u64>,
        mut outputs: Option<&mut [T]>,
    ) {
        let reuse = batch > 1 && generation.is_some() && ws.packed_generation == generation;
        if batch > 1 {
            ws.packed_generation = generation;
        }
        ws.batch = batch;
        ws.packed = batch > 1;
        if let Some(inputs) = inputs {
            let n_in = self.input_dim();
            ws.a[0][..batch * n_in].copy_from_slice(&inputs[..batch * n_in]);
        }
        let last = self.num_layers() - 1;
        for (l, layer) in self.layers.iter().enumerate() {
            let (fan_in, fan_out) = (layer.fan_in, layer.fan_out);
            let weight = &params[layer.weight..layer.bias];
            let bias = &params[layer.bias..layer.bias + fan_out];
            let z = match outputs.as_deref_mut() {
                Some(y) if l == last => &mut y[..batch * fan_out],
                _ => &mut ws.z[l][..batch * fan_out],
            };
            if batch == 1 {
                // z^T = W a^T: dot products with the rows of W, no packing.
                z.copy_from_slice(bias);
                gemm(true, fan_out, 1, fan_in, MatA::rows(weight, fan_in), &ws.a[l], 1, z, 1);
            } else {
                if !reuse {
                    transpose(weight, fan_out, fan_in, &mut ws.wt[l]);
                }
                gemm_bias(bias, batch, fan_out, fan_in, MatA::rows(&ws.a[l], fan_in), &ws.wt[l], fan_out, z, fan_out);
            }
            if l < last {
                self.activation.apply(z, &mut ws.a[l + 1][..batch * fan_out]);
            }
        }
    }

    /// The backward pass proper, from `ws.delta[last]` (already holding `dL/dy`).
    fn backward_pass<T: Real>(
        &self,
        params: &[T],
        ws: &mut Workspace<T>,
        batch: usize,
        param_grads: &mut [T],
        input_grads: Option<&mut [T]>,
    ) {
        for (l, layer) in self.layers.iter().enumerate().rev() {
            let (fan_in, fan_out) = (layer.fan_in, layer.fan_out);
            let weight = &params[layer.weight..layer.bias];
            let (lower, upper) = ws.delta.split_at_mut(l);
            let delta = &upper[0][..batch * fan_out];
            gemm(
                false,
                fan_out,
                fan_in,
                batch,
                MatA::transposed(delta, fan_out),
                &ws.a[l],
                fan_in,
                &mut param_grads[layer.weight..layer.bias],
                fan_in,
            );
            column_sums(delta, fan_out, &mut param_grads[layer.bias..layer.bias + fan_out]);
            if l > 0 {
                // E = D W, then D_{l-1} = E sigma'(Z_{l-1}); E itself is kept only where the
                // Hessian-vector product needs it (activations with curvature).
                let d = &mut lower[l - 1][..batch * fan_in];
                gemm(false, batch, fan_in, fan_out, MatA::rows(delta, fan_out), weight, fan_in, d, fan_in);
                if !self.activation.is_piecewise_linear() {
                    ws.err[l - 1][..batch * fan_in].copy_from_slice(d);
                }
                self.activation.scale_by_derivative(&ws.z[l - 1][..batch * fan_in], d);
            } else if let Some(input_grads) = input_grads {
                gemm(false, batch, fan_in, fan_out, MatA::rows(delta, fan_out), weight, fan_in, input_grads, fan_in);
                return;
            }
        }
    }

    /// R-operator passes (see the module docs); needs the gradient's passes in `ws`. Writes `H v`.
    #[expect(
        clippy::too_many_arguments,
        reason = "the operands of one pass over a batch (weights, workspace, data, sizes, loss, output)"
    )]
    fn hvp_pass<T: Real>(
        &self,
        params: &[T],
        ws: &mut Workspace<T>,
        targets: &[T],
        batch: usize,
        loss: Loss,
        v: &[T],
        out: &mut [T],
    ) {
        let last = self.num_layers() - 1;
        // R-forward: R{Z} = A V^T + R{A} W^T + 1 v_b^T, R{A} = sigma'(Z) R{Z}.
        for (l, layer) in self.layers.iter().enumerate() {
            let (fan_in, fan_out) = (layer.fan_in, layer.fan_out);
            let rz = &mut ws.rz[l][..batch * fan_out];
            let v_bias = &v[layer.bias..layer.bias + fan_out];
            transpose(&v[layer.weight..layer.bias], fan_out, fan_in, &mut ws.vt);
            gemm_bias(v_bias, batch, fan_out, fan_in, MatA::rows(&ws.a[l], fan_in), &ws.vt, fan_out, rz, fan_out);
            if l > 0 {
                if !ws.packed {
                    ws.packed_generation = None;
                    transpose(&params[layer.weight..layer.bias], fan_out, fan_in, &mut ws.wt[l]);
                }
                gemm(true, batch, fan_out, fan_in, MatA::rows(&ws.ra[l], fan_in), &ws.wt[l], fan_out, rz, fan_out);
            }
            if l < last {
                let ra = &mut ws.ra[l + 1][..batch * fan_out];
                ra.copy_from_slice(rz);
                self.activation.scale_by_derivative(&ws.z[l][..batch * fan_out], ra);
            }
        }
        // R{D_L} = L''(Y) R{Y}.
        let count = batch * self.output_dim();
        let scale = T::ONE / T::from_f64(count as f64);
        for (((rd, &rz), &y), &t) in ws.rdelta[last][..count]
            .iter_mut()
            .zip(&ws.rz[last][..count])
            .zip(&ws.z[last][..count])
            .zip(&targets[..count])
        {
            *rd = loss.curvature(y - t) * scale * rz;
        }
        // R-backward.
        let curved = !self.activation.is_piecewise_linear();
        for (l, layer) in self.layers.iter().enumerate().rev() {
            let (fan_in, fan_out) = (layer.fan_in, layer.fan_out);
            let (lower, upper) = ws.rdelta.split_at_mut(l);
            let rdelta = &upper[0][..batch * fan_out];
            let delta = &ws.delta[l][..batch * fan_out];
            let out_w = &mut out[layer.weight..layer.bias];
            gemm(false, fan_out, fan_in, batch, MatA::transposed(rdelta, fan_out), &ws.a[l], fan_in, out_w, fan_in);
            if l > 0 {
                gemm(true, fan_out, fan_in, batch, MatA::transposed(delta, fan_out), &ws.ra[l], fan_in, out_w, fan_in);
            }
            column_sums(rdelta, fan_out, &mut out[layer.bias..layer.bias + fan_out]);
            if l > 0 {
                let rd = &mut lower[l - 1][..batch * fan_in];
                gemm(
                    false,
                    batch,
                    fan_in,
                    fan_out,
                    MatA::rows(delta, fan_out),
                    &v[layer.weight..layer.bias],
                    fan_in,
                    rd,
                    fan_in,
                );
                gemm(
                    true,
                    batch,
                    fan_in,
                    fan_out,
                    MatA::rows(rdelta, fan_out),
                    &params[layer.weight..layer.bias],
                    fan_in,
                    rd,
                    fan_in,
                );
                let z = &ws.z[l - 1][..batch * fan_in];
                self.activation.scale_by_derivative(z, rd);
                if curved {
                    for ((r, &e), (&zi, &rzi)) in rd.iter_mut().zip(&ws.err[l - 1]).zip(z.iter().zip(&ws.rz[l - 1])) {
                        *r += e * self.activation.second_derivative(zi) * rzi;
                    }
                }
            }
        }
    }

    /// Builds the input Jacobians from the output side after a forward pass of `batch` samples:
    /// `M_b = W_L`, then `M_b <- (M_b diag(sigma'(z_{l,b}))) W_l` for every layer below, all
    /// samples stacked into one `(batch n_L, n_l)` matrix.
    fn jacobian_pass<T: Real>(&self, params: &[T], ws: &mut Workspace<T>, batch: usize, jacobians: &mut [T]) {
        let n_out = self.output_dim();
        let last = self.num_layers() - 1;
        let top = &self.layers[last];
        let rows = batch * n_out;
        for m in ws.jac_a[..rows * top.fan_in].chunks_exact_mut(n_out * top.fan_in) {
            m.copy_from_slice(&params[top.weight..top.bias]);
        }
        let mut width = top.fan_in;
        for l in (0..last).rev() {
            let layer = &self.layers[l];
            let z = &ws.z[l];
            for (b, m) in ws.jac_a[..rows * width].chunks_exact_mut(n_out * width).enumerate() {
                let z_b = &z[b * width..(b + 1) * width];
                for row in m.chunks_exact_mut(width) {
                    self.activation.scale_by_derivative(z_b, row);
                }
            }
            let target: &mut [T] = if l == 0 { &mut *jacobians } else { &mut ws.jac_b[..rows * layer.fan_in] };
            gemm(
                false,
                rows,
                layer.fan_in,
                layer.fan_out,
                MatA::rows(&ws.jac_a, width),
                &params[layer.weight..layer.bias],
                layer.fan_in,
                target,
                layer.fan_in,
            );
            if l == 0 {
                return;
            }
            std::mem::swap(&mut ws.jac_a, &mut ws.jac_b);
            width = layer.fan_in;
        }
        // A single linear layer: every Jacobian is W_1 itself.
        jacobians.copy_from_slice(&ws.jac_a[..rows * width]);
    }
}

/// `out = sum over rows of m` (`m` row-major with rows of `width`), rows added in order: the
/// bias gradients. On the active instruction set, across the columns, so each column's sum
/// runs in the same order on every path.
fn column_sums<T: Real>(m: &[T], width: usize, out: &mut [T]) {
    run_on(active_path(), ColumnSums { m, width, out });
}

/// [`column_sums`] as a [`Kernel`].
struct ColumnSums<'a, 'b, T> {
    m: &'a [T],
    width: usize,
    out: &'b mut [T],
}

impl<T: Real> Kernel for ColumnSums<'_, '_, T> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        let Self { m, width, out } = self;
        let mut rows = m.chunks_exact(width);
        if let Some(first) = rows.next() {
            out.copy_from_slice(first);
        }
        for row in rows {
            for (o, &v) in out.iter_mut().zip(row) {
                *o += v;
            }
        }
    }
}

fn shape_of(len: usize, width: usize) -> Shape {
    if width > 0 && len % width == 0 { Shape(vec![len / width, width]) } else { Shape(vec![len]) }
}

/// Preallocated buffers for every pass of one architecture, up to `capacity` samples per batch.
///
/// Built once; no pass allocates. A backward pass, Hessian-vector product or Jacobian uses the
/// activations the last forward pass left here.
#[derive(Clone, Debug)]
pub struct Workspace<T: Real = f64> {
    sizes: Vec<usize>,
    capacity: usize,
    batch: usize,
    /// Whether `wt` holds the `W^T` of the last forward pass (batches of one skip packing).
    packed: bool,
    /// The [`Mlp`] parameter generation `wt` was packed from, if known (see
    /// `Architecture::forward_pass_tagged`).
    packed_generation: Option<u64>,
    a: Vec<Vec<T>>,
    z: Vec<Vec<T>>,
    delta: Vec<Vec<T>>,
    err: Vec<Vec<T>>,
    wt: Vec<Vec<T>>,
    vt: Vec<T>,
    ra: Vec<Vec<T>>,
    rz: Vec<Vec<T>>,
    rdelta: Vec<Vec<T>>,
    jac_a: Vec<T>,
    jac_b: Vec<T>,
}

impl<T: Real> Workspace<T> {
    /// Buffers for `arch` and batches of up to `capacity` samples (at least 1).
    pub fn new(arch: &Architecture, capacity: usize) -> Self {
        let capacity = capacity.max(1);
        let s = &arch.sizes;
        let n = arch.num_layers();
        let per = |width: usize| vec![T::ZERO; width * capacity];
        let widest = arch.widest();
        let largest_weight = arch.layers.iter().map(|l| l.fan_in * l.fan_out).max().unwrap_or(0);
        Self {
            sizes: s.clone(),
            capacity,
            batch: 0,
            packed: false,
            packed_generation: None,
            a: (0..n).map(|l| per(s[l])).collect(),
            z: (0..n).map(|l| per(s[l + 1])).collect(),
            delta: (0..n).map(|l| per(s[l + 1])).collect(),
            err: (0..n.saturating_sub(1)).map(|l| per(s[l + 1])).collect(),
            wt: arch.layers.iter().map(|l| vec![T::ZERO; l.fan_in * l.fan_out]).collect(),
            vt: vec![T::ZERO; largest_weight],
            ra: (0..n).map(|l| per(s[l])).collect(),
            rz: (0..n).map(|l| per(s[l + 1])).collect(),
            rdelta: (0..n).map(|l| per(s[l + 1])).collect(),
            jac_a: vec![T::ZERO; capacity * arch.output_dim() * widest],
            jac_b: vec![T::ZERO; capacity * arch.output_dim() * widest],
        }
    }

    /// Largest batch the workspace holds.
    pub fn capacity(&self) -> usize {
        self.capacity
    }
}

/// A multilayer perceptron: an [`Architecture`] and its flat parameter vector (torch layout).
///
/// It also carries a generation number, new with every construction and every mutable access
/// to the parameters (a clone keeps it, its parameters being the same), so that its forward
/// passes and input Jacobians can reuse the packed `W^T` a workspace already holds for these
/// parameters: between adaptation updates an MPC linearizes the same network at every step.
#[derive(Clone, Debug)]
pub struct Mlp<T: Real = f64> {
    arch: Architecture,
    params: Vec<T>,
    generation: u64,
}

impl<T: Real> PartialEq for Mlp<T> {
    fn eq(&self, other: &Self) -> bool {
        self.arch == other.arch && self.params == other.params
    }
}

/// A generation number no `Mlp` has had in this process.
fn fresh_generation() -> u64 {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
    NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

impl<T: Real> Mlp<T> {
    /// An MLP with layer sizes `sizes`, initialized like torch's `nn.Linear` from `seed`.
    pub fn new(sizes: &[usize], activation: Activation, seed: u64) -> Result<Self> {
        let arch = Architecture::new(sizes, activation)?;
        let mut params = vec![T::ZERO; arch.num_params()];
        arch.init_params(seed, &mut params)?;
        Ok(Self { arch, params, generation: fresh_generation() })
    }

    /// An MLP with the given parameters (length and finiteness checked).
    pub fn from_params(arch: Architecture, params: Vec<T>) -> Result<Self> {
        arch.check_params(&params)?;
        check_finite("parameters", &params)?;
        Ok(Self { arch, params, generation: fresh_generation() })
    }

    /// The architecture.
    pub fn architecture(&self) -> &Architecture {
        &self.arch
    }
    /// The flat parameter vector.
    pub fn params(&self) -> &[T] {
        &self.params
    }
    /// Mutable access to the parameters, e.g. for `Optimizer::step(mlp.params_mut(), &grads)`.
    pub fn params_mut(&mut self) -> &mut [T] {
        self.generation = fresh_generation();
        &mut self.params
    }
    /// Copies `params` into the existing vector (no reallocation); refuses wrong lengths and
    /// non-finite values, leaving the current weights in place.
    pub fn set_params(&mut self, params: &[T]) -> Result<()> {
        self.arch.check_params(params)?;
        check_finite("parameters", params)?;
        self.generation = fresh_generation();
        self.params.copy_from_slice(params);
        Ok(())
    }
    /// The same network computing in `U`: every parameter rounded to nearest (exact when
    /// widening, and when narrowing weights that were `U` to begin with, so an `f32` network
    /// survives a round trip through `f64`). A parameter beyond `U`'s range is
    /// [`NnError::NonFinite`](crate::NnError::NonFinite), not an infinite weight.
    pub fn to_dtype<U: Real>(&self) -> Result<Mlp<U>> {
        Mlp::from_params(self.arch.clone(), self.params.iter().map(|&v| U::from_f64(v.to_f64())).collect())
    }
    /// A workspace for batches of up to `capacity` samples.
    pub fn workspace(&self, capacity: usize) -> Workspace<T> {
        Workspace::new(&self.arch, capacity)
    }

    /// Forward pass; see [`Architecture::forward`].
    pub fn forward(&self, ws: &mut Workspace<T>, inputs: &[T], outputs: &mut [T]) -> Result<()> {
        self.arch.forward_with(&self.params, ws, inputs, outputs, Some(self.generation))
    }
    /// Backward pass after [`Mlp::forward`]; see [`Architecture::backward`].
    pub fn backward(
        &self,
        ws: &mut Workspace<T>,
        grad_outputs: &[T],
        param_grads: &mut [T],
        input_grads: Option<&mut [T]>,
    ) -> Result<()> {
        self.arch.backward(&self.params, ws, grad_outputs, param_grads, input_grads)
    }
    /// Loss and parameter gradient; see [`Architecture::loss_and_gradient`].
    pub fn loss_and_gradient(
        &self,
        ws: &mut Workspace<T>,
        inputs: &[T],
        targets: &[T],
        loss: Loss,
        param_grads: &mut [T],
    ) -> Result<T> {
        self.arch.loss_and_gradient(&self.params, ws, inputs, targets, loss, param_grads)
    }
    /// Loss only; see [`Architecture::loss`].
    pub fn loss(&self, ws: &mut Workspace<T>, inputs: &[T], targets: &[T], loss: Loss) -> Result<T> {
        self.arch.loss(&self.params, ws, inputs, targets, loss)
    }
    /// Hessian-vector product; see [`Architecture::hessian_vector_product`].
    pub fn hessian_vector_product(
        &self,
        ws: &mut Workspace<T>,
        inputs: &[T],
        targets: &[T],
        loss: Loss,
        direction: &[T],
        out: &mut [T],
    ) -> Result<T> {
        self.arch.hessian_vector_product(&self.params, ws, inputs, targets, loss, direction, out)
    }
    /// Input Jacobians of a batch; see [`Architecture::input_jacobians`].
    pub fn input_jacobians(
        &self,
        ws: &mut Workspace<T>,
        inputs: &[T],
        outputs: Option<&mut [T]>,
        jacobians: &mut [T],
    ) -> Result<()> {
        self.arch.input_jacobians_with(&self.params, ws, inputs, outputs, jacobians, Some(self.generation))
    }
    /// Input Jacobian of one sample; see [`Architecture::input_jacobian`].
    pub fn input_jacobian(
        &self,
        ws: &mut Workspace<T>,
        x: &[T],
        y: Option<&mut [T]>,
        jacobian: &mut [T],
    ) -> Result<()> {
        self.arch.input_jacobian(&self.params, ws, x, y, jacobian)
    }
}
