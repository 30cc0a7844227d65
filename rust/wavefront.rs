//! Several steps per pass over memory (temporal blocking) for one band of rows.
//!
//! A band owns rows [r0, r1) and advances them `depth` steps from the pass's input state
//! (`prev`, `cur`, both read-only). Step t (level t) of row r needs level t-1 of rows
//! r-1, r, r+1 and level t-2 of row r, so the band computes level t on its rows widened
//! by depth-t rows on each side (the halo, recomputed by the neighbouring band too) and
//! sweeps a wavefront down the rows: when row w of the input arrives, level t computes
//! row w-t. Each level keeps only three rows (a ring), so the working set is about
//! depth * 3 rows, small enough for the core's L2 cache, while the grid itself is read
//! and written once per pass. Every value is the contract's formula of the same inputs,
//! so the result does not depend on the band boundaries or the depth.

use glam::Vec2;

use crate::consts::StepConsts;
use crate::row::{self, RowIn, RowScratch};
use crate::special::{self, Special};
use crate::step::{self, Row};

/// What a pass reads: the input state and the special points, sorted by index.
#[derive(Clone, Copy)]
pub struct PassInput<'a> {
    pub k: &'a StepConsts,
    /// Global number of the pass's first step (drives the random force).
    pub first_step: u64,
    pub depth: usize,
    /// Previous positions, or explicit velocities when the pass runs with `VEL`.
    pub prev: &'a [Vec2],
    pub cur: &'a [Vec2],
    pub specials: &'a [Special],
}

/// Where a band writes: its rows of the last two levels (`out_prev` only when depth > 1).
pub struct BandOut<'a> {
    pub r0: usize,
    pub r1: usize,
    pub out_cur: &'a mut [Vec2],
    pub out_prev: Option<&'a mut [Vec2]>,
}

/// One level's ring of three rows, and the spring scales below its last row.
#[derive(Default)]
struct Level {
    x: [Vec<f32>; 3],
    y: [Vec<f32>; 3],
    /// Scales of the vertical springs below row `springs_row` at this level.
    springs: Vec<f32>,
    springs_row: Option<usize>,
}

impl Level {
    fn row(&self, r: usize) -> Row<'_> {
        Row {
            x: &self.x[r % 3],
            y: &self.y[r % 3],
        }
    }
}

/// A band's working memory, kept between passes (sized for `cols` and the depth).
#[derive(Default)]
pub struct Scratch {
    levels: Vec<Level>,
    prev_x: Vec<f32>,
    prev_y: Vec<f32>,
    horizontal: Vec<f32>,
    up: Vec<f32>,
    down: Vec<f32>,
}

impl Scratch {
    fn prepare(&mut self, cols: usize, depth: usize) {
        let fits = self.levels.len() > depth && self.prev_x.len() == cols;
        if !fits {
            let row = || vec![0.0f32; cols];
            self.levels = (0..=depth)
                .map(|_| Level {
                    x: [row(), row(), row()],
                    y: [row(), row(), row()],
                    springs: row(),
                    springs_row: None,
                })
                .collect();
            self.prev_x = row();
            self.prev_y = row();
            self.horizontal = row();
            self.up = row();
            self.down = row();
        }
        for level in &mut self.levels {
            level.springs_row = None;
        }
    }
}

fn deinterleave(src: &[Vec2], x: &mut [f32], y: &mut [f32]) {
    for ((p, x), y) in src.iter().zip(x.iter_mut()).zip(y.iter_mut()) {
        *x = p.x;
        *y = p.y;
    }
}

fn interleave(x: &[f32], y: &[f32], dst: &mut [Vec2]) {
    for ((d, x), y) in dst.iter_mut().zip(x).zip(y) {
        *d = Vec2::new(*x, *y);
    }
}

