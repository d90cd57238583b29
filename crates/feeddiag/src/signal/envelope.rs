//! The analytic signal of a band, its envelope and the (squared) envelope spectrum.
//!
//! The band-pass is ideal and done in the frequency domain, the way Randall & Antoni
//! (2011, "Rolling element bearing diagnostics — a tutorial", §3.2) recommend: the
//! one-sided spectrum of the signal is kept inside the band, doubled, the rest set to
//! zero, and the inverse FFT of that is the analytic signal `z = x_bp + i·H[x_bp]` of the
//! band-passed signal. Its modulus is the envelope; `|z|²` the squared envelope, whose
//! spectrum (SES) shows the repetition frequencies of bearing impacts.

use std::sync::Arc;

use realfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};

use super::error::{check_len, check_rate};
use super::fft::RealFftPlan;
use super::window::WindowKind;
use super::{Band, SignalError};

/// Which spectrum of the envelope to compute.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EnvelopeKind {
    /// Spectrum of `|z|²` (units of the signal squared): the usual choice (Randall & Antoni).
    #[default]
    Squared,
    /// Spectrum of `|z|` (units of the signal).
    Magnitude,
}

/// Envelope analysis of windows of `n` samples at a fixed rate, planned once.
pub struct EnvelopePlan {
    n: usize,
    sample_rate_hz: f64,
    forward: RealFftPlan,
    inverse: Arc<dyn Fft<f64>>,
    spectrum: Vec<Complex<f64>>,
    analytic: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
    envelope: Vec<f64>,
    window: Vec<f64>,
    window_gain: f64,
    out: Vec<f64>,
}

impl std::fmt::Debug for EnvelopePlan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EnvelopePlan")
            .field("n", &self.n)
            .field("sample_rate_hz", &self.sample_rate_hz)
            .finish()
    }
}

impl EnvelopePlan {
    /// Plan envelope analysis of `n`-sample windows (at least 4) at `sample_rate_hz`.
    ///
    /// # Errors
    /// [`SignalError`] for `n < 4` or a bad rate.
    pub fn new(n: usize, sample_rate_hz: f64) -> Result<Self, SignalError> {
        check_rate(sample_rate_hz)?;
        if n < 4 {
            return Err(SignalError::TooShort {
                what: "envelope analysis",
                min: 4,
                got: n,
            });
        }
        let forward = RealFftPlan::new(n)?;
        let inverse = FftPlanner::new().plan_fft_inverse(n);
        let window = WindowKind::Hann.table(n);
        let window_gain = window.iter().sum::<f64>() / n as f64;
        Ok(EnvelopePlan {
            n,
            sample_rate_hz,
            spectrum: vec![Complex::new(0.0, 0.0); forward.bins()],
            analytic: vec![Complex::new(0.0, 0.0); n],
            scratch: vec![Complex::new(0.0, 0.0); inverse.get_inplace_scratch_len()],
            envelope: vec![0.0; n],
            out: vec![0.0; forward.bins()],
            window,
            window_gain,
            forward,
            inverse,
        })
    }

