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
//! The lines are taken at the computed frequency, not searched within a slip tolerance:
//! the model does not slip, and a search would pick noise peaks at the high orders. A
//! measured bearing that slips needs the envelope features instead.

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
}

/// Samples after which the phasor recurrence is re-seeded from `sin_cos` (keeps the
/// rounding drift of the rotation below 1e-13).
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

    /// The complex line at `f_hz`: `2/Σw · Σ w_n (x_n − x̄) e^{−2πi f n/fs}`.
    fn line(&self, x: &[f64], mean: f64, f_hz: f64, fs: f64) -> (f64, f64) {
        let theta = -2.0 * std::f64::consts::PI * f_hz / fs;
        let (s1, c1) = theta.sin_cos();
        let (mut re, mut im) = (0.0, 0.0);
        for (block, (xs, ws)) in x.chunks(RESEED).zip(self.window.chunks(RESEED)).enumerate() {
            let (mut s, mut c) = (theta * (block * RESEED) as f64).sin_cos();
            for (&xi, &wi) in xs.iter().zip(ws) {
                let v = wi * (xi - mean);
                re += v * c;
                im += v * s;
                let c2 = c * c1 - s * s1;
                s = s * c1 + c * s1;
                c = c2;
            }
        }
        (re * self.gain, im * self.gain)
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
                let (re, im) = self.line(cleaned, 0.0, f, fs);
                // x_n ≈ |X| cos(ωn + arg X) = Re X cos ωn − Im X sin ωn, with the sign of
                // the DFT's e^{−iωn}: X = Σ … (cos ωn − i sin ωn), so a·cos(ωn + φ)
                // gives X = a e^{iφ}.
                let w = 2.0 * std::f64::consts::PI * f / fs;
                for (i, v) in cleaned.iter_mut().enumerate() {
                    let (s, c) = (w * i as f64).sin_cos();
                    *v -= re * c - im * s;
                }
            }
            cleaned
        };
        let mean = if interferers.is_empty() { mean } else { 0.0 };
        let mut phi1 = 0.0;
        for k in 1..=orders {
            let f = f64::from(k) * base_hz;
            let masked = interferers.iter().any(|&g| (f - g).abs() <= 2.0 * df);
            if masked || !(f.is_finite() && f > 0.0 && f < 0.5 * fs) {
                out.push(OrderLine {
                    order: k,
                    frequency_hz: f,
                    amplitude: f64::NAN,
                    in_phase: f64::NAN,
                    quadrature: f64::NAN,
                });
                continue;
            }
            let (re, im) = self.line(x, mean, f, fs);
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
            });
        }
    }
}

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

    #[test]
    fn beyond_nyquist_is_nan() {
        let plan = OrderPlan::new(256, 100.0).unwrap();
        let mut out = Vec::new();
        plan.lines(&vec![0.0; 256], 100.0, 30.0, 2, &mut out);
        assert!(out[0].amplitude.is_finite() && out[1].amplitude.is_nan());
    }
}
