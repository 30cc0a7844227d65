//! The CPU engine: the grid's state, stepped in passes of several steps by an owned
//! rayon thread pool.
//!
//! A pass advances the whole grid `depth` steps (the temporal-blocking depth) from the
//! state (prev, cur), which it only reads, into two other buffers. The grid is cut into
//! bands of whole rows, one task each; a band recomputes the few rows of halo it needs
//! from its neighbours (wavefront.rs), so bands never wait for each other inside a pass
//! and write disjoint slices of the output. The only synchronisation is the join at the
//! end of each pass.

use glam::Vec2;
use rayon::prelude::*;

use crate::alloc;
use crate::consts::{ExtraConsts, StepConsts};
use crate::error::CoreError;
use crate::extended::{ExtendedInput, Features};
use crate::extras::Extras;
use crate::params::Params;
use crate::simd::Simd;
use crate::special::{self, Special};
use crate::wavefront::{BandOut, PassInput, Scratch};

/// What may change from one `step` call to the next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepControls {
    /// Global number of the first step to compute (drives the random force).
    pub first_step: u64,
    pub gravity_enabled: bool,
    /// Scale of the random external force, N (0 = off).
    pub external_magnitude: f64,
}

/// Deepest temporal blocking (steps per pass) the engine runs.
pub use crate::contract::MAX_STEPS_PER_PASS as MAX_DEPTH;
/// Working memory a band may use per pass: three quarters of a 2 MiB L2 cache.
const BAND_CACHE_BYTES: usize = 3 << 19;
/// Point-steps one pass may take per thread (about a tenth of a second at the rate of
/// one core), so that Ctrl-C, answered between passes, waits little.
const PASS_POINT_STEPS_PER_THREAD: usize = 1 << 26;
/// Fewest rows a band owns, so that its halo stays a small share of its work.
const MIN_BAND_ROWS: usize = 16;
/// Fewest points a band owns: below this a second band costs more (its halo, waking a
/// worker every pass) than it saves (docs/performance.md: 64x64 on one thread and two).
const MIN_BAND_POINTS: usize = 1 << 13;

pub struct Engine {
    /// None where one thread runs it, or where its steps run in a caller's pool (an
    /// ensemble member, `step_here`): no idle workers to start.
    pool: Option<rayon::ThreadPool>,
    threads: usize,
    grid: Grid,
}

/// The state and everything a pass reads; the pool lives beside it.
struct Grid {
    params: Params,
    threads: usize,
    state: State,
    pinned: Vec<bool>,
    /// User forces (N), sorted by point index, one entry per point.
    forces: Vec<(usize, (f32, f32))>,
    specials: Vec<Special>,
    /// Steps per pass asked for (None: chosen from the grid's width).
    depth: Option<usize>,
    /// Fewest rows a band owns (tests lower it to cut small grids into many bands).
    min_band_rows: usize,
    scratch: Vec<Scratch>,
    simd: Simd,
    /// The terms beyond the specification (all off: the fast path).
    extras: Extras,
    /// Broken-spring bits now and after the step (empty unless something can tear).
    broken: Vec<u8>,
    broken_next: Vec<u8>,
}

/// Positions now and one step ago, plus the two buffers a pass writes.
struct State {
    prev: Vec<Vec2>,
    cur: Vec<Vec2>,
    next: Vec<Vec2>,
    /// The second output of a pass deeper than one step (allocated on first use).
    next_prev: Vec<Vec2>,
    /// Explicit velocities, read by the first step after the state was set.
    vel: Option<Vec<Vec2>>,
}

impl Engine {
    /// A grid with every point at the origin, at rest, nothing pinned, on `threads`
    /// workers (`None`: one per core), `steps_per_pass` steps per pass (`None`: chosen).
    pub fn new(
        params: Params,
        threads: Option<usize>,
        steps_per_pass: Option<usize>,
    ) -> Result<Self, CoreError> {
        params.validate()?;
        check_depth(steps_per_pass)?;
        let threads = thread_count(threads)?;
        let pool = if threads > 1 {
            Some(thread_pool(threads)?)
        } else {
            None
        };
        Self::build(params, threads, steps_per_pass, pool)
    }

