//! Cepstral pre-whitening (CPW): the spectrum divided by its own magnitude.
//!
//! Setting the real cepstrum to zero everywhere except quefrency zero is the same as
//! `y = IFFT(X / |X|)` (Sawalhi & Randall 2011; Borghesani et al. 2013). It flattens the
//! spectrum, removing discrete components (gear mesh, shaft harmonics, the excitation)
//! and resonance colouring in one step, so that impulsive bearing signals dominate; it is
//! the basis of Smith & Randall's (2015) Method 2 on the CWRU data.

use std::sync::Arc;

use realfft::num_complex::Complex;
use realfft::{ComplexToReal, RealFftPlanner};

use super::error::check_len;
use super::fft::RealFftPlan;
use super::SignalError;

/// Cepstral pre-whitening of `n`-sample windows, planned once.
pub struct PrewhitenPlan {
    forward: RealFftPlan,
    inverse: Arc<dyn ComplexToReal<f64>>,
    spectrum: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
    out: Vec<f64>,
}

impl std::fmt::Debug for PrewhitenPlan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PrewhitenPlan")
            .field("n", &self.out.len())
            .finish()
    }
}

impl PrewhitenPlan {
    /// Plan pre-whitening of windows of `n` samples (at least 2).
    ///
    /// # Errors
    /// [`SignalError::TooShort`] for `n < 2`.
    pub fn new(n: usize) -> Result<Self, SignalError> {
        if n < 2 {
            return Err(SignalError::TooShort {
                what: "cepstral pre-whitening",
                min: 2,
                got: n,
            });
        }
        let forward = RealFftPlan::new(n)?;
        let inverse = RealFftPlanner::new().plan_fft_inverse(n);
        Ok(PrewhitenPlan {
            spectrum: inverse.make_input_vec(),
            scratch: inverse.make_scratch_vec(),
            out: inverse.make_output_vec(),
            forward,
            inverse,
        })
    }

    /// The pre-whitened signal `IFFT(X/|X|)` of `x` (length `n`), with the DC bin set to
    /// zero (zero mean) and bins of zero magnitude left at zero. Dimensionless: every
    /// other bin of its spectrum has magnitude 1, so only its shape carries meaning.
    ///
    /// # Errors
    /// [`SignalError::LengthMismatch`] for a wrong length.
    pub fn process(&mut self, x: &[f64]) -> Result<&[f64], SignalError> {
        check_len("pre-whitening input", self.out.len(), x.len())?;
        self.forward.process(x, &mut self.spectrum)?;
        let peak = self.spectrum.iter().map(|c| c.norm()).fold(0.0, f64::max);
        let tiny = peak * 1e-13;
        let n = self.out.len();
        let last = self.spectrum.len() - 1;
        for (k, c) in self.spectrum.iter_mut().enumerate() {
            let m = c.norm();
            *c = if k == 0 || m <= tiny {
                Complex::new(0.0, 0.0)
            } else {
                *c / (m * n as f64)
            };
            if k == last && n.is_multiple_of(2) {
                c.im = 0.0;
            }
        }
        self.inverse
            .process_with_scratch(&mut self.spectrum, &mut self.out, &mut self.scratch)?;
        Ok(&self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::time::TimeFeatures;
    use std::f64::consts::PI;

    #[test]
    fn output_spectrum_is_flat() {
        for n in [64usize, 99] {
            let x: Vec<f64> = (0..n)
                .map(|i| ((i * i) % 17) as f64 + (i as f64).sin())
                .collect();
            let mut p = PrewhitenPlan::new(n).unwrap();
            let y = p.process(&x).unwrap().to_vec();
            let mut f = RealFftPlan::new(n).unwrap();
            let mut s = vec![Complex::new(0.0, 0.0); f.bins()];
            f.process(&y, &mut s).unwrap();
            assert!(s[0].norm() < 1e-12);
            for c in &s[1..] {
                assert!((c.norm() - 1.0).abs() < 1e-9, "n={n}: {}", c.norm());
            }
        }
    }

    #[test]
    fn whitening_unmasks_impulses_under_a_strong_tone() {
        // A tone 100× stronger than a train of impulses: raw kurtosis ≈ 1.5 (the sine's);
        // after pre-whitening the impulses dominate.
        let n = 4096;
        let x: Vec<f64> = (0..n)
            .map(|i| {
                let tone = 100.0 * (2.0 * PI * 0.0371 * i as f64).sin();
                let imp = if i % 256 == 7 { 20.0 } else { 0.0 };
                tone + imp
            })
            .collect();
        let raw = TimeFeatures::compute(&x).unwrap().kurtosis;
        let mut p = PrewhitenPlan::new(n).unwrap();
        let white = TimeFeatures::compute(p.process(&x).unwrap())
            .unwrap()
            .kurtosis;
        assert!(raw < 2.0, "{raw}");
        assert!(white > 5.0, "{white}");
    }
}
