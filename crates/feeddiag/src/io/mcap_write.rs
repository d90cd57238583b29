//! MCAP writer: vibration channels of sample blocks and generic JSON channels.
//!
//! **Encoding: JSON schema + JSON messages.** Chosen over protobuf or flatbuffers
//! because the Python `mcap` reader, Foxglove and `jq` decode it with no generated code
//! and no schema compiler, the schema is embedded as plain text, and numbers are written
//! by `serde_json` (feature `float_roundtrip`) in shortest round-trip form, so every
//! finite `f64` survives bit for bit. The cost, about 20 bytes per sample before
//! compression, is mostly recovered by zstd chunk compression; NaN and infinities cannot
//! be written (records are validated first).
//!
//! A vibration block message ([`VIBRATION_SCHEMA_NAME`]) is
//! `{"timestamp": {"sec", "nsec"}, "first_sample_index", "sample_rate_hz", "units",
//! "samples": [...]}`. Its `log_time` and `publish_time` are the time of its first sample
//! in ns, `round((start_time_s + first_sample_index / sample_rate_hz) * 1e9)`;
//! `first_sample_index` keeps the exact position. The channel's topic is
//! `/vibration/<channel>` and its metadata holds `sample_rate_hz`, `units`, `channel`,
//! `sensor`, `shaft_speed_hz`, excitation, `start_time_s` and the record's attributes
//! (`attr.<key>`); the same map is written as an MCAP Metadata record named
//! `feeddiag.record`. Files are chunked, zstd-compressed, with a summary section.
//!
//! The writer needs no `Seek` (it works on pipes and inside
//! [`crate::atomic::write_atomic`]). Readers: [`super::mcap`].

use std::collections::BTreeMap;
use std::io::Write;

use ::mcap::records::{MessageHeader, Metadata};
use ::mcap::write::NoSeek;
use ::mcap::{McapError, WriteOptions, Writer};
use serde_json::{json, Value};

use crate::record::{Record, RecordMeta};

/// Schema name of vibration block messages.
pub const VIBRATION_SCHEMA_NAME: &str = "feeddiag.VibrationBlock";
/// Name of the MCAP Metadata record that describes a written record.
pub const RECORD_METADATA_NAME: &str = "feeddiag.record";
/// Samples per vibration block message by default.
pub const DEFAULT_BLOCK_LEN: usize = 1024;
/// Target uncompressed chunk size by default, bytes (1 MiB).
pub const DEFAULT_CHUNK_BYTES: u64 = 1 << 20;

/// Failure to write MCAP.
#[derive(Debug, thiserror::Error)]
pub enum McapWriteError {
    /// The mcap crate refused (I/O, too many channels, ...).
    #[error("MCAP write failed: {0}")]
    Mcap(#[from] McapError),
    /// A JSON value could not be serialised (non-finite number, ...).
    #[error("MCAP message on '{topic}' is not valid JSON: {reason}")]
    Json {
        /// The channel's topic.
        topic: String,
        /// What went wrong.
        reason: String,
    },
    /// A non-finite sample: JSON cannot carry it.
    #[error("sample {index} on '{topic}' is {value} (expected a finite number)")]
    NonFinite {
        /// The channel's topic.
        topic: String,
        /// Index of the sample in the channel.
        index: u64,
        /// Its value.
        value: f64,
    },
    /// An unknown channel handle.
    #[error("no channel with id {id} in this writer")]
    UnknownChannel {
        /// The id given.
        id: u16,
    },
}

impl From<McapWriteError> for std::io::Error {
    fn from(e: McapWriteError) -> Self {
        match e {
            McapWriteError::Mcap(McapError::Io(io)) => io,
            other => std::io::Error::other(other),
        }
    }
}

/// The JSON schema of a vibration block message.
pub fn vibration_schema() -> Value {
    json!({
        "title": VIBRATION_SCHEMA_NAME,
        "description": "A block of uniformly spaced vibration samples of one channel",
        "type": "object",
        "properties": {
            "timestamp": {
                "type": "object",
                "description": "time of the first sample",
                "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}
            },
            "first_sample_index": {"type": "integer", "description": "index of the first sample in the channel"},
            "sample_rate_hz": {"type": "number"},
            "units": {"type": "string"},
            "samples": {"type": "array", "items": {"type": "number"}}
        },
        "required": ["timestamp", "sample_rate_hz", "samples"]
    })
}

/// A vibration channel being written: its id, rate and position.
#[derive(Debug, Clone)]
pub struct VibrationChannel {
    /// MCAP channel id.
    pub id: u16,
    /// Topic, `/vibration/<channel>`.
    pub topic: String,
    /// Samples per block message.
    pub block_len: usize,
    sample_rate_hz: f64,
    start_time_s: f64,
    units: String,
    next_index: u64,
}

impl VibrationChannel {
    /// Time of sample `index`, ns since the origin (clamped at 0).
    pub fn time_ns(&self, index: u64) -> u64 {
        let t = (self.start_time_s + index as f64 / self.sample_rate_hz) * 1e9;
        t.round().max(0.0) as u64
    }
}

/// The metadata map of a record, as channel metadata and the `feeddiag.record`
/// Metadata record. Numbers in shortest round-trip form.
pub fn meta_map(meta: &RecordMeta) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert(
        "sample_rate_hz".into(),
        format!("{:?}", meta.sample_rate_hz),
    );
    m.insert("units".into(), meta.units.symbol().to_string());
    m.insert("channel".into(), meta.channel.clone());
    m.insert("start_time_s".into(), format!("{:?}", meta.start_time_s));
    if !meta.source.is_empty() {
        m.insert("source".into(), meta.source.clone());
    }
    if let Some(s) = meta.shaft_speed_hz {
        m.insert("shaft_speed_hz".into(), format!("{s:?}"));
    }
    if let Some(e) = meta.excitation {
        m.insert("excitation_hz".into(), format!("{:?}", e.frequency_hz));
        m.insert("excitation_force_n".into(), format!("{:?}", e.force_n));
    }
    m.insert(
        "sensor".into(),
        meta.attributes
            .get("sensor")
            .cloned()
            .unwrap_or_else(|| "unknown".into()),
    );
    for (k, v) in &meta.attributes {
        m.insert(format!("attr.{k}"), v.clone());
    }
    m.insert(
        "writer".into(),
        format!("feeddiag {}", env!("CARGO_PKG_VERSION")),
    );
    m
}

