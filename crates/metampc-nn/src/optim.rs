//! First-order optimizers with PyTorch's exact update rules.
//!
//! Both follow torch's single-tensor implementations operation by operation, so a run of steps
//! reproduces `torch.optim` to rounding. With gradient `g`, parameters `p` and step count `t`:
//!
//! **SGD** (`torch.optim.SGD`): `g += wd p`; with momentum `mu`, `buf = g` on the first step and
//! `buf = mu buf + (1 - dampening) g` after; the step direction is `g + mu buf` (Nesterov) or `buf`;
//! `p -= lr * direction`.
//!
//! **Adam** (`torch.optim.Adam`, or AdamW with decoupled weight decay): `g += wd p` (Adam) or
//! `p *= 1 - lr wd` (AdamW); `m = lerp(m, g, 1 - beta1)`, `v = beta2 v + (1 - beta2) g^2`;
//! `p -= (lr / (1 - beta1^t)) m / (sqrt(v) / sqrt(1 - beta2^t) + eps)`, the division by
//! `sqrt(1 - beta2^t)` taken as a product with its reciprocal (one rounding of difference).
//!
//! A step whose gradient (or current parameters) contain a NaN or infinity is refused with an
//! error, leaving parameters and optimizer state exactly as they were: a bad batch can never put
//! NaN into the weights. So is a step with finite inputs whose *result* would not be finite
//! (gradients of 1e308 with a learning rate of 1e10 overflow): [`NnError::NonFiniteStep`].
//! Checking that costs two scans, not a copy: from the largest magnitudes of the gradient and
//! the parameters and running bounds on the moments (each new moment is a convex combination
//! of the old one and the gradient, so `max(bound, |g|)` bounds it), a bound on every
//! intermediate and on the new parameters is computed in `f64`; only when it is not comfortably
//! finite is the step taken on copies and checked entry by entry, which never happens in
//! training. The finite steps are torch's bit for bit either way. The state (momentum buffer, Adam moments and step count) persists across
//! calls until [`Optimizer::reset`].

use crate::error::{NnError, Result, Shape, all_finite, check_finite};
use crate::simd::{Kernel, active_path, run_on};
use metampc_core::{Dtype, InvalidSetting, NonFinite, Real};

/// An optimizer updating a flat parameter vector of `T` in place. The settings are `f64`; each
/// step rounds the constants it derives from them to `T` once, as torch does with its Python
/// float hyperparameters on a float32 tensor.
pub trait Optimizer<T: Real = f64> {
    /// One update of `params` with `grads` (same length). Refuses non-finite input.
    fn step(&mut self, params: &mut [T], grads: &[T]) -> Result<()>;
    /// Forgets all state, as if newly constructed.
    fn reset(&mut self);
    /// Current learning rate.
    fn learning_rate(&self) -> f64;
    /// Changes the learning rate, keeping the state (as editing torch's `param_groups`).
    fn set_learning_rate(&mut self, lr: f64) -> Result<()>;
}

/// Checks the shapes and that both are finite; returns `(max |params|, max |grads|)`, read in
/// the same passes as the checks.
fn check_step<T: Real>(params: &[T], grads: &[T], state_len: Option<usize>) -> Result<(f64, f64)> {
    if grads.len() != params.len() {
        return Err(NnError::ShapeMismatch {
            what: "gradient",
            expected: Shape(vec![params.len()]),
            actual: Shape(vec![grads.len()]),
        });
    }
    if let Some(n) = state_len {
        if n != params.len() {
            return Err(NnError::ShapeMismatch {
                what: "parameters (optimizer state was built for another size; reset it)",
                expected: Shape(vec![n]),
                actual: Shape(vec![params.len()]),
            });
        }
    }
    let Some(g_max) = finite_max_abs(grads) else {
        let index = grads.iter().position(|g| !g.is_finite()).unwrap_or(0);
        return Err(NnError::NonFiniteGradient { index });
    };
    let Some(p_max) = finite_max_abs(params) else {
        let index = params.iter().position(|v| !v.is_finite()).unwrap_or(0);
        return Err(NnError::from(NonFinite { what: "parameters", index }));
    };
    Ok((p_max, g_max))
}

/// The largest `|x|` of values known to be finite (infinite otherwise, the bound that sends a
/// step down the checked path): the moment and buffer bounds after a checked step or a restore.
fn max_abs<T: Real>(values: &[T]) -> f64 {
    finite_max_abs(values).unwrap_or(f64::INFINITY)
}

