//! Physics invariants and the step contract (no Python needed).
//!
//! `reference_step` is the contract written the plain way: every point with
//! `step::point`, all four springs evaluated from the point itself, one step per pass,
//! one thread. The engine (shared springs, bands, temporal blocking, SIMD) must give
//! the same bits for every thread count, band cut and blocking depth.

use glam::Vec2;

use crate::consts::StepConsts;
use crate::engine::{Engine, StepControls, MAX_DEPTH};
use crate::params::Params;
use crate::step::{self, spring_scale, Row};

fn controls(gravity: bool, external: f64) -> StepControls {
    StepControls {
        first_step: 0,
        gravity_enabled: gravity,
        external_magnitude: external,
    }
}

fn params(rows: usize, cols: usize) -> Params {
    Params {
        rows,
        cols,
        ..Params::default()
    }
}

fn grid(p: Params, threads: usize, depth: usize) -> Engine {
    Engine::with_rest_grid(p, 1.0, Some(threads), Some(depth)).unwrap()
}

fn bits(points: &[Vec2]) -> Vec<(u32, u32)> {
    points
        .iter()
        .map(|p| (p.x.to_bits(), p.y.to_bits()))
        .collect()
}

/// The contract, point by point: (prev, cur) -> next, or None if a point or its velocity
/// is non-finite.
struct Reference {
    p: Params,
    prev: Vec<Vec2>,
    cur: Vec<Vec2>,
    pinned: Vec<bool>,
    forces: Vec<Option<(f32, f32)>>,
}

impl Reference {
    fn rest(p: Params) -> Self {
        let cur: Vec<Vec2> = (0..p.points())
            .map(|i| Vec2::new((i % p.cols) as f32, -((i / p.cols) as f32)))
            .collect();
        Reference {
            p,
            prev: cur.clone(),
            cur,
            pinned: vec![false; p.points()],
            forces: vec![None; p.points()],
        }
    }

    fn step(&mut self, step: u64, c: StepControls) -> bool {
        let k = StepConsts::new(&self.p, c.gravity_enabled, c.external_magnitude);
        let (rows, cols) = (self.p.rows, self.p.cols);
        let xs: Vec<f32> = self.cur.iter().map(|q| q.x).collect();
        let ys: Vec<f32> = self.cur.iter().map(|q| q.y).collect();
        let row = |r: usize| Row {
            x: &xs[r * cols..(r + 1) * cols],
            y: &ys[r * cols..(r + 1) * cols],
        };
        let mut next = self.cur.clone();
        for r in 0..rows {
            for col in 0..cols {
                let i = r * cols + col;
                if self.pinned[i] {
                    continue;
                }
                let d = (
                    self.cur[i].x - self.prev[i].x,
                    self.cur[i].y - self.prev[i].y,
                );
                let up = (r > 0).then(|| row(r - 1));
                let down = (r + 1 < rows).then(|| row(r + 1));
                let (x, y) = if c.external_magnitude != 0.0 {
                    step::point::<true>(&k, step, r, col, up, row(r), down, d, self.forces[i])
                } else {
                    step::point::<false>(&k, step, r, col, up, row(r), down, d, self.forces[i])
                };
                next[i] = Vec2::new(x, y);
            }
        }
        // A diverging step: a non-finite position, or a velocity (p_t - p_{t-1}) / dt
        // that overflows (by the division itself, not the engines' threshold).
        let dt = self.p.dt as f32;
        let finite = next.iter().zip(&self.cur).all(|(n, c)| {
            let v = (*n - *c) / dt;
            n.is_finite() && v.is_finite()
        });
        if !finite {
            return false;
        }
        self.prev = std::mem::replace(&mut self.cur, next);
        true
    }
}

#[test]
fn grid_at_rest_without_gravity_stays_exactly_at_rest() {
    for depth in [1, 4] {
        let mut e = grid(params(13, 17), 3, depth);
        let start = e.positions().to_vec();
        assert_eq!(e.step(500, controls(false, 0.0)), 500);
        assert_eq!(e.positions(), &start[..]);
        assert!(e.velocities().unwrap().iter().all(|v| *v == Vec2::ZERO));
    }
}

