//! Cost of one resonance sweep (the shipped grid's: 60–600 Hz by 20 Hz, 50 N, healthy and
//! with a 5 mm rectangle of 0.01 mm at 16 rad/s) by DOPRI5 and by the exponential method:
//! `cargo run --release --example sweep_study -- [RTOL_ETD]`.
//!
//! `cargo run --release --example sweep_study -- linear`: every point of the shipped
//! grid's sweep simulated (DOPRI5, rtol 1e-6) against its closed-form linear response
//! (`response::linear`), for healthy and defective cells at the grid's three speeds: the
//! linear amplification |Q3(f)|/|Q3(0)| of each frequency and the ratio of the two RMS.
use feeddiag::defect::{Defect, Shape};
use feeddiag::model::Problem;
use feeddiag::response::{
    sweep, sweep_with, Direction, LinearRule, LinearScope, SweepSpec, WindowRule,
};
use feeddiag::solve::Method;
use std::time::Instant;

fn grid_spec() -> SweepSpec {
    SweepSpec {
        from_hz: 60.0,
        to_hz: 600.0,
        step_hz: 20.0,
        window: WindowRule::WholePeriods { min_s: 0.1 },
        rel_tol: 0.01,
        max_windows: 8,
        sample_rate_hz: 10_000.0,
        method: Method::Dopri5 {
            rtol: 1e-6,
            breakpoints: true,
        },
    }
}

fn linear_study() {
    let spec = grid_spec();
    let defect = |shape, depth_mm, length_mm| {
        let mut d = Defect::liu2023_default();
        d.shape = shape;
        d.depth_mm = depth_mm;
        d.length_mm = length_mm;
        d.width_mm = 3.0;
        vec![d]
    };
    let cases = [
        ("healthy", vec![]),
        ("rect 0.01x5", defect(Shape::Rectangle, 0.01, 5.0)),
        ("rect 1x10", defect(Shape::Rectangle, 1.0, 10.0)),
        ("half-sine 1x10", defect(Shape::HalfSine, 1.0, 10.0)),
        ("triangle 0.0032x2", defect(Shape::Triangle, 0.0032, 2.0)),
        ("half-sine 0.032x7", defect(Shape::HalfSine, 0.032, 7.0)),
    ];
    let lin = machine_linear();
    let x0 = Problem::liu2023(vec![]).machine.screw.nut_start_m;
    for speed in [12.0, 16.0, 20.0] {
        for (name, defects) in &cases {
            let mut p = Problem::liu2023(defects.clone());
            p.operating.force_n = 50.0;
            p.operating.motor_speed_rad_s = speed;
            let sim = sweep(&p, &spec, Direction::Up, &|| ()).unwrap();
            let all = sweep_with(
                &p,
                &spec,
                Direction::Up,
                Some(LinearRule {
                    below: 1e6,
                    scope: LinearScope::Everywhere,
                }),
                &|| (),
            )
            .unwrap();
            let row: Vec<String> = sim
                .iter()
                .zip(&all)
                .map(|(s, l)| {
                    let a = lin.amplification(x0, s.frequency_hz).unwrap();
                    format!("{:.0}:{:.2}:{:.4}", s.frequency_hz, a, l.rms_m / s.rms_m)
                })
                .collect();
            println!(
                "{speed} {name}: (f:amplification:linear/simulated) {}",
                row.join(" ")
            );
        }
    }
}

fn machine_linear() -> feeddiag::response::linear::Linearised {
    feeddiag::response::linear::Linearised::new(&Problem::liu2023(vec![]).machine).unwrap()
}

fn main() {
    if std::env::args().nth(1).as_deref() == Some("linear") {
        linear_study();
        return;
    }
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
                method: m,
                ..grid_spec()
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