/// The largest `|x|`, or `None` if an entry is not finite: a step's finiteness check and its
/// bound in one pass, on the active instruction set (as two scalar passes each over params and
/// grads, they took about a tenth of a float32 fine-tuning update on AVX-512).
fn finite_max_abs<T: Real>(values: &[T]) -> Option<f64> {
    run_on(active_path(), FiniteMaxAbs(values))
}

/// [`finite_max_abs`] as a [`Kernel`]: sixteen running maxima and sixteen sums of `x * 0` (zero
/// for every finite `x`, NaN from an infinite or NaN one), so that neither waits on a latency;
/// one vector's worth on AVX-512 in `f32`.
struct FiniteMaxAbs<'a, T>(&'a [T]);

impl<T: Real> Kernel for FiniteMaxAbs<'_, T> {
    type Output = Option<f64>;
    #[inline(always)]
    fn run(self) -> Option<f64> {
        const LANES: usize = 16;
        let mut max = [T::ZERO; LANES];
        let mut zeros = [T::ZERO; LANES];
        let chunks = self.0.chunks_exact(LANES);
        let tail = chunks.remainder();
        for chunk in chunks {
            for j in 0..LANES {
                let a = chunk[j].abs();
                max[j] = if a > max[j] { a } else { max[j] };
                zeros[j] += chunk[j] * T::ZERO;
            }
        }
        if !zeros.iter().chain(tail).all(|v| v.is_finite()) {
            return None;
        }
        Some(max.iter().chain(tail).fold(0.0f64, |m, &v| m.max(v.abs().to_f64())))
    }
}

/// Below this every bound is safely finite in `T` (products of two such stay below `T::MAX`:
/// 1e150 for `f64`, 1e15 for `f32`, whose largest value is 3.4e38).
fn safe_bound<T: Real>() -> f64 {
    match T::DTYPE {
        Dtype::Float64 => 1e150,
        Dtype::Float32 => 1e15,
    }
}

/// `Err(NonFiniteStep)` naming the first non-finite entry of any of `slices`.
fn first_non_finite<T: Real>(slices: &[&[T]]) -> Option<usize> {
    for s in slices {
        if !all_finite(s) {
            return s.iter().position(|v| !v.is_finite());
        }
    }
    None
}

fn check_lr(lr: f64) -> Result<()> {
    if lr.is_finite() && lr >= 0.0 {
        Ok(())
    } else {
        Err(NnError::from(InvalidSetting::value("lr", lr.to_string(), "must be finite and >= 0")))
    }
}

fn check_nonneg(name: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(NnError::from(InvalidSetting::value(name, value.to_string(), "must be finite and >= 0")))
    }
}

/// Settings of [`Sgd`]; defaults are torch's (`lr = 1e-3`, everything else off).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SgdConfig {
    /// Learning rate.
    pub lr: f64,
    /// Momentum factor (0 disables the buffer).
    pub momentum: f64,
    /// Dampening of the momentum update.
    pub dampening: f64,
    /// L2 penalty added to the gradient.
    pub weight_decay: f64,
    /// Nesterov momentum (needs `momentum > 0` and `dampening = 0`).
    pub nesterov: bool,
}

impl Default for SgdConfig {
    fn default() -> Self {
        Self { lr: 1e-3, momentum: 0.0, dampening: 0.0, weight_decay: 0.0, nesterov: false }
    }
}

impl SgdConfig {
    /// Checks every setting.
    pub fn validate(&self) -> Result<()> {
        check_lr(self.lr)?;
        check_nonneg("momentum", self.momentum)?;
        check_nonneg("dampening", self.dampening)?;
        check_nonneg("weight_decay", self.weight_decay)?;
        if self.nesterov && (self.momentum <= 0.0 || self.dampening != 0.0) {
            return Err(NnError::from(InvalidSetting::value(
                "nesterov",
                "true",
                "requires momentum > 0 and dampening = 0",
            )));
        }
        Ok(())
    }
}

/// Stochastic gradient descent, as `torch.optim.SGD`.
#[derive(Clone, Debug)]
pub struct Sgd<T: Real = f64> {
    config: SgdConfig,
    buffer: Vec<T>,
    has_buffer: bool,
    /// A bound on `|buffer|` (see the module docs).
    buffer_bound: f64,
}

