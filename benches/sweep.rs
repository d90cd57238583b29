//! A 400-point amplitude–frequency sweep of one defect setting (the paper's default
//! half-sine defect, ω_n = 16 rad/s, F0 = 50 N, 80–479 Hz by 1 Hz, up), at the default
//! sweep settings (windows ≥ 0.1 s of whole BPFO periods, modal settle time, DOPRI5 at
//! rtol 1e-6, 10 kHz), on one thread; and the same with its healthy reference and both
//! directions on the rayon pool.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use feeddiag::defect::Defect;
use feeddiag::model::Problem;
use feeddiag::response::{study, sweep, Direction, Directions, SweepSpec};

fn bench(c: &mut Criterion) {
    let p = Problem::liu2023(vec![Defect::liu2023_default()]);
    let spec = SweepSpec {
        from_hz: 80.0,
        to_hz: 479.0,
        step_hz: 1.0,
        ..SweepSpec::default()
    };
    let mut g = c.benchmark_group("sweep_400_points");
    g.sample_size(10);
    g.bench_function("one_branch_one_thread", |b| {
        b.iter(|| black_box(sweep(&p, &spec, Direction::Up, &|| ()).unwrap()))
    });
    g.bench_function("both_branches_with_healthy_reference_rayon", |b| {
        b.iter(|| black_box(study(&p, &spec, Directions::Both, true, &|| ()).unwrap()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
