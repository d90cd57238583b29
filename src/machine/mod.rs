//! The machine: geometry, materials, masses and damping of the feed system, and the
//! quantities derived from them.

pub mod catalogue;
pub mod geometry;