impl<T: Real> Sgd<T> {
    /// An optimizer with `config`, checked here once (the settings cannot change afterwards).
    pub fn new(config: SgdConfig) -> Result<Self> {
        config.validate()?;
        Ok(Self { config, buffer: Vec::new(), has_buffer: false, buffer_bound: 0.0 })
    }
    /// The settings.
    pub fn config(&self) -> &SgdConfig {
        &self.config
    }
}

impl<T: Real> Optimizer<T> for Sgd<T> {
    fn step(&mut self, params: &mut [T], grads: &[T]) -> Result<()> {
        let (p_max, g_max) = check_step(params, grads, self.has_buffer.then_some(self.buffer.len()))?;
        let SgdConfig { lr, momentum, dampening, weight_decay, .. } = self.config;
        let d = g_max + weight_decay * p_max;
        let b = momentum * self.buffer_bound + (1.0 - dampening).abs() * d;
        let bound = p_max + lr * (d + momentum * b);
        if d.max(b).max(bound) < safe_bound::<T>() {
            self.buffer_bound = if momentum != 0.0 { b } else { 0.0 };
            self.apply(params, grads);
            return Ok(());
        }
        // Rare: take the step on copies and keep it only if everything stayed finite.
        let (old_params, old_buffer, old_has) = (params.to_vec(), self.buffer.clone(), self.has_buffer);
        self.apply(params, grads);
        if let Some(index) = first_non_finite(&[params, &self.buffer]) {
            params.copy_from_slice(&old_params);
            self.buffer = old_buffer;
            self.has_buffer = old_has;
            return Err(NnError::NonFiniteStep { index });
        }
        self.buffer_bound = max_abs(&self.buffer);
        Ok(())
    }

    fn reset(&mut self) {
        self.buffer.clear();
        self.has_buffer = false;
        self.buffer_bound = 0.0;
    }

    fn learning_rate(&self) -> f64 {
        self.config.lr
    }

    fn set_learning_rate(&mut self, lr: f64) -> Result<()> {
        check_lr(lr)?;
        self.config.lr = lr;
        Ok(())
    }
}

impl<T: Real> Sgd<T> {
    /// torch's update, in place (inputs checked by the caller).
    fn apply(&mut self, params: &mut [T], grads: &[T]) {
        let SgdConfig { lr, momentum, dampening, weight_decay, nesterov } = self.config;
        if momentum != 0.0 && !self.has_buffer {
            self.buffer.resize(params.len(), T::ZERO);
        }
        let (lr, momentum_t, weight_decay_t) = (T::from_f64(lr), T::from_f64(momentum), T::from_f64(weight_decay));
        let undamped = T::from_f64(1.0 - dampening);
        for (i, (p, &g)) in params.iter_mut().zip(grads).enumerate() {
            let mut d = if weight_decay != 0.0 { g + weight_decay_t * *p } else { g };
            if momentum != 0.0 {
                let buf = &mut self.buffer[i];
                *buf = if self.has_buffer { *buf * momentum_t + undamped * d } else { d };
                d = if nesterov { d + momentum_t * *buf } else { *buf };
            }
            *p += -lr * d;
        }
        if momentum != 0.0 {
            self.has_buffer = true;
        }
    }
}

/// Settings of [`Adam`]; defaults are torch's (`lr = 1e-3`, betas `(0.9, 0.999)`, `eps = 1e-8`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct AdamConfig {
    /// Learning rate.
    pub lr: f64,
    /// Decay of the first moment.
    pub beta1: f64,
    /// Decay of the second moment.
    pub beta2: f64,
    /// Added to the denominator for stability.
    pub eps: f64,
    /// Weight decay (L2 in the gradient for Adam, decoupled for AdamW).
    pub weight_decay: f64,
    /// Decoupled weight decay (`torch.optim.AdamW`).
    pub decoupled_weight_decay: bool,
}

impl Default for AdamConfig {
    fn default() -> Self {
        Self { lr: 1e-3, beta1: 0.9, beta2: 0.999, eps: 1e-8, weight_decay: 0.0, decoupled_weight_decay: false }
    }
}

