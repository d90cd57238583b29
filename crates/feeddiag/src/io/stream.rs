//! Streaming sample sources: long files and pipes read in chunks, in bounded memory.
//!
//! A [`SampleSource`] knows its metadata before the first sample and hands out samples in
//! chunks of at most `max`; the streaming diagnoser pulls from one, and [`collect`] turns
//! one into a [`Record`]. Implementations: [`RawF32Source`] (little-endian `f32`, e.g.
//! from a DAQ on stdin), [`CsvSource`](super::csv::CsvSource) and
//! [`McapSource`](super::mcap::McapSource); [`open_stream`] picks one by [`StreamFormat`].
//! Each source returns an `Err` for a non-finite sample, at its index in the stream.

use std::io::Read;
use std::path::{Path, PathBuf};

use super::{ReadError, ReadOptions};
use crate::record::{Record, RecordError, RecordMeta};

/// A source of uniformly spaced samples of one channel.
pub trait SampleSource {
    /// The metadata, known before the first sample (sample rate, channel, units, ...).
    fn meta(&self) -> &RecordMeta;

    /// Append at most `max` samples to `out`; returns how many were appended, 0 at the
    /// end of the stream. Never allocates more than `max` samples' worth beyond `out`.
    ///
    /// # Errors
    /// A [`ReadError`] for malformed input or a non-finite sample; the samples appended
    /// before the error are still in `out`.
    fn read_chunk(&mut self, out: &mut Vec<f64>, max: usize) -> Result<usize, ReadError>;

    /// What the reader noticed so far without treating it as an error (gaps, inferred
    /// rates, ...).
    fn warnings(&self) -> &[String];
}

/// Formats a stream (a pipe or a file read sequentially) can have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StreamFormat {
    /// Raw little-endian IEEE `f32` samples, one channel; needs `--fs`.
    F32Le,
    /// CSV with a header row (see [`super::csv`]).
    Csv,
    /// MCAP (see [`super::mcap`]).
    Mcap,
}

impl std::str::FromStr for StreamFormat {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "f32le" | "f32" | "raw" => Ok(StreamFormat::F32Le),
            "csv" => Ok(StreamFormat::Csv),
            "mcap" => Ok(StreamFormat::Mcap),
            other => Err(format!(
                "unknown stream format '{other}' (f32le, csv, mcap)"
            )),
        }
    }
}

/// Open a streaming source of `format` over `reader`. `source_name` (a path, `stdin`)
/// names the stream in messages and in `meta.source`.
///
/// # Errors
/// A [`ReadError`] if the stream's header is malformed or lacks what `opts` asks for;
/// [`ReadError::NoSampleRate`] for `f32le` without `opts.sample_rate_hz`.
pub fn open_stream(
    reader: Box<dyn Read + Send>,
    format: StreamFormat,
    opts: &ReadOptions,
    source_name: &str,
) -> Result<Box<dyn SampleSource + Send>, ReadError> {
    Ok(match format {
        StreamFormat::F32Le => {
            let fs = opts.sample_rate_hz.ok_or_else(|| ReadError::NoSampleRate {
                path: PathBuf::from(source_name),
                hint: "raw f32le samples".into(),
            })?;
            let mut meta = RecordMeta::new(fs, opts.channel.clone().unwrap_or("x".into()));
            meta.source = source_name.to_string();
            Box::new(RawF32Source::new(reader, meta))
        }
        StreamFormat::Csv => Box::new(super::csv::CsvSource::new(
            std::io::BufReader::new(reader),
            opts,
            source_name,
        )?),
        StreamFormat::Mcap => Box::new(super::mcap::McapSource::new(reader, opts, source_name)?),
    })
}

/// A record held in memory, served as a source (MAT and WAV files are read whole).
pub struct RecordSource {
    samples: Vec<f64>,
    meta: RecordMeta,
    warnings: Vec<String>,
    pos: usize,
}

impl RecordSource {
    /// Serve `record`'s samples; its `meta.warnings` become the source's warnings.
    pub fn new(record: Record) -> Self {
        let Record { samples, mut meta } = record;
        let warnings = std::mem::take(&mut meta.warnings);
        RecordSource {
            samples,
            meta,
            warnings,
            pos: 0,
        }
    }
}

impl SampleSource for RecordSource {
    fn meta(&self) -> &RecordMeta {
        &self.meta
    }

    fn read_chunk(&mut self, out: &mut Vec<f64>, max: usize) -> Result<usize, ReadError> {
        let k = max.min(self.samples.len() - self.pos);
        out.extend_from_slice(&self.samples[self.pos..self.pos + k]);
        self.pos += k;
        Ok(k)
    }

