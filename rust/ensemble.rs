//! Many grids of one shape stepped together: one `Engine` per member, one pool.
//!
//! Where the CPU has wide vectors and there are enough members to give every thread a
//! group, groups of L members (one per vector lane) are stepped together by the lane
//! kernel (ensemble_lanes.rs): a small grid alone leaves most lanes idle. Otherwise,
//! with at least as many members as threads, each member is one band stepped on one
//! worker and the pool runs members in parallel; with fewer, members run one after
//! another, each cut into bands over the whole pool. Every way, a member's steps are
//! the same function of its own state as in a lone `Engine` (the step contract holds
//! for every band cut, depth and lane), so each member is bit-identical to one.

use std::sync::Mutex;

use rayon::prelude::*;

use crate::engine::{thread_count, thread_pool, Engine, StepControls};
use crate::ensemble_lanes::{self, GroupScratch};
use crate::error::CoreError;
use crate::params::Params;
use crate::simd::Simd;

/// One grid and what its steps need beside it.
pub struct Member {
    pub engine: Engine,
    /// Steps completed (the global number of the next one).
    pub step_count: u64,
    pub gravity_enabled: bool,
    pub external_magnitude: f64,
    /// The step that diverged, when one did: the member is not stepped any more.
    pub diverged: Option<u64>,
}

impl Member {
    /// Up to `n` steps unless frozen; true when this call froze it.
    fn advance(&mut self, n: u64) -> bool {
        if self.diverged.is_some() {
            return false;
        }
        let controls = StepControls {
            first_step: self.step_count,
            gravity_enabled: self.gravity_enabled,
            external_magnitude: self.external_magnitude,
        };
        let done = self.engine.step_here(n, controls);
        self.step_count += done;
        if done < n {
            self.diverged = Some(self.step_count);
        }
        done < n
    }
}

pub struct Ensemble {
    pool: rayon::ThreadPool,
    threads: usize,
    /// Members stepped in parallel (else one after another, each over the pool).
    across: bool,
    /// Members stepped L at a time by the lane kernel (else by their engines).
    lanes: Option<Lanes>,
    members: Vec<Member>,
}

/// Widest grid the lane path runs. An engine's row kernel vectorises along a row and
/// runs its two edge points and the row's remainder scalar; lanes vectorise every point
/// but keep L rows in cache. Measured on a 2-core EPYC (AVX2), lanes over engines per
/// core: 1.8x at 32 columns, 2.0x at 48, 1.0x at 64, 1.1x at 96, 0.8x at 128.
const LANE_MAX_COLS: usize = 96;

/// The lane path's choices and memory.
struct Lanes {
    simd: Simd,
    /// Members per group, L.
    width: usize,
    /// Steps per pass of a group.
    depth: usize,
    /// One per worker (indexed by rayon's thread index).
    scratch: Vec<Mutex<GroupScratch>>,
}

impl Lanes {
    fn new(simd: Simd, width: usize, cols: usize, threads: usize) -> Self {
        Lanes {
            simd,
            width,
            depth: ensemble_lanes::depth_for(cols, width),
            scratch: (0..threads).map(|_| Mutex::default()).collect(),
        }
    }

    /// The lane path where it pays: wide vectors, narrow grids, a group for every thread.
    fn chosen(members: usize, cols: usize, threads: usize) -> Option<Self> {
        let simd = Simd::detect();
        let width = simd.lanes();
        let groups = members.div_ceil(width);
        let pays = simd != Simd::Baseline && cols <= LANE_MAX_COLS && groups >= threads;
        pays.then(|| Lanes::new(simd, width, cols, threads))
    }

    /// Up to `n` steps of every member, group by group over the pool's workers.
    fn step(&self, members: &mut [Member], n: u64) -> Vec<usize> {
        let width = self.width;
        members
            .par_chunks_mut(width)
            .enumerate()
            .flat_map_iter(|(g, group)| {
                let worker = rayon::current_thread_index().unwrap_or(0) % self.scratch.len();
                // A panic elsewhere leaves only scratch values behind: reuse them.
                let mut s = self.scratch[worker]
                    .lock()
                    .unwrap_or_else(|e| e.into_inner());
                let froze = match width {
                    8 => ensemble_lanes::step_group::<8>(self.simd, group, n, self.depth, &mut s),
                    16 => ensemble_lanes::step_group::<16>(self.simd, group, n, self.depth, &mut s),
                    _ => unreachable!("lane widths are 8 or 16"),
                };
                froze.into_iter().map(move |i| g * width + i)
            })
            .collect()
    }
}

