//! Lines of the raw (not demodulated) spectrum at whole orders of a fault frequency: the
//! periodic quasi-static response to a localized defect.
//!
//! A ball crossing an outer-race defect of the feed system's support bearing loses (part
//! of) its load for the time it spends inside the defect: the bearing softens and the
//! shaft shifts, once per ball pass, so the displacement carries a pulse train at BPFO
//! whose pulse lasts `τ ∝ L / ω` (L the defect length, ω the speed). Its lines at
//! `k·BPFO` are `X_k ∝ P(k·BPFO)`, the pulse's spectrum, and since `BPFO ∝ ω` the
//! products `k·BPFO·τ` — hence the *relative* lines — depend on L and the defect's shape,
//! not on the speed. The envelope spectrum discards this phase and shape information.
//!
//! For each order `k = 1..=K` this measures the Hann-windowed DFT of the mean-removed
//! window at exactly `k·f`:
//! `X_k = 2/Σw · Σ_n w_n (x_n − x̄) e^{−2πi k f n/fs}` (amplitude-calibrated for a line
//! at that frequency). The phase of `X_k` is referred to the fundamental's,
//! `Y_k = X_k e^{−i k φ_1}`, which removes the window's start time (a shift `t_0` turns
//! `X_k` into `X_k e^{−2πi k f t_0}` and `φ_1` into `φ_1 − 2π f t_0`). `Re Y_k` and
//! `Im Y_k` are smooth in L where `|X_k|` has cusps at its zeros, so they interpolate
//! well between library nodes.
//!
//! The noise of each component is estimated from the window itself: for white noise of
//! variance σ², `Re X` and `Im X` at any frequency have variance `σ_c² = 2σ²Σw²/(Σw)²`
//! (3σ²/n for Hann), and `|X|²` at the DFT bins is exponential with mean `2σ_c²`, so
//! `σ_c² = median|X_bin|² / (2 ln 2)`. The median over every bin from 1 Hz to Nyquist is
//! insensitive to the few lines of the signal (measured on simulated defect records at
//! 20 dB: 3 % above the truth; a band near the orders reads 10–35 % high, because the
//! defect's own harmonics and sidebands crowd it). It assumes white noise.
//!
//! A known harmonic excitation (the model's F0·sin 2πft, or a machine's known forcing)
//! is far stronger than the defect's lines, and the Hann window's sidelobes carry it a few
//! bins: 500 nm at 120 Hz reads about 5 nm at 3.6 Hz away, ten times the noise of a 1 s
//! window at 20 dB. So before the orders are measured, the lines at the first three
//! harmonics of the excitation are estimated (the same Hann DFT) and subtracted from the
//! window; an order within two bins of one of them is not measured (`NaN`: the
//! subtraction took it too).
//!
//! [`OrderPlan::lines`] and [`OrderPlan::lines_without`] take the lines at the computed
//! frequency: a library's entries are simulated without slip at an exact speed, and are
//! measured so. A record is measured by [`OrderPlan::measure`], which can also
//! - search the defect's fundamental within a relative tolerance of the kinematic BPFO:
//!   a phase-free comb `S(f) = Σ_k min(|X(k·f)|²/σ_k², 20)` over the orders (a zoom DFT
//!   at exactly `k·f`), on a grid of a fifth of a bin at the highest order over twice
//!   the tolerance, refined by golden section; the fundamental moves only when the comb
//!   is significant, also without its largest term (one foreign line in one order's
//!   span and the noise peaks the search picks in the others make no comb), and fits
//!   significantly better than at the kinematic BPFO (so a
//!   record at the exact speed is measured where the library's entries were, and a
//!   search cannot pick noise peaks), and a best comb beyond the tolerance is reported
//!   ([`SearchOutcome::Beyond`]) rather than used. The capped comb is flat wherever its
//!   strong orders stay within their main lobes, so its maximum may sit anywhere on that
//!   plateau (on the doubled range's edge, or barely above the kinematic BPFO's value
//!   when two orders make it); so the strong lines (below) that lie on two or more orders
//!   of one fundamental in the doubled range, one of them more than half a bin off its
//!   kinematic order, place the comb themselves: beyond the tolerance it is `Beyond`
//!   whatever the comb statistic, within it `Found` when the comb there is significant
//!   and not significantly below the plateau's best (the comb's maximum is no better
//!   place on its plateau than the lines');
//!   a tacholess record is searched over a whole speed range by
//!   [`OrderPlan::comb_search`];
//! - find the excitation (the strongest strong line in a band, not an order line unless
//!   ten times its neighbouring orders) when it is not given;
//! - find the strong narrow lines that are not the defect's ([`super::floor`]: 20 dB
//!   above their local floor), name them (mains, shaft, foreign), subtract them and mask
//!   the orders within two bins of them;
//! - measure each order's noise from the local floor ([`super::floor`]) where it stands
//!   above the global one (coloured noise).
//!
//! What it cannot tell: a foreign line within half a bin of an order from the order's
//! own line (only mains and shaft harmonics, named by frequency, mask such an order);
//! a fundamental beyond twice the tolerance, or a defect too weak to make a
//! significant comb (it is then measured at the kinematic BPFO); slip from a speed error
//! (both move the fundamental alike).

use serde::Serialize;

use crate::signal::window::WindowKind;
use crate::signal::{AmplitudeSpectrumPlan, SignalError};

/// One order's line: amplitude and the components relative to the fundamental's phase.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OrderLine {
    /// Order `k`.
    pub order: u32,
    /// Frequency `k·f`, Hz.
    pub frequency_hz: f64,
    /// Amplitude `|X_k|`, in the record's units (`NaN` beyond Nyquist).
    pub amplitude: f64,
    /// `Re Y_k`: the in-phase component, referred to the fundamental's phase.
    pub in_phase: f64,
    /// `Im Y_k`: the quadrature component.
    pub quadrature: f64,
    /// The line's own phase at the window's start, `arg X_k`, rad (`NaN` when not
    /// measured); order 1's is the reference of the others, also when its line is
    /// masked.
    pub phase_rad: f64,
}

/// Plan for the order lines of windows of one length: the Hann table and the spectrum
/// that gives the noise floor.
#[derive(Debug)]
pub struct OrderPlan {
    window: Vec<f64>,
    gain: f64,
    sample_rate_hz: f64,
    spectrum: AmplitudeSpectrumPlan,
    scratch: Vec<f64>,
    power: Vec<f64>,
    /// Tapered samples ([`OrderPlan::taper`]) of [`OrderPlan::measure`]'s searches.
    tapered: Vec<f64>,
}

/// Samples per block of the order-line kernel ([`dft_lanes`]) and of the synthesis of a
/// subtracted line ([`OrderPlan::subtract`]): each block starts from phases formed
/// exactly (`sin_cos`), which bounds the rounding drift of the recurrences (below 1e-13
/// relative on a 1 s window at 10 kHz).
const RESEED: usize = 512;

impl OrderPlan {
    /// Plan for windows of `n` samples at `sample_rate_hz` (periodic Hann).
    ///
    /// # Errors
    /// [`SignalError`] for `n == 0` or a bad rate.
    pub fn new(n: usize, sample_rate_hz: f64) -> Result<Self, SignalError> {
        let window: Vec<f64> = (0..n)
            .map(|i| {
                let s = (std::f64::consts::PI * i as f64 / n as f64).sin();
                s * s
            })
            .collect();
        let sum: f64 = window.iter().sum();
        Ok(OrderPlan {
            window,
            gain: 2.0 / sum.max(f64::MIN_POSITIVE),
            sample_rate_hz,
            spectrum: AmplitudeSpectrumPlan::new(n, sample_rate_hz, WindowKind::Hann)?,
            scratch: Vec::with_capacity(n / 2 + 1),
            power: Vec::with_capacity(n / 2 + 1),
            tapered: Vec::with_capacity(n),
        })
    }

    /// The noise standard deviation `σ_c` of one component (`Re` or `Im`) of a line of
    /// window `x`, from the median of its spectrum (module documentation).
    ///
    /// # Errors
    /// [`SignalError`] for another length than planned.
    pub fn component_noise(&mut self, x: &[f64]) -> Result<f64, SignalError> {
        let df = self.sample_rate_hz / self.window.len() as f64;
        let a = self.spectrum.process(x)?;
        let first = (1.0 / df).ceil().max(1.0) as usize;
        // Bins below Nyquist (the Nyquist bin is real).
        let last = a.len().saturating_sub(1);
        self.scratch.clear();
        self.scratch
            .extend(a.iter().take(last).skip(first).map(|v| v * v));
        if self.scratch.is_empty() {
            return Ok(f64::NAN);
        }
        let mid = self.scratch.len() / 2;
        let (_, median, _) = self.scratch.select_nth_unstable_by(mid, f64::total_cmp);
        Ok((*median / (2.0 * std::f64::consts::LN_2)).sqrt())
    }

