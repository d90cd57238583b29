//! Frequency bands and their bin ranges.

use serde::{Deserialize, Serialize};

use super::SignalError;

/// A frequency band `[low_hz, high_hz]`, Hz.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Band {
    /// Lower edge, Hz.
    pub low_hz: f64,
    /// Upper edge, Hz.
    pub high_hz: f64,
}

impl Band {
    /// A band from its edges, Hz (not checked; see [`Band::bins`]).
    pub fn new(low_hz: f64, high_hz: f64) -> Self {
        Band { low_hz, high_hz }
    }

    /// Centre frequency, Hz.
    pub fn centre_hz(&self) -> f64 {
        0.5 * (self.low_hz + self.high_hz)
    }

    /// Width, Hz.
    pub fn width_hz(&self) -> f64 {
        self.high_hz - self.low_hz
    }

    /// The one-sided bins `k` of an `n`-point DFT at `fs` Hz whose centre frequency
    /// `k·fs/n` lies in the band, as the half-open range `lo..hi`.
    ///
    /// # Errors
    /// [`SignalError::BadBand`] if the band is not finite, not inside `0..=fs/2`, or
    /// holds no bin.
    pub fn bins(
        &self,
        n: usize,
        sample_rate_hz: f64,
    ) -> Result<std::ops::Range<usize>, SignalError> {
        let nyquist_hz = 0.5 * sample_rate_hz;
        let bad = SignalError::BadBand {
            low_hz: self.low_hz,
            high_hz: self.high_hz,
            nyquist_hz,
        };
        if !(self.low_hz.is_finite() && self.high_hz.is_finite())
            || self.low_hz < 0.0
            || self.high_hz <= self.low_hz
            || self.high_hz > nyquist_hz * (1.0 + 1e-12)
        {
            return Err(bad);
        }
        let df = sample_rate_hz / n as f64;
        let last = n / 2;
        let lo = ((self.low_hz / df).ceil() as usize).min(last + 1);
        let hi = (((self.high_hz / df).floor() as usize) + 1).min(last + 1);
        if hi <= lo {
            return Err(bad);
        }
        Ok(lo..hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_of_a_band() {
        // n = 100 at 100 Hz: bins 1 Hz apart, 0..=50.
        assert_eq!(Band::new(10.0, 20.0).bins(100, 100.0).unwrap(), 10..21);
        assert_eq!(Band::new(0.0, 50.0).bins(100, 100.0).unwrap(), 0..51);
        assert_eq!(Band::new(10.5, 10.9).bins(100, 100.0).ok(), None);
        assert!(Band::new(10.0, 60.0).bins(100, 100.0).is_err());
        assert!(Band::new(f64::NAN, 1.0).bins(100, 100.0).is_err());
    }
}
