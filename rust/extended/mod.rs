//! The extended step: the specification's model plus the terms of extras.rs, one step
//! per pass, point by point (docs/step-contract.md, "Extended step").
//!
//! This is the documented slower path: bend springs reach two rows away and tearing
//! changes the springs as the run goes, so it does not take the temporal blocking of
//! wavefront.rs; the specification's model (every extra off) never comes here.
//!
//! Three layers: `point` (the contract's formula for one point), `row` (a row's interior
//! columns vectorised to the same bits, the columns near an edge through `point`) and
//! `band` (a worker's rows, then its special points and torn bits).

mod band;
mod point;
mod row;
#[cfg(test)]
mod tests;

use glam::Vec2;

use crate::consts::{ExtraConsts, StepConsts};
use crate::special::Special;
use crate::step;

pub use band::band;

/// The springs a point owns, one bit each in its byte of the broken-spring state (the
/// contract's TORN_* bits, by their direction).
pub use crate::contract::{
    TORN_DOWN as DOWN, TORN_DOWN2 as DOWN2, TORN_DOWN_LEFT as DOWN_LEFT,
    TORN_DOWN_RIGHT as DOWN_RIGHT, TORN_RIGHT as RIGHT, TORN_RIGHT2 as RIGHT2,
};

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
pub struct ExtendedInput<'a> {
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

impl ExtendedInput<'_> {
    /// Whether the spring `bit` that point i owns is broken (never without tearing).
    #[inline(always)]
    fn torn(&self, i: usize, bit: u8) -> bool {
        self.f.tear && self.broken[i] & bit != 0
    }
}

/// The squared length of the spring from p to q.
#[inline(always)]
fn length2(p: Vec2, q: Vec2) -> f32 {
    step::length2(q.x - p.x, q.y - p.y)
}

/// One spring's pull on p from its other end o (gain, -gain*rest_length of its family),
/// zero when torn: a select, not a branch, so the row loops vectorise.
#[inline(always)]
fn pull_from(p: Vec2, o: Vec2, e: &mut (f32, f32), torn: bool, gain: f32, ngr: f32) {
    let s = step::scale(gain, ngr, length2(p, o));
    let s = if torn { 0.0 } else { s };
    *e = step::pull(s, o.x, o.y, p.x, p.y, *e);
}
