//! MCAP reader: a streaming [`SampleSource`] over any [`Read`] (file or pipe).
//!
//! Built on the mcap crate's sans-io [`LinearReader`] with a record-length limit
//! ([`RECORD_LENGTH_LIMIT`]) and chunk CRCs validated before any message of a chunk is
//! used, so a corrupt length cannot make it allocate without bound (the crate's
//! `MessageStream` sets no limit), and memory stays bounded by one chunk whatever the
//! file's size.
//!
//! Channel choice: `--topic` if given; else the first channel whose topic starts with
//! `/vibration/` (`/vibration/<--channel>` when `--channel` is given); else the first
//! JSON channel that carries a message (with a warning). Messages must be JSON; the
//! samples are the field `--field` (default `samples`): an array of numbers, or a single
//! number per message. The rate is, in order: `--fs`, the message's `sample_rate_hz`,
//! the channel metadata's `sample_rate_hz`, a `sample_rate_hz` in an MCAP Metadata
//! record, or the spacing of the first two messages' log times (with a warning).
//!
//! Timestamps are followed across blocks: a block that starts more than half a sample
//! after (before) where the previous one ended is reported as a gap (overlap), and a
//! change of `sample_rate_hz` as a rate change — as warnings; the samples are joined and
//! the warning says so. Errors name their kind: [`ReadError::McapTruncated`],
//! [`ReadError::McapCorruptChunk`], [`ReadError::McapRecordTooLong`],
//! [`ReadError::MissingField`]. [`read_mcap_salvage`] keeps the samples before such
//! damage. Writing: [`super::mcap_write`].

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::io::Read;
use std::path::{Path, PathBuf};

use ::mcap::records::{op, Record as McapRecord};
use ::mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use ::mcap::McapError;
use serde_json::Value;

use super::stream::{non_finite, SampleSource};
use super::{ReadError, ReadOptions};
use crate::record::{Excitation, Record, RecordMeta, Units};

/// Largest MCAP record (or chunk, compressed or not) accepted: 64 MiB.
pub const RECORD_LENGTH_LIMIT: usize = 64 << 20;
/// Most gap/overlap/rate warnings listed (later ones are counted).
const MAX_WARNINGS: usize = 50;
/// The default sample field.
pub const DEFAULT_FIELD: &str = "samples";

/// One decoded message of the chosen channel.
#[derive(Debug)]
struct Block {
    t_ns: u64,
    rate: Option<f64>,
    samples: Vec<f64>,
}

/// What one step of the linear reader produced.
enum Got {
    Block(Block),
    Channel(::mcap::records::Channel),
    /// A message on a channel not (yet) chosen: its channel, log time and payload (kept,
    /// so that the channel chosen by falling back on it loses no message).
    OtherMessage(u16, u64, Vec<u8>),
    Metadata(BTreeMap<String, String>),
    Nothing,
}

/// A streaming MCAP source of one channel's samples.
pub struct McapSource<R> {
    reader: R,
    lin: LinearReader,
    name: String,
    topic_wanted: Option<String>,
    channel_hint: Option<String>,
    field: String,
    fs_override: Option<f64>,
    /// The rate the file states (first message or metadata): its log times follow it,
    /// whatever `--fs` says the samples are.
    stated_rate: Option<f64>,
    channels: HashMap<u16, ::mcap::records::Channel>,
    chosen: Option<u16>,
    topic: String,
    file_meta: BTreeMap<String, String>,
    meta: RecordMeta,
    lookahead: VecDeque<Block>,
    cur: Vec<f64>,
    cur_pos: usize,
    prev: Option<(u64, usize, f64)>,
    position: u64,
    messages: u64,
    warnings: Vec<String>,
    warned: usize,
    done: bool,
}

