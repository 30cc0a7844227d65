//! Fallible allocation: a grid too large for memory is an error, not an abort.

use crate::error::CoreError;

/// A vector of `n` copies of `value`, or `OutOfMemory` naming the bytes asked for.
pub fn filled<T: Clone>(n: usize, value: T) -> Result<Vec<T>, CoreError> {
    let bytes = n.saturating_mul(std::mem::size_of::<T>());
    let mut v = Vec::new();
    v.try_reserve_exact(n)
        .map_err(|_| CoreError::OutOfMemory { bytes })?;
    v.resize(n, value);
    Ok(v)
}
