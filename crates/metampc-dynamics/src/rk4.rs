//! Classical Runge-Kutta (RK4) discretization with exact sensitivities.
//!
//! One substep of length `h` from `(x, u)`:
//! `k1 = f(x, u)`, `k2 = f(x + h/2 k1, u)`, `k3 = f(x + h/2 k2, u)`, `k4 = f(x + h k3, u)`,
//! `x+ = x + h/6 (k1 + 2 k2 + 2 k3 + k4)`.
//! Its sensitivities follow by the chain rule through the stages, with `J_i = df/dx` and
//! `K_i = df/du` at stage `i`'s point and `c = (1/2, 1/2, 1)`:
//! `dk1/dx = J_1`, `dk_{i+1}/dx = J_{i+1} (I + c_i h dk_i/dx)`,
//! `dk1/du = K_1`, `dk_{i+1}/du = J_{i+1} c_i h dk_i/du + K_{i+1}`,
//! `dx+/dx = I + h/6 (dk1/dx + 2 dk2/dx + 2 dk3/dx + dk4/dx)` (and likewise for `du`).
//! With `s` substeps of `h = dt / s` the substep maps are chained:
//! `A <- A_sub A`, `B <- A_sub B + B_sub`.
//!
//! The batch methods integrate many independent intervals at once (the shooting intervals of an
//! MPC horizon), evaluating each RK4 stage for all of them in one call of
//! [`Dynamics::eval_batch_with_jacobians`], which a network-based model turns into one matrix
//! product per layer.

use crate::dynamics::{Dynamics, batch_size};
use crate::error::{DynamicsError, Result, check_finite, check_len};
use metampc_core::interrupt::{Interrupt, Never};
use metampc_core::{InvalidSetting, matmul};

/// An RK4 integrator with preallocated buffers for batches of up to `capacity` intervals.
#[derive(Clone, Debug)]
pub struct Rk4 {
    n: usize,
    m: usize,
    substeps: usize,
    capacity: usize,
    x: Vec<f64>,
    stage_x: Vec<f64>,
    k: [Vec<f64>; 4],
    jx: Vec<f64>,
    ju: Vec<f64>,
    dkx: [Vec<f64>; 4],
    dku: [Vec<f64>; 4],
    tmp: Vec<f64>,
    sub_a: Vec<f64>,
    sub_b: Vec<f64>,
    acc_a: Vec<f64>,
    acc_b: Vec<f64>,
}

impl Rk4 {
    /// An integrator for `n` states and `m` inputs, `substeps >= 1` RK4 steps per interval, and
    /// batches of up to `capacity` intervals.
    pub fn new(n: usize, m: usize, substeps: usize, capacity: usize) -> Result<Self> {
        if n == 0 {
            return Err(DynamicsError::from(InvalidSetting::new("n", "needs at least one state")));
        }
        if substeps == 0 {
            return Err(DynamicsError::from(InvalidSetting::new("substeps", "must be at least 1")));
        }
        use metampc_core::limits;
        limits::dim("state_dim", n)?;
        limits::dim("input_dim", m)?;
        limits::substeps("substeps", substeps)?;
        let capacity = capacity.max(1);
        limits::elements("capacity x state_dim x (state_dim + input_dim)", &[capacity, n, n + m])?;
        let v = |len: usize| vec![0.0; capacity * len];
        Ok(Self {
            n,
            m,
            substeps,
            capacity,
            x: v(n),
            stage_x: v(n),
            k: [v(n), v(n), v(n), v(n)],
            jx: v(n * n),
            ju: v(n * m),
            dkx: [v(n * n), v(n * n), v(n * n), v(n * n)],
            dku: [v(n * m), v(n * m), v(n * m), v(n * m)],
            tmp: vec![0.0; n * n.max(m)],
            sub_a: v(n * n),
            sub_b: v(n * m),
            acc_a: v(n * n),
            acc_b: v(n * m),
        })
    }

