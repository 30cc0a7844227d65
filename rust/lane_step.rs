//! One row of one step for L grids at once, lane-interleaved.
//!
//! Every coordinate of a group of L members is stored as [point][lane] (lane = member),
//! so a loop over the L lanes of one point compiles to one vector instruction per
//! operation. Each lane evaluates the scalar primitives of step.rs and row.rs (the same
//! IEEE float32 operations in the same order as row::row and step::point) with its own
//! member's constants, so every lane is bit-identical to a lone engine of its member by
//! construction. The grid shape, hence all control flow, is the same for every lane;
//! what differs per member (constants, random force, velocity mode, pins, forces) is a
//! per-lane value or a per-lane select, never an extra operation on a lane.

// Lane loops index several arrays by lane at once: the loop form the vectoriser reads.
#![allow(clippy::needless_range_loop)]

use crate::consts::StepConsts;
use crate::float32::Lanes;
use crate::row::displacement_with;
use crate::special;
use crate::step::{self, Row};

/// The constants of a group, one value per lane (a dead lane has all zeros: with a
/// zero state it stays exactly zero).
pub struct LaneConsts<const L: usize> {
    pub rows: usize,
    pub cols: usize,
    pub dt: Lanes<L>,
    pub spring_gain: Lanes<L>,
    pub neg_spring_gain_rest: Lanes<L>,
    pub neg_damp_gain: Lanes<L>,
    pub gravity_step: Lanes<L>,
    pub external_gain: Lanes<L>,
    pub velocity_limit: Lanes<L>,
    pub seed: [u64; L],
    /// The random force is on: as a lone engine decides it (external_magnitude != 0,
    /// even where external_gain rounds to 0), so an off lane never adds a 0 * u term.
    pub ext: [bool; L],
    /// Each lane's scalar constants, for the special points' full formula.
    pub each: [StepConsts; L],
}

impl<const L: usize> LaneConsts<L> {
    /// `lanes[l]`: lane l's constants and random-force switch, None for a dead lane.
    pub fn new(rows: usize, cols: usize, lanes: &[Option<(StepConsts, bool)>]) -> Self {
        let dead = StepConsts {
            rows,
            cols,
            dt: 0.0,
            gain: 0.0,
            spring_gain: 0.0,
            rest_length: 0.0,
            neg_spring_gain_rest: 0.0,
            neg_damp_gain: 0.0,
            gravity_step: 0.0,
            external_gain: 0.0,
            velocity_limit: f32::INFINITY,
            seed: 0,
        };
        let at = |l: usize| lanes.get(l).copied().flatten();
        let each: [StepConsts; L] = std::array::from_fn(|l| at(l).map_or(dead, |(k, _)| k));
        let of = |f: fn(&StepConsts) -> f32| Lanes(std::array::from_fn(|l| f(&each[l])));
        LaneConsts {
            rows,
            cols,
            dt: of(|k| k.dt),
            spring_gain: of(|k| k.spring_gain),
            neg_spring_gain_rest: of(|k| k.neg_spring_gain_rest),
            neg_damp_gain: of(|k| k.neg_damp_gain),
            gravity_step: of(|k| k.gravity_step),
            external_gain: of(|k| k.external_gain),
            velocity_limit: of(|k| k.velocity_limit),
            seed: std::array::from_fn(|l| each[l].seed),
            ext: std::array::from_fn(|l| at(l).is_some_and(|(_, ext)| ext)),
            each,
        }
    }

    /// Any lane has the random force on (else the kernel without it runs).
    pub fn any_ext(&self) -> bool {
        self.ext.iter().any(|&e| e)
    }
}

/// One row of a group: x and y planes of cols * L values.
#[derive(Clone, Copy)]
pub struct Plane<'a> {
    pub x: &'a [f32],
    pub y: &'a [f32],
}

/// A special point of a group: pinned or pushed in at least one lane.
#[derive(Debug, Clone, PartialEq)]
pub struct LaneSpecial<const L: usize> {
    pub index: usize,
    pub pinned: [bool; L],
    /// The user force on it in each lane, N.
    pub force: [Option<(f32, f32)>; L],
}

/// What one step of one row reads beside the constants.
#[derive(Clone, Copy)]
pub struct RowIn<'a, const L: usize> {
    pub r: usize,
    /// Each lane's global number of this step (drives its random force).
    pub steps: &'a [u64; L],
    /// Lanes whose `prev` holds explicit velocities (read when the kernel runs `VEL`).
    pub vel: &'a [bool; L],
    pub up: Option<Plane<'a>>,
    pub mid: Plane<'a>,
    pub down: Option<Plane<'a>>,
    pub prev: Plane<'a>,
    /// Scales of the springs to the row above (computed below it by that row).
    pub springs_up: &'a [f32],
}

/// Lane values of point c of a plane row.
#[inline(always)]
fn at<const L: usize>(s: &[f32], c: usize) -> &[f32; L] {
    s[c * L..(c + 1) * L].try_into().expect("L lanes")
}

