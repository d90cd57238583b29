//! Diagnosis of bearing faults from vibration records.
//!
//! [`bearing`] decides from the envelope spectrum alone, without a signature library;
//! [`stream`] runs any per-window estimator (the first: [`bearing`]) over a stream of
//! samples in bounded memory; [`plot`] draws the evidence.

pub mod bearing;
pub mod eval;
pub mod matcher;
pub mod plot;
pub mod stream;
