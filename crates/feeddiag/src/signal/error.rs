//! Errors of the signal-processing layer.

/// Why a signal-processing plan could not be built or run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SignalError {
    /// A buffer of the wrong length was passed to a plan.
    #[error("{what}: length {got} (expected {expected})")]
    LengthMismatch {
        /// Which buffer.
        what: &'static str,
        /// The length the plan was built for.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A signal too short for the requested analysis.
    #[error("{what}: {got} samples (expected at least {min})")]
    TooShort {
        /// Which analysis.
        what: &'static str,
        /// The minimum length.
        min: usize,
        /// The length given.
        got: usize,
    },
    /// A frequency band that is empty or not inside `0..=fs/2`.
    #[error("band {low_hz}..{high_hz} Hz (expected 0 <= low < high <= {nyquist_hz} Hz, at least one bin wide)")]
    BadBand {
        /// Lower edge, Hz.
        low_hz: f64,
        /// Upper edge, Hz.
        high_hz: f64,
        /// Nyquist frequency, Hz.
        nyquist_hz: f64,
    },
    /// A parameter outside its domain.
    #[error("{what} = {got} (expected {expected})")]
    BadParameter {
        /// The parameter.
        what: &'static str,
        /// The value given.
        got: f64,
        /// What was expected, in words.
        expected: &'static str,
    },
    /// The FFT library refused a buffer; an internal inconsistency of the plan.
    #[error("FFT failed: {message}")]
    Fft {
        /// The FFT library's message.
        message: String,
    },
}

impl From<realfft::FftError> for SignalError {
    fn from(e: realfft::FftError) -> Self {
        SignalError::Fft {
            message: e.to_string(),
        }
    }
}

/// Check a sample rate: finite and positive.
pub(crate) fn check_rate(sample_rate_hz: f64) -> Result<(), SignalError> {
    if sample_rate_hz.is_finite() && sample_rate_hz > 0.0 {
        Ok(())
    } else {
        Err(SignalError::BadParameter {
            what: "sample rate (Hz)",
            got: sample_rate_hz,
            expected: "a finite rate > 0",
        })
    }
}

/// Check a buffer length against the plan's.
pub(crate) fn check_len(
    what: &'static str,
    expected: usize,
    got: usize,
) -> Result<(), SignalError> {
    if expected == got {
        Ok(())
    } else {
        Err(SignalError::LengthMismatch {
            what,
            expected,
            got,
        })
    }
}
