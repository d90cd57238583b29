//! Diagnosis of bearing faults from vibration records.
//!
//! [`bearing`] decides from the envelope spectrum alone, without a signature library;
//! [`stream`] runs any per-window estimator (the first: [`bearing`]) over a stream of
//! samples in bounded memory; [`matcher`] matches windows against a signature library;
//! [`session`] sets a diagnosis of one source up (the request checked against the
//! source's metadata and the library); [`eval`] scores the matcher; [`validity`] decides
//! whether a record can be diagnosed at all (a dead or clipped sensor, unresolvable fault
//! frequencies); [`plot`] draws the evidence. The JSON they answer with is built in
//! [`crate::documents`].

pub mod bearing;
pub mod eval;
pub mod matcher;
pub mod plot;
pub mod session;
pub mod stream;
pub mod validity;
