//! Arrays across the boundary. The numpy crate speaks another ndarray version than the
//! workspace's, so arrays cross as flat buffers with their shapes.

use crate::errors::{self, Kind};
use ndarray::{Array2, Array3};
use numpy::PyUntypedArrayMethods;
use numpy::{Element, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArrayDyn};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A `[rows, cols]` matrix as a NumPy array.
pub(crate) fn matrix<'py, T: Element + Copy>(
    py: Python<'py>,
    a: &Array2<T>,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    let flat: Vec<T> = a.iter().copied().collect();
    PyArray1::from_vec(py, flat).reshape([a.nrows(), a.ncols()])
}

/// A `[frames, joints, 3]` array as a NumPy array.
pub(crate) fn cube<'py, T: Element + Copy>(
    py: Python<'py>,
    a: &Array3<T>,
) -> PyResult<Bound<'py, PyArray3<T>>> {
    let (x, y, z) = a.dim();
    let flat: Vec<T> = a.iter().copied().collect();
    PyArray1::from_vec(py, flat).reshape([x, y, z])
}

/// Anything NumPy turns into a float64 array, as its shape and its values in C order; `what`
/// names the argument in the error.
pub(crate) fn floats(value: &Bound<'_, PyAny>, what: &str) -> PyResult<(Vec<usize>, Vec<f64>)> {
    let py = value.py();
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "float64")?;
    let bad = |e: PyErr| errors::raise(Kind::Argument, format!("{what}: {e}"));
    let array = py
        .import("numpy")?
        .call_method("ascontiguousarray", (value,), Some(&kwargs))
        .map_err(bad)?;
    let array: PyReadonlyArrayDyn<'_, f64> = array.extract().map_err(bad)?;
    let values = array
        .as_slice()
        .map_err(|e| errors::raise(Kind::Argument, format!("{what}: {e}")))?
        .to_vec();
    Ok((array.shape().to_vec(), values))
}
