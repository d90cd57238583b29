//! Amplitude–frequency curves (Sect. 3.2, Figs 12–23): the response of x (Eqs 31–33) to
//! F(t) = F0·sin(2πft) stepped across a band of f, each point continuing from the previous
//! point's final vibration state, as on a shaker.
//!
//! At each frequency the model first runs for the time the slowest linearised mode needs
//! to decay to `rel_tol` (T = ln(1/rel_tol)/min ζ_i·ω_i, from the modal analysis at X0),
//! so that every point is measured at the same nut positions — the model is time-varying
//! and a curve whose points were measured at different nut positions would scatter. Then
//! it runs window after window (at least three) until the transient has died out by one
//! of two stated criteria, and the last window is the measurement:
//! - **agreed**: two successive windows agree (RMS and PtP within `rel_tol`);
//! - **drift-limited**: the change between successive windows has stopped decaying (it is
//!   at least [`DRIFT_RATIO`] of the change before). A free transient decays geometrically
//!   from window to window (by e^{−ζωW}, about 0.07 for the first mode over 0.14 s); what
//!   remains is the parametric drift of the model itself — the nut feeds at V = ω_n·P/2π
//!   and K_s(t) of Eq 26 softens, so the response drifts by about 1 % per window far from
//!   resonance and by several per cent near it. No window ever agrees with the next there,
//!   and waiting longer only moves the nut further from X0. The drift is reported.
//!
//! A window holds whole periods of BPFO, and of the excitation to within a stated
//! residual, and has the same length at every frequency. As in the paper every point
//! starts with the nut at X0: continuation carries the vibration state (and time runs on,
//! so the balls keep their angles and the force its phase), not the nut's travel.

use serde::{Deserialize, Serialize};

use crate::features::time::TimeFeatures;
use crate::machine::Derived;
use crate::model::{FeedSystem, Problem, ProblemError};
use crate::simulate::SimulationSpec;
use crate::solve::{integrate, Method, Sampling, SolveError, SolverOptions};

/// Direction of a sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Increasing frequency.
    Up,
    /// Decreasing frequency.
    Down,
}

/// How the measurement window is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum WindowRule {
    /// The shortest whole number of BPFO periods at least `min_s` long, the same at every
    /// frequency (the model drifts with the nut, so every point must average over the
    /// same span). The excitation's partial period at the window's end biases the mean
    /// square by at most 1/(4π·f·W) (under 0.1 % for f·W > 80).
    WholePeriods {
        /// Shortest window, s.
        min_s: f64,
    },
    /// A stated window length, s.
    Fixed {
        /// Window length, s.
        length_s: f64,
    },
}

/// A change between windows at least this fraction of the change before it has stopped
/// decaying: the transient is gone and the rest is drift.
pub const DRIFT_RATIO: f64 = 0.5;

/// Why a point's measurement was taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SettleReason {
    /// Two successive windows agreed within the tolerance.
    Agreed,
    /// The change between windows stopped decaying: only the model's drift remains.
    DriftLimited,
    /// Neither within the allowed windows: not settled.
    MaxWindows,
    /// Not simulated: formed in closed form from the linearised system
    /// ([`super::linear`]), far from its natural frequencies ([`LinearRule`]).
    Linear,
}

/// Which points of a sweep are formed in closed form from the linearised system
/// ([`super::linear::Linearised`]) instead of simulated: those whose linear amplification
/// |Q3(f)|/|Q3(0)| (nut at X0) is below `below`, within `scope`. Far from resonance the
/// response is nearly linear and such a point costs nothing; near it (where the contacts
/// are strongly nonlinear, and jumps and fault-induced resonances arise) every point is
/// simulated and continued from its predecessor as before.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LinearRule {
    /// Amplification below which a point is formed in closed form (> 1).
    pub below: f64,
    /// Where in the sweep.
    pub scope: LinearScope,
}

/// Where a [`LinearRule`] applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LinearScope {
    /// Only after the last point (in sweep order) at or above the bound: no simulated
    /// point continues from a closed-form one, so every simulated point is the same
    /// computation, bit for bit, as in the sweep without the rule.
    #[default]
    Tail,
    /// Every point under the bound; the first simulated point after closed-form ones
    /// continues from their steady linear state (and the time they stand for). The
    /// simulated points then differ from the sweep without the rule: near resonance
    /// the up-sweep's branch depends on that history.
    Everywhere,
}

