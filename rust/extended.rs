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
    let q = inp.prev[i];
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
    let cols = inp.k.cols;
    let base = r0 * cols;
    for r in r0..r1 {
        for c in 0..cols {
            out[r * cols + c - base] = point::<EXT, VEL>(&inp, r, c, None);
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
    if inp.f.tear {
        for r in r0..r1 {
            for c in 0..cols {
                out_broken[r * cols + c - base] = tears(&inp, r, c);
            }
        }
    }
    out.iter()
        .fold(true, |ok, p| ok & p.x.is_finite() & p.y.is_finite())
}
