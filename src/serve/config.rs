//! The service's configuration file (`feeddiag serve --config plant.toml`): the broker,
//! the service's limits and archive, and one `[[sensor]]` table per monitored channel.
//!
//! TOML, every table `deny_unknown_fields`; every refusal names the file, the key (as
//! `sensor[2] 'axis-z'.speed_rad_s`) and what was expected. Relative paths (library,
//! password, certificates, archive) are taken from the configuration file's directory,
//! so the service finds them whatever its working directory. A password is never written
//! in the file: `password_file` names a file that holds it (mode 0600, or a systemd
//! credential).

use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{anyhow, bail, Context, Result};
use serde::Deserialize;

use feeddiag::machine::catalogue;
use feeddiag::simulate::Quantity;

/// Largest configuration file read, bytes.
const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// The file as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    broker: RawBroker,
    #[serde(default)]
    service: RawService,
    #[serde(default)]
    sensor: Vec<RawSensor>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBroker {
    url: String,
    client_id: String,
    username: Option<String>,
    password_file: Option<PathBuf>,
    /// Only to refuse it with a useful message.
    password: Option<toml::Value>,
    ca_file: Option<PathBuf>,
    client_cert: Option<PathBuf>,
    client_key: Option<PathBuf>,
    keep_alive_s: Option<f64>,
    session_expiry_s: Option<u32>,
    reconnect_max_s: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawService {
    max_payload_bytes: Option<u32>,
    queue_blocks: Option<usize>,
    status_interval_s: Option<f64>,
    shutdown_timeout_s: Option<f64>,
    archive_dir: Option<PathBuf>,
    archive_max_bytes: Option<u64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSensor {
    name: String,
    input_topic: String,
    output_topic: String,
    format: Option<String>,
    sample_rate_hz: Option<f64>,
    library: Option<PathBuf>,
    bearing: Option<String>,
    speed_rad_s: Option<f64>,
    rpm: Option<f64>,
    speed_topic: Option<String>,
    freq_hz: Option<f64>,
    force_n: Option<f64>,
    quantity: Option<String>,
    window_s: Option<f64>,
    hop_s: Option<f64>,
}

/// Where the broker is and how to log in.
#[derive(Debug, Clone)]
pub struct BrokerConfig {
    /// `mqtt://` or `mqtts://`, as written.
    pub url: String,
    /// Host name or address.
    pub host: String,
    /// TCP port.
    pub port: u16,
    /// TLS (`mqtts://`).
    pub tls: bool,
    /// The client id: the broker keeps the persistent session under it.
    pub client_id: String,
    /// User name, if any.
    pub username: Option<String>,
    /// The password (read from `password_file`).
    pub password: Option<String>,
    /// `password_file` as resolved (for messages).
    pub password_file: Option<PathBuf>,
    /// CA certificates (PEM) the broker's certificate must chain to; `None`: the
    /// system's roots.
    pub ca_file: Option<PathBuf>,
    /// Client certificate and key (PEM), for brokers that require one.
    pub client_auth: Option<(PathBuf, PathBuf)>,
    /// MQTT keep-alive.
    pub keep_alive: Duration,
    /// How long the broker keeps the session (and queues messages for it) while the
    /// service is away, s.
    pub session_expiry_s: u32,
    /// Longest wait between reconnection attempts.
    pub reconnect_max: Duration,
}

/// What a sensor's payloads are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// The JSON document of one MCAP `/vibration/<channel>` message.
    Json,
    /// Raw little-endian `f32` samples.
    F32le,
}

/// How a sensor is diagnosed.
#[derive(Debug, Clone)]
pub enum Method {
    /// Matched against a signature library.
    Library {
        /// Index into [`ServiceConfig::libraries`].
        library: usize,
        /// Excitation frequency, Hz.
        freq_hz: f64,
        /// Excitation amplitude F0, N.
        force_n: f64,
        /// What the samples are; `None`: the blocks' units, else the library's.
        quantity: Option<Quantity>,
    },
    /// The library-free envelope diagnosis of a catalogue bearing.
    Bearing {
        /// Catalogue name.
        name: String,
    },
}

/// Where a sensor's shaft speed comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum Speed {
    /// Fixed: the shaft frequency, Hz.
    Fixed(f64),
    /// The latest value published on this topic.
    Topic(String),
}

