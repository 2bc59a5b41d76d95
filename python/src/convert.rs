//! numpy <-> Rust conversion with the checks that make wrong input a `BadInputError` naming the
//! expected and the actual shape or dtype.

use numpy::{Element, PyArray1, PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::bad_input;

/// A row-major matrix copied out of a numpy array (float64 unless said otherwise).
pub(crate) struct Matrix<T = f64> {
    pub data: Vec<T>,
    pub rows: usize,
    pub cols: usize,
}

/// The element types arrays are read and written in: `f64`, and `f32` for float32 networks.
pub(crate) trait Float: metampc::nn::Real + Element {}

impl<T: metampc::nn::Real + Element> Float for T {}

fn shape_text(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => format!("({})", shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

/// A numpy array of `T`'s dtype from `obj` (lists and tuples are converted; arrays of another
/// dtype are refused rather than silently cast).
fn float_array<'py, T: Float>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    let dtype = T::DTYPE.name();
    if let Ok(array) = obj.cast::<PyArrayDyn<T>>() {
        return Ok(array.clone());
    }
    if let Ok(untyped) = obj.cast::<PyUntypedArray>() {
        return Err(bad_input(format!("{name}: expected dtype {dtype}, got {}", untyped.dtype())));
    }
    let numpy = obj.py().import("numpy")?;
    let type_name = obj.get_type().name()?.to_string();
    if numpy.call_method1("iscomplexobj", (obj,)).and_then(|c| c.is_truthy()).unwrap_or(false) {
        return Err(bad_input(format!("{name}: expected real {dtype} values, got complex values ({type_name})")));
    }
    let converted = numpy
        .call_method1("asarray", (obj, dtype))
        .map_err(|_| bad_input(format!("{name}: expected a {dtype} array, got {type_name}")))?;
    converted.cast_into::<PyArrayDyn<T>>().map_err(|_| bad_input(format!("{name}: expected a {dtype} array")))
}

/// The entries in row-major order: one copy of the buffer when the array is C-contiguous (the
/// element-by-element walk over a dynamic-dimension view cost 2.6 ns per entry, more than an
/// Adam step on them), the walk otherwise (Fortran order, strided views).
fn copy_out<T: Float>(array: &Bound<'_, PyArrayDyn<T>>) -> PyResult<Vec<T>> {
    let readonly = array.try_readonly().map_err(|e| bad_input(e.to_string()))?;
    if readonly.is_c_contiguous() {
        if let Ok(slice) = readonly.as_slice() {
            return Ok(slice.to_vec());
        }
    }
    Ok(readonly.as_array().iter().copied().collect())
}

/// A 2-D array of `T`'s dtype with `cols` columns if given.
pub(crate) fn matrix_of<T: Float>(obj: &Bound<'_, PyAny>, name: &str, cols: Option<usize>) -> PyResult<Matrix<T>> {
    let array = float_array::<T>(obj, name)?;
    let shape = array.shape().to_vec();
    let expected = |c: Option<usize>| match c {
        Some(c) => format!("(n, {c})"),
        None => "(n, m)".to_string(),
    };
    if shape.len() != 2 || cols.is_some_and(|c| shape[1] != c) {
        return Err(bad_input(format!("{name}: expected shape {}, got {}", expected(cols), shape_text(&shape))));
    }
    Ok(Matrix { data: copy_out(&array)?, rows: shape[0], cols: shape[1] })
}

/// A 2-D float64 array with `cols` columns if given.
pub(crate) fn matrix(obj: &Bound<'_, PyAny>, name: &str, cols: Option<usize>) -> PyResult<Matrix> {
    matrix_of(obj, name, cols)
}

/// A 1-D array of `T`'s dtype of length `len` if given.
pub(crate) fn vector_of<T: Float>(obj: &Bound<'_, PyAny>, name: &str, len: Option<usize>) -> PyResult<Vec<T>> {
    let array = float_array::<T>(obj, name)?;
    let shape = array.shape().to_vec();
    let expected = len.map_or_else(|| "(n,)".to_string(), |n| format!("({n},)"));
    if shape.len() != 1 || len.is_some_and(|n| n != shape[0]) {
        return Err(bad_input(format!("{name}: expected shape {expected}, got {}", shape_text(&shape))));
    }
    copy_out(&array)
}

/// A 1-D float64 array of length `len` if given.
pub(crate) fn vector(obj: &Bound<'_, PyAny>, name: &str, len: Option<usize>) -> PyResult<Vec<f64>> {
    vector_of(obj, name, len)
}

/// Requires `rows` rows (the batch of a companion array).
pub(crate) fn expect_rows<T>(m: &Matrix<T>, name: &str, rows: usize) -> PyResult<()> {
    if m.rows != rows {
        return Err(bad_input(format!("{name}: expected shape ({rows}, {}), got ({}, {})", m.cols, m.rows, m.cols)));
    }
    Ok(())
}

/// A new 1-D array.
pub(crate) fn to_vector<T: Element>(py: Python<'_>, data: Vec<T>) -> Bound<'_, PyArray1<T>> {
    PyArray1::from_vec(py, data)
}

/// A new 2-D array of `rows x cols` from row-major data.
pub(crate) fn to_matrix<T: Element>(
    py: Python<'_>,
    data: Vec<T>,
    rows: usize,
    cols: usize,
) -> PyResult<Bound<'_, PyAny>> {
    Ok(PyArray1::from_vec(py, data).reshape([rows, cols])?.into_any())
}

/// A per-stage array: `(cols,)` (the same on every stage, repeated) or `(rows, cols)`.
pub(crate) fn per_stage(obj: &Bound<'_, PyAny>, rows: usize, cols: usize, name: &str) -> PyResult<Vec<f64>> {
    let ndim: usize = obj.getattr("ndim").and_then(|d| d.extract()).unwrap_or(1);
    if ndim == 2 {
        let m = matrix(obj, name, Some(cols))?;
        if m.rows != rows {
            return Err(bad_input(format!(
                "{name}: expected shape ({cols},) or ({rows}, {cols}), got ({}, {})",
                m.rows, m.cols
            )));
        }
        Ok(m.data)
    } else {
        Ok(vector(obj, name, Some(cols))?.repeat(rows))
    }
}

/// `True` / `False`, for reprs.
pub(crate) fn py_bool(b: bool) -> &'static str {
    if b { "True" } else { "False" }
}

/// A value or `None`, for reprs.
pub(crate) fn py_opt<T: std::fmt::Display>(v: Option<T>) -> String {
    v.map_or_else(|| "None".to_string(), |v| v.to_string())
}

/// Refuses NaN and infinities, naming the first offending entry.
pub(crate) fn finite(v: Vec<f64>, name: &str) -> PyResult<Vec<f64>> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(bad_input(format!("{name}: entry {i} is not finite ({})", v[i]))),
        None => Ok(v),
    }
}