    fn warnings(&self) -> &[String] {
        &self.warnings
    }
}

/// Open a file as a source: MCAP, CSV and WAV are streamed in bounded memory, MAT is read
/// whole (and validated) by [`super::read_record`]. `meta.source` is the path. This is how
/// a file is diagnosed as "a stream that happens to end".
///
/// # Errors
/// As [`super::read_record`] for MAT, as the streaming constructors otherwise.
pub fn open_file_source(
    path: &Path,
    opts: &ReadOptions,
) -> Result<Box<dyn SampleSource + Send>, ReadError> {
    let format = match super::Format::from_extension(path) {
        Some(f) => f,
        None => super::sniff_file(path)?,
    };
    let stream = match format {
        super::Format::Mcap => StreamFormat::Mcap,
        super::Format::Csv => StreamFormat::Csv,
        super::Format::Wav => {
            let f = std::fs::File::open(path).map_err(|e| ReadError::io(path, e))?;
            return Ok(Box::new(super::wav::WavSource::new(
                std::io::BufReader::new(f),
                opts,
                &path.display().to_string(),
            )?));
        }
        super::Format::Mat => {
            return Ok(Box::new(RecordSource::new(super::read_record(path, opts)?)))
        }
    };
    let f = std::fs::File::open(path).map_err(|e| ReadError::io(path, e))?;
    open_stream(Box::new(f), stream, opts, &path.display().to_string())
}

/// Read a source to its end into a [`Record`] whose `meta.warnings` are the source's.
///
/// # Errors
/// The source's first error.
pub fn collect(src: &mut dyn SampleSource) -> Result<Record, ReadError> {
    let mut samples = Vec::new();
    while src.read_chunk(&mut samples, 1 << 16)? > 0 {}
    let mut meta = src.meta().clone();
    meta.warnings.extend(src.warnings().iter().cloned());
    Ok(Record::new(samples, meta))
}

/// The error for a non-finite sample at stream position `index`.
pub(crate) fn non_finite(source: &str, index: u64, value: f64) -> ReadError {
    ReadError::Record(RecordError::NonFinite {
        source_name: source.to_string(),
        index: usize::try_from(index).unwrap_or(usize::MAX),
        value,
    })
}

/// Raw little-endian `f32` samples from any reader.
pub struct RawF32Source<R> {
    reader: R,
    meta: RecordMeta,
    buf: Vec<u8>,
    /// Bytes of an incomplete sample carried over between reads.
    carry: usize,
    position: u64,
    warnings: Vec<String>,
    /// Whether the stream's first bytes were looked at ([`SNIFF_BYTES`]).
    sniffed: bool,
}

/// Bytes at the start of a raw stream that are looked at for another format's.
const SNIFF_BYTES: usize = 64;

/// What the start of a stream read as raw `f32le` is, if it looks like another format: an
/// MCAP file (its magic), or text (printable ASCII with a comma or a newline: a CSV).
/// Sixteen samples of real data are text by chance with a probability far below 1e-10
/// (each byte printable with odds 95/256, the mantissas' bytes near uniform).
fn sniff(start: &[u8]) -> Option<(&'static str, &'static str)> {
    if start.starts_with(b"\x89MCAP") {
        return Some(("an MCAP file", "--format mcap"));
    }
    let text = start
        .iter()
        .all(|&b| matches!(b, b'\t' | b'\n' | b'\r' | 0x20..=0x7e));
    (start.len() >= 16 && text && start.iter().any(|&b| b == b',' || b == b'\n'))
        .then_some(("text (a CSV)", "--format csv"))
}

impl<R: Read> RawF32Source<R> {
    /// A source over `reader` with the given metadata (the rate must be in it).
    pub fn new(reader: R, meta: RecordMeta) -> Self {
        RawF32Source {
            reader,
            meta,
            buf: Vec::new(),
            carry: 0,
            position: 0,
            warnings: Vec::new(),
            sniffed: false,
        }
    }
}

impl<R: Read> SampleSource for RawF32Source<R> {
    fn meta(&self) -> &RecordMeta {
        &self.meta
    }

