//! `band`'s vectorised rows against the plain per-point formula (`point`, `contact`
//! and `tears` for every point, in order): the same bits for every family, grid
//! shape and variant.

use super::point::{point, tears};
use super::*;
use crate::extras::{Circle, Extras};
use crate::params::Params;

fn noise(seed: &mut u64) -> f32 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*seed >> 40) as f32) / 16_777_216.0 - 0.5
}

fn reference<const EXT: bool, const VEL: bool>(inp: &ExtendedInput<'_>) -> (Vec<Vec2>, Vec<u8>) {
    let (rows, cols) = (inp.k.rows, inp.k.cols);
    let mut out = Vec::new();
    let mut bits = Vec::new();
    for i in 0..rows * cols {
        let (r, c) = (i / cols, i % cols);
        let s = inp.specials.iter().find(|s| s.index == i);
        out.push(match s {
            Some(s) if s.pinned => inp.cur[i],
            Some(s) => point::<EXT, VEL>(inp, r, c, s.force),
            None => point::<EXT, VEL>(inp, r, c, None),
        });
        if inp.f.tear {
            bits.push(tears(inp, r, c));
        }
    }
    (out, bits)
}

fn check<const EXT: bool, const VEL: bool>(inp: ExtendedInput<'_>) {
    let n = inp.k.rows * inp.k.cols;
    let (want, want_bits) = reference::<EXT, VEL>(&inp);
    let mut out = vec![Vec2::ZERO; n];
    let mut bits = vec![0; if inp.f.tear { n } else { 0 }];
    band::<EXT, VEL>(inp, 0, inp.k.rows, &mut out, &mut bits);
    let b = |v: &[Vec2]| {
        v.iter()
            .map(|p| (p.x.to_bits(), p.y.to_bits()))
            .collect::<Vec<_>>()
    };
    let what = format!(
        "{}x{} {:?} ext={EXT} vel={VEL}",
        inp.k.rows, inp.k.cols, inp.f
    );
    assert_eq!(b(&out), b(&want), "{what}");
    assert_eq!(bits, want_bits, "{what}");
}

#[test]
fn vectorised_rows_match_the_per_point_formula() {
    let mut seed = 7u64;
    for (rows, cols) in [
        (1, 1),
        (1, 9),
        (9, 1),
        (2, 2),
        (3, 5),
        (5, 3),
        (4, 6),
        (6, 7),
        (17, 29),
    ] {
        let p = Params {
            rows,
            cols,
            seed: 3,
            ..Params::default()
        };
        let cur: Vec<Vec2> = (0..rows * cols)
            .map(|i| {
                let (r, c) = ((i / cols) as f32, (i % cols) as f32);
                Vec2::new(
                    c * 1.02 + noise(&mut seed) * 0.3,
                    -r + noise(&mut seed) * 0.3,
                )
            })
            .collect();
        let prev: Vec<Vec2> = cur
            .iter()
            .map(|q| *q + Vec2::new(noise(&mut seed), noise(&mut seed)) * 0.05)
            .collect();
        // Random broken bits, only on springs that exist.
        let broken: Vec<u8> = (0..rows * cols)
            .map(|i| (noise(&mut seed) * 256.0) as u8 & possible(rows, cols, i, true, true))
            .collect();
        let specials = crate::special::specials(
            &(0..rows * cols).map(|i| i % 7 == 3).collect::<Vec<_>>(),
            &[
                (rows * cols / 2, (0.3, -0.2)),
                (rows * cols - 1, (-0.1, 0.4)),
            ],
        );
        let x = Extras {
            shear_coeff: 4.0,
            bend_coeff: 1.5,
            tear_strain: Some(0.01),
            wind: (2.0, -1.0),
            wind_drag: 0.02,
            floor: Some(-(rows as f64) * 0.6),
            circles: vec![
                Circle {
                    x: cols as f64 / 2.0,
                    y: -(rows as f64) / 2.0,
                    radius: 1.5,
                },
                Circle {
                    x: 1.0,
                    y: -1.0,
                    radius: 0.7,
                },
            ],
            friction: 0.3,
        };
        let k = StepConsts::new(&p, true, 0.02);
        let xc = ExtraConsts::new(&p, &x, true);
        for mask in 0..16u8 {
            let f = Features {
                shear: mask & 1 != 0,
                bend: mask & 2 != 0,
                tear: mask & 4 != 0,
                obstacles: mask & 8 != 0,
            };
            let inp = ExtendedInput {
                k: &k,
                x: &xc,
                f,
                step: 11,
                prev: &prev,
                cur: &cur,
                broken: if f.tear { &broken } else { &[] },
                specials: &specials,
            };
            check::<false, false>(inp);
            check::<true, false>(inp);
            check::<false, true>(inp);
            check::<true, true>(inp);
        }
    }
}
