//! The arithmetic of one step, in the exact float32 order of docs/step-contract.md (v2).
//!
//! Every operation is a correctly rounded IEEE float32 add, subtract, multiply or fused
//! multiply-add (`f32::mul_add`), plus exact integer operations on bit patterns: no
//! division, no square root. The CUDA kernels (cuda/softbody.cu) evaluate the same
//! operations in the same order, so both engines give the same bits. Change both or
//! neither.
//!
//! The primitives are generic over `Float32`: `f32` here, `Lanes<L>` in the lane kernel
//! (lane_step.rs), which so runs exactly these operations in every lane.

use crate::consts::StepConsts;
use crate::float32::Float32;
// Springs with a squared length at or below MIN_LENGTH2 (length 2^-50 m) exert no force:
// their direction is lost in float32 rounding, and the 1/sqrt guess needs a normal input.
pub use crate::contract::{MIN_LENGTH2, RSQRT_MAGIC};
use crate::rng;

#[inline(always)]
pub fn fma<F: Float32>(a: F, b: F, c: F) -> F {
    a.mul_add(b, c)
}

/// 1/sqrt(d2) within 1.3 ulp for normal d2: the bit-pattern guess, two Newton steps and
/// one residual correction, all in plain float32 operations.
#[inline(always)]
pub fn inv_length<F: Float32>(d2: F) -> F {
    let (half, three_halves) = (F::splat(0.5), F::splat(1.5));
    let h = half * d2;
    let y = d2.rsqrt_guess(RSQRT_MAGIC);
    let y = y * fma(-(h * y), y, three_halves);
    let y = y * fma(-(h * y), y, three_halves);
    fma(y, fma(-(h * y), y, half), y)
}

/// The squared length of (dx, dy). Depends on dx*dx and dy*dy only, so a spring has the
/// same bits seen from either end.
#[inline(always)]
pub fn length2<F: Float32>(dx: F, dy: F) -> F {
    fma(dx, dx, dy * dy)
}

/// The scale of a spring of one family (gain, -gain*rest_length) whose squared length is
/// d2: gain * (|d| - rest_length) / |d|, as gain - gain*rest_length/|d|.
#[inline(always)]
pub fn scale<F: Float32>(gain: F, neg_gain_rest: F, d2: F) -> F {
    fma(neg_gain_rest, inv_length(d2), gain).above(d2, MIN_LENGTH2)
}

/// The scale s of the structural spring whose ends differ by (dx, dy): the displacement
/// it adds to an end is `s * (other end - this end)`.
#[inline(always)]
pub fn spring_scale(k: &StepConsts, dx: f32, dy: f32) -> f32 {
    scale(k.spring_gain, k.neg_spring_gain_rest, length2(dx, dy))
}

/// Adds one spring's pull toward its other end q (the contract's `e = fma(s, q - p, e)`).
#[inline(always)]
pub fn pull<F: Float32>(s: F, qx: F, qy: F, px: F, py: F, e: (F, F)) -> (F, F) {
    (fma(s, qx - px, e.0), fma(s, qy - py, e.1))
}

/// The spring from p to q evaluated at p, and its pull on p.
#[inline(always)]
fn spring_from(k: &StepConsts, qx: f32, qy: f32, px: f32, py: f32, e: (f32, f32)) -> (f32, f32) {
    pull(spring_scale(k, qx - px, qy - py), qx, qy, px, py, e)
}

/// The displacement increment of damper, gravity and the random force, given this
/// point's last displacement (dx, dy). `EXT`: the random external force is on (the
/// flag means that in every step function of both engines).
#[inline(always)]
pub fn body<const EXT: bool>(
    k: &StepConsts,
    step: u64,
    index: usize,
    dx: f32,
    dy: f32,
) -> (f32, f32) {
    let e = damp_gravity(k.neg_damp_gain, k.gravity_step, dx, dy);
    if EXT {
        random(k, step, index, e)
    } else {
        e
    }
}

/// The damper and gravity terms of `body` from their two constants (the lane kernel
/// passes each lane's own).
#[inline(always)]
pub fn damp_gravity<F: Float32>(neg_damp_gain: F, gravity_step: F, dx: F, dy: F) -> (F, F) {
    (neg_damp_gain * dx, fma(neg_damp_gain, dy, gravity_step))
}

/// Adds point `index`'s random force of this step to the increment e.
#[inline(always)]
pub fn random(k: &StepConsts, step: u64, index: usize, e: (f32, f32)) -> (f32, f32) {
    random_with(k.external_gain, k.seed, step, index, e)
}

/// `random` from the two constants it reads.
#[inline(always)]
pub fn random_with(gain: f32, seed: u64, step: u64, index: usize, e: (f32, f32)) -> (f32, f32) {
    let i = index as u64;
    (
        fma(gain, rng::uniform(seed, step, i, 0), e.0),
        fma(gain, rng::uniform(seed, step, i, 1), e.1),
    )
}

/// The new position: `p + (d + e)` (the two small terms first, then one rounding at
/// the scale of p).
#[inline(always)]
pub fn advance<F: Float32>(px: F, py: F, dx: F, dy: F, e: (F, F)) -> (F, F) {
    (px + (dx + e.0), py + (dy + e.1))
}

/// One row of one point's neighbourhood in structure-of-arrays form.
#[derive(Clone, Copy)]
pub struct Row<'a> {
    pub x: &'a [f32],
    pub y: &'a [f32],
}

/// The full formula for the point in column c of row `mid` (global row r), every spring
/// evaluated from this point, with an optional user force (N). The row kernels give the
/// same bits while sharing each spring between its two ends; this is the path of the
/// few special points (pushed by the user).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn point<const EXT: bool>(
    k: &StepConsts,
    step: u64,
    r: usize,
    c: usize,
    up: Option<Row<'_>>,
    mid: Row<'_>,
    down: Option<Row<'_>>,
    disp: (f32, f32),
    user: Option<(f32, f32)>,
) -> (f32, f32) {
    let (px, py) = (mid.x[c], mid.y[c]);
    let (dx, dy) = disp;
    let mut e = body::<EXT>(k, step, r * k.cols + c, dx, dy);
    // No closures here: a closure is its own function, compiled without the caller's
    // target features (FMA would become a libm call).
    if c > 0 {
        e = spring_from(k, mid.x[c - 1], mid.y[c - 1], px, py, e);
    }
    if c + 1 < k.cols {
        e = spring_from(k, mid.x[c + 1], mid.y[c + 1], px, py, e);
    }
    if let Some(u) = up {
        e = spring_from(k, u.x[c], u.y[c], px, py, e);
    }
    if let Some(d) = down {
        e = spring_from(k, d.x[c], d.y[c], px, py, e);
    }
    if let Some(f) = user {
        e = user_force(k, f, e);
    }
    advance(px, py, dx, dy, e)
}

/// Adds a user force f (N) to the increment e.
#[inline(always)]
pub fn user_force(k: &StepConsts, (fx, fy): (f32, f32), e: (f32, f32)) -> (f32, f32) {
    (fma(k.gain, fx, e.0), fma(k.gain, fy, e.1))
}

/// True when a step from `cur` to `new` kept every coordinate finite and every velocity
/// `(new - cur) / dt` finite: |new - cur| < `limit` (StepConsts::velocity_limit) for each,
/// which a non-finite new value fails too (`cur` is finite). A branch-free fold, so it
/// vectorises.
#[inline(always)]
pub fn step_is_finite(new: &[f32], cur: &[f32], limit: f32) -> bool {
    new.iter()
        .zip(cur)
        .fold(true, |ok, (n, c)| ok & ((n - c).abs() < limit))
}
