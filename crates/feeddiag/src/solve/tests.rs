//! Solver tests against closed-form solutions.

use super::*;

/// y'' = −ω²y as a first-order system; exact y = cos ωt.
struct Oscillator {
    omega: f64,
}

impl OdeSystem<2> for Oscillator {
    fn rhs(&self, _t: f64, y: &[f64; 2], dy: &mut [f64; 2], _p: f64) {
        dy[0] = y[1];
        dy[1] = -self.omega * self.omega * y[0];
    }
}

/// y' = +1 on [n, n + 1/2), −1 on [n + 1/2, n + 1): a triangle wave with jumps in y'
/// at every half-integer time. Breakpoints are announced.
struct Sawtooth;

impl Sawtooth {
    fn slope(t: f64) -> f64 {
        if t.rem_euclid(1.0) < 0.5 {
            1.0
        } else {
            -1.0
        }
    }
    fn exact(t: f64) -> f64 {
        let r = t.rem_euclid(1.0);
        let base = t.floor() * 0.0; // one period integrates to zero
        base + if r < 0.5 { r } else { 1.0 - r }
    }
}

impl OdeSystem<1> for Sawtooth {
    fn rhs(&self, _t: f64, _y: &[f64; 1], dy: &mut [f64; 1], piece: f64) {
        dy[0] = Self::slope(piece);
    }
    fn next_breakpoint(&self, t: f64) -> f64 {
        let n = (2.0 * t).floor() + 1.0;
        let mut b = 0.5 * n;
        if b <= t {
            b += 0.5;
        }
        b
    }
}

fn run_osc(method: Method, rate: f64, count: usize) -> (Vec<f64>, SolverStats) {
    let sys = Oscillator {
        omega: 2.0 * std::f64::consts::PI,
    };
    let s = Sampling {
        start_s: 0.0,
        rate_hz: rate,
        count,
    };
    let mut out = vec![0.0; count];
    let sol = integrate(
        &sys,
        0.0,
        [1.0, 0.0],
        &s,
        &SolverOptions::new(method, [1e-12, 1e-12]),
        |k, _, y| out[k] = y[0],
    )
    .unwrap();
    (out, sol.stats)
}

fn max_err(v: &[f64], rate: f64) -> f64 {
    v.iter()
        .enumerate()
        .map(|(k, y)| (y - (2.0 * std::f64::consts::PI * k as f64 / rate).cos()).abs())
        .fold(0.0, f64::max)
}

/// RK4's error falls 16-fold per halving of the step (order 4), interpolated samples
/// included.
#[test]
fn rk4_is_fourth_order() {
    let rate = 30.0; // samples do not coincide with the steps below
    let errs: Vec<f64> = [0.02, 0.01, 0.005]
        .iter()
        .map(|&h| {
            max_err(
                &run_osc(
                    Method::Rk4 {
                        step_s: h,
                        breakpoints: false,
                    },
                    rate,
                    61,
                )
                .0,
                rate,
            )
        })
        .collect();
    for w in errs.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!(
            (3.7..4.3).contains(&order),
            "observed order {order}, errors {errs:?}"
        );
    }
}

/// DOPRI5 meets its tolerance: the global error over a few periods is within a small
/// multiple of rtol, dense output included, and tightening rtol tightens the error.
#[test]
fn dopri5_meets_tolerance() {
    let rate = 37.0;
    for &rtol in &[1e-5, 1e-7, 1e-9] {
        let (v, stats) = run_osc(
            Method::Dopri5 {
                rtol,
                breakpoints: true,
            },
            rate,
            150,
        );
        let e = max_err(&v, rate);
        assert!(e < 20.0 * rtol, "rtol {rtol}: error {e}");
        assert_eq!(
            stats.rhs_evaluations,
            6 * (stats.steps + stats.rejected_steps) + 2
        );
    }
}

/// Samples land at exact times, the first at t0 with y0.
#[test]
fn samples_at_exact_times() {
    let sys = Oscillator { omega: 1.0 };
    let s = Sampling {
        start_s: 0.0,
        rate_hz: 10.0,
        count: 5,
    };
    let mut times = vec![];
    integrate(
        &sys,
        0.0,
        [1.0, 0.0],
        &s,
        &SolverOptions::new(Method::default(), [1e-9; 2]),
        |k, t, y| {
            if k == 0 {
                assert_eq!(y, &[1.0, 0.0]);
            }
            times.push(t)
        },
    )
    .unwrap();
    let want: Vec<f64> = (0..5).map(|k| k as f64 / 10.0).collect();
    assert_eq!(times, want);
}

/// With breakpoint restarts, a piecewise-constant right-hand side is integrated exactly
/// (each piece is a polynomial the method integrates exactly); without them the error
/// control has to crawl across each jump.
#[test]
fn breakpoints_restore_exactness() {
    let s = Sampling {
        start_s: 0.0,
        rate_hz: 20.0,
        count: 81,
    };
    let mut errs = [0.0f64; 2];
    let mut work = [0u64; 2];
    for (i, bp) in [true, false].into_iter().enumerate() {
        let mut e = 0.0f64;
        let sol = integrate(
            &Sawtooth,
            0.0,
            [0.0],
            &s,
            &SolverOptions::new(
                Method::Dopri5 {
                    rtol: 1e-8,
                    breakpoints: bp,
                },
                [1e-10],
            ),
            |_, t, y| e = e.max((y[0] - Sawtooth::exact(t)).abs()),
        )
        .unwrap();
        errs[i] = e;
        work[i] = sol.stats.rhs_evaluations;
        if bp {
            assert_eq!(sol.stats.breakpoint_restarts, 7);
        }
    }
    assert!(errs[0] < 1e-13, "with breakpoints: {}", errs[0]);
    assert!(work[0] < work[1], "restarts should be cheaper: {work:?}");
}

#[test]
fn rejects_bad_options() {
    let sys = Oscillator { omega: 1.0 };
    let s = Sampling {
        start_s: 0.0,
        rate_hz: 10.0,
        count: 5,
    };
    let r = integrate(
        &sys,
        0.0,
        [1.0, 0.0],
        &s,
        &SolverOptions::new(
            Method::Rk4 {
                step_s: -1.0,
                breakpoints: false,
            },
            [1e-9; 2],
        ),
        |_, _, _| {},
    );
    assert!(matches!(r, Err(SolveError::BadOption { .. })));
}

/// RK4 beyond its stability limit reports a non-finite solution rather than garbage.
#[test]
fn unstable_rk4_is_reported() {
    let sys = Oscillator { omega: 1000.0 };
    let s = Sampling {
        start_s: 0.0,
        rate_hz: 10.0,
        count: 1000,
    };
    let r = integrate(
        &sys,
        0.0,
        [1.0, 0.0],
        &s,
        &SolverOptions::new(
            Method::Rk4 {
                step_s: 0.01,
                breakpoints: false,
            },
            [1e-9; 2],
        ),
        |_, _, _| {},
    );
    assert!(matches!(r, Err(SolveError::NonFinite { .. })), "{r:?}");
}