    /// Window length, samples.
    pub fn len(&self) -> usize {
        self.window.len()
    }

    /// True for a zero-length plan.
    pub fn is_empty(&self) -> bool {
        self.window.is_empty()
    }

    /// The complex line at `f_hz`: `2/Σw · Σ w_n (x_n − x̄) e^{−2πi f n/fs}`
    /// ([`dft_lanes`] on the window tapered as it is read).
    fn line(&self, x: &[f64], mean: f64, f_hz: f64, fs: f64) -> (f64, f64) {
        let v = Samples::Raw {
            x,
            w: &self.window,
            mean,
        };
        self.line_of(v, f_hz, fs)
    }

    /// The complex line at `f_hz` of samples `v` at rate `fs`.
    fn line_of(&self, v: Samples<'_>, f_hz: f64, fs: f64) -> (f64, f64) {
        let theta = [angle(f_hz, fs)];
        let ([re], [im]) = if above_quarter(f_hz, fs) {
            dft_lanes::<1, true>(v, &theta)
        } else {
            dft_lanes::<1, false>(v, &theta)
        };
        (re * self.gain, im * self.gain)
    }

    /// The taper applied once, for many lines of the same samples: `w_n (x_n − x̄)`
    /// into `out` (the very values [`OrderPlan::line`] forms as it reads, so a line of
    /// the tapered samples is bit for bit the line of the raw ones).
    fn taper(&self, x: &[f64], mean: f64, out: &mut Vec<f64>) {
        out.clear();
        out.extend(
            x.iter()
                .zip(&self.window)
                .map(|(&xi, &wi)| wi * (xi - mean)),
        );
    }

    /// The complex lines at the frequencies `f_hz` of samples `v` at rate `fs`, into
    /// `out` (cleared first): [`dft_lanes`] over up to [`LANES`] frequencies per pass
    /// over the samples; each line is bit for bit [`OrderPlan::line`]'s.
    fn lines_at(&self, v: Samples<'_>, f_hz: &[f64], fs: f64, out: &mut Vec<(f64, f64)>) {
        out.clear();
        out.resize(f_hz.len(), (f64::NAN, f64::NAN));
        // The two forms of the recurrence (below and above fs/4) in passes of their own.
        for high in [false, true] {
            let idx: Vec<usize> = (0..f_hz.len())
                .filter(|&i| above_quarter(f_hz[i], fs) == high)
                .collect();
            for chunk in idx.chunks(LANES) {
                let mut theta = [0.0; LANES];
                for (l, t) in theta.iter_mut().enumerate() {
                    // Spare lanes repeat the first frequency.
                    let f = f_hz[chunk[l.min(chunk.len() - 1)]];
                    *t = angle(f, fs);
                }
                let (re, im) = match (chunk.len(), high) {
                    (1, false) => widen(dft_lanes::<1, false>(v, &[theta[0]])),
                    (1, true) => widen(dft_lanes::<1, true>(v, &[theta[0]])),
                    (2, false) => widen(dft_lanes::<2, false>(v, &[theta[0], theta[1]])),
                    (2, true) => widen(dft_lanes::<2, true>(v, &[theta[0], theta[1]])),
                    (_, false) => dft_lanes::<LANES, false>(v, &theta),
                    (_, true) => dft_lanes::<LANES, true>(v, &theta),
                };
                for (l, &i) in chunk.iter().enumerate() {
                    out[i] = (re[l] * self.gain, im[l] * self.gain);
                }
            }
        }
    }

    /// The lines of orders `1..=orders` of `base_hz` in window `x` sampled at `fs`,
    /// written into `out` (cleared first). Orders at or beyond Nyquist are `NaN`.
    pub fn lines(&self, x: &[f64], fs: f64, base_hz: f64, orders: u32, out: &mut Vec<OrderLine>) {
        let mut cleaned = Vec::new();
        self.lines_without(x, fs, base_hz, orders, &[], &mut cleaned, out);
    }

    /// As [`OrderPlan::lines`], after the lines at the `interferers` (Hz) are estimated and
    /// subtracted; orders within two bins of an interferer are `NaN`. `cleaned` is
    /// scratch.
    #[allow(clippy::too_many_arguments)]
    pub fn lines_without(
        &self,
        x: &[f64],
        fs: f64,
        base_hz: f64,
        orders: u32,
        interferers: &[f64],
        cleaned: &mut Vec<f64>,
        out: &mut Vec<OrderLine>,
    ) {
        out.clear();
        let n = x.len().min(self.window.len());
        let x = &x[..n];
        let mean = x.iter().sum::<f64>() / n.max(1) as f64;
        let df = fs / n.max(1) as f64;
        let interferers: Vec<f64> = interferers
            .iter()
            .copied()
            .filter(|&f| f.is_finite() && f > 2.0 * df && f < 0.5 * fs - 2.0 * df)
            .collect();
        let x: &[f64] = if interferers.is_empty() {
            x
        } else {
            cleaned.clear();
            cleaned.extend(x.iter().map(|v| v - mean));
            for &f in &interferers {
                self.subtract(cleaned, f, fs);
            }
            cleaned
        };
        let mean = if interferers.is_empty() { mean } else { 0.0 };
        self.lines_of(x, mean, fs, base_hz, orders, &interferers, out);
    }

    /// The lines of orders `1..=orders` of `base_hz` in `x` (mean `mean`), `NaN` for
    /// orders within two bins of a frequency in `masks` and at or beyond Nyquist. The
    /// phase reference is order 1's even when it is masked (its line measured on `x`
    /// as it is).
    #[allow(clippy::too_many_arguments)]
    fn lines_of(
        &self,
        x: &[f64],
        mean: f64,
        fs: f64,
        base_hz: f64,
        orders: u32,
        masks: &[f64],
        out: &mut Vec<OrderLine>,
    ) {
        out.clear();
        let df = fs / x.len().max(1) as f64;
        // Which orders are measured, and which lines that takes (order 1's for the
        // phase reference even when it is masked): all of them in one pass.
        let state: Vec<(f64, bool, bool)> = (1..=orders)
            .map(|k| {
                let f = f64::from(k) * base_hz;
                let masked = masks.iter().any(|&g| (f - g).abs() <= 2.0 * df);
                let beyond = !(f.is_finite() && f > 0.0 && f < 0.5 * fs);
                (f, masked, beyond)
            })
            .collect();
        let wanted: Vec<f64> = state
            .iter()
            .enumerate()
            .filter(|&(i, &(_, masked, beyond))| !beyond && (!masked || i == 0))
            .map(|(_, &(f, _, _))| f)
            .collect();
        let mut xs = Vec::with_capacity(wanted.len());
        let v = Samples::Raw {
            x,
            w: &self.window,
            mean,
        };
        self.lines_at(v, &wanted, fs, &mut xs);
        let mut xs = xs.into_iter();
        let mut phi1 = 0.0;
        for (k, &(f, masked, beyond)) in (1..=orders).zip(&state) {
            if k == 1 && masked && !beyond {
                if let Some((re, im)) = xs.next() {
                    phi1 = im.atan2(re);
                }
            }
            if masked || beyond {
                out.push(OrderLine {
                    order: k,
                    frequency_hz: f,
                    amplitude: f64::NAN,
                    in_phase: f64::NAN,
                    quadrature: f64::NAN,
                    phase_rad: if k == 1 && !beyond { phi1 } else { f64::NAN },
                });
                continue;
            }
            let (re, im) = xs.next().unwrap_or((f64::NAN, f64::NAN));
            let amplitude = re.hypot(im);
            if k == 1 {
                phi1 = im.atan2(re);
            }
            let (s, c) = (-f64::from(k) * phi1).sin_cos();
            out.push(OrderLine {
                order: k,
                frequency_hz: f,
                amplitude,
                in_phase: re * c - im * s,
                quadrature: re * s + im * c,
                phase_rad: im.atan2(re),
            });
        }
    }
}