#[inline(always)]
fn lane<const L: usize>(s: &[f32], c: usize) -> Lanes<L> {
    Lanes::load(at::<L>(s, c))
}

#[inline(always)]
fn put<const L: usize>(s: &mut [f32], c: usize, v: Lanes<L>) {
    s[c * L..(c + 1) * L].copy_from_slice(&v.0);
}

/// The scale of the spring from point c of row `a` to point c2 of row `b`.
#[inline(always)]
fn spring<const L: usize>(
    k: &LaneConsts<L>,
    a: Plane<'_>,
    c: usize,
    b: Plane<'_>,
    c2: usize,
) -> Lanes<L> {
    let dx = lane::<L>(b.x, c2) - lane::<L>(a.x, c);
    let dy = lane::<L>(b.y, c2) - lane::<L>(a.y, c);
    step::scale(k.spring_gain, k.neg_spring_gain_rest, step::length2(dx, dy))
}

/// Computes row `inp.r` into (ox, oy) and, when there is a row below, the scales of the
/// springs below it into `down`. `horizontal`: scratch of (cols - 1) * L.
#[inline(always)]
pub fn row<const L: usize, const EXT: bool, const VEL: bool>(
    k: &LaneConsts<L>,
    inp: RowIn<'_, L>,
    horizontal: &mut [f32],
    down: &mut [f32],
    ox: &mut [f32],
    oy: &mut [f32],
) {
    match (inp.up.is_some(), inp.down.is_some()) {
        (true, true) => row_with::<L, EXT, VEL, true, true>(k, inp, horizontal, down, ox, oy),
        (true, false) => row_with::<L, EXT, VEL, true, false>(k, inp, horizontal, down, ox, oy),
        (false, true) => row_with::<L, EXT, VEL, false, true>(k, inp, horizontal, down, ox, oy),
        (false, false) => row_with::<L, EXT, VEL, false, false>(k, inp, horizontal, down, ox, oy),
    }
}

#[inline(always)]
fn row_with<const L: usize, const EXT: bool, const VEL: bool, const UP: bool, const DOWN: bool>(
    k: &LaneConsts<L>,
    inp: RowIn<'_, L>,
    horizontal: &mut [f32],
    down: &mut [f32],
    ox: &mut [f32],
    oy: &mut [f32],
) {
    let cols = k.cols;
    let mid = inp.mid;
    // Each horizontal spring evaluated once for both of its ends (right - left: its
    // squared length has the same bits seen from either end), as row::row does.
    for c in 0..cols.saturating_sub(1) {
        put(horizontal, c, spring(k, mid, c, mid, c + 1));
    }
    if DOWN {
        let below = inp.down.expect("DOWN");
        for c in 0..cols {
            put(down, c, spring(k, mid, c, below, c));
        }
    }
    let (h, d) = (&*horizontal, &*down);
    if cols == 1 {
        column::<L, EXT, VEL, false, false, UP, DOWN>(k, &inp, 0, h, d, ox, oy);
        return;
    }
    column::<L, EXT, VEL, false, true, UP, DOWN>(k, &inp, 0, h, d, ox, oy);
    for c in 1..cols - 1 {
        column::<L, EXT, VEL, true, true, UP, DOWN>(k, &inp, c, h, d, ox, oy);
    }
    column::<L, EXT, VEL, true, false, UP, DOWN>(k, &inp, cols - 1, h, d, ox, oy);
}

/// Point c of the row in every lane: the terms of step::point in its order (body, left,
/// right, up, down), no user force, with each spring's shared scale.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn column<
    const L: usize,
    const EXT: bool,
    const VEL: bool,
    const LEFT: bool,
    const RIGHT: bool,
    const UP: bool,
    const DOWN: bool,
>(
    k: &LaneConsts<L>,
    inp: &RowIn<'_, L>,
    c: usize,
    horizontal: &[f32],
    down_springs: &[f32],
    ox: &mut [f32],
    oy: &mut [f32],
) {
    let (mid, prev) = (inp.mid, inp.prev);
    let (px, py) = (lane::<L>(mid.x, c), lane::<L>(mid.y, c));
    let (qx, qy) = (lane::<L>(prev.x, c), lane::<L>(prev.y, c));
    let (mut dx, mut dy) = displacement_with::<false, _>(k.dt, px, py, qx, qy);
    if VEL {
        let (vx, vy) = displacement_with::<true, _>(k.dt, px, py, qx, qy);
        (dx, dy) = (
            Lanes::select(inp.vel, vx, dx),
            Lanes::select(inp.vel, vy, dy),
        );
    }
    let mut e = step::damp_gravity(k.neg_damp_gain, k.gravity_step, dx, dy);
    if EXT {
        let (rx, ry) = random(k, inp.steps, inp.r * k.cols + c, e);
        e = (
            Lanes::select(&k.ext, rx, e.0),
            Lanes::select(&k.ext, ry, e.1),
        );
    }
    if LEFT {
        let (s, qx, qy) = (
            lane(horizontal, c - 1),
            lane(mid.x, c - 1),
            lane(mid.y, c - 1),
        );
        e = step::pull(s, qx, qy, px, py, e);
    }
    if RIGHT {
        let (s, qx, qy) = (lane(horizontal, c), lane(mid.x, c + 1), lane(mid.y, c + 1));
        e = step::pull(s, qx, qy, px, py, e);
    }
    if UP {
        let up = inp.up.expect("UP");
        let (s, qx, qy) = (lane(inp.springs_up, c), lane(up.x, c), lane(up.y, c));
        e = step::pull(s, qx, qy, px, py, e);
    }
    if DOWN {
        let dn = inp.down.expect("DOWN");
        let (s, qx, qy) = (lane(down_springs, c), lane(dn.x, c), lane(dn.y, c));
        e = step::pull(s, qx, qy, px, py, e);
    }
    let (nx, ny) = step::advance(px, py, dx, dy, e);
    put(ox, c, nx);
    put(oy, c, ny);
}

