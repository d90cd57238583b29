//! One sensor's pipeline: payloads in (from its bounded queue), window documents out.
//!
//! Each block is decoded ([`super::payload`]), placed in the stream by its time, and pushed
//! into the sensor's [`StreamingDiagnoser`], set up through
//! [`feeddiag::diagnose::session`] exactly as `feeddiag stream` sets it up; every window
//! completed is published as [`feeddiag::documents`]' window document (the very JSON of
//! a `stream` line) on `output_topic`, and the running estimate (the summary document)
//! retained on `output_topic/state`.
//!
//! # Placing a block in the stream (json)
//! The next block is expected at `origin + n / fs` (`n` samples so far since the origin).
//! A block within half a sample of that time continues the stream. One later is a **gap**:
//! a warning, and the window restarts at the block ([`StreamingDiagnoser::restart`]: the
//! window in progress is dropped, the running estimate goes on). One that ends at or
//! before the expected time, and starts less than [`REDELIVERY_HORIZON_S`] before it, was
//! seen already — a redelivery (MQTT QoS 1 delivers at least once; a broker restart
//! resends what was not acknowledged) — and is counted as a duplicate, not pushed
//! again; one that overlaps the expected time has its samples before it dropped. A block
//! further back is a new stream (the sender's clock or recording restarted): a warning
//! and a restart. So window numbers follow the samples, and a redelivered message never
//! makes a second window.
//!
//! # f32le
//! Raw blocks carry no time: they are taken as contiguous, in arrival order, timed from
//! the arrival of the first (the window times are the service's clock). A block the
//! broker flags as a redelivery (DUP) whose bytes equal one of the last
//! [`RECENT_BLOCKS`] blocks is a duplicate; a dropped or refused block restarts the window
//! at the next one (its samples are missing).
//!
//! # The operating point
//! A library sensor's speed, excitation and force come from the configuration (or the
//! speed from `speed_topic`, its latest value); a shaft speed that moves by more than
//! [`LIBRARY_SPEED_TOLERANCE`] (library) or [`BEARING_SPEED_TOLERANCE`] (bearing) from the
//! one the session was set up with starts a new session at the next block: a new running
//! estimate at the new operating point, the window numbers going on.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use serde_json::{json, Value};

use super::archive::Archive;
use super::config::{Format, Method, SensorConfig, Speed};
use super::payload::{self, Block};
use super::status::{unix_now_s, SensorStats, Stats};
use feeddiag::diagnose::matcher::{Matcher, OperatingPoint};
use feeddiag::diagnose::session::{
    bearing_session, library_session_with, LibraryRequest, Origin, RequestField, SessionError,
};
use feeddiag::diagnose::stream::{
    BearingEstimator, StreamConfig, StreamError, StreamSummary, StreamingDiagnoser,
    WindowEstimator, WindowReport,
};
use feeddiag::documents;
use feeddiag::library::SignatureLibrary;
use feeddiag::machine::catalogue;
use feeddiag::record::{RecordMeta, Units};

/// How far back (s) a block may start and still be taken for a redelivery.
pub const REDELIVERY_HORIZON_S: f64 = 60.0;
/// Recent f32le blocks remembered for redelivery checks.
pub const RECENT_BLOCKS: usize = 64;
/// Relative speed change that starts a new library session (the order lines need the
/// speed to about 0.2 %).
pub const LIBRARY_SPEED_TOLERANCE: f64 = 0.002;
/// Relative speed change that starts a new bearing session (within the diagnosis's own
/// 2 % slip tolerance).
pub const BEARING_SPEED_TOLERANCE: f64 = 0.01;
/// Warnings kept for the state document.
const WARNINGS_KEPT: usize = 20;

