//! VBI solver speed: BD7 mean vehicle (Tables 5.3, 5.6), 30 m stock bridge, 100 m approach,
//! Class A, 80 km/h, at the default dt and mesh (those that pass the convergence test).
//! Fast path (pre-inverted blocks + Woodbury) vs the straightforward dense solve of the whole
//! coupled system every step. Run: `cargo bench --bench vbi`.

use criterion::{criterion_group, criterion_main, Criterion};
use daf::vbi::samples;
use daf::vbi::scenario::{run_crossing, with_method};
use daf::vbi::solver::Method;
use std::hint::black_box;

fn bd7_crossing(c: &mut Criterion) {
    let spec = samples::bd7_benchmark();
    let mut g = c.benchmark_group("bd7_30m_80kmh_classA");
    g.sample_size(30);
    let fast = with_method(spec.clone(), Method::Fast);
    g.bench_function("fast", |b| {
        b.iter(|| black_box(run_crossing(black_box(&fast)).expect("crossing").peak))
    });
    let dense = with_method(spec, Method::Dense);
    g.sample_size(10);
    g.bench_function("dense_reference", |b| {
        b.iter(|| black_box(run_crossing(black_box(&dense)).expect("crossing").peak))
    });
    g.finish();
}

criterion_group!(benches, bd7_crossing);
criterion_main!(benches);