impl Ensemble {
    /// One member per entry of `params` (at least one, all of one grid shape), with
    /// gravity on and no random force; every point at the origin, as `Engine::new`.
    pub fn new(params: &[Params], threads: Option<usize>) -> Result<Self, CoreError> {
        let first = params.first().ok_or_else(|| CoreError::InvalidParam {
            field: "configs",
            value: "[]".into(),
            allowed: "at least one configuration".into(),
        })?;
        if let Some(p) = params
            .iter()
            .find(|p| (p.rows, p.cols) != (first.rows, first.cols))
        {
            return Err(CoreError::InvalidParam {
                field: "rows*cols",
                value: format!("{}x{}", p.rows, p.cols),
                allowed: format!("the first member's grid, {}x{}", first.rows, first.cols),
            });
        }
        let threads = thread_count(threads)?;
        // A member too small for two bands gains nothing from the pool on its own.
        let banded = Engine::member(*first, threads)?.band_count() > 1;
        let across = params.len() >= threads || !banded;
        let bands_for = if across { 1 } else { threads };
        let members = params
            .iter()
            .map(|&p| {
                Ok(Member {
                    engine: Engine::member(p, bands_for)?,
                    step_count: 0,
                    gravity_enabled: true,
                    external_magnitude: 0.0,
                    diverged: None,
                })
            })
            .collect::<Result<Vec<_>, CoreError>>()?;
        Ok(Ensemble {
            pool: thread_pool(threads)?,
            threads,
            across,
            lanes: Lanes::chosen(params.len(), first.cols, threads),
            members,
        })
    }

    /// Runs the lane path with this instruction set, group width (8 or 16) and steps per
    /// pass, or the engines' (None), whatever `new` chose (tests: every path anywhere).
    #[cfg(test)]
    pub(crate) fn set_lanes(&mut self, lanes: Option<(Simd, usize, usize)>) {
        let cols = self.members[0].engine.params().cols;
        self.lanes = lanes.map(|(simd, width, depth)| {
            assert!(matches!(width, 8 | 16), "lane widths are 8 or 16");
            Lanes {
                depth,
                ..Lanes::new(simd, width, cols, self.threads)
            }
        });
    }

    /// "lanes" or "engines": how `step` runs the members.
    pub fn stepping(&self) -> &'static str {
        if self.lanes.is_some() {
            "lanes"
        } else {
            "engines"
        }
    }

    pub fn threads(&self) -> usize {
        self.threads
    }

    pub fn members(&self) -> &[Member] {
        &self.members
    }

    pub fn members_mut(&mut self) -> &mut [Member] {
        &mut self.members
    }

    /// Up to `n` steps of every member that has not diverged; returns the members this
    /// call froze.
    pub fn step(&mut self, n: u64) -> Vec<usize> {
        let members = &mut self.members;
        if let Some(lanes) = &self.lanes {
            return self.pool.install(|| lanes.step(members, n));
        }
        let froze: Vec<bool> = if self.across {
            self.pool
                .install(|| members.par_iter_mut().map(|m| m.advance(n)).collect())
        } else {
            self.pool
                .install(|| members.iter_mut().map(|m| m.advance(n)).collect())
        };
        froze
            .iter()
            .enumerate()
            .filter_map(|(i, &f)| f.then_some(i))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec2;

    fn params(k: usize) -> Params {
        Params {
            rows: 24,
            cols: 20,
            spring_coeff: 10.0 + k as f64,
            seed: k as u64,
            ..Params::default()
        }
    }

    /// A grid at rest with its top corners pinned.
    fn start(e: &mut Engine) {
        let (rows, cols) = (e.params().rows, e.params().cols);
        let pos: Vec<Vec2> = (0..rows * cols)
            .map(|i| Vec2::new((i % cols) as f32, -((i / cols) as f32)))
            .collect();
        e.set_state(&pos, &vec![Vec2::ZERO; pos.len()]).unwrap();
        let mut pins = vec![false; pos.len()];
        pins[0] = true;
        pins[cols - 1] = true;
        e.set_pinned(&pins).unwrap();
    }

    #[test]
    fn members_match_lone_engines_for_any_thread_count() {
        let ps: Vec<Params> = (0..5).map(params).collect();
        let mut lone: Vec<Engine> = ps
            .iter()
            .map(|&p| Engine::new(p, Some(1), None).unwrap())
            .collect();
        let controls = |k: usize, first_step| StepControls {
            first_step,
            gravity_enabled: k % 2 == 0,
            external_magnitude: 0.01 * k as f64,
        };
        for (k, e) in lone.iter_mut().enumerate() {
            start(e);
            e.step(37, controls(k, 0));
        }
        for threads in 1..=4 {
            let mut ens = Ensemble::new(&ps, Some(threads)).unwrap();
            for (k, m) in ens.members_mut().iter_mut().enumerate() {
                start(&mut m.engine);
                m.gravity_enabled = k % 2 == 0;
                m.external_magnitude = 0.01 * k as f64;
            }
            assert!(ens.step(30).is_empty());
            assert!(ens.step(7).is_empty());
            for (m, e) in ens.members().iter().zip(&lone) {
                assert_eq!(m.step_count, 37);
                assert_eq!(m.engine.positions(), e.positions(), "threads={threads}");
            }
        }
    }

    #[test]
    fn shapes_must_agree() {
        let mut ps = vec![params(0), params(1)];
        ps[1].rows += 1;
        assert!(Ensemble::new(&ps, Some(2)).is_err());
        assert!(Ensemble::new(&[], Some(2)).is_err());
    }
}
