//! Status codes, the thread-local last error, and the guard that keeps a
//! panic from crossing the C boundary.

use croquis_engine::session::SessionError;
use std::cell::RefCell;
use std::ffi::{c_char, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// What a call returns; anything but `CROQUIS_OK` leaves a message for
/// `croquis_last_error` on the calling thread.
#[repr(i32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CroquisStatus {
    /// Success.
    CroquisOk = 0,
    /// A required pointer (handle, buffer, string, output) is null.
    CroquisNullArgument = 1,
    /// A pointer is misaligned, a length is zero or wrong, a string is not
    /// UTF-8, a frame is not finite, or an enum value is unknown.
    CroquisInvalidArgument = 2,
    /// A file or buffer could not be read as a scene.
    CroquisImport = 3,
    /// No character has this handle.
    CroquisUnknownCharacter = 4,
    /// A controller named in the edit is not in the character's rig.
    CroquisUnknownController = 5,
    /// The edit cannot be set up or previewed (bad stroke, NaN, interval
    /// outside the clip, degenerate camera, kernel error, ...).
    CroquisEdit = 6,
    /// `croquis_commit` without a successful preview.
    CroquisNothingToCommit = 7,
    /// Writing the character failed (including: the file exists).
    CroquisExport = 8,
    /// The engine could not open (no device with backend "vulkan", a bad
    /// `CROQUIS_*` variable).
    CroquisEngine = 9,
    /// Croquis panicked; the panic was caught at the boundary. The session
    /// should be freed: its state is not guaranteed.
    CroquisPanic = 10,
}

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

/// A failure on its way to C: its status and message.
pub(crate) struct Failure(pub CroquisStatus, pub String);

impl Failure {
    pub(crate) fn invalid(message: impl Into<String>) -> Self {
        Self(CroquisStatus::CroquisInvalidArgument, message.into())
    }
}

impl From<SessionError> for Failure {
    fn from(e: SessionError) -> Self {
        let status = match &e {
            SessionError::Engine(_) => CroquisStatus::CroquisEngine,
            SessionError::Import(_) | SessionError::NoSuchClip { .. } => {
                CroquisStatus::CroquisImport
            }
            SessionError::UnknownCharacter { .. } => CroquisStatus::CroquisUnknownCharacter,
            SessionError::BufferSize { .. }
            | SessionError::Frame(_)
            | SessionError::ContactSpec(_)
            | SessionError::UnknownController { .. } => CroquisStatus::CroquisInvalidArgument,
            SessionError::NothingToCommit => CroquisStatus::CroquisNothingToCommit,
            SessionError::Export(_) => CroquisStatus::CroquisExport,
            _ => CroquisStatus::CroquisEdit,
        };
        Self(status, e.to_string())
    }
}

fn set_last_error(message: &str) {
    let text = CString::new(message.replace('\0', " ")).unwrap_or_default();
    LAST_ERROR.with(|e| *e.borrow_mut() = text);
}

/// Runs `f` with panics caught: its failure (or a caught panic) becomes a
/// status and the thread's last error.
pub(crate) fn guard(f: impl FnOnce() -> Result<(), Failure>) -> CroquisStatus {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(())) => CroquisStatus::CroquisOk,
        Ok(Err(Failure(status, message))) => {
            set_last_error(&message);
            status
        }
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            set_last_error(&format!("internal error (panic caught): {what}"));
            CroquisStatus::CroquisPanic
        }
    }
}

/// The message of the last failing call on this thread (empty if none):
/// UTF-8, NUL-terminated, owned by Croquis and valid until the next
/// failing call on this thread.
#[no_mangle]
pub extern "C" fn croquis_last_error() -> *const c_char {
    LAST_ERROR.with(|e| e.borrow().as_ptr())
}
