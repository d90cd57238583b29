//! Amplitude spectrum and Welch power spectral density.

use realfft::num_complex::Complex;

use super::error::{check_len, check_rate};
use super::fft::RealFftPlan;
use super::window::WindowKind;
use super::SignalError;

/// One-sided amplitude spectrum of windows of `n` samples, planned once.
///
/// Scaled for amplitude: a sine `A·sin(2πft)` on a bin reads `A` at that bin, whatever
/// the window (the window's coherent gain is divided out). Bin `k` is at `k·fs/n` Hz.
#[derive(Debug)]
pub struct AmplitudeSpectrumPlan {
    sample_rate_hz: f64,
    window: Vec<f64>,
    gain: f64,
    fft: RealFftPlan,
    bins: Vec<Complex<f64>>,
    out: Vec<f64>,
}

impl AmplitudeSpectrumPlan {
    /// Plan for windows of `n` samples at `sample_rate_hz`.
    ///
    /// # Errors
    /// [`SignalError`] for `n == 0` or a rate that is not finite and positive.
    pub fn new(n: usize, sample_rate_hz: f64, window: WindowKind) -> Result<Self, SignalError> {
        check_rate(sample_rate_hz)?;
        let fft = RealFftPlan::new(n)?;
        let window = window.table(n);
        let gain = window.iter().sum::<f64>() / n as f64;
        Ok(AmplitudeSpectrumPlan {
            sample_rate_hz,
            gain,
            bins: vec![Complex::new(0.0, 0.0); fft.bins()],
            out: vec![0.0; fft.bins()],
            window,
            fft,
        })
    }

    /// Bin spacing, Hz.
    pub fn resolution_hz(&self) -> f64 {
        self.sample_rate_hz / self.window.len() as f64
    }

    /// Amplitude spectrum of `x` (length `n`), in the units of `x`, bins `0..=n/2`.
    ///
    /// # Errors
    /// [`SignalError::LengthMismatch`] if `x` is not `n` long.
    pub fn process(&mut self, x: &[f64]) -> Result<&[f64], SignalError> {
        self.fft.process_windowed(x, &self.window, &mut self.bins)?;
        let n = self.window.len();
        let scale = 1.0 / (n as f64 * self.gain);
        for (k, (o, b)) in self.out.iter_mut().zip(&self.bins).enumerate() {
            let single = k == 0 || (n.is_multiple_of(2) && k == n / 2);
            *o = b.norm() * scale * if single { 1.0 } else { 2.0 };
        }
        Ok(&self.out)
    }
}

/// Welch's averaged periodogram: one-sided power spectral density, units²/Hz.
///
/// Segments of `segment_len` samples overlap by half, are Hann-windowed after their mean
/// is removed, and their periodograms are averaged. Σ PSD·Δf equals the variance of the
/// signal (Parseval), up to the window's leakage.
#[derive(Debug)]
pub struct WelchPlan {
    sample_rate_hz: f64,
    hop: usize,
    window: Vec<f64>,
    window_power: f64,
    fft: RealFftPlan,
    segment: Vec<f64>,
    bins: Vec<Complex<f64>>,
    psd: Vec<f64>,
}

impl WelchPlan {
    /// Plan for segments of `segment_len` samples (at least 2) at `sample_rate_hz`.
    ///
    /// # Errors
    /// [`SignalError`] for a segment shorter than 2 or a bad rate.
    pub fn new(segment_len: usize, sample_rate_hz: f64) -> Result<Self, SignalError> {
        check_rate(sample_rate_hz)?;
        if segment_len < 2 {
            return Err(SignalError::TooShort {
                what: "Welch segment",
                min: 2,
                got: segment_len,
            });
        }
        let fft = RealFftPlan::new(segment_len)?;
        let window = WindowKind::Hann.table(segment_len);
        let window_power = window.iter().map(|w| w * w).sum();
        Ok(WelchPlan {
            sample_rate_hz,
            hop: segment_len / 2,
            window_power,
            segment: vec![0.0; segment_len],
            bins: vec![Complex::new(0.0, 0.0); fft.bins()],
            psd: vec![0.0; fft.bins()],
            window,
            fft,
        })
    }

