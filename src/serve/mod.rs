//! `feeddiag serve --config plant.toml`: a long-running monitoring service on MQTT.
//!
//! It subscribes to every sensor's block topic, diagnoses each sensor continuously (its
//! library or bearing, set up as `feeddiag stream` sets it up), and publishes each window's
//! document on the sensor's `output_topic`, the running estimate (retained) on
//! `output_topic/state`, refused payloads on `output_topic/errors`, and the service's
//! status (retained, with a last will) on `feeddiag/<client_id>/status`.
//!
//! One job per module: [`config`] (the file), [`payload`] (what a message holds),
//! [`sensor`] (one sensor's pipeline), [`mqtt`] (the session, routing and
//! acknowledgements), [`archive`] (the MCAP archive), [`status`] (counters and the status
//! document). Threads: one for the MQTT connection, one per sensor (its queue bounded by
//! `service.queue_blocks`), and the main thread (status, signals, shutdown).
//!
//! SIGTERM or SIGINT: blocks arriving from then on are not acknowledged (the broker keeps
//! them for the next run); the blocks already queued are diagnosed and their windows
//! published; the status goes `offline` (retained); the service waits (up to
//! `service.shutdown_timeout_s`) for the broker to acknowledge everything, then
//! disconnects.

pub mod archive;
pub mod config;
pub mod mqtt;
pub mod payload;
pub mod sensor;
pub mod status;

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context, Result};
use rumqttc::v5::mqttbytes::QoS;
use rumqttc::v5::Client;

use config::{Method, ServiceConfig, Speed};
use feeddiag::diagnose::matcher::Matcher;
use feeddiag::library::SignatureLibrary;
use feeddiag::record::{RecordMeta, Units};
use sensor::{session_message, LoadedLibrary, Outbox, Sensor, SpeedCell};

/// Run the monitoring service.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The service's configuration (TOML: [broker], [service], [[sensor]]).
    #[arg(long, value_name = "PLANT.toml")]
    pub config: PathBuf,
    /// Check the configuration (and load its libraries), print a summary, and exit.
    #[arg(long)]
    pub check: bool,
}

fn log(msg: &str) {
    eprintln!("feeddiag serve: {msg}");
}

/// Load every library of the configuration, once each, and prepare its matcher once: every
/// stream of every sensor on it starts from a clone sharing the prepared tables (preparing
/// it per stream cost each sensor its first window's delay when 32 started together).
fn load_libraries(cfg: &ServiceConfig) -> Result<Vec<Arc<LoadedLibrary>>> {
    cfg.libraries
        .iter()
        .map(|p| {
            let who = cfg
                .sensors
                .iter()
                .find(|s| matches!(&s.method, Method::Library { library, .. } if cfg.libraries[*library] == *p))
                .map(|s| s.key.clone())
                .unwrap_or_default();
            let what = || format!("'{}': {who}.library '{}'", cfg.path.display(), p.display());
            let library = SignatureLibrary::load(p).with_context(what)?;
            let matcher = Matcher::new(&library).with_context(what)?;
            Ok(Arc::new(LoadedLibrary { library, matcher }))
        })
        .collect()
}

/// Set each sensor's diagnosis up once at start, on a block of the rate it will get, so
/// that an operating point outside the library, a wrong window or quantity is refused
/// before the service connects.
fn probe(cfg: &ServiceConfig, libs: &[Arc<LoadedLibrary>]) -> Result<()> {
    for s in &cfg.sensors {
        let speed = match s.speed {
            Speed::Fixed(hz) => hz,
            // Its speed comes later; check the rest at the library's own grid.
            Speed::Topic(_) => continue,
        };
        let lib = match &s.method {
            Method::Library { library, .. } => Some(&libs[*library]),
            Method::Bearing { .. } => None,
        };
        let rate = s
            .sample_rate_hz
            .or(lib.map(|l| l.library.header().sample_rate_hz))
            .unwrap_or(10_000.0);
        let mut meta = RecordMeta::new(rate, &s.name);
        meta.units = Units::Unknown;
        let shaft_hz = speed;
        let r = match &s.method {
            Method::Library {
                freq_hz,
                force_n,
                quantity,
                ..
            } => {
                let req = feeddiag::diagnose::session::LibraryRequest {
                    shaft_speed_hz: Some(shaft_hz),
                    excitation_hz: Some(*freq_hz),
                    force_n: Some(*force_n),
                    quantity: *quantity,
                    window_s: s.window_s,
                    hop_s: s.hop_s,
                };
                let lib = lib.expect("a library sensor has its library");
                feeddiag::diagnose::session::library_session_with(
                    &lib.library,
                    lib.matcher.clone(),
                    &req,
                    &meta,
                    &s.input_topic,
                )
                .map(drop)
            }
            Method::Bearing { name } => {
                let entry = feeddiag::machine::catalogue::lookup(name)
                    .ok_or_else(|| anyhow!("{}.bearing '{name}'", s.key))?;
                feeddiag::diagnose::session::bearing_session(
                    entry.geometry,
                    Some(shaft_hz),
                    &meta,
                    feeddiag::diagnose::stream::StreamConfig {
                        window_s: s.window_s.unwrap_or(1.0),
                        hop_s: s.hop_s,
                    },
                )
                .map(drop)
            }
        };
        if let Err(e) = r {
            bail!(
                "'{}': {}: {}",
                cfg.path.display(),
                s.key,
                session_message(&e, s)
            );
        }
    }
    Ok(())
}