#[test]
fn a_spring_has_the_same_scale_seen_from_either_end() {
    let k = StepConsts::new(&Params::default(), true, 0.0);
    let pairs = [
        (Vec2::new(0.0, 0.0), Vec2::new(1.7, -0.3)),
        (Vec2::new(3.1, 2.0), Vec2::new(2.2, 2.5)),
        (Vec2::new(-1.0, 4.0), Vec2::new(-1.0, 3.25)),
        (Vec2::new(0.1, 0.2), Vec2::new(0.1 + 1e-3, 0.2)),
    ];
    for (p, q) in pairs {
        let a = spring_scale(&k, q.x - p.x, q.y - p.y);
        let b = spring_scale(&k, p.x - q.x, p.y - q.y);
        assert_eq!(a.to_bits(), b.to_bits(), "spring {p} - {q}");
        // The pulls on the two ends are exactly opposite.
        let on_p = step::pull(a, q.x, q.y, p.x, p.y, (0.0, 0.0));
        let on_q = step::pull(b, p.x, p.y, q.x, q.y, (0.0, 0.0));
        assert_eq!(on_p, (-on_q.0, -on_q.1));
        // Stretched springs pull the ends together, compressed ones push them apart.
        let stretch = (q - p).length() - k.rest_length;
        assert!(a * stretch >= 0.0);
    }
}

#[test]
fn the_inverse_length_is_within_two_ulp() {
    let mut x = 1e-20f32;
    while x < 1e20 {
        let y = step::inv_length(x) as f64;
        let exact = 1.0 / (x as f64).sqrt();
        let ulp = (exact as f32).to_bits().abs_diff((y as f32).to_bits());
        assert!(ulp <= 2, "1/sqrt({x}) = {y}, exact {exact}");
        x *= 1.013;
    }
    assert_eq!(step::inv_length(1.0), 1.0);
    assert_eq!(step::inv_length(4.0), 0.5);
}

#[test]
fn zero_length_spring_gives_no_force_and_no_nan() {
    let k = StepConsts::new(&Params::default(), true, 0.0);
    assert_eq!(spring_scale(&k, 0.0, 0.0), 0.0);
    assert_eq!(spring_scale(&k, 1e-16, 0.0), 0.0);
    let p = Vec2::new(2.5, -1.5);
    let mut e = Engine::new(params(1, 2), Some(1), None).unwrap();
    e.set_state(&[p, p], &[Vec2::ZERO; 2]).unwrap();
    assert_eq!(e.step(10, controls(true, 0.0)), 10);
    assert!(e.positions().iter().all(|q| q.is_finite()));
    assert_eq!(e.positions()[0], e.positions()[1]);
}

#[test]
fn pinned_points_never_move() {
    let mut e = grid(params(9, 11), 2, 3);
    let mut pins = vec![false; 99];
    for i in [0, 10, 44, 98] {
        pins[i] = true;
    }
    e.set_pinned(&pins).unwrap();
    e.set_forces(&[44, 50], &[Vec2::new(5.0, 5.0), Vec2::new(-3.0, 1.0)])
        .unwrap();
    let start = e.positions().to_vec();
    for _ in 0..20 {
        assert_eq!(e.step(25, controls(true, 0.5)), 25);
        for i in [0, 10, 44, 98] {
            assert_eq!(e.positions()[i], start[i]);
            assert_eq!(e.velocities().unwrap()[i], Vec2::ZERO);
        }
    }
    assert_ne!(e.positions()[50], start[50]);
}

/// Pins on whole rows, user forces on band borders, the random force, gravity.
fn busy(p: Params, e: &mut Engine, r: &mut Reference) {
    let n = p.points();
    let mut pins = vec![false; n];
    pins[..p.cols].iter_mut().for_each(|q| *q = true); // the top row
    pins[n - 1] = true;
    if p.rows > 6 {
        pins[5 * p.cols..6 * p.cols]
            .iter_mut()
            .for_each(|q| *q = true);
    }
    let forced: Vec<usize> = [n / 2, p.cols * (p.rows / 3), n - 2, 1]
        .into_iter()
        .filter(|&i| i < n && !pins[i])
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let f: Vec<Vec2> = forced
        .iter()
        .map(|&i| Vec2::new(0.01 * i as f32, -0.02))
        .collect();
    e.set_pinned(&pins).unwrap();
    e.set_forces(&forced, &f).unwrap();
    r.pinned = pins;
    for (&i, v) in forced.iter().zip(&f) {
        r.forces[i] = Some((v.x, v.y));
    }
}

