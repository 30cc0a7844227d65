//! The CPU engine: a double-buffered grid stepped by an owned rayon thread pool.
//!
//! The grid is cut into one band of whole rows per thread. In a step every band reads
//! the shared previous state and writes only its own rows of the next buffer, so no
//! locks are needed; the only synchronisation is the join at the end of each step.

use glam::Vec2;
use rayon::prelude::*;

use crate::alloc::{try_vec, try_with_capacity};
use crate::error::CoreError;
use crate::params::Params;
use crate::step::{self, Frame, StepConsts, Terms};

/// What may change from one `step` call to the next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepControls {
    /// Global number of the first step to compute (drives the random force).
    pub first_step: u64,
    pub gravity_enabled: bool,
    /// Scale of the random external force, N (0 = off).
    pub external_magnitude: f32,
}

/// A point whose step differs from the plain formula: pinned, or pushed by the user.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Special {
    index: usize,
    pinned: bool,
    force: Option<Vec2>,
}

pub struct Engine {
    pool: rayon::ThreadPool,
    threads: usize,
    grid: Grid,
}

/// The double-buffered state and everything a step reads; the pool lives beside it.
struct Grid {
    params: Params,
    /// Three position buffers; `prev` and `cur` index into them, the third is `next`.
    bufs: [Vec<Vec2>; 3],
    prev: usize,
    cur: usize,
    /// Explicit velocities for the first step after the state was set.
    vel: Option<Vec<Vec2>>,
    pinned: Vec<bool>,
    forces: Vec<(usize, Vec2)>,
    specials: Vec<Special>,
    /// Half-open row ranges, one per thread.
    bands: Vec<(usize, usize)>,
    simd: Simd,
}

impl Engine {
    /// A grid at the given positions, at rest, nothing pinned, on `threads` workers
    /// (`None`: one per core).
    pub fn new(params: Params, threads: Option<usize>) -> Result<Self, CoreError> {
        params.validate()?;
        let threads = match threads {
            Some(0) => {
                return Err(CoreError::InvalidParam {
                    field: "threads",
                    value: "0".into(),
                    allowed: "at least 1",
                })
            }
            Some(t) => t,
            None => std::thread::available_parallelism().map_or(1, |n| n.get()),
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("softbody-{i}"))
            .build()
            .map_err(|_| CoreError::InvalidParam {
                field: "threads",
                value: threads.to_string(),
                allowed: "a count the operating system can start",
            })?;
        let n = params.points();
        Ok(Engine {
            pool,
            threads,
            grid: Grid {
                params,
                bufs: [
                    try_vec(Vec2::ZERO, n)?,
                    try_vec(Vec2::ZERO, n)?,
                    try_vec(Vec2::ZERO, n)?,
                ],
                prev: 0,
                cur: 1,
                vel: Some(try_vec(Vec2::ZERO, n)?),
                pinned: try_vec(false, n)?,
                forces: Vec::new(),
                specials: Vec::new(),
                bands: bands(params.rows, threads),
                simd: Simd::detect(),
            },
        })
    }

    /// The initial grid of the specification: (r, c) at x = c*spacing, y = -r*spacing,
    /// rounded once to f32 from f64 as `softbody.grid.rest_positions` does.
    pub fn with_rest_grid(
        params: Params,
        spacing: f64,
        threads: Option<usize>,
    ) -> Result<Self, CoreError> {
        let mut e = Engine::new(params, threads)?;
        let mut pos = try_with_capacity(params.points())?;
        pos.extend((0..params.rows).flat_map(|r| {
            (0..params.cols).map(move |c| {
                Vec2::new((c as f64 * spacing) as f32, (-(r as f64) * spacing) as f32)
            })
        }));
        let vel = try_vec(Vec2::ZERO, pos.len())?;
        e.set_state(&pos, &vel)?;
        Ok(e)
    }

    pub fn params(&self) -> &Params {
        &self.grid.params
    }

    pub fn threads(&self) -> usize {
        self.threads
    }

    pub fn positions(&self) -> &[Vec2] {
        &self.grid.bufs[self.grid.cur]
    }

    /// Velocities as the specification defines them: `(p_t - p_{t-1}) / dt`.
    pub fn velocities(&self) -> Vec<Vec2> {
        if let Some(v) = &self.grid.vel {
            return v.clone();
        }
        let dt = self.grid.params.dt;
        self.grid.bufs[self.grid.cur]
            .iter()
            .zip(&self.grid.bufs[self.grid.prev])
            .map(|(c, p)| Vec2::new((c.x - p.x) / dt, (c.y - p.y) / dt))
            .collect()
    }

