//! An exponential Runge–Kutta method in the modal coordinates of the system's linear part
//! (Cox & Matthews 2002, ETDRK4; Hochbruck & Ostermann, *Acta Numerica* 19, 2010).
//!
//! The system is split y' = A·y + b·sin(ωt + φ) + g(t, y): A is the linear part the system
//! supplies ([`OdeSystem::linear_part`], for the feed system its analytic Jacobian at the
//! preloaded equilibrium), b·sin(ωt + φ) an optional harmonic forcing
//! ([`OdeSystem::harmonic_forcing`]), g = f − A·y − b·sin(ωt + φ) the rest. In the modal
//! coordinates of A (see [`super::modal`]) the linear part and the harmonic forcing are
//! integrated exactly — every mode, however stiff, is propagated by e^{λh}, so the step is
//! limited by how fast g changes, not by the fastest mode — and g by the fourth-order
//! exponential quadrature of ETDRK4 over four stages.
//!
//! - Error control: the larger of two indicators in the same scaled RMS norm as DOPRI5:
//!   the difference between ETDRK4 and the second-order exponential trapezoid on the same
//!   stages, h·(2φ₂ − 4φ₃)(N_a + N_b − N_u − N_c), an O(h³) estimate (so the step follows
//!   tol^{1/3}; the global error falls faster, see `tests/model_numerics.rs`), and the
//!   disagreement of the two midpoint stages, h·(2φ₂ − 4φ₃)(N_a − N_b), which grows where
//!   the rest g has a kink (a ball losing contact).
//! - Step sizes lie on a ladder of quarter octaves, so the per-mode coefficients are
//!   computed once per step size and linear part, not at every step.
//! - The adaptive step is at most 0.4/ω of the harmonic forcing and 1.5/|λ| of the
//!   slowest mode (`MAX_OMEGA_H`, `MAX_LAMBDA_H`) unless the remainder is negligible: the
//!   O(h³) estimate samples g at three times per step and misses harmonics of g that the
//!   step does not resolve.
//! - The first step after a breakpoint is at most 1/|λ_max| of the fastest mode
//!   (`POST_BREAKPOINT_LAMBDA_H`): a new smooth piece, about which the last piece's error
//!   control says nothing.
//! - The step is kept when the controller asks for less than 25 % more.
//! - Restarts at breakpoints as DOPRI5 does; the linear part is re-evaluated at each
//!   breakpoint (it may depend on the smooth piece) and every `relinearize_s` of time (it
//!   may depend on time).
//! - Dense output: the exact solution, mode by mode, of u' = λu + p(s) with p the
//!   quadratic through the stage values that the quadrature integrates — the same
//!   fourth-order approximation as the step, evaluated with one complex multiplication
//!   per mode and sample.

// Index loops over several small parallel arrays (modes × components) read as the
// formulas do; iterator zips of four or five arrays would not.
#![allow(clippy::needless_range_loop)]

use super::modal::{ModalBasis, C64};
use super::{
    emit_initial, Harmonic, OdeSystem, Sampling, Solution, SolveError, SolverOptions, SolverStats,
};

const SAFETY: f64 = 0.9;
const FAC_MIN: f64 = 0.2;
const FAC_MAX: f64 = 5.0;
/// Keep h when the controller would grow it by less than this.
const KEEP_BELOW: f64 = 1.25;
/// Below this |hλ| the dense output switches to the φ-functions (the polynomial
/// particular solution cancels there).
const SMALL_Z: f64 = 0.2;
/// Largest ω·h of an adaptive step under a harmonic forcing of ω rad/s. The rest g carries
/// the forcing's harmonics (the contact nonlinearity squares the response: 2ω and more),
/// which the quadrature's quadratic through three nodes per step follows only while they
/// are resolved; beyond that the O(h³) estimate no longer tracks the error (measured on
/// the default case: at rtol 1e-5 without this bound, steps of ~0.85 ms and 10 times
/// DOPRI5's global error; with it, see `tests/model_numerics.rs`).
const MAX_OMEGA_H: f64 = 0.4;
/// Largest |λ|·h of an adaptive step for the slowest mode λ of the linear part: g carries
/// the modes' ringing too (products of modal responses), and is resolved likewise. The two
/// bounds and the tolerance of `tests/model_numerics.rs` were chosen on the default case
/// (healthy and with the default defect), a 5 µm defect forced at 45 Hz and a triangle at
/// 30 rad/s forced at 300 Hz, and checked on two operating points not used to choose them.
const MAX_LAMBDA_H: f64 = 1.5;
/// Largest |λ|·h of the first step after a breakpoint, for the fastest mode λ of the new
/// linear part. A breakpoint starts a new smooth piece (a ball meets a defect's edge, or
/// leaves it): the step that the last piece's error control chose may be far longer than
/// the transient the edge sets off, and the three stage times of a long step can miss it
/// while both error indicators stay below 1. Measured on a rectangle at 50 rad/s (30 N at
/// 200 Hz, 0.5 s): without this bound the error jumped from 2.3e-6 to 1.2e-5 between rtol
/// 1.1e-5 and 1.2e-5 — one 290 µs step right after an edge, accepted at 0.99 of the
/// tolerance; with it the error grows smoothly with rtol (1.2, 3.2, 4.3, 5.8, 9.9 ×1e-6 at
/// rtol 0.7, 1.1, 1.2, 1.5, 2 ×1e-5), and the controller regrows the step within a few
/// steps where the new piece is smooth.
const POST_BREAKPOINT_LAMBDA_H: f64 = 1.0;
/// The remainder's contribution over a step, as a fraction of the tolerance, below which
/// the two bounds above are lifted (a linear system, whose remainder is round-off).
const REMAINDER_NEGLIGIBLE: f64 = 1e-3;