/// What the network thread hands a sensor.
#[derive(Debug)]
pub enum Input {
    /// A payload on the sensor's input topic.
    Block {
        /// The bytes.
        payload: Vec<u8>,
        /// The broker flagged it as a redelivery.
        dup: bool,
        /// When it arrived.
        arrived: Instant,
        /// Blocks were dropped just before it (queue full): the stream has a hole.
        after_drop: bool,
    },
    /// A refused payload on one of the sensor's topics (a malformed speed, ...), to be
    /// reported on its errors topic.
    Refused {
        /// The topic.
        topic: String,
        /// Why.
        reason: String,
        /// Its size, bytes.
        bytes: usize,
    },
}

/// Where a sensor publishes.
pub trait Outbox: Send + Sync {
    /// Publish `payload` on `topic` (QoS 1), retained or not.
    fn publish(&self, topic: &str, retain: bool, payload: Vec<u8>);
}

/// The latest speed of a `speed_topic`, as the shaft frequency in Hz (shared with the
/// network thread).
#[derive(Debug, Default)]
pub struct SpeedCell(AtomicU64);

impl SpeedCell {
    /// Store a speed.
    pub fn set(&self, w: f64) {
        self.0.store(w.to_bits(), Ordering::Relaxed);
    }
    /// The latest speed, if any.
    pub fn get(&self) -> Option<f64> {
        let b = self.0.load(Ordering::Relaxed);
        (b != 0).then(|| f64::from_bits(b))
    }
}

// One per sensor, moved rarely: the size difference does not matter.
#[allow(clippy::large_enum_variant)]
enum Diag {
    Library {
        diag: StreamingDiagnoser<Matcher>,
        op: OperatingPoint,
    },
    Bearing(StreamingDiagnoser<BearingEstimator>),
}

struct Session {
    diag: Diag,
    rate: f64,
    units: Units,
    shaft_hz: f64,
    /// Windows and samples of earlier sessions (window numbers go on across sessions).
    base_window: u64,
    base_sample: u64,
    warnings: Vec<String>,
}

/// Where the next block is expected (json).
#[derive(Debug, Clone, Copy)]
struct Timing {
    origin_ns: i128,
    count: u64,
    rate: f64,
}

impl Timing {
    fn expected_ns(&self) -> i128 {
        self.origin_ns + (self.count as f64 * 1e9 / self.rate).round() as i128
    }
}

enum Place {
    Next,
    Gap { samples: f64 },
    Duplicate,
    Overlap { skip: usize },
    Back { s: f64 },
}

fn place(t: &Timing, block_ns: i128, n: usize) -> Place {
    let d = (block_ns - t.expected_ns()) as f64 * t.rate / 1e9;
    if d.abs() <= 0.5 {
        Place::Next
    } else if d > 0.5 {
        Place::Gap { samples: d }
    } else if -d <= REDELIVERY_HORIZON_S * t.rate {
        if d + n as f64 <= 0.5 {
            Place::Duplicate
        } else {
            Place::Overlap {
                skip: (-d).round() as usize,
            }
        }
    } else {
        Place::Back { s: -d / t.rate }
    }
}

/// A library of the configuration, loaded once, with its matcher prepared once: each
/// stream's session starts from a clone of `matcher`, which shares the prepared tables.
#[derive(Debug)]
pub struct LoadedLibrary {
    /// The library.
    pub library: SignatureLibrary,
    /// `library` prepared for matching ([`Matcher::new`]).
    pub matcher: Matcher,
}

/// One sensor.
pub struct Sensor {
    cfg: SensorConfig,
    index: usize,
    stats: Arc<Stats>,
    out: Arc<dyn Outbox>,
    library: Option<Arc<LoadedLibrary>>,
    speed: Arc<SpeedCell>,
    session: Option<Session>,
    timing: Option<Timing>,
    /// f32le: the stream must restart at the next block.
    restart_next: bool,
    /// f32le: the time of the next sample of the stream.
    f32_next_s: Option<f64>,
    recent: VecDeque<u64>,
    archive: Option<Arc<Mutex<Archive>>>,
    waiting_warned: bool,
    /// Windows and samples of sessions that ended.
    done_windows: u64,
    done_samples: u64,
}

