//! Errors of feature extraction.

use crate::signal::SignalError;

/// Why features could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FeatureError {
    /// A window without samples.
    #[error("no samples (expected at least one)")]
    Empty,
    /// A NaN or infinite sample.
    #[error("sample {index} is {value} (expected a finite number)")]
    NonFinite {
        /// Index of the first offending sample.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// The window's plans would take more memory than this machine allows
    /// ([`crate::limits`]).
    #[error(transparent)]
    TooLarge(#[from] crate::limits::OverBudget),
    /// A window too short for the spectral features.
    #[error("{got} samples (expected at least {min} for spectral features)")]
    TooShort {
        /// The minimum.
        min: usize,
        /// The length given.
        got: usize,
    },
    /// The record's length or rate differs from the extractor's plan.
    #[error("{what}: {got} (the extractor was planned for {expected})")]
    PlanMismatch {
        /// Which property.
        what: &'static str,
        /// The planned value.
        expected: f64,
        /// The record's value.
        got: f64,
    },
    /// A bearing was given but no shaft speed is known.
    #[error(
        "shaft speed unknown (expected it in the record's metadata or given as --rpm/--speed)"
    )]
    MissingShaftSpeed,
    /// A configuration value outside its domain.
    #[error("{what} = {got} (expected {expected})")]
    BadConfig {
        /// The setting.
        what: &'static str,
        /// The value given.
        got: f64,
        /// What was expected.
        expected: &'static str,
    },
    /// The signal-processing layer refused.
    #[error(transparent)]
    Signal(#[from] SignalError),
}
