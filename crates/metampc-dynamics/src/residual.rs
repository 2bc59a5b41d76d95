//! Nominal dynamics plus a learned residual on chosen rows.
//!
//! `f(x, u) = f_nom(x, u) + S mlp([x; u])`, where `S` scatters the network's outputs into the
//! rows `rows` of `f` (the acceleration rows by default: `f_res = [0; mlp(x, u)]`, see
//! docs/protocol.md, method). The Jacobians follow from the network's input Jacobian `J = d mlp / d[x; u]`:
//! `df/dx = df_nom/dx + S J[:, :n]` and `df/du = df_nom/du + S J[:, n:]`.
//!
//! New weights are copied into the network's existing parameter vector ([`ResidualDynamics::set_weights`]):
//! nothing is reallocated and nothing downstream (a solver holding this model) is rebuilt.
//!
//! The network computes in `T` (`f64` by default, or `f32`, torch's default dtype): states and
//! inputs are rounded to `T` on the way in, and its outputs and Jacobians widened exactly to
//! `f64` on the way out, so the MPC around it stays in `f64` whatever the network's dtype.

use metampc_core::{InvalidSetting, Real};
use metampc_nn::{Mlp, Workspace};

use crate::dynamics::{Dynamics, MechanicalSystem, batch_size};
use crate::error::{DynamicsError, Result, check_len};

/// A nominal model with an MLP residual (computing in `T`) on some rows of `f`.
#[derive(Clone, Debug)]
pub struct ResidualDynamics<N, T: Real = f64> {
    nominal: N,
    mlp: Mlp<T>,
    rows: Vec<usize>,
    enabled: bool,
    ws: Workspace<T>,
    inputs: Vec<T>,
    outputs: Vec<T>,
    jacobians: Vec<T>,
}

impl<N: Dynamics, T: Real> ResidualDynamics<N, T> {
    /// `nominal + S mlp` with the residual on `rows` of `f`. The network must take `n + m` inputs
    /// and have one output per row.
    pub fn new(nominal: N, mlp: Mlp<T>, rows: &[usize]) -> Result<Self> {
        let (n, m) = (nominal.state_dim(), nominal.input_dim());
        let arch = mlp.architecture();
        if arch.input_dim() != n + m {
            return Err(DynamicsError::from(InvalidSetting::new(
                "mlp",
                format!("takes {} inputs; the model needs n + m = {}", arch.input_dim(), n + m),
            )));
        }
        if arch.output_dim() != rows.len() {
            return Err(DynamicsError::from(InvalidSetting::new(
                "rows",
                format!("{} rows for a network with {} outputs", rows.len(), arch.output_dim()),
            )));
        }
        let mut sorted = rows.to_vec();
        sorted.sort_unstable();
        sorted.dedup();
        if sorted.len() != rows.len() || rows.iter().any(|&r| r >= n) {
            return Err(DynamicsError::from(InvalidSetting::new(
                "rows",
                format!("{rows:?} must be distinct state indices below {n}"),
            )));
        }
        let mut model = Self {
            ws: mlp.workspace(1),
            nominal,
            mlp,
            rows: rows.to_vec(),
            enabled: true,
            inputs: Vec::new(),
            outputs: Vec::new(),
            jacobians: Vec::new(),
        };
        model.reserve_batch(1);
        Ok(model)
    }

    /// The nominal model.
    pub fn nominal(&self) -> &N {
        &self.nominal
    }
    /// The nominal model, mutably (e.g. to change a parameter).
    pub fn nominal_mut(&mut self) -> &mut N {
        &mut self.nominal
    }
    /// The residual network.
    pub fn mlp(&self) -> &Mlp<T> {
        &self.mlp
    }
    /// Rows of `f` that receive the network's outputs.
    pub fn rows(&self) -> &[usize] {
        &self.rows
    }
    /// Copies new weights into the network (length and finiteness checked; on error the old
    /// weights stay).
    pub fn set_weights(&mut self, params: &[T]) -> Result<()> {
        Ok(self.mlp.set_params(params)?)
    }
    /// Switches the residual off (the model is then the nominal one) or back on.
    pub fn set_residual_enabled(&mut self, enabled: bool) {
        self.enabled = enabled;
    }
    /// Whether the residual is on.
    pub fn residual_enabled(&self) -> bool {
        self.enabled
    }

    fn gather(&mut self, xs: &[f64], us: &[f64], batch: usize) {
        let (n, m) = (self.nominal.state_dim(), self.nominal.input_dim());
        let width = n + m;
        for b in 0..batch {
            let row = &mut self.inputs[b * width..(b + 1) * width];
            for (r, &v) in row.iter_mut().zip(xs[b * n..(b + 1) * n].iter().chain(&us[b * m..(b + 1) * m])) {
                *r = T::from_f64(v);
            }
        }
    }