/// FNV-1a of a payload (redelivery check of f32le blocks).
fn fnv(data: &[u8]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for &b in data {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

fn log(name: &str, msg: &str) {
    eprintln!("feeddiag serve: sensor '{name}': {msg}");
}

/// A set-up refusal in the configuration's words.
pub fn session_message(e: &SessionError, cfg: &SensorConfig) -> String {
    let key = |f: RequestField| -> &'static str {
        match f {
            RequestField::Speed => match cfg.speed {
                Speed::Fixed(_) => "speed_rad_s",
                Speed::Topic(_) => "the speed of speed_topic",
            },
            RequestField::Excitation => "freq_hz",
            RequestField::Force => "force_n",
            RequestField::Quantity => "quantity",
            RequestField::SampleRate => "sample_rate_hz",
            RequestField::Window => "window_s",
        }
    };
    match e {
        SessionError::NotPositive { field, value } => {
            format!("{} = {value} (expected a finite value > 0)", key(*field))
        }
        SessionError::SampleRate { got, library } => format!(
            "the blocks are sampled at {got} Hz: the library's entries are at {library} Hz (resample upstream, or use a library built at this rate)"
        ),
        SessionError::Window { got, library } => format!(
            "window_s = {got}: the library's entries are windows of {library} s (leave window_s out)"
        ),
        SessionError::Match {
            field: Some(RequestField::Quantity),
            origin: Origin::Metadata,
            source,
        } => format!("the blocks' units: {source} (quantity = \"...\" to state what they are)"),
        SessionError::Match {
            field: Some(f),
            source,
            ..
        } => format!("{}: {source}", key(*f)),
        SessionError::Match { field: None, source, .. } => format!("library: {source}"),
        other => other.to_string(),
    }
}

impl Sensor {
    /// Sensor `index` of the configuration.
    pub fn new(
        cfg: SensorConfig,
        index: usize,
        stats: Arc<Stats>,
        out: Arc<dyn Outbox>,
        library: Option<Arc<LoadedLibrary>>,
        speed: Arc<SpeedCell>,
        archive: Option<Archive>,
    ) -> Self {
        Sensor {
            cfg,
            index,
            stats,
            out,
            library,
            speed,
            session: None,
            timing: None,
            restart_next: false,
            f32_next_s: None,
            recent: VecDeque::new(),
            archive: archive.map(|a| Arc::new(Mutex::new(a))),
            waiting_warned: false,
            done_windows: 0,
            done_samples: 0,
        }
    }

    fn st(&self) -> &SensorStats {
        self.stats.sensor(self.index)
    }

    /// Run until the queue closes (the service stops): every block in the queue is
    /// processed and its windows published; then the archive is closed.
    pub fn run(mut self, rx: std::sync::mpsc::Receiver<Input>) {
        while let Ok(input) = rx.recv() {
            self.st().queued.fetch_sub(1, Ordering::Relaxed);
            self.handle(input);
        }
        if let Some(a) = &self.archive {
            let mut a = a.lock().unwrap_or_else(|p| p.into_inner());
            if let Err(e) = a.close() {
                log(&self.cfg.name, &format!("{e:#}"));
            }
        }
    }

    /// Handle one input.
    pub fn handle(&mut self, input: Input) {
        match input {
            Input::Block {
                payload,
                dup,
                arrived,
                after_drop,
            } => {
                if after_drop {
                    self.restart_next = true;
                }
                self.block(&payload, dup, arrived)
            }
            Input::Refused {
                topic,
                reason,
                bytes,
            } => self.refuse(&topic, &reason, bytes, None),
        }
    }

    /// Report a refused payload on the errors topic and count it.
    fn refuse(&mut self, topic: &str, reason: &str, bytes: usize, head: Option<&[u8]>) {
        SensorStats::bump(&self.st().rejects);
        if self.cfg.format == Format::F32le && topic == self.cfg.input_topic {
            self.restart_next = true;
        }
        log(
            &self.cfg.name,
            &format!("payload on '{topic}' refused: {reason}"),
        );
        let mut doc = json!({
            "type": "error",
            "sensor": self.cfg.name,
            "topic": topic,
            "time_s": unix_now_s(),
            "reason": reason,
            "payload_bytes": bytes,
        });
        if let Some(h) = head {
            let shown: String = String::from_utf8_lossy(&h[..h.len().min(80)]).into_owned();
            doc["payload_start"] = json!(shown);
        }
        self.out.publish(
            &self.cfg.errors_topic(),
            false,
            serde_json::to_vec(&doc).unwrap_or_default(),
        );
    }

    fn warn(&mut self, msg: String) {
        log(&self.cfg.name, &msg);
        self.st().warn(msg.clone());
        if let Some(s) = &mut self.session {
            if s.warnings.len() == WARNINGS_KEPT {
                s.warnings.remove(0);
            }
            s.warnings.push(msg);
        }
    }

    fn block(&mut self, data: &[u8], dup: bool, arrived: Instant) {
        let topic = self.cfg.input_topic.clone();
        let decoded = match self.cfg.format {
            Format::Json => payload::decode_json(data),
            Format::F32le => {
                payload::decode_f32le(data, self.cfg.sample_rate_hz.unwrap_or(f64::NAN))
            }
        };
        let mut block = match decoded {
            Ok(b) => b,
            Err(reason) => return self.refuse(&topic, &reason, data.len(), Some(data)),
        };
        if let Some((i, v)) = payload::non_finite(&block.samples) {
            let reason = format!("sample {i} of the block is {v} (expected finite numbers)");
            return self.refuse(&topic, &reason, data.len(), None);
        }
        if let Some(r) = self.cfg.sample_rate_hz {
            if (block.sample_rate_hz - r).abs() > 1e-9 * r {
                let reason = format!(
                    "sample_rate_hz = {} (expected {r}, the configuration's sample_rate_hz)",
                    block.sample_rate_hz
                );
                return self.refuse(&topic, &reason, data.len(), None);
            }
        }
        // Where the block lies in the stream: a restart (with its warning) or not.
        let mut restart: Option<String> = None;
        if let Some(t_ns) = block.t_ns {
            let same_rate = self.timing.filter(|t| t.rate == block.sample_rate_hz);
            if let Some(t) = same_rate {
                match place(&t, t_ns, block.samples.len()) {
                    Place::Next => {}
                    Place::Duplicate => {
                        SensorStats::bump(&self.st().duplicates);
                        return;
                    }
                    Place::Overlap { skip } => {
                        self.warn(format!(
                            "block at t = {} s overlaps the samples before it by {skip}: those dropped",
                            t_ns as f64 / 1e9
                        ));
                        block.samples.drain(..skip.min(block.samples.len()));
                        block.t_ns = Some(t.expected_ns());
                    }
                    Place::Gap { samples } => {
                        restart = Some(format!(
                            "gap of {:.6} s ({samples:.1} samples) before t = {} s",
                            samples / t.rate,
                            t_ns as f64 / 1e9
                        ));
                    }
                    Place::Back { s } => {
                        restart = Some(format!(
                            "block at t = {} s lies {s:.3} s before the time expected: a new stream",
                            t_ns as f64 / 1e9
                        ));
                    }
                }
            }
        } else {
            if dup && self.recent.contains(&fnv(data)) {
                SensorStats::bump(&self.st().duplicates);
                return;
            }
            if self.restart_next && self.session.is_some() {
                restart = Some("blocks missing before this one (dropped or refused)".into());
            }
        }
        if block.samples.is_empty() {
            return;
        }
        self.push_block(block, data, restart, arrived);
    }

    /// The shaft frequency to diagnose at, Hz (`None`: none known yet).
    fn current_speed(&self) -> Option<f64> {
        match &self.cfg.speed {
            Speed::Fixed(hz) => Some(*hz),
            Speed::Topic(_) => self.speed.get(),
        }
    }

    /// Set up a diagnosis for a stream whose first block is `block`, at `t_s`.
    fn new_session(&self, block: &Block, t_s: f64, speed: f64) -> Result<Session, String> {
        let mut meta = RecordMeta::new(block.sample_rate_hz, &self.cfg.name);
        meta.units = block
            .units
            .as_deref()
            .map(Units::from_symbol)
            .unwrap_or(Units::Unknown);
        meta.start_time_s = t_s;
        meta.source = self.cfg.input_topic.clone();
        let shaft_hz = speed;
        let (diag, warnings) = match &self.cfg.method {
            Method::Library {
                freq_hz,
                force_n,
                quantity,
                ..
            } => {
                let lib = self
                    .library
                    .as_ref()
                    .ok_or_else(|| "library not loaded".to_string())?;
                let req = LibraryRequest {
                    shaft_speed_hz: Some(shaft_hz),
                    excitation_hz: Some(*freq_hz),
                    force_n: Some(*force_n),
                    quantity: *quantity,
                    window_s: self.cfg.window_s,
                    hop_s: self.cfg.hop_s,
                };
                let s = library_session_with(
                    &lib.library,
                    lib.matcher.clone(),
                    &req,
                    &meta,
                    &self.cfg.input_topic,
                )
                .map_err(|e| session_message(&e, &self.cfg))?;
                (
                    Diag::Library {
                        diag: s.diagnoser,
                        op: s.operating_point,
                    },
                    s.warnings,
                )
            }
            Method::Bearing { name } => {
                let entry = catalogue::lookup(name).ok_or_else(|| format!("bearing '{name}'"))?;
                let cfg = StreamConfig {
                    window_s: self.cfg.window_s.unwrap_or(1.0),
                    hop_s: self.cfg.hop_s,
                };
                let d = bearing_session(entry.geometry, Some(shaft_hz), &meta, cfg)
                    .map_err(|e| session_message(&e, &self.cfg))?;
                (Diag::Bearing(d), meta.warnings.clone())
            }
        };
        Ok(Session {
            diag,
            rate: block.sample_rate_hz,
            units: meta.units,
            shaft_hz: speed,
            base_window: self.done_windows,
            base_sample: self.done_samples,
            warnings,
        })
    }

    fn push_block(&mut self, block: Block, data: &[u8], restart: Option<String>, arrived: Instant) {
        let topic = self.cfg.input_topic.clone();
        let n = block.samples.len();
        let Some(speed) = self.current_speed() else {
            SensorStats::bump(&self.st().waiting);
            if !self.waiting_warned {
                self.waiting_warned = true;
                self.warn(
                    "no speed on speed_topic yet: blocks are not diagnosed until one arrives"
                        .into(),
                );
            }
            return;
        };
        // The block's time: its own (json), else from its arrival (f32le, first block or
        // after a hole), else it follows the stream.
        let t_s = match (block.t_ns, self.f32_next_s) {
            (Some(t), _) => t as f64 / 1e9,
            (None, Some(next)) if restart.is_none() && self.session.is_some() => next,
            (None, _) => unix_now_s() - n as f64 / block.sample_rate_hz,
        };
        if block.t_ns.is_none() {
            self.f32_next_s = Some(t_s + n as f64 / block.sample_rate_hz);
        }
        let units = block
            .units
            .as_deref()
            .map(Units::from_symbol)
            .unwrap_or(Units::Unknown);
        // A new session: none yet, or the operating point, rate or units moved.
        let why_new = match &self.session {
            None => Some(None),
            Some(s) => {
                let tol = match self.cfg.method {
                    Method::Library { .. } => LIBRARY_SPEED_TOLERANCE,
                    Method::Bearing { .. } => BEARING_SPEED_TOLERANCE,
                };
                if (speed - s.shaft_hz).abs() > tol * s.shaft_hz {
                    let tau = 2.0 * std::f64::consts::PI;
                    Some(Some(format!(
                        "shaft speed now {:.4} rad/s (was {:.4} rad/s): a new running estimate at the new operating point",
                        speed * tau,
                        s.shaft_hz * tau
                    )))
                } else if s.rate != block.sample_rate_hz {
                    Some(Some(format!(
                        "sample rate now {} Hz (was {} Hz): a new running estimate",
                        block.sample_rate_hz, s.rate
                    )))
                } else if block.units.is_some() && s.units != units {
                    Some(Some(format!(
                        "units now '{}' (were '{}'): a new running estimate",
                        units.symbol(),
                        s.units.symbol()
                    )))
                } else {
                    None
                }
            }
        };
        if let Some(why) = why_new {
            match self.new_session(&block, t_s, speed) {
                Ok(s) => {
                    if let Some(old) = self.session.take() {
                        let (w, x) = match &old.diag {
                            Diag::Library { diag, .. } => {
                                (diag.running().windows, diag.samples_pushed())
                            }
                            Diag::Bearing(d) => (d.running().windows, d.samples_pushed()),
                        };
                        self.done_windows = old.base_window + w;
                        self.done_samples = old.base_sample + x;
                    }
                    let mut s = s;
                    s.base_window = self.done_windows;
                    s.base_sample = self.done_samples;
                    for w in &s.warnings {
                        log(&self.cfg.name, w);
                    }
                    self.session = Some(s);
                    if let Some(why) = why {
                        self.warn(why);
                    }
                }
                Err(reason) => return self.refuse(&topic, &reason, data.len(), None),
            }
        } else if let Some(why) = restart {
            SensorStats::bump(&self.st().gaps);
            let dropped = match &mut self.session {
                Some(Session {
                    diag: Diag::Library { diag, .. },
                    ..
                }) => diag.restart(t_s),
                Some(Session {
                    diag: Diag::Bearing(d),
                    ..
                }) => d.restart(t_s),
                None => 0,
            };
            self.st()
                .samples_dropped
                .fetch_add(dropped, Ordering::Relaxed);
            self.warn(format!(
                "{why}: window restarted ({dropped} samples of the window in progress dropped)"
            ));
        }
        self.restart_next = false;
        if block.t_ns.is_none() {
            if self.recent.len() == RECENT_BLOCKS {
                self.recent.pop_front();
            }
            self.recent.push_back(fnv(data));
        }
        // Timing: the block continues the stream from here.
        match (block.t_ns, &mut self.timing) {
            (Some(t_ns), Some(t)) if t.rate == block.sample_rate_hz && t_ns == t.expected_ns() => {
                t.count += n as u64;
            }
            (Some(t_ns), _) => {
                self.timing = Some(Timing {
                    origin_ns: t_ns,
                    count: n as u64,
                    rate: block.sample_rate_hz,
                });
            }
            (None, _) => {}
        }
        self.push_samples(&block, t_s, arrived);
    }

    fn push_samples(&mut self, block: &Block, t_s: f64, arrived: Instant) {
        let Some(s) = self.session.as_mut() else {
            return;
        };
        let (base_w, base_x) = (s.base_window, s.base_sample);
        let pushed = match &s.diag {
            Diag::Library { diag, .. } => diag.samples_pushed(),
            Diag::Bearing(d) => d.samples_pushed(),
        };
        let mut archive_warning = None;
        if let Some(a) = &self.archive {
            let mut meta = RecordMeta::new(s.rate, &self.cfg.name);
            meta.units = s.units.clone();
            meta.start_time_s = t_s;
            let t_ns = block.t_ns.unwrap_or((t_s * 1e9).round() as i128);
            archive_warning = a.lock().unwrap_or_else(|p| p.into_inner()).block(
                &meta,
                t_ns,
                base_x + pushed,
                &block.samples,
            );
        }
        let mut docs: Vec<(Value, f64)> = Vec::new();
        let result = match &mut s.diag {
            Diag::Library { diag, .. } => push(
                diag,
                &block.samples,
                base_w,
                base_x,
                documents::library_window,
                &mut docs,
            ),
            Diag::Bearing(d) => push(
                d,
                &block.samples,
                base_w,
                base_x,
                documents::bearing_window,
                &mut docs,
            ),
        };
        if let Err(e) = &result {
            // The window could not be estimated: go on from the next sample.
            let t_end = t_s + block.samples.len() as f64 / block.sample_rate_hz;
            match &mut s.diag {
                Diag::Library { diag, .. } => diag.restart(t_end),
                Diag::Bearing(d) => d.restart(t_end),
            };
            let _ = e;
        }
        if let Some(w) = archive_warning {
            log(&self.cfg.name, &w);
            self.st().warn(w);
        }
        self.st()
            .samples
            .fetch_add(block.samples.len() as u64, Ordering::Relaxed);
        SensorStats::bump(&self.st().blocks);
        let state = if docs.is_empty() {
            None
        } else {
            self.state_doc()
        };
        for (doc, start_s) in &docs {
            self.out.publish(
                &self.cfg.output_topic,
                false,
                serde_json::to_vec(doc).unwrap_or_default(),
            );
            SensorStats::bump(&self.st().windows);
            self.st().delay(arrived.elapsed());
            if let Some(a) = &self.archive {
                let w = a
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .window(*start_s, doc);
                if let Some(w) = w {
                    self.st().warn(w);
                }
            }
        }
        if let Some(state) = state {
            self.out.publish(
                &self.cfg.state_topic(),
                true,
                serde_json::to_vec(&state).unwrap_or_default(),
            );
        }
        if let Err(e) = result {
            let topic = self.cfg.input_topic.clone();
            self.refuse(&topic, &format!("the diagnosis failed: {e}"), 0, None);
        }
    }

    /// The running estimate: the summary document of the session so far.
    fn state_doc(&self) -> Option<Value> {
        let s = self.session.as_ref()?;
        Some(match &s.diag {
            Diag::Library { diag, op } => {
                let mut sum = diag.summary();
                rebase_summary(&mut sum, s.base_window, s.base_sample);
                let mut d = documents::library_summary(&sum, s.rate, op, &s.warnings);
                d["sensor"] = json!(self.cfg.name);
                d
            }
            Diag::Bearing(dg) => {
                let mut sum = dg.summary();
                rebase_summary(&mut sum, s.base_window, s.base_sample);
                let mut d = documents::bearing_summary(&sum, s.rate, &s.warnings);
                d["sensor"] = json!(self.cfg.name);
                d
            }
        })
    }
}

fn rebase_summary<T>(s: &mut StreamSummary<T>, base_window: u64, base_sample: u64) {
    if let Some(r) = &mut s.representative {
        r.window += base_window;
        r.start_sample += base_sample;
    }
}

/// Push samples through a diagnoser, collecting each window's document (with the window
/// numbers of earlier sessions added) and its start time.
fn push<E: WindowEstimator>(
    d: &mut StreamingDiagnoser<E>,
    x: &[f64],
    base_window: u64,
    base_sample: u64,
    doc: impl Fn(&WindowReport<E::Estimate>) -> Value,
    out: &mut Vec<(Value, f64)>,
) -> Result<(), StreamError> {
    d.push_with(x, |mut r| {
        r.window += base_window;
        r.start_sample += base_sample;
        out.push((doc(&r), r.start_time_s));
    })
}
