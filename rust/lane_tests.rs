//! The ensemble's lane path against lone engines, bit for bit: members differing in
//! every constant, random force on for some only (one with a gain that rounds to zero),
//! pins, user forces (a zero one, one on a pinned point), velocity mode for some lanes,
//! step counts far apart, members diverging mid-pass and at a call's first step, group
//! widths 8 and 16 with partial groups, every instruction set this CPU has, 1-4 threads.

use glam::Vec2;

use crate::engine::{Engine, StepControls};
use crate::ensemble::Ensemble;
use crate::params::Params;
use crate::simd::Simd;

/// The lane variants this CPU runs, each at both widths (any width gives the same bits).
fn variants() -> Vec<(Simd, usize)> {
    let mut v = vec![(Simd::Baseline, 8), (Simd::Baseline, 16)];
    #[cfg(target_arch = "x86_64")]
    {
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            v.extend([(Simd::Avx2, 8), (Simd::Avx2, 16)]);
        }
        if is_x86_feature_detected!("avx512f")
            && is_x86_feature_detected!("avx512dq")
            && is_x86_feature_detected!("avx512vl")
        {
            v.extend([(Simd::Avx512, 8), (Simd::Avx512, 16)]);
        }
    }
    v
}

/// Member k's configuration: every constant varies; member 5 is far too stiff for its
/// dt and diverges after a few steps.
fn params(k: usize, rows: usize, cols: usize) -> Params {
    let mut p = Params {
        rows,
        cols,
        spring_coeff: 8.0 + 1.5 * (k % 5) as f64,
        damping_coeff: 0.01 + 0.01 * (k % 3) as f64,
        mass: 0.01 * (1 + k % 4) as f64,
        dt: [0.01, 0.005, 0.02][k % 3],
        rest_length: 1.0 - 0.05 * (k % 3) as f64,
        gravity: if k % 4 == 3 { 3.7 } else { 9.81 },
        seed: 7 * k as u64 + 1,
    };
    if k == 5 {
        p.spring_coeff = 1e7;
        p.dt = 0.05;
    }
    p
}

/// Gravity switch and random-force scale of member k (1e-45 N: on, with a gain that
/// rounds to zero in float32, so it still adds 0 * u as a lone engine does).
fn controls_of(k: usize) -> (bool, f64) {
    (k % 3 != 1, [0.0, 0.02, 0.0, 1e-45, 0.05, 0.0, 0.01][k % 7])
}

/// A lone engine driven as an ensemble drives its member.
struct Lone {
    e: Engine,
    count: u64,
    gravity: bool,
    ext: f64,
    diverged: Option<u64>,
}

impl Lone {
    fn step(&mut self, n: u64) -> bool {
        if self.diverged.is_some() {
            return false;
        }
        let c = StepControls {
            first_step: self.count,
            gravity_enabled: self.gravity,
            external_magnitude: self.ext,
        };
        let done = self.e.step(n, c);
        self.count += done;
        if done < n {
            self.diverged = Some(self.count);
        }
        done < n
    }
}

/// Member k's starting state: a sheared, jittered grid (never at rest), pins, forces,
/// and velocity mode for even k (explicit velocities), a positions pair for odd k.
/// Member 8's point 0 sits at f32::MAX: its very first step diverges.
fn start(k: usize, e: &mut Engine) {
    let (rows, cols) = (e.params().rows, e.params().cols);
    let n = rows * cols;
    let pos: Vec<Vec2> = (0..n)
        .map(|i| {
            let (r, c) = ((i / cols) as f32, (i % cols) as f32);
            let j = ((i * 7 + k * 3) % 11) as f32 * 0.01;
            Vec2::new(c * 1.02 + 0.1 * r + j, -r * 0.97 - j)
        })
        .collect();
    let mut pos = pos;
    if k == 8 {
        pos[0] = Vec2::new(f32::MAX, 0.0);
    }
    if k % 2 == 0 {
        let vel: Vec<Vec2> = (0..n)
            .map(|i| Vec2::new(0.3 * ((i + k) % 5) as f32 - 0.6, -0.2))
            .collect();
        e.set_state(&pos, &vel).unwrap();
    } else {
        let prev: Vec<Vec2> = pos.iter().map(|p| *p - Vec2::new(0.001, -0.002)).collect();
        e.set_positions_pair(&prev, &pos).unwrap();
    }
    let mut pins = vec![false; n];
    match k % 3 {
        0 => {
            pins[0] = true;
            pins[cols - 1] = true;
        }
        1 => pins[..cols].iter_mut().for_each(|p| *p = true),
        _ => {}
    }
    e.set_pinned(&pins).unwrap();
    // A force on a pinned point (the pin wins), a zero force, a plain one.
    let idx: Vec<usize> = [0, n / 2, n - 1]
        .into_iter()
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let f: Vec<Vec2> = idx
        .iter()
        .enumerate()
        .map(|(j, _)| match j {
            1 => Vec2::ZERO,
            _ => Vec2::new(0.01 * (k + 1) as f32, -0.02),
        })
        .collect();
    if k % 4 != 2 {
        e.set_forces(&idx, &f).unwrap();
    }
}

fn bits(p: &[Vec2]) -> Vec<(u32, u32)> {
    p.iter().map(|q| (q.x.to_bits(), q.y.to_bits())).collect()
}

/// The first point whose bits differ, if any (short failure messages).
fn first_difference(a: &[Vec2], b: &[Vec2]) -> Option<(usize, Vec2, Vec2)> {
    let (a, b) = (bits(a), bits(b));
    assert_eq!(a.len(), b.len());
    let i = (0..a.len()).find(|&i| a[i] != b[i])?;
    let v = |(x, y): (u32, u32)| Vec2::new(f32::from_bits(x), f32::from_bits(y));
    Some((i, v(a[i]), v(b[i])))
}

