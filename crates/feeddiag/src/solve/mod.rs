//! Integrators for systems of ordinary differential equations, independent of the physics.
//!
//! A system implements [`OdeSystem`]; an integrator advances it from a start state and hands
//! the state at uniformly spaced sample times to a sink. Three methods:
//! - [`Method::Rk4`], the classical fixed-step Runge–Kutta of the paper (Sect. 3.2), with
//!   cubic Hermite interpolation to the sample times;
//! - [`Method::Dopri5`], the Dormand–Prince 5(4) embedded pair with error control, FSAL,
//!   Hairer's 4th-order dense output, and restarts at breakpoints the system announces;
//! - [`Method::Etd4`] / [`Method::Etd4Fixed`], an exponential Runge–Kutta method (ETDRK4)
//!   in the modal coordinates of the linear part the system supplies
//!   ([`OdeSystem::linear_part`]; for the feed system its analytic Jacobian at the preloaded
//!   equilibrium), with its harmonic forcing integrated exactly, error control, dense
//!   output and the same breakpoint restarts (`etd.rs`, `modal.rs`).
//!
//! # Which method: measured against DOPRI5 at equal global error
//! The 6.1 kHz third mode holds DOPRI5's step at its explicit stability limit (h ≈ 72 µs
//! healthy). An L-stable Rosenbrock or SDIRK method would not be held by it, but it would
//! damp that mode, and x carries it: after each defect edge the nut's x rings at 2 and
//! 6 kHz by about 1e-10 m (1.4e-4 of max|x|, measured on a 40 kHz DOPRI5 run at 1e-11;
//! 30 times DOPRI5's global error at rtol 1e-6), and an accelerometer sees it 2600 times
//! more strongly than x. The exponential method propagates every mode exactly instead.
//!
//! One simulated second from rest, sampled at 10 kHz, error = max |x − x_ref| / max|x_ref|
//! against DOPRI5 at rtol 1e-12 (`cargo run --release --example solver_study -- 1 both
//! -5e-4,7e-6`); instructions by `valgrind --tool=callgrind
//! --toggle-collect='feeddiag::solve::integrate*' feeddiag simulate --shape none|half-sine
//! --settle 0 --duration 1 --method dopri5 --rtol 1e-6` (or `--method etd4 --rtol 7e-6`),
//! repeatable on the shared machine; "before" rows are the ETD4 of main at b1fa436:
//!
//! | case | method | global error | RHS | linear parts | steps (rejected) | instructions |
//! |---|---|---|---|---|---|---|
//! | healthy | DOPRI5 rtol 1e-6 | 5.2e-6 | 89 120 | — | 13 892 (961) | 42.1 M |
//! | healthy | ETD4 rtol 3e-6, before | 2.6e-6 | 12 718 | 50 | 2 704 (634) | 24.9 M |
//! | healthy | ETD4 rtol 7e-6, issue 16 third pass | 2.3e-6 | 8 662 | 50 | 2 116 (66) | 13.6 M |
//! | healthy | ETD4 rtol 7e-6, fourth pass | 2.3e-6 | 8 662 | 50 | 2 116 (66) | 12.5 M |
//! | healthy | ETD4 fixed 0.5 ms | 3.3e-6 | 8 000 | 50 | 2 000 (0) | |
//! | default defect | DOPRI5 rtol 1e-6 | 5.0e-6 | 118 120 | — | 17 797 (1 880) | 82.7 M; fourth pass: 73.7 M, against 78.8 M for main's binary at 83d3529 |
//! | default defect | ETD4 rtol 3e-6, before | 2.2e-6 | 34 080 | 84 | 6 981 (2 052) | 65.2 M |
//! | default defect | ETD4 rtol 7e-6, third pass | 2.0e-6 | 22 065 | 84 | 4 710 (1 075) | 36.4 M |
//! | default defect | ETD4 rtol 7e-6, fourth pass | 2.0e-6 | 22 215 | 84 | 4 770 (1 045) | 33.0 M |
//! | default defect | ETD4 fixed 0.5 ms | 6.4e-2 | 8 080 | 84 | 2 020 (0) | |
//!
//! What changed from "before" (`etd.rs`): the adaptive step is bounded by 0.4/ω of the
//! harmonic forcing and 1.5/|λ| of the slowest mode, unless the remainder's contribution
//! over a step is below 1e-3 of the tolerance (a linear system): without these bounds the
//! O(h³) error estimate, which aliases the remainder's unresolved harmonics, let the step
//! grow to ~0.85 ms at rtol 1e-5 with ten times DOPRI5's global error; with them the
//! tolerance that matches DOPRI5's global error rose from 3e-6 to 7e-6 (rather than 1e-5:
//! a rectangle at 50 rad/s has an error cliff between 1.1e-5 and 1.2e-5, see
//! `tests/model_numerics.rs`), and far fewer steps are rejected. Per step: the forcing's
//! rotor by recurrence, the harmonic particular solution in physical coordinates, the
//! feed system's right-hand side without its excitation ([`OdeSystem::rhs_unforced`], no
//! sine per stage), and the fresh propagators kept out of line (inlined, the compiler
//! evaluated their 12 450 complex exponentials per simulated second speculatively).
//! Criterion (`cargo bench --bench simulate -- simulate_1s`, one core, load 6–7 on the
//! 2-core machine): defect DOPRI5 17.8 / ETD4 8.8 ms, healthy 13.2 / 2.7 ms in one run.
//!
//! Issue 16's fourth pass (same error control, same tolerance): the first step after a
//! breakpoint is at most 1/|λ_max| (`POST_BREAKPOINT_LAMBDA_H` in `etd.rs`; it removed an
//! error cliff in rtol, see `tests/model_numerics.rs`); the inverse iteration that
//! refines the modal basis at each re-linearisation solves through the n×n Schur
//! complement of a second-order linear part and stops at a relative residual of 1e-6;
//! the controller's err^(−1/3) by exp2/log2, not `cbrt`; the per-mode coefficients with
//! one complex exponential, not two; and the ball-pass phase of the feed system without a
//! software `fmod` or `floor` (bit for bit the same, so DOPRI5's output is byte-identical
//! and 6 % cheaper with a defect). Tried there and dropped, by the same measurements: a PI step
//! controller (Gustafsson; β = 0.08 or 0.15, with or without a growth limit of 2) trades
//! rejections for steps at the same number of right-hand sides (22 908 and 26 865 for the
//! defect, against 22 065) and does not move the error cliff; keeping the linear part
//! when it moved by under 1e-3…3e-2 (max-norm, relative) costs more steps than the
//! re-linearisations it saves (healthy at 3e-3: 15 809 right-hand sides, not 8 662); an
//! embedded third-order estimate (ETDRK4 against Cox & Matthews' ETD3RK with one more
//! stage), alone, weighted against the O(h³) one, or only for steps within 1/|λ_max|, lets
//! the global error rise to 1.1e-5–7e-3 (blind to the transients at the edges, like the
//! O(h⁴)/O(h⁵) estimates before); a first-order (Jacobi) update of the modal basis costs
//! as much as refining it; a tolerance of 1e-5 fails one operating point held out for the
//! purpose (an inner-race triangle, 3.4e-6 against DOPRI5's 3.1e-6).
//!
//! ETD4 needs 5–10 times fewer right-hand sides than DOPRI5 at a smaller global error,
//! and 2.2–3.4 times fewer instructions: each of its stages also projects onto the modes
//! and back, and the defect case spends many steps of about 1 µs at each ball's loss and
//! recovery of contact (the force's (δ − H)^1.5 kink, which no breakpoint announces).
//! Fixed steps of 0.5 ms are accurate on the healthy case (order 4: 5.2e-5, 3.3e-6,
//! 2.2e-7 at 1, 0.5, 0.25 ms, `tests/model_numerics.rs`) but not across the ball's
//! unloading at a defect edge, which the error control resolves with steps down to ~1 µs.
//! Its error estimate (against the exponential trapezoid on the same stages) is O(h³);
//! estimates of O(h⁴) and O(h⁵) tried on this branch (the disagreement of the last stage
//! with the first stage of the next step; Simpson's error from a fourth divided difference
//! over this step's and the previous step's stages) were blind to the unresolved
//! harmonics and gave 100–300 times DOPRI5's error. On the library's resonance sweeps
//! (strongly nonlinear near the first mode, where the bearing rows lose contact, and many
//! short integrations) it is still slower than DOPRI5 (`cargo run --release --example
//! sweep_study`: 287 against 205 ms healthy, 277 against 219 ms with the rectangle, in one
//! run, with 13–22 % fewer right-hand sides). DOPRI5 therefore stays the default for
//! `simulate`, sweeps and library builds; `--method etd4` and a grid's `[simulation]
//! method = "etd4"` select the exponential method.
//!
//! The solver returns its [`SolverStats`] with the final state, on success and on failure.
//!
//! # Order across a jump (measured, `tests/model_numerics.rs`)
//! On 100 ms of the paper's default case with a rectangle defect (a ball enters at 35 ms
//! and leaves at 62 ms; its load drops from 22 N to 0 and back), against a DOPRI5 run at
//! rtol 1e-12 with restarts:
//! - RK4 without breakpoints: max error in x 4.7e-10, 2.7e-10, 1.1e-10, 1.5e-10, 2.0e-11 m
//!   for h = 8, 4, 2, 1, 0.5 µs — first order on average (1.1), erratic, as a jump allows;
//! - RK4 with its steps split at the breakpoints: 1.3e-13, 8.2e-15, 5.1e-16, 3.2e-17 m for
//!   h = 8 … 1 µs — order 4.0 at every halving, 10⁴ times more accurate at equal work;
//! - DOPRI5 meets its tolerance either way (global error 3–7·rtol): its error control
//!   detects the jump and shrinks the step there, which costs rejected steps (87 against
//!   41 at rtol 1e-9 over the two jumps); restarts remove that cost and the O(h) error of
//!   a step that straddles a jump undetected.