    /// A grid without a pool of its own, cut into bands as for `bands_for` threads:
    /// `step_here` runs it in the caller's pool (an ensemble's).
    pub(crate) fn member(params: Params, bands_for: usize) -> Result<Self, CoreError> {
        Self::build(params, bands_for.max(1), None, None)
    }

    fn build(
        params: Params,
        threads: usize,
        steps_per_pass: Option<usize>,
        pool: Option<rayon::ThreadPool>,
    ) -> Result<Self, CoreError> {
        params.validate()?;
        check_depth(steps_per_pass)?;
        let n = params.points();
        let zero = || alloc::try_vec(Vec2::ZERO, n);
        Ok(Engine {
            pool,
            threads,
            grid: Grid {
                params,
                threads,
                state: State {
                    prev: zero()?,
                    cur: zero()?,
                    next: zero()?,
                    next_prev: Vec::new(),
                    vel: Some(zero()?),
                },
                pinned: alloc::try_vec(false, n)?,
                forces: Vec::new(),
                specials: Vec::new(),
                depth: steps_per_pass,
                min_band_rows: MIN_BAND_ROWS,
                scratch: Vec::new(),
                simd: Simd::detect(),
                extras: Extras::default(),
                broken: Vec::new(),
                broken_next: Vec::new(),
            },
        })
    }

    /// The initial grid of the specification: (r, c) at x = c*spacing, y = -r*spacing,
    /// rounded once to f32 from f64 as `softbody.grid.rest_positions` does.
    pub fn with_rest_grid(
        params: Params,
        spacing: f64,
        threads: Option<usize>,
        steps_per_pass: Option<usize>,
    ) -> Result<Self, CoreError> {
        let mut e = Engine::new(params, threads, steps_per_pass)?;
        let cols = params.cols;
        for (i, p) in e.grid.state.cur.iter_mut().enumerate() {
            let (r, c) = (i / cols, i % cols);
            *p = Vec2::new((c as f64 * spacing) as f32, (-(r as f64) * spacing) as f32);
        }
        e.grid.state.prev.copy_from_slice(&e.grid.state.cur);
        Ok(e)
    }

