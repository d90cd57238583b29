//! Cost of one resonance sweep (the shipped grid's: 60–600 Hz by 20 Hz, 50 N, healthy and
//! with a 5 mm rectangle of 0.01 mm at 16 rad/s) by DOPRI5 and by the exponential method:
//! `cargo run --release --example sweep_study -- [RTOL_ETD]`.
use feeddiag::defect::{Defect, Shape};
use feeddiag::model::Problem;
use feeddiag::response::{sweep, Direction, SweepSpec, WindowRule};
use feeddiag::solve::Method;
use std::time::Instant;

fn main() {
    let rt: f64 = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(7e-6);
    let mut d = Defect::liu2023_default();
    d.shape = Shape::Rectangle;
    d.depth_mm = 0.01;
    for (name, p) in [
        ("healthy", Problem::liu2023(vec![])),
        ("rectangle", Problem::liu2023(vec![d])),
    ] {
        let mut p = p;
        p.operating.force_n = 50.0;
        for m in [
            Method::Dopri5 {
                rtol: 1e-6,
                breakpoints: true,
            },
            Method::Etd4 {
                rtol: rt,
                breakpoints: true,
            },
        ] {
            let spec = SweepSpec {
                from_hz: 60.0,
                to_hz: 600.0,
                step_hz: 20.0,
                window: WindowRule::WholePeriods { min_s: 0.1 },
                rel_tol: 0.01,
                max_windows: 8,
                sample_rate_hz: 10_000.0,
                method: m,
            };
            let t0 = Instant::now();
            let pts = sweep(&p, &spec, Direction::Up, &|| ()).unwrap();
            let el = t0.elapsed().as_secs_f64();
            let rhs: u64 = pts.iter().map(|q| q.rhs_evaluations).sum();
            let peak = pts
                .iter()
                .max_by(|a, b| a.rms_m.total_cmp(&b.rms_m))
                .unwrap();
            println!(
                "{name:9} {m:?}: {:.1} ms, rhs {rhs}, peak {} Hz rms {:.4e}",
                el * 1e3,
                peak.frequency_hz,
                peak.rms_m
            );
            for q in pts
                .iter()
                .filter(|q| (400.0..=480.0).contains(&q.frequency_hz))
            {
                println!(
                    "    {} Hz rms {:.6e} ptp {:.6e} windows {} rhs {}",
                    q.frequency_hz, q.rms_m, q.ptp_m, q.windows, q.rhs_evaluations
                );
            }
        }
    }
}
