//! One band of rows of the extended step: the rows, then the special points, then the
//! torn bits; one compiled variant per combination of the families that change the
//! inner loops.

use glam::Vec2;

use super::point::point;
use super::row::{contact_row, row, tears_row};
use super::{ExtendedInput, Features};
use crate::special;

/// One band of rows [r0, r1) of one step into `out` (its rows of the next positions)
/// and `out_broken` (its rows of the next broken bits, when tearing); true when every
/// new position and velocity is finite. Inlined into simd.rs's wrappers, so it is compiled with their
/// target features (else every fused multiply-add is a libm call).
#[inline(always)]
pub fn band<const EXT: bool, const VEL: bool>(
    inp: ExtendedInput<'_>,
    r0: usize,
    r1: usize,
    out: &mut [Vec2],
    out_broken: &mut [u8],
) -> bool {
    let args = (inp, r0, r1, out, out_broken);
    match (inp.f.shear, inp.f.bend, inp.f.tear) {
        (false, false, false) => band_with::<EXT, VEL, false, false, false>(args),
        (true, false, false) => band_with::<EXT, VEL, true, false, false>(args),
        (false, true, false) => band_with::<EXT, VEL, false, true, false>(args),
        (true, true, false) => band_with::<EXT, VEL, true, true, false>(args),
        (false, false, true) => band_with::<EXT, VEL, false, false, true>(args),
        (true, false, true) => band_with::<EXT, VEL, true, false, true>(args),
        (false, true, true) => band_with::<EXT, VEL, false, true, true>(args),
        (true, true, true) => band_with::<EXT, VEL, true, true, true>(args),
    }
}

type BandArgs<'a, 'o> = (
    ExtendedInput<'a>,
    usize,
    usize,
    &'o mut [Vec2],
    &'o mut [u8],
);

#[inline(always)]
fn band_with<
    const EXT: bool,
    const VEL: bool,
    const SHEAR: bool,
    const BEND: bool,
    const TEAR: bool,
>(
    (inp, r0, r1, out, out_broken): BandArgs<'_, '_>,
) -> bool {
    let cols = inp.k.cols;
    let base = r0 * cols;
    let plain = ExtendedInput {
        f: Features {
            obstacles: false,
            ..inp.f
        },
        ..inp
    };
    for r in r0..r1 {
        let o = &mut out[(r - r0) * cols..(r - r0 + 1) * cols];
        row::<EXT, VEL, SHEAR, BEND, TEAR>(&inp, &plain, r, o);
        if inp.f.obstacles {
            contact_row(inp.x, &inp.cur[r * cols..(r + 1) * cols], o);
        }
    }
    for s in special::between(inp.specials, |s| s.index, base, r1 * cols) {
        let (r, c) = (s.index / cols, s.index % cols);
        out[s.index - base] = match s.force {
            _ if s.pinned => inp.cur[s.index],
            Some(f) => point::<EXT, VEL>(&inp, r, c, Some(f)),
            None => out[s.index - base],
        };
    }
    if TEAR {
        for r in r0..r1 {
            let o = &mut out_broken[(r - r0) * cols..(r - r0 + 1) * cols];
            tears_row::<SHEAR, BEND>(&inp, r, o);
        }
    }
    // Every coordinate and velocity finite (step::step_is_finite, point by point).
    let limit = inp.k.velocity_limit;
    let cur = &inp.cur[base..base + out.len()];
    out.iter().zip(cur).fold(true, |ok, (n, c)| {
        ok & ((n.x - c.x).abs() < limit) & ((n.y - c.y).abs() < limit)
    })
}
