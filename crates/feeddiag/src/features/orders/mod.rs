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
    /// The zoom DFT of the fundamental search ([`zoom::ZoomPlan`]), planned when first
    /// needed.
    zoom: Option<zoom::ZoomPlan>,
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
            zoom: None,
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

mod comb;
mod kernel;
mod measure;
#[cfg(test)]
mod tests;
mod zoom;

pub use comb::{CombPeak, ROBUST_DROP};
use kernel::{above_quarter, angle, dft_lanes, widen, Samples, LANES};
pub(crate) use measure::golden_max;
pub use measure::*;
