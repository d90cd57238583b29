//! RIFF WAVE: a parser core over bytes, a file reader, and a bit-exact writer.
//!
//! Reads PCM 8 (unsigned), 16, 24 and 32-bit integer samples, scaled to [-1, 1) by
//! dividing by 2^(bits-1), and IEEE float 32 and 64-bit samples unscaled, in plain or
//! `WAVE_FORMAT_EXTENSIBLE` files. Channels are picked by index (`--channel 0`, `1`, ...;
//! `left`/`right` for stereo); the default is channel 0.
//!
//! Writes mono **IEEE float 64** (format tag 3, 64 bits): the only WAV sample format that
//! holds every `f64` bit for bit, so WAV → read → WAV and CSV/MCAP → WAV → CSV/MCAP keep
//! every sample. The record's metadata (channel, units, shaft speed, start time,
//! attributes) goes into a private `fdmd` chunk of JSON that other readers skip; the
//! sample rate is the `fmt ` chunk's integer rate, so a non-integer rate is stored
//! rounded in `fmt ` and exactly in `fdmd`.

use std::io::Write;
use std::path::Path;

use super::stream::{non_finite, SampleSource};
use super::{ReadError, ReadOptions};
use crate::record::{Record, RecordMeta};

/// A malformed WAV file: which part, what was expected, what was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{item}: expected {expected}, got {got}")]
pub struct WavError {
    /// The chunk or field concerned.
    pub item: String,
    /// What the format requires.
    pub expected: String,
    /// What the file holds.
    pub got: String,
}

fn err(item: &str, expected: impl Into<String>, got: impl Into<String>) -> WavError {
    WavError {
        item: item.into(),
        expected: expected.into(),
        got: got.into(),
    }
}

/// Sample encoding of a WAV file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleFormat {
    /// Integer PCM of the given bit depth (8, 16, 24, 32).
    Pcm(u16),
    /// IEEE float of the given bit depth (32, 64).
    Float(u16),
}

/// A parsed WAV file, still interleaved.
#[derive(Debug, Clone, PartialEq)]
pub struct WavFile<'a> {
    /// Sample rate from the `fmt ` chunk, Hz.
    pub sample_rate_hz: u32,
    /// Number of channels.
    pub channels: u16,
    /// Sample encoding.
    pub format: SampleFormat,
    /// The interleaved sample bytes of the `data` chunk.
    pub data: &'a [u8],
    /// The `fdmd` metadata chunk written by feeddiag, if present.
    pub feeddiag_meta: Option<&'a [u8]>,
}

impl WavFile<'_> {
    /// Number of frames (samples per channel).
    pub fn frames(&self) -> usize {
        let bytes = match self.format {
            SampleFormat::Pcm(b) | SampleFormat::Float(b) => usize::from(b / 8),
        };
        self.data.len() / (bytes * usize::from(self.channels))
    }

    /// The samples of one channel as `f64`.
    pub fn channel(&self, index: usize) -> Vec<f64> {
        let w = self.format.width();
        let frame = w * usize::from(self.channels);
        self.data
            .chunks_exact(frame)
            .map(|f| self.format.decode(&f[index * w..(index + 1) * w]))
            .collect()
    }
}

impl SampleFormat {
    /// Bytes per sample.
    pub fn width(self) -> usize {
        match self {
            SampleFormat::Pcm(b) | SampleFormat::Float(b) => usize::from(b / 8),
        }
    }

    /// One sample of [`SampleFormat::width`] bytes as `f64` (integer PCM scaled to
    /// [-1, 1)).
    pub fn decode(self, s: &[u8]) -> f64 {
        match self {
            SampleFormat::Float(32) => f64::from(f32::from_le_bytes([s[0], s[1], s[2], s[3]])),
            SampleFormat::Float(_) => {
                f64::from_le_bytes([s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7]])
            }
            SampleFormat::Pcm(8) => (f64::from(s[0]) - 128.0) / 128.0,
            SampleFormat::Pcm(16) => f64::from(i16::from_le_bytes([s[0], s[1]])) / 32768.0,
            SampleFormat::Pcm(24) => {
                let v = i32::from_le_bytes([0, s[0], s[1], s[2]]) >> 8;
                f64::from(v) / 8_388_608.0
            }
            SampleFormat::Pcm(_) => {
                f64::from(i32::from_le_bytes([s[0], s[1], s[2], s[3]])) / 2_147_483_648.0
            }
        }
    }
}

fn u16_at(b: &[u8], i: usize) -> u16 {
    u16::from_le_bytes([b[i], b[i + 1]])
}

