//! The counter-based random external force (docs/step-contract.md), identical on CPU
//! and GPU.

use crate::contract::{
    RNG_GOLDEN as GOLDEN, RNG_INDEX_MUL as INDEX_MUL, RNG_MIX1, RNG_MIX2, RNG_STEP_MUL as STEP_MUL,
};

/// Uniform in [-1, 1), from (seed, step, point index, component 0=x 1=y).
#[inline(always)]
pub fn uniform(seed: u64, step: u64, index: u64, comp: u64) -> f32 {
    let mut z = seed
        .wrapping_mul(GOLDEN)
        .wrapping_add(step.wrapping_mul(STEP_MUL))
        .wrapping_add((2 * index + comp).wrapping_mul(INDEX_MUL))
        .wrapping_add(GOLDEN);
    z ^= z >> 30;
    z = z.wrapping_mul(RNG_MIX1);
    z ^= z >> 27;
    z = z.wrapping_mul(RNG_MIX2);
    z ^= z >> 31;
    // 24 random bits, scaled exactly into [0, 1), then [-1, 1).
    ((z >> 40) as f32) * (1.0 / 16_777_216.0) * 2.0 - 1.0
}