use serde::{Deserialize, Serialize};

mod dopri5;
mod etd;
pub mod modal;
mod rk4;

pub use modal::ModalError;

/// A harmonic term b·sin(ωt + φ) of a right-hand side, which the exponential integrator
/// integrates exactly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Harmonic<const N: usize> {
    /// b, in the units of y'.
    pub amplitude: [f64; N],
    /// ω, rad/s.
    pub omega_rad_s: f64,
    /// φ, rad.
    pub phase_rad: f64,
}

/// A first-order system y' = f(t, y) of fixed dimension N.
pub trait OdeSystem<const N: usize> {
    /// Evaluate f(t, y) into `dy`.
    ///
    /// `piece_time` names the smooth piece of a piecewise-smooth right-hand side to use:
    /// the integrator passes a time inside the current step, where no breakpoint lies, and
    /// the system evaluates that piece's formula at `t` — so that every stage of a step
    /// sees the same smooth function, even a stage that falls on the breakpoint that ends
    /// the step. A system without breakpoints ignores it.
    fn rhs(&self, t: f64, y: &[f64; N], dy: &mut [f64; N], piece_time: f64);

    /// The first time strictly after `t` at which the right-hand side is not smooth, or
    /// infinity. The adaptive integrator ends a step there and restarts.
    fn next_breakpoint(&self, _t: f64) -> f64 {
        f64::INFINITY
    }

