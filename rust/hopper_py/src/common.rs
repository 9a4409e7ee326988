//! Conversions shared by the binding modules.

use hopper_core::Error;
use numpy::{PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn};
use pyo3::exceptions::{PyIndexError, PyTypeError, PyValueError};
use pyo3::prelude::*;

pub fn to_py_err(e: Error) -> PyErr {
    match e {
        Error::Index { .. } => PyIndexError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// Borrows `obj` as a float64 ndarray, or says exactly what it got instead.
pub fn f64_array<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    if let Ok(a) = obj.downcast::<PyArrayDyn<f64>>() {
        return Ok(a.readonly());
    }
    Err(PyTypeError::new_err(format!(
        "{what} must be a numpy.ndarray of dtype float64, got {}",
        describe(obj)?
    )))
}

/// Borrows `obj` as a bool ndarray.
pub fn bool_array<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<PyReadonlyArrayDyn<'py, bool>> {
    if let Ok(a) = obj.downcast::<PyArrayDyn<bool>>() {
        return Ok(a.readonly());
    }
    Err(PyTypeError::new_err(format!("{what} must be a numpy.ndarray of dtype bool, got {}", describe(obj)?)))
}

fn describe(obj: &Bound<'_, PyAny>) -> PyResult<String> {
    Ok(match obj.getattr("dtype") {
        Ok(dtype) if obj.hasattr("shape")? => format!("an array of dtype {}", dtype.str()?),
        _ => format!("{}", obj.get_type().name()?),
    })
}

/// Resolves `indices` (None = all of `n`) into checked indices.
pub fn resolve_indices(indices: Option<Vec<i64>>, n: usize) -> PyResult<Vec<usize>> {
    match indices {
        None => Ok((0..n).collect()),
        Some(idx) => idx
            .into_iter()
            .map(|i| {
                if i < 0 || i as usize >= n {
                    Err(PyIndexError::new_err(format!("system index {i} out of range for a batch of {n}")))
                } else {
                    Ok(i as usize)
                }
            })
            .collect(),
    }
}
