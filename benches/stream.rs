//! Samples per second through the streaming diagnoser on one core (nothing on this path
//! is parallel), pushed in 4096-sample chunks, 1 s windows with a 50 % hop:
//! - `stream_diagnose`: the library-free bearing diagnosis (SKF 6205) of 10 kHz and
//!   48 kHz noise;
//! - `library_stream`: signature-library matching (`StreamingDiagnoser<Matcher>`) against
//!   the shipped `signatures/liu2023/library.jsonl` of 10 s of simulated 10 kHz
//!   displacement (4 mm × 0.05 mm rectangular defect at 16 rad/s, 120 Hz, 50 N: 5 s
//!   simulated, played twice, with 20 dB noise over the 10 s). The matcher is built once, outside the measurement, as the CLI builds it
//!   once per stream.
//!
//! - `library_window`: the steps of one window of `library_stream` (its order lines with
//!   the fundamental searched; the match of a window whose first fit holds, and of one
//!   refitted without the orders no hypothesis explains).
//! - `library_stream_acceleration`: the accelerometer path against
//!   `signatures/liu2023/library-acceleration.jsonl`, at 10 kHz and at 25.6 kHz
//!   (resampled to the library's rate window by window).
//!
//! MCAP read throughput is in `benches/io_read.rs`.
//!
//! `cargo bench --bench stream [-- library]`; criterion reports elements/s = samples/s.

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use feeddiag::diagnose::bearing::DiagnosisConfig;
use feeddiag::diagnose::matcher::{Matcher, OperatingPoint};
use feeddiag::diagnose::stream::{StreamConfig, StreamingDiagnoser};
use feeddiag::features::orders::{MeasureOptions, OrderPlan};
use feeddiag::library::{DefectNode, DefectShape, Grid, SignatureLibrary};
use feeddiag::machine::catalogue::lookup;
use feeddiag::record::{Record, RecordMeta};
use feeddiag::simulate::{simulate, Quantity};

fn bench_stream(c: &mut Criterion) {
    let mut g = c.benchmark_group("stream_diagnose");
    g.sample_size(10);
    for fs in [10_000.0, 48_000.0] {
        // 10 s of samples: 19 windows.
        let n = (10.0 * fs) as usize;
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let x: Vec<f64> = (0..n)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
            })
            .collect();
        let mut meta = RecordMeta::new(fs, "x");
        meta.shaft_speed_hz = Some(1797.0 / 60.0);
        let cfg = DiagnosisConfig::new(lookup("skf-6205").unwrap().geometry);
        g.throughput(Throughput::Elements(n as u64));
        g.bench_function(format!("{}kHz_1s_windows", fs / 1000.0), |b| {
            b.iter(|| {
                let mut d =
                    StreamingDiagnoser::bearing(meta.clone(), StreamConfig::default(), cfg.clone())
                        .unwrap();
                let mut windows = 0;
                for chunk in x.chunks(4096) {
                    d.push_with(chunk, |_| windows += 1).unwrap();
                }
                black_box(windows)
            })
        });
    }
    g.finish();
}

/// The shipped displacement library and 10 s of the 4 mm × 0.05 mm rectangle at 16 rad/s,
/// 120 Hz, 50 N, 20 dB noise. The nut reaches the end of the screw before 10 s: 5 s
/// simulated, played twice (the seam at 5 s breaks the orders' phases).
fn rectangle_stream() -> (SignatureLibrary, Record) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("signatures/liu2023");
    let library = SignatureLibrary::load(&dir.join("library.jsonl")).unwrap();
    let grid = Grid::load(&dir.join("grid.toml")).unwrap();
    let node = DefectNode {
        shape: DefectShape::Rectangle,
        depth_mm: 0.05,
        length_mm: 4.0,
        width_mm: 3.0,
    };
    let problem = grid.problem(&node, 16.0, 120.0, 50.0);
    let mut spec = grid.simulation_spec();
    spec.duration_s = 5.0;
    let traj = simulate(&problem, &spec).unwrap();
    let mut rec = traj.record(&problem, Quantity::Displacement).unwrap();
    rec.samples = rec.samples.repeat(2);
    feeddiag::noise::add_noise(&mut rec.samples, 20.0, 1);
    (library, rec)
}