    /// The linear part A of f for the exponential integrator, row-major
    /// (`a[i][j]` ≈ ∂fᵢ/∂yⱼ), for the stretch of time around `t` on the smooth piece named
    /// by `piece_time`: a Jacobian at a reference state, exact or approximate (the
    /// integrator treats f − A·y explicitly, so A only has to hold the stiff part). `None`
    /// (the default): the system has none, and the exponential method refuses it.
    fn linear_part(&self, _t: f64, _piece_time: f64) -> Option<[[f64; N]; N]> {
        None
    }

    /// A harmonic forcing b·sin(ωt + φ) that f contains, if any: the exponential
    /// integrator then integrates it exactly with the linear part.
    fn harmonic_forcing(&self) -> Option<Harmonic<N>> {
        None
    }

    /// f(t, y) less the harmonic forcing of [`OdeSystem::harmonic_forcing`] into `dy`,
    /// returning `true`, for a system that can leave the forcing out more cheaply than
    /// evaluate it (the exponential integrator integrates it exactly and needs only the
    /// rest). The default evaluates the whole f and returns `false`.
    fn rhs_unforced(&self, t: f64, y: &[f64; N], dy: &mut [f64; N], piece_time: f64) -> bool {
        self.rhs(t, y, dy, piece_time);
        false
    }
}