    pub fn params(&self) -> &Params {
        &self.grid.params
    }

    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Steps per pass: the one asked for, or the one chosen for this grid (1 on the
    /// extended path).
    pub fn steps_per_pass(&self) -> usize {
        if self.grid.extras.any() {
            1
        } else {
            self.grid.depth()
        }
    }

    /// Turns on the terms beyond the specification (extras.rs); the broken-spring state
    /// starts intact.
    pub fn set_extras(&mut self, extras: Extras) -> Result<(), CoreError> {
        extras.validate()?;
        let n = if extras.tear_strain.is_some() {
            self.grid.params.points()
        } else {
            0
        };
        self.grid.broken = alloc::try_vec(0u8, n)?;
        self.grid.broken_next = alloc::try_vec(0u8, n)?;
        self.grid.extras = extras;
        Ok(())
    }

    pub fn extras(&self) -> &Extras {
        &self.grid.extras
    }

    /// Broken-spring bits per point (extended.rs: RIGHT, DOWN, DOWN_RIGHT, DOWN_LEFT,
    /// RIGHT2, DOWN2); empty when nothing can tear.
    pub fn broken_springs(&self) -> &[u8] {
        &self.grid.broken
    }

    /// Restores the broken-spring state (a saved run); every bit must name a spring that
    /// exists in this grid with the terms on.
    pub fn set_broken_springs(&mut self, bits: &[u8]) -> Result<(), CoreError> {
        check_len("broken", self.grid.broken.len(), bits.len())?;
        let p = &self.grid.params;
        let (rows, cols) = (p.rows, p.cols);
        let x = &self.grid.extras;
        for (i, &b) in bits.iter().enumerate() {
            if b & !crate::extended::possible(
                rows,
                cols,
                i,
                x.shear_coeff != 0.0,
                x.bend_coeff != 0.0,
            ) != 0
            {
                return Err(CoreError::InvalidParam {
                    field: "broken",
                    value: format!("{b:#04x} at point {i}"),
                    allowed: "bits of springs that exist in the grid".into(),
                });
            }
        }
        self.grid.broken.copy_from_slice(bits);
        Ok(())
    }

    /// Lets bands be as thin as `rows` rows (tests: many bands on a small grid).
    #[cfg(test)]
    pub(crate) fn set_min_band_rows(&mut self, rows: usize) {
        self.grid.min_band_rows = rows.max(1);
    }

    pub fn positions(&self) -> &[Vec2] {
        &self.grid.state.cur
    }

    /// The positions one step ago, or None right after a state was set (the next step
    /// then reads explicit velocities).
    pub fn previous_positions(&self) -> Option<&[Vec2]> {
        let st = &self.grid.state;
        st.vel.is_none().then_some(&st.prev[..])
    }

    /// Velocities as the specification defines them: `(p_t - p_{t-1}) / dt`.
    pub fn velocities(&self) -> Result<Vec<Vec2>, CoreError> {
        let st = &self.grid.state;
        let mut out = alloc::try_with_capacity(st.cur.len())?;
        match &st.vel {
            Some(v) => out.extend_from_slice(v),
            None => {
                let dt = self.grid.params.dt as f32;
                let v = st.cur.iter().zip(&st.prev);
                out.extend(v.map(|(c, p)| Vec2::new((c.x - p.x) / dt, (c.y - p.y) / dt)));
            }
        }
        Ok(out)
    }

    /// Replaces the state; the next step reads these velocities directly.
    pub fn set_state(&mut self, positions: &[Vec2], velocities: &[Vec2]) -> Result<(), CoreError> {
        let n = self.grid.params.points();
        check_len("positions", n, positions.len())?;
        check_len("velocities", n, velocities.len())?;
        let mut vel = alloc::try_vec(Vec2::ZERO, n)?;
        vel.copy_from_slice(velocities);
        let st = &mut self.grid.state;
        st.cur.copy_from_slice(positions);
        st.prev.copy_from_slice(positions);
        st.vel = Some(vel);
        Ok(())
    }

    /// Replaces the state with positions now and one step ago (what `previous_positions`
    /// returns), so a saved run continues exactly as if it had not stopped.
    pub fn set_positions_pair(
        &mut self,
        previous: &[Vec2],
        positions: &[Vec2],
    ) -> Result<(), CoreError> {
        let n = self.grid.params.points();
        check_len("previous_positions", n, previous.len())?;
        check_len("positions", n, positions.len())?;
        let st = &mut self.grid.state;
        st.prev.copy_from_slice(previous);
        st.cur.copy_from_slice(positions);
        st.vel = None;
        Ok(())
    }

    /// Rows [r0, r1) of the state as (positions one step ago, positions now): a
    /// distributed run's halo, read without copying the grid. Refused right after a state
    /// was set with velocities (nothing has been stepped yet, there is no pair).
    pub fn rows_pair(&self, r0: usize, r1: usize) -> Result<(&[Vec2], &[Vec2]), CoreError> {
        let span = self.row_span(r0, r1)?;
        let st = &self.grid.state;
        if st.vel.is_some() {
            return Err(CoreError::NoPositionsPair);
        }
        Ok((&st.prev[span.clone()], &st.cur[span]))
    }

    /// Overwrites rows [r0, r0 + n) of the state pair (`previous.len() / cols` rows), as
    /// `set_positions_pair` does for the whole grid; refused in velocity mode.
    pub fn set_rows_pair(
        &mut self,
        r0: usize,
        previous: &[Vec2],
        positions: &[Vec2],
    ) -> Result<(), CoreError> {
        check_len("positions", previous.len(), positions.len())?;
        let cols = self.grid.params.cols;
        let span = self.row_span(r0, r0 + previous.len() / cols.max(1))?;
        check_len("previous_positions", span.len(), previous.len())?;
        let st = &mut self.grid.state;
        if st.vel.is_some() {
            return Err(CoreError::NoPositionsPair);
        }
        st.prev[span.clone()].copy_from_slice(previous);
        st.cur[span].copy_from_slice(positions);
        Ok(())
    }

    fn row_span(&self, r0: usize, r1: usize) -> Result<std::ops::Range<usize>, CoreError> {
        let (rows, cols) = (self.grid.params.rows, self.grid.params.cols);
        if r0 > r1 || r1 > rows {
            return Err(CoreError::InvalidParam {
                field: "rows",
                value: format!("[{r0}, {r1})"),
                allowed: format!("a range of rows within [0, {rows})"),
            });
        }
        Ok(r0 * cols..r1 * cols)
    }

    pub fn set_pinned(&mut self, pinned: &[bool]) -> Result<(), CoreError> {
        check_len("pinned", self.grid.params.points(), pinned.len())?;
        self.grid.pinned.copy_from_slice(pinned);
        self.grid.rebuild_specials();
        Ok(())
    }

    /// Replaces every user force: `forces[k]` (N) acts on point `indices[k]`. Each point
    /// may appear once.
    pub fn set_forces(&mut self, indices: &[usize], forces: &[Vec2]) -> Result<(), CoreError> {
        check_len("forces", indices.len(), forces.len())?;
        let n = self.grid.params.points();
        if let Some(&index) = indices.iter().find(|&&i| i >= n) {
            return Err(CoreError::IndexOutOfRange { index, points: n });
        }
        let mut list: Vec<(usize, (f32, f32))> = indices
            .iter()
            .zip(forces)
            .map(|(&i, f)| (i, (f.x, f.y)))
            .collect();
        list.sort_unstable_by_key(|&(i, _)| i);
        if let Some(w) = list.windows(2).find(|w| w[0].0 == w[1].0) {
            return Err(CoreError::DuplicateIndex { index: w[0].0 });
        }
        self.grid.forces = list;
        self.grid.rebuild_specials();
        Ok(())
    }

    /// Runs up to `n` steps; returns how many completed. Fewer than `n` means the next
    /// step would have produced a non-finite position or velocity: it was not committed,
    /// and the state is the one before it.
    pub fn step(&mut self, n: u64, controls: StepControls) -> u64 {
        let grid = &mut self.grid;
        match &self.pool {
            Some(pool) if grid.bands().len() > 1 => pool.install(|| grid.steps(n, controls)),
            // One band covers the grid: no hand-off to a pool at all.
            _ => grid.steps(n, controls),
        }
    }

    /// `step` with any bands run in the current rayon pool (the caller's), not the
    /// engine's own.
    pub(crate) fn step_here(&mut self, n: u64, controls: StepControls) -> u64 {
        self.grid.steps(n, controls)
    }

    /// Bands one pass cuts this grid into.
    pub(crate) fn band_count(&self) -> usize {
        self.grid.bands().len()
    }

    /// What the lane kernel (lane_pass.rs) reads of an ensemble member: the positions,
    /// the previous positions or, in velocity mode (true), the explicit velocities, and
    /// the special points.
    pub(crate) fn lane_input(&self) -> (&[Vec2], &[Vec2], bool, &[Special]) {
        let st = &self.grid.state;
        let (prev, velocity) = match &st.vel {
            Some(v) => (&v[..], true),
            None => (&st.prev[..], false),
        };
        (&st.cur, prev, velocity, &self.grid.specials)
    }

    /// The state as (previous positions, positions) to overwrite with a lane kernel's
    /// result; the explicit velocities are dropped (the state has been stepped).
    pub(crate) fn positions_pair_mut(&mut self) -> (&mut [Vec2], &mut [Vec2]) {
        let st = &mut self.grid.state;
        st.vel = None;
        (&mut st.prev, &mut st.cur)
    }
}

fn check_depth(steps_per_pass: Option<usize>) -> Result<(), CoreError> {
    match steps_per_pass {
        Some(d) if !(1..=MAX_DEPTH).contains(&d) => Err(CoreError::InvalidParam {
            field: "steps_per_pass",
            value: d.to_string(),
            allowed: format!("an integer in [1, {MAX_DEPTH}]"),
        }),
        _ => Ok(()),
    }
}

/// A pool of `threads` named workers, or the error naming the count.
pub(crate) fn thread_pool(threads: usize) -> Result<rayon::ThreadPool, CoreError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("softbody-{i}"))
        .build()
        .map_err(|_| CoreError::InvalidParam {
            field: "threads",
            value: threads.to_string(),
            allowed: "a count the operating system can start".into(),
        })
}