impl AdamConfig {
    /// The defaults with learning rate `lr` (not validated; `step` validates).
    pub fn with_lr(lr: f64) -> Self {
        Self { lr, ..Self::default() }
    }
    /// Checks every setting.
    pub fn validate(&self) -> Result<()> {
        check_lr(self.lr)?;
        for (name, beta) in [("beta1", self.beta1), ("beta2", self.beta2)] {
            if !(0.0..1.0).contains(&beta) {
                return Err(NnError::from(InvalidSetting::value(name, beta.to_string(), "must be in [0, 1)")));
            }
        }
        if !(self.eps.is_finite() && self.eps > 0.0) {
            return Err(NnError::from(InvalidSetting::value("eps", self.eps.to_string(), "must be finite and > 0")));
        }
        check_nonneg("weight_decay", self.weight_decay)
    }
}

/// The per-step constants of Adam and its elementwise update, specialized on the two branches
/// of torch's kernel (L2 weight decay, and which form of `lerp`) so the loop is branch-free and
/// vectorizes.
struct AdamStep<T> {
    lerp_weight: T,
    beta2: T,
    /// `1 - beta2`, rounded once (torch's `value=1 - beta2` scalar).
    one_minus_beta2: T,
    step_size: T,
    inv_bias_correction2_sqrt: T,
    eps: T,
    weight_decay: T,
}

impl<T: Real> AdamStep<T> {
    #[inline(always)]
    fn apply<const L2: bool, const LOW_WEIGHT: bool>(
        &self,
        params: &mut [T],
        grads: &[T],
        exp_avg: &mut [T],
        exp_avg_sq: &mut [T],
    ) {
        let n = params.len();
        let (grads, exp_avg, exp_avg_sq) = (&grads[..n], &mut exp_avg[..n], &mut exp_avg_sq[..n]);
        let w = self.lerp_weight;
        for i in 0..n {
            let p = params[i];
            let g = if L2 { grads[i] + self.weight_decay * p } else { grads[i] };
            let m = exp_avg[i];
            // torch's lerp: start + w (end - start) for w < 0.5, else end - (end - start)(1 - w).
            let m = if LOW_WEIGHT { m + w * (g - m) } else { g - (g - m) * (T::ONE - w) };
            let v = exp_avg_sq[i] * self.beta2 + self.one_minus_beta2 * g * g;
            // torch divides by sqrt(1 - beta2^t); multiplying by its reciprocal differs by at most
            // one rounding and saves a division per parameter.
            let denom = v.sqrt() * self.inv_bias_correction2_sqrt + self.eps;
            params[i] = p + -self.step_size * m / denom;
            exp_avg[i] = m;
            exp_avg_sq[i] = v;
        }
    }
}

/// The operands of one Adam update.
struct AdamUpdate<'a, T> {
    constants: &'a AdamStep<T>,
    params: &'a mut [T],
    grads: &'a [T],
    exp_avg: &'a mut [T],
    exp_avg_sq: &'a mut [T],
}

/// [`AdamStep::apply`] as a [`Kernel`], compiled for the active instruction set.
struct AdamKernel<'a, T, const L2: bool, const LOW_WEIGHT: bool>(AdamUpdate<'a, T>);

impl<T: Real, const L2: bool, const LOW_WEIGHT: bool> Kernel for AdamKernel<'_, T, L2, LOW_WEIGHT> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        let AdamUpdate { constants, params, grads, exp_avg, exp_avg_sq } = self.0;
        constants.apply::<L2, LOW_WEIGHT>(params, grads, exp_avg, exp_avg_sq);
    }
}

/// Adam (or AdamW), as `torch.optim.Adam` / `torch.optim.AdamW`.
#[derive(Clone, Debug)]
pub struct Adam<T: Real = f64> {
    config: AdamConfig,
    exp_avg: Vec<T>,
    exp_avg_sq: Vec<T>,
    steps: u64,
    /// Bounds on `|exp_avg|` and `exp_avg_sq` (see the module docs).
    moment_bounds: (f64, f64),
}