/// Which integrator to use.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "method")]
pub enum Method {
    /// Classical RK4 with a fixed step.
    Rk4 {
        /// Step, s.
        step_s: f64,
        /// Split steps at the system's breakpoints. Off for the paper's plain RK4.
        breakpoints: bool,
    },
    /// Dormand–Prince 5(4) with error control.
    Dopri5 {
        /// Relative tolerance.
        rtol: f64,
        /// Honour the system's breakpoints (restart there). On by default.
        breakpoints: bool,
    },
    /// Exponential Runge–Kutta (ETDRK4) in the modal coordinates of the system's linear
    /// part, with error control: the stiff modes are propagated exactly, so the step
    /// follows the accuracy of the nonlinear rest, not the stability of the fastest mode.
    /// Needs [`OdeSystem::linear_part`].
    Etd4 {
        /// Relative tolerance of the local error estimate (an O(h³) estimate: see the
        /// comparison in this module's docs for the global error it gives).
        rtol: f64,
        /// Honour the system's breakpoints (restart there).
        breakpoints: bool,
    },
    /// ETDRK4 with a fixed step (for convergence studies).
    Etd4Fixed {
        /// Step, s.
        step_s: f64,
        /// Land on the system's breakpoints.
        breakpoints: bool,
    },
}

impl Default for Method {
    fn default() -> Self {
        Method::Dopri5 {
            rtol: 1e-6,
            breakpoints: true,
        }
    }
}

/// Options of a solve.
#[derive(Debug, Clone, PartialEq)]
pub struct SolverOptions<const N: usize> {
    /// Method and its main parameter.
    pub method: Method,
    /// Absolute tolerance per component (adaptive method), in the component's units.
    pub atol: [f64; N],
    /// Largest step, s (default: infinity).
    pub max_step_s: f64,
    /// Give up after this many steps (default 100 million).
    pub max_steps: u64,
    /// Exponential methods: re-evaluate the linear part this often, s (default 20 ms; it
    /// is re-evaluated at every breakpoint too).
    pub relinearize_s: f64,
}

impl<const N: usize> SolverOptions<N> {
    /// Options for `method` with absolute tolerances `atol`.
    pub fn new(method: Method, atol: [f64; N]) -> Self {
        SolverOptions {
            method,
            atol,
            max_step_s: f64::INFINITY,
            max_steps: 100_000_000,
            relinearize_s: 0.02,
        }
    }
}

/// Uniform sample times t_k = `start_s` + k / `rate_hz`, k = 0..`count`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sampling {
    /// First sample time, s.
    pub start_s: f64,
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// Number of samples.
    pub count: usize,
}

impl Sampling {
    /// Time of sample `k`, s.
    #[inline]
    pub fn time(&self, k: usize) -> f64 {
        self.start_s + k as f64 / self.rate_hz
    }