/// How the exponential integrator steps.
#[derive(Debug, Clone, Copy)]
pub(super) enum Stepping {
    /// Error control at relative tolerance `rtol`.
    Adaptive { rtol: f64 },
    /// A fixed step, s (shortened only to land on breakpoints and the end).
    Fixed { step_s: f64 },
}

/// 1/(n + 3) for n = 1..13, the factors of φ₃'s series.
const INV_N_PLUS_3: [f64; 13] = [
    1.0 / 4.0,
    1.0 / 5.0,
    1.0 / 6.0,
    1.0 / 7.0,
    1.0 / 8.0,
    1.0 / 9.0,
    1.0 / 10.0,
    1.0 / 11.0,
    1.0 / 12.0,
    1.0 / 13.0,
    1.0 / 14.0,
    1.0 / 15.0,
    1.0 / 16.0,
];

/// e^z, φ₁(z), φ₂(z), φ₃(z) with φ_k(z) = Σ zⁿ/(n+k)!.
#[inline]
fn phi123(z: C64) -> (C64, C64, C64, C64) {
    let one = C64::new(1.0, 0.0);
    if z.norm_sqr() < 0.25 {
        // φ₃ by its series (|z| < 0.5: 13 terms reach 1e-17), the others by
        // φ_{k-1} = 1/(k-1)! + z·φ_k.
        let mut term = C64::new(1.0 / 6.0, 0.0);
        let mut p3 = term;
        for inv in INV_N_PLUS_3 {
            term = term * z * inv;
            p3 += term;
        }
        let p2 = C64::new(0.5, 0.0) + z * p3;
        let p1 = one + z * p2;
        let e = one + z * p1;
        (e, p1, p2, p3)
    } else {
        let e = z.exp();
        let p1 = (e - one) / z;
        let p2 = (p1 - one) / z;
        let p3 = (p2 - C64::new(0.5, 0.0)) / z;
        (e, p1, p2, p3)
    }
}

/// φ₁(z), φ₂(z), φ₃(z) as [`phi123`], given e^z (computed as the square of e^{z/2} by
/// [`Coef::new`], which needs both: one complex exponential per mode and step size, not
/// two).
#[inline]
fn phi123_given_exp(z: C64, e: C64) -> (C64, C64, C64, C64) {
    if z.norm_sqr() < 0.25 {
        phi123(z)
    } else {
        let one = C64::new(1.0, 0.0);
        let iz = z.inv();
        let p1 = (e - one) * iz;
        let p2 = (p1 - one) * iz;
        let p3 = (p2 - C64::new(0.5, 0.0)) * iz;
        (e, p1, p2, p3)
    }
}

#[cfg(test)]
pub(super) fn phi123_for_tests(z: C64) -> (C64, C64, C64, C64) {
    phi123(z)
}

/// Step coefficients of one mode for one h.
#[derive(Debug, Clone, Copy, Default)]
struct Coef {
    /// h·φ₁(z): the weight of the remainder's first-order contribution over the step.
    b0: C64,
    e_half: C64,
    e_full: C64,
    /// (h/2)·φ₁(z/2).
    q: C64,
    /// h(φ₁ − 3φ₂ + 4φ₃).
    b1: C64,
    /// h(2φ₂ − 4φ₃): weight of N_a and N_b, and of the error estimate.
    b2: C64,
    /// h(4φ₃ − φ₂).
    b4: C64,
}

