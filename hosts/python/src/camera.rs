//! The camera a stroke was drawn through.

use crate::arrays::{array, matrix, matrix_rows, rows, Array, Floats};
use crate::errors::argument;
use croquis_engine::model::camera::{self, Projection};
use glam::{Vec2, Vec3};
use pyo3::prelude::*;

/// A camera: world → view matrix, projection and viewport in pixels
/// (origin top-left, y down; Croquis's world is right-handed, Y up).
#[pyclass(module = "croquis", frozen)]
#[derive(Clone)]
pub(crate) struct Camera {
    pub(crate) inner: camera::Camera,
}

impl Camera {
    fn checked(inner: camera::Camera) -> PyResult<Self> {
        inner
            .check()
            .map_err(|e| argument(format!("camera: {e}")))?;
        Ok(Self { inner })
    }

    /// A checked camera from the constructors' common arguments.
    fn build(view: &Floats<'_>, projection: Projection, width: f32, height: f32) -> PyResult<Self> {
        Self::checked(camera::Camera {
            view: matrix(view, "view")?,
            projection,
            viewport: Vec2::new(width, height),
        })
    }
}

#[pymethods]
impl Camera {
    /// A pinhole camera; `view` is world → view (math layout, the inverse
    /// of the camera's world matrix), `fov_y` in radians.
    #[staticmethod]
    #[pyo3(signature = (view, fov_y, width, height, near = 0.01, far = 1000.0))]
    fn perspective(
        view: Floats<'_>,
        fov_y: f32,
        width: f32,
        height: f32,
        near: f32,
        far: f32,
    ) -> PyResult<Self> {
        let projection = Projection::Perspective { fov_y, near, far };
        Self::build(&view, projection, width, height)
    }

    /// A parallel camera whose view volume is `height_m` metres tall.
    #[staticmethod]
    #[pyo3(signature = (view, height_m, width, height, near = 0.01, far = 1000.0))]
    fn orthographic(
        view: Floats<'_>,
        height_m: f32,
        width: f32,
        height: f32,
        near: f32,
        far: f32,
    ) -> PyResult<Self> {
        let projection = Projection::Orthographic {
            height: height_m,
            near,
            far,
        };
        Self::build(&view, projection, width, height)
    }

    /// The camera of the CLI's JSON camera files.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        let inner: camera::Camera =
            serde_json::from_str(text).map_err(|e| argument(format!("camera JSON: {e}")))?;
        Self::checked(inner)
    }

    /// The camera as the CLI's JSON.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.inner).map_err(|e| argument(e.to_string()))
    }

    /// Pixel position of world points `(n, 3)` → `(n, 2)`; NaN for a
    /// point behind the camera.
    fn project<'py>(&self, py: Python<'py>, points: Floats<'py>) -> PyResult<Array<'py>> {
        let (n, v) = rows(&points, "points", &[3])?;
        let pixels = v
            .chunks_exact(3)
            .flat_map(|p| {
                let s = self.inner.world_to_screen(Vec3::new(p[0], p[1], p[2]));
                if s.flags == 0 {
                    s.pixel
                } else {
                    [f32::NAN; 2]
                }
            })
            .collect();
        array(py, pixels, &[n, 2])
    }

    /// The world → view matrix.
    #[getter]
    fn view<'py>(&self, py: Python<'py>) -> PyResult<Array<'py>> {
        array(py, matrix_rows(&self.inner.view).to_vec(), &[4, 4])
    }

    /// Viewport `(width, height)` in pixels.
    #[getter]
    fn viewport(&self) -> (f32, f32) {
        (self.inner.viewport.x, self.inner.viewport.y)
    }

    fn __repr__(&self) -> String {
        format!(
            "Camera({:?}, viewport {}×{})",
            self.inner.projection, self.inner.viewport.x, self.inner.viewport.y
        )
    }
}
