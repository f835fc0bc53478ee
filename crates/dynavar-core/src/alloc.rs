//! Allocations whose size follows from the caller's arguments (a surface of epochs x taus, a
//! schedule, the angle series of a long record): sized first, checked against a limit, and
//! reserved fallibly, so that a request too large for the machine is a [`CoreError::TooLarge`]
//! naming what it was for and the bytes it needs, never an abort of the process.
//!
//! The limit is one process-wide number of bytes for any single such allocation
//! ([`set_max_bytes`]; unlimited until set: the Python package sets it to the machine's
//! physical memory at import). Within the limit the allocation itself may still fail (the
//! operating system refuses it); that too is a `TooLarge` error.

use crate::error::{CoreError, Result};
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

static MAX_BYTES: AtomicU64 = AtomicU64::new(u64::MAX);

/// Sets the largest single allocation the core makes on a caller's behalf, in bytes.
pub fn set_max_bytes(bytes: u64) {
    MAX_BYTES.store(bytes.max(1), Relaxed);
}

/// The current limit of [`set_max_bytes`].
pub fn max_bytes() -> u64 {
    MAX_BYTES.load(Relaxed)
}

/// Element types whose all-zero bit pattern is the value zero.
pub trait Zeroable: Copy {}
impl Zeroable for f64 {}
impl Zeroable for u64 {}
impl Zeroable for u32 {}
impl Zeroable for i64 {}

/// Fails with `TooLarge` when `count` elements of `size` bytes exceed the limit.
pub fn check(what: &dyn Fn() -> String, count: u128, size: usize) -> Result<()> {
    let bytes = count.saturating_mul(size as u128);
    let limit = max_bytes();
    if bytes > limit as u128 {
        return Err(CoreError::TooLarge { what: what(), bytes, limit });
    }
    Ok(())
}

/// A vector of `len` zeros, from zeroed pages (untouched until written, as `vec![0; len]`), or
/// `TooLarge` when it exceeds the limit or the allocator refuses it. `what` says what the
/// vector is for, in the caller's terms.
pub fn zeroed<T: Zeroable>(len: usize, what: &dyn Fn() -> String) -> Result<Vec<T>> {
    check(what, len as u128, std::mem::size_of::<T>())?;
    if len == 0 || std::mem::size_of::<T>() == 0 {
        return Ok(Vec::new());
    }
    let too_large = || CoreError::TooLarge { what: what(), bytes: (len as u128) * std::mem::size_of::<T>() as u128, limit: max_bytes() };
    let layout = std::alloc::Layout::array::<T>(len).map_err(|_| too_large())?;
    // SAFETY: the layout has a non-zero size (len > 0, T not zero-sized).
    let ptr = unsafe { std::alloc::alloc_zeroed(layout) } as *mut T;
    if ptr.is_null() {
        return Err(too_large());
    }
    // SAFETY: `ptr` was allocated by the global allocator with the layout of `[T; len]`, which
    // is what a Vec of capacity `len` holds; all `len` elements are initialised (zero bits are
    // the value zero for every `Zeroable` type).
    Ok(unsafe { Vec::from_raw_parts(ptr, len, len) })
}

/// An empty vector with room for `len` elements, or `TooLarge` (as [`zeroed`]).
pub fn with_capacity<T>(len: usize, what: &dyn Fn() -> String) -> Result<Vec<T>> {
    check(what, len as u128, std::mem::size_of::<T>())?;
    let mut v = Vec::new();
    v.try_reserve_exact(len).map_err(|_| CoreError::TooLarge { what: what(), bytes: (len as u128) * std::mem::size_of::<T>() as u128, limit: max_bytes() })?;
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_what_the_machine_cannot_hold() {
        // far beyond any address space: the allocator refuses it, no abort
        let r = zeroed::<f64>(usize::MAX / 16, &|| "a test surface".into());
        match r {
            Err(CoreError::TooLarge { what, bytes, .. }) => {
                assert_eq!(what, "a test surface");
                assert_eq!(bytes, (usize::MAX / 16) as u128 * 8);
            }
            other => panic!("{other:?}"),
        }
        assert!(with_capacity::<u64>(usize::MAX / 4, &|| "x".into()).is_err());
        let v = zeroed::<u64>(1000, &|| "x".into()).unwrap();
        assert!(v.len() == 1000 && v.iter().all(|&x| x == 0));
        assert!(zeroed::<f64>(0, &|| "x".into()).unwrap().is_empty());
    }
}
