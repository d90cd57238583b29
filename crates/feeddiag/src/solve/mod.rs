//! Integrators for systems of ordinary differential equations, independent of the physics.
//!
//! A system implements [`OdeSystem`]; an integrator advances it from a start state and hands
//! the state at uniformly spaced sample times to a sink. Two methods:
//! - [`Method::Rk4`], the classical fixed-step Runge–Kutta of the paper (Sect. 3.2), with
//!   cubic Hermite interpolation to the sample times;
//! - [`Method::Dopri5`], the Dormand–Prince 5(4) embedded pair with error control, FSAL,
//!   Hairer's 4th-order dense output, and restarts at breakpoints the system announces.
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
mod rk4;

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
}

impl<const N: usize> SolverOptions<N> {
    /// Options for `method` with absolute tolerances `atol`.
    pub fn new(method: Method, atol: [f64; N]) -> Self {
        SolverOptions {
            method,
            atol,
            max_step_s: f64::INFINITY,
            max_steps: 100_000_000,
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
    }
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