/// Two vectors returned together (an optimizer's moments, a box's bounds), float64 by default.
pub(crate) type VectorPair<'py, T = f64> = (Bound<'py, numpy::PyArray1<T>>, Bound<'py, numpy::PyArray1<T>>);

/// The name of `obj`'s type when it is a complex number (Python's `complex`, a numpy complex
/// scalar or a complex array), which must not reach a real parameter: numpy's conversion to
/// float keeps the real part and drops the rest with only a warning.
fn complex_type(obj: &Bound<'_, PyAny>) -> PyResult<Option<String>> {
    if obj.is_instance_of::<pyo3::types::PyFloat>() || obj.is_instance_of::<pyo3::types::PyInt>() {
        return Ok(None);
    }
    let complex = obj.is_instance_of::<pyo3::types::PyComplex>()
        || obj.py().import("numpy")?.call_method1("iscomplexobj", (obj,)).and_then(|c| c.is_truthy()).unwrap_or(false);
    Ok(if complex { Some(obj.get_type().name()?.to_string()) } else { None })
}

fn refuse_complex(obj: &Bound<'_, PyAny>, expected: &str) -> PyResult<()> {
    match complex_type(obj)? {
        Some(got) => Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "expected {expected}, got a complex number ({got} {}); pass its real part if that is what you mean",
            obj.repr()?
        ))),
        None => Ok(()),
    }
}

