//! Dormand–Prince 5(4) with error control (Hairer, Nørsett & Wanner, *Solving ODEs I*,
//! II.4–5): FSAL, PI step-size control, 4th-order dense output, and restarts at breakpoints.

use super::{emit_initial, OdeSystem, Sampling, Solution, SolveError, SolverOptions, SolverStats};

const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

const SAFETY: f64 = 0.9;
const BETA: f64 = 0.04;
const EXPO1: f64 = 0.2 - BETA * 0.75;
const FAC_MIN: f64 = 0.2; // h may shrink by at most 5x per step
const FAC_MAX: f64 = 10.0; // and grow by at most 10x

#[allow(clippy::too_many_arguments)]
pub(super) fn integrate<const N: usize, S, F>(
    sys: &S,
    t0: f64,
    y0: [f64; N],
    sampling: &Sampling,
    opts: &SolverOptions<N>,
    rtol: f64,
    use_breakpoints: bool,
    mut sink: F,
) -> Result<Solution<N>, SolveError>
where
    S: OdeSystem<N> + ?Sized,
    F: FnMut(usize, f64, &[f64; N]),
{
    let mut stats = SolverStats::default();
    let t_end = sampling.end_s();
    let atol = &opts.atol;
    let mut t = t0;
    let mut y = y0;
    let mut k = emit_initial(sampling, t0, &y, &mut sink);
    if k >= sampling.count {
        return Ok(Solution { t_s: t, y, stats });
    }
    let mut next_bp = if use_breakpoints {
        sys.next_breakpoint(t)
    } else {
        f64::INFINITY
    };
    let h_max = opts.max_step_s.min(t_end - t0).max(f64::MIN_POSITIVE);

    let mut k1 = [0.0; N];
    let piece0 = if use_breakpoints {
        piece_time(t, t + 1e-9_f64.min(0.5 * (next_bp - t)))
    } else {
        t
    };
    sys.rhs(t, &y, &mut k1, piece0);
    stats.rhs_evaluations += 1;
    let mut h = initial_step(
        sys,
        t,
        &y,
        &k1,
        atol,
        rtol,
        h_max.min(next_bp - t),
        &mut stats,
    );
    let mut fac_old = 1e-4_f64;
    let mut last_rejected = false;
    let (mut k2, mut k3, mut k4, mut k5, mut k6, mut k7) =
        ([0.0; N], [0.0; N], [0.0; N], [0.0; N], [0.0; N], [0.0; N]);
    let mut tmp = [0.0; N];
    let mut y1 = [0.0; N];

    loop {
        if stats.steps + stats.rejected_steps >= opts.max_steps {
            return Err(SolveError::TooManySteps {
                time_s: t,
                steps: opts.max_steps,
                stats,
            });
        }
        // Never step across the end or a breakpoint; land on them exactly.
        let target = t_end.min(next_bp);
        let mut to_target = false;
        if t + 1.01 * h >= target {
            h = target - t;
            to_target = true;
        }
        if h < 16.0 * f64::EPSILON * t.abs().max(1e-300) {
            return Err(SolveError::StepSizeTooSmall {
                time_s: t,
                step_s: h,
                stats,
            });
        }
        let pt = piece_time(t, t + h);
        let pc = |tc: f64| if use_breakpoints { pt } else { tc };
        for i in 0..N {
            tmp[i] = y[i] + h * A21 * k1[i];
        }
        sys.rhs(t + C2 * h, &tmp, &mut k2, pc(t + C2 * h));
        for i in 0..N {
            tmp[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i]);
        }
        sys.rhs(t + C3 * h, &tmp, &mut k3, pc(t + C3 * h));
        for i in 0..N {
            tmp[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
        }
        sys.rhs(t + C4 * h, &tmp, &mut k4, pc(t + C4 * h));
        for i in 0..N {
            tmp[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
        }
        sys.rhs(t + C5 * h, &tmp, &mut k5, pc(t + C5 * h));
        for i in 0..N {
            tmp[i] =
                y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
        }
        let t_new = if to_target { target } else { t + h };
        sys.rhs(t_new, &tmp, &mut k6, pc(t_new));
        for i in 0..N {
            y1[i] =
                y[i] + h * (A71 * k1[i] + A73 * k3[i] + A74 * k4[i] + A75 * k5[i] + A76 * k6[i]);
        }
        sys.rhs(t_new, &y1, &mut k7, pc(t_new));
        stats.rhs_evaluations += 6;

        let mut err = 0.0;
        for i in 0..N {
            let e =
                h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
            let sc = atol[i] + rtol * y[i].abs().max(y1[i].abs());
            err += (e / sc) * (e / sc);
        }
        let err = (err / N as f64).sqrt();
        if !err.is_finite() {
            if y1.iter().any(|v| !v.is_finite()) && h < 1e-14 {
                return Err(SolveError::NonFinite { time_s: t, stats });
            }
            h *= FAC_MIN;
            stats.rejected_steps += 1;
            last_rejected = true;
            continue;
        }
        let fac11 = err.powf(EXPO1);
        if err <= 1.0 {
            // Accepted: emit the samples inside (t, t_new] from the dense output.
            stats.steps += 1;
            while k < sampling.count && sampling.time(k) <= t_new {
                let ts = sampling.time(k);
                let theta = if to_target && ts >= t_new {
                    1.0
                } else {
                    ((ts - t) / h).clamp(0.0, 1.0)
                };
                let ys = if theta >= 1.0 {
                    y1
                } else {
                    dense(theta, h, &y, &y1, &k1, &k3, &k4, &k5, &k6, &k7)
                };
                sink(k, ts, &ys);
                k += 1;
            }
            let mut fac = fac11 / fac_old.powf(BETA);
            fac = (fac / SAFETY).clamp(1.0 / FAC_MAX, 1.0 / FAC_MIN);
            let mut h_new = (h / fac).min(h_max);
            if last_rejected {
                h_new = h_new.min(h);
            }
            fac_old = err.max(1e-4);
            last_rejected = false;
            t = t_new;
            y = y1;
            if k >= sampling.count {
                return Ok(Solution { t_s: t, y, stats });
            }
            if to_target && t >= next_bp {
                // Restart on the far side of the breakpoint: FSAL's k7 belongs to the
                // piece behind us, so evaluate afresh on the new piece.
                stats.breakpoint_restarts += 1;
                next_bp = sys.next_breakpoint(t);
                let probe = piece_time(t, t + h_new.min(0.5 * (next_bp - t)));
                sys.rhs(t, &y, &mut k1, probe);
                stats.rhs_evaluations += 1;
            } else {
                k1 = k7;
            }
            h = h_new;
        } else {
            stats.rejected_steps += 1;
            h /= (fac11 / SAFETY).min(1.0 / FAC_MIN);
            last_rejected = true;
        }
    }
}

/// A time strictly inside (a, b) that identifies the smooth piece of the step [a, b].
#[inline]
fn piece_time(a: f64, b: f64) -> f64 {
    a + 0.5 * (b - a)
}

/// Hairer's continuous extension of DOPRI5 (4th order).
#[allow(clippy::too_many_arguments)]
#[inline]
fn dense<const N: usize>(
    theta: f64,
    h: f64,
    y0: &[f64; N],
    y1: &[f64; N],
    k1: &[f64; N],
    k3: &[f64; N],
    k4: &[f64; N],
    k5: &[f64; N],
    k6: &[f64; N],
    k7: &[f64; N],
) -> [f64; N] {
    let th1 = 1.0 - theta;
    let mut out = [0.0; N];
    for i in 0..N {
        let r1 = y0[i];
        let r2 = y1[i] - y0[i];
        let r3 = h * k1[i] - r2;
        let r4 = r2 - h * k7[i] - r3;
        let r5 = h * (D1 * k1[i] + D3 * k3[i] + D4 * k4[i] + D5 * k5[i] + D6 * k6[i] + D7 * k7[i]);
        out[i] = r1 + theta * (r2 + th1 * (r3 + theta * (r4 + th1 * r5)));
    }
    out
}

/// Hairer's starting-step heuristic (HNW I, II.4).
#[allow(clippy::too_many_arguments)]
fn initial_step<const N: usize, S: OdeSystem<N> + ?Sized>(
    sys: &S,
    t: f64,
    y: &[f64; N],
    f0: &[f64; N],
    atol: &[f64; N],
    rtol: f64,
    h_max: f64,
    stats: &mut SolverStats,
) -> f64 {
    let mut d0 = 0.0;
    let mut d1 = 0.0;
    for i in 0..N {
        let sc = atol[i] + rtol * y[i].abs();
        d0 += (y[i] / sc).powi(2);
        d1 += (f0[i] / sc).powi(2);
    }
    let d0 = (d0 / N as f64).sqrt();
    let d1 = (d1 / N as f64).sqrt();
    let mut h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    };
    h0 = h0.min(h_max);
    let mut y1 = [0.0; N];
    for i in 0..N {
        y1[i] = y[i] + h0 * f0[i];
    }
    let mut f1 = [0.0; N];
    sys.rhs(t + h0, &y1, &mut f1, t + 0.5 * h0);
    stats.rhs_evaluations += 1;
    let mut d2 = 0.0;
    for i in 0..N {
        let sc = atol[i] + rtol * y[i].abs();
        d2 += ((f1[i] - f0[i]) / sc).powi(2);
    }
    let d2 = (d2 / N as f64).sqrt() / h0;
    let h1 = if d1.max(d2) <= 1e-15 {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / d1.max(d2)).powf(0.2)
    };
    (100.0 * h0).min(h1).min(h_max)
}