fn u32_at(b: &[u8], i: usize) -> u32 {
    u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]])
}

/// Parse a WAV file held in memory.
///
/// # Errors
/// [`WavError`] naming the chunk or field that is wrong.
pub fn parse(bytes: &[u8]) -> Result<WavFile<'_>, WavError> {
    if bytes.len() < 12 || &bytes[..4] != b"RIFF" || &bytes[8..12] != b"WAVE" {
        return Err(err(
            "header",
            "'RIFF' .... 'WAVE'",
            format!("{:?}", &bytes[..bytes.len().min(12)]),
        ));
    }
    let mut pos = 12;
    let mut fmt: Option<(u32, u16, SampleFormat)> = None;
    let mut data = None;
    let mut meta = None;
    while pos < bytes.len() {
        if bytes.len() - pos < 8 {
            return Err(err(
                "chunk header",
                "8 bytes",
                format!("{} bytes at the end", bytes.len() - pos),
            ));
        }
        let id = &bytes[pos..pos + 4];
        let size = u32_at(bytes, pos + 4) as usize;
        let name = String::from_utf8_lossy(id).into_owned();
        let body_start = pos + 8;
        if size > bytes.len() - body_start {
            return Err(err(
                &format!("chunk '{name}'"),
                format!("{size} bytes"),
                format!("{} bytes left (truncated file)", bytes.len() - body_start),
            ));
        }
        let body = &bytes[body_start..body_start + size];
        match id {
            b"fmt " => fmt = Some(parse_fmt(body)?),
            b"data" => data = Some(body),
            b"fdmd" => meta = Some(body),
            _ => {}
        }
        pos = body_start + size + (size & 1);
    }
    let (sample_rate_hz, channels, format) =
        fmt.ok_or_else(|| err("chunk 'fmt '", "a format chunk", "none"))?;
    let data = data.ok_or_else(|| err("chunk 'data'", "a data chunk", "none"))?;
    let width = match format {
        SampleFormat::Pcm(b) | SampleFormat::Float(b) => usize::from(b / 8),
    };
    let frame = width * usize::from(channels);
    if !data.len().is_multiple_of(frame) {
        return Err(err(
            "chunk 'data'",
            format!("a whole number of {frame}-byte frames"),
            format!("{} bytes", data.len()),
        ));
    }
    Ok(WavFile {
        sample_rate_hz,
        channels,
        format,
        data,
        feeddiag_meta: meta,
    })
}

fn parse_fmt(b: &[u8]) -> Result<(u32, u16, SampleFormat), WavError> {
    if b.len() < 16 {
        return Err(err(
            "chunk 'fmt '",
            "at least 16 bytes",
            format!("{} bytes", b.len()),
        ));
    }
    let mut tag = u16_at(b, 0);
    let channels = u16_at(b, 2);
    let rate = u32_at(b, 4);
    let bits = u16_at(b, 14);
    if tag == 0xFFFE {
        if b.len() < 26 {
            return Err(err(
                "chunk 'fmt ' (extensible)",
                "at least 26 bytes",
                format!("{} bytes", b.len()),
            ));
        }
        tag = u16_at(b, 24); // first two bytes of the sub-format GUID
    }
    if channels == 0 {
        return Err(err("fmt channels", "at least 1", "0"));
    }
    if rate == 0 {
        return Err(err("fmt sample rate", "a rate > 0 Hz", "0"));
    }
    let format = match (tag, bits) {
        (1, 8 | 16 | 24 | 32) => SampleFormat::Pcm(bits),
        (3, 32 | 64) => SampleFormat::Float(bits),
        _ => {
            return Err(err(
                "fmt format",
                "PCM 8/16/24/32-bit or IEEE float 32/64-bit",
                format!("format tag {tag} with {bits} bits"),
            ))
        }
    };
    Ok((rate, channels, format))
}

/// Bytes of a `fmt ` chunk read (16, 18 or 40 in practice; the rest is skipped).
const MAX_FMT_BYTES: u32 = 1 << 10;
/// Largest `fdmd` metadata chunk read, bytes (feeddiag writes a few hundred).
const MAX_META_BYTES: u32 = 1 << 20;

/// A streaming WAV source over a seekable reader (a file): the chunks are scanned once
/// for `fmt `, `data` and `fdmd` (which may follow the data), then the data chunk is
/// read in pieces, so memory stays bounded by one piece whatever the file's length.
///
/// Channels, rate and metadata as [`read_wav_file`]; the samples are those of
/// [`parse`] + [`WavFile::channel`], bit for bit.
pub struct WavSource<R> {
    reader: R,
    meta: RecordMeta,
    warnings: Vec<String>,
    format: SampleFormat,
    channels: usize,
    index: usize,
    frames_left: u64,
    frames: u64,
    position: u64,
    buf: Vec<u8>,
}