#[test]
fn the_engine_matches_the_contract_for_every_shape_thread_count_and_depth() {
    let shapes = [(1, 1), (1, 9), (9, 1), (2, 2), (3, 5), (37, 29), (64, 64)];
    for (rows, cols) in shapes {
        let p = Params {
            seed: 7,
            ..params(rows, cols)
        };
        let mut reference = Reference::rest(p);
        let mut dummy = grid(p, 1, 1);
        busy(p, &mut dummy, &mut reference);
        let c = controls(true, 0.02);
        let steps = 60;
        for s in 0..steps {
            assert!(reference.step(s, c));
        }
        for threads in [1, 2, 3, 5, 8, 64] {
            for depth in (1..=8).chain([13, MAX_DEPTH]) {
                let mut e = grid(p, threads, depth);
                e.set_min_band_rows(1);
                let mut unused = Reference::rest(p);
                busy(p, &mut e, &mut unused);
                // Uneven calls, so passes start at every offset.
                let mut done = 0;
                for n in [1, 7, 2, 50] {
                    done += e.step(
                        n,
                        StepControls {
                            first_step: done,
                            ..c
                        },
                    );
                }
                assert_eq!(done, steps);
                assert_eq!(
                    bits(e.positions()),
                    bits(&reference.cur),
                    "{rows}x{cols}, {threads} threads, depth {depth}"
                );
                assert_eq!(bits(e.previous_positions().unwrap()), bits(&reference.prev));
            }
        }
    }
}

#[test]
fn results_are_identical_for_threads_1_to_64_and_depths_1_to_8() {
    let p = Params {
        seed: 3,
        ..params(97, 61)
    };
    let run = |threads: usize, depth: usize| {
        let mut e = grid(p, threads, depth);
        e.set_min_band_rows(1);
        e.set_forces(&[100, 3000], &[Vec2::new(0.2, 0.1), Vec2::new(-0.1, 0.0)])
            .unwrap();
        assert_eq!(e.step(203, controls(true, 0.01)), 203);
        bits(e.positions())
    };
    let one = run(1, 1);
    for threads in 1..=64 {
        for depth in (1..=8).chain([16, 23, MAX_DEPTH]) {
            if threads % 7 == 1 || depth == 1 || threads == 2 {
                assert_eq!(run(threads, depth), one, "{threads} threads, depth {depth}");
            }
        }
    }
}

/// A grid that blows up after a known number of steps (far too stiff for its dt).
fn unstable() -> Params {
    Params {
        spring_coeff: 1e7,
        dt: 0.05,
        ..params(23, 19)
    }
}

#[test]
fn divergence_inside_a_fused_pass_stops_at_the_same_step_as_one_step_per_pass() {
    let reference = {
        let mut e = grid(unstable(), 1, 1);
        let done = e.step(10_000, controls(true, 0.0));
        assert!(done > 3 && done < 10_000, "diverges after {done} steps");
        (
            done,
            bits(e.positions()),
            bits(e.previous_positions().unwrap()),
        )
    };
    for depth in (2..=8).chain([17, MAX_DEPTH]) {
        for threads in [1, 2, 3] {
            let mut e = grid(unstable(), threads, depth);
            e.set_min_band_rows(1);
            let done = e.step(10_000, controls(true, 0.0));
            assert_eq!(done, reference.0, "depth {depth}, {threads} threads");
            assert_eq!(bits(e.positions()), reference.1);
            assert_eq!(bits(e.previous_positions().unwrap()), reference.2);
            assert!(e.positions().iter().all(|q| q.is_finite()));
            // The diverging step is not committed: asking again completes nothing.
            assert_eq!(
                e.step(
                    5,
                    StepControls {
                        first_step: done,
                        ..controls(true, 0.0)
                    }
                ),
                0
            );
        }
    }
}

