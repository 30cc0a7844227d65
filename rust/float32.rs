//! The float32 operations of a step, on one value (`f32`) or on L lanes at once
//! (`Lanes<L>`, one value per ensemble member).
//!
//! The step's primitives (step.rs, row.rs) are written once over `Float32`, so the lane
//! kernel runs the very operations of the scalar one, each lane its own correctly
//! rounded IEEE float32 operation: identical bits by construction. `Lanes` ops are
//! plain loops over the lanes, which the compiler turns into one vector instruction in
//! a function compiled for AVX2 or AVX-512 (simd.rs).

// Lane loops index several arrays by lane at once: the loop form the vectoriser reads.
#![allow(clippy::needless_range_loop)]

use std::ops::{Add, Mul, Neg, Sub};

pub trait Float32:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Neg<Output = Self>
{
    fn splat(v: f32) -> Self;
    /// a * b + c with one rounding.
    fn mul_add(self, b: Self, c: Self) -> Self;
    /// The float whose bit pattern is `magic - (bits(self) >> 1)` (exact integer ops).
    fn rsqrt_guess(self, magic: u32) -> Self;
    /// `self` where `d2 > threshold`, else +0.0.
    fn above(self, d2: Self, threshold: f32) -> Self;
}

impl Float32 for f32 {
    #[inline(always)]
    fn splat(v: f32) -> Self {
        v
    }

    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        f32::mul_add(self, b, c)
    }

    #[inline(always)]
    fn rsqrt_guess(self, magic: u32) -> Self {
        f32::from_bits(magic.wrapping_sub(self.to_bits() >> 1))
    }

    #[inline(always)]
    fn above(self, d2: Self, threshold: f32) -> Self {
        if d2 > threshold {
            self
        } else {
            0.0
        }
    }
}

/// L float32 values, one per lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lanes<const L: usize>(pub [f32; L]);

impl<const L: usize> Lanes<L> {
    #[inline(always)]
    pub fn load(s: &[f32; L]) -> Self {
        Lanes(*s)
    }

    /// `a` in the lanes where `mask` is set, else `b`.
    #[inline(always)]
    pub fn select(mask: &[bool; L], a: Self, b: Self) -> Self {
        let mut r = b.0;
        for l in 0..L {
            let m = 0u32.wrapping_sub(mask[l] as u32); // as in `above`: no branch
            r[l] = f32::from_bits((a.0[l].to_bits() & m) | (b.0[l].to_bits() & !m));
        }
        Lanes(r)
    }
}

macro_rules! lanewise {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const L: usize> $trait for Lanes<L> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, o: Self) -> Self {
                let mut r = self.0;
                for l in 0..L {
                    r[l] = self.0[l] $op o.0[l];
                }
                Lanes(r)
            }
        }
    };
}

lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);

impl<const L: usize> Neg for Lanes<L> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        let mut r = self.0;
        for v in &mut r {
            *v = -*v;
        }
        Lanes(r)
    }
}

impl<const L: usize> Float32 for Lanes<L> {
    #[inline(always)]
    fn splat(v: f32) -> Self {
        Lanes([v; L])
    }

    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        let mut r = self.0;
        for l in 0..L {
            r[l] = f32::mul_add(self.0[l], b.0[l], c.0[l]);
        }
        Lanes(r)
    }

    #[inline(always)]
    fn rsqrt_guess(self, magic: u32) -> Self {
        let mut r = self.0;
        for l in 0..L {
            r[l] = f32::from_bits(magic.wrapping_sub(self.0[l].to_bits() >> 1));
        }
        Lanes(r)
    }

    #[inline(always)]
    fn above(self, d2: Self, threshold: f32) -> Self {
        // A bit mask, not a branch: the compiler would move the work that feeds a lane
        // behind a per-lane test and leave the loop unvectorised. Keeping all bits or
        // none is the select itself (none is +0.0).
        let mut r = self.0;
        for l in 0..L {
            let keep = 0u32.wrapping_sub((d2.0[l] > threshold) as u32);
            r[l] = f32::from_bits(self.0[l].to_bits() & keep);
        }
        Lanes(r)
    }
}