    fn add_outputs(&self, xdots: &mut [f64], batch: usize) {
        let (n, r) = (self.nominal.state_dim(), self.rows.len());
        for b in 0..batch {
            for (i, &row) in self.rows.iter().enumerate() {
                xdots[b * n + row] += self.outputs[b * r + i].to_f64();
            }
        }
    }
}

impl<N: MechanicalSystem, T: Real> ResidualDynamics<N, T> {
    /// `nominal + [0; mlp(x, u)]`: the residual on the velocity (acceleration) rows.
    pub fn on_velocity_rows(nominal: N, mlp: Mlp<T>) -> Result<Self> {
        let rows = nominal.velocity_rows().to_vec();
        Self::new(nominal, mlp, &rows)
    }
}

impl<N: Dynamics, T: Real> Dynamics for ResidualDynamics<N, T> {
    fn state_dim(&self) -> usize {
        self.nominal.state_dim()
    }
    fn input_dim(&self) -> usize {
        self.nominal.input_dim()
    }

    fn reserve_batch(&mut self, batch: usize) {
        let (n, m) = (self.nominal.state_dim(), self.nominal.input_dim());
        let r = self.rows.len();
        let batch = batch.max(1);
        if self.ws.capacity() < batch {
            self.ws = self.mlp.workspace(batch);
        }
        if self.inputs.len() < batch * (n + m) {
            self.inputs.resize(batch * (n + m), T::ZERO);
            self.outputs.resize(batch * r, T::ZERO);
            self.jacobians.resize(batch * r * (n + m), T::ZERO);
        }
        self.nominal.reserve_batch(batch);
    }

    fn eval(&mut self, x: &[f64], u: &[f64], xdot: &mut [f64]) -> Result<()> {
        self.eval_batch(x, u, xdot)
    }

    fn eval_with_jacobians(
        &mut self,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        dfdx: &mut [f64],
        dfdu: &mut [f64],
    ) -> Result<()> {
        self.eval_batch_with_jacobians(x, u, xdot, dfdx, dfdu)
    }

    fn eval_batch(&mut self, xs: &[f64], us: &[f64], xdots: &mut [f64]) -> Result<()> {
        let (n, m) = (self.nominal.state_dim(), self.nominal.input_dim());
        let batch = batch_size(xs, us, n, m)?;
        check_len("xdots", xdots, batch * n)?;
        self.nominal.eval_batch(xs, us, xdots)?;
        if !self.enabled {
            return Ok(());
        }
        self.reserve_batch(batch);
        self.gather(xs, us, batch);
        let r = self.rows.len();
        self.mlp.forward(&mut self.ws, &self.inputs[..batch * (n + m)], &mut self.outputs[..batch * r])?;
        self.add_outputs(xdots, batch);
        Ok(())
    }

    fn eval_batch_with_jacobians(
        &mut self,
        xs: &[f64],
        us: &[f64],
        xdots: &mut [f64],
        dfdxs: &mut [f64],
        dfdus: &mut [f64],
    ) -> Result<()> {
        let (n, m) = (self.nominal.state_dim(), self.nominal.input_dim());
        let batch = batch_size(xs, us, n, m)?;
        self.nominal.eval_batch_with_jacobians(xs, us, xdots, dfdxs, dfdus)?;
        if !self.enabled {
            return Ok(());
        }
        self.reserve_batch(batch);
        self.gather(xs, us, batch);
        let (r, width) = (self.rows.len(), n + m);
        self.mlp.input_jacobians(
            &mut self.ws,
            &self.inputs[..batch * width],
            Some(&mut self.outputs[..batch * r]),
            &mut self.jacobians[..batch * r * width],
        )?;
        self.add_outputs(xdots, batch);
        for b in 0..batch {
            for (i, &row) in self.rows.iter().enumerate() {
                let jac = &self.jacobians[(b * r + i) * width..(b * r + i + 1) * width];
                let dx = &mut dfdxs[b * n * n + row * n..b * n * n + (row + 1) * n];
                for (d, j) in dx.iter_mut().zip(&jac[..n]) {
                    *d += j.to_f64();
                }
                let du = &mut dfdus[b * n * m + row * m..b * n * m + (row + 1) * m];
                for (d, j) in du.iter_mut().zip(&jac[n..]) {
                    *d += j.to_f64();
                }
            }
        }
        Ok(())
    }
}