#[test]
fn a_state_set_with_velocities_takes_them_in_the_first_step() {
    let p = params(3, 4);
    let mut e = grid(p, 2, 4);
    let pos = e.positions().to_vec();
    let vel = vec![Vec2::new(0.5, -0.25); 12];
    e.set_state(&pos, &vel).unwrap();
    assert_eq!(e.velocities().unwrap(), vel);
    assert!(e.previous_positions().is_none());
    e.step(1, controls(false, 0.0));
    // Moving rigidly, no spring stretches: only the damper acts on d = v dt.
    let k = StepConsts::new(&p, false, 0.0);
    let d = 0.5 * k.dt;
    let expected = pos[5].x + (d + k.neg_damp_gain * d);
    assert_eq!(e.positions()[5].x, expected);
}

#[test]
fn a_pair_of_positions_continues_exactly() {
    let p = Params {
        seed: 5,
        ..params(8, 9)
    };
    let mut a = grid(p, 2, 4);
    a.step(17, controls(true, 0.1));
    let (prev, cur) = (
        a.previous_positions().unwrap().to_vec(),
        a.positions().to_vec(),
    );
    let mut b = grid(p, 1, 3);
    b.set_positions_pair(&prev, &cur).unwrap();
    let c = StepControls {
        first_step: 17,
        ..controls(true, 0.1)
    };
    a.step(40, c);
    b.step(40, c);
    assert_eq!(bits(a.positions()), bits(b.positions()));
}

#[test]
fn duplicate_force_indices_are_refused() {
    let mut e = grid(params(3, 3), 1, 1);
    let err = e.set_forces(&[4, 4], &[Vec2::ONE, Vec2::ONE]).unwrap_err();
    assert!(err.to_string().contains("more than once"));
}

#[test]
fn bad_parameters_name_the_field() {
    let p = Params {
        mass: 0.0,
        ..Params::default()
    };
    let err = Engine::new(p, None, None).err().unwrap();
    assert!(err.to_string().contains("mass"));
    assert!(Engine::new(Params::default(), Some(0), None).is_err());
    let err = Engine::new(Params::default(), None, Some(MAX_DEPTH + 1))
        .err()
        .unwrap();
    assert!(err.to_string().contains("steps_per_pass"));
}

// --- the extended path (extras.rs, extended.rs) ----------------------------------------

use crate::extras::{Circle, Extras};

fn with_extras(p: Params, threads: usize, x: Extras) -> Engine {
    let mut e = grid(p, threads, 1);
    e.set_min_band_rows(1);
    e.set_extras(x).unwrap();
    e
}

#[test]
fn the_extended_path_with_nothing_in_reach_is_the_specification() {
    // A floor far below puts the engine on the extended path; nothing else changes.
    let p = Params {
        seed: 4,
        ..params(17, 13)
    };
    let mut fast = grid(p, 2, 4);
    let far = Extras {
        floor: Some(-1e6),
        ..Extras::default()
    };
    let mut slow = with_extras(p, 3, far);
    assert_eq!(slow.steps_per_pass(), 1);
    let c = controls(true, 0.05);
    assert_eq!(fast.step(200, c), 200);
    assert_eq!(slow.step(200, c), 200);
    // Equal as numbers (a zero's sign may differ: the wind term is a fused add of 0).
    assert_eq!(fast.positions(), slow.positions());
}

#[test]
fn the_extended_path_is_identical_for_every_thread_count() {
    let p = Params {
        seed: 9,
        ..params(23, 19)
    };
    let x = Extras {
        shear_coeff: 4.0,
        bend_coeff: 1.0,
        tear_strain: Some(0.05),
        wind: (3.0, 0.5),
        wind_drag: 0.02,
        floor: Some(-14.0),
        circles: vec![Circle {
            x: 9.0,
            y: -9.0,
            radius: 3.0,
        }],
        friction: 0.4,
    };
    let run = |threads: usize| {
        let mut e = with_extras(p, threads, x.clone());
        let mut pins = vec![false; p.points()];
        pins[..p.cols].iter_mut().for_each(|q| *q = true);
        e.set_pinned(&pins).unwrap();
        e.set_forces(&[p.points() - 3], &[Vec2::new(0.0, -4.0)])
            .unwrap();
        assert_eq!(e.step(300, controls(true, 0.01)), 300);
        (bits(e.positions()), e.broken_springs().to_vec())
    };
    let one = run(1);
    assert!(one.1.iter().any(|&b| b != 0), "the pull tears something");
    for threads in [2, 3, 5, 8] {
        assert_eq!(run(threads), one, "{threads} threads");
    }
}

