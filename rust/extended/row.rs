//! One row of the extended step: the interior columns without bounds tests and with
//! every choice a select, so each loop vectorises; the columns near an edge through
//! `point`. The same operations per point as point.rs, so the same bits.

use glam::Vec2;

use super::point::{body, point, tears};
use super::{length2, pull_from, ExtendedInput};
use super::{DOWN, DOWN2, DOWN_LEFT, DOWN_RIGHT, RIGHT, RIGHT2};
use crate::consts::ExtraConsts;
use crate::step::{self, fma};

/// The rows around one row's interior columns [lo, hi), each sliced so that element c
/// is the neighbour of column lo + c (so the loop over c needs no bounds tests).
struct Hood<'a> {
    /// This point, its left, right, up, down neighbours; then up-left, up-right,
    /// down-left, down-right (shear); then two left, two right, two up, two down (bend).
    pos: [&'a [Vec2]; 13],
    prev: &'a [Vec2],
    /// Broken bits of the owners of those springs: this point, left, up, up-left,
    /// up-right, two left, two up (empty slices when nothing tears).
    bits: [&'a [u8]; 7],
}

impl<'a> Hood<'a> {
    fn new(inp: &ExtendedInput<'a>, r: usize, lo: usize, hi: usize, bend: bool) -> Self {
        let cols = inp.k.cols;
        let at = |rr: usize, dc: isize| -> &'a [Vec2] {
            let s = (rr * cols + lo).wrapping_add_signed(dc);
            &inp.cur[s..s + (hi - lo)]
        };
        let (up, down) = (r - 1, r + 1);
        let (up2, down2) = if bend { (r - 2, r + 2) } else { (r, r) };
        let pos = [
            at(r, 0),
            at(r, -1),
            at(r, 1),
            at(up, 0),
            at(down, 0),
            at(up, -1),
            at(up, 1),
            at(down, -1),
            at(down, 1),
            at(r, if bend { -2 } else { 0 }),
            at(r, if bend { 2 } else { 0 }),
            at(up2, 0),
            at(down2, 0),
        ];
        let start = r * cols + lo;
        let prev = &inp.prev[start..start + (hi - lo)];
        let bit = |rr: usize, dc: isize| -> &'a [u8] {
            if !inp.f.tear {
                return &[];
            }
            let s = (rr * cols + lo).wrapping_add_signed(dc);
            &inp.broken[s..s + (hi - lo)]
        };
        let bits = [
            bit(r, 0),
            bit(r, -1),
            bit(up, 0),
            bit(up, -1),
            bit(up, 1),
            bit(r, if bend { -2 } else { 0 }),
            bit(up2, 0),
        ];
        Hood { pos, prev, bits }
    }
}

/// The interior columns of one row: `point`'s terms in `point`'s order (no user force,
/// no contact: `band` applies those afterwards), with no bounds tests and every choice
/// a select, so the loop over the columns vectorises.
#[inline(always)]
fn interior<
    const EXT: bool,
    const VEL: bool,
    const SHEAR: bool,
    const BEND: bool,
    const TEAR: bool,
>(
    inp: &ExtendedInput<'_>,
    h: &Hood<'_>,
    first: usize,
    out: &mut [Vec2],
) {
    let (k, x) = (inp.k, inp.x);
    let len = out.len();
    let [p_, l_, r_, u_, d_, ul_, ur_, dl_, dr_, l2_, r2_, u2_, d2_] = h.pos.map(|s| &s[..len]);
    let prev = &h.prev[..len];
    let [bo, bl, bu, bul, bur, bl2, bu2] = if TEAR {
        h.bits.map(|s| &s[..len])
    } else {
        [&[][..]; 7]
    };
    let (sg, sgr) = (k.spring_gain, k.neg_spring_gain_rest);
    let (hg, hgr) = (x.shear_gain, x.neg_shear_gain_rest);
    let (bg, bgr) = (x.bend_gain, x.neg_bend_gain_rest);
    for c in 0..len {
        let p = p_[c];
        let ((dx, dy), mut e) = body::<EXT, VEL>(inp, first + c, p, prev[c]);
        // The owner's bit of each spring (never set without tearing).
        let b = |v: &[u8], bit: u8| TEAR && v[c] & bit != 0;
        pull_from(p, l_[c], &mut e, b(bl, RIGHT), sg, sgr);
        pull_from(p, r_[c], &mut e, b(bo, RIGHT), sg, sgr);
        pull_from(p, u_[c], &mut e, b(bu, DOWN), sg, sgr);
        pull_from(p, d_[c], &mut e, b(bo, DOWN), sg, sgr);
        if SHEAR {
            pull_from(p, ul_[c], &mut e, b(bul, DOWN_RIGHT), hg, hgr);
            pull_from(p, ur_[c], &mut e, b(bur, DOWN_LEFT), hg, hgr);
            pull_from(p, dl_[c], &mut e, b(bo, DOWN_LEFT), hg, hgr);
            pull_from(p, dr_[c], &mut e, b(bo, DOWN_RIGHT), hg, hgr);
        }
        if BEND {
            pull_from(p, l2_[c], &mut e, b(bl2, RIGHT2), bg, bgr);
            pull_from(p, r2_[c], &mut e, b(bo, RIGHT2), bg, bgr);
            pull_from(p, u2_[c], &mut e, b(bu2, DOWN2), bg, bgr);
            pull_from(p, d2_[c], &mut e, b(bo, DOWN2), bg, bgr);
        }
        let (nx, ny) = step::advance(p.x, p.y, dx, dy, e);
        out[c] = Vec2::new(nx, ny);
    }
}

