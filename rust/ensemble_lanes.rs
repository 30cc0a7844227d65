//! The ensemble's lane path: members stepped L at a time by the lane kernel
//! (lane_step.rs, lane_pass.rs), one group of L members on one worker.
//!
//! The member engines stay the ensemble's state: a `step` call gathers each group into
//! the lane layout, steps it and writes every member back, so everything else
//! (set_state, pins, forces, read-outs, frozen members) is the engines' as before. The
//! copies cost two passes over the state per call, against n steps of work.
//!
//! Members need not be in lock step: step counts (hence random forces) are per lane,
//! velocity mode is a per-lane select (a pass that has any runs one step), and a lane
//! that diverges is written back as it was before its failing step and then runs dead
//! (zero constants and state, which stay exactly zero) while the others go on.

use std::collections::BTreeMap;

use glam::Vec2;

use crate::consts::StepConsts;
use crate::contract::MAX_STEPS_PER_PASS;
use crate::ensemble::Member;
use crate::lane_pass::{PassIn, PassOut, PassScratch, Planes, PlanesMut};
use crate::lane_step::{LaneConsts, LaneSpecial};
use crate::simd::Simd;

/// Working memory a group's pass may use: half a 512 KiB L2 cache (the rest holds the
/// rows streamed in and out).
const LANE_CACHE_BYTES: usize = 1 << 18;

/// Steps per pass of a group of `lanes` members of `cols` columns: the deepest whose
/// rings (three rows of positions and one of spring scales per level) fit the cache.
pub fn depth_for(cols: usize, lanes: usize) -> usize {
    let per_level = cols * lanes * (3 * 8 + 4);
    (LANE_CACHE_BYTES / per_level.max(1)).clamp(1, MAX_STEPS_PER_PASS)
}

/// One state of a whole group: x and y planes, [point][lane].
#[derive(Default)]
struct Buf {
    x: Vec<f32>,
    y: Vec<f32>,
}

impl Buf {
    fn resize(&mut self, n: usize) {
        self.x.resize(n, 0.0);
        self.y.resize(n, 0.0);
    }

    fn planes(&self) -> Planes<'_> {
        Planes {
            x: &self.x,
            y: &self.y,
        }
    }

    fn planes_mut(&mut self) -> PlanesMut<'_> {
        PlanesMut {
            x: &mut self.x,
            y: &mut self.y,
        }
    }

    fn load<const L: usize>(&mut self, l: usize, points: &[Vec2]) {
        for (i, p) in points.iter().enumerate() {
            self.x[i * L + l] = p.x;
            self.y[i * L + l] = p.y;
        }
    }

    fn zero<const L: usize>(&mut self, l: usize) {
        for i in (l..self.x.len()).step_by(L) {
            self.x[i] = 0.0;
            self.y[i] = 0.0;
        }
    }

    fn unload<const L: usize>(&self, l: usize, points: &mut [Vec2]) {
        for (i, p) in points.iter_mut().enumerate() {
            *p = Vec2::new(self.x[i * L + l], self.y[i * L + l]);
        }
    }
}

/// One worker's memory for the groups it steps (kept between calls).
#[derive(Default)]
pub struct GroupScratch {
    prev: Buf,
    cur: Buf,
    next: Buf,
    next_prev: Buf,
    /// A shorter pass's output, to write back a lane as it was before its failing step.
    redo_prev: Buf,
    redo_cur: Buf,
    pass: PassScratch,
}

/// Lane l's constants and random-force switch (None: dead).
fn lanes_of<const L: usize>(
    members: &[Member],
    live: &[bool; L],
) -> Vec<Option<(StepConsts, bool)>> {
    (0..L)
        .map(|l| {
            live[l].then(|| {
                let m = &members[l];
                let k = StepConsts::new(m.engine.params(), m.gravity_enabled, m.external_magnitude);
                (k, m.external_magnitude != 0.0)
            })
        })
        .collect()
}

/// Every point special in some live lane, with each lane's pin and force there.
fn specials_of<const L: usize>(members: &[Member], live: &[bool; L]) -> Vec<LaneSpecial<L>> {
    let mut by_index: BTreeMap<usize, LaneSpecial<L>> = BTreeMap::new();
    for (l, m) in members.iter().enumerate().filter(|&(l, _)| live[l]) {
        for s in m.engine.lane_input().3 {
            let e = by_index.entry(s.index).or_insert(LaneSpecial {
                index: s.index,
                pinned: [false; L],
                force: [None; L],
            });
            e.pinned[l] = s.pinned;
            e.force[l] = s.force;
        }
    }
    by_index.into_values().collect()
}

