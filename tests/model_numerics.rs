//! Numerical properties of the feed-system model and its solvers: the preloaded
//! equilibrium, energy conservation, convergence orders, and the BPFO line.
//!
//! References are independent of the runs they check: a much tighter adaptive solve, a
//! closed-form energy, and the spectrum of the healthy machine.

use feeddiag::defect::{Defect, Race, Row, Shape};
use feeddiag::model::{FeedSystem, Problem};
use feeddiag::simulate::{simulate, SimulationSpec, Trajectory};
use feeddiag::solve::{integrate, Method, Sampling, SolverOptions};

fn spec(method: Method, settle: f64, duration: f64, fs: f64) -> SimulationSpec {
    SimulationSpec {
        settle_s: settle,
        duration_s: duration,
        sample_rate_hz: fs,
        method,
        acceleration: false,
        initial_state: None,
    }
}

fn dp(rtol: f64, breakpoints: bool) -> Method {
    Method::Dopri5 { rtol, breakpoints }
}

fn rk4(step_s: f64, breakpoints: bool) -> Method {
    Method::Rk4 {
        step_s,
        breakpoints,
    }
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn max_abs(a: &[f64]) -> f64 {
    a.iter().map(|x| x.abs()).fold(0.0, f64::max)
}

fn run(p: &Problem, s: &SimulationSpec) -> Trajectory {
    simulate(p, s).expect("simulation")
}

fn rectangle() -> Problem {
    let mut d = Defect::liu2023_default();
    d.shape = Shape::Rectangle;
    Problem::liu2023(vec![d])
}

fn orders(errs: &[f64]) -> Vec<f64> {
    errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
}

/// Order 4 on the smooth healthy case (default operating point, 50 ms from rest).
/// Measured: errors 9.4e-14, 5.8e-15, 3.6e-16 m at h = 10, 5, 2.5 µs (ratios 16.2, 16.1).
#[test]
fn rk4_is_fourth_order_on_the_healthy_case() {
    let p = Problem::liu2023(vec![]);
    let reference = run(&p, &spec(dp(1e-12, true), 0.0, 0.05, 20_000.0));
    let errs: Vec<f64> = [1e-5, 5e-6, 2.5e-6]
        .iter()
        .map(|&h| {
            max_abs_diff(
                run(&p, &spec(rk4(h, false), 0.0, 0.05, 20_000.0)).x(),
                reference.x(),
            )
        })
        .collect();
    for o in orders(&errs) {
        assert!(
            (3.7..4.3).contains(&o),
            "orders {:?}, errors {errs:?}",
            orders(&errs)
        );
    }
}

/// Across the rectangle's jumps (a ball enters at 35 ms and leaves at 62 ms), plain RK4
/// falls to first order; split at the breakpoints it is fourth order again. Measured on
/// 100 ms of the default case with a rectangle: plain RK4 errors 4.7e-10 → 2.0e-11 m for
/// h = 8 → 0.5 µs (mean order 1.1, erratic); split, 1.3e-13, 8.2e-15, 5.1e-16, 3.2e-17 m
/// (order 4.0 at each halving).
#[test]
fn rectangle_jump_order_with_and_without_breakpoints() {
    let p = rectangle();
    let reference = run(&p, &spec(dp(1e-12, true), 0.0, 0.1, 20_000.0));
    let steps = [8e-6, 4e-6, 2e-6, 1e-6];
    let err = |bp: bool| -> Vec<f64> {
        steps
            .iter()
            .map(|&h| {
                max_abs_diff(
                    run(&p, &spec(rk4(h, bp), 0.0, 0.1, 20_000.0)).x(),
                    reference.x(),
                )
            })
            .collect()
    };
    let plain = err(false);
    let split = err(true);
    let mean_plain = (plain[0] / plain[3]).log2() / 3.0;
    assert!(
        (0.3..2.0).contains(&mean_plain),
        "plain RK4 order {mean_plain}: {plain:?}"
    );
    for o in orders(&split) {
        assert!(
            (3.6..4.4).contains(&o),
            "split RK4 orders {:?}: {split:?}",
            orders(&split)
        );
    }
    // At equal work the split solve is at least 1000 times more accurate.
    assert!(split[1] * 1000.0 < plain[1]);
}

/// DOPRI5 meets its tolerance against a much tighter run: the global error in x is within
/// 10·rtol of max|x| (measured: 1.8–5.5·rtol healthy, 2.9–6.9·rtol with the rectangle).
#[test]
fn adaptive_solver_meets_its_tolerance() {
    for (p, dur) in [(Problem::liu2023(vec![]), 0.05), (rectangle(), 0.1)] {
        let reference = run(&p, &spec(dp(1e-12, true), 0.0, dur, 20_000.0));
        let scale = max_abs(reference.x());
        for bp in [true, false] {
            for rtol in [1e-5, 1e-6, 1e-7, 1e-8] {
                let t = run(&p, &spec(dp(rtol, bp), 0.0, dur, 20_000.0));
                let rel = max_abs_diff(t.x(), reference.x()) / scale;
                assert!(
                    rel < 10.0 * rtol,
                    "rtol {rtol}, breakpoints {bp}: error {rel}"
                );
            }
        }
    }
}

/// No excitation, no defect: the preloaded equilibrium stays at rest for 1 s while the
/// nut feeds at 40.7 mm/s (K_s(t) varies, but with no deformation it exerts no force).
#[test]
fn equilibrium_stays_at_rest() {
    let mut p = Problem::liu2023(vec![]);
    p.operating.force_n = 0.0;
    for method in [dp(1e-6, true), rk4(1e-5, false)] {
        let t = run(&p, &spec(method, 0.0, 1.0, 1000.0));
        let worst = t
            .positions
            .iter()
            .chain(&t.velocities)
            .map(|v| max_abs(v))
            .fold(0.0, f64::max);
        assert!(worst < 1e-20, "{method:?}: drift {worst}");
    }
}

/// No damping, no forcing, motor stopped: the mechanical energy (closed form: kinetic,
/// 2/5·K·δ^2.5 per ball, ½K_s δ_s²) is conserved to the integrator's tolerance, from a
/// displaced start, for a healthy bearing and for one with a ball resting in a defect.
///
/// A non-symplectic method's energy error accumulates over the ~6000 periods of the
/// 6.1 kHz mode in 1 s: measured drift 2.6e-4, 2.9e-5, 3.0e-6, 3.1e-7 at rtol 1e-6 … 1e-9
/// (about 300·rtol, and proportional to it). The test pins both: below 500·rtol, and
/// falling at least 8-fold per decade of rtol.
#[test]
fn energy_is_conserved_without_damping_and_forcing() {
    for defects in [
        vec![],
        vec![Defect {
            depth_mm: 0.002,
            start_angle_rad: Some(-0.05),
            ..Defect::liu2023_default()
        }],
    ] {
        let mut p = Problem::liu2023(defects);
        p.machine.damping.damping_ratio = 0.0;
        p.operating.force_n = 0.0;
        p.operating.motor_speed_rad_s = 0.0;
        let sys = FeedSystem::new(&p).unwrap();
        let y0 = [0.5e-6, 1.0e-6, 3.0e-6, 0.0, 0.0, 0.0];
        let e0 = sys.energy(0.0, &y0);
        assert!(e0 > 0.0);
        let mut drifts = vec![];
        for rtol in [1e-6, 1e-7, 1e-8, 1e-9] {
            let sampling = Sampling {
                start_s: 0.0,
                rate_hz: 2000.0,
                count: 2001,
            };
            let mut worst = 0.0f64;
            let atol = [
                rtol * 1e-6,
                rtol * 1e-6,
                rtol * 1e-6,
                rtol * 1e-3,
                rtol * 1e-3,
                rtol * 1e-3,
            ];
            integrate(
                &sys,
                0.0,
                y0,
                &sampling,
                &SolverOptions::new(dp(rtol, true), atol),
                |_, t, y| worst = worst.max((sys.energy(t, y) - e0).abs() / e0),
            )
            .unwrap();
            assert!(
                worst < 500.0 * rtol,
                "rtol {rtol}: relative energy drift {worst}"
            );
            drifts.push(worst);
        }
        for w in drifts.windows(2) {
            assert!(
                w[0] > 8.0 * w[1],
                "drift not proportional to rtol: {drifts:?}"
            );
        }
    }
}

/// Amplitude of the single-frequency DFT of `x` (Hann-windowed) at `f` Hz.
fn line_amplitude(x: &[f64], fs: f64, f: f64) -> f64 {
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n as f64;
    let (mut re, mut im, mut wsum) = (0.0, 0.0, 0.0);
    for (k, &v) in x.iter().enumerate() {
        let w = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * k as f64 / n as f64).cos();
        let ph = 2.0 * std::f64::consts::PI * f * k as f64 / fs;
        re += w * (v - mean) * ph.cos();
        im -= w * (v - mean) * ph.sin();
        wsum += w;
    }
    2.0 * (re * re + im * im).sqrt() / wsum
}

