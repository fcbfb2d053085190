//! Typed Python exceptions carrying the Rust error's text.

use croquis_engine::session::SessionError;
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::PyErr;

create_exception!(
    croquis,
    CroquisError,
    PyException,
    "Base class of every error Croquis raises."
);
create_exception!(
    croquis,
    SceneError,
    CroquisError,
    "A file, bytes or sampled skeleton could not be read as a character."
);
create_exception!(
    croquis,
    EditError,
    CroquisError,
    "An edit, pose or selection could not be made (bad stroke, interval, camera, ...)."
);
create_exception!(
    croquis,
    EngineError,
    CroquisError,
    "The engine (backend, device) could not open or run."
);
create_exception!(
    croquis,
    ExportError,
    CroquisError,
    "The character could not be written."
);
create_exception!(
    croquis,
    ArgumentError,
    CroquisError,
    "An argument has the wrong shape, length or value (unknown character, controller, frame)."
);

/// A bad argument, as [`ArgumentError`].
pub(crate) fn argument(message: impl Into<String>) -> PyErr {
    ArgumentError::new_err(message.into())
}

/// The session error as the exception of its kind.
pub(crate) fn session(e: SessionError) -> PyErr {
    let text = e.to_string();
    match e {
        SessionError::Engine(_) => EngineError::new_err(text),
        SessionError::Import(_) | SessionError::NoSuchClip { .. } => SceneError::new_err(text),
        SessionError::UnknownCharacter { .. }
        | SessionError::UnknownController { .. }
        | SessionError::BufferSize { .. }
        | SessionError::ContactSpec(_)
        | SessionError::Frame(_) => ArgumentError::new_err(text),
        SessionError::Export(_) => ExportError::new_err(text),
        _ => EditError::new_err(text),
    }
}
