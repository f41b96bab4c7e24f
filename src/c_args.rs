//! Arguments from C callers, shared by the FMI 2.0 and FMI 3.0 layers: arrays that may be
//! null when empty, and C strings.

use std::ffi::{CStr, c_char};

/// A slice from a C array, `None` if it is null while `n > 0`.
///
/// # Safety
/// `ptr` must point to `n` valid elements if not null.
pub(crate) unsafe fn slice<'a, T>(ptr: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if ptr.is_null() {
        None
    } else {
        // SAFETY: caller guarantees `n` valid elements.
        Some(unsafe { std::slice::from_raw_parts(ptr, n) })
    }
}

/// A mutable slice from a C array, `None` if it is null while `n > 0`.
///
/// # Safety
/// `ptr` must point to `n` valid, writable elements if not null.
pub(crate) unsafe fn slice_mut<'a, T>(ptr: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if ptr.is_null() {
        None
    } else {
        // SAFETY: caller guarantees `n` valid elements.
        Some(unsafe { std::slice::from_raw_parts_mut(ptr, n) })
    }
}

/// An owned string from a C string; `None` for null, `Some(Err)` for invalid UTF-8.
///
/// # Safety
/// `s` must be null or a NUL-terminated string.
pub(crate) unsafe fn string(s: *const c_char) -> Option<Result<String, std::str::Utf8Error>> {
    if s.is_null() {
        None
    } else {
        // SAFETY: caller guarantees NUL termination.
        Some(unsafe { CStr::from_ptr(s) }.to_str().map(str::to_owned))
    }
}