/// The worker count asked for (`None`: one per core), or the error naming it.
pub(crate) fn thread_count(threads: Option<usize>) -> Result<usize, CoreError> {
    match threads {
        Some(0) => Err(CoreError::InvalidParam {
            field: "threads",
            value: "0".into(),
            allowed: "at least 1".into(),
        }),
        Some(t) => Ok(t),
        None => Ok(std::thread::available_parallelism().map_or(1, |n| n.get())),
    }
}

impl Grid {
    fn depth(&self) -> usize {
        let p = &self.params;
        self.depth
            .unwrap_or_else(|| auto_depth(p.cols, p.points(), self.threads))
    }

    /// The bands of a pass: up to one per thread, none thinner than `MIN_BAND_ROWS`.
    fn bands(&self) -> Vec<(usize, usize)> {
        let (rows, cols) = (self.params.rows, self.params.cols);
        let by_points = if self.min_band_rows == 1 {
            rows // tests: as many bands as rows
        } else {
            rows * cols / MIN_BAND_POINTS
        };
        let n = (rows / self.min_band_rows)
            .min(by_points)
            .clamp(1, self.threads);
        (0..n).map(|b| (b * rows / n, (b + 1) * rows / n)).collect()
    }

    fn steps(&mut self, n: u64, controls: StepControls) -> u64 {
        if self.extras.any() {
            return self.steps_extended(n, controls);
        }
        let k = StepConsts::new(
            &self.params,
            controls.gravity_enabled,
            controls.external_magnitude,
        );
        let ext = controls.external_magnitude != 0.0;
        let mut done = 0;
        while done < n {
            let first = controls.first_step + done;
            let velocity = self.state.vel.is_some();
            let depth = if velocity {
                1
            } else {
                (self.depth() as u64).min(n - done) as usize
            };
            match self.pass(&k, first, depth, ext, velocity) {
                None => {
                    self.commit(depth);
                    done += depth as u64;
                }
                Some(bad) => {
                    // Steps before the bad one are fine: redo them and stop there.
                    if bad > 1 {
                        let redo = self.pass(&k, first, bad - 1, ext, velocity);
                        debug_assert!(redo.is_none(), "a pass is a pure function of its input");
                        self.commit(bad - 1);
                        done += (bad - 1) as u64;
                    }
                    break;
                }
            }
        }
        done
    }

