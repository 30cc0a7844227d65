//! Native timing of an ensemble's paths: the lane kernel against one engine per member.
//!
//! `cargo bench --bench ensemble`; throughput is reported in point-steps per second.
//! `SOFTBODY_SIMD=baseline` runs the engines' path (the lane path needs wide vectors).

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use softbody::{Ensemble, Params};

/// (members, N): the sizes, B cloths of N x N.
const SIZES: [(usize, usize); 2] = [(256, 32), (64, 128)];
const STEPS: u64 = 32;

fn ensemble(c: &mut Criterion) {
    let mut group = c.benchmark_group("ensemble");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    for (members, n) in SIZES {
        group.throughput(Throughput::Elements((members * n * n) as u64 * STEPS));
        for threads in [1, 2] {
            let params: Vec<Params> = (0..members)
                .map(|k| Params {
                    rows: n,
                    cols: n,
                    seed: k as u64,
                    ..Params::default()
                })
                .collect();
            let mut ens = Ensemble::new(&params, Some(threads)).unwrap();
            for m in ens.members_mut() {
                let pos: Vec<_> = (0..n * n)
                    .map(|i| glam::Vec2::new((i % n) as f32, -((i / n) as f32)))
                    .collect();
                m.engine.set_positions_pair(&pos, &pos).unwrap();
                let mut pins = vec![false; n * n];
                pins[0] = true;
                pins[n - 1] = true;
                m.engine.set_pinned(&pins).unwrap();
            }
            let id = BenchmarkId::new(
                format!("{members}x{n}x{n}"),
                format!("t{threads}-{}", ens.stepping()),
            );
            group.bench_with_input(id, &threads, |b, _| b.iter(|| black_box(ens.step(STEPS))));
        }
    }
    group.finish();
}

criterion_group!(benches, ensemble);
criterion_main!(benches);