/// The default defect (half-sine, L = 5, B = 3, H_d = 1 mm, ω_n = 16 rad/s, F0 = 50 N at
/// 120 Hz) puts a line at BPFO = 14.126 Hz into the spectrum of x that the healthy
/// machine lacks. The window holds 28 whole BPFO periods.
#[test]
fn default_defect_shows_bpfo_line() {
    let bpfo = 14.126_4;
    let duration = 28.0 / bpfo;
    let fs = 10_000.0;
    let s = spec(dp(1e-6, true), 0.5, duration, fs);
    let faulty = run(&Problem::liu2023(vec![Defect::liu2023_default()]), &s);
    let healthy = run(&Problem::liu2023(vec![]), &s);
    let a_f = line_amplitude(faulty.x(), fs, bpfo);
    let a_h = line_amplitude(healthy.x(), fs, bpfo);
    // Off-line neighbours of the faulty spectrum, away from BPFO's harmonics.
    let floor = [10.0, 12.0, 16.5, 18.5]
        .iter()
        .map(|&f| line_amplitude(faulty.x(), fs, f))
        .fold(0.0, f64::max);
    assert!(
        a_f > 100.0 * a_h,
        "BPFO line {a_f:e} m vs healthy {a_h:e} m"
    );
    assert!(
        a_f > 5.0 * floor,
        "BPFO line {a_f:e} m vs neighbours {floor:e} m"
    );
    // A second harmonic too.
    assert!(
        line_amplitude(faulty.x(), fs, 2.0 * bpfo)
            > 100.0 * line_amplitude(healthy.x(), fs, 2.0 * bpfo)
    );
}

