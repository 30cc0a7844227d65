//! One step of one point, in the exact float32 order of docs/step-contract.md.
//!
//! The CUDA kernel (cuda/softbody.cu) mirrors these expressions; change both or neither.

use glam::Vec2;

use crate::params::Params;
use crate::rng;

/// Per-step constants, computed once per step in a fixed order.
#[derive(Debug, Clone, Copy)]
pub struct StepConsts {
    pub rows: usize,
    pub cols: usize,
    pub spring_coeff: f32,
    pub rest_length: f32,
    pub neg_damping: f32,
    pub mass: f32,
    pub gravity_force: f32,
    pub external_magnitude: f32,
    pub dt: f32,
    pub half_dt2: f32,
    pub seed: u64,
    pub step: u64,
}

impl StepConsts {
    pub fn new(p: &Params, step: u64, external_magnitude: f32) -> Self {
        StepConsts {
            rows: p.rows,
            cols: p.cols,
            spring_coeff: p.spring_coeff,
            rest_length: p.rest_length,
            neg_damping: -p.damping_coeff,
            mass: p.mass,
            gravity_force: -(p.gravity * p.mass),
            external_magnitude,
            dt: p.dt,
            half_dt2: 0.5 * p.dt * p.dt,
            seed: p.seed,
            step,
        }
    }
}

/// Which terms a step evaluates; fixed for a whole step so the hot loop has no branches.
pub trait Terms {
    const GRAVITY: bool;
    const EXTERNAL: bool;
    /// Velocity read from an explicit buffer (first step after a state was set).
    const VELOCITY: bool;
}

/// The velocity the step uses: explicit, or `(cur - prev) / dt` as the specification has it.
#[inline(always)]
pub fn velocity<T: Terms>(k: &StepConsts, cur: Vec2, prev: Vec2, vel: Vec2) -> Vec2 {
    if T::VELOCITY {
        vel
    } else {
        Vec2::new((cur.x - prev.x) / k.dt, (cur.y - prev.y) / k.dt)
    }
}

/// Damper, gravity and the random force on the point with flat index `index`.
#[inline(always)]
pub fn body_force<T: Terms>(k: &StepConsts, v: Vec2, index: usize) -> (f32, f32) {
    let mut fx = k.neg_damping * v.x;
    let mut fy = k.neg_damping * v.y;
    if T::GRAVITY {
        fy += k.gravity_force;
    }
    if T::EXTERNAL {
        let i = index as u64;
        fx += k.external_magnitude * rng::uniform(k.seed, k.step, i, 0);
        fy += k.external_magnitude * rng::uniform(k.seed, k.step, i, 1);
    }
    (fx, fy)
}

/// The force of the spring from `p` to its neighbour `q`, acting on `p`.
/// A zero-length spring has no direction and gives zero force.
#[inline(always)]
pub fn spring_force(k: &StepConsts, p: Vec2, q: Vec2) -> (f32, f32) {
    let dx = q.x - p.x;
    let dy = q.y - p.y;
    let dist = (dx * dx + dy * dy).sqrt();
    let s = if dist > 0.0 {
        (k.spring_coeff * (dist - k.rest_length)) / dist
    } else {
        0.0
    };
    (s * dx, s * dy)
}

/// Integrates the summed force: `p + v dt + a dt^2 / 2` with `a = f / m`.
#[inline(always)]
pub fn integrate(k: &StepConsts, p: Vec2, v: Vec2, fx: f32, fy: f32) -> Vec2 {
    let ax = fx / k.mass;
    let ay = fy / k.mass;
    Vec2::new(
        (p.x + v.x * k.dt) + ax * k.half_dt2,
        (p.y + v.y * k.dt) + ay * k.half_dt2,
    )
}

/// Read-only view of the state a step reads.
#[derive(Clone, Copy)]
pub struct Frame<'a> {
    pub cur: &'a [Vec2],
    pub prev: &'a [Vec2],
    /// Explicit velocities (only read when `Terms::VELOCITY`).
    pub vel: &'a [Vec2],
}

/// The full formula for any point, edges included, with an optional user force.
/// Pins are handled by the caller (a pinned point keeps its position).
#[inline(always)]
pub fn point<T: Terms>(
    k: &StepConsts,
    f: Frame<'_>,
    r: usize,
    c: usize,
    user_force: Option<Vec2>,
) -> Vec2 {
    let cols = k.cols;
    let i = r * cols + c;
    let p = f.cur[i];
    let v = velocity::<T>(k, p, f.prev[i], if T::VELOCITY { f.vel[i] } else { p });
    let (mut fx, mut fy) = body_force::<T>(k, v, i);
    let mut add = |q: Vec2| {
        let (sx, sy) = spring_force(k, p, q);
        fx += sx;
        fy += sy;
    };
    if c > 0 {
        add(f.cur[i - 1]);
    }
    if c + 1 < cols {
        add(f.cur[i + 1]);
    }
    if r > 0 {
        add(f.cur[i - cols]);
    }
    if r + 1 < k.rows {
        add(f.cur[i + cols]);
    }
    if let Some(u) = user_force {
        fx += u.x;
        fy += u.y;
    }
    integrate(k, p, v, fx, fy)
}

/// The interior columns 1..cols-1 of an interior row r (all four neighbours exist),
/// written into `out` (the row's slice of the next buffer). No pins, no user forces.
#[inline(always)]
pub fn interior_row<T: Terms>(k: &StepConsts, f: Frame<'_>, r: usize, out: &mut [Vec2]) {
    let cols = k.cols;
    let base = r * cols;
    let row = &f.cur[base..base + cols];
    let up = &f.cur[base - cols..base];
    let down = &f.cur[base + cols..base + 2 * cols];
    let prev = &f.prev[base..base + cols];
    let vel = if T::VELOCITY {
        &f.vel[base..base + cols]
    } else {
        row
    };
    for c in 1..cols - 1 {
        let p = row[c];
        let v = velocity::<T>(k, p, prev[c], vel[c]);
        let (mut fx, mut fy) = body_force::<T>(k, v, base + c);
        for q in [row[c - 1], row[c + 1], up[c], down[c]] {
            let (sx, sy) = spring_force(k, p, q);
            fx += sx;
            fy += sy;
        }
        out[c] = integrate(k, p, v, fx, fy);
    }
}

/// True when every coordinate is finite.
#[inline(always)]
pub fn all_finite(points: &[Vec2]) -> bool {
    // Branch-free fold so it vectorises; checked once per row while the row is in cache.
    points
        .iter()
        .fold(true, |ok, p| ok & p.x.is_finite() & p.y.is_finite())
}