/// A real parameter (`#[pyo3(from_py_with = real)]`): what `f64` accepts, complex refused.
pub(crate) fn real(obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    refuse_complex(obj, "a real number (float)")?;
    obj.extract()
}

/// [`real`] or None.
pub(crate) fn real_or_none(obj: &Bound<'_, PyAny>) -> PyResult<Option<f64>> {
    if obj.is_none() { Ok(None) } else { real(obj).map(Some) }
}

/// A sequence of real numbers.
pub(crate) fn reals(obj: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    let items: Vec<Bound<'_, PyAny>> = obj.extract()?;
    items.iter().map(real).collect()
}

/// [`reals`] or None.
pub(crate) fn reals_or_none(obj: &Bound<'_, PyAny>) -> PyResult<Option<Vec<f64>>> {
    if obj.is_none() { Ok(None) } else { reals(obj).map(Some) }
}

/// Unsigned integer parameters (`#[pyo3(from_py_with = count)]` and the like): what the type
/// accepts, but a negative or too large int is a `BadInputError` naming the range instead of
/// pyo3's bare `OverflowError`.
macro_rules! unsigned {
    ($(#[$doc:meta])* $name:ident, $t:ty) => {
        $(#[$doc])*
        pub(crate) fn $name(obj: &Bound<'_, PyAny>) -> PyResult<$t> {
            obj.extract::<$t>().map_err(|e| {
                if e.is_instance_of::<pyo3::exceptions::PyOverflowError>(obj.py()) {
                    let got = obj.repr().map(|r| r.to_string()).unwrap_or_else(|_| "?".into());
                    bad_input(format!("expected an integer from 0 to {}, got {got}", <$t>::MAX))
                } else {
                    e
                }
            })
        }
    };
}

unsigned!(
    /// A `usize`: sizes, counts, steps.
    count,
    usize
);
unsigned!(
    /// A `u64`: seeds.
    seed,
    u64
);
unsigned!(
    /// A `u32`: iteration limits.
    count32,
    u32
);

/// [`count`] or None.
pub(crate) fn count_or_none(obj: &Bound<'_, PyAny>) -> PyResult<Option<usize>> {
    if obj.is_none() { Ok(None) } else { count(obj).map(Some) }
}

/// A sequence of [`count`]s, e.g. layer sizes.
pub(crate) fn counts(obj: &Bound<'_, PyAny>) -> PyResult<Vec<usize>> {
    if obj.is_instance_of::<pyo3::types::PyString>() {
        return Err(pyo3::exceptions::PyTypeError::new_err("expected a sequence of integers, got str"));
    }
    let items: Vec<Bound<'_, PyAny>> = obj.extract()?;
    items.iter().map(count).collect()
}

/// [`counts`] or None.
pub(crate) fn counts_or_none(obj: &Bound<'_, PyAny>) -> PyResult<Option<Vec<usize>>> {
    if obj.is_none() { Ok(None) } else { counts(obj).map(Some) }
}

/// `{field: obj.field}` for the named fields, in their order.
pub(crate) fn field_dict<'py>(obj: &Bound<'py, PyAny>, fields: &[&str]) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(obj.py());
    for field in fields {
        dict.set_item(field, obj.getattr(*field)?)?;
    }
    Ok(dict)
}