    fn read_chunk(&mut self, out: &mut Vec<f64>, max: usize) -> Result<usize, ReadError> {
        let want = max
            .max(1)
            .saturating_mul(4)
            .min(1 << 20)
            .max(if self.sniffed { 0 } else { SNIFF_BYTES });
        if self.buf.len() < want {
            self.buf.resize(want, 0);
        }
        // Read until at least one whole sample is available (at the start, the bytes
        // looked at for another format), or EOF.
        let need = if self.sniffed { 4 } else { SNIFF_BYTES };
        let mut have = self.carry;
        loop {
            match self.reader.read(&mut self.buf[have..want]) {
                Ok(0) => break,
                Ok(n) => {
                    have += n;
                    if have >= need {
                        break;
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(ReadError::io(self.meta.source.as_ref(), e)),
            }
        }
        if !self.sniffed {
            self.sniffed = true;
            if let Some((what, flag)) = sniff(&self.buf[..have.min(SNIFF_BYTES)]) {
                return Err(ReadError::Malformed {
                    path: PathBuf::from(&self.meta.source),
                    format: "f32le",
                    item: "its first bytes".into(),
                    expected: format!("raw little-endian f32 samples (for {what}, give {flag})"),
                    got: what.into(),
                });
            }
        }
        let whole = have / 4;
        if whole == 0 {
            if have > 0 {
                return Err(ReadError::Malformed {
                    path: PathBuf::from(&self.meta.source),
                    format: "f32le",
                    item: format!("sample {}", self.position),
                    expected: "4 bytes".into(),
                    got: format!("{have} bytes at the end of the stream"),
                });
            }
            return Ok(0);
        }
        for (i, c) in self.buf[..whole * 4].chunks_exact(4).enumerate() {
            let v = f64::from(f32::from_le_bytes([c[0], c[1], c[2], c[3]]));
            if !v.is_finite() {
                return Err(non_finite(&self.meta.source, self.position + i as u64, v));
            }
            out.push(v);
        }
        self.position += whole as u64;
        self.carry = have - whole * 4;
        self.buf.copy_within(whole * 4..have, 0);
        Ok(whole)
    }

    fn warnings(&self) -> &[String] {
        &self.warnings
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A CSV or an MCAP file piped as raw samples is refused naming the format to give;
    /// raw samples of small and large values, trickled a byte at a time, are read.
    #[test]
    fn text_or_mcap_read_as_raw_is_refused() {
        let csv = b"# feeddiag record\n# sample_rate_hz=10000.0\ntime_s,x [m]\n0,1e-7\n";
        let mut src = RawF32Source::new(&csv[..], RecordMeta::new(1000.0, "x"));
        let e = src
            .read_chunk(&mut Vec::new(), 100)
            .unwrap_err()
            .to_string();
        assert!(e.contains("--format csv"), "{e}");
        let mut mcap = b"\x89MCAP0\r\n".to_vec();
        mcap.extend_from_slice(&[0u8; 64]);
        let mut src = RawF32Source::new(&mcap[..], RecordMeta::new(1000.0, "x"));
        let e = src
            .read_chunk(&mut Vec::new(), 100)
            .unwrap_err()
            .to_string();
        assert!(e.contains("--format mcap"), "{e}");
        for scale in [1e-7f32, 1.0, 3e4] {
            let bytes: Vec<u8> = (0..40)
                .flat_map(|i| (scale * ((i as f32) * 0.37).sin()).to_le_bytes())
                .collect();
            let mut src = RawF32Source::new(Trickle(&bytes), RecordMeta::new(1000.0, "x"));
            let mut out = Vec::new();
            while src.read_chunk(&mut out, 7).unwrap() > 0 {}
            assert_eq!(out.len(), 40);
        }
    }

    /// A reader that hands out one byte at a time.
    struct Trickle<'a>(&'a [u8]);
    impl Read for Trickle<'_> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            if self.0.is_empty() || buf.is_empty() {
                return Ok(0);
            }
            buf[0] = self.0[0];
            self.0 = &self.0[1..];
            Ok(1)
        }
    }

    #[test]
    fn raw_f32_in_any_chunking() {
        let x: Vec<f32> = (0..1000).map(|i| i as f32 * 0.5).collect();
        let bytes: Vec<u8> = x.iter().flat_map(|v| v.to_le_bytes()).collect();
        let mut src = RawF32Source::new(Trickle(&bytes), RecordMeta::new(1000.0, "x"));
        let mut out = Vec::new();
        while src.read_chunk(&mut out, 7).unwrap() > 0 {}
        assert_eq!(out, x.iter().map(|&v| f64::from(v)).collect::<Vec<_>>());
        let mut src = RawF32Source::new(&bytes[..10], RecordMeta::new(1000.0, "x"));
        let mut out = Vec::new();
        assert_eq!(src.read_chunk(&mut out, 100).unwrap(), 2);
        assert!(src.read_chunk(&mut out, 100).is_err());
        let nan: Vec<u8> = [1.0f32, f32::NAN]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let mut src = RawF32Source::new(&nan[..], RecordMeta::new(1000.0, "x"));
        let e = src.read_chunk(&mut Vec::new(), 100).unwrap_err();
        assert!(e.to_string().contains("sample 1"), "{e}");
    }
}
