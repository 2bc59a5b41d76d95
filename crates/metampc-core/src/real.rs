//! The floating-point types the networks compute in: `f64` (the default, and what the MPC uses)
//! and `f32` (torch's default dtype, with twice the numbers per vector register).
//!
//! [`Real`] is the small set of scalar operations the kernels need, each mapped to the type's own
//! `std` function (so `f32` arithmetic stays `f32`: no hidden round trip through `f64`), plus the
//! vector operations of [`pulp::Simd`] for the explicit-vector kernels. Constants that appear in
//! formulas are written once in `f64` and converted with [`Real::from_f64`], which rounds to
//! nearest: the same constant torch gets when it reads a Python float into a float32 tensor.

use std::fmt::{Debug, Display};
use std::iter::Sum;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

use pulp::Simd;

/// `f32` or `f64`: the scalar operations and vectors of the network kernels.
pub trait Real:
    Copy
    + pulp::bytemuck::Pod
    + Send
    + Sync
    + 'static
    + Debug
    + Display
    + Default
    + PartialEq
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + Sum
{
    /// The element type's name as numpy and safetensors spell it (`"float32"`, `"float64"`).
    const DTYPE: Dtype;
    /// `0`.
    const ZERO: Self;
    /// `1`.
    const ONE: Self;
    /// Machine epsilon (the gap between 1 and the next number).
    const EPSILON: Self;
    /// The largest finite value.
    const MAX: Self;

    /// `x` rounded to the nearest value of this type (exact for `f64`).
    fn from_f64(x: f64) -> Self;
    /// The exact `f64` value of `self`.
    fn to_f64(self) -> f64;
    /// `self * a + b` with one rounding.
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// `e^self`.
    fn exp(self) -> Self;
    /// `ln(1 + self)`.
    fn ln_1p(self) -> Self;
    /// Hyperbolic tangent.
    fn tanh(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// The larger of the two (the other one when either is NaN, as `f64::max`).
    fn max(self, other: Self) -> Self;
    /// `self^n`.
    fn powi(self, n: i32) -> Self;
    /// Neither NaN nor infinite.
    fn is_finite(self) -> bool;

    /// This type's vector of `S`.
    type Vector<S: Simd>: Copy;
    /// Numbers per vector of `S`.
    fn lanes<S: Simd>() -> usize;
    /// A vector with every lane `x`.
    fn splat<S: Simd>(simd: S, x: Self) -> Self::Vector<S>;
    /// `a * b + c` lane by lane, one rounding each (FMA on the vector paths).
    fn vector_mul_add<S: Simd>(simd: S, a: Self::Vector<S>, b: Self::Vector<S>, c: Self::Vector<S>) -> Self::Vector<S>;
    /// `a + b` lane by lane.
    fn vector_add<S: Simd>(simd: S, a: Self::Vector<S>, b: Self::Vector<S>) -> Self::Vector<S>;
    /// The sum of the lanes.
    fn vector_sum<S: Simd>(simd: S, a: Self::Vector<S>) -> Self;
    /// `values` as whole vectors, and the numbers left over.
    fn as_vectors<S: Simd>(values: &[Self]) -> (&[Self::Vector<S>], &[Self]);
    /// `values` as whole mutable vectors, and the numbers left over.
    fn as_mut_vectors<S: Simd>(values: &mut [Self]) -> (&mut [Self::Vector<S>], &mut [Self]);
}

/// The element type of a network's parameters and buffers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Dtype {
    /// IEEE single precision, torch's default: twice the numbers per vector register.
    Float32,
    /// IEEE double precision, what the MPC computes in.
    #[default]
    Float64,
}

impl Dtype {
    /// Every dtype.
    pub const ALL: [Dtype; 2] = [Dtype::Float32, Dtype::Float64];