/// Frequencies one pass of [`dft_lanes`] takes at most.
/// (Four: with SSE2's two lanes per register, eight spill and cost more per line.)
const LANES: usize = 4;

/// The angle per sample of a line at `f_hz` sampled at `fs`, rad (the kernel's sign:
/// `e^{−2πi f n/fs}`).
fn angle(f_hz: f64, fs: f64) -> f64 {
    -2.0 * std::f64::consts::PI * f_hz / fs
}

/// Whether `f_hz` lies above a quarter of the rate, where [`dft_lanes`] takes the other
/// form of its recurrence.
fn above_quarter(f_hz: f64, fs: f64) -> bool {
    angle(f_hz, fs).cos() < 0.0
}

/// The first `L` lanes of a pass, widened to [`LANES`].
fn widen<const L: usize>((re, im): ([f64; L], [f64; L])) -> ([f64; LANES], [f64; LANES]) {
    let (mut r, mut i) = ([0.0; LANES], [0.0; LANES]);
    r[..L].copy_from_slice(&re);
    i[..L].copy_from_slice(&im);
    (r, i)
}

/// Where [`dft_lanes`] reads its samples `v_n`.
#[derive(Clone, Copy)]
enum Samples<'a> {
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
fn dft_lanes<const L: usize, const HIGH: bool>(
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
fn recur<const L: usize, const HIGH: bool>(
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

/// What a line that is not the defect's is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LineKind {
    /// The harmonic excitation or one of its first three harmonics.
    Excitation,
    /// Within a bin of a harmonic of 50 Hz or 60 Hz.
    Mains,
    /// Within a bin of the shaft's 1× or 2×.
    Shaft,
    /// Any other strong narrow line.
    Foreign,
    /// A line where the model puts one of its own (a sideband of the excitation at the
    /// defect's or the shaft's frequency, an order's shaft sideband), reported only when
    /// it masks an order.
    Sideband,
}

impl LineKind {
    /// `excitation`, `mains`, `shaft` or `foreign`.
    pub fn name(self) -> &'static str {
        match self {
            LineKind::Excitation => "excitation",
            LineKind::Mains => "mains",
            LineKind::Shaft => "shaft",
            LineKind::Foreign => "foreign",
            LineKind::Sideband => "sideband",
        }
    }
}

/// A line of the window that is not one of the defect's orders.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ForeignLine {
    /// Frequency, Hz (refined to a small fraction of a bin).
    pub frequency_hz: f64,
    /// Amplitude, in the record's units.
    pub amplitude: f64,
    /// What it is taken for.
    pub kind: LineKind,
    /// The order it masks (within two bins of it), if any.
    pub masks_order: Option<u32>,
}

/// How the fundamental search ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SearchOutcome {
    /// No search asked for: the lines at the kinematic frequency.
    NotSearched,
    /// The record's lines are not significantly better fitted off the kinematic
    /// frequency (or are not there at all): the lines at the kinematic frequency.
    Kinematic,
    /// A comb of lines significantly better fitted within the search range.
    Found,
    /// The best comb lies beyond the search range (in the doubled range): the lines are
    /// measured at the kinematic frequency, and the diagnosis should not be trusted.
    Beyond,
}

/// The defect's fundamental as measured ([`OrderPlan::measure`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Fundamental {
    /// The kinematic frequency (the given speed's BPFO), Hz.
    pub kinematic_hz: f64,
    /// The frequency the orders were measured at, Hz.
    pub hz: f64,
    /// The comb's maximum over the doubled search range, Hz.
    pub best_hz: f64,
    /// The capped comb statistic at `best_hz`.
    pub statistic: f64,
    /// The comb statistic at the kinematic frequency.
    pub kinematic_statistic: f64,
    /// The significance threshold the statistic was held to.
    pub threshold: f64,
    /// How the search ended.
    pub outcome: SearchOutcome,
}

/// What [`OrderPlan::measure`] may look for. `Default`: nothing (the lines at the given
/// frequency, as [`OrderPlan::lines_without`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MeasureOptions {
    /// Relative half-width of the fundamental's search (0.03: ±3 %); 0: no search.
    pub search: f64,
    /// The excitation's frequency, Hz, when known.
    pub excitation_hz: Option<f64>,
    /// Look for the excitation among the strong lines in this band, Hz, when it is not
    /// known.
    pub find_excitation: Option<(f64, f64)>,
    /// Find, subtract and mask strong lines that are not the defect's.
    pub foreign_lines: bool,
    /// The noise of each order from the local floor ([`super::floor`]).
    pub local_noise: bool,
    /// The shaft frequency, Hz (to name its lines).
    pub shaft_hz: Option<f64>,
}

/// What [`OrderPlan::measure`] found besides the lines.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Measurement {
    /// The fundamental.
    pub fundamental: Fundamental,
    /// The excitation's frequency used (given or found), Hz; `None`: none.
    pub excitation_hz: Option<f64>,
    /// Whether that excitation was found in the window (not given).
    pub excitation_found: bool,
    /// The noise `σ_c` of one component of each order's line (`orders` values).
    pub noise: Vec<f64>,
    /// The global (white) estimate of `σ_c` ([`OrderPlan::component_noise`]).
    pub global_noise: f64,
    /// The lines found that are not the defect's.
    pub lines: Vec<ForeignLine>,
}

/// Cap of one order's contribution to the comb statistic (`|X_k|²/σ_k²`): one foreign
/// line in the search span of one order cannot make a comb on its own.
pub const COMB_CAP: f64 = 20.0;

/// The comb's maximum must beat the kinematic frequency's statistic by this (the 10⁻³
/// point of χ²₁) to move the fundamental.
pub const COMB_IMPROVEMENT: f64 = 10.83;

/// A line this close to a harmonic of 50 or 60 Hz is taken for mains, Hz.
pub const MAINS_TOLERANCE_HZ: f64 = 0.1;

/// Strong lines examined at most.
const MAX_PEAKS: usize = 32;

/// Whether `f` (Hz) is within [`MAINS_TOLERANCE_HZ`] of one of the first 20 harmonics
/// of 50 Hz or 60 Hz.
fn is_mains(f: f64) -> bool {
    (1..=20).any(|m| {
        let m = f64::from(m);
        (f - 50.0 * m).abs() <= MAINS_TOLERANCE_HZ || (f - 60.0 * m).abs() <= MAINS_TOLERANCE_HZ
    })
}

/// A line this close to the order of a fundamental counts as on it, bins (the strong
/// lines are refined to a few hundredths of a bin).
const LINE_ON_ORDER_BINS: f64 = 0.3;

/// The common fundamental of the strong lines `peaks` (frequency, amplitude), if two or
/// more of them (not within two bins of a `known` line, and passing `candidate`) lie on
/// orders `1..=k_max + 1` of one fundamental in `range` and at least one of them is more
/// than a bin off its order of `base_hz` (lines on the kinematic orders say nothing about
/// another fundamental). The fundamental is the least-squares fit `Σ m f / Σ m²` over
/// its lines; the family with the most lines wins, then the strongest. `df` is the bin.
fn lines_fundamental(
    peaks: &[(f64, f64)],
    known: &[f64],
    base_hz: f64,
    range: (f64, f64),
    k_max: f64,
    df: f64,
    candidate: impl Fn(f64) -> bool,
) -> Option<f64> {
    let cand: Vec<(f64, f64)> = peaks
        .iter()
        .copied()
        .filter(|&(f, a)| {
            f.is_finite()
                && a.is_finite()
                && f < (k_max + 1.5) * range.1
                && known.iter().all(|&g| (f - g).abs() > 2.0 * df)
                && candidate(f)
        })
        .collect();
    let tol = LINE_ON_ORDER_BINS * df;
    // The lines on orders of `g`: (order, frequency, amplitude), one per order (the
    // nearest).
    let support = |g: f64| -> Vec<(f64, f64, f64)> {
        let mut s: Vec<(f64, f64, f64)> = Vec::new();
        for &(f, a) in &cand {
            let m = (f / g).round();
            if m < 1.0 || m > k_max + 1.0 || (f - m * g).abs() > tol {
                continue;
            }
            match s.iter_mut().find(|e| e.0 == m) {
                Some(e) if (f - m * g).abs() < (e.1 - m * g).abs() => *e = (m, f, a),
                Some(_) => {}
                None => s.push((m, f, a)),
            }
        }
        s
    };
    let mut best: Option<(usize, f64, f64)> = None;
    for &(f, _) in &cand {
        for k in 1..=(k_max as u32 + 1) {
            let g0 = f / f64::from(k);
            if !(range.0..=range.1).contains(&g0) {
                continue;
            }
            let s0 = support(g0);
            if s0.len() < 2 {
                continue;
            }
            let g = s0.iter().map(|e| e.0 * e.1).sum::<f64>()
                / s0.iter().map(|e| e.0 * e.0).sum::<f64>();
            let s1 = support(g);
            if s1.len() < 2 || !(range.0..=range.1).contains(&g) {
                continue;
            }
            if !s1.iter().any(|e| (e.1 - e.0 * base_hz).abs() > 0.5 * df) {
                continue;
            }
            let strength: f64 = s1.iter().map(|e| e.2).sum();
            if best.is_none_or(|(n, _, a)| s1.len() > n || (s1.len() == n && strength > a)) {
                best = Some((s1.len(), g, strength));
            }
        }
    }
    best.map(|(_, g, _)| g)
}