impl Coef {
    fn new(lambda: C64, h: f64) -> Self {
        let z = lambda * h;
        let (eh, p1h, _, _) = phi123(z * 0.5);
        let (e, p1, p2, p3) = phi123_given_exp(z, eh * eh);
        Coef {
            b0: p1 * h,
            e_half: eh,
            e_full: e,
            q: p1h * (0.5 * h),
            b1: (p1 - p2 * 3.0 + p3 * 4.0) * h,
            b2: (p2 * 2.0 - p3 * 4.0) * h,
            b4: (p3 * 4.0 - p2) * h,
        }
    }
}

/// Everything a step of length h needs: each mode's coefficients and the forcing's
/// rotation over h/2 and h.
#[derive(Debug, Clone, Copy)]
struct StepCoef<const N: usize> {
    h: f64,
    mode: [Coef; N],
    rot_half: C64,
    rot_full: C64,
}

impl<const N: usize> StepCoef<N> {
    fn new(lin: &Linear<N>, h: f64) -> Self {
        let mut mode = [Coef::default(); N];
        for (k, c) in mode.iter_mut().enumerate().take(lin.basis.m) {
            *c = Coef::new(lin.basis.lambda[k], h);
        }
        let (s, c) = (0.5 * lin.omega * h).sin_cos();
        let rot_half = C64::new(c, s);
        StepCoef {
            h,
            mode,
            rot_half,
            rot_full: rot_half * rot_half,
        }
    }
}

/// The step sizes of the adaptive method lie on a ladder of quarter octaves, so that the
/// coefficients of each step size are computed once per linear part.
#[inline]
fn ladder(h: f64) -> (i32, f64) {
    // The small offset keeps a ladder value on its own rung despite round-off in log2.
    let level = (4.0 * h.log2() + 1e-9).floor() as i32;
    (level, (f64::from(level) * 0.25).exp2())
}

/// The linear part in use: its modal basis and the harmonic forcing in its modes.
struct Linear<const N: usize> {
    basis: ModalBasis<N>,
    /// The modal particular solution of the harmonic forcing is
    /// α_k·e^{iψ} + γ_k·e^{−iψ}, ψ = ωt + φ.
    alpha: [C64; N],
    gamma: [C64; N],
    omega: f64,
    phase: f64,
    /// e^{λ_k/fs}: the modal propagator over one sample interval.
    e_sample: [C64; N],
    /// min |λ_k|.
    lambda_min: f64,
    /// max |λ_k|.
    lambda_max: f64,
    /// 1/λ_k.
    inv_lambda: [C64; N],
    /// e^{iω/fs}: the forcing's rotation over one sample interval.
    rot_sample: C64,
    /// The harmonic particular solution in physical coordinates:
    /// y_p = `part_cos`·cos ψ + `part_sin`·sin ψ.
    part_cos: [f64; N],
    part_sin: [f64; N],
    /// iω·α_k and iω·γ_k: the particular solution's derivative is
    /// iω·α_k·e^{iψ} − iω·γ_k·e^{−iψ} = λ_k·w_p + β_k·sin ψ.
    d_alpha: [C64; N],
    d_gamma: [C64; N],
    /// λ_k·α_k and λ_k·γ_k, for a right-hand side without the forcing.
    l_alpha: [C64; N],
    l_gamma: [C64; N],
}