impl<R: std::io::Read + std::io::Seek> WavSource<R> {
    /// Scan the file's chunks and position the reader at the first sample.
    ///
    /// # Errors
    /// [`ReadError::Malformed`] (as [`parse`] names the chunk), [`ReadError::NoChannel`],
    /// [`ReadError::Io`].
    pub fn new(mut reader: R, opts: &ReadOptions, source_name: &str) -> Result<Self, ReadError> {
        use std::io::SeekFrom;
        let path = Path::new(source_name);
        let io = |e| ReadError::io(path, e);
        let bad = |e: WavError| ReadError::Malformed {
            path: path.to_path_buf(),
            format: "WAV",
            item: e.item,
            expected: e.expected,
            got: e.got,
        };
        let len = reader.seek(SeekFrom::End(0)).map_err(io)?;
        reader.seek(SeekFrom::Start(0)).map_err(io)?;
        let mut head = [0u8; 12];
        let got = read_up_to(&mut reader, &mut head).map_err(io)?;
        if got < 12 || &head[..4] != b"RIFF" || &head[8..12] != b"WAVE" {
            return Err(bad(err(
                "header",
                "'RIFF' .... 'WAVE'",
                format!("{:?}", &head[..got]),
            )));
        }
        let mut pos: u64 = 12;
        let mut fmt = None;
        let mut data: Option<(u64, u64)> = None;
        let mut meta_bytes: Option<Vec<u8>> = None;
        let mut warnings = Vec::new();
        while pos < len {
            if len - pos < 8 {
                return Err(bad(err(
                    "chunk header",
                    "8 bytes",
                    format!("{} bytes at the end", len - pos),
                )));
            }
            reader.seek(SeekFrom::Start(pos)).map_err(io)?;
            let mut h = [0u8; 8];
            reader.read_exact(&mut h).map_err(io)?;
            let size = u32_at(&h, 4);
            let name = String::from_utf8_lossy(&h[..4]).into_owned();
            let body = pos + 8;
            if u64::from(size) > len - body {
                return Err(bad(err(
                    &format!("chunk '{name}'"),
                    format!("{size} bytes"),
                    format!("{} bytes left (truncated file)", len - body),
                )));
            }
            match &h[..4] {
                b"fmt " => {
                    // Its fields are in the first 26 bytes; a longer chunk's tail (an
                    // extension) is not needed.
                    let mut b = vec![0u8; size.min(MAX_FMT_BYTES) as usize];
                    reader.read_exact(&mut b).map_err(io)?;
                    fmt = Some(parse_fmt(&b).map_err(bad)?);
                }
                b"data" => data = Some((body, u64::from(size))),
                b"fdmd" if size <= MAX_META_BYTES => {
                    let mut b = vec![0u8; size as usize];
                    reader.read_exact(&mut b).map_err(io)?;
                    meta_bytes = Some(b);
                }
                b"fdmd" => warnings.push(format!(
                    "ignored an fdmd metadata chunk of {size} bytes (at most {MAX_META_BYTES})"
                )),
                _ => {}
            }
            pos = body + u64::from(size) + u64::from(size & 1);
        }
        let (rate, channels, format) =
            fmt.ok_or_else(|| bad(err("chunk 'fmt '", "a format chunk", "none")))?;
        let (start, size) = data.ok_or_else(|| bad(err("chunk 'data'", "a data chunk", "none")))?;
        let frame = (format.width() * usize::from(channels)) as u64;
        if size % frame != 0 {
            return Err(bad(err(
                "chunk 'data'",
                format!("a whole number of {frame}-byte frames"),
                format!("{size} bytes"),
            )));
        }
        let index = channel_index(path, opts, usize::from(channels))?;
        let mut meta = wav_meta(rate, channels, index, meta_bytes.as_deref(), opts);
        warnings.append(&mut meta.warnings);
        meta.source = source_name.to_string();
        reader.seek(SeekFrom::Start(start)).map_err(io)?;
        Ok(WavSource {
            reader,
            meta,
            warnings,
            format,
            channels: usize::from(channels),
            index,
            frames_left: size / frame,
            frames: size / frame,
            position: 0,
            buf: Vec::new(),
        })
    }

    /// Frames (samples per channel) in the data chunk.
    pub fn frames(&self) -> u64 {
        self.frames
    }
}