#[test]
fn a_symmetric_pull_tears_symmetric_springs() {
    let (rows, cols) = (8, 9);
    let p = params(rows, cols);
    let x = Extras {
        tear_strain: Some(0.3),
        shear_coeff: 2.0,
        ..Extras::default()
    };
    let mut e = with_extras(p, 2, x);
    let mut pins = vec![false; p.points()];
    pins[..cols].iter_mut().for_each(|q| *q = true);
    e.set_pinned(&pins).unwrap();
    // Pull the middle of the bottom row straight down: mirror-symmetric about column 4.
    e.set_forces(&[(rows - 1) * cols + cols / 2], &[Vec2::new(0.0, -40.0)])
        .unwrap();
    assert_eq!(e.step(400, controls(false, 0.0)), 400);
    let broken = e.broken_springs();
    assert!(broken.iter().any(|&b| b != 0));
    // Mirror c -> cols-1-c swaps RIGHT bits to the left neighbour and DOWN_LEFT/RIGHT.
    use crate::extended::{DOWN, DOWN_LEFT, DOWN_RIGHT, RIGHT};
    let has = |r: usize, c: usize, bit: u8| broken[r * cols + c] & bit != 0;
    for r in 0..rows {
        for c in 0..cols {
            let m = cols - 1 - c;
            assert_eq!(has(r, c, DOWN), has(r, m, DOWN), "down at ({r},{c})");
            if c + 1 < cols {
                assert_eq!(has(r, c, RIGHT), has(r, m - 1, RIGHT), "right at ({r},{c})");
            }
            if r + 1 < rows && c + 1 < cols {
                assert_eq!(
                    has(r, c, DOWN_RIGHT),
                    has(r, m, DOWN_LEFT),
                    "diag at ({r},{c})"
                );
            }
        }
    }
}

#[test]
fn a_cloth_dropped_on_a_circle_never_enters_it() {
    let p = params(12, 20);
    let circle = Circle {
        x: 9.5,
        y: -16.0,
        radius: 4.0,
    };
    let x = Extras {
        circles: vec![circle],
        friction: 0.3,
        ..Extras::default()
    };
    let mut e = with_extras(p, 2, x);
    e.set_pinned(&vec![false; p.points()]).unwrap();
    let r = circle.radius as f32;
    let mut touched = false;
    for _ in 0..600 {
        assert_eq!(e.step(1, controls(true, 0.0)), 1);
        for q in e.positions() {
            let d = ((q.x - circle.x as f32).powi(2) + (q.y - circle.y as f32).powi(2)).sqrt();
            assert!(d >= r * (1.0 - 1e-6), "a point at {q} is inside");
            touched |= d < r * 1.01;
        }
    }
    assert!(touched, "the cloth reached the circle");
}

#[test]
fn bad_extras_name_the_field() {
    let mut e = grid(params(3, 3), 1, 1);
    for (x, field) in [
        (
            Extras {
                shear_coeff: -1.0,
                ..Extras::default()
            },
            "shear_coeff",
        ),
        (
            Extras {
                tear_strain: Some(0.0),
                ..Extras::default()
            },
            "tear_strain",
        ),
        (
            Extras {
                friction: 1.5,
                ..Extras::default()
            },
            "friction",
        ),
        (
            Extras {
                circles: vec![Circle {
                    x: 0.0,
                    y: 0.0,
                    radius: 0.0,
                }],
                ..Extras::default()
            },
            "circles",
        ),
    ] {
        let err = e.set_extras(x).unwrap_err();
        assert!(err.to_string().contains(field), "{err}");
    }
}

