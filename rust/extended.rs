//! The extended step: the specification's model plus the terms of extras.rs, one step
//! per pass, point by point (docs/step-contract.md, "Extended step").
//!
//! This is the documented slower path: bend springs reach two rows away and tearing
//! changes the springs as the run goes, so it does not take the temporal blocking of
//! wavefront.rs; the specification's model (every extra off) never comes here.

use glam::Vec2;

use crate::consts::{ExtraConsts, StepConsts};
use crate::special::Special;
use crate::step::{self, fma};

/// The springs a point owns, one bit each in its byte of the broken-spring state: the
/// one to its right, below it, down-right, down-left, two to the right, two below.
pub const RIGHT: u8 = 1;
pub const DOWN: u8 = 2;
pub const DOWN_RIGHT: u8 = 4;
pub const DOWN_LEFT: u8 = 8;
pub const RIGHT2: u8 = 16;
pub const DOWN2: u8 = 32;

/// The bits of springs point i owns in a rows x cols grid with these families on.
pub fn possible(rows: usize, cols: usize, i: usize, shear: bool, bend: bool) -> u8 {
    let (r, c) = (i / cols, i % cols);
    let mut bits = 0;
    if c + 1 < cols {
        bits |= RIGHT;
    }
    if r + 1 < rows {
        bits |= DOWN;
    }
    if shear && r + 1 < rows && c + 1 < cols {
        bits |= DOWN_RIGHT;
    }
    if shear && r + 1 < rows && c > 0 {
        bits |= DOWN_LEFT;
    }
    if bend && c + 2 < cols {
        bits |= RIGHT2;
    }
    if bend && r + 2 < rows {
        bits |= DOWN2;
    }
    bits
}

/// Which extra terms a step evaluates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Features {
    pub shear: bool,
    pub bend: bool,
    pub tear: bool,
    pub obstacles: bool,
}

/// What one step reads.
#[derive(Clone, Copy)]
pub struct ExtInput<'a> {
    pub k: &'a StepConsts,
    pub x: &'a ExtraConsts,
    pub f: Features,
    pub step: u64,
    /// Previous positions, or explicit velocities when `VEL`.
    pub prev: &'a [Vec2],
    pub cur: &'a [Vec2],
    /// Broken-spring bits (empty when nothing tears).
    pub broken: &'a [u8],
    pub specials: &'a [Special],
}

impl ExtInput<'_> {
    #[inline(always)]
    fn intact(&self, i: usize, bit: u8) -> bool {
        !self.f.tear || self.broken[i] & bit == 0
    }
}

/// The scale of a spring of one family (gain, -gain*rest) whose squared length is d2;
/// `step::spring_scale` is this with the structural constants.
#[inline(always)]
fn scale(gain: f32, neg_gain_rest: f32, d2: f32) -> f32 {
    let s = fma(neg_gain_rest, step::inv_length(d2), gain);
    if d2 > step::MIN_LENGTH2 {
        s
    } else {
        0.0
    }
}

#[inline(always)]
fn length2(p: Vec2, q: Vec2) -> f32 {
    let (dx, dy) = (q.x - p.x, q.y - p.y);
    fma(dx, dx, dy * dy)
}

/// Point i's displacement d (from p and its previous position or, when `VEL`, velocity
/// q) and the increment of damper, drag, wind, gravity and the random force: the terms
/// before the springs, shared by `point` and the vectorised rows.
#[inline(always)]
fn body<const EXT: bool, const VEL: bool>(
    inp: &ExtInput<'_>,
    i: usize,
    p: Vec2,
    q: Vec2,
) -> ((f32, f32), (f32, f32)) {
    let (k, x) = (inp.k, inp.x);
    let (dx, dy) = if VEL {
        (q.x * k.dt, q.y * k.dt)
    } else {
        (p.x - q.x, p.y - q.y)
    };
    let mut e = (
        fma(x.neg_drag_gain, dx, x.wind_x),
        fma(x.neg_drag_gain, dy, x.drift_y),
    );
    if EXT {
        let n = i as u64;
        e.0 = fma(
            k.external_gain,
            crate::rng::uniform(k.seed, inp.step, n, 0),
            e.0,
        );
        e.1 = fma(
            k.external_gain,
            crate::rng::uniform(k.seed, inp.step, n, 1),
            e.1,
        );
    }
    ((dx, dy), e)
}

