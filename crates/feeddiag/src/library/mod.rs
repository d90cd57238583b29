//! Signature libraries: grids of simulated defects passed through the one feature path,
//! built in parallel, in shards, resumably, and stored in a self-describing file.
//!
//! Layers, bottom up:
//! - [`spec`]: the grid spec (TOML) and its expansion into cells and points;
//! - [`build`]: one cell (a defect at a speed) simulated at every excitation and force of
//!   the grid, features extracted, and the cell's resonances located on a sweep;
//! - [`shard`]: `K/N` parts of a grid;
//! - [`journal`]: the append-only, self-checking record of finished cells that makes a
//!   build resumable after SIGKILL;
//! - [`format`](mod@format): the library file (JSON Lines: a header, then one entry per grid point)
//!   and [`SignatureLibrary`], the reader that issue 6's matcher uses;
//! - [`merge`]: shards joined into one library.
//!
//! Everything deterministic: the bytes of a library depend on the grid, the machine and
//! the engine version only — not on thread count, scheduling, sharding or interruptions.

pub mod build;
mod error;
pub mod format;
pub mod journal;
pub mod merge;
pub mod shard;
pub mod spec;

pub use build::{build_cells, build_library, BuildOptions, BuildReport};
pub use error::LibraryError;
pub use format::{Entry, Header, Inputs, ResonanceSummary, SignatureLibrary, FORMAT_VERSION};
pub use merge::merge_files;
pub use shard::Shard;
pub use spec::{DefectNode, DefectShape, Grid, GridSpec, Integrator, Values};
