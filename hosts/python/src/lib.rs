//! `croquis`, the Python module: Croquis's host session (PyO3, abi3 for
//! CPython ≥ 3.10) taking and returning NumPy arrays, so a host such as
//! Blender fills and reads them with `foreach_get`/`foreach_set` and no
//! per-point Python loop. Built by maturin (`hosts/python/pyproject.toml`);
//! the stubs are `croquis.pyi`, the guide docs/python.md.

mod arrays;
mod camera;
mod errors;
mod session;

use pyo3::prelude::*;

/// The module: `Session`, `Edit`, `Camera` and the exception classes.
#[pymodule]
fn croquis(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<session::Session>()?;
    m.add_class::<session::Edit>()?;
    m.add_class::<camera::Camera>()?;
    m.add("CroquisError", py.get_type::<errors::CroquisError>())?;
    m.add("SceneError", py.get_type::<errors::SceneError>())?;
    m.add("EditError", py.get_type::<errors::EditError>())?;
    m.add("EngineError", py.get_type::<errors::EngineError>())?;
    m.add("ExportError", py.get_type::<errors::ExportError>())?;
    m.add("ArgumentError", py.get_type::<errors::ArgumentError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
