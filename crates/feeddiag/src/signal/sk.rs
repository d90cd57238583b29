//! Spectral kurtosis by the short-time Fourier transform (Antoni 2006).
//!
//! `SK(f) = ⟨|X(t,f)|⁴⟩ / ⟨|X(t,f)|²⟩² − 2` over the STFT frames: 0 for a stationary
//! Gaussian signal, negative for a stationary tone (−1), large where the signal is
//! impulsive. Frames are Hann-windowed and overlap by 3/4.

use realfft::num_complex::Complex;

use super::error::check_rate;
use super::fft::RealFftPlan;
use super::window::WindowKind;
use super::SignalError;

/// STFT spectral kurtosis with frames of `frame_len` samples, planned once.
#[derive(Debug)]
pub struct SpectralKurtosisPlan {
    sample_rate_hz: f64,
    hop: usize,
    window: Vec<f64>,
    fft: RealFftPlan,
    bins: Vec<Complex<f64>>,
    s2: Vec<f64>,
    s4: Vec<f64>,
    out: Vec<f64>,
}

impl SpectralKurtosisPlan {
    /// Plan for frames of `frame_len` samples (at least 4) at `sample_rate_hz`.
    ///
    /// # Errors
    /// [`SignalError`] for a frame shorter than 4 or a bad rate.
    pub fn new(frame_len: usize, sample_rate_hz: f64) -> Result<Self, SignalError> {
        check_rate(sample_rate_hz)?;
        if frame_len < 4 {
            return Err(SignalError::TooShort {
                what: "spectral kurtosis frame",
                min: 4,
                got: frame_len,
            });
        }
        let fft = RealFftPlan::new(frame_len)?;
        let b = fft.bins();
        Ok(SpectralKurtosisPlan {
            sample_rate_hz,
            hop: frame_len / 4,
            window: WindowKind::Hann.table(frame_len),
            bins: vec![Complex::new(0.0, 0.0); b],
            s2: vec![0.0; b],
            s4: vec![0.0; b],
            out: vec![0.0; b],
            fft,
        })
    }

    /// Bin spacing, Hz.
    pub fn resolution_hz(&self) -> f64 {
        self.sample_rate_hz / self.window.len() as f64
    }

    /// Spectral kurtosis of `x` at each bin `0..=frame_len/2` (dimensionless). Needs at
    /// least 8 frames for a meaningful estimate; bins with no energy read 0.
    ///
    /// # Errors
    /// [`SignalError::TooShort`] if `x` holds fewer than 8 frames.
    pub fn process(&mut self, x: &[f64]) -> Result<&[f64], SignalError> {
        let n = self.window.len();
        let min = n + 7 * self.hop;
        if x.len() < min {
            return Err(SignalError::TooShort {
                what: "spectral kurtosis input",
                min,
                got: x.len(),
            });
        }
        self.s2.iter_mut().for_each(|v| *v = 0.0);
        self.s4.iter_mut().for_each(|v| *v = 0.0);
        let frames = 1 + (x.len() - n) / self.hop;
        for f in 0..frames {
            let seg = &x[f * self.hop..f * self.hop + n];
            self.fft
                .process_windowed(seg, &self.window, &mut self.bins)?;
            for ((a, b), c) in self.s2.iter_mut().zip(self.s4.iter_mut()).zip(&self.bins) {
                let p = c.norm_sqr();
                *a += p;
                *b += p * p;
            }
        }
        let m = frames as f64;
        for ((o, &a), &b) in self.out.iter_mut().zip(&self.s2).zip(&self.s4) {
            *o = if a > 0.0 {
                (b / m) / (a / m).powi(2) - 2.0
            } else {
                0.0
            };
        }
        Ok(&self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signal::kurtogram::tests::{gaussian, impulses_in_resonance};

    #[test]
    fn gaussian_noise_has_sk_near_zero_and_impulses_do_not() {
        let fs = 10_000.0;
        let x = gaussian(1 << 16, 1.0, 11);
        let mut p = SpectralKurtosisPlan::new(128, fs).unwrap();
        let sk = p.process(&x).unwrap();
        // ~2045 frames (3/4 overlap, so ~512 independent): SK std ≈ sqrt(4/512)·(overlap
        // inflation) ≈ 0.1; the mean over interior bins is far tighter.
        let interior = &sk[4..60];
        let mean = interior.iter().sum::<f64>() / interior.len() as f64;
        assert!(mean.abs() < 0.1, "{mean}");
        assert!(interior.iter().all(|v| v.abs() < 0.5), "{interior:?}");

        let y = impulses_in_resonance(1 << 16, fs, 3000.0, 10.0, 12);
        let k3000 = (3000.0 / p.resolution_hz()).round() as usize;
        let sk = p.process(&y).unwrap();
        assert!(sk[k3000] > 5.0, "{}", sk[k3000]);
        assert!(p.process(&y[..100]).is_err());
    }
}