/// `type(obj)(**fields of obj, **changes)`: a copy of a settings value with some fields changed,
/// built and checked by its class's constructor, so that a bad value raises what the
/// constructor raises and a name that is not a field is a `TypeError` naming the fields.
pub(crate) fn replaced<'py>(
    obj: &Bound<'py, PyAny>,
    fields: &[&str],
    changes: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    let kwargs = field_dict(obj, fields)?;
    for (key, value) in changes.into_iter().flat_map(|c| c.iter()) {
        let name: String = key.extract()?;
        if !fields.contains(&name.as_str()) {
            let class = obj.get_type().name()?;
            return Err(PyTypeError::new_err(format!(
                "{class}.replace(): {name:?} is not a field (fields: {fields:?})"
            )));
        }
        kwargs.set_item(key, value)?;
    }
    obj.get_type().call((), Some(&kwargs))
}

/// How a value of a settings or report field is read from Python, one conversion per type, so
/// that a declaration of [`py_settings!`] or [`py_report!`] names only the type: floats by
/// [`real`], counts by [`count`] and its kin (a `BadInputError` naming the range), `None` for an
/// `Option`, and the classes by extraction.
pub(crate) trait FromPy: Sized {
    fn from_py(obj: &Bound<'_, PyAny>) -> PyResult<Self>;
}

/// [`FromPy`] as a function, for `#[pyo3(from_py_with = arg::<T>)]`.
pub(crate) fn arg<T: FromPy>(obj: &Bound<'_, PyAny>) -> PyResult<T> {
    T::from_py(obj)
}

macro_rules! from_py_by {
    ($($t:ty => $f:expr),+ $(,)?) => {
        $( impl FromPy for $t {
            fn from_py(obj: &Bound<'_, PyAny>) -> PyResult<Self> {
                $f(obj)
            }
        } )+
    };
}

from_py_by!(f64 => real, usize => count, u32 => count32, u64 => seed, Vec<f64> => reals,
    bool => |obj: &Bound<'_, PyAny>| obj.extract::<bool>());

impl<T: FromPy> FromPy for Option<T> {
    fn from_py(obj: &Bound<'_, PyAny>) -> PyResult<Self> {
        if obj.is_none() { Ok(None) } else { T::from_py(obj).map(Some) }
    }
}

impl<A: FromPy, B: FromPy> FromPy for (A, B) {
    fn from_py(obj: &Bound<'_, PyAny>) -> PyResult<Self> {
        let (a, b): (Bound<'_, PyAny>, Bound<'_, PyAny>) = obj.extract()?;
        Ok((A::from_py(&a)?, B::from_py(&b)?))
    }
}

/// The `out=` array of a step's input (`m` entries), or a new one of zeros.
fn out_vector<'py>(
    py: Python<'py>,
    out: Option<Bound<'py, PyArray1<f64>>>,
    m: usize,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    match out {
        Some(o) if o.len() == m => Ok(o),
        Some(o) => Err(bad_input(format!("out: expected shape ({m},), got ({},)", o.len()))),
        None => Ok(PyArray1::zeros(py, m, false)),
    }
}

/// A step that computes an input from a state: `x` checked as the state `name` of `n` values,
/// `out` as an array of `m` (or a new one), then `f(x, u)` on a writable view of it. Returns the
/// array and what `f` returned.
pub(crate) fn input_step<'py, T>(
    py: Python<'py>,
    (x, name, n): (&Bound<'py, PyAny>, &str, usize),
    out: Option<Bound<'py, PyArray1<f64>>>,
    m: usize,
    f: impl FnOnce(&[f64], &mut [f64]) -> PyResult<T>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, T)> {
    let x = vector(x, name, Some(n))?;
    let array = out_vector(py, out, m)?;
    let mut rw = array.try_readwrite().map_err(|e| bad_input(format!("out: {e}")))?;
    let u = rw.as_slice_mut().map_err(|_| bad_input("out: expected a contiguous array"))?;
    let value = f(&x, u)?;
    drop(rw);
    Ok((array, value))
}
