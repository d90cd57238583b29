//! Diagnosis of bearing faults from vibration records.
//!
//! [`bearing`] decides from the envelope spectrum alone, without a signature library;
//! [`plot`] draws the evidence.

pub mod bearing;
pub mod plot;
