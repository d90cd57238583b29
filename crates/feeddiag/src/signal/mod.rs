//! Signal processing: FFT plans, windows, spectra, the analytic signal and envelopes,
//! spectral kurtosis, the fast kurtogram and cepstral pre-whitening.
//!
//! Every transform here follows one pattern (STYLE.md, "plan once, run many"): a `*Plan`
//! struct is built once for a signal length and sample rate, owns its FFT plans, window
//! tables and scratch, and then processes any number of windows of that length without
//! allocating. Inputs of the wrong length are an error value, never a panic.
//!
//! Conventions: frequencies in Hz, one-sided spectra over bins `0..=n/2` spaced
//! `fs/n` Hz apart; amplitude spectra are scaled so a sine of amplitude `A` reads `A`.

pub mod band;
pub mod cepstrum;
pub mod envelope;
mod error;
pub mod fft;
pub mod kurtogram;
pub mod resample;
pub mod sk;
pub mod spectrum;
pub mod window;

pub use band::Band;
pub use cepstrum::PrewhitenPlan;
pub use envelope::EnvelopePlan;
pub(crate) use error::check_rate as error_check_rate;
pub use error::SignalError;
pub use fft::RealFftPlan;
pub use kurtogram::{Kurtogram, KurtogramPlan};
pub use resample::ResamplePlan;
pub use sk::SpectralKurtosisPlan;
pub use spectrum::{AmplitudeSpectrumPlan, WelchPlan};