/// One monitored channel.
#[derive(Debug, Clone)]
pub struct SensorConfig {
    /// Its name (status, archive file names, messages).
    pub name: String,
    /// Where its key sits in the file, for messages: `sensor[0] 'axis-x'`.
    pub key: String,
    /// Topic of its sample blocks.
    pub input_topic: String,
    /// Topic of its window documents (`/state`, `/errors` below it).
    pub output_topic: String,
    /// Payload format.
    pub format: Format,
    /// Sample rate, Hz: required for f32le; for json, blocks at another rate are refused.
    pub sample_rate_hz: Option<f64>,
    /// Library or bearing.
    pub method: Method,
    /// Shaft speed.
    pub speed: Speed,
    /// Analysis window, s (`None`: the library's, or 1 s for a bearing).
    pub window_s: Option<f64>,
    /// Hop, s (`None`: half the window).
    pub hop_s: Option<f64>,
}

impl SensorConfig {
    /// Topic of the running estimate (retained).
    pub fn state_topic(&self) -> String {
        format!("{}/state", self.output_topic)
    }
    /// Topic of refused payloads.
    pub fn errors_topic(&self) -> String {
        format!("{}/errors", self.output_topic)
    }
}

/// The whole configuration, checked.
#[derive(Debug, Clone)]
pub struct ServiceConfig {
    /// The file it came from.
    pub path: PathBuf,
    /// The broker.
    pub broker: BrokerConfig,
    /// Largest payload accepted, bytes: announced to the broker as the MQTT 5 Maximum
    /// Packet Size (plus the topic and header), so that a larger message is never sent to
    /// the service.
    pub max_payload_bytes: u32,
    /// Blocks queued per sensor before new ones are dropped (counted).
    pub queue_blocks: usize,
    /// Period of the status message.
    pub status_interval: Duration,
    /// Longest wait at shutdown for the broker to acknowledge the last messages.
    pub shutdown_timeout: Duration,
    /// Archive directory, if any.
    pub archive_dir: Option<PathBuf>,
    /// Size at which an archive file is closed and a new one begun, bytes.
    pub archive_max_bytes: u64,
    /// Distinct library files, in order of first use.
    pub libraries: Vec<PathBuf>,
    /// The sensors, in file order.
    pub sensors: Vec<SensorConfig>,
}

/// Default `max_payload_bytes`: 4 MiB (a 1 s block of 48 kHz JSON samples is ~1 MB).
pub const DEFAULT_MAX_PAYLOAD: u32 = 4 << 20;
/// Default `queue_blocks`.
pub const DEFAULT_QUEUE_BLOCKS: usize = 512;
/// Default `archive_max_bytes`: 256 MiB.
pub const DEFAULT_ARCHIVE_BYTES: u64 = 256 << 20;

impl ServiceConfig {
    /// Status topic: `feeddiag/<client_id>/status` (retained).
    pub fn status_topic(&self) -> String {
        format!("feeddiag/{}/status", self.broker.client_id)
    }
    /// Service-level errors (a message on a topic no sensor names).
    pub fn service_errors_topic(&self) -> String {
        format!("feeddiag/{}/errors", self.broker.client_id)
    }
}

/// Read and check the configuration at `path`.
///
/// # Errors
/// An unreadable or malformed file, an unknown or missing key, a value out of range, an
/// inline password, two sensors on one topic, an unreadable password file: each naming the
/// file and the key.
pub fn load(path: &Path) -> Result<ServiceConfig> {
    let shown = path.display().to_string();
    let meta = std::fs::metadata(path).with_context(|| format!("--config '{shown}'"))?;
    if meta.len() > MAX_CONFIG_BYTES {
        bail!(
            "--config '{shown}': {} bytes (expected a configuration file of at most 1 MiB)",
            meta.len()
        );
    }
    let text = std::fs::read_to_string(path).with_context(|| format!("--config '{shown}'"))?;
    let raw: RawConfig =
        toml::from_str(&text).map_err(|e| anyhow!("'{shown}': {}", e.to_string().trim_end()))?;
    let dir = path
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."));
    check(raw, path, &dir).map_err(|e| anyhow!("'{shown}': {e:#}"))
}

fn resolve(dir: &Path, p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        dir.join(p)
    }
}

fn positive(key: &str, v: f64) -> Result<f64> {
    if !(v.is_finite() && v > 0.0) {
        bail!("{key} = {v} (expected a finite value > 0)");
    }
    Ok(v)
}