/// One row's new positions without contact: the interior through `interior`, the
/// points near an edge through `point` (with contact off: `band` applies it to the
/// whole row afterwards, which is the same per point).
#[inline(always)]
pub(super) fn row<
    const EXT: bool,
    const VEL: bool,
    const SHEAR: bool,
    const BEND: bool,
    const TEAR: bool,
>(
    inp: &ExtendedInput<'_>,
    plain: &ExtendedInput<'_>,
    r: usize,
    out: &mut [Vec2],
) {
    let (rows, cols) = (inp.k.rows, inp.k.cols);
    let m = if BEND { 2 } else { 1 };
    let (lo, hi) = if r >= m && r + m < rows && cols > 2 * m {
        (m, cols - m)
    } else {
        (cols, cols)
    };
    for c in (0..lo).chain(hi..cols) {
        out[c] = point::<EXT, VEL>(plain, r, c, None);
    }
    if lo < hi {
        let hood = Hood::new(inp, r, lo, hi, BEND);
        interior::<EXT, VEL, SHEAR, BEND, TEAR>(inp, &hood, r * cols + lo, &mut out[lo..hi]);
    }
}

/// Contact for every point of a row: the floor, then each circle in turn (the same
/// per point as `contact`, one obstacle at a time so that each loop vectorises).
#[inline(always)]
pub(super) fn contact_row(x: &ExtraConsts, cur: &[Vec2], out: &mut [Vec2]) {
    let (floor, keep) = (x.floor, x.keep);
    for (n, &p) in out.iter_mut().zip(cur) {
        let below = n.y < floor;
        let m = Vec2::new(fma(keep, n.x - p.x, p.x), floor);
        *n = if below { m } else { *n };
    }
    for &[cx, cy, radius, r2] in &x.circles {
        for (n, &p) in out.iter_mut().zip(cur) {
            let inside = length2(Vec2::new(cx, cy), *n) < r2;
            let m = Vec2::new(fma(keep, n.x - p.x, p.x), fma(keep, n.y - p.y, p.y));
            let q2 = length2(Vec2::new(cx, cy), m);
            let t = radius * step::inv_length(q2);
            let pushed = Vec2::new(fma(m.x - cx, t, cx), fma(m.y - cy, t, cy));
            let centre = Vec2::new(cx, cy + radius); // at the centre: straight up
            let moved = if q2 >= r2 {
                m
            } else if q2 > step::MIN_LENGTH2 {
                pushed
            } else {
                centre
            };
            *n = if inside { moved } else { *n };
        }
    }
}

/// The broken bits of one row after this step (`tears` per point), the interior
/// columns without bounds tests or branches, so that loop vectorises.
#[inline(always)]
pub(super) fn tears_row<const SHEAR: bool, const BEND: bool>(
    inp: &ExtendedInput<'_>,
    r: usize,
    out: &mut [u8],
) {
    let (rows, cols) = (inp.k.rows, inp.k.cols);
    let m = if BEND { 2 } else { 1 };
    let (lo, hi) = if r + m < rows && cols > m + 1 {
        (1, cols - m)
    } else {
        (cols, cols)
    };
    for c in (0..lo).chain(hi..cols) {
        out[c] = tears(inp, r, c);
    }
    if lo >= hi {
        return;
    }
    let len = hi - lo;
    let i = r * cols + lo;
    let (d, d2) = (i + cols, i + if BEND { 2 * cols } else { cols });
    let sl = |s: usize| &inp.cur[s..s + len];
    let (p_, r_, d_, dr_, dl_) = (sl(i), sl(i + 1), sl(d), sl(d + 1), sl(d - 1));
    let (r2_, d2_) = (sl(i + if BEND { 2 } else { 1 }), sl(d2));
    let old_ = &inp.broken[i..i + len];
    let [t_struct, t_shear, t_bend] = inp.x.tear_d2;
    for (c, o) in out[lo..hi].iter_mut().enumerate() {
        let (p, old) = (p_[c], old_[c]);
        // A plain function: a closure would lose the caller's target features (FMA).
        #[inline(always)]
        fn snap(p: Vec2, old: u8, q: Vec2, bit: u8, limit: f32) -> u8 {
            if old & bit == 0 && length2(p, q) > limit {
                bit
            } else {
                0
            }
        }
        let snap = |q: Vec2, bit: u8, limit: f32| snap(p, old, q, bit, limit);
        let mut bits = old | snap(r_[c], RIGHT, t_struct) | snap(d_[c], DOWN, t_struct);
        if SHEAR {
            bits |= snap(dr_[c], DOWN_RIGHT, t_shear) | snap(dl_[c], DOWN_LEFT, t_shear);
        }
        if BEND {
            bits |= snap(r2_[c], RIGHT2, t_bend) | snap(d2_[c], DOWN2, t_bend);
        }
        *o = bits;
    }
}