impl<const N: usize> Linear<N> {
    fn new(basis: ModalBasis<N>, harmonic: Option<&Harmonic<N>>, rate_hz: f64) -> Option<Self> {
        let zero = C64::new(0.0, 0.0);
        let mut alpha = [zero; N];
        let mut gamma = [zero; N];
        let (omega, phase) = harmonic.map_or((0.0, 0.0), |h| (h.omega_rad_s, h.phase_rad));
        let mut e_sample = [zero; N];
        let mut lambda_min = f64::INFINITY;
        let mut lambda_max = 0.0f64;
        let mut inv_lambda = [zero; N];
        for k in 0..basis.m {
            let lam = basis.lambda[k];
            if let Some(hm) = harmonic {
                let mut s = zero;
                for i in 0..N {
                    s += basis.left[k][i] * hm.amplitude[i];
                }
                let two_i = C64::new(0.0, 2.0);
                let iw = C64::new(0.0, omega);
                alpha[k] = s / (two_i * (iw - lam));
                gamma[k] = s / (two_i * (iw + lam));
            }
            e_sample[k] = (lam / rate_hz).exp();
            lambda_min = lambda_min.min(lam.norm());
            lambda_max = lambda_max.max(lam.norm());
            inv_lambda[k] = lam.inv();
        }
        if !alpha
            .iter()
            .chain(&gamma)
            .all(|v| v.re.is_finite() && v.im.is_finite())
        {
            return None;
        }
        let (mut part_cos, mut part_sin) = ([0.0; N], [0.0; N]);
        let (mut d_alpha, mut d_gamma) = ([zero; N], [zero; N]);
        let (mut l_alpha, mut l_gamma) = ([zero; N], [zero; N]);
        let iw = C64::new(0.0, omega);
        for k in 0..basis.m {
            let c = alpha[k] + gamma[k];
            let d = (alpha[k] - gamma[k]) * C64::new(0.0, 1.0);
            let wk = basis.weight[k];
            for i in 0..N {
                let r = basis.right[k][i];
                part_cos[i] += wk * (r * c).re;
                part_sin[i] += wk * (r * d).re;
            }
            d_alpha[k] = iw * alpha[k];
            d_gamma[k] = iw * gamma[k];
            l_alpha[k] = basis.lambda[k] * alpha[k];
            l_gamma[k] = basis.lambda[k] * gamma[k];
        }
        Some(Linear {
            part_cos,
            part_sin,
            d_alpha,
            d_gamma,
            l_alpha,
            l_gamma,
            basis,
            alpha,
            gamma,
            omega,
            phase,
            e_sample,
            lambda_min,
            lambda_max,
            inv_lambda,
            rot_sample: C64::new((omega / rate_hz).cos(), (omega / rate_hz).sin()),
        })
    }

    /// The largest adaptive step on this linear part when the remainder matters, at most
    /// `h_max` (MAX_LAMBDA_H, and `h_resolve` of the forcing, MAX_OMEGA_H).
    #[inline]
    fn h_cap(&self, h_max: f64, h_resolve: f64) -> f64 {
        h_max.min(MAX_LAMBDA_H / self.lambda_min).min(h_resolve)
    }

    /// e^{iψ(t)}.
    #[inline]
    fn rotor(&self, t: f64) -> C64 {
        let (s, c) = (self.omega * t + self.phase).sin_cos();
        C64::new(c, s)
    }

    /// Add the harmonic particular solution at rotor `e` to the physical state `y`.
    #[inline]
    fn add_particular(&self, e: C64, y: &mut [f64; N]) {
        for i in 0..N {
            y[i] += self.part_cos[i] * e.re + self.part_sin[i] * e.im;
        }
    }

    /// The harmonic particular solution at rotor `e` into `wp`.
    #[inline]
    fn particular(&self, e: C64, wp: &mut [C64; N]) {
        let ec = e.conj();
        for k in 0..self.basis.m {
            wp[k] = self.alpha[k] * e + self.gamma[k] * ec;
        }
    }
}

/// One stage: the modal remainder N = l·f − λ·w − β·sin ψ at (t, u), with the physical
/// state there.
#[inline]
#[allow(clippy::too_many_arguments)]
fn stage<const N: usize, S: OdeSystem<N> + ?Sized>(
    sys: &S,
    lin: &Linear<N>,
    t: f64,
    e: C64,
    u: &[C64; N],
    piece: f64,
    n_out: &mut [C64; N],
    y: &mut [f64; N],
    stats: &mut SolverStats,
) {
    lin.basis.reconstruct(u, y);
    lin.add_particular(e, y);
    let mut f = [0.0; N];
    let unforced = sys.rhs_unforced(t, y, &mut f, piece);
    stats.rhs_evaluations += 1;
    let ec = e.conj();
    for k in 0..lin.basis.m {
        let l = &lin.basis.left[k];
        let (mut re, mut im) = (0.0, 0.0);
        for i in 0..N {
            re += l[i].re * f[i];
            im += l[i].im * f[i];
        }
        // With the forcing in f: N = l·f − λ·(u + w_p) − β·sin ψ, and
        // λ·w_p + β·sin ψ = w_p'. Without it: N = l·f − λ·(u + w_p).
        let wp_term = if unforced {
            lin.l_alpha[k] * e + lin.l_gamma[k] * ec
        } else {
            lin.d_alpha[k] * e - lin.d_gamma[k] * ec
        };
        n_out[k] = C64::new(re, im) - lin.basis.lambda[k] * u[k] - wp_term;
    }
}

