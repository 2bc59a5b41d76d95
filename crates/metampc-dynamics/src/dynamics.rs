//! The continuous-time dynamics interface `xdot = f(x, u)`.

use crate::error::{Result, check_len};
use metampc_core::LengthMismatch;

/// Continuous-time dynamics `xdot = f(x, u)` with Jacobians, evaluated into caller buffers.
///
/// Jacobians are row-major: `dfdx[i * n + j] = d f_i / d x_j` (`n x n`) and
/// `dfdu[i * m + j] = d f_i / d u_j` (`n x m`). Methods take `&mut self` so that models can keep
/// preallocated workspaces (an MLP inside, for instance) and never allocate while evaluating.
///
/// The batch methods evaluate `batch` independent points (rows of `xs` and `us`); their default
/// implementations loop over the single-point methods. Models with a neural network override
/// them, because a batch through a network is one matrix product per layer.
pub trait Dynamics: Send {
    /// State dimension `n`.
    fn state_dim(&self) -> usize;
    /// Input dimension `m` (may be 0).
    fn input_dim(&self) -> usize;
    /// Writes `f(x, u)` to `xdot`.
    fn eval(&mut self, x: &[f64], u: &[f64], xdot: &mut [f64]) -> Result<()>;
    /// Writes `f(x, u)`, `df/dx` and `df/du`.
    fn eval_with_jacobians(
        &mut self,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        dfdx: &mut [f64],
        dfdu: &mut [f64],
    ) -> Result<()>;

    /// Prepares buffers for batches of up to `batch` points, so that later batch evaluations do
    /// not allocate. Called by solvers at construction; the default does nothing.
    fn reserve_batch(&mut self, batch: usize) {
        let _ = batch;
    }

    /// `f` at every row of `xs` (`batch x n`) and `us` (`batch x m`).
    fn eval_batch(&mut self, xs: &[f64], us: &[f64], xdots: &mut [f64]) -> Result<()> {
        let (n, m) = (self.state_dim(), self.input_dim());
        let batch = batch_size(xs, us, n, m)?;
        check_len("xdots", xdots, batch * n)?;
        for b in 0..batch {
            self.eval(&xs[b * n..(b + 1) * n], &us[b * m..(b + 1) * m], &mut xdots[b * n..(b + 1) * n])?;
        }
        Ok(())
    }

    /// `f` and its Jacobians at every row of `xs` and `us`; Jacobians stacked
    /// (`batch x n x n` and `batch x n x m`).
    fn eval_batch_with_jacobians(
        &mut self,
        xs: &[f64],
        us: &[f64],
        xdots: &mut [f64],
        dfdxs: &mut [f64],
        dfdus: &mut [f64],
    ) -> Result<()> {
        let (n, m) = (self.state_dim(), self.input_dim());
        let batch = batch_size(xs, us, n, m)?;
        check_len("xdots", xdots, batch * n)?;
        check_len("dfdxs", dfdxs, batch * n * n)?;
        check_len("dfdus", dfdus, batch * n * m)?;
        for b in 0..batch {
            self.eval_with_jacobians(
                &xs[b * n..(b + 1) * n],
                &us[b * m..(b + 1) * m],
                &mut xdots[b * n..(b + 1) * n],
                &mut dfdxs[b * n * n..(b + 1) * n * n],
                &mut dfdus[b * n * m..(b + 1) * n * m],
            )?;
        }
        Ok(())
    }
}

/// The batch size implied by `xs` and `us`, checked for consistency.
pub fn batch_size(xs: &[f64], us: &[f64], n: usize, m: usize) -> Result<usize> {
    if n == 0 || xs.len() % n != 0 {
        return Err(crate::DynamicsError::from(LengthMismatch {
            what: "xs (rows of n)",
            expected: n,
            actual: xs.len(),
        }));
    }
    let batch = xs.len() / n;
    check_len("us", us, batch * m)?;
    Ok(batch)
}

/// A mechanical system whose state is `[positions; velocities]` in some order: the rows of `f`
/// that are accelerations are where a learned residual goes.
pub trait MechanicalSystem: Dynamics {
    /// Indices of the velocity components of the state (the acceleration rows of `f`).
    fn velocity_rows(&self) -> &[usize];
}

/// Implements [`Dynamics`] by forwarding every method, the batch methods included, to an inner
/// model: for an enum of models, or a wrapper. `$access` is a macro called as
/// `$access!(ref self, m => expr)` in `&self` methods and `$access!(mut self, m => expr)` in
/// `&mut self` methods, which must evaluate `expr` with `m` bound to the inner model, e.g. for
/// an enum:
///
/// ```
/// use metampc_dynamics::{CartPole, CartPoleParams, Dynamics, VanDerPol, VanDerPolParams};
///
/// enum AnyModel {
///     CartPole(CartPole),
///     VanDerPol(VanDerPol),
/// }
///
/// macro_rules! each {
///     ($how:ident $model:expr, $m:ident => $e:expr) => {
///         match $model {
///             AnyModel::CartPole($m) => $e,
///             AnyModel::VanDerPol($m) => $e,
///         }
///     };
/// }
///
/// metampc_dynamics::forward_dynamics!(impl[] for AnyModel, each);
///
/// let model = AnyModel::VanDerPol(VanDerPol::new(VanDerPolParams::default()).unwrap());
/// assert_eq!(model.state_dim(), 2);
/// # let _ = AnyModel::CartPole(CartPole::new(CartPoleParams::default()).unwrap());
/// ```
#[macro_export]
macro_rules! forward_dynamics {
    (impl[$($generics:tt)*] for $ty:ty, $access:ident) => {
        impl<$($generics)*> $crate::Dynamics for $ty {
            fn state_dim(&self) -> usize {
                $access!(ref self, m => m.state_dim())
            }
            fn input_dim(&self) -> usize {
                $access!(ref self, m => m.input_dim())
            }
            fn eval(&mut self, x: &[f64], u: &[f64], xdot: &mut [f64]) -> $crate::Result<()> {
                $access!(mut self, m => m.eval(x, u, xdot))
            }
            fn eval_with_jacobians(
                &mut self,
                x: &[f64],
                u: &[f64],
                xdot: &mut [f64],
                dfdx: &mut [f64],
                dfdu: &mut [f64],
            ) -> $crate::Result<()> {
                $access!(mut self, m => m.eval_with_jacobians(x, u, xdot, dfdx, dfdu))
            }
            fn reserve_batch(&mut self, batch: usize) {
                $access!(mut self, m => m.reserve_batch(batch))
            }
            fn eval_batch(&mut self, xs: &[f64], us: &[f64], xdots: &mut [f64]) -> $crate::Result<()> {
                $access!(mut self, m => m.eval_batch(xs, us, xdots))
            }
            fn eval_batch_with_jacobians(
                &mut self,
                xs: &[f64],
                us: &[f64],
                xdots: &mut [f64],
                dfdxs: &mut [f64],
                dfdus: &mut [f64],
            ) -> $crate::Result<()> {
                $access!(mut self, m => m.eval_batch_with_jacobians(xs, us, xdots, dfdxs, dfdus))
            }
        }
    };
}

/// The box's content, shared or mutable as the method needs.
macro_rules! unboxed {
    (ref $b:expr, $m:ident => $e:expr) => {{
        let $m = &**$b;
        $e
    }};
    (mut $b:expr, $m:ident => $e:expr) => {{
        let $m = &mut **$b;
        $e
    }};
}

forward_dynamics!(impl[D: Dynamics + ?Sized] for Box<D>, unboxed);