#[test]
fn extra_constants_are_named_in_their_fields_order() {
    use crate::consts::ExtraConsts;
    use crate::extras::{Circle, Extras};
    let x = Extras {
        shear_coeff: 4.0,
        bend_coeff: 2.0,
        tear_strain: Some(0.3),
        wind: (2.0, -1.0),
        wind_drag: 0.01,
        floor: Some(-30.0),
        circles: vec![Circle {
            x: 1.0,
            y: -2.0,
            radius: 3.0,
        }],
        friction: 0.25,
    };
    let c = ExtraConsts::new(&params(4, 5), &x, true);
    let named = c.named();
    let values: Vec<f32> = named.iter().map(|&(_, v)| v).collect();
    let [t0, t1, t2] = c.tear_d2;
    assert_eq!(
        values,
        vec![
            c.shear_gain,
            c.neg_shear_gain_rest,
            c.bend_gain,
            c.neg_bend_gain_rest,
            t0,
            t1,
            t2,
            c.neg_drag_gain,
            c.wind_x,
            c.drift_y,
            c.floor,
            c.keep,
        ]
    );
    assert_eq!(named[0].0, "shear_gain");
    assert_eq!(named[11], ("keep", 0.75));
    assert_eq!(c.circles, vec![[1.0, -2.0, 3.0, 9.0]]);
}

#[test]
fn the_velocity_limit_is_the_least_step_whose_velocity_overflows() {
    for dt in [
        1e-6f32,
        1e-4,
        0.003,
        0.01,
        0.0123,
        0.5,
        0.999_999_9,
        1.0,
        f32::MIN_POSITIVE,
    ] {
        let t = crate::consts::velocity_limit(dt);
        if t.is_finite() {
            assert!((t / dt).is_infinite(), "dt={dt}: {t} / dt is finite");
            assert!(
                (t.next_down() / dt).is_finite(),
                "dt={dt}: below {t} overflows"
            );
        } else {
            assert!(
                (f32::MAX / dt).is_finite(),
                "dt={dt}: a finite step overflows"
            );
        }
    }
}

#[test]
fn a_step_whose_velocity_overflows_diverges() {
    // One free point pushed by a force: its positions stay finite (below 1e34 m) while
    // its velocity (p - p_prev) / dt passes float32's largest, 3.4e38 m/s, at dt = 1e-6 s.
    let p = Params {
        rows: 1,
        cols: 1,
        mass: 1e-20,
        dt: 1e-6,
        gravity: 0.0,
        damping_coeff: 0.0,
        ..Params::default()
    };
    let c = StepControls {
        first_step: 0,
        gravity_enabled: false,
        external_magnitude: 0.0,
    };
    let force = (1e24f32, 0.0f32);
    let mut e = Engine::new(p, Some(1), None).unwrap();
    e.set_forces(&[0], &[Vec2::new(force.0, force.1)]).unwrap();
    let start = e.positions().to_vec();
    e.set_positions_pair(&start, &start).unwrap();
    let mut reference = Reference::rest(p);
    reference.forces[0] = Some(force);
    let mut steps: u64 = 0;
    while steps < 100 && reference.step(steps, c) {
        steps += 1;
    }
    assert!(
        (1..100).contains(&steps),
        "the reference diverged at step {steps}"
    );
    assert_eq!(e.step(100, c), steps, "the engine diverged at another step");
    assert_eq!(e.positions(), &reference.cur[..]);
    assert!(e.positions().iter().all(|q| q.x.abs() < 1e34));
    let v = e.velocities().unwrap();
    assert!(
        v.iter().all(|q| q.is_finite()),
        "the kept state has infinite velocities"
    );
}

#[test]
fn rows_of_the_state_pair_read_and_write_only_those_rows() {
    let mut e = Engine::with_rest_grid(params(6, 5), 1.0, Some(1), None).unwrap();
    // Right after a state is set there are velocities, not a pair.
    assert!(e.rows_pair(0, 1).is_err());
    e.step(3, controls(true, 0.0));
    let before: Vec<Vec2> = e.positions().to_vec();
    let (prev, cur) = e.rows_pair(2, 4).unwrap();
    assert_eq!((prev.len(), cur.len()), (10, 10));
    assert_eq!(bits(cur), bits(&before[10..20]));
    let marked = vec![Vec2::new(7.0, -7.0); 5];
    e.set_rows_pair(5, &marked, &marked).unwrap();
    assert_eq!(bits(&e.positions()[25..]), bits(&marked));
    assert_eq!(bits(&e.positions()[..25]), bits(&before[..25]));
    assert!(e.rows_pair(4, 7).is_err());
    assert!(e.set_rows_pair(6, &marked, &marked).is_err());
}