#[allow(clippy::too_many_arguments)]
pub(super) fn integrate<const N: usize, S, F>(
    sys: &S,
    t0: f64,
    y0: [f64; N],
    sampling: &Sampling,
    opts: &SolverOptions<N>,
    stepping: Stepping,
    use_breakpoints: bool,
    relinearize_s: f64,
    mut sink: F,
) -> Result<Solution<N>, SolveError>
where
    S: OdeSystem<N> + ?Sized,
    F: FnMut(usize, f64, &[f64; N]),
{
    let mut stats = SolverStats::default();
    let t_end = sampling.end_s();
    let mut t = t0;
    let mut y = y0;
    let mut k = emit_initial(sampling, t0, &y, &mut sink);
    if k >= sampling.count {
        return Ok(Solution { t_s: t, y, stats });
    }
    let harmonic = sys.harmonic_forcing();
    let mut next_bp = if use_breakpoints {
        sys.next_breakpoint(t)
    } else {
        f64::INFINITY
    };
    // Under a harmonic forcing the adaptive step resolves it (MAX_OMEGA_H).
    let h_resolve = match harmonic {
        Some(hm) if hm.omega_rad_s > 0.0 && hm.amplitude.iter().any(|a| *a != 0.0) => {
            MAX_OMEGA_H / hm.omega_rad_s
        }
        _ => f64::INFINITY,
    };
    let h_max = opts.max_step_s.min(t_end - t0).max(f64::MIN_POSITIVE);
    let zero = C64::new(0.0, 0.0);

    // Linearise for the stretch [t, t + relinearize_s] (or to the next breakpoint), at
    // its middle.
    let linearise = |t: f64,
                     next_bp: f64,
                     old: Option<&ModalBasis<N>>,
                     stats: &mut SolverStats|
     -> Result<Linear<N>, SolveError> {
        let span = relinearize_s.min(next_bp - t).min(t_end - t).max(0.0);
        let tm = t + 0.5 * span;
        stats.linearizations += 1;
        let a = sys.linear_part(tm, tm).ok_or(SolveError::BadOption {
            what: "exponential integrator: the system's linear part",
            value: f64::NAN,
            expected: "a system that supplies its linear part (OdeSystem::linear_part)",
        })?;
        let basis = match old {
            Some(b) => b.refine(&a),
            None => ModalBasis::new(&a),
        }
        .map_err(|_| SolveError::NonFinite {
            time_s: t,
            stats: *stats,
        })?;
        Linear::new(basis, harmonic.as_ref(), sampling.rate_hz).ok_or(SolveError::NonFinite {
            time_s: t,
            stats: *stats,
        })
    };
    let mut lin = linearise(t, next_bp, None, &mut stats)?;
    let mut relin_at = t + relinearize_s;
    // Modal state relative to the harmonic particular solution.
    let mut u = [zero; N];
    let to_modal = |lin: &Linear<N>, t: f64, y: &[f64; N], u: &mut [C64; N]| {
        lin.basis.project(y, u);
        let mut wp = [zero; N];
        lin.particular(lin.rotor(t), &mut wp);
        for kk in 0..lin.basis.m {
            u[kk] -= wp[kk];
        }
    };
    to_modal(&lin, t, &y, &mut u);

    let mut h = match stepping {
        Stepping::Fixed { step_s } => step_s,
        Stepping::Adaptive { .. } => {
            ladder((0.01 / lin.lambda_min).min(lin.h_cap(h_max, h_resolve))).1
        }
    };
    let (atol, rtol) = match stepping {
        Stepping::Adaptive { rtol } => (opts.atol, rtol),
        Stepping::Fixed { .. } => (opts.atol, 0.0),
    };
    let mut cache: Vec<(i32, StepCoef<N>)> = Vec::with_capacity(32);
    let mut exact: Option<StepCoef<N>> = None;
    // e^{iψ(t)}, carried from step to step by the step's rotation and formed afresh with
    // each linear part (every `relinearize_s` at most), which bounds its round-off.
    let mut rot_t = lin.rotor(t);
    let mut carry = Carry::<N> {
        rot: None,
        ez: None,
    };
    let mut last_rejected = false;
    let (mut nu, mut na, mut nb, mut nc) = ([zero; N], [zero; N], [zero; N], [zero; N]);
    let (mut ua, mut ub, mut uc, mut un) = ([zero; N], [zero; N], [zero; N], [zero; N]);
    let mut yc = [0.0; N];
    let mut ytmp = [0.0; N];
    let mut nu_fresh = false;
    let pc = |a: f64, b: f64, tc: f64| {
        if use_breakpoints {
            a + 0.5 * (b - a)
        } else {
            tc
        }
    };

    loop {
        if stats.steps + stats.rejected_steps >= opts.max_steps {
            return Err(SolveError::TooManySteps {
                time_s: t,
                steps: opts.max_steps,
                stats,
            });
        }
        let target = t_end.min(next_bp);
        let mut step = h;
        let mut to_target = false;
        if t + 1.01 * step >= target {
            step = target - t;
            to_target = true;
        }
        if step < 16.0 * f64::EPSILON * t.abs().max(1e-300) {
            return Err(SolveError::StepSizeTooSmall {
                time_s: t,
                step_s: step,
                stats,
            });
        }
        let t_new = if to_target { target } else { t + step };
        if !nu_fresh {
            stage(
                sys,
                &lin,
                t,
                rot_t,
                &u,
                pc(t, t_new, t),
                &mut nu,
                &mut y,
                &mut stats,
            );
            nu_fresh = true;
        }
        // The step's coefficients: from the ladder's cache, or exact for a step
        // shortened to land on a target (and for fixed steps).
        let sc: &StepCoef<N> = if to_target || matches!(stepping, Stepping::Fixed { .. }) {
            if exact.as_ref().is_none_or(|c| c.h != step) {
                exact = Some(StepCoef::new(&lin, step));
            }
            exact.as_ref().unwrap_or_else(|| unreachable!())
        } else {
            // Keyed by the step itself: every adaptive step is a ladder value.
            let pos = match cache.iter().position(|(_, c)| c.h == step) {
                Some(p) => p,
                None => {
                    cache.push((ladder(step).0, StepCoef::new(&lin, step)));
                    cache.len() - 1
                }
            };
            &cache[pos].1
        };
        let coef = &sc.mode;
        let m = lin.basis.m;
        let t_mid = t + 0.5 * step;
        let rot_mid = rot_t * sc.rot_half;
        for kk in 0..m {
            ua[kk] = coef[kk].e_half * u[kk] + coef[kk].q * nu[kk];
        }
        let p_mid = pc(t, t_new, t_mid);
        stage(
            sys, &lin, t_mid, rot_mid, &ua, p_mid, &mut na, &mut ytmp, &mut stats,
        );
        for kk in 0..m {
            ub[kk] = coef[kk].e_half * u[kk] + coef[kk].q * na[kk];
        }
        stage(
            sys, &lin, t_mid, rot_mid, &ub, p_mid, &mut nb, &mut ytmp, &mut stats,
        );
        for kk in 0..m {
            uc[kk] = coef[kk].e_half * ua[kk] + coef[kk].q * (nb[kk] * 2.0 - nu[kk]);
        }
        let rot_end = rot_t * sc.rot_full;
        let p_end = pc(t, t_new, t_new);
        stage(
            sys, &lin, t_new, rot_end, &uc, p_end, &mut nc, &mut yc, &mut stats,
        );
        let mut h_next_max = h_max;
        let mut errm = [zero; N];
        let mut errb = [zero; N];
        for kk in 0..m {
            let c = &coef[kk];
            un[kk] = c.e_full * u[kk] + c.b1 * nu[kk] + c.b2 * (na[kk] + nb[kk]) + c.b4 * nc[kk];
            errm[kk] = c.b2 * (na[kk] + nb[kk] - nu[kk] - nc[kk]);
            errb[kk] = c.b2 * (na[kk] - nb[kk]);
        }
        let accept_err = match stepping {
            Stepping::Fixed { .. } => {
                if un[..m]
                    .iter()
                    .any(|v| !(v.re.is_finite() && v.im.is_finite()))
                {
                    return Err(SolveError::NonFinite { time_s: t, stats });
                }
                0.0
            }
            Stepping::Adaptive { .. } => {
                // Two indicators, the larger counts: the curvature of the remainder in
                // time (the quadrature's error), and the disagreement of the two midpoint
                // stages (the stages' error, large where the remainder has a kink).
                let (mut ep, mut eb) = ([0.0; N], [0.0; N]);
                lin.basis.reconstruct(&errm, &mut ep);
                lin.basis.reconstruct(&errb, &mut eb);
                // The step bounds of MAX_LAMBDA_H and MAX_OMEGA_H hold unless the
                // remainder's contribution over the step, h·φ₁(hλ)·N_u, is below
                // REMAINDER_NEGLIGIBLE of the tolerance (a linear system needs none).
                let mut g0 = [zero; N];
                for kk in 0..m {
                    g0[kk] = coef[kk].b0 * nu[kk];
                }
                let mut eg = [0.0; N];
                lin.basis.reconstruct(&g0, &mut eg);
                let (mut e1, mut e2, mut e3) = (0.0, 0.0, 0.0);
                for i in 0..N {
                    let sc = atol[i] + rtol * y[i].abs().max(yc[i].abs());
                    e1 += (ep[i] / sc) * (ep[i] / sc);
                    e2 += (eb[i] / sc) * (eb[i] / sc);
                    e3 += (eg[i] / sc) * (eg[i] / sc);
                }
                h_next_max = if e3 > REMAINDER_NEGLIGIBLE * REMAINDER_NEGLIGIBLE * N as f64 {
                    lin.h_cap(h_max, h_resolve)
                } else {
                    h_max
                };
                (e1.max(e2) / N as f64).sqrt()
            }
        };
        if !accept_err.is_finite() {
            h = ladder(step * FAC_MIN).1;
            stats.rejected_steps += 1;
            last_rejected = true;
            continue;
        }
        if accept_err > 1.0 {
            stats.rejected_steps += 1;
            let fac = (SAFETY * inv_cbrt(accept_err)).clamp(FAC_MIN, 1.0);
            h = match stepping {
                Stepping::Adaptive { .. } => ladder(step * fac).1,
                Stepping::Fixed { .. } => step * fac,
            };
            last_rejected = true;
            continue;
        }
        // Accepted: the samples inside (t, t_new].
        stats.steps += 1;
        if k < sampling.count && sampling.time(k) <= t_new {
            dense_samples(
                &lin, step, t, t_new, &u, &un, &nu, &na, &nb, &nc, coef, sampling, &mut carry,
                &mut k, &mut sink,
            );
        } else if let Some(c) = carry.ez.as_mut() {
            for kk in 0..m {
                c[kk] /= coef[kk].e_full;
            }
        }
        t = t_new;
        u = un;
        rot_t = rot_end;
        nu_fresh = false;
        if k >= sampling.count {
            let mut w = [zero; N];
            lin.particular(lin.rotor(t), &mut w);
            for kk in 0..m {
                w[kk] += u[kk];
            }
            lin.basis.reconstruct(&w, &mut y);
            return Ok(Solution { t_s: t, y, stats });
        }
        // Next step size.
        if let Stepping::Adaptive { .. } = stepping {
            let fac = (SAFETY * inv_cbrt(accept_err.max(1e-10))).clamp(1.0, FAC_MAX);
            let new = if !last_rejected && fac >= KEEP_BELOW {
                ladder((step * fac).min(h_next_max)).1
            } else {
                step
            };
            // A step shortened to land on a target says little about the next one.
            h = if to_target { h.max(new) } else { new };
        }
        last_rejected = false;
        let at_bp = to_target && t >= next_bp;
        if at_bp || t >= relin_at {
            // Re-linearise: back to physical coordinates, then into the new modes.
            let mut w = [zero; N];
            lin.particular(lin.rotor(t), &mut w);
            for kk in 0..m {
                w[kk] += u[kk];
            }
            lin.basis.reconstruct(&w, &mut y);
            if at_bp {
                stats.breakpoint_restarts += 1;
                next_bp = sys.next_breakpoint(t);
            }
            lin = linearise(t, next_bp, Some(&lin.basis), &mut stats)?;
            relin_at = t + relinearize_s;
            if at_bp && matches!(stepping, Stepping::Adaptive { .. }) {
                // A new smooth piece: the error estimate of the last one says nothing
                // about it (POST_BREAKPOINT_LAMBDA_H).
                h = h.min(ladder(POST_BREAKPOINT_LAMBDA_H / lin.lambda_max).1);
            }
            to_modal(&lin, t, &y, &mut u);
            rot_t = lin.rotor(t);
            cache.clear();
            exact = None;
            carry = Carry {
                rot: None,
                ez: None,
            };
        }
    }
}