/// Fill `buf` as far as the reader allows; the bytes read.
fn read_up_to(r: &mut impl std::io::Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

impl<R: std::io::Read> SampleSource for WavSource<R> {
    fn meta(&self) -> &RecordMeta {
        &self.meta
    }

    fn read_chunk(&mut self, out: &mut Vec<f64>, max: usize) -> Result<usize, ReadError> {
        let w = self.format.width();
        let frame = w * self.channels;
        // At most 1 MiB of bytes per read.
        let k = (max as u64)
            .min(self.frames_left)
            .min(((1usize << 20) / frame).max(1) as u64) as usize;
        if k == 0 {
            return Ok(0);
        }
        self.buf.resize(k * frame, 0);
        let path = Path::new(&self.meta.source);
        self.reader
            .read_exact(&mut self.buf)
            .map_err(|e| ReadError::io(path, e))?;
        for (i, f) in self.buf.chunks_exact(frame).enumerate() {
            let v = self.format.decode(&f[self.index * w..(self.index + 1) * w]);
            if !v.is_finite() {
                return Err(non_finite(&self.meta.source, self.position + i as u64, v));
            }
            out.push(v);
        }
        self.frames_left -= k as u64;
        self.position += k as u64;
        Ok(k)
    }

    fn warnings(&self) -> &[String] {
        &self.warnings
    }
}

/// The channel `opts` asks for among `n`.
fn channel_index(path: &Path, opts: &ReadOptions, n: usize) -> Result<usize, ReadError> {
    match opts.channel.as_deref() {
        None => Ok(0),
        Some("left") if n == 2 => Ok(0),
        Some("right") if n == 2 => Ok(1),
        Some(c) => c
            .parse::<usize>()
            .ok()
            .filter(|i| *i < n)
            .ok_or_else(|| ReadError::NoChannel {
                path: path.to_path_buf(),
                wanted: Some(c.to_string()),
                looked_for: "channel",
                available: if n == 2 {
                    "0 (left), 1 (right)".into()
                } else {
                    format!("0..{}", n - 1)
                },
            }),
    }
}

/// The metadata of a WAV file: the `fdmd` chunk's if readable, else the rate and the
/// channel index; `--fs` overrides the rate, with a warning when it differs.
fn wav_meta(
    rate: u32,
    channels: u16,
    index: usize,
    fdmd: Option<&[u8]>,
    opts: &ReadOptions,
) -> RecordMeta {
    let n = usize::from(channels);
    let mut meta = RecordMeta::new(f64::from(rate), index.to_string());
    if let Some(m) = fdmd {
        match serde_json::from_slice::<RecordMeta>(m) {
            Ok(stored) => {
                meta = stored;
                meta.warnings.clear();
            }
            Err(e) => meta
                .warnings
                .push(format!("ignored an unreadable fdmd metadata chunk: {e}")),
        }
    } else if n > 1 && opts.channel.is_none() {
        meta.warnings.push(format!(
            "{n} channels; read channel 0 (--channel picks another)"
        ));
    }
    if let Some(fs) = opts.sample_rate_hz {
        if fs != meta.sample_rate_hz {
            meta.warnings.push(format!(
                "--fs {fs} Hz overrides the file's sample rate of {} Hz",
                meta.sample_rate_hz
            ));
        }
        meta.sample_rate_hz = fs;
    }
    meta
}

/// Read a WAV file from disk into a record (not yet validated), through [`WavSource`]:
/// the file is never held in memory, only its samples as `f64`, and those only when the
/// [memory budget](crate::limits) allows.
///
/// # Errors
/// [`ReadError::Malformed`] for a malformed file, [`ReadError::NoChannel`] for a channel
/// the file lacks, [`ReadError::TooLarge`] for more samples than the budget holds.
pub fn read_wav_file(path: &Path, opts: &ReadOptions) -> Result<Record, ReadError> {
    let f = std::fs::File::open(path).map_err(|e| ReadError::io(path, e))?;
    let mut src = WavSource::new(
        std::io::BufReader::new(f),
        opts,
        &path.display().to_string(),
    )?;
    super::check_samples_fit(path, src.frames(), "WAV")?;
    let mut rec = super::stream::collect(&mut src)?;
    rec.meta.source = path.display().to_string();
    Ok(rec)
}

/// Write `record` as mono IEEE float 64 WAV with an `fdmd` metadata chunk.
///
/// # Errors
/// Any error of `w`, or `InvalidInput` when the record is too long for a RIFF file.
pub fn write_wav(w: &mut dyn Write, record: &Record) -> std::io::Result<()> {
    let mut meta = record.meta.clone();
    meta.warnings.clear();
    let json = serde_json::to_vec(&meta).map_err(std::io::Error::other)?;
    let data_len = record.samples.len() as u64 * 8;
    let meta_len = json.len() as u64;
    let riff_len = 4 + (8 + 16) + (8 + meta_len + (meta_len & 1)) + (8 + data_len);
    if riff_len > u64::from(u32::MAX) {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{} samples do not fit in a WAV file", record.samples.len()),
        ));
    }
    let rate = record
        .meta
        .sample_rate_hz
        .round()
        .clamp(1.0, f64::from(u32::MAX)) as u32;
    w.write_all(b"RIFF")?;
    w.write_all(&(riff_len as u32).to_le_bytes())?;
    w.write_all(b"WAVEfmt ")?;
    w.write_all(&16u32.to_le_bytes())?;
    w.write_all(&3u16.to_le_bytes())?; // IEEE float
    w.write_all(&1u16.to_le_bytes())?; // mono
    w.write_all(&rate.to_le_bytes())?;
    w.write_all(&(rate.saturating_mul(8)).to_le_bytes())?;
    w.write_all(&8u16.to_le_bytes())?; // block align
    w.write_all(&64u16.to_le_bytes())?; // bits
    w.write_all(b"fdmd")?;
    w.write_all(&(meta_len as u32).to_le_bytes())?;
    w.write_all(&json)?;
    if meta_len & 1 == 1 {
        w.write_all(&[0])?;
    }
    w.write_all(b"data")?;
    w.write_all(&(data_len as u32).to_le_bytes())?;
    for s in &record.samples {
        w.write_all(&s.to_le_bytes())?;
    }
    Ok(())
}