/// Steps the members of one group (at most L of them) up to `n` steps each, at most
/// `depth` per pass; returns the indices in `members` of those this call froze.
pub fn step_group<const L: usize>(
    simd: Simd,
    members: &mut [Member],
    n: u64,
    depth: usize,
    s: &mut GroupScratch,
) -> Vec<usize> {
    assert!(members.len() <= L, "a group holds at most L members");
    let mut live: [bool; L] =
        std::array::from_fn(|l| members.get(l).is_some_and(|m| m.diverged.is_none()));
    if n == 0 || !live.contains(&true) {
        return Vec::new();
    }
    let p = *members[0].engine.params();
    let (rows, cols) = (p.rows, p.cols);
    let size = p.points() * L;
    let GroupScratch {
        prev,
        cur,
        next,
        next_prev,
        redo_prev,
        redo_cur,
        pass,
    } = s;
    for b in [&mut *prev, &mut *cur, &mut *next, &mut *next_prev] {
        b.resize(size);
    }
    let mut vel = [false; L];
    for l in 0..L {
        if live[l] {
            let (c, q, v, _) = members[l].engine.lane_input();
            cur.load::<L>(l, c);
            prev.load::<L>(l, q);
            vel[l] = v;
        } else {
            cur.zero::<L>(l);
            prev.zero::<L>(l);
        }
    }
    let base: [u64; L] = std::array::from_fn(|l| members.get(l).map_or(0, |m| m.step_count));
    let mut k = LaneConsts::<L>::new(rows, cols, &lanes_of(members, &live));
    let mut specials = specials_of(members, &live);
    let mut froze = Vec::new();
    let mut done = 0u64;
    while done < n && live.contains(&true) {
        let velocity = (0..L).any(|l| live[l] && vel[l]);
        let d = if velocity {
            1
        } else {
            (depth as u64).min(n - done) as usize
        };
        let inp = PassIn {
            k: &k,
            first_steps: std::array::from_fn(|l| base[l] + done),
            depth: d,
            vel,
            prev: prev.planes(),
            cur: cur.planes(),
            specials: &specials,
        };
        let out = PassOut {
            cur: next.planes_mut(),
            prev: (d > 1).then(|| next_prev.planes_mut()),
        };
        let ext = k.any_ext();
        let bad = simd.lane_pass::<L>(ext, velocity, inp, out, pass);
        let dying: Vec<usize> = (0..L)
            .filter(|&l| live[l] && bad[l] != usize::MAX)
            .collect();
        for &l in &dying {
            // Steps bad - 1 of this pass were fine: the member ends there.
            let fine = bad[l] - 1;
            let m = &mut members[l];
            if fine > 0 {
                redo_prev.resize(size);
                redo_cur.resize(size);
                let out = PassOut {
                    cur: redo_cur.planes_mut(),
                    prev: (fine > 1).then(|| redo_prev.planes_mut()),
                };
                let again =
                    simd.lane_pass::<L>(ext, velocity, PassIn { depth: fine, ..inp }, out, pass);
                debug_assert_eq!(
                    again[l],
                    usize::MAX,
                    "a pass is a pure function of its input"
                );
                let (mp, mc) = m.engine.positions_pair_mut();
                if fine > 1 { &*redo_prev } else { &*cur }.unload::<L>(l, mp);
                redo_cur.unload::<L>(l, mc);
            } else if done > 0 {
                let (mp, mc) = m.engine.positions_pair_mut();
                prev.unload::<L>(l, mp);
                cur.unload::<L>(l, mc);
            } // else: the engine still holds the state before the failing step
            m.step_count = base[l] + done + fine as u64;
            m.diverged = Some(m.step_count);
            live[l] = false;
            froze.push(l);
        }
        if !dying.is_empty() {
            k = LaneConsts::new(rows, cols, &lanes_of(members, &live));
            specials = specials_of(members, &live);
            for &l in &dying {
                next.zero::<L>(l);
                if d > 1 {
                    next_prev.zero::<L>(l);
                }
            }
        }
        if d == 1 {
            std::mem::swap(prev, cur);
        } else {
            std::mem::swap(prev, next_prev);
        }
        std::mem::swap(cur, next);
        vel = [false; L];
        done += d as u64;
    }
    for l in (0..L).filter(|&l| live[l]) {
        let m = &mut members[l];
        let (mp, mc) = m.engine.positions_pair_mut();
        prev.unload::<L>(l, mp);
        cur.unload::<L>(l, mc);
        m.step_count = base[l] + n;
    }
    froze.sort_unstable();
    froze
}
