//! Readers and writers of vibration files: MAT v5, WAV, CSV, MCAP, raw streams.
//!
//! [`read_record`] is the one entry point the rest of the engine uses: it picks the
//! format from the file's extension (or content) and returns a validated [`Record`].
//! [`write_record`] is its twin for output, always through [`crate::atomic::write_atomic`].
//!
//! Layers, as in the mcap crate: parser cores that take bytes and do no I/O
//! ([`mat`], [`wav`], [`csv`]), record readers over them ([`mat_record`]), and streaming
//! sources over any [`std::io::Read`] ([`stream`], [`mcap`]).

use std::path::{Path, PathBuf};

use crate::record::{Record, RecordError};

pub use mcap::McapSource;
pub use mcap_write::{McapWriteError, McapWriter, VibrationChannel};
pub use stream::{
    collect, open_file_source, open_stream, RawF32Source, RecordSource, SampleSource, StreamFormat,
};

pub mod csv;
pub mod mat;
pub mod mat_record;
pub mod mcap;
pub mod mcap_write;
pub mod stream;
pub mod wav;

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
    /// The file is not well formed: an item holds something other than what the format
    /// requires.
    #[error("'{path}' ({format}): {item}: expected {expected}, got {got}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// The format being read (`MAT v5`, `WAV`, `CSV`, `MCAP`, `f32le`).
        format: &'static str,
        /// The variable, field, chunk, line or record concerned.
        item: String,
        /// What was expected there.
        expected: String,
        /// What was found.
        got: String,
    },
    /// The requested channel (or, with none asked for, any usable channel) is not in the
    /// file.
    #[error("'{path}': {}", no_channel(wanted.as_deref(), looked_for, available))]
    NoChannel {
        /// The file.
        path: PathBuf,
        /// The channel asked for (`--channel`, `--topic`), if any.
        wanted: Option<String>,
        /// What a read without `--channel` looks for (`a sample column`, ...).
        looked_for: &'static str,
        /// The channels the file has.
        available: String,
    },
    /// The file does not state its sample rate and none was given.
    #[error("'{path}': the file carries no sample rate ({hint}); pass --fs HZ")]
    NoSampleRate {
        /// The file.
        path: PathBuf,
        /// What was looked for.
        hint: String,
    },
    /// An MCAP file ends in the middle of a record.
    #[error("'{path}': truncated MCAP file: {detail}")]
    McapTruncated {
        /// The file.
        path: PathBuf,
        /// What was being read.
        detail: String,
    },
    /// An MCAP chunk fails its CRC or does not decompress.
    #[error("'{path}': corrupt MCAP chunk: {detail}")]
    McapCorruptChunk {
        /// The file.
        path: PathBuf,
        /// The reader's diagnosis.
        detail: String,
    },
    /// An MCAP record declares a length beyond the reader's limit.
    #[error("'{path}': absurd MCAP record length (limit {limit_bytes} bytes): {detail}")]
    McapRecordTooLong {
        /// The file.
        path: PathBuf,
        /// The record-length limit in force, bytes.
        limit_bytes: usize,
        /// The reader's diagnosis.
        detail: String,
    },
    /// The messages of an MCAP channel lack the named sample field.
    #[error("'{path}': channel '{topic}' has no sample field '{field}' (fields: {available})")]
    MissingField {
        /// The file.
        path: PathBuf,
        /// The channel's topic.
        topic: String,
        /// The field asked for.
        field: String,
        /// The fields its messages have.
        available: String,
    },
    /// The samples read are not fit for analysis.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// Reading the file would take more memory than this machine allows
    /// ([`crate::limits`]), or the file is larger than a file read whole may be.
    #[error("'{path}': {source}")]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// What it would need and the limit.
        #[source]
        source: crate::limits::OverBudget,
    },
}