fn assert_same(ens: &Ensemble, lone: &[Lone], what: &str) {
    for (b, (m, l)) in ens.members().iter().zip(lone).enumerate() {
        let at = format!("{what}, member {b}");
        assert_eq!(m.step_count, l.count, "{at}: step count");
        assert_eq!(m.diverged, l.diverged, "{at}: diverged");
        let (pm, pl) = (m.engine.positions(), l.e.positions());
        assert_eq!(first_difference(pm, pl), None, "{at}: positions");
        let (qm, ql) = (m.engine.previous_positions(), l.e.previous_positions());
        assert_eq!(qm.is_some(), ql.is_some(), "{at}: velocity mode");
        if let (Some(qm), Some(ql)) = (qm, ql) {
            assert_eq!(first_difference(qm, ql), None, "{at}: previous positions");
        }
        let (vm, vl) = (m.engine.velocities().unwrap(), l.e.velocities().unwrap());
        assert_eq!(first_difference(&vm, &vl), None, "{at}: velocities");
    }
}

/// The same call sequence on the ensemble and on lone engines, compared after each.
fn drive(members: usize, rows: usize, cols: usize, threads: usize, lanes: (Simd, usize, usize)) {
    let ps: Vec<Params> = (0..members).map(|k| params(k, rows, cols)).collect();
    let mut ens = Ensemble::new(&ps, Some(threads)).unwrap();
    ens.set_lanes(Some(lanes));
    let mut lone: Vec<Lone> = ps
        .iter()
        .enumerate()
        .map(|(k, &p)| {
            let (gravity, ext) = controls_of(k);
            Lone {
                e: Engine::new(p, Some(1), None).unwrap(),
                count: 1000 * k as u64,
                gravity,
                ext,
                diverged: None,
            }
        })
        .collect();
    for (k, (m, l)) in ens.members_mut().iter_mut().zip(&mut lone).enumerate() {
        start(k, &mut m.engine);
        start(k, &mut l.e);
        (m.gravity_enabled, m.external_magnitude) = (l.gravity, l.ext);
        m.step_count = l.count;
    }
    let what = format!("{members}x{rows}x{cols}, {threads} threads, {lanes:?}");
    let step = |ens: &mut Ensemble, lone: &mut [Lone], n: u64, call: &str| {
        let froze = ens.step(n);
        let expected: Vec<usize> = (0..lone.len()).filter(|&b| lone[b].step(n)).collect();
        assert_eq!(froze, expected, "{what}, {call}: frozen members");
        assert_same(ens, lone, &format!("{what}, {call}"));
    };
    step(&mut ens, &mut lone, 37, "first call");
    step(&mut ens, &mut lone, 0, "no steps");
    // Member 2 back in velocity mode alone, member 3 repinned, member 0's random force on.
    if members > 2 {
        let e = &mut ens.members_mut()[2].engine;
        let pos = e.positions().to_vec();
        let vel = vec![Vec2::new(0.1, 0.05); pos.len()];
        e.set_state(&pos, &vel).unwrap();
        lone[2].e.set_state(&pos, &vel).unwrap();
    }
    if members > 3 {
        let pins: Vec<bool> = (0..rows * cols).map(|i| i % 5 == 1).collect();
        ens.members_mut()[3].engine.set_pinned(&pins).unwrap();
        lone[3].e.set_pinned(&pins).unwrap();
    }
    ens.members_mut()[0].external_magnitude = 0.03;
    lone[0].ext = 0.03;
    step(&mut ens, &mut lone, 1, "one step");
    step(&mut ens, &mut lone, 45, "last call");
    if members > 5 && rows * cols > 1 {
        assert!(lone[5].diverged.is_some(), "{what}: member 5 diverges");
    }
    if members > 8 && rows * cols > 1 {
        assert_eq!(
            lone[8].diverged,
            Some(8000),
            "{what}: member 8 at its first step"
        );
    }
}

#[test]
fn lane_groups_match_lone_engines_bit_for_bit() {
    for (simd, width) in variants() {
        for threads in 1..=4 {
            for depth in [1, 3, 32] {
                drive(11, 13, 11, threads, (simd, width, depth));
            }
        }
    }
}

#[test]
fn lane_groups_match_lone_engines_for_every_shape() {
    let shapes = [(1, 1), (1, 7), (6, 1), (2, 2), (3, 5), (40, 33)];
    for (simd, width) in variants() {
        for (rows, cols) in shapes {
            for depth in [1, 4] {
                drive(19, rows, cols, 2, (simd, width, depth));
            }
        }
    }
}

#[test]
fn a_group_of_one_member_and_a_full_group_match_too() {
    for (simd, width) in variants() {
        drive(1, 9, 8, 1, (simd, width, 5));
        drive(width, 9, 8, 3, (simd, width, 5));
    }
}

#[test]
fn small_members_take_the_lane_path_where_vectors_are_wide() {
    let ps: Vec<Params> = (0..256).map(|k| params(k % 5, 32, 32)).collect();
    let ens = Ensemble::new(&ps, Some(2)).unwrap();
    let wide = Simd::detect() != Simd::Baseline;
    assert_eq!(ens.stepping(), if wide { "lanes" } else { "engines" });
    // Wide grids stay with their engines, and so do too few members to feed every thread.
    let wide_grids: Vec<Params> = (0..64).map(|k| params(k % 5, 8, 128)).collect();
    assert_eq!(
        Ensemble::new(&wide_grids, Some(2)).unwrap().stepping(),
        "engines"
    );
    assert_eq!(
        Ensemble::new(&ps[..8], Some(2)).unwrap().stepping(),
        "engines"
    );
}