    /// The name numpy and torch use: `"float32"`, `"float64"`.
    pub fn name(self) -> &'static str {
        match self {
            Dtype::Float32 => "float32",
            Dtype::Float64 => "float64",
        }
    }

    /// Parses a [`Dtype::name`] (also `"f32"`/`"f64"`, and safetensors' `"F32"`/`"F64"`).
    pub fn from_name(name: &str) -> Option<Dtype> {
        match name.trim().to_ascii_lowercase().as_str() {
            "float32" | "f32" => Some(Dtype::Float32),
            "float64" | "f64" => Some(Dtype::Float64),
            _ => None,
        }
    }

    /// Whether this is the default, [`Dtype::Float64`] (for settings that leave the default out
    /// of their serialized form, so that it hashes as before the setting existed).
    pub fn is_float64(&self) -> bool {
        *self == Dtype::Float64
    }

    /// Bytes per number.
    pub fn size(self) -> usize {
        match self {
            Dtype::Float32 => 4,
            Dtype::Float64 => 8,
        }
    }
}

impl Display for Dtype {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

macro_rules! impl_real {
    ($t:ty, $dtype:expr, $vector:ident, $splat:ident, $mul_add:ident, $add:ident, $sum:ident, $as:ident, $as_mut:ident, $lanes:ident) => {
        impl Real for $t {
            const DTYPE: Dtype = $dtype;
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            const EPSILON: Self = <$t>::EPSILON;
            const MAX: Self = <$t>::MAX;

            #[inline(always)]
            fn from_f64(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                <$t>::mul_add(self, a, b)
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn exp(self) -> Self {
                <$t>::exp(self)
            }
            #[inline(always)]
            fn ln_1p(self) -> Self {
                <$t>::ln_1p(self)
            }
            #[inline(always)]
            fn tanh(self) -> Self {
                <$t>::tanh(self)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn max(self, other: Self) -> Self {
                <$t>::max(self, other)
            }
            #[inline(always)]
            fn powi(self, n: i32) -> Self {
                <$t>::powi(self, n)
            }
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }

            type Vector<S: Simd> = S::$vector;
            #[inline(always)]
            fn lanes<S: Simd>() -> usize {
                S::$lanes
            }
            #[inline(always)]
            fn splat<S: Simd>(simd: S, x: Self) -> S::$vector {
                simd.$splat(x)
            }
            #[inline(always)]
            fn vector_mul_add<S: Simd>(simd: S, a: S::$vector, b: S::$vector, c: S::$vector) -> S::$vector {
                simd.$mul_add(a, b, c)
            }
            #[inline(always)]
            fn vector_add<S: Simd>(simd: S, a: S::$vector, b: S::$vector) -> S::$vector {
                simd.$add(a, b)
            }
            #[inline(always)]
            fn vector_sum<S: Simd>(simd: S, a: S::$vector) -> Self {
                simd.$sum(a)
            }
            #[inline(always)]
            fn as_vectors<S: Simd>(values: &[Self]) -> (&[S::$vector], &[Self]) {
                S::$as(values)
            }
            #[inline(always)]
            fn as_mut_vectors<S: Simd>(values: &mut [Self]) -> (&mut [S::$vector], &mut [Self]) {
                S::$as_mut(values)
            }
        }
    };
}

impl_real!(
    f32,
    Dtype::Float32,
    f32s,
    splat_f32s,
    mul_add_f32s,
    add_f32s,
    reduce_sum_f32s,
    as_simd_f32s,
    as_mut_simd_f32s,
    F32_LANES
);
impl_real!(
    f64,
    Dtype::Float64,
    f64s,
    splat_f64s,
    mul_add_f64s,
    add_f64s,
    reduce_sum_f64s,
    as_simd_f64s,
    as_mut_simd_f64s,
    F64_LANES
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dtype_names_round_trip() {
        for dtype in Dtype::ALL {
            assert_eq!(Dtype::from_name(dtype.name()), Some(dtype));
        }
        assert_eq!(Dtype::from_name("F32"), Some(Dtype::Float32));
        assert_eq!(Dtype::from_name("bf16"), None);
        assert_eq!(<f32 as Real>::DTYPE.size(), 4);
    }

    /// `f32` arithmetic stays in `f32`: `from_f64` rounds to nearest once, and `mul_add` rounds
    /// its exact result to single precision.
    #[test]
    fn f32_rounds_to_single_precision() {
        assert_eq!(f32::from_f64(0.1), 0.1f32);
        let tiny = f32::from_f64(2f64.powi(-24));
        assert_eq!(Real::mul_add(tiny, tiny, 1.0f32), 1.0);
        assert_eq!(<f32 as Real>::EPSILON, f32::EPSILON);
        assert_eq!(Real::sqrt(2.0f32), 2f32.sqrt());
    }
}