fn no_channel(wanted: Option<&str>, looked_for: &str, available: &str) -> String {
    let available = if available.is_empty() {
        "none"
    } else {
        available
    };
    match wanted {
        Some(w) => format!("no channel '{w}' (available: {available})"),
        None => format!("no {looked_for} to read (the file has: {available})"),
    }
}

impl ReadError {
    /// An I/O error on `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        ReadError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// The file formats feeddiag reads and writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// MATLAB level-5 MAT-file (read only).
    Mat,
    /// RIFF WAVE.
    Wav,
    /// Comma-separated values with a header row.
    Csv,
    /// MCAP.
    Mcap,
}

impl Format {
    /// The format named by a path's extension, if any.
    pub fn from_extension(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "mat" => Some(Format::Mat),
            "wav" | "wave" => Some(Format::Wav),
            "csv" | "txt" => Some(Format::Csv),
            "mcap" => Some(Format::Mcap),
            _ => None,
        }
    }

    /// The format recognised from a file's first bytes, if any.
    pub fn sniff(head: &[u8]) -> Option<Format> {
        if head.starts_with(b"MATLAB 5.0") {
            Some(Format::Mat)
        } else if head.starts_with(b"RIFF") && head.get(8..12) == Some(b"WAVE") {
            Some(Format::Wav)
        } else if head.starts_with(b"\x89MCAP") {
            Some(Format::Mcap)
        } else {
            None
        }
    }
}

/// Read one channel of a vibration file into a validated [`Record`].
///
/// The format comes from the extension (`.mat`, `.wav`, `.csv`, `.mcap`), else from the
/// content. `meta.source` is the path; `meta.warnings` lists what the reader inferred or
/// noticed (an assumed sample rate, MCAP gaps, ...).
///
/// # Errors
/// [`ReadError`] naming the file and what was wrong with it; [`ReadError::Record`] for
/// empty or non-finite data.
pub fn read_record(path: &Path, opts: &ReadOptions) -> Result<Record, ReadError> {
    let format = match Format::from_extension(path) {
        Some(f) => f,
        None => sniff_file(path)?,
    };
    let mut record = match format {
        Format::Mat => mat_record::read_mat(path, opts)?,
        Format::Wav => wav::read_wav_file(path, opts)?,
        Format::Csv => csv::read_csv_file(path, opts)?,
        Format::Mcap => mcap::read_mcap_file(path, opts)?,
    };
    record.meta.source = path.display().to_string();
    record.validate()?;
    Ok(record)
}

/// The format of a file without a known extension, from its first bytes.
pub(crate) fn sniff_file(path: &Path) -> Result<Format, ReadError> {
    use std::io::Read;
    let mut head = Vec::with_capacity(12);
    std::fs::File::open(path)
        .and_then(|f| f.take(12).read_to_end(&mut head))
        .map_err(|e| ReadError::io(path, e))?;
    Format::sniff(&head).ok_or_else(|| ReadError::UnsupportedFormat {
        path: path.to_path_buf(),
    })
}

/// Read a whole file into memory, refusing one over `limit` bytes before reading it (a
/// regular file, by its size) or as soon as more arrives (a pipe or a device such as
/// `/dev/zero`); the first `head` bytes are handed to `check` before the rest
/// is read: a file that is not of the format (`/dev/urandom` named `.mat`) is refused
/// after `head` bytes, not after gigabytes.
pub(crate) fn read_bounded_after(
    path: &Path,
    limit: u64,
    what: &str,
    head: usize,
    check: impl Fn(&[u8]) -> Result<(), ReadError>,
) -> Result<Vec<u8>, ReadError> {
    use std::io::Read;
    let mut f = std::fs::File::open(path).map_err(|e| ReadError::io(path, e))?;
    let too_large = |size: String| ReadError::Malformed {
        path: path.to_path_buf(),
        format: "file",
        item: "size".into(),
        expected: format!(
            "at most {} for a {what} read whole (a quarter of the memory budget, {})",
            crate::limits::human(limit),
            crate::limits::budget().basis
        ),
        got: size,
    };
    let meta = f.metadata().map_err(|e| ReadError::io(path, e))?;
    if meta.is_file() && meta.len() > limit {
        return Err(too_large(format!("{} bytes", meta.len())));
    }
    let mut buf = Vec::with_capacity(if meta.is_file() {
        usize::try_from(meta.len()).unwrap_or(0)
    } else {
        head
    });
    (&mut f)
        .take(head as u64)
        .read_to_end(&mut buf)
        .map_err(|e| ReadError::io(path, e))?;
    check(&buf)?;
    f.take(limit.saturating_add(1).saturating_sub(buf.len() as u64))
        .read_to_end(&mut buf)
        .map_err(|e| ReadError::io(path, e))?;
    if buf.len() as u64 > limit {
        return Err(too_large("more (the file goes on past the limit)".into()));
    }
    Ok(buf)
}

