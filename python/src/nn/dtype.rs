//! `Dtype`, and how one binding holds a value of either float type: [`ByDtype`] over a
//! [`Family`] (`Typed<T>`, `Adam<T>`, `Sgd<T>`, `Maml<T>`, each declared beside its class),
//! [`NetReal`] to reach the variant of a type parameter, [`dispatch!`] to run one generic body
//! on whichever variant is there and [`with_dtype!`] to name the type of a `Dtype`.

use metampc::nn::Dtype;
use pyo3::prelude::*;

use crate::convert::Float;
use crate::errors::{bad_input, config_error};

mirror_enum! {
    /// The float type a network computes in. Where a dtype is expected, its name (`"float32"`,
    /// `"float64"`) is accepted too.
    "Dtype": PyDtype <=> Dtype {
        /// IEEE single precision, torch's default dtype: twice the numbers per vector
        /// register. Its arrays are float32.
        FLOAT32 = Float32,
        /// IEEE double precision, the default and what the MPC computes in.
        FLOAT64 = Float64,
    }
}

/// A `Dtype` or its name; `None` is float64.
pub(crate) fn dtype_arg(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Dtype> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(Dtype::Float64);
    };
    if let Ok(d) = obj.extract::<PyDtype>() {
        return Ok(d.into());
    }
    let name: String = obj.extract().map_err(|_| config_error("dtype: expected a Dtype or a name"))?;
    Dtype::from_name(&name)
        .ok_or_else(|| config_error(format!("dtype: expected \"float32\" or \"float64\", got {name:?}")))
}

/// A generic type of the neural core, `Of<f64>` and `Of<f32>`.
pub(crate) trait Family {
    type Of<T: Float>;
}

/// A value of a [`Family`] in one of the two dtypes.
pub(crate) enum ByDtype<F: Family> {
    F64(F::Of<f64>),
    F32(F::Of<f32>),
}

impl<F: Family> ByDtype<F> {
    pub(crate) fn dtype(&self) -> Dtype {
        match self {
            ByDtype::F64(_) => Dtype::Float64,
            ByDtype::F32(_) => Dtype::Float32,
        }
    }

    /// The value if it is of `T`, else the `BadInputError` that `what` is of the other dtype,
    /// with `fix(dtype held)` as the remedy.
    pub(crate) fn get_mut<T: NetReal>(
        &mut self,
        what: &str,
        fix: impl FnOnce(Dtype) -> String,
    ) -> PyResult<&mut F::Of<T>> {
        let held = self.dtype();
        T::get_mut(self)
            .ok_or_else(|| bad_input(format!("{what} is {held}, got a {} network or array: {}", T::DTYPE, fix(held))))
    }
}

/// The value of `slot` in `T`, made by `make` when the slot is empty (an optimizer's state,
/// which takes the dtype of the first network it steps); see [`ByDtype::get_mut`].
pub(crate) fn claim<'a, T: NetReal, F: Family>(
    slot: &'a mut Option<ByDtype<F>>,
    make: impl FnOnce() -> PyResult<F::Of<T>>,
    what: &str,
    fix: impl FnOnce(Dtype) -> String,
) -> PyResult<&'a mut F::Of<T>> {
    let value = match slot.take() {
        Some(value) => value,
        None => T::wrap(make()?),
    };
    slot.insert(value).get_mut::<T>(what, fix)
}

impl<F: Family> Clone for ByDtype<F>
where
    F::Of<f64>: Clone,
    F::Of<f32>: Clone,
{
    fn clone(&self) -> Self {
        match self {
            ByDtype::F64(v) => ByDtype::F64(v.clone()),
            ByDtype::F32(v) => ByDtype::F32(v.clone()),
        }
    }
}

/// Runs `$body` with `$x` bound to the value of a [`ByDtype`], whichever dtype it has (the body
/// is compiled once per dtype).
macro_rules! dispatch {
    ($value:expr, $x:ident => $body:expr) => {
        match $value {
            crate::nn::dtype::ByDtype::F64($x) => $body,
            crate::nn::dtype::ByDtype::F32($x) => $body,
        }
    };
}
pub(crate) use dispatch;

mod sealed {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

/// `f32` or `f64`, with the variant of a [`ByDtype`] that holds it.
pub(crate) trait NetReal: Float + sealed::Sealed {
    fn get_mut<F: Family>(value: &mut ByDtype<F>) -> Option<&mut F::Of<Self>>;
    fn wrap<F: Family>(value: F::Of<Self>) -> ByDtype<F>;
}

/// `NetReal` for `$t`, held in the variant `$mine` (the other one being `$other`).
macro_rules! net_real {
    ($t:ty, $mine:ident, $other:ident) => {
        impl NetReal for $t {
            fn get_mut<F: Family>(value: &mut ByDtype<F>) -> Option<&mut F::Of<$t>> {
                match value {
                    ByDtype::$mine(v) => Some(v),
                    ByDtype::$other(_) => None,
                }
            }
            fn wrap<F: Family>(value: F::Of<$t>) -> ByDtype<F> {
                ByDtype::$mine(value)
            }
        }
    };
}

net_real!(f64, F64, F32);
net_real!(f32, F32, F64);

/// Runs `$body` generic over `$t`, the float type of `$dtype`.
macro_rules! with_dtype {
    ($dtype:expr, $t:ident => $body:expr) => {
        match $dtype {
            metampc::nn::Dtype::Float64 => {
                type $t = f64;
                $body
            }
            metampc::nn::Dtype::Float32 => {
                type $t = f32;
                $body
            }
        }
    };
}
pub(crate) use with_dtype;