/// Golden-section maximisation of `g` on `[a, b]`: the point and its value.
pub(crate) fn golden_max(
    mut a: f64,
    mut b: f64,
    iters: usize,
    g: &mut dyn FnMut(f64) -> f64,
) -> (f64, f64) {
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let mut c = b - r * (b - a);
    let mut d = a + r * (b - a);
    let (mut gc, mut gd) = (g(c), g(d));
    for _ in 0..iters {
        if gc >= gd {
            b = d;
            d = c;
            gd = gc;
            c = b - r * (b - a);
            gc = g(c);
        } else {
            a = c;
            c = d;
            gc = gd;
            d = a + r * (b - a);
            gd = g(d);
        }
    }
    if gc >= gd {
        (c, gc)
    } else {
        (d, gd)
    }
}

impl OrderPlan {
    /// Subtract the line at `f` (estimated on `x` itself) from `x` (zero mean).
    fn subtract(&self, x: &mut [f64], f: f64, fs: f64) {
        let (re, im) = self.line(x, 0.0, f, fs);
        // x_n ≈ |X| cos(ωn + arg X) = Re X cos ωn − Im X sin ωn, with the sign of the
        // DFT's e^{−iωn}: X = Σ … (cos ωn − i sin ωn), so a·cos(ωn + φ) gives
        // X = a e^{iφ}. The phasor e^{iωn} turned sample by sample, formed exactly at
        // the start of every block of `RESEED` samples.
        let w = 2.0 * std::f64::consts::PI * f / fs;
        let (s1, c1) = w.sin_cos();
        for (b, block) in x.chunks_mut(RESEED).enumerate() {
            let (mut s, mut c) = (w * (b * RESEED) as f64).sin_cos();
            for v in block {
                *v -= re * c - im * s;
                let c2 = c * c1 - s * s1;
                s = s * c1 + c * s1;
                c = c2;
            }
        }
    }

    /// The power spectrum `|X_i|²` of zero-mean `x`, into `self.power`.
    fn power_of(&mut self, x: &[f64]) -> Result<(), SignalError> {
        let a = self.spectrum.process(x)?;
        self.power.clear();
        self.power.extend(a.iter().map(|v| v * v));
        Ok(())
    }