fn etd(rtol: f64) -> Method {
    Method::Etd4 {
        rtol,
        breakpoints: true,
    }
}

/// The exponential method (ETDRK4 in the modes of the linear part) is fourth order on
/// the healthy case with fixed steps far above the 6.1 kHz mode's explicit stability
/// limit (1 s from rest, against DOPRI5 at 1e-12). Measured: 5.2e-5, 3.3e-6, 2.2e-7 of
/// max|x| at h = 1, 0.5, 0.25 ms (orders 3.95, 3.90).
#[test]
fn etd4_is_fourth_order_on_the_healthy_case() {
    let p = Problem::liu2023(vec![]);
    let reference = run(&p, &spec(dp(1e-12, true), 0.0, 1.0, 10_000.0));
    let scale = max_abs(reference.x());
    let errs: Vec<f64> = [1e-3, 5e-4, 2.5e-4]
        .iter()
        .map(|&h| {
            let m = Method::Etd4Fixed {
                step_s: h,
                breakpoints: true,
            };
            max_abs_diff(run(&p, &spec(m, 0.0, 1.0, 10_000.0)).x(), reference.x()) / scale
        })
        .collect();
    for o in orders(&errs) {
        assert!(
            (3.5..4.5).contains(&o),
            "orders {:?}, errors {errs:?}",
            orders(&errs)
        );
    }
}

