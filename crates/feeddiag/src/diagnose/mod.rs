//! Diagnosis of bearing faults from vibration records.
//!
//! [`bearing`] decides from the envelope spectrum alone, without a signature library;
//! [`stream`] runs any per-window estimator (the first: [`bearing`]) over a stream of
//! samples in bounded memory; [`validity`] decides whether a record can be diagnosed at all
//! (a dead or clipped sensor, unresolvable fault frequencies); [`plot`] draws the evidence.

pub mod bearing;
pub mod eval;
pub mod matcher;
pub mod plot;
pub mod stream;
pub mod validity;