    /// The lines of orders `1..=orders` of a defect whose kinematic fundamental is
    /// `base_hz`, in window `x` at `fs`, with the fundamental searched, the excitation
    /// found, foreign lines masked and the noise of each order measured as `opts` asks
    /// (module documentation). `cleaned` is scratch; the lines go into `out`.
    ///
    /// # Errors
    /// [`SignalError`] for another length than planned.
    #[allow(clippy::too_many_lines, clippy::too_many_arguments)]
    pub fn measure(
        &mut self,
        x: &[f64],
        fs: f64,
        base_hz: f64,
        orders: u32,
        opts: &MeasureOptions,
        cleaned: &mut Vec<f64>,
        out: &mut Vec<OrderLine>,
    ) -> Result<Measurement, SignalError> {
        let global_noise = self.component_noise(x)?;
        let n = x.len().min(self.window.len());
        let df = fs / n.max(1) as f64;
        let nyq = 0.5 * fs;
        let mean = x[..n].iter().sum::<f64>() / n.max(1) as f64;
        cleaned.clear();
        cleaned.extend(x[..n].iter().map(|v| v - mean));
        let first = (1.0 / df).ceil().max(1.0) as usize;
        let last = (n / 2).max(first + 1);
        let k_max = f64::from(orders.max(1));
        let s = opts.search.max(0.0);
        let span = 2.0 * s;
        // The band where lines matter: leakage reaches a dozen bins.
        let top = ((k_max + 1.0) * base_hz * (1.0 + span) + 12.0 * df).min(nyq);
        let exc_top = opts
            .find_excitation
            .map_or(0.0, |(_, hi)| hi * 1.02 + 2.0 * df);
        let mut peaks: Vec<(f64, f64)> = Vec::new();
        if opts.foreign_lines || (opts.excitation_hz.is_none() && opts.find_excitation.is_some()) {
            self.power_of(cleaned)?;
            let hi_bin = ((top.max(exc_top) / df).ceil() as usize).min(last);
            let mut scratch = std::mem::take(&mut self.scratch);
            let bins =
                super::floor::strong_peaks(&self.power, first, hi_bin, MAX_PEAKS, &mut scratch);
            self.scratch = scratch;
            let mut tapered = std::mem::take(&mut self.tapered);
            self.taper(cleaned, 0.0, &mut tapered);
            for i in bins {
                let c = i as f64 * df;
                let (f, a2) = golden_max(c - 0.6 * df, c + 0.6 * df, 24, &mut |f| {
                    let (re, im) = self.line_of(Samples::Tapered(&tapered), f, fs);
                    re * re + im * im
                });
                peaks.push((f, a2.sqrt()));
            }
            self.tapered = tapered;
        }
        // The excitation: given, or the strongest line in its band that is not an order
        // line (one near an order counts if ten times its neighbouring orders).
        let mut excitation_found = false;
        let excitation = match (opts.excitation_hz, opts.find_excitation) {
            (Some(e), _) => Some(e),
            (None, Some((lo, hi))) => {
                let near_order = |f: f64| {
                    let k = (f / base_hz).round().max(1.0);
                    ((f - k * base_hz).abs() <= k * base_hz * span + 2.0 * df).then_some(k)
                };
                let mut best: Option<(f64, f64)> = None;
                for &(f, a) in &peaks {
                    if f < lo * 0.98 || f > hi * 1.02 {
                        continue;
                    }
                    if let Some(k) = near_order(f) {
                        let nb = [k - 1.0, k + 1.0]
                            .iter()
                            .filter(|&&m| m >= 1.0)
                            .map(|&m| {
                                let (re, im) = self.line(cleaned, 0.0, m * base_hz, fs);
                                re.hypot(im)
                            })
                            .fold(0.0, f64::max);
                        if a < 10.0 * nb {
                            continue;
                        }
                    }
                    if best.is_none_or(|(_, b)| a > b) {
                        best = Some((f, a));
                    }
                }
                excitation_found = best.is_some();
                best.map(|(f, _)| f)
            }
            (None, None) => None,
        };
        let known: Vec<f64> = excitation
            .map(|e| {
                (1..=3)
                    .map(|m| f64::from(m) * e)
                    .filter(|&f| f.is_finite() && f > 2.0 * df && f < nyq - 2.0 * df)
                    .collect()
            })
            .unwrap_or_default();
        for &f in &known {
            self.subtract(cleaned, f, fs);
        }
        // The global floor, for the comb and as the floor's lower bound.
        let g2 = global_noise * global_noise;
        // The fundamental.
        let mut fundamental = Fundamental {
            kinematic_hz: base_hz,
            hz: base_hz,
            best_hz: base_hz,
            statistic: f64::NAN,
            kinematic_statistic: f64::NAN,
            threshold: f64::NAN,
            outcome: SearchOutcome::NotSearched,
        };
        if s > 0.0 && base_hz.is_finite() && base_hz > 0.0 {
            // Orders whose whole span stays clear of the known lines and below Nyquist.
            let used: Vec<f64> = (1..=orders)
                .map(f64::from)
                .filter(|&k| {
                    let (a, b) = (k * base_hz * (1.0 - span), k * base_hz * (1.0 + span));
                    b < nyq - 2.0 * df
                        && known.iter().all(|&g| g < a - 2.0 * df || g > b + 2.0 * df)
                })
                .collect();
            if let Some(&kt) = used.last() {
                // The noise of each used order: the local floor at its kinematic place
                // (when asked), else the global one.
                let var: Vec<f64> = if opts.local_noise {
                    self.power_of(cleaned)?;
                    let excl: Vec<f64> = known
                        .iter()
                        .copied()
                        .chain(peaks.iter().map(|p| p.0))
                        .collect();
                    let mut scratch = std::mem::take(&mut self.scratch);
                    let v = used
                        .iter()
                        .map(|&k| {
                            let f = k * base_hz;
                            // The whole span of this order is signal.
                            let mut ex = excl.clone();
                            ex.push(f * (1.0 - span));
                            ex.push(f * (1.0 + span));
                            ex.push(f);
                            super::floor::local_floor(
                                &self.power,
                                df,
                                f,
                                &ex,
                                first,
                                last,
                                &mut scratch,
                            )
                            .map_or(g2, |p| {
                                let l = p / (2.0 * std::f64::consts::LN_2);
                                if l > 1.5 * g2 {
                                    l
                                } else {
                                    g2
                                }
                            })
                        })
                        .collect();
                    self.scratch = scratch;
                    v
                } else {
                    vec![g2; used.len()]
                };
                // The comb's lines: every used order in one pass over the samples,
                // tapered once.
                let mut tapered = std::mem::take(&mut self.tapered);
                self.taper(cleaned, 0.0, &mut tapered);
                let (mut freqs, mut xs) = (Vec::with_capacity(used.len()), Vec::new());
                // The capped comb at `f` and its largest term.
                let mut comb_terms = |f: f64| -> (f64, f64) {
                    freqs.clear();
                    freqs.extend(used.iter().map(|&k| k * f));
                    self.lines_at(Samples::Tapered(&tapered), &freqs, fs, &mut xs);
                    xs.iter()
                        .zip(&var)
                        .fold((0.0, 0.0), |(sum, big), (&(re, im), &v)| {
                            let t = ((re * re + im * im) / v.max(f64::MIN_POSITIVE)).min(COMB_CAP);
                            (sum + t, f64::max(big, t))
                        })
                };
                let mut comb = |f: f64| comb_terms(f).0;
                let (lo, hi) = (base_hz * (1.0 - span), base_hz * (1.0 + span));
                let step = 0.2 * df / kt;
                let steps = (((hi - lo) / step).ceil() as usize).max(2);
                let mut best = (base_hz, f64::NEG_INFINITY);
                for i in 0..=steps {
                    let f = lo + (hi - lo) * i as f64 / steps as f64;
                    let v = comb(f);
                    if v > best.1 {
                        best = (f, v);
                    }
                }
                let (bf, bv) = golden_max(
                    (best.0 - step).max(lo),
                    (best.0 + step).min(hi),
                    16,
                    &mut comb,
                );
                let (bf, bv) = if bv >= best.1 { (bf, bv) } else { best };
                let kin = comb(base_hz);
                // The comb at its best without its largest term: a foreign line within
                // the span of one order (capped at `COMB_CAP`) and the noise peaks of the
                // other orders, picked by the search, make no comb (a defect changes many
                // orders; detection holds the healthy entry to the same rule).
                let robust = bv - comb_terms(bf).1;
                let looks = (2.0 * span * base_hz * kt / df).max(1.0);
                let threshold =
                    crate::numeric::gamma::chi2_isf(2.0 * used.len() as f64, 1e-3 / looks);
                let robust_threshold = crate::numeric::gamma::chi2_isf(
                    2.0 * (used.len().saturating_sub(1)).max(1) as f64,
                    1e-3 / looks,
                );
                // A best comb on the edge of the doubled range is no located line: it
                // may lie anywhere beyond.
                let interior = (bf - lo) > 1.5 * step && (hi - bf) > 1.5 * step;
                let outcome =
                    if bv > threshold && robust > robust_threshold && bv - kin > COMB_IMPROVEMENT {
                        if (bf / base_hz - 1.0).abs() <= s {
                            SearchOutcome::Found
                        } else if interior {
                            SearchOutcome::Beyond
                        } else {
                            SearchOutcome::Kinematic
                        }
                    } else {
                        SearchOutcome::Kinematic
                    };
                // The strong lines themselves: two or more on the orders of one
                // fundamental in the doubled range, off the kinematic orders, are the
                // defect's comb. The capped comb is flat over the span where its strong
                // orders stay within their main lobes, so its maximum can sit anywhere
                // on that plateau (on the range's edge, or where only two orders make
                // it barely better than the kinematic BPFO, whose main lobes still hold
                // them); the lines' own frequencies place it to a fraction of a bin.
                let sh = opts.shaft_hz.unwrap_or(f64::NAN);
                let from_lines =
                    lines_fundamental(&peaks, &known, base_hz, (lo, hi), k_max, df, |f| {
                        // A shaft frequency not given (NaN) names nothing.
                        let shaft = sh.is_finite()
                            && ((f - sh).abs() <= 0.3 * df || (f - 2.0 * sh).abs() <= 0.3 * df);
                        !is_mains(f) && !shaft
                    });
                let (outcome, bf, bv) = match from_lines {
                    Some(fl) if (fl / base_hz - 1.0).abs() > s => {
                        // Beyond the search: no size at any comb statistic (a wrong speed
                        // makes the defect's strong lines look foreign otherwise).
                        (SearchOutcome::Beyond, fl, comb_terms(fl).0)
                    }
                    Some(fl) if outcome != SearchOutcome::Found => {
                        // Strong lines more than half a bin off the kinematic orders are
                        // no noise to stay put against: significance alone moves it.
                        let vl = comb_terms(fl).0;
                        if vl > threshold {
                            (SearchOutcome::Found, fl, vl)
                        } else {
                            (outcome, bf, bv)
                        }
                    }
                    Some(fl) if (fl - bf).abs() > 0.5 * df / kt => {
                        // The comb found a point of its plateau; the strong lines place
                        // the fundamental there to a fraction of a bin, unless their comb
                        // is significantly worse than the plateau's best (two foreign
                        // lines that happen to lie on two orders of some frequency).
                        // Measured: a 7.2 mm triangle, the speed 1.5 % off, measured at
                        // −2.7 % with its orders 3, 5 and 7 taken for foreign lines
                        // (development seed 9245).
                        let vl = comb_terms(fl).0;
                        if vl > threshold && vl > bv - COMB_IMPROVEMENT {
                            (SearchOutcome::Found, fl, vl)
                        } else {
                            (outcome, bf, bv)
                        }
                    }
                    _ => (outcome, bf, bv),
                };
                self.tapered = tapered;
                fundamental = Fundamental {
                    kinematic_hz: base_hz,
                    hz: if outcome == SearchOutcome::Found {
                        bf
                    } else {
                        base_hz
                    },
                    best_hz: bf,
                    statistic: bv,
                    kinematic_statistic: kin,
                    threshold,
                    outcome,
                };
            } else {
                fundamental.outcome = SearchOutcome::Kinematic;
            }
        }
        let f0 = fundamental.hz;
        // Beyond the search the orders are measured at the kinematic frequency, but the
        // strong lines are the defect's at the comb's best: classified against it.
        let f_lines = if fundamental.outcome == SearchOutcome::Beyond {
            fundamental.best_hz
        } else {
            f0
        };
        // The lines: the excitation's, and the strong ones that are neither an order of
        // f0 (within half a bin) nor a sideband of the excitation.
        let mut lines: Vec<ForeignLine> = Vec::new();
        for &g in &known {
            lines.push(ForeignLine {
                frequency_hz: g,
                amplitude: f64::NAN,
                kind: LineKind::Excitation,
                masks_order: None,
            });
        }
        if opts.foreign_lines {
            let sh = opts.shaft_hz.unwrap_or(f64::NAN);
            let named = |f: f64| -> LineKind {
                let near = |h: f64| (f - h).abs() <= 0.3 * df;
                if is_mains(f) {
                    LineKind::Mains
                } else if near(sh) || near(2.0 * sh) {
                    LineKind::Shaft
                } else {
                    LineKind::Foreign
                }
            };
            for &(f, a) in &peaks {
                if f > top || known.iter().any(|&g| (f - g).abs() <= 2.0 * df) {
                    continue;
                }
                let k = (f / f_lines).round();
                let on_order = k >= 1.0 && (f - k * f_lines).abs() <= 0.5 * df;
                // The model's own lines besides the orders: the excitation's sidebands at
                // the defect's orders and at the shaft's 1× and 2×, and the orders'
                // shaft sidebands.
                let near = |h: f64| (f - h).abs() <= 0.3 * df;
                let sideband = known.iter().any(|&g| {
                    let m = ((f - g) / f_lines).round();
                    (m != 0.0 && m.abs() <= 12.0 && near(g + m * f_lines))
                        || [-2.0, -1.0, 1.0, 2.0].iter().any(|&n| near(g + n * sh))
                }) || (k >= 1.0
                    && [-2.0, -1.0, 1.0, 2.0].iter().any(|&n| {
                        near(k * f_lines + n * sh) || near((k + 1.0) * f_lines + n * sh)
                    }));
                let kind = named(f);
                if on_order && kind == LineKind::Foreign {
                    continue;
                }
                // A sideband is the model's own line (the library has it too), but one
                // within two bins of a measured order cannot be told from a foreign line
                // there: it masks the order (without a warning), and is not subtracted.
                let kind = if sideband && kind == LineKind::Foreign {
                    let near_order = k >= 1.0 && k <= k_max && (f - k * f_lines).abs() <= 2.0 * df;
                    if !near_order {
                        continue;
                    }
                    LineKind::Sideband
                } else {
                    kind
                };
                lines.push(ForeignLine {
                    frequency_hz: f,
                    amplitude: a,
                    kind,
                    masks_order: None,
                });
            }
            // Subtract the lines that are not orders (one on an order cannot be: it is
            // only masked).
            for l in lines
                .iter()
                .filter(|l| !matches!(l.kind, LineKind::Excitation | LineKind::Sideband))
            {
                let k = (l.frequency_hz / f_lines).round();
                if !(k >= 1.0 && (l.frequency_hz - k * f_lines).abs() <= 0.5 * df) {
                    self.subtract(cleaned, l.frequency_hz, fs);
                }
            }
        }
        // Masks: an order within two bins of a line that is not the defect's.
        for l in &mut lines {
            let k = (l.frequency_hz / f0).round();
            if k >= 1.0 && k <= k_max && (l.frequency_hz - k * f0).abs() <= 2.0 * df {
                l.masks_order = Some(k as u32);
            }
        }
        // The noise of each order.
        let mut noise = vec![global_noise; orders as usize];
        if opts.local_noise {
            self.power_of(cleaned)?;
            let mut excl: Vec<f64> = lines.iter().map(|l| l.frequency_hz).collect();
            excl.extend(peaks.iter().map(|p| p.0));
            let top_k = ((top + HALF_WIDTH_MARGIN * df) / f0).ceil().max(1.0) as usize;
            excl.extend((1..=top_k).map(|k| k as f64 * f0));
            let mut scratch = std::mem::take(&mut self.scratch);
            for (k, v) in noise.iter_mut().enumerate() {
                let f = (k + 1) as f64 * f0;
                if f >= nyq {
                    continue;
                }
                if let Some(p) =
                    super::floor::local_floor(&self.power, df, f, &excl, first, last, &mut scratch)
                {
                    let l = p / (2.0 * std::f64::consts::LN_2);
                    if l > 1.5 * g2 {
                        *v = l.sqrt();
                    }
                }
            }
            self.scratch = scratch;
        }
        // The lines at f0.
        let masked: Vec<u32> = lines.iter().filter_map(|l| l.masks_order).collect();
        let mut known_masks = known.clone();
        known_masks.extend(
            lines
                .iter()
                .filter(|l| l.masks_order.is_some())
                .map(|l| l.frequency_hz),
        );
        self.lines_of(cleaned, 0.0, fs, f0, orders, &known_masks, out);
        for l in out.iter_mut() {
            if masked.contains(&l.order) {
                l.amplitude = f64::NAN;
                l.in_phase = f64::NAN;
                l.quadrature = f64::NAN;
            }
        }
        Ok(Measurement {
            fundamental,
            excitation_hz: excitation,
            excitation_found,
            noise,
            global_noise,
            lines,
        })
    }
}

