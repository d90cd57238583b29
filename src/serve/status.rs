//! The service's counters and its status document (retained on
//! `feeddiag/<client_id>/status`): `online`/`offline`, and per sensor the messages,
//! windows, gaps, rejects, drops and duplicates so far, the queue, and the delay from a
//! window's last sample (the arrival of the block that completed it) to the hand-over of
//! its document to the MQTT client.
//!
//! Counters are atomics written by the network thread and the sensor's thread, read by
//! the status publisher: nothing here blocks a sample.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use serde_json::{json, Value};

/// Delays kept for the percentiles (the latest ones).
const DELAYS_KEPT: usize = 4096;
/// Warnings kept per sensor (the latest ones).
const WARNINGS_KEPT: usize = 8;

/// One sensor's counters.
#[derive(Debug, Default)]
pub struct SensorStats {
    /// Messages received on its topics (blocks and speeds), refused or not.
    pub messages: AtomicU64,
    /// Samples pushed into the diagnosis.
    pub samples: AtomicU64,
    /// Blocks pushed into the diagnosis.
    pub blocks: AtomicU64,
    /// Windows published.
    pub windows: AtomicU64,
    /// Gaps in the blocks' times (each restarts the window).
    pub gaps: AtomicU64,
    /// Payloads refused (malformed, wrong rate or units, non-finite samples).
    pub rejects: AtomicU64,
    /// Blocks dropped because the sensor's queue was full.
    pub drops: AtomicU64,
    /// Blocks received again (a redelivery) and not pushed a second time.
    pub duplicates: AtomicU64,
    /// Samples dropped by window restarts (gaps, speed changes).
    pub samples_dropped: AtomicU64,
    /// Blocks in the queue now.
    pub queued: AtomicUsize,
    /// Blocks that arrived before the diagnosis could start (no speed yet).
    pub waiting: AtomicU64,
    /// A block was dropped and the next one queued must say so.
    pub drop_pending: AtomicBool,
    delays: Mutex<Delays>,
    warnings: Mutex<Vec<String>>,
}

#[derive(Debug, Default)]
struct Delays {
    ring: Vec<f64>,
    next: usize,
    max: f64,
}

impl SensorStats {
    /// Count one more of `c`.
    pub fn bump(c: &AtomicU64) {
        c.fetch_add(1, Ordering::Relaxed);
    }

    /// Record a window's delay.
    pub fn delay(&self, d: Duration) {
        let s = d.as_secs_f64();
        let mut g = self.delays.lock().unwrap_or_else(|p| p.into_inner());
        if g.ring.len() < DELAYS_KEPT {
            g.ring.push(s);
        } else {
            let i = g.next;
            g.ring[i] = s;
        }
        g.next = (g.next + 1) % DELAYS_KEPT;
        g.max = g.max.max(s);
    }

    /// Keep a warning (the latest few).
    pub fn warn(&self, w: String) {
        let mut g = self.warnings.lock().unwrap_or_else(|p| p.into_inner());
        if g.len() == WARNINGS_KEPT {
            g.remove(0);
        }
        g.push(w);
    }