/// Map an mcap crate error to the reader's error kinds.
fn map_err(name: &str, e: McapError) -> ReadError {
    let path = PathBuf::from(name);
    match e {
        McapError::UnexpectedEof | McapError::UnexpectedEoc => ReadError::McapTruncated {
            path,
            detail: e.to_string(),
        },
        McapError::BadChunkCrc { .. }
        | McapError::DecompressionError(_)
        | McapError::BadChunkLength { .. }
        | McapError::UnsupportedCompression(_) => ReadError::McapCorruptChunk {
            path,
            detail: e.to_string(),
        },
        McapError::RecordTooLarge { .. }
        | McapError::ChunkTooLarge(_)
        | McapError::ChunkBufferTooLarge(_) => ReadError::McapRecordTooLong {
            path,
            limit_bytes: RECORD_LENGTH_LIMIT,
            detail: e.to_string(),
        },
        McapError::Io(io) => ReadError::Io { path, source: io },
        other => ReadError::Malformed {
            path,
            format: "MCAP",
            item: "record".into(),
            expected: "a well-formed MCAP record".into(),
            got: other.to_string(),
        },
    }
}

/// The fast path of [`decode`]: the wanted field straight into `Vec<f64>`, every other
/// field skipped without building a JSON tree.
mod fast {
    use serde::de::{DeserializeSeed, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};
    use std::fmt;

    pub(super) struct Parsed {
        pub samples: Option<Vec<f64>>,
        pub rate: Option<f64>,
    }

    pub(super) struct BlockSeed<'a> {
        pub field: &'a str,
    }

    impl<'de> DeserializeSeed<'de> for BlockSeed<'_> {
        type Value = Parsed;
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Parsed, D::Error> {
            d.deserialize_map(self)
        }
    }

    impl<'de> Visitor<'de> for BlockSeed<'_> {
        type Value = Parsed;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a JSON object")
        }
        fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Parsed, A::Error> {
            let mut out = Parsed {
                samples: None,
                rate: None,
            };
            while let Some(key) = map.next_key::<String>()? {
                if key == self.field {
                    out.samples = Some(map.next_value_seed(Samples)?);
                } else if key == "sample_rate_hz" {
                    out.rate = map.next_value::<serde_json::Value>()?.as_f64();
                } else {
                    map.next_value::<IgnoredAny>()?;
                }
            }
            Ok(out)
        }
    }

    struct Samples;

    impl<'de> DeserializeSeed<'de> for Samples {
        type Value = Vec<f64>;
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Vec<f64>, D::Error> {
            d.deserialize_any(self)
        }
    }

    impl<'de> Visitor<'de> for Samples {
        type Value = Vec<f64>;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a number or an array of numbers")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<f64>, A::Error> {
            let mut v = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(1 << 20));
            while let Some(x) = seq.next_element::<f64>()? {
                v.push(x);
            }
            Ok(v)
        }
        fn visit_f64<E>(self, x: f64) -> Result<Vec<f64>, E> {
            Ok(vec![x])
        }
        fn visit_i64<E>(self, x: i64) -> Result<Vec<f64>, E> {
            Ok(vec![x as f64])
        }
        fn visit_u64<E>(self, x: u64) -> Result<Vec<f64>, E> {
            Ok(vec![x as f64])
        }
    }
}

/// Decode a JSON message's samples and rate: the fast typed path, and on any failure the
/// JSON-tree path that says exactly what is wrong.
fn decode(
    name: &str,
    topic: &str,
    field: &str,
    data: &[u8],
    log_time: u64,
) -> Result<Block, ReadError> {
    use serde::de::DeserializeSeed;
    let mut de = serde_json::Deserializer::from_slice(data);
    if let Ok(fast::Parsed {
        samples: Some(samples),
        rate,
    }) = (fast::BlockSeed { field }).deserialize(&mut de)
    {
        if de.end().is_ok() {
            return Ok(Block {
                t_ns: log_time,
                rate,
                samples,
            });
        }
    }
    decode_tree(name, topic, field, data, log_time)
}