/// The best comb of a wide search ([`OrderPlan::comb_search`]): where the defect's
/// lines are, when nothing says where to look (a record without a speed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CombPeak {
    /// The fundamental at the comb's maximum, Hz.
    pub hz: f64,
    /// The capped comb statistic there, summed over the windows.
    pub statistic: f64,
    /// The significance threshold (10⁻³ over the whole search).
    pub threshold: f64,
    /// The statistic without each window's [`ROBUST_DROP`] largest terms.
    pub robust_statistic: f64,
    /// Its threshold: the χ² point with `2·(K − 2)·W` degrees of freedom at the same
    /// level (the sum of the smallest `K − 2` of `K` terms lies below a sum of `K − 2`,
    /// so noise exceeds it less often still).
    pub robust_threshold: f64,
    /// The median statistic over the searched frequencies (what noise alone gives).
    pub median_statistic: f64,
    /// Windows summed.
    pub windows: usize,
    /// Orders per window.
    pub orders: u32,
    /// The excitation subtracted (given or found), Hz.
    pub excitation_hz: Option<f64>,
}

impl CombPeak {
    /// Whether the comb's maximum is significant, and not by two lines alone (its
    /// robust statistic too).
    pub fn significant(&self) -> bool {
        self.statistic > self.threshold && self.robust_statistic > self.robust_threshold
    }
}

/// Terms per window that [`CombPeak::robust_statistic`] leaves out.
pub const ROBUST_DROP: usize = 2;