impl<T: Real> Adam<T> {
    /// An optimizer with `config`, checked here once (the settings cannot change afterwards).
    /// The moments are allocated at the first step, or up front with [`Adam::with_capacity`].
    pub fn new(config: AdamConfig) -> Result<Self> {
        Self::with_capacity(config, 0)
    }
    /// An optimizer whose state for `num_params` parameters is allocated now, so that no step
    /// ever allocates.
    pub fn with_capacity(config: AdamConfig, num_params: usize) -> Result<Self> {
        config.validate()?;
        Ok(Self {
            config,
            exp_avg: Vec::with_capacity(num_params),
            exp_avg_sq: Vec::with_capacity(num_params),
            steps: 0,
            moment_bounds: (0.0, 0.0),
        })
    }
    /// The settings.
    pub fn config(&self) -> &AdamConfig {
        &self.config
    }
    /// Steps taken since construction or the last reset.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// The first and second moment estimates (empty before the first step).
    pub fn moments(&self) -> (&[T], &[T]) {
        (&self.exp_avg, &self.exp_avg_sq)
    }
    /// Restores a state saved from [`Adam::moments`] and [`Adam::steps`].
    pub fn set_state(&mut self, exp_avg: &[T], exp_avg_sq: &[T], steps: u64) -> Result<()> {
        if exp_avg.len() != exp_avg_sq.len() {
            return Err(NnError::ShapeMismatch {
                what: "exp_avg_sq",
                expected: Shape(vec![exp_avg.len()]),
                actual: Shape(vec![exp_avg_sq.len()]),
            });
        }
        check_finite("exp_avg", exp_avg)?;
        check_finite("exp_avg_sq", exp_avg_sq)?;
        self.exp_avg.clear();
        self.exp_avg.extend_from_slice(exp_avg);
        self.exp_avg_sq.clear();
        self.exp_avg_sq.extend_from_slice(exp_avg_sq);
        self.steps = steps;
        self.moment_bounds = (max_abs(exp_avg), max_abs(exp_avg_sq));
        Ok(())
    }
}

impl<T: Real> Optimizer<T> for Adam<T> {
    fn step(&mut self, params: &mut [T], grads: &[T]) -> Result<()> {
        let (p_max, g_max) = check_step(params, grads, (self.steps > 0).then_some(self.exp_avg.len()))?;
        if self.steps == 0 {
            self.exp_avg.clear();
            self.exp_avg.resize(params.len(), T::ZERO);
            self.exp_avg_sq.clear();
            self.exp_avg_sq.resize(params.len(), T::ZERO);
            self.moment_bounds = (0.0, 0.0);
        }
        let AdamConfig { lr, beta1, eps, weight_decay, .. } = self.config;
        let t = (self.steps + 1) as f64;
        let g = g_max + weight_decay * p_max;
        let m = self.moment_bounds.0.max(g);
        let v = self.moment_bounds.1.max(g * g);
        // |step| <= (lr / (1 - beta1^t)) |m| / eps; AdamW also scales p by |1 - lr wd|.
        let bound = p_max * (1.0 + lr * weight_decay) + lr / (1.0 - beta1.powf(t)) * m / eps;
        if (self.moment_bounds.0 + g).max(v).max(bound) < safe_bound::<T>() {
            self.moment_bounds = (m, v);
            self.apply(params, grads);
            return Ok(());
        }
        // Rare: take the step on copies and keep it only if everything stayed finite.
        let old = (params.to_vec(), self.exp_avg.clone(), self.exp_avg_sq.clone(), self.steps);
        self.apply(params, grads);
        if let Some(index) = first_non_finite(&[params, &self.exp_avg, &self.exp_avg_sq]) {
            params.copy_from_slice(&old.0);
            (self.exp_avg, self.exp_avg_sq, self.steps) = (old.1, old.2, old.3);
            return Err(NnError::NonFiniteStep { index });
        }
        self.moment_bounds = (max_abs(&self.exp_avg), max_abs(&self.exp_avg_sq));
        Ok(())
    }

    fn reset(&mut self) {
        self.exp_avg.clear();
        self.exp_avg_sq.clear();
        self.steps = 0;
        self.moment_bounds = (0.0, 0.0);
    }

    fn learning_rate(&self) -> f64 {
        self.config.lr
    }

    fn set_learning_rate(&mut self, lr: f64) -> Result<()> {
        check_lr(lr)?;
        self.config.lr = lr;
        Ok(())
    }
}