/// Decode a JSON message's samples and rate through a JSON tree, naming what is wrong.
fn decode_tree(
    name: &str,
    topic: &str,
    field: &str,
    data: &[u8],
    log_time: u64,
) -> Result<Block, ReadError> {
    let malformed = |expected: &str, got: String| ReadError::Malformed {
        path: PathBuf::from(name),
        format: "MCAP",
        item: format!("message on '{topic}' at log time {log_time} ns"),
        expected: expected.to_string(),
        got,
    };
    let v: Value = serde_json::from_slice(data)
        .map_err(|e| malformed("a JSON message", format!("invalid JSON ({e})")))?;
    let Value::Object(obj) = v else {
        return Err(malformed("a JSON object", "another JSON value".into()));
    };
    let samples = match obj.get(field) {
        Some(Value::Array(a)) => {
            let mut out = Vec::with_capacity(a.len());
            for (i, x) in a.iter().enumerate() {
                out.push(x.as_f64().ok_or_else(|| {
                    malformed(&format!("a number at {field}[{i}]"), x.to_string())
                })?);
            }
            out
        }
        Some(x) if x.is_number() => vec![x.as_f64().unwrap_or(f64::NAN)],
        Some(x) => {
            return Err(malformed(
                &format!("field '{field}' to be a number or an array of numbers"),
                x.to_string().chars().take(40).collect(),
            ))
        }
        None => {
            return Err(ReadError::MissingField {
                path: PathBuf::from(name),
                topic: topic.to_string(),
                field: field.to_string(),
                available: obj.keys().cloned().collect::<Vec<_>>().join(", "),
            })
        }
    };
    Ok(Block {
        t_ns: log_time,
        rate: obj.get("sample_rate_hz").and_then(Value::as_f64),
        samples,
    })
}