    /// The extended path: one step per pass with every extra term (extended.rs).
    fn steps_extended(&mut self, n: u64, controls: StepControls) -> u64 {
        let k = StepConsts::new(
            &self.params,
            controls.gravity_enabled,
            controls.external_magnitude,
        );
        let x = ExtraConsts::new(&self.params, &self.extras, controls.gravity_enabled);
        let f = Features {
            shear: self.extras.shear_coeff != 0.0,
            bend: self.extras.bend_coeff != 0.0,
            tear: self.extras.tear_strain.is_some(),
            obstacles: self.extras.has_obstacles(),
        };
        let ext = controls.external_magnitude != 0.0;
        let cols = self.params.cols;
        let bands = self.bands();
        let simd = self.simd;
        for done in 0..n {
            let st = &mut self.state;
            let velocity = st.vel.is_some();
            let inp = ExtendedInput {
                k: &k,
                x: &x,
                f,
                step: controls.first_step + done,
                prev: st.vel.as_deref().unwrap_or(&st.prev),
                cur: &st.cur,
                broken: &self.broken,
                specials: &self.specials,
            };
            let mut jobs = Vec::with_capacity(bands.len());
            let (mut out, mut out_b) = (st.next.as_mut_slice(), self.broken_next.as_mut_slice());
            for &(r0, r1) in &bands {
                let (o, tail) = out.split_at_mut((r1 - r0) * cols);
                out = tail;
                let (b, tail_b) = if f.tear {
                    out_b.split_at_mut((r1 - r0) * cols)
                } else {
                    (&mut [][..], &mut [][..])
                };
                out_b = tail_b;
                jobs.push(((r0, r1), o, b));
            }
            let run = |(rows, o, b): ((usize, usize), &mut [Vec2], &mut [u8])| {
                simd.extended_band(ext, velocity, inp, rows, o, b)
            };
            let ok = if jobs.len() == 1 {
                run(jobs.pop().expect("one band"))
            } else {
                jobs.into_par_iter().map(run).reduce(|| true, |a, b| a & b)
            };
            if !ok {
                return done;
            }
            self.commit(1);
            if f.tear {
                std::mem::swap(&mut self.broken, &mut self.broken_next);
            }
        }
        n
    }

