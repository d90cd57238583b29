//! The diagnosis report: one self-contained HTML page an engineer can read at a glance,
//! print and hand on (`diagnose FILE --report report.html`, `eval --report eval.html`).
//!
//! The page holds its charts as inline SVG (drawn by [`crate::plot`], one look) and its
//! style as inline CSS; it has no script and names no external resource (no font, image
//! or style sheet is fetched), so it reads offline and prints as it shows. It is built
//! from the same data the JSON documents ([`crate::documents`]) hold, gathered by
//! [`collect`], and returned as a string: writing it (atomically) is the caller's.
//!
//! - [`diagnosis::library_html`]: verdict card; the record (waveform overview, the
//!   spectrum with the orders of BPFO and the excitation marked); the library diagnosis
//!   (the record's order lines against the best fit's with error bars, the `χ²` profile
//!   over length with the interval shaded, the nearest entries); the library-free
//!   diagnosis of the same window; the running estimate; the provenance.
//! - [`diagnosis::bearing_html`]: the same for the library-free diagnosis
//!   (`--bearing NAME`): squared-envelope spectrum with the fault harmonics and the
//!   detection threshold, the kurtogram and its band, the evidence table.
//! - [`eval::eval_html`]: an evaluation's settings, scores, confusion and charts.

pub mod collect;
pub mod diagnosis;
pub mod eval;
pub mod html;

pub use collect::{BearingView, LibraryInfo, Overview, Provenance, RecordView, WindowRow};
pub use diagnosis::{bearing_html, library_html, BearingReport, LibraryReport};
pub use eval::eval_html;
