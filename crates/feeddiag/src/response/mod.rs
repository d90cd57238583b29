//! Amplitude–frequency curves and what is found on them: sweeps up and down with
//! continuation, resonances and jumps, parameter studies, and calibration to measured
//! modal data.

pub mod backbone;
pub mod linear;
pub mod resonance;
pub mod study;
pub mod sweep;

pub use resonance::{BranchDifference, Resonance, ResonanceKind};
pub use study::{study, Directions, Study};
pub use sweep::{
    sweep, sweep_with, Direction, LinearRule, LinearScope, SettleReason, SweepPoint, SweepSpec,
    WindowRule,
};