    /// RK4 substeps per interval.
    pub fn substeps(&self) -> usize {
        self.substeps
    }
    /// Largest batch.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    fn check(&self, dims: (usize, usize), xs: &[f64], us: &[f64], dt: f64) -> Result<usize> {
        if dims != (self.n, self.m) {
            return Err(DynamicsError::from(InvalidSetting::new(
                "dynamics",
                format!("has (n, m) = ({}, {}); the integrator was built for ({}, {})", dims.0, dims.1, self.n, self.m),
            )));
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(DynamicsError::from(InvalidSetting::new("dt", format!("{dt} must be positive"))));
        }
        let batch = batch_size(xs, us, self.n, self.m)?;
        if batch > self.capacity {
            return Err(DynamicsError::from(InvalidSetting::new(
                "batch",
                format!("{batch} intervals exceed the capacity {}", self.capacity),
            )));
        }
        Ok(batch)
    }

    /// `x_next = phi(x, u)` over one interval of length `dt`.
    pub fn step<D: Dynamics + ?Sized>(
        &mut self,
        dynamics: &mut D,
        x: &[f64],
        u: &[f64],
        dt: f64,
        x_next: &mut [f64],
    ) -> Result<()> {
        self.step_batch(dynamics, x, u, dt, x_next)
    }

    /// `x_next = phi(x, u)` with `a = dphi/dx` (`n x n`) and `b = dphi/du` (`n x m`).
    #[expect(
        clippy::too_many_arguments,
        reason = "the operands of one integration step (model, state, input, interval, outputs)"
    )]
    pub fn step_with_sensitivities<D: Dynamics + ?Sized>(
        &mut self,
        dynamics: &mut D,
        x: &[f64],
        u: &[f64],
        dt: f64,
        x_next: &mut [f64],
        a: &mut [f64],
        b: &mut [f64],
    ) -> Result<()> {
        self.step_batch_with_sensitivities(dynamics, x, u, dt, x_next, a, b)
    }

    /// [`Rk4::step_with_sensitivities`], asking `interrupt` before every RK stage (four per
    /// substep): once it is requested the step stops with [`DynamicsError::Interrupted`] and the
    /// outputs are not written.
    pub fn step_with_sensitivities_interruptible<D: Dynamics + ?Sized>(
        &mut self,
        dynamics: &mut D,
        x: &[f64],
        u: &[f64],
        dt: f64,
        (x_next, a, b): (&mut [f64], &mut [f64], &mut [f64]),
        interrupt: &dyn Interrupt,
    ) -> Result<()> {
        self.sensitivities(dynamics, x, u, dt, x_next, a, b, interrupt)
    }

    /// [`Rk4::step`] for every row of `xs` and `us`.
    pub fn step_batch<D: Dynamics + ?Sized>(
        &mut self,
        dynamics: &mut D,
        xs: &[f64],
        us: &[f64],
        dt: f64,
        x_nexts: &mut [f64],
    ) -> Result<()> {
        let batch = self.check((dynamics.state_dim(), dynamics.input_dim()), xs, us, dt)?;
        let n = self.n;
        check_len("x_nexts", x_nexts, batch * n)?;
        let h = dt / self.substeps as f64;
        let len = batch * n;
        self.x[..len].copy_from_slice(xs);
        for _ in 0..self.substeps {
            for stage in 0..4 {
                self.stage_point(stage, h, len);
                dynamics.eval_batch(&self.stage_x[..len], us, &mut self.k[stage][..len])?;
            }
            self.advance(h, len);
        }
        check_finite("RK4 state", &self.x[..len])?;
        x_nexts.copy_from_slice(&self.x[..len]);
        Ok(())
    }

    /// [`Rk4::step_with_sensitivities`] for every row of `xs` and `us`; the sensitivities are
    /// stacked (`batch x n x n` and `batch x n x m`).
    #[expect(
        clippy::too_many_arguments,
        reason = "the operands of one integration step (model, state, input, interval, outputs)"
    )]
    pub fn step_batch_with_sensitivities<D: Dynamics + ?Sized>(
        &mut self,
        dynamics: &mut D,
        xs: &[f64],
        us: &[f64],
        dt: f64,
        x_nexts: &mut [f64],
        a_out: &mut [f64],
        b_out: &mut [f64],
    ) -> Result<()> {
        self.sensitivities(dynamics, xs, us, dt, x_nexts, a_out, b_out, &Never)
    }

    /// [`Rk4::step_batch_with_sensitivities`], asking `interrupt` before every RK stage (what
    /// the MPC's step budget stops a linearization with, one batched stage late at most); once
    /// it is requested the step stops with [`DynamicsError::Interrupted`] and the outputs are
    /// not written.
    pub fn step_batch_with_sensitivities_interruptible<D: Dynamics + ?Sized>(
        &mut self,
        dynamics: &mut D,
        xs: &[f64],
        us: &[f64],
        dt: f64,
        (x_nexts, a_out, b_out): (&mut [f64], &mut [f64], &mut [f64]),
        interrupt: &dyn Interrupt,
    ) -> Result<()> {
        self.sensitivities(dynamics, xs, us, dt, x_nexts, a_out, b_out, interrupt)
    }

    /// [`Rk4::step_batch_with_sensitivities`], asking `interrupt` before every RK stage.
    #[expect(
        clippy::too_many_arguments,
        reason = "the operands of one integration step (model, state, input, interval, outputs)"
    )]
    fn sensitivities<D: Dynamics + ?Sized>(
        &mut self,
        dynamics: &mut D,
        xs: &[f64],
        us: &[f64],
        dt: f64,
        x_nexts: &mut [f64],
        a_out: &mut [f64],
        b_out: &mut [f64],
        interrupt: &dyn Interrupt,
    ) -> Result<()> {
        let batch = self.check((dynamics.state_dim(), dynamics.input_dim()), xs, us, dt)?;
        let (n, m) = (self.n, self.m);
        check_len("x_nexts", x_nexts, batch * n)?;
        check_len("a", a_out, batch * n * n)?;
        check_len("b", b_out, batch * n * m)?;
        let h = dt / self.substeps as f64;
        let len = batch * n;
        self.x[..len].copy_from_slice(xs);
        for sub in 0..self.substeps {
            for stage in 0..4 {
                interrupt.check()?;
                let (scale, prev) = self.stage_point(stage, h, len);
                dynamics.eval_batch_with_jacobians(
                    &self.stage_x[..len],
                    us,
                    &mut self.k[stage][..len],
                    &mut self.jx[..batch * n * n],
                    &mut self.ju[..batch * n * m],
                )?;
                for bi in 0..batch {
                    let jx = &self.jx[bi * n * n..(bi + 1) * n * n];
                    let ju = &self.ju[bi * n * m..(bi + 1) * n * m];
                    match prev {
                        None => {
                            self.dkx[0][bi * n * n..(bi + 1) * n * n].copy_from_slice(jx);
                            self.dku[0][bi * n * m..(bi + 1) * n * m].copy_from_slice(ju);
                        }
                        Some(p) => {
                            // dk/dx = J (I + scale dk_p/dx) = J + scale J dk_p/dx.
                            let (lower, upper) = self.dkx.split_at_mut(stage);
                            let dkp = &lower[p][bi * n * n..(bi + 1) * n * n];
                            let out = &mut upper[0][bi * n * n..(bi + 1) * n * n];
                            matmul(jx, dkp, n, n, n, out);
                            for (o, &j) in out.iter_mut().zip(jx) {
                                *o = j + scale * *o;
                            }
                            // dk/du = scale J dk_p/du + K.
                            let (lower, upper) = self.dku.split_at_mut(stage);
                            let dkp = &lower[p][bi * n * m..(bi + 1) * n * m];
                            let out = &mut upper[0][bi * n * m..(bi + 1) * n * m];
                            matmul(jx, dkp, n, n, m, out);
                            for (o, &k) in out.iter_mut().zip(ju) {
                                *o = k + scale * *o;
                            }
                        }
                    }
                }
            }
            self.advance(h, len);
            // The substep's own sensitivities.
            let combine = |d: &[Vec<f64>; 4], i: usize| weighted_sum(h, d, i);
            let target_a = if self.substeps == 1 { &mut a_out[..] } else { &mut self.sub_a[..batch * n * n] };
            for i in 0..batch * n * n {
                target_a[i] = combine(&self.dkx, i);
            }
            for bi in 0..batch {
                for d in 0..n {
                    target_a[bi * n * n + d * n + d] += 1.0;
                }
            }
            let target_b = if self.substeps == 1 { &mut b_out[..] } else { &mut self.sub_b[..batch * n * m] };
            for i in 0..batch * n * m {
                target_b[i] = combine(&self.dku, i);
            }
            if self.substeps > 1 {
                if sub == 0 {
                    self.acc_a[..batch * n * n].copy_from_slice(&self.sub_a[..batch * n * n]);
                    self.acc_b[..batch * n * m].copy_from_slice(&self.sub_b[..batch * n * m]);
                } else {
                    // A <- A_sub A, B <- A_sub B + B_sub.
                    for bi in 0..batch {
                        let sa = &self.sub_a[bi * n * n..(bi + 1) * n * n];
                        let acc = &mut self.acc_a[bi * n * n..(bi + 1) * n * n];
                        matmul(sa, acc, n, n, n, &mut self.tmp[..n * n]);
                        acc.copy_from_slice(&self.tmp[..n * n]);
                        let accb = &mut self.acc_b[bi * n * m..(bi + 1) * n * m];
                        matmul(sa, accb, n, n, m, &mut self.tmp[..n * m]);
                        for (o, (&t, &s)) in
                            accb.iter_mut().zip(self.tmp[..n * m].iter().zip(&self.sub_b[bi * n * m..(bi + 1) * n * m]))
                        {
                            *o = t + s;
                        }
                    }
                }
            }
        }
        if self.substeps > 1 {
            a_out.copy_from_slice(&self.acc_a[..batch * n * n]);
            b_out.copy_from_slice(&self.acc_b[..batch * n * m]);
        }
        check_finite("RK4 state", &self.x[..len])?;
        check_finite("RK4 state sensitivity", a_out)?;
        x_nexts.copy_from_slice(&self.x[..len]);
        Ok(())
    }
}

