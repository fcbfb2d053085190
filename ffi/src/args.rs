//! Checks on what C hands in: null and misaligned pointers, zero or
//! overflowing lengths, strings that are not UTF-8. Each returns a
//! [`Failure`] instead of touching a bad pointer.

use crate::status::{CroquisStatus, Failure};
use std::ffi::{c_char, CStr};

fn check_ptr<T>(ptr: *const T, what: &str) -> Result<(), Failure> {
    if ptr.is_null() {
        return Err(Failure(
            CroquisStatus::CroquisNullArgument,
            format!("{what} is null"),
        ));
    }
    if !ptr.is_aligned() {
        return Err(Failure::invalid(format!(
            "{what} is not aligned to {} bytes",
            std::mem::align_of::<T>()
        )));
    }
    Ok(())
}

fn check_len<T>(len: usize, what: &str) -> Result<(), Failure> {
    if len == 0 {
        return Err(Failure::invalid(format!("{what} has zero length")));
    }
    if len
        .checked_mul(std::mem::size_of::<T>())
        .is_none_or(|b| b > isize::MAX as usize)
    {
        return Err(Failure::invalid(format!(
            "{what}: length {len} is too large"
        )));
    }
    Ok(())
}

/// A shared reference from a non-null, aligned pointer.
///
/// # Safety
/// A non-null `ptr` must point to a live `T` not mutated during the call.
pub(crate) unsafe fn by_ref<'a, T>(ptr: *const T, what: &str) -> Result<&'a T, Failure> {
    check_ptr(ptr, what)?;
    // SAFETY: non-null and aligned (checked); live per the caller.
    Ok(unsafe { &*ptr })
}

/// An exclusive reference from a non-null, aligned pointer.
///
/// # Safety
/// A non-null `ptr` must point to a live `T` that nothing else accesses
/// during the call.
pub(crate) unsafe fn by_mut<'a, T>(ptr: *mut T, what: &str) -> Result<&'a mut T, Failure> {
    check_ptr(ptr, what)?;
    // SAFETY: non-null and aligned (checked); exclusive per the caller.
    Ok(unsafe { &mut *ptr })
}

/// A slice of `len` elements; zero length is refused.
///
/// # Safety
/// A non-null `ptr` must point to `len` live elements, not mutated during
/// the call.
pub(crate) unsafe fn slice<'a, T>(
    ptr: *const T,
    len: usize,
    what: &str,
) -> Result<&'a [T], Failure> {
    check_ptr(ptr, what)?;
    check_len::<T>(len, what)?;
    // SAFETY: non-null, aligned, length bounded (checked); live per the caller.
    Ok(unsafe { std::slice::from_raw_parts(ptr, len) })
}

/// A mutable slice of `len` elements; zero length is refused.
///
/// # Safety
/// A non-null `ptr` must point to `len` live elements that nothing else
/// accesses during the call.
pub(crate) unsafe fn slice_mut<'a, T>(
    ptr: *mut T,
    len: usize,
    what: &str,
) -> Result<&'a mut [T], Failure> {
    check_ptr(ptr, what)?;
    check_len::<T>(len, what)?;
    // SAFETY: non-null, aligned, length bounded (checked); exclusive per
    // the caller.
    Ok(unsafe { std::slice::from_raw_parts_mut(ptr, len) })
}

/// [`by_mut`] of an optional output: `None` for a null pointer.
///
/// # Safety
/// As [`by_mut`] for a non-null `ptr`.
pub(crate) unsafe fn optional_out<'a, T>(
    ptr: *mut T,
    what: &str,
) -> Result<Option<&'a mut T>, Failure> {
    if ptr.is_null() {
        return Ok(None);
    }
    // SAFETY: non-null; the rest per the caller.
    unsafe { by_mut(ptr, what) }.map(Some)
}

/// [`slice_mut`] of an optional buffer: `None` for a null pointer.
///
/// # Safety
/// As [`slice_mut`] for a non-null `ptr`.
pub(crate) unsafe fn optional_mut<'a, T>(
    ptr: *mut T,
    len: usize,
    what: &str,
) -> Result<Option<&'a mut [T]>, Failure> {
    if ptr.is_null() {
        return Ok(None);
    }
    // SAFETY: non-null; the rest per the caller.
    unsafe { slice_mut(ptr, len, what) }.map(Some)
}

/// A UTF-8 string from a NUL-terminated C string.
///
/// # Safety
/// A non-null `ptr` must point to a NUL-terminated string.
pub(crate) unsafe fn text<'a>(ptr: *const c_char, what: &str) -> Result<&'a str, Failure> {
    check_ptr(ptr, what)?;
    // SAFETY: non-null (checked), NUL-terminated per the caller.
    let s = unsafe { CStr::from_ptr(ptr) };
    s.to_str()
        .map_err(|e| Failure::invalid(format!("{what} is not UTF-8: {e}")))
}