/// Settings of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepSpec {
    /// First excitation frequency, Hz.
    pub from_hz: f64,
    /// Last excitation frequency, Hz (inclusive, to within half a step).
    pub to_hz: f64,
    /// Frequency step, Hz (> 0).
    pub step_hz: f64,
    /// Window rule.
    pub window: WindowRule,
    /// Two successive windows agree when their RMS and PtP differ by less than this
    /// fraction.
    pub rel_tol: f64,
    /// Windows simulated at one frequency before the point is reported as not settled
    /// (the first point, from rest, gets twice as many).
    pub max_windows: usize,
    /// Sample rate of the windows, Hz.
    pub sample_rate_hz: f64,
    /// Integrator.
    pub method: Method,
}

impl Default for SweepSpec {
    /// 50–400 Hz by 1 Hz, windows ≥ 0.1 s, 1 % agreement, at most 8 windows, 10 kHz,
    /// DOPRI5 at rtol 1e-6.
    fn default() -> Self {
        SweepSpec {
            from_hz: 50.0,
            to_hz: 400.0,
            step_hz: 1.0,
            window: WindowRule::WholePeriods { min_s: 0.1 },
            rel_tol: 0.01,
            max_windows: 8,
            sample_rate_hz: 10_000.0,
            method: Method::default(),
        }
    }
}

/// One point of an amplitude–frequency curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepPoint {
    /// Excitation frequency, Hz.
    pub frequency_hz: f64,
    /// Sweep direction that produced the point.
    pub direction: Direction,
    /// RMS of x over the measurement window (Eq 31), m.
    pub rms_m: f64,
    /// PtP of x over the window (Eq 32), m.
    pub ptp_m: f64,
    /// All time features of x over the window.
    pub features: TimeFeatures,
    /// Windows simulated at this frequency (the last is the measurement).
    pub windows: usize,
    /// Whether the transient died out by either criterion.
    pub settled: bool,
    /// Which criterion ended the settling.
    pub settle_reason: SettleReason,
    /// Relative change of RMS and PtP (the larger) between the last two windows: the
    /// drift per window where drift-limited.
    pub last_change: f64,
    /// Window length, s.
    pub window_s: f64,
    /// Nut positions covered by the measurement window, m.
    pub nut_span_m: [f64; 2],
    /// Right-hand-side evaluations spent on this point.
    pub rhs_evaluations: u64,
}

