//! Residual labels and the ring buffer that holds them.
//!
//! For the control step from `x_k` (measured) with input `u_k` to `x_{k+1}` (measured), the
//! label of the sample `([x_k; u_k])` is the backward-difference acceleration minus the nominal
//! one, on the velocity rows `v` (docs/protocol.md (method)):
//!
//! `label_k = (v_{k+1} - v_k) / dt - a_nom(x_k, u_k)`,
//!
//! paired with the PRE-step state `x_k`. The authors' online code pairs it with `x_{k+1}` and
//! evaluates `a_nom(x_{k+1}, u_k)`, which mismatches the state with the acceleration it
//! produced; [`Labeler::label_post_step`] computes that label, for
//! [`LabelPairing::PostStep`](crate::LabelPairing::PostStep), the option that reproduces them.

use metampc_core::InvalidSetting;
use metampc_dynamics::Dynamics;

use crate::error::{AdaptError, Result};

/// Computes labels for a nominal model and its velocity rows.
#[derive(Clone, Debug)]
pub struct Labeler<N> {
    nominal: N,
    rows: Vec<usize>,
    dt: f64,
    xdot: Vec<f64>,
}

impl<N: Dynamics> Labeler<N> {
    /// Labels for `nominal` on `rows` over control periods of `dt` seconds.
    pub fn new(nominal: N, rows: &[usize], dt: f64) -> Result<Self> {
        let n = nominal.state_dim();
        if rows.is_empty() || rows.iter().any(|&r| r >= n) {
            return Err(AdaptError::from(InvalidSetting::new(
                "rows",
                format!("{rows:?} must be state indices below {n}"),
            )));
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(AdaptError::from(InvalidSetting::new("dt", format!("{dt} must be positive"))));
        }
        Ok(Self { xdot: vec![0.0; n], nominal, rows: rows.to_vec(), dt })
    }
    /// The velocity rows.
    pub fn rows(&self) -> &[usize] {
        &self.rows
    }
    /// The control period.
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// The nominal model.
    pub fn nominal(&self) -> &N {
        &self.nominal
    }
    /// Writes the label of the step `(x, u) -> x_next` to `label` (one entry per row).
    pub fn label(&mut self, x: &[f64], u: &[f64], x_next: &[f64], label: &mut [f64]) -> Result<()> {
        self.nominal.eval(x, u, &mut self.xdot)?;
        for (l, &r) in label.iter_mut().zip(&self.rows) {
            *l = (x_next[r] - x[r]) / self.dt - self.xdot[r];
        }
        Ok(())
    }
    /// The authors' label of the step `(x, u) -> x_next`, with the nominal acceleration taken at
    /// the successor: `(v_next - v) / dt - a_nom(x_next, u)`.
    pub fn label_post_step(&mut self, x: &[f64], u: &[f64], x_next: &[f64], label: &mut [f64]) -> Result<()> {
        self.nominal.eval(x_next, u, &mut self.xdot)?;
        for (l, &r) in label.iter_mut().zip(&self.rows) {
            *l = (x_next[r] - x[r]) / self.dt - self.xdot[r];
        }
        Ok(())
    }
}

/// A ring buffer of samples: network inputs `[x; u]` and residual targets.
#[derive(Clone, Debug)]
pub struct SampleBuffer {
    input_dim: usize,
    target_dim: usize,
    capacity: usize,
    inputs: Vec<f64>,
    targets: Vec<f64>,
    head: usize,
    len: usize,
}

impl SampleBuffer {
    /// Room for `capacity` samples of the given widths.
    pub fn new(input_dim: usize, target_dim: usize, capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Self {
            input_dim,
            target_dim,
            capacity,
            inputs: vec![0.0; capacity * input_dim],
            targets: vec![0.0; capacity * target_dim],
            head: 0,
            len: 0,
        }
    }
    /// Samples held.
    pub fn len(&self) -> usize {
        self.len
    }
    /// Whether no sample is held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// Largest number of samples held.
    pub fn capacity(&self) -> usize {
        self.capacity
    }
    /// Forgets every sample.
    pub fn clear(&mut self) {
        self.head = 0;
        self.len = 0;
    }
    /// Appends a sample (the oldest is overwritten when full).
    pub fn push(&mut self, x: &[f64], u: &[f64], target: &[f64]) {
        let (i, t) = (self.input_dim, self.target_dim);
        let row = &mut self.inputs[self.head * i..(self.head + 1) * i];
        row[..x.len()].copy_from_slice(x);
        row[x.len()..].copy_from_slice(u);
        self.targets[self.head * t..(self.head + 1) * t].copy_from_slice(target);
        self.head = (self.head + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }
    /// Copies the newest `k` samples, oldest first, into `inputs` (`k x input_dim`) and
    /// `targets` (`k x target_dim`); returns how many were copied (`min(k, len)`).
    pub fn newest(&self, k: usize, inputs: &mut [f64], targets: &mut [f64]) -> usize {
        let k = k.min(self.len);
        let (i, t) = (self.input_dim, self.target_dim);
        for j in 0..k {
            let slot = (self.head + self.capacity - k + j) % self.capacity;
            inputs[j * i..(j + 1) * i].copy_from_slice(&self.inputs[slot * i..(slot + 1) * i]);
            targets[j * t..(j + 1) * t].copy_from_slice(&self.targets[slot * t..(slot + 1) * t]);
        }
        k
    }
}