/// A topic this service may subscribe to or publish on: non-empty, no wildcard, no NUL.
fn topic(key: &str, t: &str) -> Result<String> {
    if t.is_empty() {
        bail!("{key} is empty (expected an MQTT topic)");
    }
    if t.contains(['+', '#', '\0']) {
        bail!("{key} = '{t}' (expected a topic without wildcards: one sensor, one topic)");
    }
    if t.len() > 60_000 {
        bail!(
            "{key}: a topic of {} bytes (expected at most 60000)",
            t.len()
        );
    }
    Ok(t.to_string())
}

fn parse_url(url: &str) -> Result<(String, u16, bool)> {
    let (tls, rest) = if let Some(r) = url.strip_prefix("mqtts://") {
        (true, r)
    } else if let Some(r) = url.strip_prefix("mqtt://") {
        (false, r)
    } else {
        bail!("broker.url = '{url}' (expected mqtt://HOST[:PORT] or mqtts://HOST[:PORT])");
    };
    let rest = rest.trim_end_matches('/');
    let default_port = if tls { 8883 } else { 1883 };
    let (host, port) = if let Some(r) = rest.strip_prefix('[') {
        // [v6 address]:port
        let (h, after) = r
            .split_once(']')
            .ok_or_else(|| anyhow!("broker.url = '{url}': unclosed '[' in the host"))?;
        match after.strip_prefix(':') {
            Some(p) => (h.to_string(), Some(p)),
            None if after.is_empty() => (h.to_string(), None),
            None => bail!("broker.url = '{url}' (expected [ADDRESS]:PORT)"),
        }
    } else {
        match rest.rsplit_once(':') {
            Some((h, p)) => (h.to_string(), Some(p)),
            None => (rest.to_string(), None),
        }
    };
    if host.is_empty() || host.contains(['/', '?', '@']) {
        bail!("broker.url = '{url}' (expected mqtt://HOST[:PORT]; no path, query or user)");
    }
    let port = match port {
        Some(p) => p
            .parse::<u16>()
            .ok()
            .filter(|&p| p > 0)
            .ok_or_else(|| anyhow!("broker.url = '{url}': port '{p}' (expected 1-65535)"))?,
        None => default_port,
    };
    Ok((host, port, tls))
}

fn read_password(key: &str, p: &Path) -> Result<String> {
    let meta = std::fs::metadata(p).with_context(|| format!("{key} '{}'", p.display()))?;
    if meta.len() > 64 << 10 {
        bail!(
            "{key} '{}': {} bytes (expected a file holding one password)",
            p.display(),
            meta.len()
        );
    }
    let text = std::fs::read_to_string(p).with_context(|| format!("{key} '{}'", p.display()))?;
    // One line; the newline an editor adds is not part of the password.
    let pw = text.strip_suffix('\n').unwrap_or(&text);
    let pw = pw.strip_suffix('\r').unwrap_or(pw);
    if pw.is_empty() {
        bail!("{key} '{}' is empty (expected the password)", p.display());
    }
    if pw.contains('\n') {
        bail!(
            "{key} '{}' holds several lines (expected the password alone)",
            p.display()
        );
    }
    Ok(pw.to_string())
}

fn readable(key: &str, p: &Path) -> Result<()> {
    std::fs::File::open(p)
        .map(drop)
        .with_context(|| format!("{key} '{}'", p.display()))
}

