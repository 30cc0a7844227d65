//! One row of one step, in structure-of-arrays form: each spring evaluated once.
//!
//! A row's horizontal springs are evaluated once and used by both of their ends; the
//! vertical springs below a row are evaluated once and handed to the next row as its
//! springs above (`RowSprings`). The sums are the ones `step::point` makes, term for
//! term in the same order, so every point gets the same bits either way.

use crate::consts::StepConsts;
use crate::float32::Float32;
use crate::step::{self, Row};

/// Where a point's last displacement comes from.
#[inline(always)]
pub fn displacement<const VEL: bool>(
    k: &StepConsts,
    px: f32,
    py: f32,
    qx: f32,
    qy: f32,
) -> (f32, f32) {
    displacement_with::<VEL, _>(k.dt, px, py, qx, qy)
}

/// `displacement` from the one constant it reads (the lane kernel passes its lane's).
#[inline(always)]
pub fn displacement_with<const VEL: bool, F: Float32>(dt: F, px: F, py: F, qx: F, qy: F) -> (F, F) {
    if VEL {
        // q is an explicit velocity (first step after a state was set).
        (qx * dt, qy * dt)
    } else {
        // q is the previous position.
        (px - qx, py - qy)
    }
}

/// The inputs of one row at one step.
#[derive(Clone, Copy)]
pub struct RowIn<'a> {
    pub r: usize,
    pub up: Option<Row<'a>>,
    pub mid: Row<'a>,
    pub down: Option<Row<'a>>,
    /// Previous positions of this row (or velocities, when `VEL`).
    pub prev: Row<'a>,
    /// Scales of the springs between this row and the one above, when the row above
    /// was just computed from the same positions (else they are evaluated here).
    pub springs_up: Option<&'a [f32]>,
}

/// Per-row scratch: horizontal spring scales, and the vertical ones above and below.
pub struct RowScratch<'a> {
    pub horizontal: &'a mut [f32],
    pub up: &'a mut [f32],
    pub down: &'a mut [f32],
}

/// Computes row `inp.r` into (ox, oy) and the scales of the springs below it into
/// `scratch.down` (when there is a row below). No pins, no user forces.
#[inline(always)]
pub fn row<const EXT: bool, const VEL: bool>(
    k: &StepConsts,
    step: u64,
    inp: RowIn<'_>,
    scratch: RowScratch<'_>,
    ox: &mut [f32],
    oy: &mut [f32],
) {
    match (inp.up.is_some(), inp.down.is_some()) {
        (true, true) => row_with::<EXT, VEL, true, true>(k, step, inp, scratch, ox, oy),
        (true, false) => row_with::<EXT, VEL, true, false>(k, step, inp, scratch, ox, oy),
        (false, true) => row_with::<EXT, VEL, false, true>(k, step, inp, scratch, ox, oy),
        (false, false) => row_with::<EXT, VEL, false, false>(k, step, inp, scratch, ox, oy),
    }
}

/// A point on the left or right edge: the full formula (a plain function, not a
/// closure, so that it is compiled with the caller's vector instructions and FMA).
#[inline(always)]
fn edge<const EXT: bool, const VEL: bool>(
    k: &StepConsts,
    step: u64,
    inp: &RowIn<'_>,
    c: usize,
) -> (f32, f32) {
    let (mid, prev) = (inp.mid, inp.prev);
    let d = displacement::<VEL>(k, mid.x[c], mid.y[c], prev.x[c], prev.y[c]);
    step::point::<EXT>(k, step, inp.r, c, inp.up, mid, inp.down, d, None)
}

#[inline(always)]
fn vertical_scales(k: &StepConsts, other: Row<'_>, mid: Row<'_>, out: &mut [f32]) {
    let n = out.len();
    let (ox, oy, mx, my) = (&other.x[..n], &other.y[..n], &mid.x[..n], &mid.y[..n]);
    for c in 0..n {
        out[c] = step::spring_scale(k, ox[c] - mx[c], oy[c] - my[c]);
    }
}

#[inline(always)]
fn row_with<const EXT: bool, const VEL: bool, const UP: bool, const DOWN: bool>(
    k: &StepConsts,
    step: u64,
    inp: RowIn<'_>,
    scratch: RowScratch<'_>,
    ox: &mut [f32],
    oy: &mut [f32],
) {
    let cols = k.cols;
    let (r, mid, prev) = (inp.r, inp.mid, inp.prev);
    let empty = Row { x: mid.x, y: mid.y };
    let up = inp.up.unwrap_or(empty);
    let down = inp.down.unwrap_or(empty);
    let sh = &mut scratch.horizontal[..cols.saturating_sub(1)];
    {
        let n = sh.len();
        let (x0, x1, y0, y1) = (&mid.x[..n], &mid.x[1..n + 1], &mid.y[..n], &mid.y[1..n + 1]);
        for c in 0..n {
            sh[c] = step::spring_scale(k, x1[c] - x0[c], y1[c] - y0[c]);
        }
    }
    let svu: &[f32] = if UP {
        match inp.springs_up {
            Some(s) => &s[..cols],
            None => {
                vertical_scales(k, up, mid, &mut scratch.up[..cols]);
                &scratch.up[..cols]
            }
        }
    } else {
        &[]
    };
    if DOWN {
        vertical_scales(k, down, mid, &mut scratch.down[..cols]);
    }
    let svd: &[f32] = if DOWN { &scratch.down[..cols] } else { &[] };

    // The edge columns (and grids too narrow for an interior) take the general path.
    if cols < 3 {
        for c in 0..cols {
            (ox[c], oy[c]) = edge::<EXT, VEL>(k, step, &inp, c);
        }
        return;
    }
    (ox[0], oy[0]) = edge::<EXT, VEL>(k, step, &inp, 0);
    (ox[cols - 1], oy[cols - 1]) = edge::<EXT, VEL>(k, step, &inp, cols - 1);

    let n = cols - 2;
    let base = r * cols + 1;
    let (mlx, mcx, mrx) = (&mid.x[..n], &mid.x[1..n + 1], &mid.x[2..n + 2]);
    let (mly, mcy, mry) = (&mid.y[..n], &mid.y[1..n + 1], &mid.y[2..n + 2]);
    let (pvx, pvy) = (&prev.x[1..n + 1], &prev.y[1..n + 1]);
    let (shl, shr) = (&sh[..n], &sh[1..n + 1]);
    let (ux, uy, su) = if UP {
        (&up.x[1..n + 1], &up.y[1..n + 1], &svu[1..n + 1])
    } else {
        (&mcx[..0], &mcy[..0], &svu[..0])
    };
    let (dnx, dny, sd) = if DOWN {
        (&down.x[1..n + 1], &down.y[1..n + 1], &svd[1..n + 1])
    } else {
        (&mcx[..0], &mcy[..0], &svd[..0])
    };
    let (ox, oy) = (&mut ox[1..n + 1], &mut oy[1..n + 1]);
    for i in 0..n {
        let (px, py) = (mcx[i], mcy[i]);
        let (dx, dy) = displacement::<VEL>(k, px, py, pvx[i], pvy[i]);
        let mut e = step::body::<EXT>(k, step, base + i, dx, dy);
        e = step::pull(shl[i], mlx[i], mly[i], px, py, e);
        e = step::pull(shr[i], mrx[i], mry[i], px, py, e);
        if UP {
            e = step::pull(su[i], ux[i], uy[i], px, py, e);
        }
        if DOWN {
            e = step::pull(sd[i], dnx[i], dny[i], px, py, e);
        }
        (ox[i], oy[i]) = step::advance(px, py, dx, dy, e);
    }
}
