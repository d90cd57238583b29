//! The solver comparison of `crates/feeddiag/src/solve/mod.rs`: one simulated second of the
//! paper's default case (healthy and with the default half-sine defect), from rest, sampled
//! at 10 kHz, by DOPRI5 and by the exponential method, against DOPRI5 at rtol 1e-12:
//! global error in x (of max|x|), time per run, steps, rejections, right-hand sides and
//! linearisations.
//!
//! `cargo run --release --example solver_study -- [DURATION_S] [healthy|defect|both]
//! [RTOLS]` (RTOLS comma-separated; a negative value -h is a fixed ETD4 step h).
use feeddiag::defect::Defect;
use feeddiag::model::Problem;
use feeddiag::simulate::{simulate, SimulationSpec};
use feeddiag::solve::Method;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dur: f64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(1.0);
    let which = args.get(2).cloned().unwrap_or("both".into());
    let rtols: Vec<f64> = args
        .get(3)
        .map(|s| s.split(',').map(|x| x.parse().unwrap()).collect())
        .unwrap_or(vec![1e-3, 1e-4, 1e-5, 1e-6]);
    let prof = args.get(4).is_some();
    let mut cases = vec![];
    if which != "defect" {
        cases.push(("healthy", Problem::liu2023(vec![])));
    }
    if which != "healthy" {
        cases.push(("defect", Problem::liu2023(vec![Defect::liu2023_default()])));
    }
    // Optional overrides of the operating point and the defect (environment):
    // FREQ (Hz), FORCE (N), SPEED (rad/s), DEPTH (mm), SHAPE (rectangle|triangle|half-sine),
    // RACE (inner|outer).
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<f64>().ok());
    for (_, p) in cases.iter_mut() {
        if let Some(v) = env("FREQ") {
            p.operating.excitation_hz = v;
        }
        if let Some(v) = env("FORCE") {
            p.operating.force_n = v;
        }
        if let Some(v) = env("SPEED") {
            p.operating.motor_speed_rad_s = v;
        }
        for d in p.defects.iter_mut() {
            if let Some(v) = env("DEPTH") {
                d.depth_mm = v;
            }
            if std::env::var("RACE").as_deref() == Ok("inner") {
                d.race = feeddiag::defect::Race::Inner;
            }
            match std::env::var("SHAPE").as_deref() {
                Ok("rectangle") => d.shape = feeddiag::defect::Shape::Rectangle,
                Ok("triangle") => d.shape = feeddiag::defect::Shape::Triangle,
                _ => {}
            }
        }
    }
    for (name, p) in &cases {
        let spec = |m| SimulationSpec {
            settle_s: 0.0,
            duration_s: dur,
            sample_rate_hz: std::env::var("FS")
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(10_000.0),
            method: m,
            acceleration: false,
            initial_state: None,
        };
        let r = if prof {
            None
        } else {
            Some(
                simulate(
                    p,
                    &spec(Method::Dopri5 {
                        rtol: 1e-12,
                        breakpoints: true,
                    }),
                )
                .unwrap(),
            )
        };
        let mut methods = vec![];
        if !prof {
            methods.push(Method::Dopri5 {
                rtol: 1e-6,
                breakpoints: true,
            });
        }
        for &rt in &rtols {
            if rt < 0.0 {
                methods.push(Method::Etd4Fixed {
                    step_s: -rt,
                    breakpoints: true,
                });
            } else {
                methods.push(Method::Etd4 {
                    rtol: rt,
                    breakpoints: true,
                });
            }
        }
        for m in methods {
            let t0 = Instant::now();
            let mut reps = 0;
            let mut tr = None;
            let tmin = if prof { 5.0 } else { 0.3 };
            while t0.elapsed().as_secs_f64() < tmin || reps < 3 {
                tr = Some(simulate(p, &spec(m)).unwrap());
                reps += 1;
            }
            let el = t0.elapsed().as_secs_f64() / reps as f64;
            let tr = tr.unwrap();
            let err = if let Some(r) = &r {
                let scale = r.x().iter().fold(0.0f64, |a, b| a.max(b.abs()));
                let e: Vec<f64> = tr
                    .x()
                    .iter()
                    .zip(r.x())
                    .map(|(a, b)| (a - b).abs())
                    .collect();
                let imax = (0..e.len()).max_by(|&a, &b| e[a].total_cmp(&e[b])).unwrap();
                println!("   worst at sample {imax}");
                e[imax] / scale
            } else {
                f64::NAN
            };
            println!(
                "{name:8} {m:?}: rel err {err:.2e}, {:.3} ms, steps {} rej {} rhs {} lin {} bp {}",
                el * 1e3,
                tr.stats.steps,
                tr.stats.rejected_steps,
                tr.stats.rhs_evaluations,
                tr.stats.linearizations,
                tr.stats.breakpoint_restarts
            );
        }
    }
}
