//! Native timing of the CPU step per grid size, thread count and blocking depth.
//!
//! `cargo bench --bench step`; throughput is reported in point-steps per second.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use softbody::{Engine, Params, StepControls};

const SIZES: [usize; 4] = [64, 256, 1024, 2048];
const STEPS: u64 = 16;

fn thread_counts() -> Vec<usize> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut t = vec![1, cores, 2 * cores, 4 * cores];
    t.dedup();
    t
}

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("step");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    let controls = StepControls {
        first_step: 0,
        gravity_enabled: true,
        external_magnitude: 0.0,
    };
    for n in SIZES {
        group.throughput(Throughput::Elements((n * n) as u64 * STEPS));
        for threads in thread_counts() {
            for depth in [1, 8] {
                let params = Params {
                    rows: n,
                    cols: n,
                    ..Params::default()
                };
                let mut engine =
                    Engine::with_rest_grid(params, 1.0, Some(threads), Some(depth)).unwrap();
                let mut pins = vec![false; n * n];
                pins[0] = true;
                pins[n - 1] = true;
                engine.set_pinned(&pins).unwrap();
                let id = BenchmarkId::new(format!("{n}x{n}"), format!("t{threads}-k{depth}"));
                group.bench_with_input(id, &threads, |b, _| {
                    b.iter(|| black_box(engine.step(STEPS, controls)))
                });
            }
        }
    }
    group.finish();
}

criterion_group!(benches, step);
criterion_main!(benches);