/// A sweep that could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SweepError {
    /// The problem is invalid.
    #[error(transparent)]
    Problem(#[from] ProblemError),
    /// The machine's linearisation failed.
    #[error(transparent)]
    Machine(#[from] crate::machine::MachineError),
    /// The solver failed at a frequency.
    #[error("at {frequency_hz} Hz: {source}")]
    Solve {
        /// Where.
        frequency_hz: f64,
        /// Why.
        #[source]
        source: SolveError,
    },
    /// A sweep setting out of range.
    #[error("sweep {field} = {value}: expected {expected}")]
    OutOfRange {
        /// Which setting.
        field: &'static str,
        /// The value.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
}

impl SweepSpec {
    /// The excitation frequencies in `direction` order.
    ///
    /// # Errors
    /// [`SweepError::OutOfRange`] for a bad range or step, or more than 100 000 points.
    pub fn frequencies(&self, direction: Direction) -> Result<Vec<f64>, SweepError> {
        let bad = |field, value, expected| SweepError::OutOfRange {
            field,
            value,
            expected,
        };
        if !(self.from_hz.is_finite() && self.from_hz > 0.0) {
            return Err(bad("--from", self.from_hz, "a frequency > 0 Hz"));
        }
        if !(self.to_hz.is_finite() && self.to_hz >= self.from_hz) {
            return Err(bad("--to", self.to_hz, "a frequency >= --from"));
        }
        if !(self.step_hz.is_finite() && self.step_hz > 0.0) {
            return Err(bad("--step", self.step_hz, "a step > 0 Hz"));
        }
        // Counted as a float first: a tiny step over a wide band would overflow usize.
        let points = ((self.to_hz - self.from_hz) / self.step_hz + 0.5).floor() + 1.0;
        if points.is_nan() || points > 100_000.0 {
            return Err(bad("--step", self.step_hz, "at most 100000 points"));
        }
        let n = points as usize;
        if !(self.rel_tol.is_finite() && self.rel_tol > 0.0 && self.rel_tol < 1.0) {
            return Err(bad(
                "settle tolerance",
                self.rel_tol,
                "a fraction in (0, 1)",
            ));
        }
        if self.max_windows < 2 {
            return Err(bad("max windows", self.max_windows as f64, "at least 2"));
        }
        let mut f: Vec<f64> = (0..n)
            .map(|k| self.from_hz + k as f64 * self.step_hz)
            .collect();
        if direction == Direction::Down {
            f.reverse();
        }
        Ok(f)
    }

    /// The measurement window at excitation `f_hz` with ball-pass frequency `bpfo_hz`:
    /// (length s, the excitation's residual partial period, i.e. the distance of f·W from
    /// a whole number).
    pub fn window_at(&self, f_hz: f64, bpfo_hz: f64) -> (f64, f64) {
        let w = match self.window {
            WindowRule::Fixed { length_s } => length_s,
            WindowRule::WholePeriods { min_s } => {
                if bpfo_hz > 0.0 {
                    (min_s * bpfo_hz).ceil().max(1.0) / bpfo_hz
                } else {
                    min_s
                }
            }
        };
        let c = f_hz * w;
        (w, (c - c.round()).abs())
    }
}

/// Sweep `problem` in `direction`, calling `progress()` after each point.
///
/// # Errors
/// [`SweepError`] for an invalid problem or sweep, or a solver failure.
pub fn sweep(
    problem: &Problem,
    spec: &SweepSpec,
    direction: Direction,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<SweepPoint>, SweepError> {
    sweep_with(problem, spec, direction, None, progress)
}

/// [`sweep`] with the points that `linear` selects formed in closed form (every point
/// simulated, exactly as [`sweep`], when `None`). A closed-form point is the steady
/// linear response over the window the simulation would measure when it settles at
/// the least number of windows (the third, after the modal settling time), and time
/// runs on by as much.
///
/// # Errors
/// As [`sweep`]; [`SweepError::OutOfRange`] for a rule's bound not above 1.
pub fn sweep_with(
    problem: &Problem,
    spec: &SweepSpec,
    direction: Direction,
    linear: Option<LinearRule>,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<SweepPoint>, SweepError> {
    let freqs = spec.frequencies(direction)?;
    if let Some(r) = linear {
        if !(r.below.is_finite() && r.below > 1.0) {
            return Err(SweepError::OutOfRange {
                field: "linear amplification bound",
                value: r.below,
                expected: "a factor > 1",
            });
        }
    }
    if !(spec.sample_rate_hz.is_finite() && spec.sample_rate_hz >= 100.0) {
        return Err(SweepError::OutOfRange {
            field: "sample rate (Hz)",
            value: spec.sample_rate_hz,
            expected: "a rate >= 100 Hz",
        });
    }
    let shaft_hz = problem.operating.motor_speed_rad_s / (2.0 * std::f64::consts::PI);
    let bpfo = problem
        .machine
        .bearing_geometry()
        .fault_frequencies(shaft_hz)
        .bpfo_hz;
    let settle_s = modal_settle_time(problem, spec.rel_tol)?;
    let mut state = [0.0; 6];
    let mut points = Vec::with_capacity(freqs.len());
    let atol = SimulationSpec {
        method: spec.method,
        ..SimulationSpec::default()
    }
    .atol();
    let opts = SolverOptions::new(spec.method, atol);
    // Time runs on from point to point, so the balls keep their angles and the force its
    // phase; only the nut returns to X0 at each point.
    let mut t_point = 0.0f64;
    let mut phase = problem.operating.excitation_phase_rad;
    let mut w_prev: Option<f64> = None;
    let lin = match linear {
        Some(r) => Some((super::linear::Linearised::new(&problem.machine)?, r)),
        None => None,
    };
    let x0 = problem.machine.screw.nut_start_m;
    let mut closed: Vec<bool> = freqs
        .iter()
        .map(|&f| {
            lin.as_ref()
                .is_some_and(|(l, r)| l.amplification(x0, f).is_some_and(|a| a < r.below))
        })
        .collect();
    if linear.is_some_and(|r| r.scope == LinearScope::Tail) {
        if let Some(last) = closed.iter().rposition(|c| !c) {
            closed[..=last].fill(false);
        }
    }
    // A warm-up point at the first frequency, from rest, is run and discarded: every
    // reported point then continues from a settled state at the same nut positions. It
    // is simulated even when the points are formed in closed form: the time it takes
    // sets the phase of the balls against the excitation at every later point, which a
    // simulated point near resonance depends on.
    let schedule = freqs
        .first()
        .copied()
        .into_iter()
        .chain(freqs.iter().copied());
    for (i, f) in schedule.enumerate() {
        let warming = i == 0;
        let k = i.saturating_sub(1);
        let w_exc = 2.0 * std::f64::consts::PI * f;
        if let Some(wp) = w_prev {
            phase = (phase + (wp - w_exc) * t_point).rem_euclid(2.0 * std::f64::consts::PI);
        }
        w_prev = Some(w_exc);
        let mut p = problem.clone();
        p.operating.excitation_hz = f;
        p.operating.excitation_phase_rad = phase;
        p.operating.nut_start_time_s = t_point;
        let sys = FeedSystem::new(&p)?;
        let (w, _) = spec.window_at(f, bpfo);
        let n = (w * spec.sample_rate_hz).round().max(2.0) as usize;
        if let (false, true, Some((l, _))) = (warming, closed[k], lin.as_ref()) {
            let (pt, y, t_end) = linear_point(l, &p, &sys, spec, settle_s, w, n, direction)?;
            state = y;
            t_point = t_end;
            points.push(pt);
            progress();
            continue;
        }
        // The first point starts from rest and gets twice the windows.
        let max_windows = if warming {
            2 * spec.max_windows
        } else {
            spec.max_windows
        }
        .max(3);
        // Keep the nut on the screw: clamp the number of windows to the travel left.
        let v = p.machine.feed_speed_m_s(p.operating.motor_speed_rad_s);
        let travel_windows = if v > 0.0 {
            let room = (p.machine.screw.length_m - p.machine.screw.nut_start_m) / v;
            ((room - (settle_s - w).max(0.0)) / w).floor().max(0.0) as usize
        } else {
            usize::MAX
        };
        let max_windows = max_windows.min(travel_windows);
        if max_windows < 3 {
            p.check_travel(t_point + settle_s + 2.0 * w)?;
        }
        let mut t0 = t_point;
        let mut y = state;
        let mut rhs = 0u64;
        let pre = (settle_s - w).max(0.0);
        if pre > 0.0 {
            let n_pre = (pre * spec.sample_rate_hz).round().max(1.0) as usize;
            let sampling = Sampling {
                start_s: t_point + n_pre as f64 / spec.sample_rate_hz,
                rate_hz: spec.sample_rate_hz,
                count: 1,
            };
            let sol = integrate(&sys, t0, y, &sampling, &opts, |_, _, _| {}).map_err(|source| {
                SweepError::Solve {
                    frequency_hz: f,
                    source,
                }
            })?;
            rhs += sol.stats.rhs_evaluations;
            t0 = sol.t_s;
            y = sol.y;
        }
        let t_win = t0;
        let mut prev: Option<TimeFeatures> = None;
        let mut prev_change = f64::INFINITY;
        let mut x = vec![0.0; n];
        let mut point = None;
        for j in 0..max_windows {
            let sampling = Sampling {
                start_s: t_win
                    + if j == 0 {
                        0.0
                    } else {
                        (j * n) as f64 / spec.sample_rate_hz
                    },
                rate_hz: spec.sample_rate_hz,
                count: n,
            };
            let sol = integrate(&sys, t0, y, &sampling, &opts, |k, _, s| x[k] = s[2]).map_err(
                |source| SweepError::Solve {
                    frequency_hz: f,
                    source,
                },
            )?;
            rhs += sol.stats.rhs_evaluations;
            t0 = sol.t_s;
            y = sol.y;
            let feat = TimeFeatures::compute(&x).map_err(|_| SweepError::Solve {
                frequency_hz: f,
                source: SolveError::NonFinite {
                    time_s: t0,
                    stats: sol.stats,
                },
            })?;
            if let Some(pf) = prev {
                let change = rel_change(feat.rms, pf.rms).max(rel_change(feat.ptp, pf.ptp));
                let reason = if j < 2 {
                    None
                } else if change < spec.rel_tol {
                    Some(SettleReason::Agreed)
                } else if change >= DRIFT_RATIO * prev_change {
                    Some(SettleReason::DriftLimited)
                } else if j + 1 == max_windows {
                    Some(SettleReason::MaxWindows)
                } else {
                    None
                };
                if let Some(reason) = reason {
                    let start = sampling.start_s;
                    point = Some(SweepPoint {
                        frequency_hz: f,
                        direction,
                        rms_m: feat.rms,
                        ptp_m: feat.ptp,
                        features: feat,
                        windows: j + 1,
                        settled: reason != SettleReason::MaxWindows,
                        settle_reason: reason,
                        last_change: change,
                        window_s: w,
                        nut_span_m: [sys.nut_position(start), sys.nut_position(t0)],
                        rhs_evaluations: rhs,
                    });
                    break;
                }
                prev_change = change;
            }
            prev = Some(feat);
        }
        state = y;
        t_point = t0;
        if warming {
            continue;
        }
        if let Some(pt) = point {
            points.push(pt);
        }
        progress();
    }
    Ok(points)
}

/// The closed-form point of `p` (its excitation, phase and nut start as the sweep set
/// them): the steady linear response sampled over the window a simulated point measures
/// when it settles at the least number of windows (after `settle_s − w` of settling,
/// the third window of `n` samples), with the state and time at its last sample.
#[allow(clippy::too_many_arguments)]
fn linear_point(
    l: &super::linear::Linearised,
    p: &Problem,
    sys: &FeedSystem,
    spec: &SweepSpec,
    settle_s: f64,
    w: f64,
    n: usize,
    direction: Direction,
) -> Result<(SweepPoint, [f64; 6], f64), SweepError> {
    const WINDOWS: usize = 3;
    let fs = spec.sample_rate_hz;
    let f = p.operating.excitation_hz;
    let t_point = p.operating.nut_start_time_s;
    let pre = (settle_s - w).max(0.0);
    let t_win = if pre > 0.0 {
        t_point + (pre * fs).round().max(1.0) / fs
    } else {
        t_point
    };
    let sampling = Sampling {
        start_s: t_win + ((WINDOWS - 1) * n) as f64 / fs,
        rate_hz: fs,
        count: n,
    };
    let t_end = sampling.end_s();
    p.check_travel(t_end)?;
    let omega = 2.0 * std::f64::consts::PI * f;
    let (f0, phase) = (p.operating.force_n, p.operating.excitation_phase_rad);
    let fail = || SweepError::Solve {
        frequency_hz: f,
        source: SolveError::NonFinite {
            time_s: t_end,
            stats: Default::default(),
        },
    };
    let x = l
        .nut_response(omega, f0, phase, (0..n).map(|k| sampling.time(k)), |t| {
            sys.nut_position(t)
        })
        .ok_or_else(fail)?;
    let feat = TimeFeatures::compute(&x).map_err(|_| fail())?;
    let y = l
        .state(sys.nut_position(t_end), omega, f0, phase, t_end)
        .ok_or_else(fail)?;
    Ok((
        SweepPoint {
            frequency_hz: f,
            direction,
            rms_m: feat.rms,
            ptp_m: feat.ptp,
            features: feat,
            windows: 0,
            settled: true,
            settle_reason: SettleReason::Linear,
            last_change: 0.0,
            window_s: w,
            nut_span_m: [sys.nut_position(sampling.start_s), sys.nut_position(t_end)],
            rhs_evaluations: 0,
        },
        y,
        t_end,
    ))
}

/// T = ln(1/tol) / min_i ζ_i·ω_i: the time the slowest linearised mode (at X0) needs to
/// decay to `tol` of its amplitude, s.
///
/// # Errors
/// A machine whose linearisation fails.
pub fn modal_settle_time(problem: &Problem, tol: f64) -> Result<f64, SweepError> {
    let m = &problem.machine;
    let modal = Derived::new(m)?.modal(m, m.screw.nut_start_m)?;
    let rate = modal
        .natural_frequencies_hz
        .iter()
        .zip(&modal.damping_ratios)
        .map(|(f, z)| 2.0 * std::f64::consts::PI * f * z)
        .fold(f64::INFINITY, f64::min);
    if !(rate.is_finite() && rate > 0.0) {
        return Err(SweepError::OutOfRange {
            field: "modal damping",
            value: rate,
            expected: "damped modes (a machine with zero damping never settles)",
        });
    }
    Ok((1.0 / tol).ln() / rate)
}

fn rel_change(a: f64, b: f64) -> f64 {
    let s = a.abs().max(b.abs());
    if s == 0.0 {
        0.0
    } else {
        (a - b).abs() / s
    }
}