/// One point's new position, every term in the contract's order.
#[inline(always)]
pub fn point<const EXT: bool, const VEL: bool>(
    inp: &ExtInput<'_>,
    r: usize,
    c: usize,
    user: Option<(f32, f32)>,
) -> Vec2 {
    let (k, x) = (inp.k, inp.x);
    let (rows, cols) = (k.rows, k.cols);
    let i = r * cols + c;
    let p = inp.cur[i];
    let ((dx, dy), mut e) = body::<EXT, VEL>(inp, i, p, inp.prev[i]);
    // A plain function rather than a closure: a closure would be compiled without the
    // caller's target features (its FMAs would become libm calls).
    #[inline(always)]
    fn spring(
        inp: &ExtInput<'_>,
        p: Vec2,
        e: &mut (f32, f32),
        j: usize,
        intact: bool,
        gain: f32,
        ngr: f32,
    ) {
        let o = inp.cur[j];
        let s = if intact {
            scale(gain, ngr, length2(p, o))
        } else {
            0.0
        };
        *e = step::pull(s, o.x, o.y, p.x, p.y, *e);
    }
    let (sg, sgr) = (k.spring_gain, k.neg_spring_gain_rest);
    if c > 0 {
        spring(inp, p, &mut e, i - 1, inp.intact(i - 1, RIGHT), sg, sgr);
    }
    if c + 1 < cols {
        spring(inp, p, &mut e, i + 1, inp.intact(i, RIGHT), sg, sgr);
    }
    if r > 0 {
        spring(
            inp,
            p,
            &mut e,
            i - cols,
            inp.intact(i - cols, DOWN),
            sg,
            sgr,
        );
    }
    if r + 1 < rows {
        spring(inp, p, &mut e, i + cols, inp.intact(i, DOWN), sg, sgr);
    }
    if inp.f.shear {
        let (g, ngr) = (x.shear_gain, x.neg_shear_gain_rest);
        if r > 0 && c > 0 {
            spring(
                inp,
                p,
                &mut e,
                i - cols - 1,
                inp.intact(i - cols - 1, DOWN_RIGHT),
                g,
                ngr,
            );
        }
        if r > 0 && c + 1 < cols {
            spring(
                inp,
                p,
                &mut e,
                i - cols + 1,
                inp.intact(i - cols + 1, DOWN_LEFT),
                g,
                ngr,
            );
        }
        if r + 1 < rows && c > 0 {
            spring(
                inp,
                p,
                &mut e,
                i + cols - 1,
                inp.intact(i, DOWN_LEFT),
                g,
                ngr,
            );
        }
        if r + 1 < rows && c + 1 < cols {
            spring(
                inp,
                p,
                &mut e,
                i + cols + 1,
                inp.intact(i, DOWN_RIGHT),
                g,
                ngr,
            );
        }
    }
    if inp.f.bend {
        let (g, ngr) = (x.bend_gain, x.neg_bend_gain_rest);
        if c > 1 {
            spring(inp, p, &mut e, i - 2, inp.intact(i - 2, RIGHT2), g, ngr);
        }
        if c + 2 < cols {
            spring(inp, p, &mut e, i + 2, inp.intact(i, RIGHT2), g, ngr);
        }
        if r > 1 {
            spring(
                inp,
                p,
                &mut e,
                i - 2 * cols,
                inp.intact(i - 2 * cols, DOWN2),
                g,
                ngr,
            );
        }
        if r + 2 < rows {
            spring(inp, p, &mut e, i + 2 * cols, inp.intact(i, DOWN2), g, ngr);
        }
    }
    if let Some((fx, fy)) = user {
        e = (fma(k.gain, fx, e.0), fma(k.gain, fy, e.1));
    }
    let (nx, ny) = step::advance(p.x, p.y, dx, dy, e);
    let next = Vec2::new(nx, ny);
    if inp.f.obstacles {
        contact(x, p, next)
    } else {
        next
    }
}

