//! The MQTT session: one MQTT 5 client (`rumqttc`), its connection thread, and the routing
//! of incoming messages to the sensors' queues.
//!
//! # Session
//! `clean_start = false` with a session expiry (`broker.session_expiry_s`, a week by
//! default): the broker keeps the subscriptions and queues the QoS 1 blocks published
//! while the service is away (stopped, restarting, or the broker itself restarting with
//! `persistence true`); they are delivered when it reconnects. Output is QoS 1 too; what
//! the broker had not acknowledged when the connection dropped is sent again on
//! reconnection (the client keeps it), and what the sensors publish meanwhile waits in
//! the client's request queue. Reconnection backs off from 0.1 s, doubling, to
//! `broker.reconnect_max_s`.
//!
//! # Acknowledgements
//! Manual: a block is acknowledged (PUBACK, in arrival order) once it is in its sensor's
//! queue — or counted as dropped there — so a block that arrives after shutdown began
//! is *not* acknowledged, and the broker delivers it again to the next run.
//!
//! # Size limit
//! `service.max_payload_bytes` (plus room for the topic and header) is announced to the
//! broker as the client's Maximum Packet Size (MQTT 5, §3.1.2.11.4): the broker must not
//! send a larger packet, and discards it as if delivered — mosquitto logs `Dropping too
//! large outgoing PUBLISH for <client_id> (N bytes)` — so an oversized payload is refused
//! before a byte of it is read, and cannot wedge the session. (The client enforces the
//! same limit on what it reads; under MQTT 3.1.1, which has no such property, a client
//! limit alone would drop the connection on the packet, and the broker would send it
//! again at every reconnection.)

use std::collections::{HashMap, VecDeque};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{anyhow, Context, Result};
use rumqttc::v5::mqttbytes::v5::{
    ConnectReturnCode, Filter, LastWill, Packet, Publish, RetainForwardRule, SubscribeReasonCode,
};
use rumqttc::v5::mqttbytes::QoS;
use rumqttc::v5::{Client, Connection, ConnectionError, Event, MqttOptions, StateError};
use rumqttc::{Outgoing, TlsConfiguration, Transport};
use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, PrivateKeyDer};

use super::config::{BrokerConfig, ServiceConfig};
use super::payload;
use super::sensor::{Input, Outbox, SpeedCell};
use super::status::{last_will, SensorStats, Stats};

/// Requests (publishes, acknowledgements) the client queues before a publisher waits.
pub const REQUEST_QUEUE: usize = 4096;
/// QoS 1 messages the broker may have in flight to the service (MQTT 5 Receive Maximum).
const RECEIVE_MAXIMUM: u16 = 1024;
/// Room for the fixed header, topic and properties of a packet around its payload.
const PACKET_OVERHEAD: u32 = 64 << 10;