/// An MCAP writer over any `Write` (no `Seek` needed).
pub struct McapWriter<W: Write> {
    inner: Writer<NoSeek<W>>,
    schemas: BTreeMap<String, u16>,
    topics: BTreeMap<u16, (String, u32)>,
}

impl<W: Write> McapWriter<W> {
    /// Start an MCAP file on `w`: profile empty, zstd chunks, summary section.
    ///
    /// # Errors
    /// I/O errors writing the header.
    pub fn new(w: W) -> Result<Self, McapWriteError> {
        Self::with_chunk_size(w, DEFAULT_CHUNK_BYTES)
    }

    /// As [`McapWriter::new`] with chunks of about `chunk_bytes` uncompressed bytes.
    ///
    /// # Errors
    /// I/O errors writing the header.
    pub fn with_chunk_size(w: W, chunk_bytes: u64) -> Result<Self, McapWriteError> {
        let opts = WriteOptions::new()
            .compression(Some(::mcap::Compression::Zstd))
            .chunk_size(Some(chunk_bytes.max(1)))
            .library(format!("feeddiag {}", env!("CARGO_PKG_VERSION")))
            .disable_seeking(true);
        let inner = opts.create(NoSeek::new(w))?;
        Ok(McapWriter {
            inner,
            schemas: BTreeMap::new(),
            topics: BTreeMap::new(),
        })
    }

    fn schema(&mut self, name: &str, schema: &Value) -> Result<u16, McapWriteError> {
        if let Some(&id) = self.schemas.get(name) {
            return Ok(id);
        }
        let text = serde_json::to_vec(schema).map_err(|e| McapWriteError::Json {
            topic: name.into(),
            reason: e.to_string(),
        })?;
        let id = self.inner.add_schema(name, "jsonschema", &text)?;
        self.schemas.insert(name.to_string(), id);
        Ok(id)
    }

