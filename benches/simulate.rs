//! One simulated second of the paper's default case (half-sine defect L = 5, B = 3,
//! H_d = 1 mm; ω_n = 16 rad/s; F0 = 50 N at 120 Hz), sampled at 10 kHz, from rest, by
//! DOPRI5 at rtol 1e-6, by the exponential method at rtol 7e-6 (the tolerance at which its
//! global error is no worse than DOPRI5's at 1e-6, `tests/model_numerics.rs`) and by the
//! paper's RK4; the cost of one right-hand side and of one modal decomposition of the
//! linear part.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use feeddiag::defect::Defect;
use feeddiag::model::{FeedSystem, Problem};
use feeddiag::simulate::{simulate_system, SimulationSpec};
use feeddiag::solve::modal::ModalBasis;
use feeddiag::solve::{Method, OdeSystem};

fn bench(c: &mut Criterion) {
    let healthy = Problem::liu2023(vec![]);
    let faulty = Problem::liu2023(vec![Defect::liu2023_default()]);
    let one_second = |method| SimulationSpec {
        settle_s: 0.0,
        duration_s: 1.0,
        sample_rate_hz: 10_000.0,
        method,
        acceleration: false,
        initial_state: None,
    };
    let mut g = c.benchmark_group("simulate_1s");
    g.sample_size(20);
    for (name, p) in [("default_defect", &faulty), ("healthy", &healthy)] {
        let sys = FeedSystem::new(p).unwrap();
        let s = one_second(Method::Dopri5 {
            rtol: 1e-6,
            breakpoints: true,
        });
        g.bench_function(format!("{name}/dopri5_rtol1e-6"), |b| {
            b.iter(|| black_box(simulate_system(p, &sys, &s).unwrap()))
        });
        let e = one_second(Method::Etd4 {
            rtol: 7e-6,
            breakpoints: true,
        });
        g.bench_function(format!("{name}/etd4_rtol7e-6"), |b| {
            b.iter(|| black_box(simulate_system(p, &sys, &e).unwrap()))
        });
    }
    let sys = FeedSystem::new(&faulty).unwrap();
    let s = one_second(Method::Rk4 {
        step_s: 1e-5,
        breakpoints: false,
    });
    g.bench_function("default_defect/rk4_h1e-5", |b| {
        b.iter(|| black_box(simulate_system(&faulty, &sys, &s).unwrap()))
    });
    g.finish();

    let mut g = c.benchmark_group("rhs");
    let y = [1e-7, 2e-7, 3e-7, 1e-4, 1e-4, 1e-4];
    for (name, p) in [
        ("healthy", &healthy),
        ("default_defect_ball_inside", &faulty),
    ] {
        let sys = FeedSystem::new(p).unwrap();
        // t = 0.05 s: with the default θ0 a ball is inside the defect.
        g.bench_function(name, |b| {
            let mut dy = [0.0; 6];
            b.iter(|| {
                sys.rhs(black_box(0.05), black_box(&y), &mut dy, 0.05);
                black_box(dy)
            })
        });
    }
    g.finish();

    let mut g = c.benchmark_group("linear_part");
    let sys = FeedSystem::new(&faulty).unwrap();
    g.bench_function("jacobian", |b| {
        b.iter(|| black_box(sys.jacobian(black_box(0.05), &y, 0.05)))
    });
    let a = sys.linear_part(0.05, 0.05).unwrap();
    g.bench_function("modal_decomposition", |b| {
        b.iter(|| black_box(ModalBasis::new(black_box(&a)).is_ok()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