fn tls_config(b: &BrokerConfig) -> Result<rustls::ClientConfig> {
    // The ring provider: classical key exchange (X25519, P-256, P-384), which every
    // broker speaks, built without a C toolchain beyond ring's own. rustls 0.23.48 marks
    // it deprecated for lacking post-quantum key exchange; its aws-lc-rs provider has
    // that, at the cost of building aws-lc (C) on every clean machine.
    #[allow(deprecated)]
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let mut roots = rustls::RootCertStore::empty();
    match &b.ca_file {
        Some(p) => {
            let shown = || format!("broker.ca_file '{}'", p.display());
            let certs = CertificateDer::pem_file_iter(p)
                .map_err(|e| anyhow!("{}: {e}", shown()))?
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| anyhow!("{}: {e} (expected PEM certificates)", shown()))?;
            if certs.is_empty() {
                anyhow::bail!("{}: no certificate in it (expected the PEM certificate of the CA that signed the broker's)", shown());
            }
            for c in certs {
                roots.add(c).map_err(|e| anyhow!("{}: {e}", shown()))?;
            }
        }
        None => {
            let found = rustls_native_certs::load_native_certs();
            for c in found.certs {
                let _ = roots.add(c);
            }
            if roots.is_empty() {
                anyhow::bail!("broker.url = '{}': no system CA certificates found (expected broker.ca_file = \"CA.pem\")", b.url);
            }
        }
    }
    let builder = rustls::ClientConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .context("TLS set-up")?
        .with_root_certificates(roots);
    Ok(match &b.client_auth {
        Some((cert, key)) => {
            let certs = CertificateDer::pem_file_iter(cert)
                .and_then(|it| it.collect::<Result<Vec<_>, _>>())
                .map_err(|e| anyhow!("broker.client_cert '{}': {e}", cert.display()))?;
            if certs.is_empty() {
                anyhow::bail!(
                    "broker.client_cert '{}': no certificate in it (expected PEM)",
                    cert.display()
                );
            }
            let k = PrivateKeyDer::from_pem_file(key).map_err(|e| {
                anyhow!(
                    "broker.client_key '{}': {e} (expected a PEM private key)",
                    key.display()
                )
            })?;
            builder
                .with_client_auth_cert(certs, k)
                .map_err(|e| anyhow!("broker.client_cert/client_key: {e}"))?
        }
        None => builder.with_no_client_auth(),
    })
}

/// The client's options from the configuration.
///
/// # Errors
/// Unreadable or malformed certificates or key (naming the key).
pub fn options(cfg: &ServiceConfig) -> Result<MqttOptions> {
    let b = &cfg.broker;
    let mut o = MqttOptions::new(b.client_id.clone(), b.host.clone(), b.port);
    o.set_clean_start(false)
        .set_session_expiry_interval(Some(b.session_expiry_s))
        .set_keep_alive(b.keep_alive)
        .set_manual_acks(true)
        .set_receive_maximum(Some(RECEIVE_MAXIMUM))
        .set_max_packet_size(Some(cfg.max_payload_bytes.saturating_add(PACKET_OVERHEAD)))
        .set_connection_timeout(10)
        .set_last_will(LastWill::new(
            cfg.status_topic(),
            serde_json::to_vec(&last_will(&b.client_id)).unwrap_or_default(),
            QoS::AtLeastOnce,
            true,
            None,
        ));
    // Window documents are small and latency matters: no Nagle delay (which, against
    // the peer's delayed acknowledgements, holds a small write for ~40 ms).
    let mut net = rumqttc::NetworkOptions::new();
    net.set_tcp_nodelay(true);
    o.set_network_options(net);
    if let (Some(u), Some(p)) = (&b.username, &b.password) {
        o.set_credentials(u.clone(), p.clone());
    } else if let Some(u) = &b.username {
        o.set_credentials(u.clone(), String::new());
    }
    if b.tls {
        o.set_transport(Transport::Tls(TlsConfiguration::Rustls(Arc::new(
            tls_config(b)?,
        ))));
    }
    Ok(o)
}

/// Publishes through the client, counting what it asks the broker to acknowledge.
pub struct MqttOutbox {
    client: Client,
    /// QoS 1 messages handed to the client.
    pub requested: AtomicU64,
}

impl MqttOutbox {
    /// An outbox over `client`.
    pub fn new(client: Client) -> Self {
        MqttOutbox {
            client,
            requested: AtomicU64::new(0),
        }
    }
}