    /// Replaces the state; the next step reads these velocities directly.
    pub fn set_state(&mut self, positions: &[Vec2], velocities: &[Vec2]) -> Result<(), CoreError> {
        let n = self.grid.params.points();
        check_len("positions", n, positions.len())?;
        check_len("velocities", n, velocities.len())?;
        self.grid.bufs[self.grid.cur].copy_from_slice(positions);
        self.grid.bufs[self.grid.prev].copy_from_slice(positions);
        self.grid.vel = Some(velocities.to_vec());
        Ok(())
    }

    pub fn set_pinned(&mut self, pinned: &[bool]) -> Result<(), CoreError> {
        check_len("pinned", self.grid.params.points(), pinned.len())?;
        self.grid.pinned.copy_from_slice(pinned);
        self.grid.rebuild_specials();
        Ok(())
    }

    /// Replaces every user force: `forces[k]` (N) acts on point `indices[k]`.
    pub fn set_forces(&mut self, indices: &[usize], forces: &[Vec2]) -> Result<(), CoreError> {
        check_len("forces", indices.len(), forces.len())?;
        let n = self.grid.params.points();
        if let Some(&index) = indices.iter().find(|&&i| i >= n) {
            return Err(CoreError::IndexOutOfRange { index, points: n });
        }
        let mut list: Vec<(usize, Vec2)> = indices
            .iter()
            .copied()
            .zip(forces.iter().copied())
            .collect();
        list.sort_by_key(|&(i, _)| i);
        // A later entry for the same point adds to the earlier one.
        list.dedup_by(|later, kept| {
            let same = later.0 == kept.0;
            if same {
                kept.1 += later.1;
            }
            same
        });
        self.grid.forces = list;
        self.grid.rebuild_specials();
        Ok(())
    }

    /// Runs up to `n` steps; returns how many completed. Fewer than `n` means the next
    /// step would have produced a non-finite position: it was not committed, and the
    /// state is the one before it.
    pub fn step(&mut self, n: u64, controls: StepControls) -> u64 {
        let grid = &mut self.grid;
        let mut done = 0;
        self.pool.install(|| {
            while done < n {
                if !grid.step_once(controls.first_step + done, controls) {
                    break;
                }
                done += 1;
            }
        });
        done
    }
}

impl Grid {
    fn step_once(&mut self, step: u64, controls: StepControls) -> bool {
        let k = StepConsts::new(&self.params, step, controls.external_magnitude);
        let g = controls.gravity_enabled;
        let e = controls.external_magnitude != 0.0;
        let v = self.vel.is_some();
        let ok = match (g, e, v) {
            (false, false, false) => self.pass::<Flags<false, false, false>>(&k),
            (false, false, true) => self.pass::<Flags<false, false, true>>(&k),
            (false, true, false) => self.pass::<Flags<false, true, false>>(&k),
            (false, true, true) => self.pass::<Flags<false, true, true>>(&k),
            (true, false, false) => self.pass::<Flags<true, false, false>>(&k),
            (true, false, true) => self.pass::<Flags<true, false, true>>(&k),
            (true, true, false) => self.pass::<Flags<true, true, false>>(&k),
            (true, true, true) => self.pass::<Flags<true, true, true>>(&k),
        };
        if ok {
            let next = 3 - self.prev - self.cur;
            self.prev = self.cur;
            self.cur = next;
            self.vel = None;
        }
        ok
    }

    /// One step over every band in parallel; true when every new position is finite.
    fn pass<T: Terms>(&mut self, k: &StepConsts) -> bool {
        let cols = self.params.cols;
        let next_i = 3 - self.prev - self.cur;
        let [a, b, c] = &mut self.bufs;
        let (next, cur, prev) = match (next_i, self.cur) {
            (0, 1) => (a, &*b, &*c),
            (0, 2) => (a, &*c, &*b),
            (1, 0) => (b, &*a, &*c),
            (1, 2) => (b, &*c, &*a),
            (2, 0) => (c, &*a, &*b),
            (2, 1) => (c, &*b, &*a),
            _ => unreachable!("buffer indices are a permutation of 0, 1, 2"),
        };
        let empty: &[Vec2] = &[];
        let frame = Frame {
            cur,
            prev,
            vel: self.vel.as_deref().unwrap_or(empty),
        };
        let specials = &self.specials;
        let simd = self.simd;
        let mut jobs = Vec::with_capacity(self.bands.len());
        let mut rest = next.as_mut_slice();
        for &(r0, r1) in &self.bands {
            let (out, tail) = rest.split_at_mut((r1 - r0) * cols);
            rest = tail;
            let lo = specials.partition_point(|s| s.index < r0 * cols);
            let hi = specials.partition_point(|s| s.index < r1 * cols);
            jobs.push((r0, r1, out, &specials[lo..hi]));
        }
        jobs.into_par_iter()
            .map(|(r0, r1, out, sp)| simd.band::<T>(k, frame, r0, r1, out, sp))
            .reduce(|| true, |x, y| x & y)
    }