fn check(raw: RawConfig, path: &Path, dir: &Path) -> Result<ServiceConfig> {
    let b = raw.broker;
    if b.password.is_some() {
        bail!("broker.password: a password is never written in the configuration (expected password_file = \"FILE\", a file holding it, readable by the service alone)");
    }
    let (host, port, tls) = parse_url(&b.url)?;
    if b.client_id.is_empty()
        || b.client_id.len() > 128
        || b.client_id.contains(['+', '#', '/', '\0'])
    {
        bail!(
            "broker.client_id = '{}' (expected 1-128 characters without '/', '+', '#': it names the status topic feeddiag/<client_id>/status)",
            b.client_id
        );
    }
    if b.password_file.is_some() && b.username.is_none() {
        bail!("broker.password_file without broker.username (expected both, or neither)");
    }
    let password_file = b.password_file.map(|p| resolve(dir, &p));
    let password = match &password_file {
        Some(p) => Some(read_password("broker.password_file", p)?),
        None => None,
    };
    if !tls {
        for (k, v) in [
            ("ca_file", &b.ca_file),
            ("client_cert", &b.client_cert),
            ("client_key", &b.client_key),
        ] {
            if v.is_some() {
                bail!(
                    "broker.{k} is for TLS (expected broker.url = mqtts://..., got '{}')",
                    b.url
                );
            }
        }
    }
    let ca_file = b.ca_file.map(|p| resolve(dir, &p));
    if let Some(p) = &ca_file {
        readable("broker.ca_file", p)?;
    }
    let client_auth = match (b.client_cert, b.client_key) {
        (Some(c), Some(k)) => {
            let (c, k) = (resolve(dir, &c), resolve(dir, &k));
            readable("broker.client_cert", &c)?;
            readable("broker.client_key", &k)?;
            Some((c, k))
        }
        (None, None) => None,
        (Some(_), None) => bail!("broker.client_cert without broker.client_key (expected both)"),
        (None, Some(_)) => bail!("broker.client_key without broker.client_cert (expected both)"),
    };
    let keep_alive = match b.keep_alive_s {
        Some(v) => {
            let v = positive("broker.keep_alive_s", v)?;
            if !(5.0..=65535.0).contains(&v) {
                bail!("broker.keep_alive_s = {v} (expected 5 to 65535 s)");
            }
            Duration::from_secs_f64(v)
        }
        None => Duration::from_secs(30),
    };
    let reconnect_max = match b.reconnect_max_s {
        Some(v) => Duration::from_secs_f64(positive("broker.reconnect_max_s", v)?.min(3600.0)),
        None => Duration::from_secs(30),
    };
    let broker = BrokerConfig {
        url: b.url,
        host,
        port,
        tls,
        client_id: b.client_id,
        username: b.username,
        password,
        password_file,
        ca_file,
        client_auth,
        keep_alive,
        // A week by default: what a plant expects of a service that is restarted or
        // upgraded (the broker's own persistent_client_expiration may be shorter).
        session_expiry_s: b.session_expiry_s.unwrap_or(7 * 24 * 3600),
        reconnect_max,
    };

    let s = raw.service;
    let max_payload_bytes = s.max_payload_bytes.unwrap_or(DEFAULT_MAX_PAYLOAD);
    if !(1024..=256 << 20).contains(&max_payload_bytes) {
        bail!("service.max_payload_bytes = {max_payload_bytes} (expected 1024 to 268435456)");
    }
    let queue_blocks = s.queue_blocks.unwrap_or(DEFAULT_QUEUE_BLOCKS);
    if !(1..=1 << 20).contains(&queue_blocks) {
        bail!("service.queue_blocks = {queue_blocks} (expected 1 to 1048576)");
    }
    let status_interval = Duration::from_secs_f64(
        positive(
            "service.status_interval_s",
            s.status_interval_s.unwrap_or(10.0),
        )?
        .clamp(0.1, 86_400.0),
    );
    let shutdown_timeout = Duration::from_secs_f64(
        positive(
            "service.shutdown_timeout_s",
            s.shutdown_timeout_s.unwrap_or(20.0),
        )?
        .min(3600.0),
    );
    let archive_max_bytes = s.archive_max_bytes.unwrap_or(DEFAULT_ARCHIVE_BYTES);
    if archive_max_bytes < 1 << 16 {
        bail!("service.archive_max_bytes = {archive_max_bytes} (expected at least 65536)");
    }
    if s.archive_max_bytes.is_some() && s.archive_dir.is_none() {
        bail!("service.archive_max_bytes without service.archive_dir (expected both)");
    }
    let archive_dir = s.archive_dir.map(|p| resolve(dir, &p));

    if raw.sensor.is_empty() {
        bail!("no [[sensor]] table (expected at least one sensor)");
    }
    let mut libraries: Vec<PathBuf> = Vec::new();
    let mut sensors = Vec::new();
    let mut names = HashSet::new();
    let mut inputs: BTreeMap<String, String> = BTreeMap::new();
    let mut outputs: BTreeMap<String, String> = BTreeMap::new();
    for (i, r) in raw.sensor.into_iter().enumerate() {
        let key = format!("sensor[{i}] '{}'", r.name);
        let sensor = check_sensor(r, &key, dir, &mut libraries).with_context(|| key.clone())?;
        if !names.insert(sensor.name.clone()) {
            bail!(
                "{key}.name: another sensor is also called '{}' (expected unique names)",
                sensor.name
            );
        }
        for (t, what) in
            [(&sensor.input_topic, "input_topic")]
                .into_iter()
                .chain(match &sensor.speed {
                    Speed::Topic(t) => Some((t, "speed_topic")),
                    Speed::Fixed(_) => None,
                })
        {
            if let Some(other) = inputs.insert(t.clone(), format!("{key}.{what}")) {
                bail!("{key}.{what} = '{t}' is also {other} (expected one subscriber per topic)");
            }
        }
        for t in [
            sensor.output_topic.clone(),
            sensor.state_topic(),
            sensor.errors_topic(),
        ] {
            if let Some(other) = outputs.insert(t.clone(), format!("{key}.output_topic")) {
                bail!("{key}.output_topic: '{t}' is also published by {other} (expected distinct output topics)");
            }
        }
        sensors.push(sensor);
    }
    for (t, who) in &inputs {
        if let Some(out) = outputs.get(t) {
            bail!("{who} = '{t}' is also published by {out} (expected the service not to read its own output)");
        }
        if t.starts_with("feeddiag/") && t.ends_with("/status") {
            bail!("{who} = '{t}' (expected a topic outside feeddiag/<client_id>/status)");
        }
    }
    Ok(ServiceConfig {
        path: path.to_path_buf(),
        broker,
        max_payload_bytes,
        queue_blocks,
        status_interval,
        shutdown_timeout,
        archive_dir,
        archive_max_bytes,
        libraries,
        sensors,
    })
}