/// The exponential method's tolerance at which its global error is no worse than
/// DOPRI5's at rtol 1e-6 (with the step bounds of `solve/etd.rs`). The rectangle at
/// 50 rad/s below had an error cliff between rtol 1.1e-5 (2.3e-6) and 1.2e-5 (1.2e-5): one
/// long step accepted right after a breakpoint. With the first step after a breakpoint
/// bounded (`POST_BREAKPOINT_LAMBDA_H`) its error grows smoothly with rtol (1.2, 3.2, 4.3,
/// 5.8, 9.9 ×1e-6 at rtol 0.7, 1.1, 1.2, 1.5, 2 ×1e-5, against DOPRI5's 5.6e-6). 1e-5
/// then held at the seven points used to choose, but not at the first held-out point
/// below (an inner-race triangle, 3.4e-6 against 3.1e-6), so the tolerance stays at 7e-6:
/// margins (DOPRI5's error over ETD4's) of 1.8–26 at all ten points (`cargo test --release
/// --test model_numerics -- --nocapture` prints both errors at each).
const ETD_RTOL: f64 = 7e-6;

/// ETD4 at [`ETD_RTOL`] against DOPRI5 at 1e-6: the global error in x (of max|x|, against
/// DOPRI5 at 1e-12) of ETD4 is no worse, over `duration` s from rest at 10 kHz.
fn etd_no_worse_than_dopri5(p: &Problem, duration: f64) {
    let reference = run(p, &spec(dp(1e-12, true), 0.0, duration, 10_000.0));
    let scale = max_abs(reference.x());
    let e_dp = max_abs_diff(
        run(p, &spec(dp(1e-6, true), 0.0, duration, 10_000.0)).x(),
        reference.x(),
    ) / scale;
    let t = run(p, &spec(etd(ETD_RTOL), 0.0, duration, 10_000.0));
    let e_etd = max_abs_diff(t.x(), reference.x()) / scale;
    eprintln!(
        "{:?}, {} rad/s, {} N at {} Hz: ETD4 {e_etd:.2e} ({} RHS), DOPRI5 {e_dp:.2e}",
        p.defects.first().map(|d| (d.shape, d.race, d.depth_mm)),
        p.operating.motor_speed_rad_s,
        p.operating.force_n,
        p.operating.excitation_hz,
        t.stats.rhs_evaluations
    );
    assert!(
        e_etd <= e_dp,
        "{:?}, {} rad/s, {} N at {} Hz: ETD4 {e_etd:e} vs DOPRI5 {e_dp:e} ({:?})",
        p.defects.first().map(|d| (d.shape, d.depth_mm)),
        p.operating.motor_speed_rad_s,
        p.operating.force_n,
        p.operating.excitation_hz,
        t.stats
    );
    if !p.defects.is_empty() {
        assert!(t.stats.breakpoint_restarts > 0);
    }
}

fn operating(mut p: Problem, speed: f64, force: f64, hz: f64) -> Problem {
    p.operating.motor_speed_rad_s = speed;
    p.operating.force_n = force;
    p.operating.excitation_hz = hz;
    p
}

/// At rtol 7e-6 (with breakpoint restarts, and the step bounded by 0.4/ω of the forcing
/// and 1.5/|λ| of the slowest mode) the exponential method's global error in x is no worse
/// than DOPRI5's at rtol 1e-6, healthy, with the default half-sine defect and with a
/// rectangle, over 1 s from rest. Measured: 2.3e-6 / 5.2e-6 healthy, 2.0e-6 / 5.0e-6 with
/// the default defect, 2.0e-6 with the rectangle
/// (`cargo run --release --example solver_study -- 1 both 7e-6`).
#[test]
fn etd4_is_as_accurate_as_dopri5_at_1e6() {
    for p in [
        Problem::liu2023(vec![]),
        Problem::liu2023(vec![Defect::liu2023_default()]),
        rectangle(),
    ] {
        etd_no_worse_than_dopri5(&p, 1.0);
    }
}

