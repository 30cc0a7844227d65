//! The counter-based random external force (docs/step-contract.md), identical on CPU
//! and GPU.

const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;
const STEP_MUL: u64 = 0xD1B5_4A32_D192_ED03;
const INDEX_MUL: u64 = 0x8CB9_2BA7_2F3D_8DD7;

/// Uniform in [-1, 1), from (seed, step, point index, component 0=x 1=y).
#[inline(always)]
pub fn uniform(seed: u64, step: u64, index: u64, comp: u64) -> f32 {
    let mut z = seed
        .wrapping_mul(GOLDEN)
        .wrapping_add(step.wrapping_mul(STEP_MUL))
        .wrapping_add((2 * index + comp).wrapping_mul(INDEX_MUL))
        .wrapping_add(GOLDEN);
    z ^= z >> 30;
    z = z.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z ^= z >> 27;
    z = z.wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    // 24 random bits, scaled exactly into [0, 1), then [-1, 1).
    ((z >> 40) as f32) * (1.0 / 16_777_216.0) * 2.0 - 1.0
}
