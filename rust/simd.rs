//! Run-time choice of vector instructions for the band kernel.
//!
//! Every variant evaluates the same IEEE float32 operations (the fused multiply-adds are
//! explicit `mul_add`s, a hardware FMA or libm's correctly rounded `fmaf`), so results
//! are identical at every width; only speed differs. A variant is chosen only when the
//! CPU reports every feature it is compiled with.

use glam::Vec2;

use crate::extended::{self, ExtendedInput};
use crate::lane_pass::{self, PassIn, PassOut, PassScratch};
use crate::wavefront::{self, BandOut, PassInput, Scratch};

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Simd {
    Baseline,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Simd {
    /// The widest variant this CPU runs (`SOFTBODY_SIMD=baseline|avx2` caps it).
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            let cap = std::env::var("SOFTBODY_SIMD").unwrap_or_default();
            let avx2 = is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma");
            let avx512 = avx2
                && is_x86_feature_detected!("avx512f")
                && is_x86_feature_detected!("avx512dq")
                && is_x86_feature_detected!("avx512vl");
            match cap.as_str() {
                "baseline" => {}
                "avx2" if avx2 => return Simd::Avx2,
                _ if avx512 => return Simd::Avx512,
                _ if avx2 => return Simd::Avx2,
                _ => {}
            }
        }
        Simd::Baseline
    }

    pub fn name(self) -> &'static str {
        match self {
            Simd::Baseline => "baseline",
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => "avx2",
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => "avx512",
        }
    }

    /// One band of a pass, with the random force (`ext`) and velocity-mode (`vel`)
    /// variants chosen here so the hot loop tests neither.
    pub fn band(
        self,
        ext: bool,
        vel: bool,
        inp: PassInput<'_>,
        out: BandOut<'_>,
        s: &mut Scratch,
    ) -> Option<usize> {
        match (ext, vel) {
            (false, false) => self.band_with::<false, false>(inp, out, s),
            (false, true) => self.band_with::<false, true>(inp, out, s),
            (true, false) => self.band_with::<true, false>(inp, out, s),
            (true, true) => self.band_with::<true, true>(inp, out, s),
        }
    }

    fn band_with<const EXT: bool, const VEL: bool>(
        self,
        inp: PassInput<'_>,
        out: BandOut<'_>,
        s: &mut Scratch,
    ) -> Option<usize> {
        match self {
            Simd::Baseline => wavefront::band::<EXT, VEL>(inp, out, s),
            // SAFETY: detect() picks a variant only when the CPU has all its features.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => unsafe { band_avx2::<EXT, VEL>(inp, out, s) },
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => unsafe { band_avx512::<EXT, VEL>(inp, out, s) },
        }
    }
}

impl Simd {
    /// One band of one extended step (extended.rs), compiled like `band`.
    pub fn extended_band(
        self,
        ext: bool,
        vel: bool,
        inp: ExtendedInput<'_>,
        rows: (usize, usize),
        out: &mut [Vec2],
        out_broken: &mut [u8],
    ) -> bool {
        match (ext, vel) {
            (false, false) => self.extended_with::<false, false>(inp, rows, out, out_broken),
            (false, true) => self.extended_with::<false, true>(inp, rows, out, out_broken),
            (true, false) => self.extended_with::<true, false>(inp, rows, out, out_broken),
            (true, true) => self.extended_with::<true, true>(inp, rows, out, out_broken),
        }
    }

    fn extended_with<const EXT: bool, const VEL: bool>(
        self,
        inp: ExtendedInput<'_>,
        (r0, r1): (usize, usize),
        out: &mut [Vec2],
        out_broken: &mut [u8],
    ) -> bool {
        match self {
            Simd::Baseline => extended::band::<EXT, VEL>(inp, r0, r1, out, out_broken),
            // SAFETY: detect() picks a variant only when the CPU has all its features.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 | Simd::Avx512 => unsafe {
                extended_fma::<EXT, VEL>(inp, r0, r1, out, out_broken)
            },
        }
    }
}

impl Simd {
    /// Members per lane group: one float32 per member fills this variant's registers.
    pub fn lanes(self) -> usize {
        match self {
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => 16,
            _ => 8,
        }
    }

    /// One pass of a lane group (lane_pass.rs), compiled like `band`; `L` must be
    /// `lanes()` for the speed, any width gives the same bits.
    pub fn lane_pass<const L: usize>(
        self,
        ext: bool,
        vel: bool,
        inp: PassIn<'_, L>,
        out: PassOut<'_>,
        s: &mut PassScratch,
    ) -> [usize; L] {
        match (ext, vel) {
            (false, false) => self.lane_pass_with::<L, false, false>(inp, out, s),
            (false, true) => self.lane_pass_with::<L, false, true>(inp, out, s),
            (true, false) => self.lane_pass_with::<L, true, false>(inp, out, s),
            (true, true) => self.lane_pass_with::<L, true, true>(inp, out, s),
        }
    }

    fn lane_pass_with<const L: usize, const EXT: bool, const VEL: bool>(
        self,
        inp: PassIn<'_, L>,
        out: PassOut<'_>,
        s: &mut PassScratch,
    ) -> [usize; L] {
        match self {
            Simd::Baseline => lane_pass::pass::<L, EXT, VEL>(inp, out, s),
            // SAFETY: detect() picks a variant only when the CPU has all its features.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => unsafe { lane_pass_avx2::<L, EXT, VEL>(inp, out, s) },
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => unsafe { lane_pass_avx512::<L, EXT, VEL>(inp, out, s) },
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn lane_pass_avx2<const L: usize, const EXT: bool, const VEL: bool>(
    inp: PassIn<'_, L>,
    out: PassOut<'_>,
    s: &mut PassScratch,
) -> [usize; L] {
    lane_pass::pass::<L, EXT, VEL>(inp, out, s)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
fn lane_pass_avx512<const L: usize, const EXT: bool, const VEL: bool>(
    inp: PassIn<'_, L>,
    out: PassOut<'_>,
    s: &mut PassScratch,
) -> [usize; L] {
    lane_pass::pass::<L, EXT, VEL>(inp, out, s)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn extended_fma<const EXT: bool, const VEL: bool>(
    inp: ExtendedInput<'_>,
    r0: usize,
    r1: usize,
    out: &mut [Vec2],
    out_broken: &mut [u8],
) -> bool {
    extended::band::<EXT, VEL>(inp, r0, r1, out, out_broken)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn band_avx2<const EXT: bool, const VEL: bool>(
    inp: PassInput<'_>,
    out: BandOut<'_>,
    s: &mut Scratch,
) -> Option<usize> {
    wavefront::band::<EXT, VEL>(inp, out, s)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
fn band_avx512<const EXT: bool, const VEL: bool>(
    inp: PassInput<'_>,
    out: BandOut<'_>,
    s: &mut Scratch,
) -> Option<usize> {
    wavefront::band::<EXT, VEL>(inp, out, s)
}
