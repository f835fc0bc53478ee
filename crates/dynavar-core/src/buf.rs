//! Arrays of the record's length (the angle series, its prefix sums, the gap counts) that move
//! to a memory-mapped temporary file when they are large.
//!
//! Below [`spill_bytes`] a [`Buf`] is an ordinary heap allocation; at or above it, a file in
//! `$DYNAVAR_TMPDIR` (else the system's temporary directory) sized to the array (zero-filled by
//! the file system), mapped, and unlinked at once: its pages are file pages, which the system
//! writes back and reclaims as it needs, not anonymous memory, and nothing stays on disk once the
//! buffer is dropped (or the process ends). The default is never to spill; the Python package
//! sets the size (`dynavar.set_spill_size`).

use crate::alloc::Zeroable;
use crate::error::{CoreError, Result};
use std::ops::{Deref, DerefMut};
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

static SPILL_BYTES: AtomicU64 = AtomicU64::new(u64::MAX);
static SERIAL: AtomicU64 = AtomicU64::new(0);

/// Sets the size (bytes) from which a [`Buf`] lives in a mapped file.
pub fn set_spill_bytes(bytes: u64) {
    SPILL_BYTES.store(bytes.max(1), Relaxed);
}

/// The size of [`set_spill_bytes`].
pub fn spill_bytes() -> u64 {
    SPILL_BYTES.load(Relaxed)
}

enum Store<T> {
    Heap(Vec<T>),
    Mapped(memmap2::MmapMut),
}

/// A zero-initialised array of `len` elements, on the heap or in a mapped temporary file.
pub struct Buf<T: Zeroable> {
    store: Store<T>,
    len: usize,
}

impl<T: Zeroable> Buf<T> {
    /// `len` zeros; `what` names the array in a `TooLarge` error.
    pub fn zeroed(len: usize, what: &dyn Fn() -> String) -> Result<Self> {
        let bytes = (len as u128) * std::mem::size_of::<T>() as u128;
        if len == 0 || bytes < spill_bytes() as u128 {
            return Ok(Buf { store: Store::Heap(crate::alloc::zeroed(len, what)?), len });
        }
        let fail = |why: String| CoreError::TooLarge { what: format!("{} in a temporary file ({why})", what()), bytes, limit: crate::alloc::max_bytes() };
        let dir = std::env::var_os("DYNAVAR_TMPDIR").map(std::path::PathBuf::from).unwrap_or_else(std::env::temp_dir);
        let path = dir.join(format!("dynavar-{}-{}.bin", std::process::id(), SERIAL.fetch_add(1, Relaxed)));
        let file = std::fs::OpenOptions::new().read(true).write(true).create_new(true).open(&path).map_err(|e| fail(format!("{}: {e}", path.display())))?;
        let sized = file.set_len(bytes as u64);
        // SAFETY: the file was just created by this process under a unique name and is unlinked
        // below; nothing else maps or truncates it while the map lives.
        let map = sized.and_then(|_| unsafe { memmap2::MmapMut::map_mut(&file) });
        let _ = std::fs::remove_file(&path); // the mapping keeps the file; nothing stays on disk
        let map = map.map_err(|e| fail(format!("{}: {e}", dir.display())))?;
        Ok(Buf { store: Store::Mapped(map), len })
    }

    /// A buffer holding `v`.
    pub fn from_vec(v: Vec<T>) -> Self {
        let len = v.len();
        Buf { store: Store::Heap(v), len }
    }

    /// Whether the buffer lives in a mapped file.
    pub fn is_mapped(&self) -> bool {
        matches!(self.store, Store::Mapped(_))
    }
}

impl<T: Zeroable> Deref for Buf<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        match &self.store {
            Store::Heap(v) => v,
            // SAFETY: the map holds len * size_of::<T>() bytes, page-aligned (so aligned for T),
            // zero-filled or written only through this buffer as T values; zero bits are a valid T.
            Store::Mapped(m) => unsafe { std::slice::from_raw_parts(m.as_ptr() as *const T, self.len) },
        }
    }
}

impl<T: Zeroable> DerefMut for Buf<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        match &mut self.store {
            Store::Heap(v) => v,
            // SAFETY: as for `deref`; the map is borrowed mutably through `self`.
            Store::Mapped(m) => unsafe { std::slice::from_raw_parts_mut(m.as_mut_ptr() as *mut T, self.len) },
        }
    }
}

impl<T: Zeroable> Clone for Buf<T> {
    fn clone(&self) -> Self {
        match &self.store {
            Store::Heap(v) => Buf::from_vec(v.clone()),
            Store::Mapped(_) => {
                let mut b = Buf::zeroed(self.len, &|| "a copy of a buffer".into()).unwrap_or_else(|_| Buf::from_vec(self.to_vec()));
                b.copy_from_slice(self);
                b
            }
        }
    }
}

impl<T: Zeroable + std::fmt::Debug> std::fmt::Debug for Buf<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Buf({} elements{})", self.len, if self.is_mapped() { ", mapped" } else { "" })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_large_buffer_lives_in_an_unlinked_mapped_file() {
        // the spill size is process-wide: this test sets it only for a size no other test uses
        let before = spill_bytes();
        set_spill_bytes(1 << 20);
        let mut b: Buf<f64> = Buf::zeroed(1 << 18, &|| "a test buffer".into()).unwrap();
        set_spill_bytes(before);
        assert!(b.is_mapped() && b.len() == 1 << 18 && b.iter().all(|&v| v == 0.0));
        b[12345] = 2.5;
        let c = b.clone();
        assert_eq!(c[12345], 2.5);
        let dir = std::env::var_os("DYNAVAR_TMPDIR").map(std::path::PathBuf::from).unwrap_or_else(std::env::temp_dir);
        let me = format!("dynavar-{}-", std::process::id());
        let left = std::fs::read_dir(dir).unwrap().filter_map(|e| e.ok()).filter(|e| e.file_name().to_string_lossy().starts_with(&me)).count();
        assert_eq!(left, 0, "no file stays on disk");
        let small: Buf<u32> = Buf::zeroed(10, &|| "small".into()).unwrap();
        assert!(!small.is_mapped());
    }
}