    /// Time of the last sample (the end of the integration), s.
    pub fn end_s(&self) -> f64 {
        if self.count == 0 {
            self.start_s
        } else {
            self.time(self.count - 1)
        }
    }
}

/// Work done by a solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct SolverStats {
    /// Accepted steps.
    pub steps: u64,
    /// Rejected steps (adaptive method).
    pub rejected_steps: u64,
    /// Right-hand-side evaluations.
    pub rhs_evaluations: u64,
    /// Breakpoints at which the integration was restarted.
    pub breakpoint_restarts: u64,
    /// Evaluations and modal decompositions of the linear part (exponential method).
    #[serde(default)]
    pub linearizations: u64,
}

/// The end of a solve.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution<const N: usize> {
    /// Time reached, s.
    pub t_s: f64,
    /// State at `t_s`.
    pub y: [f64; N],
    /// Statistics.
    pub stats: SolverStats,
}

/// A solve that could not finish. Each variant carries the statistics so far.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolveError {
    /// The adaptive step fell below round-off at `time_s`.
    #[error(
        "step size {step_s:e} s too small at t = {time_s} s (stiff, or a singular right-hand side)"
    )]
    StepSizeTooSmall {
        /// Where.
        time_s: f64,
        /// The step.
        step_s: f64,
        /// Work so far.
        stats: SolverStats,
    },
    /// More than `max_steps` steps.
    #[error("gave up after {steps} steps at t = {time_s} s")]
    TooManySteps {
        /// Where.
        time_s: f64,
        /// The limit.
        steps: u64,
        /// Work so far.
        stats: SolverStats,
    },
    /// The state became NaN or infinite: the fixed step is unstable, or the model diverged.
    #[error("the solution became non-finite at t = {time_s} s (for RK4: the step is above the stability limit of the fastest mode)")]
    NonFinite {
        /// Where.
        time_s: f64,
        /// Work so far.
        stats: SolverStats,
    },
    /// Options outside their range.
    #[error("solver option {what} = {value}: expected {expected}")]
    BadOption {
        /// Which option.
        what: &'static str,
        /// Its value.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
}