/// Encode integer PCM WAV bytes (for tests and fixtures): `bits` of 8, 16, 24 or 32,
/// samples in [-1, 1] scaled by 2^(bits-1) and clipped.
pub fn encode_pcm(samples: &[f64], sample_rate_hz: u32, bits: u16) -> Vec<u8> {
    let w = u32::from(bits / 8);
    let data_len = samples.len() as u32 * w;
    let mut v = Vec::new();
    v.extend(b"RIFF");
    v.extend((36 + data_len).to_le_bytes());
    v.extend(b"WAVEfmt ");
    v.extend(16u32.to_le_bytes());
    v.extend(1u16.to_le_bytes());
    v.extend(1u16.to_le_bytes());
    v.extend(sample_rate_hz.to_le_bytes());
    v.extend((sample_rate_hz * w).to_le_bytes());
    v.extend((w as u16).to_le_bytes());
    v.extend(bits.to_le_bytes());
    v.extend(b"data");
    v.extend(data_len.to_le_bytes());
    let full = f64::from(1u32 << (bits - 1));
    for &s in samples {
        let q = (s * full).round().clamp(-full, full - 1.0) as i64;
        match bits {
            8 => v.push((q + 128) as u8),
            16 => v.extend((q as i16).to_le_bytes()),
            24 => v.extend(&(q as i32).to_le_bytes()[..3]),
            _ => v.extend((q as i32).to_le_bytes()),
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::Units;

    #[test]
    fn pcm_depths_decode_exactly() {
        let x = [0.0, 0.5, -0.5, -1.0, 0.25];
        for bits in [8u16, 16, 24, 32] {
            let b = encode_pcm(&x, 8000, bits);
            let w = parse(&b).unwrap();
            assert_eq!(w.format, SampleFormat::Pcm(bits));
            assert_eq!(w.channel(0), x, "{bits}-bit");
        }
    }

    #[test]
    fn float64_write_is_bit_exact() {
        let mut r = Record::new(
            vec![0.1, -1e-300, f64::MIN_POSITIVE, 12345.678],
            RecordMeta::new(12_000.0, "DE"),
        );
        r.meta.units = Units::StandardGravity;
        let mut b = Vec::new();
        write_wav(&mut b, &r).unwrap();
        let w = parse(&b).unwrap();
        assert_eq!(w.format, SampleFormat::Float(64));
        let back = w.channel(0);
        assert!(back
            .iter()
            .zip(&r.samples)
            .all(|(a, b)| a.to_bits() == b.to_bits()));
        let m: RecordMeta = serde_json::from_slice(w.feeddiag_meta.unwrap()).unwrap();
        assert_eq!(m, r.meta);
        for n in 0..b.len() {
            let _ = parse(&b[..n]);
        }
    }
}