/// Largest file read whole into memory (MAT): the smaller of 4 GiB (the format's reach
/// in practice) and a quarter of the [memory budget](crate::limits::budget), so that the
/// file, its variables as `f64` and the analysis fit.
pub fn max_in_memory_file_bytes() -> u64 {
    MAX_IN_MEMORY_FILE_BYTES.min(crate::limits::budget().bytes / 4)
}

/// Absolute cap on a file read whole into memory (MAT): 4 GiB.
pub const MAX_IN_MEMORY_FILE_BYTES: u64 = 4 << 30;

/// Refuse a record of `count` samples (8 bytes each as `f64`) read whole from `path` when
/// the memory budget cannot hold it.
pub(crate) fn check_samples_fit(path: &Path, count: u64, format: &str) -> Result<(), ReadError> {
    crate::limits::budget()
        .check(
            format!("reading its {count} samples whole ({format})"),
            count as f64 * 8.0,
        )
        .map_err(|source| ReadError::TooLarge {
            path: path.to_path_buf(),
            source,
        })
}

/// Failure to write a record.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// The extension names no format feeddiag writes.
    #[error("'{path}': cannot write this format (expected .wav, .csv or .mcap)")]
    UnsupportedFormat {
        /// The output path.
        path: PathBuf,
    },
    /// The record cannot be written faithfully (no samples, a non-finite sample, a bad
    /// rate).
    #[error("'{path}': refusing to write: {source}")]
    InvalidRecord {
        /// The output path.
        path: PathBuf,
        /// What is wrong with the record.
        #[source]
        source: RecordError,
    },
    /// The file could not be written (nothing is left behind).
    #[error(transparent)]
    Io(#[from] crate::atomic::WriteError),
}

/// Write `record` to `path` in the format its extension names (`.wav`: mono IEEE float
/// 64, `.csv`: shortest round-trip decimals, `.mcap`: see [`mcap`]), always through
/// [`crate::atomic::write_atomic`]: a failure leaves no file behind. Every format keeps
/// every sample bit for bit and the metadata that it can carry.
///
/// # Errors
/// [`WriteError::UnsupportedFormat`] for another extension, [`WriteError::InvalidRecord`]
/// for a record that fails [`Record::validate`], [`WriteError::Io`] for I/O failures.
pub fn write_record(path: &Path, record: &Record) -> Result<(), WriteError> {
    let format = Format::from_extension(path).filter(|f| *f != Format::Mat);
    let Some(format) = format else {
        return Err(WriteError::UnsupportedFormat {
            path: path.to_path_buf(),
        });
    };
    record
        .validate()
        .map_err(|source| WriteError::InvalidRecord {
            path: path.to_path_buf(),
            source,
        })?;
    crate::atomic::write_atomic(path, |w| match format {
        Format::Wav => wav::write_wav(w, record),
        Format::Csv => csv::write_csv(w, record),
        Format::Mcap => mcap_write::write_mcap(w, record),
        Format::Mat => Err(std::io::Error::other("MAT is read only")),
    })?;
    Ok(())
}