    fn rebuild_specials(&mut self) {
        let mut forces = self.forces.iter().peekable();
        let mut specials = Vec::new();
        for (index, &pinned) in self.pinned.iter().enumerate() {
            let mut force = None;
            while let Some(&&(i, f)) = forces.peek() {
                if i > index {
                    break;
                }
                if i == index {
                    force = Some(f);
                }
                forces.next();
            }
            if pinned || force.is_some() {
                specials.push(Special {
                    index,
                    pinned,
                    force,
                });
            }
        }
        self.specials = specials;
    }
}

/// One band of rows: plain formula everywhere, then the band's special points.
#[inline(always)]
fn band<T: Terms>(
    k: &StepConsts,
    f: Frame<'_>,
    r0: usize,
    r1: usize,
    out: &mut [Vec2],
    specials: &[Special],
) -> bool {
    let (rows, cols) = (k.rows, k.cols);
    let mut ok = true;
    let mut sp = specials.iter().peekable();
    for r in r0..r1 {
        let o = &mut out[(r - r0) * cols..(r - r0 + 1) * cols];
        if r == 0 || r + 1 == rows || cols < 3 {
            for (c, slot) in o.iter_mut().enumerate() {
                *slot = step::point::<T>(k, f, r, c, None);
            }
        } else {
            o[0] = step::point::<T>(k, f, r, 0, None);
            step::interior_row::<T>(k, f, r, o);
            o[cols - 1] = step::point::<T>(k, f, r, cols - 1, None);
        }
        while let Some(s) = sp.next_if(|s| s.index < (r + 1) * cols) {
            let c = s.index - r * cols;
            o[c] = if s.pinned {
                f.cur[s.index]
            } else {
                step::point::<T>(k, f, r, c, s.force)
            };
        }
        ok &= step::all_finite(o);
    }
    ok
}

/// Splits `rows` into `threads` contiguous bands of nearly equal size (no empty band).
fn bands(rows: usize, threads: usize) -> Vec<(usize, usize)> {
    let n = threads.min(rows).max(1);
    (0..n).map(|b| (b * rows / n, (b + 1) * rows / n)).collect()
}

fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), CoreError> {
    if expected == got {
        Ok(())
    } else {
        Err(CoreError::ShapeMismatch {
            what,
            expected,
            got,
        })
    }
}

/// The step's terms as type parameters, so each combination compiles branch-free.
struct Flags<const G: bool, const E: bool, const V: bool>;

impl<const G: bool, const E: bool, const V: bool> Terms for Flags<G, E, V> {
    const GRAVITY: bool = G;
    const EXTERNAL: bool = E;
    const VELOCITY: bool = V;
}

/// The widest vector instructions this CPU has. The maths is the same IEEE float32 at
/// every width (Rust never fuses a multiply and an add), so results are identical.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Simd {
    Baseline,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

/// The instruction set `Simd::detect` picks on this CPU ("avx512", "avx2" or "baseline").
pub fn simd_level_name() -> &'static str {
    match Simd::detect() {
        Simd::Baseline => "baseline",
        #[cfg(target_arch = "x86_64")]
        Simd::Avx2 => "avx2",
        #[cfg(target_arch = "x86_64")]
        Simd::Avx512 => "avx512",
    }
}

impl Simd {
    fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::env::var_os("SOFTBODY_NO_SIMD").is_none() {
                if is_x86_feature_detected!("avx512f") {
                    return Simd::Avx512;
                }
                if is_x86_feature_detected!("avx2") {
                    return Simd::Avx2;
                }
            }
        }
        Simd::Baseline
    }

    fn band<T: Terms>(
        self,
        k: &StepConsts,
        f: Frame<'_>,
        r0: usize,
        r1: usize,
        out: &mut [Vec2],
        sp: &[Special],
    ) -> bool {
        match self {
            Simd::Baseline => band::<T>(k, f, r0, r1, out, sp),
            // SAFETY: the variant is only chosen when the CPU reports the feature.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => unsafe { band_avx2::<T>(k, f, r0, r1, out, sp) },
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => unsafe { band_avx512::<T>(k, f, r0, r1, out, sp) },
        }
    }
}

/// `band` compiled with extra instruction sets enabled (called only where the CPU has them).
macro_rules! band_with_features {
    ($name:ident, $features:literal) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        fn $name<T: Terms>(
            k: &StepConsts,
            f: Frame<'_>,
            r0: usize,
            r1: usize,
            out: &mut [Vec2],
            sp: &[Special],
        ) -> bool {
            band::<T>(k, f, r0, r1, out, sp)
        }
    };
}

band_with_features!(band_avx2, "avx2");
band_with_features!(band_avx512, "avx512f,avx512dq,avx512vl,avx2");
