//! A forward real FFT with its scratch, planned once for a length.

use std::sync::Arc;

use realfft::num_complex::Complex;
use realfft::{RealFftPlanner, RealToComplex};

use super::error::check_len;
use super::SignalError;

/// A planned forward real-to-complex FFT of length `n` with owned scratch.
///
/// `process` takes `n` real samples and writes the `n/2 + 1` complex bins of the
/// one-sided spectrum, unscaled (`X[k] = Σ x[t]·e^{−2πikt/n}`).
pub struct RealFftPlan {
    fft: Arc<dyn RealToComplex<f64>>,
    input: Vec<f64>,
    scratch: Vec<Complex<f64>>,
}

impl std::fmt::Debug for RealFftPlan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RealFftPlan")
            .field("len", &self.len())
            .finish()
    }
}

impl RealFftPlan {
    /// Plan a forward FFT of `n` real samples.
    ///
    /// # Errors
    /// [`SignalError::TooShort`] for `n == 0`.
    pub fn new(n: usize) -> Result<Self, SignalError> {
        Self::with_planner(&mut RealFftPlanner::new(), n)
    }

    /// Plan through a shared planner (so plans of equal length share twiddles).
    ///
    /// # Errors
    /// [`SignalError::TooShort`] for `n == 0`.
    pub fn with_planner(planner: &mut RealFftPlanner<f64>, n: usize) -> Result<Self, SignalError> {
        if n == 0 {
            return Err(SignalError::TooShort {
                what: "real FFT",
                min: 1,
                got: 0,
            });
        }
        let fft = planner.plan_fft_forward(n);
        Ok(RealFftPlan {
            input: fft.make_input_vec(),
            scratch: fft.make_scratch_vec(),
            fft,
        })
    }

    /// Signal length `n`.
    pub fn len(&self) -> usize {
        self.fft.len()
    }

    /// Always false: a plan has at least one sample.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Number of one-sided bins, `n/2 + 1`.
    pub fn bins(&self) -> usize {
        self.fft.complex_len()
    }

    /// Transform `x` (length `n`, left untouched) into `out` (length `n/2 + 1`).
    ///
    /// # Errors
    /// [`SignalError::LengthMismatch`] if a buffer has the wrong length.
    pub fn process(&mut self, x: &[f64], out: &mut [Complex<f64>]) -> Result<(), SignalError> {
        check_len("FFT input", self.len(), x.len())?;
        self.input.copy_from_slice(x);
        self.process_staged(out)
    }

    /// Transform `x` multiplied sample by sample by `window` (both of length `n`).
    ///
    /// # Errors
    /// [`SignalError::LengthMismatch`] if a buffer has the wrong length.
    pub fn process_windowed(
        &mut self,
        x: &[f64],
        window: &[f64],
        out: &mut [Complex<f64>],
    ) -> Result<(), SignalError> {
        check_len("FFT input", self.len(), x.len())?;
        check_len("window", self.len(), window.len())?;
        for ((d, &s), &w) in self.input.iter_mut().zip(x).zip(window) {
            *d = s * w;
        }
        self.process_staged(out)
    }

    fn process_staged(&mut self, out: &mut [Complex<f64>]) -> Result<(), SignalError> {
        check_len("FFT output", self.bins(), out.len())?;
        self.fft
            .process_with_scratch(&mut self.input, out, &mut self.scratch)?;
        Ok(())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Naive one-sided DFT, the reference for every FFT-based piece.
    pub(crate) fn naive_dft(x: &[f64]) -> Vec<Complex<f64>> {
        let n = x.len();
        (0..=n / 2)
            .map(|k| {
                x.iter()
                    .enumerate()
                    .fold(Complex::new(0.0, 0.0), |acc, (t, &v)| {
                        let a = -2.0 * std::f64::consts::PI * (k * t % n) as f64 / n as f64;
                        acc + Complex::new(a.cos(), a.sin()) * v
                    })
            })
            .collect()
    }

    #[test]
    fn matches_naive_dft_for_every_length_to_64_with_dirty_buffers() {
        for n in 1..=64usize {
            let x: Vec<f64> = (0..n)
                .map(|i| ((i * 7919) % 13) as f64 - 6.0 + 0.1 * i as f64)
                .collect();
            let mut plan = RealFftPlan::new(n).unwrap();
            let mut out = vec![Complex::new(f64::NAN, 1e300); plan.bins()];
            for _ in 0..2 {
                plan.process(&x, &mut out).unwrap();
                let want = naive_dft(&x);
                for (a, b) in out.iter().zip(&want) {
                    assert!((a - b).norm() < 1e-9 * (1.0 + b.norm()), "n={n}");
                }
            }
        }
    }

    #[test]
    fn wrong_lengths_are_errors() {
        let mut plan = RealFftPlan::new(8).unwrap();
        let mut out = vec![Complex::new(0.0, 0.0); 5];
        assert_eq!(
            plan.process(&[0.0; 7], &mut out),
            Err(SignalError::LengthMismatch {
                what: "FFT input",
                expected: 8,
                got: 7
            })
        );
        let mut short = vec![Complex::new(0.0, 0.0); 4];
        assert!(matches!(
            plan.process(&[0.0; 8], &mut short),
            Err(SignalError::LengthMismatch {
                expected: 5,
                got: 4,
                ..
            })
        ));
        assert!(RealFftPlan::new(0).is_err());
    }
}