/// Integrate `sys` from (`t0`, `y0`) to the last sample time, calling `sink(k, t_k, y(t_k))`
/// for every sample in order. Samples before `t0` are an error; a sample at `t0` gets `y0`.
///
/// # Errors
/// [`SolveError`], with the statistics of the work done.
pub fn integrate<const N: usize, S, F>(
    sys: &S,
    t0: f64,
    y0: [f64; N],
    sampling: &Sampling,
    opts: &SolverOptions<N>,
    sink: F,
) -> Result<Solution<N>, SolveError>
where
    S: OdeSystem<N> + ?Sized,
    F: FnMut(usize, f64, &[f64; N]),
{
    if !(sampling.rate_hz.is_finite() && sampling.rate_hz > 0.0) {
        return Err(SolveError::BadOption {
            what: "sample rate (Hz)",
            value: sampling.rate_hz,
            expected: "a finite rate > 0",
        });
    }
    if sampling.start_s.is_nan() || sampling.start_s < t0 {
        return Err(SolveError::BadOption {
            what: "first sample time (s)",
            value: sampling.start_s,
            expected: "at or after the start of the integration",
        });
    }
    match opts.method {
        Method::Rk4 {
            step_s,
            breakpoints,
        } => {
            if !(step_s.is_finite() && step_s > 0.0) {
                return Err(SolveError::BadOption {
                    what: "RK4 step (s)",
                    value: step_s,
                    expected: "a finite step > 0",
                });
            }
            rk4::integrate(
                sys,
                t0,
                y0,
                sampling,
                step_s,
                breakpoints,
                opts.max_steps,
                sink,
            )
        }
        Method::Dopri5 { rtol, breakpoints } => {
            if !(rtol.is_finite() && rtol > 1e-15 && rtol < 1.0) {
                return Err(SolveError::BadOption {
                    what: "relative tolerance",
                    value: rtol,
                    expected: "a tolerance in (1e-15, 1)",
                });
            }
            if let Some(a) = opts.atol.iter().find(|a| !(a.is_finite() && **a > 0.0)) {
                return Err(SolveError::BadOption {
                    what: "absolute tolerance",
                    value: *a,
                    expected: "finite tolerances > 0",
                });
            }
            dopri5::integrate(sys, t0, y0, sampling, opts, rtol, breakpoints, sink)
        }
        Method::Etd4 { rtol, breakpoints } => {
            if !(rtol.is_finite() && rtol > 1e-15 && rtol < 1.0) {
                return Err(SolveError::BadOption {
                    what: "relative tolerance",
                    value: rtol,
                    expected: "a tolerance in (1e-15, 1)",
                });
            }
            check_etd(opts)?;
            etd::integrate(
                sys,
                t0,
                y0,
                sampling,
                opts,
                etd::Stepping::Adaptive { rtol },
                breakpoints,
                opts.relinearize_s,
                sink,
            )
        }
        Method::Etd4Fixed {
            step_s,
            breakpoints,
        } => {
            if !(step_s.is_finite() && step_s > 0.0) {
                return Err(SolveError::BadOption {
                    what: "ETD4 step (s)",
                    value: step_s,
                    expected: "a finite step > 0",
                });
            }
            check_etd(opts)?;
            etd::integrate(
                sys,
                t0,
                y0,
                sampling,
                opts,
                etd::Stepping::Fixed { step_s },
                breakpoints,
                opts.relinearize_s,
                sink,
            )
        }
    }
}

fn check_etd<const N: usize>(opts: &SolverOptions<N>) -> Result<(), SolveError> {
    if let Some(a) = opts.atol.iter().find(|a| !(a.is_finite() && **a > 0.0)) {
        return Err(SolveError::BadOption {
            what: "absolute tolerance",
            value: *a,
            expected: "finite tolerances > 0",
        });
    }
    if !(opts.relinearize_s.is_finite() && opts.relinearize_s > 0.0) {
        return Err(SolveError::BadOption {
            what: "re-linearisation interval (s)",
            value: opts.relinearize_s,
            expected: "a finite interval > 0",
        });
    }
    Ok(())
}

/// Hand `sink` every sample at or before `t0` (they all get `y0`); returns the index of the
/// first sample still to come.
pub(crate) fn emit_initial<const N: usize, F: FnMut(usize, f64, &[f64; N])>(
    sampling: &Sampling,
    t0: f64,
    y0: &[f64; N],
    sink: &mut F,
) -> usize {
    let mut k = 0usize;
    while k < sampling.count && sampling.time(k) <= t0 {
        sink(k, sampling.time(k), y0);
        k += 1;
    }
    k
}

/// Cubic Hermite interpolation between (y0, f0) at θ = 0 and (y1, f1) at θ = 1 over a step
/// of length h; O(h⁴) accurate, so RK4's order survives interpolation.
#[inline]
pub(crate) fn hermite<const N: usize>(
    theta: f64,
    h: f64,
    y0: &[f64; N],
    f0: &[f64; N],
    y1: &[f64; N],
    f1: &[f64; N],
) -> [f64; N] {
    let t2 = theta * theta;
    let t3 = t2 * theta;
    let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
    let h10 = t3 - 2.0 * t2 + theta;
    let h01 = -2.0 * t3 + 3.0 * t2;
    let h11 = t3 - t2;
    let mut out = [0.0; N];
    for i in 0..N {
        out[i] = h00 * y0[i] + h10 * h * f0[i] + h01 * y1[i] + h11 * h * f1[i];
    }
    out
}

#[cfg(test)]
mod tests;
