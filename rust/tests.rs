//! Physics invariants of the engine (no Python needed).

use glam::Vec2;

use crate::engine::{Engine, StepControls};
use crate::params::Params;
use crate::step::{spring_force, StepConsts};

fn controls(gravity: bool) -> StepControls {
    StepControls {
        first_step: 0,
        gravity_enabled: gravity,
        external_magnitude: 0.0,
    }
}

fn grid(rows: usize, cols: usize, threads: usize) -> Engine {
    let p = Params {
        rows,
        cols,
        ..Params::default()
    };
    Engine::with_rest_grid(p, 1.0, Some(threads)).unwrap()
}

#[test]
fn grid_at_rest_without_gravity_stays_exactly_at_rest() {
    let mut e = grid(13, 17, 3);
    let start = e.positions().to_vec();
    assert_eq!(e.step(500, controls(false)), 500);
    assert_eq!(e.positions(), &start[..]);
    assert!(e.velocities().iter().all(|v| *v == Vec2::ZERO));
}

#[test]
fn spring_force_is_equal_and_opposite_on_its_two_ends() {
    let k = StepConsts::new(&Params::default(), 0, 0.0);
    let pairs = [
        (Vec2::new(0.0, 0.0), Vec2::new(1.7, -0.3)),
        (Vec2::new(3.1, 2.0), Vec2::new(2.2, 2.5)),
        (Vec2::new(-1.0, 4.0), Vec2::new(-1.0, 3.25)),
        (Vec2::new(0.1, 0.2), Vec2::new(0.1 + 1e-3, 0.2)),
    ];
    for (p, q) in pairs {
        let (ax, ay) = spring_force(&k, p, q);
        let (bx, by) = spring_force(&k, q, p);
        assert_eq!((ax, ay), (-bx, -by), "spring {p} - {q}");
        // Stretched springs pull the ends together, compressed ones push apart.
        let stretch = (q - p).length() - k.rest_length;
        assert!(ax * (q.x - p.x) * stretch >= 0.0);
    }
}

#[test]
fn zero_length_spring_gives_no_force_and_no_nan() {
    let k = StepConsts::new(&Params::default(), 0, 0.0);
    let p = Vec2::new(2.5, -1.5);
    assert_eq!(spring_force(&k, p, p), (0.0, 0.0));
    // Two points on top of each other, stepped: everything stays finite.
    let params = Params {
        rows: 1,
        cols: 2,
        ..Params::default()
    };
    let mut e = Engine::new(params, Some(1)).unwrap();
    e.set_state(&[p, p], &[Vec2::ZERO; 2]).unwrap();
    assert_eq!(e.step(10, controls(true)), 10);
    assert!(e.positions().iter().all(|q| q.is_finite()));
    assert_eq!(e.positions()[0], e.positions()[1]);
}

#[test]
fn pinned_points_never_move() {
    let mut e = grid(9, 11, 2);
    let mut pins = vec![false; 99];
    for i in [0, 10, 44, 98] {
        pins[i] = true;
    }
    e.set_pinned(&pins).unwrap();
    e.set_forces(&[44, 50], &[Vec2::new(5.0, 5.0), Vec2::new(-3.0, 1.0)])
        .unwrap();
    let start = e.positions().to_vec();
    let c = StepControls {
        first_step: 0,
        gravity_enabled: true,
        external_magnitude: 0.5,
    };
    for _ in 0..20 {
        assert_eq!(e.step(25, c), 25);
        for i in [0, 10, 44, 98] {
            assert_eq!(e.positions()[i], start[i]);
            assert_eq!(e.velocities()[i], Vec2::ZERO);
        }
    }
    assert_ne!(e.positions()[50], start[50]);
}

#[test]
fn results_are_identical_for_every_thread_count() {
    let run = |threads| {
        let mut e = grid(37, 29, threads);
        e.set_forces(&[100], &[Vec2::new(0.2, 0.1)]).unwrap();
        let c = StepControls {
            first_step: 0,
            gravity_enabled: true,
            external_magnitude: 0.01,
        };
        e.step(300, c);
        e.positions().to_vec()
    };
    let one = run(1);
    for t in [2, 3, 5, 8, 64] {
        assert_eq!(run(t), one, "threads = {t}");
    }
}

#[test]
fn a_divergent_step_is_not_committed() {
    let params = Params {
        rows: 4,
        cols: 4,
        spring_coeff: 1e9,
        dt: 1.0,
        ..Params::default()
    };
    let mut e = Engine::with_rest_grid(params, 1.0, Some(2)).unwrap();
    e.set_pinned(&[true; 16].map(|_| false)).unwrap();
    let mut pos = e.positions().to_vec();
    pos[5].x += 0.5;
    e.set_state(&pos, &[Vec2::ZERO; 16]).unwrap();
    let done = e.step(1000, controls(true));
    assert!(done < 1000);
    assert!(e.positions().iter().all(|p| p.is_finite()));
}

#[test]
fn bad_parameters_name_the_field() {
    let p = Params {
        mass: 0.0,
        ..Params::default()
    };
    let err = Engine::new(p, None).err().unwrap();
    assert!(err.to_string().contains("mass"));
    assert!(Engine::new(Params::default(), Some(0)).is_err());
}