impl Rk4 {
    /// Writes the point of RK stage `stage` (0 to 3) for the first `len` values into
    /// `stage_x`: `x` itself for the first stage, else `x + scale k_prev`. Returns
    /// `(scale, prev)`: `(0, None)`, then `(h/2, Some(0))`, `(h/2, Some(1))`, `(h, Some(2))`.
    fn stage_point(&mut self, stage: usize, h: f64, len: usize) -> (f64, Option<usize>) {
        let (scale, prev) = match stage {
            0 => (0.0, None),
            1 | 2 => (0.5 * h, Some(stage - 1)),
            _ => (h, Some(2)),
        };
        match prev {
            None => self.stage_x[..len].copy_from_slice(&self.x[..len]),
            Some(p) => {
                for i in 0..len {
                    self.stage_x[i] = self.x[i] + scale * self.k[p][i];
                }
            }
        }
        (scale, prev)
    }

    /// One substep on the first `len` values: `x += h/6 (k1 + 2 k2 + 2 k3 + k4)`.
    fn advance(&mut self, h: f64, len: usize) {
        for i in 0..len {
            self.x[i] += weighted_sum(h, &self.k, i);
        }
    }
}

/// `h/6 (d1 + 2 d2 + 2 d3 + d4)` at index `i`: how a substep combines its four stages.
fn weighted_sum(h: f64, d: &[Vec<f64>; 4], i: usize) -> f64 {
    h / 6.0 * (d[0][i] + 2.0 * d[1][i] + 2.0 * d[2][i] + d[3][i])
}