    /// Add a channel of JSON messages with a JSON schema; returns its id for
    /// [`McapWriter::write_json`].
    ///
    /// # Errors
    /// [`McapWriteError`] from the mcap crate.
    pub fn add_json_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        json_schema: &Value,
        metadata: &BTreeMap<String, String>,
    ) -> Result<u16, McapWriteError> {
        let schema_id = self.schema(schema_name, json_schema)?;
        let id = self.inner.add_channel(schema_id, topic, "json", metadata)?;
        self.topics.entry(id).or_insert((topic.to_string(), 0));
        Ok(id)
    }

    /// Write one JSON message on `channel` at `log_time_ns` (also its publish time).
    ///
    /// # Errors
    /// [`McapWriteError::UnknownChannel`], [`McapWriteError::Json`], or the crate's errors.
    pub fn write_json(
        &mut self,
        channel: u16,
        log_time_ns: u64,
        value: &Value,
    ) -> Result<(), McapWriteError> {
        let (topic, seq) = self
            .topics
            .get_mut(&channel)
            .ok_or(McapWriteError::UnknownChannel { id: channel })?;
        let data = serde_json::to_vec(value).map_err(|e| McapWriteError::Json {
            topic: topic.clone(),
            reason: e.to_string(),
        })?;
        let header = MessageHeader {
            channel_id: channel,
            sequence: *seq,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        *seq = seq.wrapping_add(1);
        self.inner.write_to_known_channel(&header, &data)?;
        Ok(())
    }

    /// Write a JSON message on `topic`, creating the channel on first use with a
    /// permissive schema named after the topic.
    ///
    /// # Errors
    /// As [`McapWriter::write_json`].
    pub fn write_json_message(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        value: &Value,
    ) -> Result<(), McapWriteError> {
        let existing = self
            .topics
            .iter()
            .find(|(_, (t, _))| t == topic)
            .map(|(id, _)| *id);
        let id = match existing {
            Some(id) => id,
            None => {
                self.add_json_channel(topic, topic, &json!({"type": "object"}), &BTreeMap::new())?
            }
        };
        self.write_json(id, log_time_ns, value)
    }

    /// Add a vibration channel `/vibration/<meta.channel>` whose metadata is
    /// [`meta_map`]`(meta)`, and write the same map as a Metadata record.
    ///
    /// # Errors
    /// The crate's errors.
    pub fn add_vibration_channel(
        &mut self,
        meta: &RecordMeta,
    ) -> Result<VibrationChannel, McapWriteError> {
        let map = meta_map(meta);
        let name = if meta.channel.is_empty() {
            "x"
        } else {
            meta.channel.trim_start_matches('/')
        };
        let topic = format!("/vibration/{name}");
        let id = self.add_json_channel(&topic, VIBRATION_SCHEMA_NAME, &vibration_schema(), &map)?;
        self.inner.write_metadata(&Metadata {
            name: RECORD_METADATA_NAME.into(),
            metadata: map,
        })?;
        Ok(VibrationChannel {
            id,
            topic,
            block_len: DEFAULT_BLOCK_LEN,
            sample_rate_hz: meta.sample_rate_hz,
            start_time_s: meta.start_time_s,
            units: meta.units.symbol().to_string(),
            next_index: 0,
        })
    }

    /// Append samples to a vibration channel, in blocks of `ch.block_len` (the last block
    /// of each call may be shorter).
    ///
    /// # Errors
    /// [`McapWriteError::NonFinite`] for NaN or infinity (nothing of that block written),
    /// or the crate's errors.
    pub fn write_samples(
        &mut self,
        ch: &mut VibrationChannel,
        samples: &[f64],
    ) -> Result<(), McapWriteError> {
        for block in samples.chunks(ch.block_len.max(1)) {
            if let Some((i, &v)) = block.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(McapWriteError::NonFinite {
                    topic: ch.topic.clone(),
                    index: ch.next_index + i as u64,
                    value: v,
                });
            }
            let t = ch.time_ns(ch.next_index);
            let msg = json!({
                "timestamp": {"sec": t / 1_000_000_000, "nsec": t % 1_000_000_000},
                "first_sample_index": ch.next_index,
                "sample_rate_hz": ch.sample_rate_hz,
                "units": ch.units,
                "samples": block,
            });
            self.write_json(ch.id, t, &msg)?;
            ch.next_index += block.len() as u64;
        }
        Ok(())
    }

    /// Write a Metadata record.
    ///
    /// # Errors
    /// The crate's errors.
    pub fn write_metadata(
        &mut self,
        name: &str,
        metadata: BTreeMap<String, String>,
    ) -> Result<(), McapWriteError> {
        self.inner.write_metadata(&Metadata {
            name: name.into(),
            metadata,
        })?;
        Ok(())
    }

    /// Finish the file (last chunk, summary section, footer) and return the writer.
    ///
    /// # Errors
    /// The crate's errors.
    pub fn finish(mut self) -> Result<W, McapWriteError> {
        self.inner.finish()?;
        Ok(self.inner.into_inner().into_inner())
    }
}

/// Write a whole record as one vibration channel.
///
/// # Errors
/// Any error of `w` or of the encoder.
pub fn write_mcap(w: &mut dyn Write, record: &Record) -> std::io::Result<()> {
    let mut mw = McapWriter::new(w)?;
    let mut ch = mw.add_vibration_channel(&record.meta)?;
    mw.write_samples(&mut ch, &record.samples)?;
    mw.finish()?;
    Ok(())
}