/// err^{-1/3} by exp2 and log2: under half the instructions of `cbrt` and a division.
#[inline]
fn inv_cbrt(err: f64) -> f64 {
    (err.log2() * (-1.0 / 3.0)).exp2()
}

/// Hand `sink` the samples in (t, t_new] from the step's continuous extension.
#[allow(clippy::too_many_arguments)]
#[inline]
fn dense_samples<const N: usize, F: FnMut(usize, f64, &[f64; N])>(
    lin: &Linear<N>,
    h: f64,
    t: f64,
    t_new: f64,
    u0: &[C64; N],
    u1: &[C64; N],
    nu: &[C64; N],
    na: &[C64; N],
    nb: &[C64; N],
    nc: &[C64; N],
    e_full: &[Coef; N],
    sampling: &Sampling,
    carry: &mut Carry<N>,
    k: &mut usize,
    sink: &mut F,
) {
    let m = lin.basis.m;
    let zero = C64::new(0.0, 0.0);
    // p(σ) = N_u + σ·D1 + σ²·D2, σ = s/h, through N_u, N_m = (N_a + N_b)/2 and N_c.
    let mut d1 = [zero; N];
    let mut d2 = [zero; N];
    for kk in 0..m {
        let nm = (na[kk] + nb[kk]) * 0.5;
        d1[kk] = nm * 4.0 - nu[kk] * 3.0 - nc[kk];
        d2[kk] = (nu[kk] - nm * 2.0 + nc[kk]) * 2.0;
    }
    let small = lin.lambda_min * h < SMALL_Z;
    // Polynomial particular solution P(s) = P0 + P1·s + P2·s² of u' = λu + p.
    let (mut p0, mut p1, mut p2, mut hom) = ([zero; N], [zero; N], [zero; N], [zero; N]);
    if !small {
        for kk in 0..m {
            let il = lin.inv_lambda[kk];
            let c1 = d1[kk] * (1.0 / h);
            let c2 = d2[kk] * (1.0 / (h * h));
            // Horner in 1/λ.
            p2[kk] = -c2 * il;
            p1[kk] = -(c1 + c2 * il * 2.0) * il;
            p0[kk] = -(nu[kk] + (c1 + c2 * il * 2.0) * il) * il;
            hom[kk] = u0[kk] - p0[kk];
        }
    }
    let first = sampling.time(*k) - t;
    let mut ez = [zero; N];
    let mut rot = match carry.rot {
        Some(r) => r,
        None => fresh_rotor(lin, sampling.time(*k)),
    };
    let rot_step = lin.rot_sample;
    let mut first_sample = true;
    let mut ez_valid = !small;
    let mut w = [zero; N];
    let mut y = [0.0; N];
    while *k < sampling.count && sampling.time(*k) <= t_new {
        let ts = sampling.time(*k);
        let s = ts - t;
        if !first_sample {
            rot *= rot_step;
        }
        if ts >= t_new {
            w[..m].copy_from_slice(&u1[..m]);
            ez_valid = false;
        } else if small {
            let theta = s / h;
            for kk in 0..m {
                let (e, f1, f2, f3) = phi123(lin.basis.lambda[kk] * s);
                w[kk] = e * u0[kk]
                    + (f1 * nu[kk] + f2 * d1[kk] * theta + f3 * d2[kk] * (2.0 * theta * theta)) * s;
            }
        } else {
            if first_sample {
                match carry.ez {
                    Some(c) => ez = c,
                    None => ez = fresh_propagators(lin, first),
                }
            } else {
                for kk in 0..m {
                    ez[kk] *= lin.e_sample[kk];
                }
            }
            for kk in 0..m {
                w[kk] = ez[kk] * hom[kk] + p0[kk] + (p1[kk] + p2[kk] * s) * s;
            }
        }
        lin.basis.reconstruct(&w, &mut y);
        lin.add_particular(rot, &mut y);
        sink(*k, ts, &y);
        *k += 1;
        first_sample = false;
    }
    // Carry the propagators to the next step's first sample.
    carry.rot = Some(rot * rot_step);
    carry.ez = if ez_valid {
        let mut c = [zero; N];
        for kk in 0..m {
            c[kk] = ez[kk] * lin.e_sample[kk] / e_full[kk].e_full;
        }
        Some(c)
    } else {
        None
    };
}

/// e^{λ_k·s} for every mode, formed afresh (after a new linear part). Kept out of line:
/// inlined, the compiler evaluates these exponentials speculatively at every step, whether
/// the carried propagators exist or not (measured: 12 450 complex exponentials per
/// simulated second, against ~150 needed).
#[cold]
#[inline(never)]
fn fresh_propagators<const N: usize>(lin: &Linear<N>, s: f64) -> [C64; N] {
    let mut ez = [C64::new(0.0, 0.0); N];
    for kk in 0..lin.basis.m {
        ez[kk] = (lin.basis.lambda[kk] * s).exp();
    }
    ez
}

/// e^{iψ(t)} formed afresh, out of line for the same reason as [`fresh_propagators`].
#[cold]
#[inline(never)]
fn fresh_rotor<const N: usize>(lin: &Linear<N>, t: f64) -> C64 {
    lin.rotor(t)
}

/// e^{iψ} and e^{λ_k·s} at the next sample, carried from step to step by one
/// multiplication per sample (reset with the linear part).
#[derive(Debug, Clone, Copy)]
struct Carry<const N: usize> {
    rot: Option<C64>,
    ez: Option<[C64; N]>,
}