impl OrderPlan {
    /// The phase-free comb `S(f) = Σ_w Σ_k min(|X_w(k·f)|²/σ_k²(f), 20)` over the
    /// `windows` (each of the planned length, at `fs`) and orders `1..=orders`, maximised
    /// over `range` (Hz) on a grid of a fifth of a bin at the highest order and refined
    /// by golden section. Before it, each window's mean and the first three harmonics of
    /// the excitation (`excitation_hz`, else the strongest line in `excitation_band`
    /// that is 20 dB above its floor, else none) are removed; `σ_k²(f)` is the local
    /// floor ([`super::floor`]) at `k·f` where it stands above 1.5 × the global
    /// estimate, else the global one (pink noise does not make a comb of its own). An
    /// order within two bins of an excitation harmonic contributes its noise expectation
    /// (2) instead, so that every frequency is held to the same number of terms. The
    /// threshold is the χ² point with `2·K·W` degrees of freedom at 10⁻³ divided by the
    /// independent frequencies searched (`(hi − lo)·K/df`): the capped statistic lies
    /// below the χ² variable, so noise exceeds it with probability below 10⁻³. Over a
    /// range this wide two foreign lines fall on two orders of some frequency often
    /// enough, so the peak is also held to [`CombPeak::robust_statistic`] (each
    /// window's two largest terms left out).
    ///
    /// # Errors
    /// [`SignalError`] for a window of another length than planned.
    pub fn comb_search(
        &mut self,
        windows: &[&[f64]],
        fs: f64,
        range: (f64, f64),
        orders: u32,
        excitation_hz: Option<f64>,
        excitation_band: Option<(f64, f64)>,
    ) -> Result<CombPeak, SignalError> {
        let n = self.window.len();
        let df = fs / n.max(1) as f64;
        let nyq = 0.5 * fs;
        let k_max = f64::from(orders.max(1));
        let first = (1.0 / df).ceil().max(1.0) as usize;
        let last = (n / 2).max(first + 1);
        let (lo, hi) = range;
        // Each window cleaned, with its floor σ² per bin up to the top order's reach.
        let top_bin = (((k_max * hi + 4.0 * df) / df).ceil() as usize).min(last);
        let mut cleaned_all: Vec<Vec<f64>> = Vec::with_capacity(windows.len());
        let mut floors: Vec<Vec<f64>> = Vec::with_capacity(windows.len());
        let mut knowns: Vec<Vec<f64>> = Vec::with_capacity(windows.len());
        let mut used_exc = excitation_hz;
        for x in windows {
            let global = self.component_noise(x)?;
            let g2 = global * global;
            let mean = x.iter().sum::<f64>() / x.len().max(1) as f64;
            let mut c: Vec<f64> = x.iter().map(|v| v - mean).collect();
            self.power_of(&c)?;
            let mut scratch = std::mem::take(&mut self.scratch);
            let hi_bin = excitation_band
                .map_or(top_bin, |(_, h)| {
                    ((h * 1.02 / df).ceil() as usize).max(top_bin)
                })
                .min(last);
            let bins =
                super::floor::strong_peaks(&self.power, first, hi_bin, MAX_PEAKS, &mut scratch);
            let peaks: Vec<f64> = bins.iter().map(|&i| i as f64 * df).collect();
            let exc = excitation_hz.or_else(|| {
                let (elo, ehi) = excitation_band?;
                bins.iter()
                    .copied()
                    .filter(|&i| {
                        let f = i as f64 * df;
                        f >= elo * 0.98 && f <= ehi * 1.02
                    })
                    .max_by(|&a, &b| self.power[a].total_cmp(&self.power[b]))
                    .map(|i| {
                        let cf = i as f64 * df;
                        golden_max(cf - 0.6 * df, cf + 0.6 * df, 24, &mut |f| {
                            let (re, im) = self.line(&c, 0.0, f, fs);
                            re * re + im * im
                        })
                        .0
                    })
            });
            if used_exc.is_none() {
                used_exc = exc;
            }
            let known: Vec<f64> = exc
                .map(|e| {
                    (1..=3)
                        .map(|m| f64::from(m) * e)
                        .filter(|&f| f > 2.0 * df && f < nyq - 2.0 * df)
                        .collect()
                })
                .unwrap_or_default();
            for &f in &known {
                self.subtract(&mut c, f, fs);
            }
            self.power_of(&c)?;
            let mut excl = known.clone();
            excl.extend(peaks);
            let floor: Vec<f64> = (0..=top_bin)
                .map(|i| {
                    let f = i as f64 * df;
                    super::floor::local_floor(&self.power, df, f, &excl, first, last, &mut scratch)
                        .map_or(g2, |p| {
                            let l = p / (2.0 * std::f64::consts::LN_2);
                            if l > 1.5 * g2 {
                                l
                            } else {
                                g2
                            }
                        })
                })
                .collect();
            self.scratch = scratch;
            cleaned_all.push(c);
            floors.push(floor);
            knowns.push(known);
        }
        // (capped comb, Σ ln(1 + |X|²/σ²)): the capped one is flat where its strong
        // orders stay within their main lobes; the logarithmic one peaks where the lines
        // are, without one strong line ruling it.
        let comb = |f: f64| -> (f64, f64) {
            let (mut sum, mut logs) = (0.0, 0.0);
            for ((c, floor), known) in cleaned_all.iter().zip(&floors).zip(&knowns) {
                for k in 1..=orders {
                    let fk = f64::from(k) * f;
                    if fk >= nyq - 2.0 * df || known.iter().any(|&g| (fk - g).abs() <= 2.0 * df) {
                        sum += 2.0;
                        logs += 3f64.ln();
                        continue;
                    }
                    let i = ((fk / df).round() as usize).min(floor.len() - 1);
                    let (re, im) = self.line(c, 0.0, fk, fs);
                    let z = (re * re + im * im) / floor[i].max(f64::MIN_POSITIVE);
                    sum += z.min(COMB_CAP);
                    logs += z.ln_1p();
                }
            }
            (sum, logs)
        };
        let step = 0.2 * df / k_max;
        let steps = (((hi - lo) / step).ceil() as usize).max(2);
        let mut values: Vec<(f64, f64, f64)> = Vec::with_capacity(steps + 1);
        let mut top = f64::NEG_INFINITY;
        for i in 0..=steps {
            let f = lo + (hi - lo) * i as f64 / steps as f64;
            let (v, l) = comb(f);
            values.push((f, v, l));
            top = top.max(v);
        }
        // On the capped comb's plateau (within 1 of its maximum), the logarithmic
        // comb's best, refined by golden section.
        let (f1, _, _) = values
            .iter()
            .copied()
            .filter(|v| v.1 >= top - 1.0)
            .max_by(|a, b| a.2.total_cmp(&b.2))
            .unwrap_or((lo, top, 0.0));
        let (bf, _) = golden_max((f1 - step).max(lo), (f1 + step).min(hi), 16, &mut |f| {
            comb(f).1
        });
        let bv = comb(bf).0;
        // Without each window's two largest terms: two foreign lines that happen to sit
        // on two orders of some frequency in a wide range make no comb.
        let robust: f64 = cleaned_all
            .iter()
            .zip(&floors)
            .zip(&knowns)
            .map(|((c, floor), known)| {
                let mut t: Vec<f64> = (1..=orders)
                    .map(|k| {
                        let fk = f64::from(k) * bf;
                        if fk >= nyq - 2.0 * df || known.iter().any(|&g| (fk - g).abs() <= 2.0 * df)
                        {
                            return 2.0;
                        }
                        let i = ((fk / df).round() as usize).min(floor.len() - 1);
                        let (re, im) = self.line(c, 0.0, fk, fs);
                        ((re * re + im * im) / floor[i].max(f64::MIN_POSITIVE)).min(COMB_CAP)
                    })
                    .collect();
                t.sort_by(f64::total_cmp);
                t.iter()
                    .take(t.len().saturating_sub(ROBUST_DROP))
                    .sum::<f64>()
            })
            .sum();
        let mut caps: Vec<f64> = values.iter().map(|v| v.1).collect();
        let mid = caps.len() / 2;
        let median = *caps.select_nth_unstable_by(mid, f64::total_cmp).1;
        let looks = ((hi - lo) * k_max / df).max(1.0);
        let w = windows.len().max(1) as f64;
        let dof = 2.0 * k_max * w;
        let kept = (k_max - ROBUST_DROP as f64).max(1.0);
        Ok(CombPeak {
            hz: bf,
            statistic: bv,
            threshold: crate::numeric::gamma::chi2_isf(dof, 1e-3 / looks),
            robust_statistic: robust,
            robust_threshold: crate::numeric::gamma::chi2_isf(2.0 * kept * w, 1e-3 / looks),
            median_statistic: median,
            windows: windows.len(),
            orders,
            excitation_hz: used_exc,
        })
    }
}

/// Bins beyond the band's top whose orders are left out of the floor estimates.
const HALF_WIDTH_MARGIN: f64 = super::floor::HALF_WIDTH_BINS;

#[cfg(test)]
mod tests {
    use super::*;

    /// A sum of harmonics with known amplitudes and phases, off the DFT bins.
    #[test]
    fn recovers_harmonics_and_relative_phase() {
        let fs = 10_000.0;
        let n = 10_000;
        let f0 = 14.1264;
        let amps = [3.0, 1.5, 0.5];
        let phases = [0.3, -1.1, 2.0];
        let make = |t0: f64| -> Vec<f64> {
            (0..n)
                .map(|i| {
                    let t = i as f64 / fs + t0;
                    7.0 + (0..3)
                        .map(|k| {
                            let kk = (k + 1) as f64;
                            amps[k] * (2.0 * std::f64::consts::PI * kk * f0 * t + phases[k]).cos()
                        })
                        .sum::<f64>()
                })
                .collect()
        };
        let plan = OrderPlan::new(n, fs).unwrap();
        let mut out = Vec::new();
        let x = make(0.0);
        plan.lines(&x, fs, f0, 3, &mut out);
        for (k, l) in out.iter().enumerate() {
            // Leakage of the other lines (≥ 14 bins away) through Hann sidelobes.
            assert!((l.amplitude - amps[k]).abs() < 1e-3 * amps[0], "{l:?}");
        }
        // Relative phase: Y_k has the phase φ_k − k·φ_1 (the DFT of cos(ωt + φ) has
        // phase φ, and a Hann window of whole-sample length keeps it up to the window's
        // own linear phase, which Y_k removes as it removes any start time).
        let mut shifted = Vec::new();
        plan.lines(&make(0.0123), fs, f0, 3, &mut shifted);
        for (a, b) in out.iter().zip(&shifted) {
            assert!((a.in_phase - b.in_phase).abs() < 2e-3, "{a:?} {b:?}");
            assert!((a.quadrature - b.quadrature).abs() < 2e-3, "{a:?} {b:?}");
        }
        assert!(out[0].quadrature.abs() < 1e-9 && out[0].in_phase > 0.0);
    }

