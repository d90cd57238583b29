//! # feeddiag
//!
//! Condition monitoring and diagnostics of ball-screw feed systems.
//!
//! The physics is the 3-DOF model of Liu et al. (2023), *Dynamic analysis and modeling of
//! ball screw feed system with a localized defect on the support bearing*, J. Braz. Soc.
//! Mech. Sci. Eng. 45:367 — equation numbers in doc comments refer to that paper, and
//! "MODEL.md item N" to the project's reading of it where it is ambiguous.
//!
//! Data flows as: machine + defect + operating point → problem → solver → trajectory →
//! [`record::Record`] → features → signature library / diagnosis. Recorded files enter the
//! same path through [`io`].

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod atomic;
pub mod defect;
pub mod diagnose;
pub mod documents;
pub mod features;
pub mod io;
pub mod library;
pub mod limits;
pub mod machine;
pub mod model;
pub mod noise;
pub mod numeric;
pub mod plot;
pub mod record;
pub mod report;
pub mod response;
pub mod signal;
pub mod simulate;
pub mod solve;