    /// Swaps the pass's outputs in as the new state.
    fn commit(&mut self, depth: usize) {
        let st = &mut self.state;
        if depth == 1 {
            std::mem::swap(&mut st.prev, &mut st.cur);
        } else {
            std::mem::swap(&mut st.prev, &mut st.next_prev);
        }
        std::mem::swap(&mut st.cur, &mut st.next);
        st.vel = None;
    }

    /// One pass of `depth` steps over every band; the first non-finite step, if any.
    fn pass(
        &mut self,
        k: &StepConsts,
        first_step: u64,
        depth: usize,
        ext: bool,
        velocity: bool,
    ) -> Option<usize> {
        let bands = self.bands();
        let cols = self.params.cols;
        if self.scratch.len() < bands.len() {
            self.scratch.resize_with(bands.len(), Scratch::default);
        }
        let st = &mut self.state;
        if depth > 1 && st.next_prev.len() != st.cur.len() {
            st.next_prev = st.cur.clone();
        }
        let input = PassInput {
            k,
            first_step,
            depth,
            prev: st.vel.as_deref().unwrap_or(&st.prev),
            cur: &st.cur,
            specials: &self.specials,
        };
        let mut outs = Vec::with_capacity(bands.len());
        let mut rest_cur = st.next.as_mut_slice();
        let mut rest_prev = (depth > 1).then_some(st.next_prev.as_mut_slice());
        for &(r0, r1) in &bands {
            let (out_cur, tail) = rest_cur.split_at_mut((r1 - r0) * cols);
            rest_cur = tail;
            let out_prev = rest_prev.take().map(|p| {
                let (mine, tail) = p.split_at_mut((r1 - r0) * cols);
                rest_prev = Some(tail);
                mine
            });
            outs.push(BandOut {
                r0,
                r1,
                out_cur,
                out_prev,
            });
        }
        let simd = self.simd;
        let run = |(out, scratch): (BandOut<'_>, &mut Scratch)| {
            simd.band(ext, velocity, input, out, scratch)
        };
        if outs.len() == 1 {
            let out = outs.pop().expect("one band");
            run((out, &mut self.scratch[0]))
        } else {
            outs.into_par_iter()
                .zip(self.scratch.par_iter_mut())
                .map(run)
                .reduce(
                    || None,
                    |a, b| match (a, b) {
                        (Some(x), Some(y)) => Some(x.min(y)),
                        (x, y) => x.or(y),
                    },
                )
        }
    }

    fn rebuild_specials(&mut self) {
        self.specials = special::specials(&self.pinned, &self.forces);
    }
}

/// The vector instruction set the step runs with on this CPU ("avx512", "avx2" or
/// "baseline").
pub fn simd_level() -> &'static str {
    Simd::detect().name()
}

/// The deepest blocking whose working set (about three rows of positions and one of
/// spring scales per level) fits `BAND_CACHE_BYTES`, and whose pass stays short. Deeper
/// is faster while it fits (the depth sweeps in docs/performance.md): the grid's memory
/// is then read and written once per K steps.
fn auto_depth(cols: usize, points: usize, threads: usize) -> usize {
    let per_level = cols * (3 * 8 + 4);
    let by_cache = (BAND_CACHE_BYTES / per_level.max(1)).saturating_sub(1);
    let by_time = PASS_POINT_STEPS_PER_THREAD * threads / points.max(1);
    by_cache.min(by_time).clamp(1, MAX_DEPTH)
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
