//! Several steps per pass over a lane group (temporal blocking, as wavefront.rs does
//! for one grid), with one band covering the whole grid: no halo, no join.
//!
//! Level t (the state after t steps of the pass) of row r needs level t-1 of rows r-1,
//! r, r+1 and level t-2 of row r, so a wavefront sweeps down the rows: at sweep w, level
//! t computes row w - t. Levels 1..=depth keep a ring of three rows each; level 0 is the
//! pass's input, read in place (the group's layout is already the kernel's).

// Lane loops index several arrays by lane at once: the loop form the vectoriser reads.
#![allow(clippy::needless_range_loop)]

use crate::lane_step::{self, LaneConsts, LaneSpecial, Plane, RowIn, Window};

/// A whole grid of a group: x and y planes of points * L values.
#[derive(Clone, Copy)]
pub struct Planes<'a> {
    pub x: &'a [f32],
    pub y: &'a [f32],
}

pub struct PlanesMut<'a> {
    pub x: &'a mut [f32],
    pub y: &'a mut [f32],
}

/// What a pass reads.
#[derive(Clone, Copy)]
pub struct PassIn<'a, const L: usize> {
    pub k: &'a LaneConsts<L>,
    /// Each lane's global number of the pass's first step.
    pub first_steps: [u64; L],
    pub depth: usize,
    /// Lanes whose `prev` holds explicit velocities (the pass then runs `VEL`, depth 1).
    pub vel: [bool; L],
    pub prev: Planes<'a>,
    pub cur: Planes<'a>,
    /// Sorted by index.
    pub specials: &'a [LaneSpecial<L>],
}

/// Where a pass writes: the last level, and the one before it when depth > 1.
pub struct PassOut<'a> {
    pub cur: PlanesMut<'a>,
    pub prev: Option<PlanesMut<'a>>,
}

#[derive(Default)]
struct Level {
    x: [Vec<f32>; 3],
    y: [Vec<f32>; 3],
    /// Scales of the springs below the row this level computed last.
    springs: Vec<f32>,
}

/// A pass's working memory, kept between passes (sized for one row of the group).
#[derive(Default)]
pub struct PassScratch {
    levels: Vec<Level>,
    horizontal: Vec<f32>,
    down: Vec<f32>,
    window: Window,
}

impl PassScratch {
    fn prepare(&mut self, width: usize, depth: usize) {
        let fits = self.levels.len() >= depth && self.down.len() == width;
        if !fits {
            let row = || vec![0.0f32; width];
            self.levels = (0..depth.max(self.levels.len()))
                .map(|_| Level {
                    x: [row(), row(), row()],
                    y: [row(), row(), row()],
                    springs: row(),
                })
                .collect();
            self.horizontal = row();
            self.down = row();
        }
    }
}

fn grid_row(p: Planes<'_>, r: usize, width: usize) -> Plane<'_> {
    let s = r * width..(r + 1) * width;
    Plane {
        x: &p.x[s.clone()],
        y: &p.y[s],
    }
}

fn ring_row(level: &Level, r: usize) -> Plane<'_> {
    Plane {
        x: &level.x[r % 3],
        y: &level.y[r % 3],
    }
}

fn store(src: Plane<'_>, dst: &mut PlanesMut<'_>, r: usize) {
    let w = src.x.len();
    dst.x[r * w..(r + 1) * w].copy_from_slice(src.x);
    dst.y[r * w..(r + 1) * w].copy_from_slice(src.y);
}

/// Runs one pass. Returns for each lane the first level (1-based step of the pass) at
/// which it holds a non-finite coordinate or velocity, usize::MAX where none. Lanes
/// never mix, so the other lanes' results are exact whatever one lane holds.
#[inline(always)]
pub fn pass<const L: usize, const EXT: bool, const VEL: bool>(
    inp: PassIn<'_, L>,
    mut out: PassOut<'_>,
    scratch: &mut PassScratch,
) -> [usize; L] {
    let k = inp.k;
    let (rows, cols, depth) = (k.rows, k.cols, inp.depth);
    let width = cols * L;
    scratch.prepare(width, depth);
    let PassScratch {
        levels,
        horizontal,
        down,
        window,
    } = scratch;
    let mut bad = [usize::MAX; L];
    for w in 1..rows + depth {
        for t in 1..=depth.min(w) {
            let r = w - t;
            if r >= rows {
                continue;
            }
            let steps: [u64; L] = std::array::from_fn(|l| inp.first_steps[l] + (t - 1) as u64);
            let (below, rest) = levels.split_at_mut(t - 1);
            let level = &mut rest[0];
            let src = |q: usize| {
                if t == 1 {
                    grid_row(inp.cur, q, width)
                } else {
                    ring_row(&below[t - 2], q)
                }
            };
            let prev = match t {
                1 => grid_row(inp.prev, r, width),
                2 => grid_row(inp.cur, r, width),
                _ => ring_row(&below[t - 3], r),
            };
            let has_down = r + 1 < rows;
            let Level { x, y, springs } = level;
            let row_in = RowIn {
                r,
                steps: &steps,
                vel: &inp.vel,
                up: (r > 0).then(|| src(r - 1)),
                mid: src(r),
                down: has_down.then(|| src(r + 1)),
                prev,
                springs_up: springs,
            };
            let (ox, oy) = (&mut x[r % 3], &mut y[r % 3]);
            lane_step::row::<L, EXT, VEL>(k, row_in, horizontal, down, ox, oy);
            lane_step::apply_specials::<L, EXT, VEL>(k, &row_in, inp.specials, window, ox, oy);
            if has_down {
                std::mem::swap(springs, down);
            }
            let new = Plane { x: ox, y: oy };
            let fine = finite::<L>(k, new, src(r)); // from where the step started
            for l in 0..L {
                if !fine[l] {
                    bad[l] = bad[l].min(t);
                }
            }
            if t == depth {
                store(new, &mut out.cur, r);
            } else if t + 1 == depth {
                if let Some(p) = out.prev.as_mut() {
                    store(new, p, r);
                }
            }
        }
    }
    bad
}

/// Per lane: step::step_is_finite of the row from `cur` to `new`, with the lane's limit.
#[inline(always)]
fn finite<const L: usize>(k: &LaneConsts<L>, new: Plane<'_>, cur: Plane<'_>) -> [bool; L] {
    // 32-bit flags, one per lane, so that the fold stays in vector registers.
    let mut ok = [1u32; L];
    let lim = &k.velocity_limit.0;
    for c in 0..k.cols {
        let s = c * L..(c + 1) * L;
        let (nx, ny, cx, cy) = (
            &new.x[s.clone()],
            &new.y[s.clone()],
            &cur.x[s.clone()],
            &cur.y[s],
        );
        for l in 0..L {
            let fine = ((nx[l] - cx[l]).abs() < lim[l]) & ((ny[l] - cy[l]).abs() < lim[l]);
            ok[l] &= fine as u32;
        }
    }
    ok.map(|f| f != 0)
}