/// Keeps a point out of the obstacles: the floor clamps its height and keeps `keep` of
/// its sideways motion; a circle it would enter keeps `keep` of the step's motion and
/// is then pushed out along the radius to the surface.
#[inline(always)]
pub fn contact(x: &ExtraConsts, p: Vec2, mut n: Vec2) -> Vec2 {
    if n.y < x.floor {
        n = Vec2::new(fma(x.keep, n.x - p.x, p.x), x.floor);
    }
    for &[cx, cy, radius, r2] in &x.circles {
        if length2(Vec2::new(cx, cy), n) < r2 {
            let m = Vec2::new(fma(x.keep, n.x - p.x, p.x), fma(x.keep, n.y - p.y, p.y));
            let q2 = length2(Vec2::new(cx, cy), m);
            n = if q2 >= r2 {
                m
            } else if q2 > step::MIN_LENGTH2 {
                let t = radius * step::inv_length(q2);
                Vec2::new(fma(m.x - cx, t, cx), fma(m.y - cy, t, cy))
            } else {
                Vec2::new(cx, cy + radius) // at the centre: straight up
            };
        }
    }
    n
}

/// The broken bits of point (r, c) after this step: its own springs that are intact and
/// longer than their family's limit now break (their force is zero from the next step).
#[inline(always)]
pub fn tears(inp: &ExtInput<'_>, r: usize, c: usize) -> u8 {
    let (rows, cols) = (inp.k.rows, inp.k.cols);
    let i = r * cols + c;
    let old = inp.broken[i];
    let p = inp.cur[i];
    let [t_struct, t_shear, t_bend] = inp.x.tear_d2;
    let owned: [(bool, usize, u8, f32); 6] = [
        (c + 1 < cols, i + 1, RIGHT, t_struct),
        (r + 1 < rows, i + cols, DOWN, t_struct),
        (
            inp.f.shear && r + 1 < rows && c + 1 < cols,
            i + cols + 1,
            DOWN_RIGHT,
            t_shear,
        ),
        (
            inp.f.shear && r + 1 < rows && c > 0,
            i + cols - 1,
            DOWN_LEFT,
            t_shear,
        ),
        (inp.f.bend && c + 2 < cols, i + 2, RIGHT2, t_bend),
        (inp.f.bend && r + 2 < rows, i + 2 * cols, DOWN2, t_bend),
    ];
    let mut bits = old;
    for (exists, j, bit, limit) in owned {
        if exists && old & bit == 0 && length2(p, inp.cur[j]) > limit {
            bits |= bit;
        }
    }
    bits
}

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
    fn new(inp: &ExtInput<'a>, r: usize, lo: usize, hi: usize, bend: bool) -> Self {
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

/// One spring's pull on p from o, zero when broken (a select, not a branch).
#[inline(always)]
fn pull_from(p: Vec2, o: Vec2, e: &mut (f32, f32), broken: bool, gain: f32, ngr: f32) {
    let s = scale(gain, ngr, length2(p, o));
    let s = if broken { 0.0 } else { s };
    *e = step::pull(s, o.x, o.y, p.x, p.y, *e);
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
    inp: &ExtInput<'_>,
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
fn row<const EXT: bool, const VEL: bool, const SHEAR: bool, const BEND: bool, const TEAR: bool>(
    inp: &ExtInput<'_>,
    plain: &ExtInput<'_>,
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
fn contact_row(x: &ExtraConsts, cur: &[Vec2], out: &mut [Vec2]) {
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
fn tears_row<const SHEAR: bool, const BEND: bool>(inp: &ExtInput<'_>, r: usize, out: &mut [u8]) {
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

/// One band of rows [r0, r1) of one step into `out` (its rows of the next positions)
/// and `out_broken` (its rows of the next broken bits, when tearing); true when every
/// new position is finite. Inlined into simd.rs's wrappers, so it is compiled with their
/// target features (else every fused multiply-add is a libm call).
#[inline(always)]
pub fn band<const EXT: bool, const VEL: bool>(
    inp: ExtInput<'_>,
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

type BandArgs<'a, 'o> = (ExtInput<'a>, usize, usize, &'o mut [Vec2], &'o mut [u8]);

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
    let plain = ExtInput {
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
    let from = inp.specials.partition_point(|s| s.index < base);
    for s in inp.specials[from..]
        .iter()
        .take_while(|s| s.index < r1 * cols)
    {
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
    out.iter()
        .fold(true, |ok, p| ok & p.x.is_finite() & p.y.is_finite())
}

#[cfg(test)]
mod tests {
    //! `band`'s vectorised rows against the plain per-point formula (`point`, `contact`
    //! and `tears` for every point, in order): the same bits for every family, grid
    //! shape and variant.
    use super::*;
    use crate::extras::{Circle, Extras};
    use crate::params::Params;

    fn noise(seed: &mut u64) -> f32 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 40) as f32) / 16_777_216.0 - 0.5
    }

    fn reference<const EXT: bool, const VEL: bool>(inp: &ExtInput<'_>) -> (Vec<Vec2>, Vec<u8>) {
        let (rows, cols) = (inp.k.rows, inp.k.cols);
        let mut out = Vec::new();
        let mut bits = Vec::new();
        for i in 0..rows * cols {
            let (r, c) = (i / cols, i % cols);
            let s = inp.specials.iter().find(|s| s.index == i);
            out.push(match s {
                Some(s) if s.pinned => inp.cur[i],
                Some(s) => point::<EXT, VEL>(inp, r, c, s.force),
                None => point::<EXT, VEL>(inp, r, c, None),
            });
            if inp.f.tear {
                bits.push(tears(inp, r, c));
            }
        }
        (out, bits)
    }

    fn check<const EXT: bool, const VEL: bool>(inp: ExtInput<'_>) {
        let n = inp.k.rows * inp.k.cols;
        let (want, want_bits) = reference::<EXT, VEL>(&inp);
        let mut out = vec![Vec2::ZERO; n];
        let mut bits = vec![0; if inp.f.tear { n } else { 0 }];
        band::<EXT, VEL>(inp, 0, inp.k.rows, &mut out, &mut bits);
        let b = |v: &[Vec2]| {
            v.iter()
                .map(|p| (p.x.to_bits(), p.y.to_bits()))
                .collect::<Vec<_>>()
        };
        let what = format!(
            "{}x{} {:?} ext={EXT} vel={VEL}",
            inp.k.rows, inp.k.cols, inp.f
        );
        assert_eq!(b(&out), b(&want), "{what}");
        assert_eq!(bits, want_bits, "{what}");
    }

    #[test]
    fn vectorised_rows_match_the_per_point_formula() {
        let mut seed = 7u64;
        for (rows, cols) in [
            (1, 1),
            (1, 9),
            (9, 1),
            (2, 2),
            (3, 5),
            (5, 3),
            (4, 6),
            (6, 7),
            (17, 29),
        ] {
            let p = Params {
                rows,
                cols,
                seed: 3,
                ..Params::default()
            };
            let cur: Vec<Vec2> = (0..rows * cols)
                .map(|i| {
                    let (r, c) = ((i / cols) as f32, (i % cols) as f32);
                    Vec2::new(
                        c * 1.02 + noise(&mut seed) * 0.3,
                        -r + noise(&mut seed) * 0.3,
                    )
                })
                .collect();
            let prev: Vec<Vec2> = cur
                .iter()
                .map(|q| *q + Vec2::new(noise(&mut seed), noise(&mut seed)) * 0.05)
                .collect();
            // Random broken bits, only on springs that exist.
            let broken: Vec<u8> = (0..rows * cols)
                .map(|i| (noise(&mut seed) * 256.0) as u8 & possible(rows, cols, i, true, true))
                .collect();
            let specials = crate::special::specials(
                &(0..rows * cols).map(|i| i % 7 == 3).collect::<Vec<_>>(),
                &[
                    (rows * cols / 2, (0.3, -0.2)),
                    (rows * cols - 1, (-0.1, 0.4)),
                ],
            );
            let x = Extras {
                shear_coeff: 4.0,
                bend_coeff: 1.5,
                tear_strain: Some(0.01),
                wind: (2.0, -1.0),
                wind_drag: 0.02,
                floor: Some(-(rows as f64) * 0.6),
                circles: vec![
                    Circle {
                        x: cols as f64 / 2.0,
                        y: -(rows as f64) / 2.0,
                        radius: 1.5,
                    },
                    Circle {
                        x: 1.0,
                        y: -1.0,
                        radius: 0.7,
                    },
                ],
                friction: 0.3,
            };
            let k = StepConsts::new(&p, true, 0.02);
            let xc = ExtraConsts::new(&p, &x, true);
            for mask in 0..16u8 {
                let f = Features {
                    shear: mask & 1 != 0,
                    bend: mask & 2 != 0,
                    tear: mask & 4 != 0,
                    obstacles: mask & 8 != 0,
                };
                let inp = ExtInput {
                    k: &k,
                    x: &xc,
                    f,
                    step: 11,
                    prev: &prev,
                    cur: &cur,
                    broken: if f.tear { &broken } else { &[] },
                    specials: &specials,
                };
                check::<false, false>(inp);
                check::<true, false>(inp);
                check::<false, true>(inp);
                check::<true, true>(inp);
            }
        }
    }
}
