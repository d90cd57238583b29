//! Errors of the signature library.

use std::path::PathBuf;

/// Why a grid, a build, or a library file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum LibraryError {
    /// A file could not be read or written.
    #[error("'{path}': {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The grid spec is not valid TOML or has a misspelt, missing or mistyped field.
    #[error("grid '{path}': {message}")]
    GridParse {
        /// The grid file.
        path: String,
        /// The TOML parser's message (names the field and line).
        message: String,
    },
    /// A grid field out of range.
    #[error("grid field `{field}`: {message}")]
    Grid {
        /// Dotted field name as in the TOML file.
        field: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The grid's machine file is unusable.
    #[error("grid machine: {0}")]
    Machine(#[from] crate::machine::MachineError),
    /// A grid point could not be simulated.
    #[error("grid point {index} ({what}): {message}")]
    Point {
        /// Index of the point in grid order.
        index: usize,
        /// The point's inputs, readable.
        what: String,
        /// Why.
        message: String,
    },
    /// A `--shard K/N` that is not `K/N` with 1 <= K <= N.
    #[error("shard '{given}': expected K/N with 1 <= K <= N (e.g. 2/3)")]
    BadShard {
        /// As given.
        given: String,
    },
    /// The file is a library of another format version.
    #[error("'{path}': library format version {found}, this feeddiag reads version {expected}")]
    FormatVersion {
        /// The file.
        path: PathBuf,
        /// Version in the file.
        found: u64,
        /// Version this engine reads and writes.
        expected: u32,
    },
    /// The first line is not a library header.
    #[error("'{path}': not a signature library: bad header: {message}")]
    BadHeader {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// The file ends before all the entries its header announces.
    #[error("'{path}': truncated: the header announces {expected} entries, the file holds {found}{partial}")]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Entries announced.
        expected: usize,
        /// Whole entries found.
        found: usize,
        /// Note on a cut last line.
        partial: &'static str,
    },
    /// An entry that does not parse or does not fit the header.
    #[error("'{path}': bad entry at line {line}: {message}")]
    BadEntry {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// Why.
        message: String,
    },
    /// The header or the entries parse but their checksum is not the one stated.
    #[error("'{path}': checksum mismatch in its {what}: the header says crc32 {expected}, they give {found} (altered or damaged)")]
    Checksum {
        /// The file.
        path: PathBuf,
        /// What was checked: `header` or `entries`.
        what: &'static str,
        /// Checksum in the header.
        expected: String,
        /// Checksum of the entries.
        found: String,
    },
    /// A journal that belongs to another build, or exists where none was expected.
    #[error("journal '{path}': {message}")]
    Journal {
        /// The journal file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// Files that cannot be merged.
    #[error("merge: {message}")]
    Merge {
        /// Why.
        message: String,
    },
    /// An engine failure (a thread pool that cannot start, serialization failing).
    #[error("internal: {message}")]
    Internal {
        /// What failed.
        message: String,
    },
}

impl LibraryError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        LibraryError::Io {
            path: path.into(),
            source,
        }
    }

    pub(crate) fn grid(field: impl Into<String>, message: impl Into<String>) -> Self {
        LibraryError::Grid {
            field: field.into(),
            message: message.into(),
        }
    }

    /// True for failures of the engine rather than of the input (exit status 3).
    pub fn is_internal(&self) -> bool {
        matches!(self, LibraryError::Internal { .. })
    }
}
