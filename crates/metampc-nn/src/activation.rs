//! Hidden-layer activations with their first and second derivatives.
//!
//! The second derivative is what Hessian-vector products (second-order MAML) need. Each function
//! matches PyTorch's definition and autograd: `relu'(0) = 0`; softplus is torch's default
//! (`beta = 1`, `threshold = 20`: the identity, with derivative exactly 1, above the threshold).

use metampc_core::Real;

use crate::simd::{Kernel, active_path, run_on};

/// Activation applied after every hidden layer (the output layer is linear).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Activation {
    /// `max(z, 0)`, the authors' choice.
    #[default]
    Relu,
    /// `tanh(z)`.
    Tanh,
    /// `z * sigmoid(z)` (SiLU, also called Swish).
    Silu,
    /// `ln(1 + e^z)` (identity above 20, as torch).
    Softplus,
}

const SOFTPLUS_THRESHOLD: f64 = 20.0;

#[inline(always)]
fn sigmoid<T: Real>(z: T) -> T {
    T::ONE / (T::ONE + (-z).exp())
}

impl Activation {
    /// The name used in files and in Python (`"relu"`, `"tanh"`, `"silu"`, `"softplus"`).
    pub fn name(self) -> &'static str {
        match self {
            Activation::Relu => "relu",
            Activation::Tanh => "tanh",
            Activation::Silu => "silu",
            Activation::Softplus => "softplus",
        }
    }

    /// Parses a name written by [`Activation::name`] (`"swish"` is accepted for SiLU).
    pub fn from_name(name: &str) -> Option<Self> {
        match name.to_ascii_lowercase().as_str() {
            "relu" => Some(Activation::Relu),
            "tanh" => Some(Activation::Tanh),
            "silu" | "swish" => Some(Activation::Silu),
            "softplus" => Some(Activation::Softplus),
            _ => None,
        }
    }

    /// `sigma(z)`.
    #[inline]
    pub fn value<T: Real>(self, z: T) -> T {
        match self {
            Activation::Relu => {
                if z > T::ZERO {
                    z
                } else {
                    T::ZERO
                }
            }
            Activation::Tanh => z.tanh(),
            Activation::Silu => z * sigmoid(z),
            Activation::Softplus => {
                if z > T::from_f64(SOFTPLUS_THRESHOLD) {
                    z
                } else {
                    z.exp().ln_1p()
                }
            }
        }
    }

    /// `sigma'(z)`.
    #[inline]
    pub fn derivative<T: Real>(self, z: T) -> T {
        let one = T::ONE;
        match self {
            Activation::Relu => {
                if z > T::ZERO {
                    one
                } else {
                    T::ZERO
                }
            }
            Activation::Tanh => {
                let t = z.tanh();
                one - t * t
            }
            Activation::Silu => {
                let s = sigmoid(z);
                s * (one + z * (one - s))
            }
            Activation::Softplus => {
                if z > T::from_f64(SOFTPLUS_THRESHOLD) {
                    one
                } else {
                    sigmoid(z)
                }
            }
        }
    }

    /// `sigma''(z)` (zero almost everywhere for ReLU).
    #[inline]
    pub fn second_derivative<T: Real>(self, z: T) -> T {
        let (one, two) = (T::ONE, T::from_f64(2.0));
        match self {
            Activation::Relu => T::ZERO,
            Activation::Tanh => {
                let t = z.tanh();
                -two * t * (one - t * t)
            }
            Activation::Silu => {
                let s = sigmoid(z);
                s * (one - s) * (two + z * (one - two * s))
            }
            Activation::Softplus => {
                if z > T::from_f64(SOFTPLUS_THRESHOLD) {
                    T::ZERO
                } else {
                    let s = sigmoid(z);
                    s * (one - s)
                }
            }
        }
    }

    /// True when `sigma''` vanishes identically, so Hessian-vector products can skip its term.
    pub fn is_piecewise_linear(self) -> bool {
        matches!(self, Activation::Relu)
    }

    /// Applies `sigma` elementwise: `out[i] = sigma(z[i])`, on the active instruction set.
    pub(crate) fn apply<T: Real>(self, z: &[T], out: &mut [T]) {
        run_on(active_path(), Apply { activation: self, z, out });
    }

    /// Multiplies `values` elementwise by `sigma'(z)`, on the active instruction set.
    pub(crate) fn scale_by_derivative<T: Real>(self, z: &[T], values: &mut [T]) {
        run_on(active_path(), ScaleByDerivative { activation: self, z, values });
    }
}

/// [`Activation::apply`] as a [`Kernel`].
struct Apply<'a, T> {
    activation: Activation,
    z: &'a [T],
    out: &'a mut [T],
}

impl<T: Real> Kernel for Apply<'_, T> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        let Apply { activation, z, out } = self;
        match activation {
            Activation::Relu => {
                for (o, &v) in out.iter_mut().zip(z) {
                    *o = v.max(T::ZERO);
                }
            }
            _ => {
                for (o, &v) in out.iter_mut().zip(z) {
                    *o = activation.value(v);
                }
            }
        }
    }
}

/// [`Activation::scale_by_derivative`] as a [`Kernel`]. ReLU's mask is a select, not a branch:
/// the signs of pre-activations are random, and a mispredicted branch per entry cost more than
/// the rest of the loop.
struct ScaleByDerivative<'a, T> {
    activation: Activation,
    z: &'a [T],
    values: &'a mut [T],
}

impl<T: Real> Kernel for ScaleByDerivative<'_, T> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        let ScaleByDerivative { activation, z, values } = self;
        match activation {
            Activation::Relu => {
                for (v, &zi) in values.iter_mut().zip(z) {
                    *v = if zi <= T::ZERO { T::ZERO } else { *v };
                }
            }
            _ => {
                for (v, &zi) in values.iter_mut().zip(z) {
                    *v *= activation.derivative(zi);
                }
            }
        }
    }
}

impl std::fmt::Display for Activation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_match_finite_differences() {
        let h = 1e-6;
        for act in [Activation::Tanh, Activation::Silu, Activation::Softplus, Activation::Relu] {
            for &z in &[-3.1, -0.7, 0.3, 1.9, 4.2] {
                let d1 = (act.value(z + h) - act.value(z - h)) / (2.0 * h);
                let d2 = (act.derivative(z + h) - act.derivative(z - h)) / (2.0 * h);
                assert!((d1 - act.derivative(z)).abs() < 1e-8, "{act} first at {z}");
                assert!((d2 - act.second_derivative(z)).abs() < 1e-8, "{act} second at {z}");
            }
        }
    }

    #[test]
    fn names_round_trip() {
        for act in [Activation::Relu, Activation::Tanh, Activation::Silu, Activation::Softplus] {
            assert_eq!(Activation::from_name(act.name()), Some(act));
        }
        assert_eq!(Activation::from_name("swish"), Some(Activation::Silu));
        assert_eq!(Activation::from_name("gelu"), None);
    }
}