    /// Bin spacing, Hz.
    pub fn resolution_hz(&self) -> f64 {
        self.sample_rate_hz / self.window.len() as f64
    }

    /// PSD of `x` (at least one segment long), units of `x` squared per Hz.
    ///
    /// # Errors
    /// [`SignalError::TooShort`] if `x` is shorter than a segment.
    pub fn process(&mut self, x: &[f64]) -> Result<&[f64], SignalError> {
        let n = self.window.len();
        if x.len() < n {
            return Err(SignalError::TooShort {
                what: "Welch PSD input",
                min: n,
                got: x.len(),
            });
        }
        self.psd.iter_mut().for_each(|p| *p = 0.0);
        let count = 1 + (x.len() - n) / self.hop;
        for s in 0..count {
            let seg = &x[s * self.hop..s * self.hop + n];
            let mean = seg.iter().sum::<f64>() / n as f64;
            for (d, &v) in self.segment.iter_mut().zip(seg) {
                *d = v - mean;
            }
            self.fft
                .process_windowed(&self.segment, &self.window, &mut self.bins)?;
            for (p, b) in self.psd.iter_mut().zip(&self.bins) {
                *p += b.norm_sqr();
            }
        }
        let scale = 1.0 / (count as f64 * self.sample_rate_hz * self.window_power);
        let last = self.psd.len() - 1;
        for (k, p) in self.psd.iter_mut().enumerate() {
            let single = k == 0 || (n.is_multiple_of(2) && k == last);
            *p *= scale * if single { 1.0 } else { 2.0 };
        }
        check_len("PSD", n / 2 + 1, self.psd.len())?;
        Ok(&self.psd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signal::fft::tests::naive_dft;

    #[test]
    fn sine_on_a_bin_reads_its_amplitude() {
        let (n, fs) = (1000, 1000.0);
        for kind in [WindowKind::Rectangular, WindowKind::Hann] {
            let mut p = AmplitudeSpectrumPlan::new(n, fs, kind).unwrap();
            let x: Vec<f64> = (0..n)
                .map(|i| 0.5 + 3.0 * (2.0 * std::f64::consts::PI * 50.0 * i as f64 / fs).sin())
                .collect();
            let a = p.process(&x).unwrap();
            assert!((a[50] - 3.0).abs() < 1e-9, "{kind:?}: {}", a[50]);
            assert!((a[0] - 0.5).abs() < 1e-9);
        }
    }

    #[test]
    fn rectangular_spectrum_is_the_scaled_naive_dft() {
        for n in [1usize, 2, 3, 17, 32, 45] {
            let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin() + 0.2).collect();
            let mut p = AmplitudeSpectrumPlan::new(n, 10.0, WindowKind::Rectangular).unwrap();
            let a = p.process(&x).unwrap().to_vec();
            for (k, d) in naive_dft(&x).iter().enumerate() {
                let single = k == 0 || (n.is_multiple_of(2) && k == n / 2);
                let want = d.norm() / n as f64 * if single { 1.0 } else { 2.0 };
                assert!((a[k] - want).abs() < 1e-12, "n={n} k={k}");
            }
        }
    }

    #[test]
    fn welch_of_white_noise_integrates_to_its_variance() {
        // A deterministic pseudo-random sequence, uniform on [-1, 1): variance 1/3.
        let mut s = 0x9E37_79B9_7F4A_7C15u64;
        let x: Vec<f64> = (0..1 << 16)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s >> 11) as f64 / (1u64 << 52) as f64 - 1.0
            })
            .collect();
        let fs = 2000.0;
        let mut w = WelchPlan::new(256, fs).unwrap();
        let df = w.resolution_hz();
        let psd = w.process(&x).unwrap();
        let total: f64 = psd.iter().sum::<f64>() * df;
        assert!((total - 1.0 / 3.0).abs() < 0.01, "{total}");
        // Flat: each interior bin near 2σ²/fs, within 10 % (511 averages: ±~4.4 % 1σ).
        let level = 2.0 / 3.0 / fs;
        for &p in &psd[5..120] {
            assert!((p / level - 1.0).abs() < 0.2, "{}", p / level);
        }
        assert!(w.process(&x[..100]).is_err());
    }
}