    fn doc(&self, queue_limit: usize) -> Value {
        let get = |c: &AtomicU64| c.load(Ordering::Relaxed);
        let delays = {
            let g = self.delays.lock().unwrap_or_else(|p| p.into_inner());
            let mut v = g.ring.clone();
            v.sort_by(f64::total_cmp);
            let q = |p: f64| -> Option<f64> {
                if v.is_empty() {
                    return None;
                }
                let i = ((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
                Some(v[i] * 1e3)
            };
            json!({"windows": v.len(), "p50_ms": q(0.5), "p99_ms": q(0.99), "max_ms": if v.is_empty() { None } else { Some(g.max * 1e3) }})
        };
        let warnings = self
            .warnings
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone();
        json!({
            "messages": get(&self.messages),
            "samples": get(&self.samples),
            "blocks": get(&self.blocks),
            "windows": get(&self.windows),
            "gaps": get(&self.gaps),
            "rejects": get(&self.rejects),
            "drops": get(&self.drops),
            "duplicates": get(&self.duplicates),
            "samples_dropped": get(&self.samples_dropped),
            "waiting_for_speed": get(&self.waiting),
            "queued": self.queued.load(Ordering::Relaxed),
            "queue_limit": queue_limit,
            "delay": delays,
            "warnings": warnings,
        })
    }
}

/// The service's counters.
#[derive(Debug)]
pub struct Stats {
    /// Per sensor, in configuration order, with its name.
    pub sensors: Vec<(String, SensorStats)>,
    /// Messages on a topic no sensor names.
    pub unknown_topic: AtomicU64,
    /// Connections made (1 after the first).
    pub connections: AtomicU64,
    /// Connections on which the broker had lost the session (messages queued for the
    /// service, and unacknowledged output, may be lost).
    pub sessions_lost: AtomicU64,
    /// Payloads over `max_payload_bytes` that reached the service anyway.
    pub oversized: AtomicU64,
    started: Instant,
    started_unix_s: f64,
    queue_limit: usize,
}

/// Seconds since the Unix epoch.
pub fn unix_now_s() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

impl Stats {
    /// Counters for sensors called `names`.
    pub fn new(names: impl IntoIterator<Item = String>, queue_limit: usize) -> Self {
        Stats {
            sensors: names
                .into_iter()
                .map(|n| (n, SensorStats::default()))
                .collect(),
            unknown_topic: AtomicU64::new(0),
            connections: AtomicU64::new(0),
            sessions_lost: AtomicU64::new(0),
            oversized: AtomicU64::new(0),
            started: Instant::now(),
            started_unix_s: unix_now_s(),
            queue_limit,
        }
    }

    /// Sensor `i`'s counters.
    pub fn sensor(&self, i: usize) -> &SensorStats {
        &self.sensors[i].1
    }

    /// The status document: `state` is `online` or `offline`.
    pub fn doc(&self, state: &str, client_id: &str) -> Value {
        let mut sensors = serde_json::Map::new();
        let mut totals = [0u64; 7];
        for (name, s) in &self.sensors {
            for (t, c) in totals.iter_mut().zip([
                &s.messages,
                &s.windows,
                &s.gaps,
                &s.rejects,
                &s.drops,
                &s.duplicates,
                &s.samples,
            ]) {
                *t += c.load(Ordering::Relaxed);
            }
            sensors.insert(name.clone(), s.doc(self.queue_limit));
        }
        let get = |c: &AtomicU64| c.load(Ordering::Relaxed);
        json!({
            "type": "status",
            "state": state,
            "client_id": client_id,
            "version": env!("CARGO_PKG_VERSION"),
            "time_s": unix_now_s(),
            "started_s": self.started_unix_s,
            "uptime_s": self.started.elapsed().as_secs_f64(),
            "messages": totals[0],
            "windows": totals[1],
            "gaps": totals[2],
            "rejects": totals[3] + get(&self.unknown_topic) + get(&self.oversized),
            "drops": totals[4],
            "duplicates": totals[5],
            "samples": totals[6],
            "unknown_topic": get(&self.unknown_topic),
            "oversized": get(&self.oversized),
            "connections": get(&self.connections),
            "sessions_lost": get(&self.sessions_lost),
            "sensors": Value::Object(sensors),
        })
    }
}

/// The last will: what the broker publishes (retained) if the service vanishes.
pub fn last_will(client_id: &str) -> Value {
    json!({
        "type": "status",
        "state": "offline",
        "client_id": client_id,
        "reason": "connection lost (last will)",
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_and_totals() {
        let s = Stats::new(["a".to_string(), "b".to_string()], 8);
        for ms in 1..=100 {
            s.sensor(0).delay(Duration::from_millis(ms));
        }
        SensorStats::bump(&s.sensor(1).drops);
        SensorStats::bump(&s.sensor(0).drops);
        let d = s.doc("online", "c");
        assert_eq!(d["drops"], 2);
        let a = &d["sensors"]["a"]["delay"];
        assert!((a["p50_ms"].as_f64().unwrap() - 50.0).abs() < 1e-9, "{a}");
        assert!((a["p99_ms"].as_f64().unwrap() - 99.0).abs() < 1e-9, "{a}");
        assert!(d["sensors"]["b"]["delay"]["p99_ms"].is_null());
    }
}