    /// White noise of σ = 2: σ_c² = 3σ²/n, and the spread of Re X over many windows.
    #[test]
    fn noise_floor_of_white_noise() {
        let n = 4096;
        let fs = 1000.0;
        let mut plan = OrderPlan::new(n, fs).unwrap();
        let mut g = crate::noise::Gaussian::new(3);
        let truth = 2.0 * (3.0 / n as f64).sqrt();
        let mut re = Vec::new();
        let mut out = Vec::new();
        for _ in 0..200 {
            let x: Vec<f64> = (0..n).map(|_| 2.0 * g.sample()).collect();
            let est = plan.component_noise(&x).unwrap();
            // 2047 bins: the median's standard error is about 3 %.
            assert!((est / truth - 1.0).abs() < 0.12, "{est} vs {truth}");
            plan.lines(&x, fs, 37.3, 1, &mut out);
            re.push(out[0].amplitude);
        }
        // |X| of noise is Rayleigh with mean σ_c·√(π/2).
        let mean = re.iter().sum::<f64>() / re.len() as f64;
        let rayleigh = truth * (std::f64::consts::PI / 2.0).sqrt();
        assert!((mean / rayleigh - 1.0).abs() < 0.1, "{mean} vs {rayleigh}");
    }

    /// A strong line 3.6 bins from the 7th order leaks into it through the Hann
    /// sidelobes; subtracted first, it does not.
    #[test]
    fn interferer_is_removed() {
        let (fs, n, f0) = (10_000.0, 10_000, 17.658);
        let x: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / fs;
                500.0 * (2.0 * std::f64::consts::PI * 120.0 * t + 0.4).sin()
                    + 1.0 * (2.0 * std::f64::consts::PI * 7.0 * f0 * t).cos()
            })
            .collect();
        let plan = OrderPlan::new(n, fs).unwrap();
        let (mut out, mut scratch) = (Vec::new(), Vec::new());
        plan.lines(&x, fs, f0, 8, &mut out);
        let leaked = (out[6].amplitude - 1.0).abs();
        assert!(leaked > 0.5, "the leak this guards against: {leaked}");
        plan.lines_without(&x, fs, f0, 8, &[120.0, 240.0], &mut scratch, &mut out);
        assert!((out[6].amplitude - 1.0).abs() < 0.05, "{:?}", out[6]);
        // 8 × 17.658 = 141.3 Hz is clear of 120 Hz; 7 × 17.658 = 123.6 Hz too (3.6 bins).
        assert!(out.iter().all(|l| l.amplitude.is_finite()));
        plan.lines_without(&x, fs, f0, 8, &[123.0], &mut scratch, &mut out);
        assert!(out[6].amplitude.is_nan(), "within two bins: not measured");
    }

    /// Pink noise under an excitation line: each order's local floor is the variance of
    /// its line's components (the mean of `|X_k|²/(2σ_k²)` over windows near 1), where
    /// the global (white) estimate is several times too low.
    #[test]
    fn local_floor_follows_pink_noise() {
        let (fs, n, f0) = (10_000.0, 10_000, 14.1);
        let mut plan = OrderPlan::new(n, fs).unwrap();
        let opts = MeasureOptions {
            excitation_hz: Some(120.0),
            local_noise: true,
            foreign_lines: true,
            ..MeasureOptions::default()
        };
        let (mut scratch, mut out) = (Vec::new(), Vec::new());
        let trials = 60;
        let mut z = vec![0.0; 8];
        let mut zg = vec![0.0; 8];
        for t in 0..trials {
            let mut x: Vec<f64> = (0..n)
                .map(|i| 350e-9 * (2.0 * std::f64::consts::PI * 120.0 * i as f64 / fs).sin())
                .collect();
            crate::noise::add_coloured_noise(
                &mut x,
                20.0,
                900 + t,
                crate::noise::NoiseColour::Pink,
            );
            let m = plan
                .measure(&x, fs, f0, 8, &opts, &mut scratch, &mut out)
                .unwrap();
            for k in 0..8 {
                let a = out[k].amplitude;
                if a.is_finite() {
                    z[k] += a * a / (2.0 * m.noise[k] * m.noise[k]) / trials as f64;
                    zg[k] += a * a / (2.0 * m.global_noise * m.global_noise) / trials as f64;
                }
            }
        }
        eprintln!("local {z:?}\nglobal {zg:?}");
        // Order 8 (8 × 14.1 = 112.8 Hz) lies 7 bins from the excitation: not held to it.
        for (k, zk) in z.iter().enumerate().take(7) {
            assert!((0.6..1.6).contains(zk), "order {}: {zk}", k + 1);
        }
        assert!(zg[0] > 5.0, "{zg:?}");
    }

    /// `Σ w_n (x_n − x̄) e^{iθn}` by a compensated (Neumaier) sum over phases formed
    /// exactly: `θ·n` as a product and its rounding error (`mul_add`), each term's
    /// `sin_cos` corrected by that error.
    fn exact_line(x: &[f64], w: &[f64], mean: f64, theta: f64) -> (f64, f64) {
        let mut acc = [(0.0f64, 0.0f64); 2];
        let mut add = |i: usize, t: f64| {
            let (s, c) = &mut acc[i];
            let u = *s + t;
            *c += if s.abs() >= t.abs() {
                (*s - u) + t
            } else {
                (t - u) + *s
            };
            *s = u;
        };
        for (i, (&xi, &wi)) in x.iter().zip(w).enumerate() {
            let n = i as f64;
            let p = theta * n;
            let e = theta.mul_add(n, -p);
            let (sp, cp) = p.sin_cos();
            let v = wi * (xi - mean);
            add(0, v * (cp - e * sp));
            add(1, v * (sp + e * cp));
        }
        (acc[0].0 + acc[0].1, acc[1].0 + acc[1].1)
    }

    /// The kernel against the exact sum on a 1 s window at 10 kHz: a unit line at each
    /// frequency over noise (both forms of the recurrence: below and above fs/4), 1, 2,
    /// 3 and 4 lanes per pass; relative error ≤ 1e-12, and the same line whatever lanes
    /// it shares a pass with.
    #[test]
    fn kernel_matches_exact_sum() {
        let (fs, n) = (10_000.0, 10_000);
        let plan = OrderPlan::new(n, fs).unwrap();
        let mut g = crate::noise::Gaussian::new(77);
        let freqs = [
            0.73, 14.1264, 28.2528, 56.5, 113.0, 119.97, 480.3, 1234.5, 2499.9, 2600.2, 4321.0,
            4999.3,
        ];
        let mut worst: f64 = 0.0;
        for &f in &freqs {
            let x: Vec<f64> = (0..n)
                .map(|i| {
                    3.0 + (2.0 * std::f64::consts::PI * f * i as f64 / fs + 0.7).cos()
                        + 0.1 * g.sample()
                })
                .collect();
            let mean = x.iter().sum::<f64>() / n as f64;
            let theta = -2.0 * std::f64::consts::PI * f / fs;
            let (er, ei) = exact_line(&x, &plan.window, mean, theta);
            let (er, ei) = (er * plan.gain, ei * plan.gain);
            let raw = Samples::Raw {
                x: &x,
                w: &plan.window,
                mean,
            };
            let (re, im) = plan.line_of(raw, f, fs);
            let rel = (re - er).hypot(im - ei) / er.hypot(ei);
            eprintln!("{f} Hz: relative error {rel:.1e}");
            assert!(rel <= 1e-12, "{f} Hz: {rel:e}");
            worst = worst.max(rel);
            // In a pass with other frequencies, tapered first: the same bits.
            let mut tapered = Vec::new();
            plan.taper(&x, mean, &mut tapered);
            let mut out = Vec::new();
            for lanes in 1..=4 {
                let mut fl = vec![f];
                fl.extend(freqs.iter().take(lanes - 1).map(|&h| h * 1.01));
                plan.lines_at(Samples::Tapered(&tapered), &fl, fs, &mut out);
                assert_eq!(out[0], (re, im), "{f} Hz in {lanes} lanes");
                plan.lines_at(raw, &fl, fs, &mut out);
                assert_eq!(out[0], (re, im), "{f} Hz in {lanes} lanes, raw");
            }
        }
        eprintln!("worst relative error against the exact sum: {worst:e}");
    }

    #[test]
    fn beyond_nyquist_is_nan() {
        let plan = OrderPlan::new(256, 100.0).unwrap();
        let mut out = Vec::new();
        plan.lines(&vec![0.0; 256], 100.0, 30.0, 2, &mut out);
        assert!(out[0].amplitude.is_finite() && out[1].amplitude.is_nan());
    }
}
