//! NumPy arrays in and out: shapes are checked here, once, so the session
//! only ever sees consistent lengths. Matrices are in math layout (`m[row,
//! col]`, `m @ p`), transforms are rows of 10 floats `tx ty tz qx qy qz qw
//! sx sy sz`.

use crate::errors::argument;
use croquis_engine::model::transform::Transform;
use glam::{Mat4, Quat, Vec2, Vec3};
use numpy::{AllowTypeChange, PyArray1, PyArrayDyn, PyArrayLikeDyn, PyArrayMethods};
use pyo3::{Bound, PyResult, Python};

/// Any float array, converted to `f32`.
pub(crate) type Floats<'py> = PyArrayLikeDyn<'py, f32, AllowTypeChange>;

/// A new `float32` array.
pub(crate) type Array<'py> = Bound<'py, PyArrayDyn<f32>>;

/// `values` as a new array of `shape`.
pub(crate) fn array<'py>(
    py: Python<'py>,
    values: Vec<f32>,
    shape: &[usize],
) -> PyResult<Array<'py>> {
    PyArray1::from_vec(py, values).reshape(shape.to_vec())
}

/// The values of `a` in logical order, checking that its shape is
/// `(n, *tail)`; returns `n` too.
pub(crate) fn rows(a: &Floats<'_>, what: &str, tail: &[usize]) -> PyResult<(usize, Vec<f32>)> {
    let view = a.as_array();
    let shape = view.shape();
    let ok = shape.len() == tail.len() + 1 && shape[1..] == *tail;
    if !ok {
        return Err(argument(format!(
            "{what} must have shape (n, {}); it has shape {shape:?}",
            tail.iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    Ok((shape[0], view.iter().copied().collect()))
}

/// One 4×4 matrix (math layout).
pub(crate) fn matrix(a: &Floats<'_>, what: &str) -> PyResult<Mat4> {
    let view = a.as_array();
    if view.shape() != [4, 4] {
        return Err(argument(format!(
            "{what} must be a 4×4 matrix; it has shape {:?}",
            view.shape()
        )));
    }
    let v: Vec<f32> = view.iter().copied().collect();
    let rows: [f32; 16] = v.try_into().map_err(|_| argument(what.to_string()))?;
    Ok(Mat4::from_cols_array(&rows).transpose())
}

/// A matrix as 16 floats in math layout (row-major).
pub(crate) fn matrix_rows(m: &Mat4) -> [f32; 16] {
    m.transpose().to_cols_array()
}

/// Transforms from rows of 10 floats.
pub(crate) fn transforms(values: &[f32]) -> Vec<Transform> {
    values
        .chunks_exact(10)
        .map(|r| Transform {
            translation: Vec3::new(r[0], r[1], r[2]),
            rotation: Quat::from_xyzw(r[3], r[4], r[5], r[6]),
            scale: Vec3::new(r[7], r[8], r[9]),
        })
        .collect()
}

/// A transform as its row of 10 floats.
pub(crate) fn transform_row(t: &Transform) -> [f32; 10] {
    let (p, q, s) = (t.translation, t.rotation, t.scale);
    [p.x, p.y, p.z, q.x, q.y, q.z, q.w, s.x, s.y, s.z]
}

/// Pixel points from an `(n, 2)` array.
pub(crate) fn points(a: &Floats<'_>, what: &str) -> PyResult<Vec<Vec2>> {
    let (_, v) = rows(a, what, &[2])?;
    Ok(v.chunks_exact(2).map(|p| Vec2::new(p[0], p[1])).collect())
}
