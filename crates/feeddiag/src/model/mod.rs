//! The physics of the feed system: contact laws, the problem description, and the 3-DOF
//! right-hand side of Eq 29 in feed-removed coordinates.

pub mod contact;
pub mod problem;
pub mod system;

pub use problem::{OperatingPoint, Problem, ProblemError};
pub use system::FeedSystem;
