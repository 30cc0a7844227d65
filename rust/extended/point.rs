//! One point of the extended step, every term in the contract's order: the formula the
//! vectorised rows (row.rs) must match bit for bit, and the path of the points near an
//! edge and of the special points.

use glam::Vec2;

use super::{length2, pull_from, ExtendedInput, DOWN, DOWN2, DOWN_LEFT, DOWN_RIGHT, RIGHT, RIGHT2};
use crate::consts::ExtraConsts;
use crate::row::displacement;
use crate::step::{self, fma};

/// Point i's displacement d (from p and its previous position or, when `VEL`, velocity
/// q) and the increment of damper, drag, wind, gravity and the random force: the terms
/// before the springs, shared by `point` and the vectorised rows.
#[inline(always)]
pub(super) fn body<const EXT: bool, const VEL: bool>(
    inp: &ExtendedInput<'_>,
    i: usize,
    p: Vec2,
    q: Vec2,
) -> ((f32, f32), (f32, f32)) {
    let (k, x) = (inp.k, inp.x);
    let (dx, dy) = displacement::<VEL>(k, p.x, p.y, q.x, q.y);
    let e = (
        fma(x.neg_drag_gain, dx, x.wind_x),
        fma(x.neg_drag_gain, dy, x.drift_y),
    );
    let e = if EXT {
        step::random(k, inp.step, i, e)
    } else {
        e
    };
    ((dx, dy), e)
}

/// The spring from p to point j, whose bit is point `owner`'s, of the family (gain,
/// -gain*rest_length). A plain function rather than a closure: a closure would be
/// compiled without the caller's target features (its FMAs would become libm calls).
#[inline(always)]
fn spring(
    inp: &ExtendedInput<'_>,
    p: Vec2,
    e: &mut (f32, f32),
    j: usize,
    owner: usize,
    bit: u8,
    (gain, ngr): (f32, f32),
) {
    pull_from(p, inp.cur[j], e, inp.torn(owner, bit), gain, ngr);
}

/// One point's new position, every term in the contract's order.
#[inline(always)]
pub(super) fn point<const EXT: bool, const VEL: bool>(
    inp: &ExtendedInput<'_>,
    r: usize,
    c: usize,
    user: Option<(f32, f32)>,
) -> Vec2 {
    let (k, x) = (inp.k, inp.x);
    let (rows, cols) = (k.rows, k.cols);
    let i = r * cols + c;
    let p = inp.cur[i];
    let ((dx, dy), mut e) = body::<EXT, VEL>(inp, i, p, inp.prev[i]);
    // A spring before p (left of it or above) is its other end's, one after it is p's.
    let structural = (k.spring_gain, k.neg_spring_gain_rest);
    if c > 0 {
        spring(inp, p, &mut e, i - 1, i - 1, RIGHT, structural);
    }
    if c + 1 < cols {
        spring(inp, p, &mut e, i + 1, i, RIGHT, structural);
    }
    if r > 0 {
        spring(inp, p, &mut e, i - cols, i - cols, DOWN, structural);
    }
    if r + 1 < rows {
        spring(inp, p, &mut e, i + cols, i, DOWN, structural);
    }
    if inp.f.shear {
        let shear = (x.shear_gain, x.neg_shear_gain_rest);
        if r > 0 && c > 0 {
            spring(
                inp,
                p,
                &mut e,
                i - cols - 1,
                i - cols - 1,
                DOWN_RIGHT,
                shear,
            );
        }
        if r > 0 && c + 1 < cols {
            spring(inp, p, &mut e, i - cols + 1, i - cols + 1, DOWN_LEFT, shear);
        }
        if r + 1 < rows && c > 0 {
            spring(inp, p, &mut e, i + cols - 1, i, DOWN_LEFT, shear);
        }
        if r + 1 < rows && c + 1 < cols {
            spring(inp, p, &mut e, i + cols + 1, i, DOWN_RIGHT, shear);
        }
    }
    if inp.f.bend {
        let bend = (x.bend_gain, x.neg_bend_gain_rest);
        if c > 1 {
            spring(inp, p, &mut e, i - 2, i - 2, RIGHT2, bend);
        }
        if c + 2 < cols {
            spring(inp, p, &mut e, i + 2, i, RIGHT2, bend);
        }
        if r > 1 {
            spring(inp, p, &mut e, i - 2 * cols, i - 2 * cols, DOWN2, bend);
        }
        if r + 2 < rows {
            spring(inp, p, &mut e, i + 2 * cols, i, DOWN2, bend);
        }
    }
    if let Some(f) = user {
        e = step::user_force(k, f, e);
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
pub(super) fn contact(x: &ExtraConsts, p: Vec2, mut n: Vec2) -> Vec2 {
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
pub(super) fn tears(inp: &ExtendedInput<'_>, r: usize, c: usize) -> u8 {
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
