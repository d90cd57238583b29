//! Grid points per second of a library build.
//!
//! `cargo bench --bench library`. A point is the shipped grid's: 0.5 s of settling and a
//! 1 s record of x at 10 kHz (DOPRI5, rtol 1e-6, restarted at the defect edges), 30 dB of
//! measurement noise, and every feature (kurtogram band, envelope metrics of BPFO, BPFI,
//! BSF, 2×BSF and FTF, 3 harmonics). The resonance sweep of a cell (60–600 Hz by 20 Hz,
//! typed against the healthy curve of its speed, swept once per speed) is measured
//! separately, every point simulated and (as the shipped grid) with the points under 3×
//! the static linear response formed in closed form. Both run on one thread. Criterion reports throughput in
//! elements = grid points (or cell sweeps) per second.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use feeddiag::library::build::{build_point, cell_resonances, healthy_curves, Plan};
use feeddiag::library::{Grid, GridSpec};
use feeddiag::machine::Machine;

const GRID: &str = r#"
machine = "machine.toml"
[simulation]
settle_s = 0.5
duration_s = 1.0
sample_rate_hz = 10000
rtol = 1e-6
[defects]
shapes = ["none", "rectangle"]
depths_mm = 0.01
lengths_mm = 5.0
widths_mm = 3.0
[operating]
speeds_rad_s = 16.0
excitations_hz = 120.0
forces_n = 50.0
[noise]
snr_db = 30
seed = 1
[resonances]
from_hz = 60
to_hz = 600
step_hz = 20
"#;

fn bench(c: &mut Criterion) {
    let Ok(spec) = GridSpec::from_toml_str(GRID, "bench") else {
        return;
    };
    let Ok(grid) = Grid::new(spec, Machine::liu2023()) else {
        return;
    };
    let Ok(plan) = Plan::new(&grid) else {
        return;
    };
    let mut group = c.benchmark_group("library");
    group.throughput(Throughput::Elements(1));
    group.sample_size(10);
    for (label, index) in [
        ("point_healthy_1s_10kHz", 0),
        ("point_rectangle_1s_10kHz", 1),
    ] {
        group.bench_function(label, |b| {
            b.iter(|| black_box(build_point(&grid, &plan, black_box(index)).is_ok()))
        });
    }
    // The same rectangle point with the exponential integrator (`method = "etd4"`).
    if let Ok(spec_etd) = GridSpec::from_toml_str(
        &GRID.replace("rtol = 1e-6", "rtol = 7e-6\nmethod = \"etd4\""),
        "bench",
    ) {
        if let Ok(grid_etd) = Grid::new(spec_etd, Machine::liu2023()) {
            group.bench_function("point_rectangle_1s_10kHz_etd4", |b| {
                b.iter(|| black_box(build_point(&grid_etd, &plan, black_box(1)).is_ok()))
            });
        }
    }
    let Ok(healthy) = healthy_curves(&grid, &[0]) else {
        return;
    };
    let reference = healthy[0].as_deref();
    group.bench_function("cell_sweep_rectangle_60_600_by_20", |b| {
        b.iter(|| black_box(cell_resonances(&grid, black_box(1), reference).is_ok()))
    });
    // The shipped grid's sweep: points under 3x the static linear response formed in
    // closed form (`resonances.linear_below = 3`), the rest simulated; its own healthy
    // curve, built the same way.
    let Ok(spec_lin) = GridSpec::from_toml_str(
        &GRID.replace("step_hz = 20", "step_hz = 20\nlinear_below = 3.0"),
        "bench",
    ) else {
        return;
    };
    let Ok(grid_lin) = Grid::new(spec_lin, Machine::liu2023()) else {
        return;
    };
    let Ok(healthy_lin) = healthy_curves(&grid_lin, &[0]) else {
        return;
    };
    let reference_lin = healthy_lin[0].as_deref();
    group.bench_function("cell_sweep_rectangle_60_600_by_20_linear_below_3", |b| {
        b.iter(|| black_box(cell_resonances(&grid_lin, black_box(1), reference_lin).is_ok()))
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(std::time::Duration::from_secs(5));
    targets = bench
}
criterion_main!(benches);