/// The same comparison at other operating points, 0.5 s from rest. The first two were
/// used while choosing the step bounds (a 5 µm half-sine forced with 120 N at 45 Hz:
/// 1.2e-6 / 2.2e-6; a triangle at 30 rad/s forced at 300 Hz: 1.1e-6 / 3.6e-6); the last
/// two were not (a rectangle at 50 rad/s, 30 N at 200 Hz: 0.95e-6 / 5.6e-6; healthy at
/// 10 rad/s, 200 N at 80 Hz: 0.4e-6 / 1.6e-6), but the first of them then set the
/// tolerance (see [`ETD_RTOL`]).
#[test]
fn etd4_is_as_accurate_as_dopri5_elsewhere() {
    let mut shallow = Defect::liu2023_default();
    shallow.depth_mm = 0.005;
    let mut tri = Defect::liu2023_default();
    tri.shape = Shape::Triangle;
    let mut rect = Defect::liu2023_default();
    rect.shape = Shape::Rectangle;
    for p in [
        operating(Problem::liu2023(vec![shallow]), 16.0, 120.0, 45.0),
        operating(Problem::liu2023(vec![tri]), 30.0, 50.0, 300.0),
        operating(Problem::liu2023(vec![rect]), 50.0, 30.0, 200.0),
        operating(Problem::liu2023(vec![]), 10.0, 200.0, 80.0),
    ] {
        etd_no_worse_than_dopri5(&p, 0.5);
    }
}

/// Operating points written down before they were first run, in issue 16's fourth solver
/// pass: a 2 µm triangle on the inner race at 20 rad/s, 80 N at 150 Hz; a 10 µm rectangle
/// at 8 rad/s, 60 N at 350 Hz; a 20 µm half-sine on the right row at 12 rad/s, 100 N at
/// 250 Hz. The first two were run to check a tolerance of 1e-5 chosen on the points above:
/// the inner-race triangle refused it (3.4e-6 against DOPRI5's 3.1e-6; 1.6e-6 at 7e-6), so
/// ETD_RTOL stayed at 7e-6. The third was added after that and not used for any choice.
#[test]
fn etd4_is_as_accurate_as_dopri5_held_out() {
    let mut inner = Defect::liu2023_default();
    inner.shape = Shape::Triangle;
    inner.depth_mm = 0.002;
    inner.race = Race::Inner;
    let mut rect = Defect::liu2023_default();
    rect.shape = Shape::Rectangle;
    rect.depth_mm = 0.01;
    let mut right = Defect::liu2023_default();
    right.depth_mm = 0.02;
    right.row = Row::Right;
    for p in [
        operating(Problem::liu2023(vec![inner]), 20.0, 80.0, 150.0),
        operating(Problem::liu2023(vec![rect]), 8.0, 60.0, 350.0),
        operating(Problem::liu2023(vec![right]), 12.0, 100.0, 250.0),
    ] {
        etd_no_worse_than_dopri5(&p, 0.5);
    }
}

/// Velocity and acceleration output agree with DOPRI5's (the dense output carries the
/// whole state, so q̇3 is as accurate as q3).
#[test]
fn etd4_velocity_matches_dopri5() {
    let p = Problem::liu2023(vec![Defect::liu2023_default()]);
    let reference = run(&p, &spec(dp(1e-12, true), 0.2, 0.3, 10_000.0));
    let t = run(&p, &spec(etd(ETD_RTOL), 0.2, 0.3, 10_000.0));
    let v_ref = &reference.velocities[2];
    let rel = max_abs_diff(&t.velocities[2], v_ref) / max_abs(v_ref);
    assert!(rel < 1e-4, "velocity error {rel:e}");
}