/// Run `feeddiag serve`.
///
/// # Errors
/// A bad configuration, an unloadable library or certificate, or a refused first
/// connection (wrong password, untrusted certificate): exit status 2.
pub fn run(args: &Args) -> Result<()> {
    let cfg = config::load(&args.config)?;
    let libs = load_libraries(&cfg)?;
    probe(&cfg, &libs)?;
    let options = mqtt::options(&cfg).with_context(|| format!("'{}'", cfg.path.display()))?;
    if args.check {
        println!(
            "{}: {} sensor(s), broker {} (client id {}), status on {}",
            cfg.path.display(),
            cfg.sensors.len(),
            cfg.broker.url,
            cfg.broker.client_id,
            cfg.status_topic()
        );
        for s in &cfg.sensors {
            println!("  {}: {} -> {}", s.name, s.input_topic, s.output_topic);
        }
        return Ok(());
    }
    let term = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, Arc::clone(&term)).context("signal handler")?;
    }

    let stats = Arc::new(status::Stats::new(
        cfg.sensors.iter().map(|s| s.name.clone()),
        cfg.queue_blocks,
    ));
    let (client, connection) = Client::new(options, mqtt::REQUEST_QUEUE);
    let outbox = Arc::new(mqtt::MqttOutbox::new(client.clone()));
    let shared = Arc::new(mqtt::Shared::default());

    let mut queues = Vec::new();
    let mut speeds = Vec::new();
    let mut topics = HashMap::new();
    let mut threads = Vec::new();
    for (i, s) in cfg.sensors.iter().enumerate() {
        let (tx, rx) = mpsc::sync_channel(cfg.queue_blocks);
        queues.push(Some(tx));
        let speed = Arc::new(SpeedCell::default());
        speeds.push(Arc::clone(&speed));
        topics.insert(s.input_topic.clone(), mqtt::Route::Blocks(i));
        if let Speed::Topic(t) = &s.speed {
            topics.insert(t.clone(), mqtt::Route::Speed(i));
        }
        let archive = match &cfg.archive_dir {
            Some(d) => Some(archive::Archive::new(d, &s.name, cfg.archive_max_bytes)?),
            None => None,
        };
        let lib = match &s.method {
            Method::Library { library, .. } => Some(Arc::clone(&libs[*library])),
            Method::Bearing { .. } => None,
        };
        let sensor = Sensor::new(
            s.clone(),
            i,
            Arc::clone(&stats),
            Arc::clone(&outbox) as Arc<dyn Outbox>,
            lib,
            speed,
            archive,
        );
        let t = std::thread::Builder::new()
            .name(format!("sensor-{}", s.name))
            .spawn(move || sensor.run(rx))
            .context("sensor thread")?;
        threads.push(t);
    }
    let queues = Arc::new(Mutex::new(queues));
    let router = mqtt::Router {
        topics,
        queues: Arc::clone(&queues),
        speeds,
        max_payload: cfg.max_payload_bytes as usize,
        errors_topic: cfg.service_errors_topic(),
        url: cfg.broker.url.clone(),
        username: cfg.broker.username.clone(),
        password_file: mqtt::shown(&cfg.broker.password_file),
        ca_file: mqtt::shown(&cfg.broker.ca_file),
        reconnect_max: cfg.broker.reconnect_max,
    };
    let net = {
        let (client, stats, shared) = (client.clone(), Arc::clone(&stats), Arc::clone(&shared));
        std::thread::Builder::new()
            .name("mqtt".into())
            .spawn(move || mqtt::run_connection(connection, client, router, stats, shared))
            .context("connection thread")?
    };
    log(&format!(
        "serving {} sensor(s) on {} as {}",
        cfg.sensors.len(),
        cfg.broker.url,
        cfg.broker.client_id
    ));

    let status_topic = cfg.status_topic();
    let publish_status = |state: &str| {
        let doc = stats.doc(state, &cfg.broker.client_id);
        outbox.publish(
            &status_topic,
            true,
            serde_json::to_vec(&doc).unwrap_or_default(),
        );
    };
    let mut last_status = Instant::now();
    let fatal = loop {
        std::thread::sleep(Duration::from_millis(50));
        if let Some(why) = shared
            .fatal
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .take()
        {
            break Some(why);
        }
        if term.load(Ordering::Relaxed) {
            break None;
        }
        let due = shared.status_due.swap(false, Ordering::Relaxed);
        if due || last_status.elapsed() >= cfg.status_interval {
            if shared.connected.load(Ordering::Relaxed) || due {
                publish_status("online");
            }
            last_status = Instant::now();
        }
    };
    if let Some(why) = fatal {
        bail!("{why}");
    }

    // Shutdown: stop taking blocks, finish the ones queued, publish, disconnect.
    log("stopping: diagnosing the blocks in hand");
    shared.stop.store(true, Ordering::Relaxed);
    let deadline = Instant::now() + cfg.shutdown_timeout;
    queues
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .iter_mut()
        .for_each(|q| *q = None);
    for t in threads {
        while !t.is_finished() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
        }
        if t.is_finished() {
            let _ = t.join();
        }
    }
    publish_status("offline");
    let requested = || outbox.requested.load(Ordering::Relaxed);
    while shared.acked.load(Ordering::Relaxed) < requested() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let unacked = requested().saturating_sub(shared.acked.load(Ordering::Relaxed));
    let _ = client.disconnect();
    let end = Instant::now() + Duration::from_secs(2);
    while !net.is_finished() && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(20));
    }
    if unacked > 0 {
        bail!(
            "stopped with {unacked} message(s) not acknowledged by the broker within service.shutdown_timeout_s = {} s (broker unreachable?)",
            cfg.shutdown_timeout.as_secs_f64()
        );
    }
    log("stopped cleanly");
    let _ = QoS::AtLeastOnce;
    Ok(())
}