impl Outbox for MqttOutbox {
    fn publish(&self, topic: &str, retain: bool, payload: Vec<u8>) {
        // Blocks while the client's request queue is full (the broker away): the
        // sensor then stops taking blocks, and its queue fills.
        if self
            .client
            .publish(topic, QoS::AtLeastOnce, retain, payload)
            .is_ok()
        {
            self.requested.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// What a topic carries.
#[derive(Debug, Clone, Copy)]
pub enum Route {
    /// Blocks of sensor `i`.
    Blocks(usize),
    /// The shaft speed of sensor `i`.
    Speed(usize),
}

/// State shared by the connection thread and the rest of the service.
#[derive(Debug, Default)]
pub struct Shared {
    /// Shutdown began: blocks arriving now are neither routed nor acknowledged.
    pub stop: AtomicBool,
    /// Connected now.
    pub connected: AtomicBool,
    /// Publish acknowledgements received.
    pub acked: AtomicU64,
    /// A status message is due (just connected).
    pub status_due: AtomicBool,
    /// Why the service cannot run (a refused login or certificate at the first
    /// connection).
    pub fatal: Mutex<Option<String>>,
    /// The connection thread has ended.
    pub ended: AtomicBool,
}

/// The connection thread's routing table and the sensors' queues.
pub struct Router {
    /// Topic → what it carries.
    pub topics: HashMap<String, Route>,
    /// Each sensor's queue (taken away at shutdown, which ends the sensor's thread once
    /// its queue is empty).
    pub queues: Arc<Mutex<Vec<Option<SyncSender<Input>>>>>,
    /// Each sensor's latest speed.
    pub speeds: Vec<Arc<SpeedCell>>,
    /// Each sensor's input topic (for refusals of its speed topic).
    pub max_payload: usize,
    /// Topic of service-level refusals.
    pub errors_topic: String,
    /// The broker, for messages.
    pub url: String,
    /// User name, for messages.
    pub username: Option<String>,
    /// Password file, for messages.
    pub password_file: Option<String>,
    /// CA file, for messages.
    pub ca_file: Option<String>,
    /// Longest backoff.
    pub reconnect_max: Duration,
}

fn is_auth(code: &ConnectReturnCode) -> bool {
    matches!(
        code,
        ConnectReturnCode::BadUserNamePassword
            | ConnectReturnCode::NotAuthorized
            | ConnectReturnCode::BadAuthenticationMethod
            | ConnectReturnCode::Banned
            | ConnectReturnCode::ClientIdentifierNotValid
            | ConnectReturnCode::BadClientId
    )
}

/// Why a failed first connection means the service cannot run (`None`: try again).
fn fatal_reason(e: &ConnectionError, r: &Router) -> Option<String> {
    match e {
        ConnectionError::ConnectionRefused(code) if is_auth(code) => Some(format!(
            "the broker at {} refused the connection ({code:?}): check broker.username ({}) and broker.password_file ({}), and the broker's ACL for broker.client_id",
            r.url,
            r.username.as_deref().unwrap_or("none"),
            r.password_file.as_deref().unwrap_or("none"),
        )),
        ConnectionError::Tls(t) => Some(format!(
            "TLS with the broker at {} failed: {t} (broker.ca_file {} must hold the CA that signed the broker's certificate, for the host in broker.url)",
            r.url,
            r.ca_file.as_deref().unwrap_or("unset: the system's CAs"),
        )),
        ConnectionError::Io(io) if io.kind() == std::io::ErrorKind::InvalidData => Some(format!(
            "TLS with the broker at {} failed: {io} (broker.ca_file {} must hold the CA that signed the broker's certificate, for the host in broker.url)",
            r.url,
            r.ca_file.as_deref().unwrap_or("unset: the system's CAs"),
        )),
        _ => None,
    }
}

fn log(msg: &str) {
    eprintln!("feeddiag serve: {msg}");
}

/// Run the connection until the client disconnects (or the first connection is refused
/// for good): route messages, acknowledge them, resubscribe on every connection.
pub fn run_connection(
    mut conn: Connection,
    client: Client,
    router: Router,
    stats: Arc<Stats>,
    shared: Arc<Shared>,
) {
    let filters: Vec<Filter> = {
        let mut t: Vec<&String> = router.topics.keys().collect();
        t.sort();
        t.into_iter()
            .map(|topic| {
                let mut f = Filter::new(topic.clone(), QoS::AtLeastOnce);
                // Retained messages only for a new subscription (a speed topic's latest
                // value), not again at every reconnection.
                f.retain_forward_rule = RetainForwardRule::OnNewSubscribe;
                f
            })
            .collect()
    };
    let mut acks: VecDeque<Publish> = VecDeque::new();
    let mut backoff = Duration::from_millis(100);
    let mut ever_connected = false;
    let mut last_error: Option<String> = None;
    let mut unknown_logged: HashMap<String, u64> = HashMap::new();
    loop {
        // Acknowledgements first, in arrival order, as room allows.
        while let Some(p) = acks.front() {
            if client.try_ack(p).is_err() {
                break;
            }
            acks.pop_front();
        }
        let ev = match conn.recv() {
            Ok(ev) => ev,
            Err(_) => break, // every client handle dropped
        };
        match ev {
            Ok(Event::Incoming(Packet::ConnAck(ca))) => {
                let n = stats.connections.fetch_add(1, Ordering::Relaxed) + 1;
                shared.connected.store(true, Ordering::Relaxed);
                shared.status_due.store(true, Ordering::Relaxed);
                backoff = Duration::from_millis(100);
                last_error = None;
                if !ca.session_present && ever_connected {
                    stats.sessions_lost.fetch_add(1, Ordering::Relaxed);
                    log(&format!("connected to {} (connection {n}), but the broker had lost the session: blocks queued for the service while it was away, and output it had not acknowledged, are lost (run the broker with persistence true)", router.url));
                } else {
                    log(&format!(
                        "connected to {} (connection {n}, session {})",
                        router.url,
                        if ca.session_present { "resumed" } else { "new" }
                    ));
                }
                ever_connected = true;
                if let Err(e) = client.try_subscribe_many(filters.clone()) {
                    log(&format!("cannot subscribe: {e}"));
                }
            }
            Ok(Event::Incoming(Packet::SubAck(s))) => {
                for (f, code) in filters.iter().zip(&s.return_codes) {
                    if !matches!(code, SubscribeReasonCode::Success(_)) {
                        log(&format!(
                            "the broker refused the subscription to '{}' ({code:?}): nothing arrives on it (check the broker's ACL for broker.username)",
                            f.path
                        ));
                        if let Some(Route::Blocks(i) | Route::Speed(i)) = router.topics.get(&f.path)
                        {
                            stats.sensor(*i).warn(format!(
                                "subscription to '{}' refused by the broker ({code:?})",
                                f.path
                            ));
                        }
                    }
                }
            }
            Ok(Event::Incoming(Packet::Publish(p))) => {
                if shared.stop.load(Ordering::Relaxed) {
                    // Not acknowledged: the broker sends it again to the next run.
                    continue;
                }
                route(&router, &client, &stats, &p, &mut unknown_logged);
                acks.push_back(p);
            }
            Ok(Event::Incoming(Packet::PubAck(_))) => {
                shared.acked.fetch_add(1, Ordering::Relaxed);
            }
            Ok(Event::Incoming(Packet::Disconnect(d))) => {
                log(&format!(
                    "the broker disconnected the service ({:?})",
                    d.reason_code
                ));
            }
            Ok(Event::Outgoing(Outgoing::Disconnect)) => break,
            Ok(_) => {}
            Err(e) => {
                shared.connected.store(false, Ordering::Relaxed);
                // Acknowledgements of the lost connection are void: the broker sends
                // those messages again (they are deduplicated).
                acks.clear();
                if !ever_connected {
                    if let Some(why) = fatal_reason(&e, &router) {
                        *shared.fatal.lock().unwrap_or_else(|p| p.into_inner()) = Some(why);
                        break;
                    }
                }
                if shared.stop.load(Ordering::Relaxed)
                    && matches!(
                        e,
                        ConnectionError::MqttState(StateError::ConnectionAborted)
                            | ConnectionError::Io(_)
                    )
                    && shared.ended.load(Ordering::Relaxed)
                {
                    break;
                }
                let msg = e.to_string();
                if last_error.as_deref() != Some(msg.as_str()) {
                    log(&format!(
                        "connection to {}: {msg}; reconnecting (backoff up to {} s)",
                        router.url,
                        router.reconnect_max.as_secs_f64()
                    ));
                    last_error = Some(msg);
                }
                std::thread::sleep(backoff);
                backoff = (backoff * 2).min(router.reconnect_max);
            }
        }
    }
    shared.connected.store(false, Ordering::Relaxed);
    shared.ended.store(true, Ordering::Relaxed);
}

fn route(
    router: &Router,
    client: &Client,
    stats: &Stats,
    p: &Publish,
    unknown_logged: &mut HashMap<String, u64>,
) {
    let topic = String::from_utf8_lossy(&p.topic).into_owned();
    let arrived = Instant::now();
    let Some(&r) = router.topics.get(&topic) else {
        // A subscription this configuration does not make (left in the persistent
        // session by an earlier configuration): refused, and the subscription removed.
        stats.unknown_topic.fetch_add(1, Ordering::Relaxed);
        let seen = unknown_logged.entry(topic.clone()).or_insert(0);
        *seen += 1;
        if *seen == 1 {
            log(&format!("a message on '{topic}', a topic no sensor of the configuration names: refused, and the subscription to it (left by an earlier configuration) removed"));
            let _ = client.try_unsubscribe(topic.clone());
        }
        let doc = serde_json::json!({
            "type": "error",
            "topic": topic,
            "time_s": super::status::unix_now_s(),
            "reason": "no sensor of the configuration names this topic (a subscription left in the persistent session by an earlier configuration); unsubscribed",
            "payload_bytes": p.payload.len(),
        });
        let _ = client.try_publish(
            router.errors_topic.clone(),
            QoS::AtLeastOnce,
            false,
            serde_json::to_vec(&doc).unwrap_or_default(),
        );
        return;
    };
    let (Route::Blocks(i) | Route::Speed(i)) = r;
    let st = stats.sensor(i);
    SensorStats::bump(&st.messages);
    let queues = router.queues.lock().unwrap_or_else(|e| e.into_inner());
    let Some(q) = queues.get(i).and_then(Option::as_ref) else {
        return;
    };
    let send = |input: Input| match q.try_send(input) {
        Ok(()) => {
            st.queued.fetch_add(1, Ordering::Relaxed);
            true
        }
        Err(TrySendError::Full(_)) => {
            SensorStats::bump(&st.drops);
            false
        }
        Err(TrySendError::Disconnected(_)) => false,
    };
    if p.payload.len() > router.max_payload {
        // Only if the broker ignored the Maximum Packet Size.
        stats.oversized.fetch_add(1, Ordering::Relaxed);
        send(Input::Refused {
            topic,
            reason: format!(
                "{} bytes (expected at most service.max_payload_bytes = {})",
                p.payload.len(),
                router.max_payload
            ),
            bytes: p.payload.len(),
        });
        return;
    }
    match r {
        Route::Blocks(_) => {
            let after_drop = st.drop_pending.swap(false, Ordering::Relaxed);
            let ok = send(Input::Block {
                payload: p.payload.to_vec(),
                dup: p.dup,
                arrived,
                after_drop,
            });
            if !ok {
                st.drop_pending.store(true, Ordering::Relaxed);
            }
        }
        Route::Speed(_) => match payload::decode_speed(&p.payload) {
            Ok(w) => router.speeds[i].set(w),
            Err(reason) => {
                send(Input::Refused {
                    topic,
                    reason,
                    bytes: p.payload.len(),
                });
            }
        },
    }
}

/// A path for messages.
pub fn shown(p: &Option<std::path::PathBuf>) -> Option<String> {
    p.as_deref().map(Path::display).map(|d| format!("'{d}'"))
}
