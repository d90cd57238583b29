//! The classical fourth-order Runge–Kutta method with a fixed step (the paper's solver).
//!
//! Steps lie on the grid t0 + n·h. With breakpoints on, a step that would cross a
//! breakpoint is split there (a partial step to the breakpoint, then the rest of the grid
//! interval), so every step integrates one smooth piece.

use super::{emit_initial, hermite, OdeSystem, Sampling, Solution, SolveError, SolverStats};

#[allow(clippy::too_many_arguments)]
pub(super) fn integrate<const N: usize, S, F>(
    sys: &S,
    t0: f64,
    y0: [f64; N],
    sampling: &Sampling,
    step: f64,
    use_breakpoints: bool,
    max_steps: u64,
    mut sink: F,
) -> Result<Solution<N>, SolveError>
where
    S: OdeSystem<N> + ?Sized,
    F: FnMut(usize, f64, &[f64; N]),
{
    let mut stats = SolverStats::default();
    let mut t = t0;
    let mut y = y0;
    let mut k = emit_initial(sampling, t0, &y, &mut sink);
    let mut next_bp = if use_breakpoints {
        sys.next_breakpoint(t)
    } else {
        f64::INFINITY
    };
    // Steps are counted from t0 so that t0 + n·h carries no accumulated round-off.
    let mut n: u64 = 0;
    let mut f0 = [0.0; N];
    let mut fresh = true;
    let (mut k2, mut k3, mut k4) = ([0.0; N], [0.0; N], [0.0; N]);
    let mut tmp = [0.0; N];
    while k < sampling.count {
        if stats.steps >= max_steps {
            return Err(SolveError::TooManySteps {
                time_s: t,
                steps: max_steps,
                stats,
            });
        }
        let grid_next = t0 + (n + 1) as f64 * step;
        let (t_next, at_bp) = if next_bp < grid_next - 1e-3 * step {
            (next_bp, true)
        } else {
            (grid_next, false)
        };
        let h = t_next - t;
        let mid = t + 0.5 * h;
        let pc = |tc: f64| if use_breakpoints { mid } else { tc };
        if fresh {
            sys.rhs(t, &y, &mut f0, pc(t));
            stats.rhs_evaluations += 1;
        }
        let hh = 0.5 * h;
        for i in 0..N {
            tmp[i] = y[i] + hh * f0[i];
        }
        sys.rhs(t + hh, &tmp, &mut k2, pc(t + hh));
        for i in 0..N {
            tmp[i] = y[i] + hh * k2[i];
        }
        sys.rhs(t + hh, &tmp, &mut k3, pc(t + hh));
        for i in 0..N {
            tmp[i] = y[i] + h * k3[i];
        }
        sys.rhs(t_next, &tmp, &mut k4, pc(t_next));
        let mut y1 = [0.0; N];
        for i in 0..N {
            y1[i] = y[i] + h / 6.0 * (f0[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        if y1.iter().any(|v| !v.is_finite()) {
            return Err(SolveError::NonFinite { time_s: t, stats });
        }
        // f at the step's end, on the same piece: for the interpolant, and as the next
        // step's first stage unless a breakpoint intervenes.
        let mut f1 = [0.0; N];
        sys.rhs(t_next, &y1, &mut f1, pc(t_next));
        stats.rhs_evaluations += 4;
        stats.steps += 1;
        while k < sampling.count && sampling.time(k) <= t_next {
            let ts = sampling.time(k);
            let theta = (ts - t) / h;
            let ys = if theta >= 1.0 {
                y1
            } else {
                hermite(theta, h, &y, &f0, &y1, &f1)
            };
            sink(k, ts, &ys);
            k += 1;
        }
        t = t_next;
        y = y1;
        f0 = f1;
        fresh = false;
        if at_bp {
            stats.breakpoint_restarts += 1;
            next_bp = sys.next_breakpoint(t);
            fresh = true;
        } else {
            n += 1;
            if use_breakpoints && (next_bp - t) < 1e-3 * step {
                // A breakpoint within round-off of the grid point: restart here.
                stats.breakpoint_restarts += 1;
                next_bp = sys.next_breakpoint(t);
                fresh = true;
            }
        }
    }
    Ok(Solution { t_s: t, y, stats })
}
