//! The physics of the feed system: contact laws, defect profiles, restoring forces and the
//! 3-DOF problem of Eq 29 in feed-removed coordinates.

pub mod contact;