fn check_sensor(
    r: RawSensor,
    key: &str,
    dir: &Path,
    libraries: &mut Vec<PathBuf>,
) -> Result<SensorConfig> {
    if r.name.is_empty()
        || r.name.len() > 64
        || !r
            .name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
        || r.name.starts_with('.')
    {
        bail!(
            "name = '{}' (expected 1-64 letters, digits, '-', '_' or '.': it names archive files)",
            r.name
        );
    }
    let input_topic = topic("input_topic", &r.input_topic)?;
    let output_topic = topic("output_topic", &r.output_topic)?;
    let format = match r.format.as_deref().unwrap_or("json") {
        "json" => Format::Json,
        "f32le" => Format::F32le,
        o => bail!("format = '{o}' (expected \"json\", the JSON of an MCAP /vibration/<channel> message, or \"f32le\", raw little-endian f32 samples)"),
    };
    let sample_rate_hz = r
        .sample_rate_hz
        .map(|v| positive("sample_rate_hz", v))
        .transpose()?;
    if format == Format::F32le && sample_rate_hz.is_none() {
        bail!("sample_rate_hz is missing (expected it with format = \"f32le\": raw samples carry no rate)");
    }
    let speed = match (r.speed_rad_s, r.rpm, r.speed_topic) {
        // Shaft frequencies computed as the command line computes them from --speed and
        // --rpm, so that the same speed gives the same bytes.
        (Some(w), None, None) => {
            Speed::Fixed(positive("speed_rad_s", w)? / (2.0 * std::f64::consts::PI))
        }
        (None, Some(rpm), None) => Speed::Fixed(positive("rpm", rpm)? / 60.0),
        (None, None, Some(t)) => Speed::Topic(topic("speed_topic", &t)?),
        (None, None, None) => bail!("no shaft speed (expected speed_rad_s = W, rpm = R, or speed_topic = \"TOPIC\": the blocks carry none)"),
        _ => bail!("more than one of speed_rad_s, rpm and speed_topic (expected one)"),
    };
    let method = match (r.library, r.bearing) {
        (Some(lib), None) => {
            let lib = resolve(dir, &lib);
            let idx = match libraries.iter().position(|l| l == &lib) {
                Some(i) => i,
                None => {
                    libraries.push(lib);
                    libraries.len() - 1
                }
            };
            let freq_hz = positive(
                "freq_hz",
                r.freq_hz.ok_or_else(|| {
                    anyhow!(
                        "freq_hz is missing (expected the excitation frequency, Hz, with library)"
                    )
                })?,
            )?;
            let force_n = positive(
                "force_n",
                r.force_n
                    .ok_or_else(|| anyhow!("force_n is missing (expected the excitation amplitude F0, N, with library)"))?,
            )?;
            let quantity = r
                .quantity
                .map(|q| q.parse::<Quantity>().map_err(|e| anyhow!("quantity: {e}")))
                .transpose()?;
            Method::Library {
                library: idx,
                freq_hz,
                force_n,
                quantity,
            }
        }
        (None, Some(b)) => {
            let Some(entry) = catalogue::lookup(&b) else {
                bail!(
                    "bearing = '{b}' (expected one of the catalogue: {})",
                    catalogue::names()
                );
            };
            for (k, v) in [
                ("freq_hz", r.freq_hz.is_some()),
                ("force_n", r.force_n.is_some()),
                ("quantity", r.quantity.is_some()),
            ] {
                if v {
                    bail!("{k} is for library sensors (expected it only with library = \"...\")");
                }
            }
            Method::Bearing {
                name: entry.name.to_string(),
            }
        }
        (None, None) => {
            bail!("no diagnosis (expected library = \"LIB.jsonl\" or bearing = \"NAME\")")
        }
        (Some(_), Some(_)) => bail!("both library and bearing (expected one)"),
    };
    let window_s = r.window_s.map(|v| positive("window_s", v)).transpose()?;
    let hop_s = r.hop_s.map(|v| positive("hop_s", v)).transpose()?;
    Ok(SensorConfig {
        name: r.name,
        key: key.to_string(),
        input_topic,
        output_topic,
        format,
        sample_rate_hz,
        method,
        speed,
        window_s,
        hop_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<ServiceConfig> {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("plant.toml");
        std::fs::write(&p, text).unwrap();
        std::fs::write(dir.path().join("pw"), "secret\n").unwrap();
        load(&p)
    }

    const SENSOR: &str = r#"
[[sensor]]
name = "axis-x"
input_topic = "plant/x/vibration"
output_topic = "plant/x/diagnosis"
bearing = "skf-6205"
rpm = 1797
"#;

    fn with_broker(broker: &str, rest: &str) -> String {
        format!("[broker]\n{broker}\n{rest}")
    }

    #[test]
    fn the_issue_s_example_parses() {
        let c = parse(&with_broker(
            "url = \"mqtt://127.0.0.1:1883\"\nclient_id = \"feeddiag-line3\"\nusername = \"feeddiag\"\npassword_file = \"pw\"",
            SENSOR,
        ))
        .unwrap();
        assert_eq!((c.broker.host.as_str(), c.broker.port), ("127.0.0.1", 1883));
        assert_eq!(c.broker.password.as_deref(), Some("secret"));
        assert_eq!(c.status_topic(), "feeddiag/feeddiag-line3/status");
        assert_eq!(c.sensors[0].speed, Speed::Fixed(1797.0 / 60.0));
    }

    #[test]
    fn refusals_name_the_key() {
        let b = "url = \"mqtt://h\"\nclient_id = \"c\"";
        for (text, want) in [
            (
                with_broker(&format!("{b}\npassword = \"x\""), SENSOR),
                "broker.password",
            ),
            (with_broker(&format!("{b}\nbogus = 1"), SENSOR), "bogus"),
            (
                with_broker("url = \"http://h\"\nclient_id = \"c\"", SENSOR),
                "broker.url",
            ),
            (
                with_broker(b, &SENSOR.replace("rpm = 1797", "")),
                "no shaft speed",
            ),
            (
                with_broker(b, &SENSOR.replace("rpm = 1797", "rpm = -3")),
                "rpm = -3",
            ),
            (
                with_broker(b, &SENSOR.replace("skf-6205", "nope")),
                "bearing = 'nope'",
            ),
            (with_broker(b, &format!("{SENSOR}{SENSOR}")), "name"),
            (
                with_broker(b, &SENSOR.replace("plant/x/vibration", "plant/+/vibration")),
                "wildcards",
            ),
            (
                with_broker(b, &format!("{SENSOR}speed_hz = 3\n")),
                "speed_hz",
            ),
            (
                with_broker(b, &format!("{SENSOR}format = \"f32le\"\n")),
                "sample_rate_hz",
            ),
            (
                with_broker(b, &format!("{SENSOR}freq_hz = 120\n")),
                "freq_hz is for library",
            ),
            (
                with_broker(&format!("{b}\nca_file = \"ca.pem\""), SENSOR),
                "broker.ca_file is for TLS",
            ),
            (with_broker(b, ""), "no [[sensor]]"),
        ] {
            let e = format!("{:#}", parse(&text).unwrap_err());
            assert!(e.contains(want), "{want:?} not in {e}");
            assert!(e.contains("plant.toml"), "{e}");
        }
    }

    #[test]
    fn urls() {
        assert_eq!(
            parse_url("mqtts://broker.plant").unwrap(),
            ("broker.plant".into(), 8883, true)
        );
        assert_eq!(
            parse_url("mqtt://[::1]:1999").unwrap(),
            ("::1".into(), 1999, false)
        );
        assert!(parse_url("mqtt://h:0").is_err());
        assert!(parse_url("mqtt://u@h").is_err());
    }
}