impl<T: Real> Adam<T> {
    /// torch's update, in place (inputs checked, moments sized by the caller).
    fn apply(&mut self, params: &mut [T], grads: &[T]) {
        self.steps += 1;
        let AdamConfig { lr, beta1, beta2, eps, weight_decay, decoupled_weight_decay } = self.config;
        let t = self.steps as f64;
        let step_size = lr / (1.0 - beta1.powf(t));
        let bias_correction2_sqrt = (1.0 - beta2.powf(t)).sqrt();
        let constants = AdamStep {
            lerp_weight: T::from_f64(1.0 - beta1),
            beta2: T::from_f64(beta2),
            one_minus_beta2: T::from_f64(1.0 - beta2),
            step_size: T::from_f64(step_size),
            inv_bias_correction2_sqrt: T::from_f64(1.0 / bias_correction2_sqrt),
            eps: T::from_f64(eps),
            weight_decay: T::from_f64(weight_decay),
        };
        if weight_decay != 0.0 && decoupled_weight_decay {
            let decay = T::from_f64(1.0 - lr * weight_decay);
            for p in params.iter_mut() {
                *p *= decay;
            }
        }
        let (exp_avg, exp_avg_sq) = (&mut self.exp_avg[..], &mut self.exp_avg_sq[..]);
        let update = AdamUpdate { constants: &constants, params, grads, exp_avg, exp_avg_sq };
        // Elementwise, so every instruction set gives the same bits (module docs of `simd`).
        let path = active_path();
        match (weight_decay != 0.0 && !decoupled_weight_decay, 1.0 - beta1 < 0.5) {
            (false, true) => run_on(path, AdamKernel::<T, false, true>(update)),
            (false, false) => run_on(path, AdamKernel::<T, false, false>(update)),
            (true, true) => run_on(path, AdamKernel::<T, true, true>(update)),
            (true, false) => run_on(path, AdamKernel::<T, true, false>(update)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adam_first_step_moves_each_parameter_by_lr() {
        // After one step m/sqrt(v) = sign(g) with bias correction, so |dp| = lr (up to eps).
        let mut adam = Adam::new(AdamConfig::with_lr(0.01)).unwrap();
        let mut p = vec![1.0, -2.0, 0.5];
        adam.step(&mut p, &[3.0, -0.1, 7.0]).unwrap();
        assert!((p[0] - 0.99).abs() < 1e-9 && (p[1] + 1.99).abs() < 1e-9 && (p[2] - 0.49).abs() < 1e-9, "{p:?}");
    }

    #[test]
    fn non_finite_gradients_are_refused_and_leave_everything_unchanged() {
        let mut adam = Adam::new(AdamConfig::default()).unwrap();
        let mut p = vec![1.0, 2.0];
        adam.step(&mut p, &[0.1, 0.2]).unwrap();
        let (before_p, before_state) = (p.clone(), adam.clone());
        assert!(matches!(adam.step(&mut p, &[f64::NAN, 0.2]), Err(NnError::NonFiniteGradient { index: 0 })));
        assert!(matches!(adam.step(&mut p, &[0.1, f64::INFINITY]), Err(NnError::NonFiniteGradient { index: 1 })));
        assert_eq!(p, before_p);
        assert_eq!(adam.moments(), before_state.moments());
        assert_eq!(adam.steps(), 1);
        let mut sgd = Sgd::new(SgdConfig::default()).unwrap();
        assert!(sgd.step(&mut p, &[f64::NAN, 0.0]).is_err());
        assert_eq!(p, before_p);
    }

    #[test]
    fn configs_are_validated() {
        let adam = AdamConfig::default();
        assert!(AdamConfig { lr: -1.0, ..adam }.validate().is_err());
        assert!(AdamConfig { beta2: 1.0, ..adam }.validate().is_err());
        assert!(AdamConfig { eps: 0.0, ..adam }.validate().is_err());
        let sgd = SgdConfig::default();
        assert!(SgdConfig { nesterov: true, ..sgd }.validate().is_err());
        assert!(SgdConfig { momentum: 0.9, nesterov: true, ..sgd }.validate().is_ok());
        assert!(Adam::<f64>::new(AdamConfig { lr: f64::NAN, ..AdamConfig::default() }).is_err());
        assert!(Sgd::<f64>::new(SgdConfig { momentum: -1.0, ..SgdConfig::default() }).is_err());
    }

    #[test]
    fn sgd_momentum_matches_hand_computation() {
        let mut sgd = Sgd::new(SgdConfig { lr: 0.1, momentum: 0.9, ..SgdConfig::default() }).unwrap();
        let mut p = vec![1.0];
        sgd.step(&mut p, &[1.0]).unwrap(); // buf = 1, p = 0.9
        sgd.step(&mut p, &[1.0]).unwrap(); // buf = 1.9, p = 0.71
        assert!((p[0] - 0.71).abs() < 1e-15);
        sgd.reset();
        sgd.step(&mut p, &[1.0]).unwrap(); // buf = 1 again
        assert!((p[0] - 0.61).abs() < 1e-15);
    }
}
