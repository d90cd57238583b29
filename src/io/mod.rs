//! Readers and writers of vibration files: MAT v5, WAV, CSV, MCAP, raw streams.
//!
//! [`read_record`] is the one entry point the rest of the engine uses: it picks the
//! format from the file's extension (or content) and returns a validated [`Record`].

use std::path::{Path, PathBuf};

use crate::record::{Record, RecordError};

/// How to pick a channel and interpret a file. Every field is optional; `Default` reads
/// the file's first (or only) vibration channel with the rate the file states.
#[derive(Debug, Clone, Default)]
pub struct ReadOptions {
    /// Channel name (`DE`, `FE`, `BA` for CWRU; a CSV column header; ...).
    pub channel: Option<String>,
    /// Sample rate, Hz, for files that do not carry one (a CSV without a time column).
    pub sample_rate_hz: Option<f64>,
    /// MCAP topic.
    pub topic: Option<String>,
    /// Field name of the samples inside an MCAP message.
    pub field: Option<String>,
}

/// Failure to read a record from a file.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be opened or read.
    #[error("cannot read '{path}': {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file's format is not one feeddiag reads.
    #[error("'{path}': unsupported file format (expected .mat, .wav, .csv or .mcap)")]
    UnsupportedFormat {
        /// The file.
        path: PathBuf,
    },
    /// The samples read are not fit for analysis.
    #[error(transparent)]
    Record(#[from] RecordError),
}

/// Read one channel of a vibration file into a validated [`Record`].
///
/// # Errors
/// [`ReadError`] naming the file and what was wrong with it.
pub fn read_record(path: &Path, _opts: &ReadOptions) -> Result<Record, ReadError> {
    Err(ReadError::UnsupportedFormat {
        path: path.to_path_buf(),
    })
}
