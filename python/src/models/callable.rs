//! Models given as Python callables: `f(x, u)` and, optionally, its Jacobians.

use std::sync::Arc;

use metampc::dynamics::{Dynamics, DynamicsError, MechanicalSystem};
use pyo3::prelude::*;

use crate::convert::{matrix, to_vector, vector};

/// A model given as Python callables: `f(x, u) -> xdot` and optionally
/// `jacobian(x, u) -> (df/dx, df/du)`; without it the Jacobians come from central differences.
#[derive(Clone)]
pub(crate) struct CallableModel {
    pub(super) f: Arc<Py<PyAny>>,
    pub(super) jacobian: Option<Arc<Py<PyAny>>>,
    pub(super) n: usize,
    pub(super) m: usize,
    pub(super) rows: Vec<usize>,
}

impl CallableModel {
    fn call_f(&self, x: &[f64], u: &[f64], out: &mut [f64]) -> Result<(), DynamicsError> {
        Python::attach(|py| {
            let r = self
                .f
                .call1(py, (to_vector(py, x.to_vec()), to_vector(py, u.to_vec())))
                .map_err(|e| DynamicsError::Model(format!("f(x, u) raised: {e}")))?;
            let v = vector(r.bind(py), "f(x, u)", Some(self.n)).map_err(|e| DynamicsError::Model(e.to_string()))?;
            // A NaN from the user's model is refused here, before it reaches a controller.
            metampc::core::check_finite("f(x, u) returned by the Python model", &v)?;
            out.copy_from_slice(&v);
            Ok(())
        })
    }

    fn call_jacobian(
        &self,
        jac: &Py<PyAny>,
        x: &[f64],
        u: &[f64],
        a: &mut [f64],
        b: &mut [f64],
    ) -> Result<(), DynamicsError> {
        Python::attach(|py| {
            let r = jac
                .call1(py, (to_vector(py, x.to_vec()), to_vector(py, u.to_vec())))
                .map_err(|e| DynamicsError::Model(format!("jacobian(x, u) raised: {e}")))?;
            let pair: (Bound<'_, PyAny>, Bound<'_, PyAny>) =
                r.extract(py).map_err(|_| DynamicsError::Model("jacobian(x, u) must return (df/dx, df/du)".into()))?;
            let da = matrix(&pair.0, "df/dx", Some(self.n)).map_err(|e| DynamicsError::Model(e.to_string()))?;
            if da.rows != self.n {
                return Err(DynamicsError::Model(format!(
                    "df/dx: expected shape ({}, {}), got ({}, {})",
                    self.n, self.n, da.rows, da.cols
                )));
            }
            metampc::core::check_finite("df/dx returned by the Python jacobian", &da.data)?;
            a.copy_from_slice(&da.data);
            if self.m > 0 {
                let db = matrix(&pair.1, "df/du", Some(self.m)).map_err(|e| DynamicsError::Model(e.to_string()))?;
                if db.rows != self.n {
                    return Err(DynamicsError::Model(format!(
                        "df/du: expected shape ({}, {}), got ({}, {})",
                        self.n, self.m, db.rows, db.cols
                    )));
                }
                metampc::core::check_finite("df/du returned by the Python jacobian", &db.data)?;
                b.copy_from_slice(&db.data);
            }
            Ok(())
        })
    }
}

impl Dynamics for CallableModel {
    fn state_dim(&self) -> usize {
        self.n
    }
    fn input_dim(&self) -> usize {
        self.m
    }
    fn eval(&mut self, x: &[f64], u: &[f64], xdot: &mut [f64]) -> Result<(), DynamicsError> {
        self.call_f(x, u, xdot)
    }
    fn eval_with_jacobians(
        &mut self,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        a: &mut [f64],
        b: &mut [f64],
    ) -> Result<(), DynamicsError> {
        self.call_f(x, u, xdot)?;
        if let Some(j) = self.jacobian.clone() {
            return self.call_jacobian(&j, x, u, a, b);
        }
        // Central differences, step scaled to each coordinate.
        let (n, m) = (self.n, self.m);
        let (mut up, mut down) = (vec![0.0; n], vec![0.0; n]);
        let mut xs = x.to_vec();
        for j in 0..n {
            let h = 1e-6 * x[j].abs().max(1.0);
            xs[j] = x[j] + h;
            self.call_f(&xs, u, &mut up)?;
            xs[j] = x[j] - h;
            self.call_f(&xs, u, &mut down)?;
            xs[j] = x[j];
            for i in 0..n {
                a[i * n + j] = (up[i] - down[i]) / (2.0 * h);
            }
        }
        let mut us = u.to_vec();
        for j in 0..m {
            let h = 1e-6 * u[j].abs().max(1.0);
            us[j] = u[j] + h;
            self.call_f(x, &us, &mut up)?;
            us[j] = u[j] - h;
            self.call_f(x, &us, &mut down)?;
            us[j] = u[j];
            for i in 0..n {
                b[i * m + j] = (up[i] - down[i]) / (2.0 * h);
            }
        }
        Ok(())
    }
}

impl MechanicalSystem for CallableModel {
    fn velocity_rows(&self) -> &[usize] {
        &self.rows
    }
}