/// Runs one band. Returns the first level (1-based step of the pass) at which a row the
/// band owns holds a non-finite coordinate or velocity, or None when every level is finite.
#[inline(always)]
pub fn band<const EXT: bool, const VEL: bool>(
    inp: PassInput<'_>,
    out: BandOut<'_>,
    scratch: &mut Scratch,
) -> Option<usize> {
    let k = inp.k;
    let (rows, cols, depth) = (k.rows, k.cols, inp.depth);
    let (r0, r1) = (out.r0, out.r1);
    // Rows of level t: the band widened by depth - t, clipped to the grid.
    let lo = |t: usize| r0.saturating_sub(depth - t);
    let hi = |t: usize| (r1 + depth - t).min(rows);
    scratch.prepare(cols, depth);
    let Scratch {
        levels,
        prev_x,
        prev_y,
        horizontal,
        up,
        down,
    } = scratch;
    let mut first_bad: Option<usize> = None;
    let out_cur = out.out_cur;
    let mut out_prev = out.out_prev;

    for w in lo(0)..hi(depth) + depth {
        if w < hi(0) {
            let l0 = &mut levels[0];
            let s = w % 3;
            deinterleave(
                &inp.cur[w * cols..(w + 1) * cols],
                &mut l0.x[s],
                &mut l0.y[s],
            );
        }
        for t in 1..=depth {
            if first_bad.is_some_and(|b| t >= b) || w < t {
                continue;
            }
            let r = w - t;
            if r < lo(t) || r >= hi(t) {
                continue;
            }
            let step = inp.first_step + (t - 1) as u64;
            let (below, rest) = levels.split_at_mut(t);
            let level = &mut rest[0];
            let src = &below[t - 1];
            let prev = if t >= 2 {
                below[t - 2].row(r)
            } else {
                deinterleave(&inp.prev[r * cols..(r + 1) * cols], prev_x, prev_y);
                Row {
                    x: prev_x,
                    y: prev_y,
                }
            };
            // The springs above row r were computed below row r-1 at this level.
            let carried = level.springs_row == Some(r.wrapping_sub(1));
            let row_in = RowIn {
                r,
                up: (r > 0).then(|| src.row(r - 1)),
                mid: src.row(r),
                down: (r + 1 < rows).then(|| src.row(r + 1)),
                prev,
                springs_up: carried.then_some(&level.springs[..]),
            };
            let mid = src.row(r); // level t-1: where the step starts, for the check
            let s = r % 3;
            let (ox, oy) = (&mut level.x[s], &mut level.y[s]);
            let scratch = RowScratch {
                horizontal,
                up,
                down,
            };
            row::row::<EXT, VEL>(k, step, row_in, scratch, ox, oy);
            apply_specials::<EXT, VEL>(k, step, &row_in, inp.specials, ox, oy);
            let has_down = row_in.down.is_some();
            if has_down {
                std::mem::swap(&mut level.springs, down);
            }
            level.springs_row = has_down.then_some(r);
            let (ox, oy) = (&level.x[s], &level.y[s]);

            if (r0..r1).contains(&r) {
                let limit = k.velocity_limit;
                if !(step::step_is_finite(ox, mid.x, limit)
                    & step::step_is_finite(oy, mid.y, limit))
                {
                    first_bad = Some(first_bad.map_or(t, |b| b.min(t)));
                }
                let dst = (r - r0) * cols..(r - r0 + 1) * cols;
                if t == depth {
                    interleave(ox, oy, &mut out_cur[dst]);
                } else if t + 1 == depth {
                    if let Some(p) = out_prev.as_deref_mut() {
                        interleave(ox, oy, &mut p[dst]);
                    }
                }
            }
        }
    }
    first_bad
}

/// Pinned points keep their position; pushed points take the full formula with their
/// force. Only the row's specials are visited (a binary search into the sorted list).
#[inline(always)]
fn apply_specials<const EXT: bool, const VEL: bool>(
    k: &StepConsts,
    step: u64,
    inp: &RowIn<'_>,
    specials: &[Special],
    ox: &mut [f32],
    oy: &mut [f32],
) {
    let cols = k.cols;
    let start = inp.r * cols;
    for s in special::between(specials, |s| s.index, start, start + cols) {
        let c = s.index - start;
        (ox[c], oy[c]) = match s.force {
            _ if s.pinned => (inp.mid.x[c], inp.mid.y[c]),
            Some(f) => {
                let (mx, my) = (inp.mid.x[c], inp.mid.y[c]);
                let d = row::displacement::<VEL>(k, mx, my, inp.prev.x[c], inp.prev.y[c]);
                step::point::<EXT>(k, step, inp.r, c, inp.up, inp.mid, inp.down, d, Some(f))
            }
            None => (ox[c], oy[c]),
        };
    }
}
