//! numpy <-> Rust conversion with the checks that make wrong input a `BadInputError` naming the
//! expected and the actual shape or dtype.

use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::errors::bad_input;

/// A row-major matrix copied out of a numpy array.
pub(crate) struct Matrix {
    pub data: Vec<f64>,
    pub rows: usize,
    pub cols: usize,
}

fn shape_text(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => format!("({})", shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

/// A float64 numpy array from `obj` (lists and tuples are converted; arrays of another dtype
/// are refused rather than silently cast).
fn float_array<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    if let Ok(array) = obj.cast::<PyArrayDyn<f64>>() {
        return Ok(array.clone());
    }
    if let Ok(untyped) = obj.cast::<PyUntypedArray>() {
        return Err(bad_input(format!("{name}: expected dtype float64, got {}", untyped.dtype())));
    }
    let numpy = obj.py().import("numpy")?;
    let type_name = obj.get_type().name()?.to_string();
    let converted = numpy
        .call_method1("asarray", (obj, "float64"))
        .map_err(|_| bad_input(format!("{name}: expected a float64 array, got {type_name}")))?;
    converted.cast_into::<PyArrayDyn<f64>>().map_err(|_| bad_input(format!("{name}: expected a float64 array")))
}

/// The entries in row-major order: one copy of the buffer when the array is C-contiguous (the
/// element-by-element walk over a dynamic-dimension view cost 2.6 ns per entry, more than an
/// Adam step on them), the walk otherwise (Fortran order, strided views).
fn copy_out(array: &Bound<'_, PyArrayDyn<f64>>) -> PyResult<Vec<f64>> {
    let readonly = array.try_readonly().map_err(|e| bad_input(e.to_string()))?;
    if readonly.is_c_contiguous() {
        if let Ok(slice) = readonly.as_slice() {
            return Ok(slice.to_vec());
        }
    }
    Ok(readonly.as_array().iter().copied().collect())
}

/// A 2-D float64 array with `cols` columns if given.
pub(crate) fn matrix(obj: &Bound<'_, PyAny>, name: &str, cols: Option<usize>) -> PyResult<Matrix> {
    let array = float_array(obj, name)?;
    let shape = array.shape().to_vec();
    let expected = |c: Option<usize>| match c {
        Some(c) => format!("(n, {c})"),
        None => "(n, m)".to_string(),
    };
    if shape.len() != 2 {
        return Err(bad_input(format!("{name}: expected shape {}, got {}", expected(cols), shape_text(&shape))));
    }
    if let Some(c) = cols {
        if shape[1] != c {
            return Err(bad_input(format!("{name}: expected shape {}, got {}", expected(cols), shape_text(&shape))));
        }
    }
    Ok(Matrix { data: copy_out(&array)?, rows: shape[0], cols: shape[1] })
}

/// A 1-D float64 array of length `len` if given.
pub(crate) fn vector(obj: &Bound<'_, PyAny>, name: &str, len: Option<usize>) -> PyResult<Vec<f64>> {
    let array = float_array(obj, name)?;
    let shape = array.shape().to_vec();
    let expected = len.map_or_else(|| "(n,)".to_string(), |n| format!("({n},)"));
    if shape.len() != 1 || len.is_some_and(|n| n != shape[0]) {
        return Err(bad_input(format!("{name}: expected shape {expected}, got {}", shape_text(&shape))));
    }
    copy_out(&array)
}

/// Requires `rows` rows (the batch of a companion array).
pub(crate) fn expect_rows(m: &Matrix, name: &str, rows: usize) -> PyResult<()> {
    if m.rows != rows {
        return Err(bad_input(format!("{name}: expected shape ({rows}, {}), got ({}, {})", m.cols, m.rows, m.cols)));
    }
    Ok(())
}

/// A new 1-D array.
pub(crate) fn to_vector<'py>(py: Python<'py>, data: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, data)
}

/// A new 2-D array of `rows x cols` from row-major data.
pub(crate) fn to_matrix<'py>(py: Python<'py>, data: Vec<f64>, rows: usize, cols: usize) -> PyResult<Bound<'py, PyAny>> {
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

/// Two float64 vectors returned together (an optimizer's moments, a box's bounds).
pub(crate) type VectorPair<'py> = (Bound<'py, numpy::PyArray1<f64>>, Bound<'py, numpy::PyArray1<f64>>);
