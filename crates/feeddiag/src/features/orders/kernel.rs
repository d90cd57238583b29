//! The order-line kernel: a Goertzel–Reinsch recurrence over blocks of exactly
//! phased samples, up to [`LANES`] lines per pass over the samples.

use super::RESEED;

/// Frequencies one pass of [`dft_lanes`] takes at most.
/// (Four: with SSE2's two lanes per register, eight spill and cost more per line.)
pub(super) const LANES: usize = 4;

/// The angle per sample of a line at `f_hz` sampled at `fs`, rad (the kernel's sign:
/// `e^{−2πi f n/fs}`).
pub(super) fn angle(f_hz: f64, fs: f64) -> f64 {
    -2.0 * std::f64::consts::PI * f_hz / fs
}

/// Whether `f_hz` lies above a quarter of the rate, where [`dft_lanes`] takes the other
/// form of its recurrence.
pub(super) fn above_quarter(f_hz: f64, fs: f64) -> bool {
    angle(f_hz, fs).cos() < 0.0
}

/// The first `L` lanes of a pass, widened to [`LANES`].
pub(super) fn widen<const L: usize>(
    (re, im): ([f64; L], [f64; L]),
) -> ([f64; LANES], [f64; LANES]) {
    let (mut r, mut i) = ([0.0; LANES], [0.0; LANES]);
    r[..L].copy_from_slice(&re);
    i[..L].copy_from_slice(&im);
    (r, i)
}

/// Where [`dft_lanes`] reads its samples `v_n`.
#[derive(Clone, Copy)]
pub(super) enum Samples<'a> {
    /// Tapered as read: `v_n = w_n (x_n − mean)`.
    Raw {
        x: &'a [f64],
        w: &'a [f64],
        mean: f64,
    },
    /// Already tapered.
    Tapered(&'a [f64]),
}

/// The order-line kernel: `Σ_n v_n e^{i θ_l n}` for each of `L` angles per sample
/// `θ_l` (rad), as `(re, im)`; `HIGH`: every `|θ_l| > π/2` (lines above fs/4), else
/// every `|θ_l| ≤ π/2`.
///
/// A second-order (Goertzel) recurrence in Reinsch's form, over blocks of [`RESEED`]
/// samples. Goertzel's `s_n = v_n + 2cos θ·s_{n−1} − s_{n−2}` loses accuracy as `θ → 0`
/// (and `θ → π`), where `2cos θ` rounds; Reinsch carries the difference
/// `d_n = s_n − s_{n−1}` (or the sum, above fs/4) with `λ = −4 sin²(θ/2)`
/// (`4 cos²(θ/2)`): `d_n = d_{n−1} + λ s_{n−1} + v_n`, `s_n = s_{n−1} + d_n` — one
/// multiply and three adds per sample and line, against six multiplies and four adds
/// of a phasor `e^{iθn}` turned sample by sample. A block's sum is
/// `e^{iθ m}(s_m (1 − e^{iθ}) + e^{iθ} d_m)` at its last sample `m` (`1 − e^{iθ}` as
/// `2 sin²(θ/2) − i sin θ`, without cancellation), with `e^{iθm}` formed exactly: the
/// rounding is that of one block, not of the window (the module's tests compare the
/// kernel with a compensated sum over exact phases: relative error ≤ 1e-12, measured
/// 1e-13, on a 1 s window). The lanes share each sample's load and are independent of
/// one another, so the compiler runs them side by side (SIMD); each lane does exactly
/// the arithmetic of a lone one, so a line is the same to the bit whatever lanes it
/// shares a pass with.
pub(super) fn dft_lanes<const L: usize, const HIGH: bool>(
    v: Samples<'_>,
    theta: &[f64; L],
) -> ([f64; L], [f64; L]) {
    let (mut s1, mut c1, mut h, mut lam) = ([0.0; L], [0.0; L], [0.0; L], [0.0; L]);
    for l in 0..L {
        (s1[l], c1[l]) = theta[l].sin_cos();
        if HIGH {
            // 1 + cos θ
            let ch = (0.5 * theta[l]).cos();
            h[l] = 2.0 * ch * ch;
            lam[l] = 2.0 * h[l];
        } else {
            // 1 − cos θ
            let sh = (0.5 * theta[l]).sin();
            h[l] = 2.0 * sh * sh;
            lam[l] = -2.0 * h[l];
        }
    }
    let (mut re, mut im) = ([0.0; L], [0.0; L]);
    let n = match v {
        Samples::Raw { x, w, .. } => x.len().min(w.len()),
        Samples::Tapered(t) => t.len(),
    };
    let mut start = 0;
    while start < n {
        let end = (start + RESEED).min(n);
        let (mut s, mut d) = ([0.0; L], [0.0; L]);
        match v {
            Samples::Raw { x, w, mean } => {
                for (&xi, &wi) in x[start..end].iter().zip(&w[start..end]) {
                    recur::<L, HIGH>(wi * (xi - mean), &mut s, &mut d, &lam);
                }
            }
            Samples::Tapered(t) => {
                for &vi in &t[start..end] {
                    recur::<L, HIGH>(vi, &mut s, &mut d, &lam);
                }
            }
        }
        let m = (end - 1) as f64;
        for l in 0..L {
            let (a_re, a_im) = if HIGH {
                // s (1 + e^{iθ}) − e^{iθ} d
                (s[l] * h[l] - c1[l] * d[l], s[l] * s1[l] - s1[l] * d[l])
            } else {
                // s (1 − e^{iθ}) + e^{iθ} d
                (s[l] * h[l] + c1[l] * d[l], s1[l] * d[l] - s[l] * s1[l])
            };
            let (ps, pc) = (theta[l] * m).sin_cos();
            re[l] += pc * a_re - ps * a_im;
            im[l] += pc * a_im + ps * a_re;
        }
        start = end;
    }
    (re, im)
}

/// One sample `vi` of [`dft_lanes`]' recurrence in every lane.
#[inline(always)]
pub(super) fn recur<const L: usize, const HIGH: bool>(
    vi: f64,
    s: &mut [f64; L],
    d: &mut [f64; L],
    lam: &[f64; L],
) {
    for l in 0..L {
        if HIGH {
            d[l] = lam[l] * s[l] + vi - d[l];
            s[l] = d[l] - s[l];
        } else {
            d[l] += lam[l] * s[l] + vi;
            s[l] += d[l];
        }
    }
}
