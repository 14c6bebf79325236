//! Conversions between Python values and Rust: numpy arrays in (any float
//! array as float64 points or values) and out (float64 and float32 arrays),
//! JSON text through the `json` module, and the `ValueError` every bad input
//! raises.

use frenet::Point2;
use numpy::ndarray::{Array2, Array3, ArrayViewD};
use numpy::{AllowTypeChange, IntoPyArray, PyArray2, PyArray3, PyArrayLikeDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// A float array argument, converted to float64 when needed.
pub(crate) type FloatArray<'py> = PyArrayLikeDyn<'py, f64, AllowTypeChange>;

/// A `ValueError` with `e`'s message.
pub(crate) fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// The rows of an `[N, 2]` array as points; `what` names the argument. A
/// C-ordered array is read as one slice; any other layout row by row.
pub(crate) fn points_of(a: &ArrayViewD<'_, f64>, what: &str) -> PyResult<Vec<Point2>> {
    let shape = a.shape();
    if shape.len() != 2 || shape[1] != 2 {
        return Err(value_error(format!(
            "{what} must have shape [N, 2], got {shape:?}"
        )));
    }
    if let Some(flat) = a.as_slice() {
        return Ok(flat
            .chunks_exact(2)
            .map(|p| Point2::new(p[0], p[1]))
            .collect());
    }
    let a2 = a
        .view()
        .into_dimensionality::<numpy::ndarray::Ix2>()
        .map_err(value_error)?;
    Ok(a2
        .rows()
        .into_iter()
        .map(|r| Point2::new(r[0], r[1]))
        .collect())
}

/// A 1-D array's values; `what` names the argument.
pub(crate) fn values_of(a: &ArrayViewD<'_, f64>, what: &str) -> PyResult<Vec<f64>> {
    if a.ndim() != 1 {
        return Err(value_error(format!(
            "{what} must be 1-D, got shape {:?}",
            a.shape()
        )));
    }
    Ok(match a.as_slice() {
        Some(v) => v.to_vec(),
        None => a.iter().copied().collect(),
    })
}

/// `[N, 2]` float64 from points.
pub(crate) fn xy_array<'py>(py: Python<'py>, points: &[Point2]) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = points.iter().flat_map(|p| [p.x, p.y]).collect();
    Array2::from_shape_vec((points.len(), 2), flat)
        .expect("N x 2 values")
        .into_pyarray(py)
}

/// `[N, 2]` float32 from pairs.
pub(crate) fn f32_xy<'py>(py: Python<'py>, v: &[[f32; 2]]) -> Bound<'py, PyArray2<f32>> {
    let flat: Vec<f32> = v.iter().flatten().copied().collect();
    Array2::from_shape_vec((v.len(), 2), flat)
        .expect("N x 2 values")
        .into_pyarray(py)
}

/// `[N, steps, 2]` float32 from per-row pairs (0 past a row's end).
pub(crate) fn f32_nxt<'py>(
    py: Python<'py>,
    v: &[Vec<[f32; 2]>],
    steps: usize,
) -> Bound<'py, PyArray3<f32>> {
    let mut a = Array3::<f32>::zeros((v.len(), steps, 2));
    for (i, row) in v.iter().enumerate() {
        for (j, p) in row.iter().enumerate().take(steps) {
            a[[i, j, 0]] = p[0];
            a[[i, j, 1]] = p[1];
        }
    }
    a.into_pyarray(py)
}

/// `[N, steps]` bool from per-row flags (false past a row's end).
pub(crate) fn mask_nxt<'py>(
    py: Python<'py>,
    v: &[Vec<bool>],
    steps: usize,
) -> Bound<'py, PyArray2<bool>> {
    let mut a = Array2::<bool>::from_elem((v.len(), steps), false);
    for (i, row) in v.iter().enumerate() {
        for (j, &m) in row.iter().enumerate().take(steps) {
            a[[i, j]] = m;
        }
    }
    a.into_pyarray(py)
}

/// A Python value as JSON text (through the `json` module).
pub(crate) fn to_json(py: Python<'_>, value: &Bound<'_, PyAny>) -> PyResult<String> {
    py.import("json")?
        .call_method1("dumps", (value,))?
        .extract()
}

/// JSON text as a Python value.
pub(crate) fn from_json<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}