impl<R: Read> McapSource<R> {
    /// Open an MCAP stream and read up to the first message of the chosen channel, so
    /// that [`SampleSource::meta`] is known.
    ///
    /// # Errors
    /// [`ReadError::NoChannel`] if no channel matches, [`ReadError::NoSampleRate`], the
    /// MCAP error kinds of the module documentation.
    pub fn new(reader: R, opts: &ReadOptions, source_name: &str) -> Result<Self, ReadError> {
        let lin = LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_record_length_limit(RECORD_LENGTH_LIMIT)
                .with_prevalidate_chunk_crcs(true)
                .with_validate_chunk_crcs(true),
        );
        let mut meta = RecordMeta::new(f64::NAN, "");
        meta.source = source_name.to_string();
        let mut src = McapSource {
            reader,
            lin,
            name: source_name.to_string(),
            topic_wanted: opts.topic.clone(),
            channel_hint: opts.channel.clone(),
            field: opts.field.clone().unwrap_or_else(|| DEFAULT_FIELD.into()),
            fs_override: opts.sample_rate_hz,
            stated_rate: None,
            channels: HashMap::new(),
            chosen: None,
            topic: String::new(),
            file_meta: BTreeMap::new(),
            meta,
            lookahead: VecDeque::new(),
            cur: Vec::new(),
            cur_pos: 0,
            prev: None,
            position: 0,
            messages: 0,
            warnings: Vec::new(),
            warned: 0,
            done: false,
        };
        let Some(first) = src.next_block()? else {
            if src.chosen.is_some() {
                return Err(ReadError::Record(crate::record::RecordError::Empty {
                    source_name: format!("{source_name} (topic '{}')", src.topic),
                }));
            }
            let mut topics: Vec<&str> = src.channels.values().map(|c| c.topic.as_str()).collect();
            topics.sort_unstable();
            return Err(ReadError::NoChannel {
                path: PathBuf::from(source_name),
                wanted: src
                    .topic_wanted
                    .clone()
                    .or_else(|| src.channel_hint.as_ref().map(|c| format!("/vibration/{c}"))),
                looked_for: "/vibration/ channel, nor a JSON channel with messages,",
                available: if topics.is_empty() {
                    "none".into()
                } else {
                    topics.join(", ")
                },
            });
        };
        src.setup_meta(&first)?;
        src.lookahead.push_front(first);
        Ok(src)
    }

    /// Decide the metadata from the chosen channel, the file metadata and the first
    /// block (reading a second block ahead if the rate must come from timestamps).
    fn setup_meta(&mut self, first: &Block) -> Result<(), ReadError> {
        let ch = self.chosen.and_then(|id| self.channels.get(&id)).cloned();
        let cm = ch.map(|c| c.metadata).unwrap_or_default();
        let get = |k: &str| cm.get(k).or(self.file_meta.get(k));
        let num = |k: &str| get(k).and_then(|v| v.trim().parse::<f64>().ok());
        let m = &mut self.meta;
        m.channel = get("channel").cloned().unwrap_or_else(|| {
            self.topic
                .strip_prefix("/vibration/")
                .unwrap_or(&self.topic)
                .to_string()
        });
        m.units = get("units")
            .map(|u| Units::from_symbol(u))
            .unwrap_or(Units::Unknown);
        m.shaft_speed_hz = num("shaft_speed_hz");
        if let (Some(f), Some(n)) = (num("excitation_hz"), num("excitation_force_n")) {
            m.excitation = Some(Excitation {
                frequency_hz: f,
                force_n: n,
            });
        }
        m.start_time_s = num("start_time_s").unwrap_or(first.t_ns as f64 / 1e9);
        const KNOWN: [&str; 10] = [
            "sample_rate_hz",
            "units",
            "channel",
            "start_time_s",
            "source",
            "shaft_speed_hz",
            "excitation_hz",
            "excitation_force_n",
            "sensor",
            "writer",
        ];
        for (k, v) in &cm {
            if let Some(a) = k.strip_prefix("attr.") {
                m.attributes.insert(a.to_string(), v.clone());
            } else if !KNOWN.contains(&k.as_str()) || (k == "sensor" && v != "unknown") {
                m.attributes.entry(k.clone()).or_insert_with(|| v.clone());
            }
        }
        let stated = first.rate.or(num("sample_rate_hz"));
        self.stated_rate = stated;
        if let (Some(fs), Some(r)) = (self.fs_override, stated) {
            if (fs - r).abs() > 1e-9 * r.abs() {
                self.warnings.push(format!(
                    "'{}': --fs {fs} Hz overrides the file's sample rate of {r} Hz",
                    self.topic
                ));
            }
        }
        let rate = self.fs_override.or(stated);
        let rate = match rate {
            Some(r) => r,
            None => {
                let second = self.next_block()?;
                let r = match &second {
                    Some(b) if b.t_ns > first.t_ns && !first.samples.is_empty() => {
                        first.samples.len() as f64 * 1e9 / (b.t_ns - first.t_ns) as f64
                    }
                    _ => {
                        return Err(ReadError::NoSampleRate {
                            path: PathBuf::from(&self.name),
                            hint: format!(
                                "no sample_rate_hz in the messages or metadata of '{}', and \
                                 not two messages to infer it from",
                                self.topic
                            ),
                        })
                    }
                };
                self.lookahead.extend(second);
                self.warnings.push(format!(
                    "sample rate {r} Hz inferred from the log times of the first two messages"
                ));
                r
            }
        };
        self.meta.sample_rate_hz = rate;
        Ok(())
    }

    /// Whether a channel is the one to read.
    fn wanted(&self, c: &::mcap::records::Channel) -> bool {
        match (&self.topic_wanted, &self.channel_hint) {
            (Some(t), _) => &c.topic == t,
            (None, Some(ch)) => c.topic == format!("/vibration/{ch}"),
            (None, None) => c.topic.starts_with("/vibration/"),
        }
    }

    fn choose(&mut self, id: u16) -> Result<(), ReadError> {
        let c = &self.channels[&id];
        if c.message_encoding != "json" {
            return Err(ReadError::Malformed {
                path: PathBuf::from(&self.name),
                format: "MCAP",
                item: format!("channel '{}'", c.topic),
                expected: "message encoding 'json'".into(),
                got: format!("'{}'", c.message_encoding),
            });
        }
        self.topic = c.topic.clone();
        self.chosen = Some(id);
        Ok(())
    }

    /// One step of the linear reader: feed it bytes until it yields a record.
    fn pull(&mut self) -> Result<Option<Got>, ReadError> {
        loop {
            let chosen = self.chosen;
            let ev = match self.lin.next_event() {
                None => return Ok(None),
                Some(Err(e)) => return Err(map_err(&self.name, e)),
                Some(Ok(ev)) => ev,
            };
            match ev {
                LinearReadEvent::ReadRequest(n) => {
                    // Feed at most 1 MiB at a time: a chunk that declares a large size
                    // only grows the buffer as far as the bytes that really arrive.
                    let buf = self.lin.insert(n.clamp(1, 1 << 20));
                    let k = loop {
                        match self.reader.read(buf) {
                            Ok(k) => break k,
                            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                            Err(e) => return Err(ReadError::io(Path::new(&self.name), e)),
                        }
                    };
                    self.lin.notify_read(k);
                }
                LinearReadEvent::Record { opcode, data } => {
                    // Parse only the records used. The crate's parse_record panics on some
                    // malformed records of other kinds (e.g. a short Attachment), which a
                    // vibration reader has no need to look at.
                    if !matches!(opcode, op::CHANNEL | op::MESSAGE | op::METADATA) {
                        return Ok(Some(Got::Nothing));
                    }
                    let rec =
                        ::mcap::parse_record(opcode, data).map_err(|e| map_err(&self.name, e))?;
                    return Ok(Some(match rec {
                        McapRecord::Message { header, data } => {
                            if Some(header.channel_id) == chosen {
                                Got::Block(decode(
                                    &self.name,
                                    &self.topic,
                                    &self.field,
                                    &data,
                                    header.log_time,
                                )?)
                            } else if chosen.is_none() {
                                Got::OtherMessage(
                                    header.channel_id,
                                    header.log_time,
                                    data.into_owned(),
                                )
                            } else {
                                Got::Nothing
                            }
                        }
                        McapRecord::Channel(c) => Got::Channel(c),
                        McapRecord::Metadata(m) => Got::Metadata(m.metadata),
                        _ => Got::Nothing,
                    }));
                }
            }
        }
    }

    /// The next block of the chosen channel, choosing the channel on the way.
    fn next_block(&mut self) -> Result<Option<Block>, ReadError> {
        if let Some(b) = self.lookahead.pop_front() {
            return Ok(Some(b));
        }
        loop {
            match self.pull()? {
                None => return Ok(None),
                Some(Got::Block(b)) => {
                    self.messages += 1;
                    return Ok(Some(b));
                }
                Some(Got::Channel(c)) => {
                    let id = c.id;
                    let wanted = self.chosen.is_none() && self.wanted(&c);
                    if self.channels.len() < 4096 {
                        self.channels.insert(id, c);
                    }
                    if wanted {
                        self.choose(id)?;
                    }
                }
                Some(Got::OtherMessage(id, log_time, data)) => {
                    let fallback = self.topic_wanted.is_none()
                        && self.channel_hint.is_none()
                        && self
                            .channels
                            .get(&id)
                            .is_some_and(|c| c.message_encoding == "json");
                    if fallback {
                        self.choose(id)?;
                        self.warnings.push(format!(
                            "no /vibration/ channel before the first message; reading '{}' \
                             (--topic picks another)",
                            self.topic
                        ));
                        // This message is the channel's first: it counts.
                        let b = decode(&self.name, &self.topic, &self.field, &data, log_time)?;
                        self.messages += 1;
                        return Ok(Some(b));
                    }
                }
                Some(Got::Metadata(m)) => {
                    if self.file_meta.len() < 1024 {
                        for (k, v) in m {
                            self.file_meta.entry(k).or_insert(v);
                        }
                    }
                }
                Some(Got::Nothing) => {}
            }
        }
    }

    fn warn(&mut self, w: String) {
        if self.warned < MAX_WARNINGS {
            self.warnings.push(w);
        } else if self.warned == MAX_WARNINGS {
            self.warnings
                .push("further gap/overlap/rate warnings not listed".into());
        }
        self.warned += 1;
    }

    /// Check a block's timing against the previous one, at the file's own rate (a
    /// `--fs` that overrides it changes what the samples are taken to be, not the log
    /// times the file wrote).
    fn follow(&mut self, b: &Block) {
        let rate = b.rate.unwrap_or(
            self.prev
                .map_or(self.stated_rate.unwrap_or(self.meta.sample_rate_hz), |p| {
                    p.2
                }),
        );
        if let Some((t, n, prev_rate)) = self.prev {
            if (rate - prev_rate).abs() > 1e-9 * prev_rate.abs() {
                self.warn(format!(
                    "'{}': sample rate changes from {prev_rate} Hz to {rate} Hz at t = {} s \
                     (sample {}); samples joined, the record keeps {} Hz",
                    self.topic,
                    b.t_ns as f64 / 1e9,
                    self.position,
                    self.meta.sample_rate_hz
                ));
            }
            let expected = t as f64 + n as f64 * 1e9 / prev_rate;
            let diff = b.t_ns as f64 - expected;
            let tol = 0.5e9 / prev_rate;
            if diff.abs() > tol {
                let what = if diff > 0.0 { "gap" } else { "overlap" };
                self.warn(format!(
                    "'{}': {what} of {:.6} s ({:.1} samples) before t = {} s (sample {}); \
                     samples joined",
                    self.topic,
                    diff.abs() / 1e9,
                    diff.abs() * prev_rate / 1e9,
                    b.t_ns as f64 / 1e9,
                    self.position
                ));
            }
        }
        self.prev = Some((b.t_ns, b.samples.len(), rate));
    }

    /// Number of messages of the chosen channel decoded so far.
    pub fn messages_read(&self) -> u64 {
        self.messages
    }

    /// The topic being read.
    pub fn topic(&self) -> &str {
        &self.topic
    }
}