/// step::random in every lane, each with its own seed, step and gain (scalar: the
/// generator's 64-bit products have no AVX2 instruction).
#[inline(always)]
fn random<const L: usize>(
    k: &LaneConsts<L>,
    steps: &[u64; L],
    index: usize,
    e: (Lanes<L>, Lanes<L>),
) -> (Lanes<L>, Lanes<L>) {
    let (mut rx, mut ry) = e;
    for l in 0..L {
        let el = (e.0 .0[l], e.1 .0[l]);
        (rx.0[l], ry.0[l]) =
            step::random_with(k.external_gain.0[l], k.seed[l], steps[l], index, el);
    }
    (rx, ry)
}

/// Scalar copies of the few values around one point of one lane, in rows as long as the
/// grid's (only the entries step::point reads are filled).
#[derive(Default)]
pub struct Window {
    x: [Vec<f32>; 3],
    y: [Vec<f32>; 3],
}

/// Pinned lanes keep their position; pushed lanes take step::point with their force,
/// each lane's own scalar call. Only the row's specials are visited.
#[inline(always)]
pub fn apply_specials<const L: usize, const EXT: bool, const VEL: bool>(
    k: &LaneConsts<L>,
    inp: &RowIn<'_, L>,
    specials: &[LaneSpecial<L>],
    window: &mut Window,
    ox: &mut [f32],
    oy: &mut [f32],
) {
    let cols = k.cols;
    let start = inp.r * cols;
    for s in special::between(specials, |s| s.index, start, start + cols) {
        let c = s.index - start;
        for l in 0..L {
            let i = c * L + l;
            if s.pinned[l] {
                (ox[i], oy[i]) = (inp.mid.x[i], inp.mid.y[i]);
            } else if let Some(f) = s.force[l] {
                (ox[i], oy[i]) = pushed::<L, EXT, VEL>(k, inp, window, c, l, f);
            }
        }
    }
}

/// Point c of lane l with a user force: step::point on the lane's scalar values.
#[inline(always)]
fn pushed<const L: usize, const EXT: bool, const VEL: bool>(
    k: &LaneConsts<L>,
    inp: &RowIn<'_, L>,
    w: &mut Window,
    c: usize,
    l: usize,
    f: (f32, f32),
) -> (f32, f32) {
    let cols = k.cols;
    for v in w.x.iter_mut().chain(w.y.iter_mut()) {
        v.resize(cols, 0.0);
    }
    let [wu, wm, wd] = &mut w.x;
    let [vu, vm, vd] = &mut w.y;
    for j in c.saturating_sub(1)..(c + 2).min(cols) {
        wm[j] = inp.mid.x[j * L + l];
        vm[j] = inp.mid.y[j * L + l];
    }
    if let Some(u) = inp.up {
        (wu[c], vu[c]) = (u.x[c * L + l], u.y[c * L + l]);
    }
    if let Some(d) = inp.down {
        (wd[c], vd[c]) = (d.x[c * L + l], d.y[c * L + l]);
    }
    let i = c * L + l;
    let (px, py, qx, qy) = (inp.mid.x[i], inp.mid.y[i], inp.prev.x[i], inp.prev.y[i]);
    let dt = k.dt.0[l];
    let d = if VEL && inp.vel[l] {
        displacement_with::<true, _>(dt, px, py, qx, qy)
    } else {
        displacement_with::<false, _>(dt, px, py, qx, qy)
    };
    let up = inp.up.map(|_| Row { x: wu, y: vu });
    let mid = Row { x: wm, y: vm };
    let down = inp.down.map(|_| Row { x: wd, y: vd });
    let kl = &k.each[l];
    if EXT && k.ext[l] {
        step::point::<true>(kl, inp.steps[l], inp.r, c, up, mid, down, d, Some(f))
    } else {
        step::point::<false>(kl, inp.steps[l], inp.r, c, up, mid, down, d, Some(f))
    }
}