fn bench_library(c: &mut Criterion) {
    let (library, rec) = rectangle_stream();
    let n = rec.samples.len();
    let op = OperatingPoint {
        speed_rad_s: 16.0,
        excitation_hz: 120.0,
        force_n: 50.0,
        quantity: Quantity::Displacement,
    };
    let matcher = Matcher::new(&library).unwrap().at(op);

    let mut g = c.benchmark_group("library_stream");
    g.sample_size(10);
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("10kHz_1s_windows_liu2023", |b| {
        b.iter_batched(
            || matcher.clone(),
            |m| {
                let mut d =
                    StreamingDiagnoser::new(rec.meta.clone(), StreamConfig::default(), m).unwrap();
                let mut windows = 0;
                for chunk in rec.samples.chunks(4096) {
                    d.push_with(chunk, |_| windows += 1).unwrap();
                }
                assert_eq!(windows, 19);
                black_box(windows)
            },
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

/// The accelerometer path (issue 11): the nut's acceleration against the shipped
/// accelerometer library, at the library's 10 kHz and as a 25.6 kHz DAQ gives it
/// (every window resampled to 10 kHz before its features); 4 mm × 0.05 mm rectangle at
/// 16 rad/s, 120 Hz, 50 N, 20 dB noise, 10 s (5 s simulated, played twice).
fn bench_library_acceleration(c: &mut Criterion) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("signatures/liu2023");
    let library = SignatureLibrary::load(&dir.join("library-acceleration.jsonl")).unwrap();
    let grid = Grid::load(&dir.join("grid-acceleration.toml")).unwrap();
    let node = DefectNode {
        shape: DefectShape::Rectangle,
        depth_mm: 0.05,
        length_mm: 4.0,
        width_mm: 3.0,
    };
    let problem = grid.problem(&node, 16.0, 120.0, 50.0);
    let op = OperatingPoint {
        speed_rad_s: 16.0,
        excitation_hz: 120.0,
        force_n: 50.0,
        quantity: Quantity::Acceleration,
    };
    let mut g = c.benchmark_group("library_stream_acceleration");
    g.sample_size(10);
    for fs in [10_000.0, 25_600.0] {
        let mut spec = grid.simulation_spec();
        spec.duration_s = 5.0;
        spec.sample_rate_hz = fs;
        let traj = simulate(&problem, &spec).unwrap();
        let mut rec = traj.record(&problem, Quantity::Acceleration).unwrap();
        rec.samples = rec.samples.repeat(2);
        feeddiag::noise::add_noise(&mut rec.samples, 20.0, 1);
        let n = rec.samples.len();
        let matcher = Matcher::new(&library).unwrap().at(op).at_rate(fs);
        g.throughput(Throughput::Elements(n as u64));
        g.bench_function(format!("{}kHz_1s_windows_acceleration", fs / 1000.0), |b| {
            b.iter_batched(
                || matcher.clone(),
                |m| {
                    let mut d =
                        StreamingDiagnoser::new(rec.meta.clone(), StreamConfig::default(), m)
                            .unwrap();
                    let mut windows = 0;
                    for chunk in rec.samples.chunks(4096) {
                        d.push_with(chunk, |_| windows += 1).unwrap();
                    }
                    assert_eq!(windows, 19);
                    black_box(windows)
                },
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

/// The steps of one window of `library_stream` (issue 16): its order lines with the
/// fundamental searched (`OrderPlan::measure`: the comb grid from the zoom DFT, the
/// decisions from the exact kernel), and the match of a window whose first fit holds
/// (one search) and of one whose first fit fails (a window across the seam where the
/// 5 s simulation is played again: its orders break, and it is refitted without each
/// order and each pair of orders, 28 fits from one table of point terms).
fn bench_library_window(c: &mut Criterion) {
    let (library, rec) = rectangle_stream();
    let fs = rec.meta.sample_rate_hz;
    let n = (fs as usize).min(rec.samples.len());
    let window = |start: usize| {
        let mut w = rec.clone();
        w.samples = rec.samples[start..start + n].to_vec();
        w
    };
    let (clean, seam) = (window(0), window(4 * n + n / 2));
    let op = OperatingPoint {
        speed_rad_s: 16.0,
        excitation_hz: 120.0,
        force_n: 50.0,
        quantity: Quantity::Displacement,
    };
    let mut g = c.benchmark_group("library_window");
    g.sample_size(10);
    // BPFO at 16 rad/s of the library's machine, 8 orders, ±3 % searched.
    let bpfo = 14.126_440_948_434_85;
    let opts = MeasureOptions {
        search: 0.03,
        excitation_hz: Some(120.0),
        find_excitation: None,
        foreign_lines: true,
        local_noise: true,
        shaft_hz: Some(16.0 / (2.0 * std::f64::consts::PI)),
    };
    let mut plan = OrderPlan::new(n, fs).unwrap();
    let (mut cleaned, mut out) = (Vec::new(), Vec::new());
    g.bench_function("order_lines_searched", |b| {
        b.iter(|| {
            let m = plan
                .measure(&clean.samples, fs, bpfo, 8, &opts, &mut cleaned, &mut out)
                .unwrap();
            black_box(m.fundamental.hz)
        })
    });
    let mut matcher = Matcher::new(&library).unwrap();
    // What each window's match is: refitted ones report the orders left out.
    for (name, w) in [("clean", &clean), ("across the seam", &seam)] {
        let e = matcher.estimate_record_at(w, &op).unwrap();
        let left_out = e.lines.map(|l| l.masked_orders).unwrap_or_default();
        eprintln!("library_window: the window {name}: orders left out {left_out:?}");
    }
    for (name, w) in [("match_first_fit_holds", &clean), ("match_refitted", &seam)] {
        g.bench_function(name, |b| {
            b.iter(|| black_box(matcher.estimate_record_at(w, &op).unwrap().match_quality))
        });
    }
    g.finish();
}

criterion_group!(
    benches,
    bench_stream,
    bench_library,
    bench_library_window,
    bench_library_acceleration
);
criterion_main!(benches);