impl<R: Read> SampleSource for McapSource<R> {
    fn meta(&self) -> &RecordMeta {
        &self.meta
    }

    fn read_chunk(&mut self, out: &mut Vec<f64>, max: usize) -> Result<usize, ReadError> {
        let mut n = 0;
        while n < max {
            if self.cur_pos < self.cur.len() {
                let k = (max - n).min(self.cur.len() - self.cur_pos);
                for &v in &self.cur[self.cur_pos..self.cur_pos + k] {
                    if !v.is_finite() {
                        return Err(non_finite(&self.name, self.position, v));
                    }
                    out.push(v);
                    self.position += 1;
                }
                self.cur_pos += k;
                n += k;
                continue;
            }
            if self.done {
                break;
            }
            match self.next_block()? {
                Some(b) => {
                    self.follow(&b);
                    self.cur = b.samples;
                    self.cur_pos = 0;
                }
                None => self.done = true,
            }
        }
        Ok(n)
    }

    fn warnings(&self) -> &[String] {
        &self.warnings
    }
}

/// Read the chosen channel of an MCAP file into a record (not yet validated). Strict:
/// any damage is an error.
///
/// # Errors
/// As [`McapSource::new`] and [`SampleSource::read_chunk`].
pub fn read_mcap_file(path: &Path, opts: &ReadOptions) -> Result<Record, ReadError> {
    let f = std::fs::File::open(path).map_err(|e| ReadError::io(path, e))?;
    let mut src = McapSource::new(f, opts, &path.display().to_string())?;
    super::stream::collect(&mut src)
}

/// Read an MCAP file, keeping the samples before any damage: returns the record and, if
/// the file was damaged after some samples, the error, with a warning in the record
/// saying how many samples were kept.
///
/// # Errors
/// An error before the first sample.
pub fn read_mcap_salvage(
    path: &Path,
    opts: &ReadOptions,
) -> Result<(Record, Option<ReadError>), ReadError> {
    let f = std::fs::File::open(path).map_err(|e| ReadError::io(path, e))?;
    let mut src = McapSource::new(f, opts, &path.display().to_string())?;
    let mut samples = Vec::new();
    let mut damage = None;
    loop {
        match src.read_chunk(&mut samples, 1 << 16) {
            Ok(0) => break,
            Ok(_) => {}
            Err(e) => {
                damage = Some(e);
                break;
            }
        }
    }
    let mut meta = src.meta().clone();
    meta.warnings.extend(src.warnings().iter().cloned());
    if let Some(e) = &damage {
        meta.warnings.push(format!(
            "file damaged after {} samples ({} messages): {e}; the samples before the damage \
             are used",
            samples.len(),
            src.messages_read()
        ));
    }
    Ok((Record::new(samples, meta), damage))
}
