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

/// y'' + 2ζω·y' + ω²·y = F·sin(Ωt + φ): linear, so the exponential method integrates it
/// exactly (to round-off) with any step; the closed form is the steady response plus the
/// damped transient that meets y(0) = y'(0) = 0.
struct Forced {
    omega: f64,
    zeta: f64,
    force: f64,
    w_exc: f64,
    phase: f64,
}

impl Forced {
    fn a(&self) -> [[f64; 2]; 2] {
        [
            [0.0, 1.0],
            [-self.omega * self.omega, -2.0 * self.zeta * self.omega],
        ]
    }
    fn exact(&self, t: f64) -> f64 {
        // Steady state: Re(X·e^{i(Ωt+φ)}) with the forcing Im(F·e^{i(Ωt+φ)}).
        let (w, z, o) = (self.omega, self.zeta, self.w_exc);
        let den_re = w * w - o * o;
        let den_im = 2.0 * z * w * o;
        let d2 = den_re * den_re + den_im * den_im;
        // X = F / (den_re + i·den_im); y_p = Im(X·e^{iψ}).
        let (xr, xi) = (self.force * den_re / d2, -self.force * den_im / d2);
        let yp = |t: f64| {
            let ps = o * t + self.phase;
            xr * ps.sin() + xi * ps.cos()
        };
        let ypd = |t: f64| {
            let ps = o * t + self.phase;
            o * (xr * ps.cos() - xi * ps.sin())
        };
        // Transient e^{-ζωt}(c1 cos ω_d t + c2 sin ω_d t) with y(0) = -yp(0), y'(0) = -yp'(0).
        let wd = w * (1.0 - z * z).sqrt();
        let c1 = -yp(0.0);
        let c2 = (-ypd(0.0) + z * w * c1) / wd;
        yp(t) + (-z * w * t).exp() * (c1 * (wd * t).cos() + c2 * (wd * t).sin())
    }
}

impl OdeSystem<2> for Forced {
    fn rhs(&self, t: f64, y: &[f64; 2], dy: &mut [f64; 2], _p: f64) {
        let a = self.a();
        dy[0] = y[1];
        dy[1] = a[1][0] * y[0] + a[1][1] * y[1] + self.force * (self.w_exc * t + self.phase).sin();
    }
    fn linear_part(&self, _t: f64, _p: f64) -> Option<[[f64; 2]; 2]> {
        Some(self.a())
    }
    fn harmonic_forcing(&self) -> Option<Harmonic<2>> {
        Some(Harmonic {
            amplitude: [0.0, self.force],
            omega_rad_s: self.w_exc,
            phase_rad: self.phase,
        })
    }
}

/// A stiff (2 kHz, 2 % damped) linear oscillator under a 120 Hz force: the exponential
/// method is exact with steps of 5 ms (60 periods of the mode per step), fixed or
/// adaptive, its dense output included; DOPRI5 would need steps below 0.3 ms to stay
/// stable.
#[test]
fn etd4_is_exact_on_a_forced_linear_oscillator() {
    let sys = Forced {
        omega: 2.0 * std::f64::consts::PI * 2000.0,
        zeta: 0.02,
        force: 1e3,
        w_exc: 2.0 * std::f64::consts::PI * 120.0,
        phase: 0.3,
    };
    let s = Sampling {
        start_s: 0.0,
        rate_hz: 997.0,
        count: 500,
    };
    let scale = (0..2000)
        .map(|k| sys.exact(k as f64 * 2.5e-4).abs())
        .fold(0.0, f64::max);
    for method in [
        Method::Etd4Fixed {
            step_s: 5e-3,
            breakpoints: true,
        },
        Method::Etd4 {
            rtol: 1e-8,
            breakpoints: true,
        },
    ] {
        let mut worst = 0.0f64;
        let mut opts = SolverOptions::new(method, [1e-12, 1e-9]);
        opts.max_step_s = 5e-3;
        let sol = integrate(&sys, 0.0, [0.0, 0.0], &s, &opts, |_, t, y| {
            worst = worst.max((y[0] - sys.exact(t)).abs())
        })
        .unwrap();
        assert!(
            worst < 1e-10 * scale,
            "{method:?}: error {worst:e} of {scale:e}"
        );
        assert!(sol.stats.steps <= 130, "{method:?}: {:?}", sol.stats);
    }
}

/// A system without a linear part is refused by the exponential method, with a message.
#[test]
fn etd4_needs_a_linear_part() {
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
            Method::Etd4 {
                rtol: 1e-6,
                breakpoints: true,
            },
            [1e-9; 2],
        ),
        |_, _, _| {},
    );
    assert!(matches!(r, Err(SolveError::BadOption { .. })), "{r:?}");
}

/// The φ-functions agree between their series and their closed forms where both hold.
#[test]
fn phi_functions_series_and_closed_form_agree() {
    use nalgebra::Complex;
    for z in [
        Complex::new(0.49, 0.0),
        Complex::new(-0.3, 0.39),
        Complex::new(0.0, -0.499),
    ] {
        let (e, p1, p2, p3) = etd::phi123_for_tests(z);
        let one = Complex::new(1.0, 0.0);
        let ez = z.exp();
        assert!((e - ez).norm() < 1e-15);
        assert!((p1 - (ez - one) / z).norm() < 1e-14);
        assert!((p2 - ((ez - one) / z - one) / z).norm() < 1e-13);
        assert!((p3 - (((ez - one) / z - one) / z - Complex::new(0.5, 0.0)) / z).norm() < 1e-12);
    }
}