    /// Window length `n`.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Always false.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Sample rate, Hz.
    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }

    /// Bin spacing of the envelope spectrum, Hz.
    pub fn resolution_hz(&self) -> f64 {
        self.sample_rate_hz / self.n as f64
    }

    /// The analytic signal of `x` band-passed to `band`, `n` complex samples.
    ///
    /// # Errors
    /// [`SignalError::LengthMismatch`] for a wrong length, [`SignalError::BadBand`] for a
    /// band outside `0..=fs/2` or narrower than a bin.
    pub fn analytic(&mut self, x: &[f64], band: Band) -> Result<&[Complex<f64>], SignalError> {
        check_len("envelope input", self.n, x.len())?;
        let bins = band.bins(self.n, self.sample_rate_hz)?;
        self.forward.process(x, &mut self.spectrum)?;
        let n = self.n;
        let nyquist = if n.is_multiple_of(2) {
            Some(n / 2)
        } else {
            None
        };
        let zero = Complex::new(0.0, 0.0);
        self.analytic.iter_mut().for_each(|z| *z = zero);
        let scale = 1.0 / n as f64;
        for k in bins {
            let factor = if k == 0 || Some(k) == nyquist {
                1.0
            } else {
                2.0
            };
            self.analytic[k] = self.spectrum[k] * (factor * scale);
        }
        self.inverse
            .process_with_scratch(&mut self.analytic, &mut self.scratch);
        Ok(&self.analytic)
    }

    /// The envelope `|z|` (or squared envelope `|z|²`) of `x` band-passed to `band`.
    ///
    /// # Errors
    /// As [`EnvelopePlan::analytic`].
    pub fn envelope(
        &mut self,
        x: &[f64],
        band: Band,
        kind: EnvelopeKind,
    ) -> Result<&[f64], SignalError> {
        self.analytic(x, band)?;
        for (e, z) in self.envelope.iter_mut().zip(&self.analytic) {
            *e = match kind {
                EnvelopeKind::Squared => z.norm_sqr(),
                EnvelopeKind::Magnitude => z.norm(),
            };
        }
        Ok(&self.envelope)
    }

    /// One-sided amplitude spectrum of the (squared) envelope of `x` in `band`, bins
    /// `0..=n/2` spaced [`EnvelopePlan::resolution_hz`] apart; the envelope's mean is
    /// removed and a Hann window applied (amplitude-corrected: a modulation of amplitude
    /// `a` in the envelope reads `a`). Units: the signal's squared for
    /// [`EnvelopeKind::Squared`], the signal's for [`EnvelopeKind::Magnitude`].
    ///
    /// # Errors
    /// As [`EnvelopePlan::analytic`].
    pub fn spectrum(
        &mut self,
        x: &[f64],
        band: Band,
        kind: EnvelopeKind,
    ) -> Result<&[f64], SignalError> {
        self.envelope(x, band, kind)?;
        let mean = self.envelope.iter().sum::<f64>() / self.n as f64;
        self.envelope.iter_mut().for_each(|e| *e -= mean);
        self.forward
            .process_windowed(&self.envelope, &self.window, &mut self.spectrum)?;
        let n = self.n;
        let scale = 1.0 / (n as f64 * self.window_gain);
        for (k, (o, b)) in self.out.iter_mut().zip(&self.spectrum).enumerate() {
            let single = k == 0 || (n.is_multiple_of(2) && k == n / 2);
            *o = b.norm() * scale * if single { 1.0 } else { 2.0 };
        }
        Ok(&self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn am(n: usize, fs: f64, fc: f64, fm: f64, m: f64) -> Vec<f64> {
        (0..n)
            .map(|i| {
                let t = i as f64 / fs;
                (1.0 + m * (2.0 * PI * fm * t).cos()) * (2.0 * PI * fc * t).cos()
            })
            .collect()
    }

    #[test]
    fn envelope_of_an_am_signal_is_its_modulation() {
        let (n, fs) = (4000, 4000.0);
        let x = am(n, fs, 1000.0, 25.0, 0.5);
        let mut p = EnvelopePlan::new(n, fs).unwrap();
        let env = p
            .envelope(&x, Band::new(900.0, 1100.0), EnvelopeKind::Magnitude)
            .unwrap();
        for (i, e) in env.iter().enumerate() {
            let want = 1.0 + 0.5 * (2.0 * PI * 25.0 * i as f64 / fs).cos();
            assert!((e - want).abs() < 1e-9, "i={i}: {e} vs {want}");
        }
    }

    #[test]
    fn squared_envelope_spectrum_of_am_has_closed_form_lines() {
        // (1 + m cos)² = 1 + m²/2 + 2m cos(ωt) + m²/2 cos(2ωt).
        let (n, fs, m) = (8000, 8000.0, 0.4);
        let x = am(n, fs, 2000.0, 40.0, m);
        let mut p = EnvelopePlan::new(n, fs).unwrap();
        let df = p.resolution_hz();
        let s = p
            .spectrum(&x, Band::new(1500.0, 2500.0), EnvelopeKind::Squared)
            .unwrap();
        let k = (40.0 / df) as usize;
        assert!((s[k] - 2.0 * m).abs() < 1e-9, "{}", s[k]);
        assert!((s[2 * k] - m * m / 2.0).abs() < 1e-9, "{}", s[2 * k]);
        assert!(s[3 * k] < 1e-9 && s[0] < 1e-9);
        // A band that misses the carrier sees (almost) nothing.
        let s = p
            .spectrum(&x, Band::new(100.0, 1000.0), EnvelopeKind::Squared)
            .unwrap();
        assert!(s.iter().all(|v| *v < 1e-12));
    }

    #[test]
    fn analytic_signal_of_a_cosine_is_a_phasor_for_odd_and_even_lengths() {
        for n in [64usize, 65] {
            let fs = n as f64;
            let x: Vec<f64> = (0..n)
                .map(|i| (2.0 * PI * 5.0 * i as f64 / fs).cos())
                .collect();
            let mut p = EnvelopePlan::new(n, fs).unwrap();
            let z = p.analytic(&x, Band::new(0.0, fs / 2.0)).unwrap();
            for (i, c) in z.iter().enumerate() {
                let a = 2.0 * PI * 5.0 * i as f64 / fs;
                assert!((c.re - a.cos()).abs() < 1e-9 && (c.im - a.sin()).abs() < 1e-9);
            }
        }
        let mut p = EnvelopePlan::new(64, 64.0).unwrap();
        assert!(p.analytic(&[0.0; 63], Band::new(1.0, 2.0)).is_err());
        assert!(matches!(
            p.analytic(&[0.0; 64], Band::new(1.0, 40.0)),
            Err(SignalError::BadBand { .. })
        ));
    }
}
