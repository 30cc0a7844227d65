//! Fallible allocation: a grid too large for memory is an error, never an abort.
//!
//! `vec![x; n]` aborts the whole process when the allocator refuses; these helpers
//! return `CoreError::OutOfMemory` naming the bytes asked for instead, which the
//! Python module turns into a `MemoryError`.

use crate::error::CoreError;

/// `n` copies of `value`.
pub fn try_vec<T: Clone>(value: T, n: usize) -> Result<Vec<T>, CoreError> {
    let mut v = try_with_capacity(n)?;
    v.resize(n, value);
    Ok(v)
}

/// An empty vector with room for exactly `n` items.
pub fn try_with_capacity<T>(n: usize) -> Result<Vec<T>, CoreError> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| CoreError::OutOfMemory {
        bytes: n.saturating_mul(std::mem::size_of::<T>()),
    })?;
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refused_allocation_is_an_error_naming_its_size() {
        let n = usize::MAX / 4;
        match try_vec(0u32, n) {
            Err(CoreError::OutOfMemory { bytes }) => assert_eq!(bytes, usize::MAX / 4 * 4),
            other => panic!("expected OutOfMemory, got {:?}", other.map(|v| v.len())),
        }
        let huge: Result<Vec<[u8; 16]>, _> = try_with_capacity(usize::MAX / 2);
        assert_eq!(
            huge.unwrap_err(),
            CoreError::OutOfMemory { bytes: usize::MAX }
        );
    }

    #[test]
    fn a_granted_allocation_is_filled() {
        assert_eq!(try_vec(7u8, 5).unwrap(), vec![7u8; 5]);
        let v: Vec<u64> = try_with_capacity(9).unwrap();
        assert!(v.is_empty() && v.capacity() == 9);
    }
}
