//! `feeddiag serve` against a real broker (Debian's mosquitto, started by the tests on a
//! free loopback port): the shipped example replayed gives `stream`'s window documents
//! byte for byte; a broker restart mid-replay loses no window and duplicates none; wrong
//! password, wrong CA, unknown topic, malformed and oversized payloads are refused with a
//! message while the other sensors are served; gaps, redeliveries, drops, SIGTERM, and the
//! archive.

#[path = "common/broker.rs"]
mod broker;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use broker::{
    vibration_messages, write, Broker, BrokerOptions, Collector, Msg, Publisher, Service,
};
use feeddiag::record::{Record, RecordMeta, Units};

const LIB: &str = "signatures/liu2023/library.jsonl";
const EXAMPLE: &str = "signatures/liu2023/examples/half-sine_4.3mm.mcap";
const LONG: Duration = Duration::from_secs(120);

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The window lines of `feeddiag stream ARGS < file` (bytes, without the newline).
fn stream_windows(file: &Path, args: &[&str]) -> Vec<Vec<u8>> {
    let out = Command::new(env!("CARGO_BIN_EXE_feeddiag"))
        .arg("stream")
        .args(args)
        .args(["--format", "mcap"])
        .stdin(std::fs::File::open(file).unwrap())
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
        .split(|&b| b == b'\n')
        .filter(|l| l.starts_with(br#"{"#) && l.windows(15).any(|w| w == br#""type":"window""#))
        .map(<[u8]>::to_vec)
        .collect()
}

/// A 10 kHz acceleration record: a 157 Hz tone, impacts every 9.3 ms, seeded noise.
fn synthetic(seconds: f64, seed: u64) -> Record {
    let fs = 10_000.0;
    let n = (seconds * fs) as usize;
    let mut s = seed;
    let x: Vec<f64> = (0..n)
        .map(|i| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let t = i as f64 / fs;
            let noise = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            let phase = (t / 0.0093).fract();
            (2.0 * std::f64::consts::PI * 157.0 * t).sin() + 3.0 * (-phase * 400.0).exp() + noise
        })
        .collect();
    let mut meta = RecordMeta::new(fs, "y");
    meta.units = Units::MetrePerSecondSquared;
    meta.start_time_s = 1_700_000_000.0;
    Record::new(x, meta)
}

fn write_mcap(path: &Path, r: &Record) {
    let mut f = std::fs::File::create(path).unwrap();
    feeddiag::io::mcap_write::write_mcap(&mut f, r).unwrap();
}

fn config(broker_url: &str, client_id: &str, service: &str, sensors: &str) -> String {
    config_with(broker_url, client_id, "", service, sensors)
}

fn config_with(url: &str, client_id: &str, broker: &str, service: &str, sensors: &str) -> String {
    format!("[broker]\nurl = \"{url}\"\nclient_id = \"{client_id}\"\n{broker}\n\n[service]\nstatus_interval_s = 0.5\n{service}\n{sensors}")
}

fn library_sensor(name: &str) -> String {
    format!(
        r#"
[[sensor]]
name = "{name}"
input_topic = "plant/{name}/vibration"
output_topic = "plant/{name}/diagnosis"
format = "json"
library = "{}"
speed_rad_s = 16.0
freq_hz = 120.0
force_n = 50.0
quantity = "displacement"
"#,
        root().join(LIB).display()
    )
}

fn bearing_sensor(name: &str, format: &str) -> String {
    let rate = if format == "f32le" {
        "sample_rate_hz = 10000\n"
    } else {
        ""
    };
    format!(
        r#"
[[sensor]]
name = "{name}"
input_topic = "plant/{name}/vibration"
output_topic = "plant/{name}/diagnosis"
format = "{format}"
{rate}bearing = "skf-6205"
rpm = 1797
"#
    )
}

fn window_payloads(msgs: &[Msg], topic: &str) -> Vec<Vec<u8>> {
    msgs.iter()
        .filter(|m| m.topic == topic)
        .map(|m| m.payload.clone())
        .collect()
}

fn wait_online(c: &Collector, status: &str) {
    c.wait("the service online", LONG, |m| {
        m.iter()
            .any(|m| m.topic == status && m.json()["state"] == "online")
    });
}

fn status_of(
    c: &Collector,
    status: &str,
    pred: impl Fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    c.wait("a status", LONG, |m| {
        m.iter().rev().any(|m| m.topic == status && pred(&m.json()))
    });
    c.on(status)
        .iter()
        .rev()
        .map(Msg::json)
        .find(|d| pred(d))
        .unwrap()
}

#[test]
fn replaying_the_example_gives_the_stream_windows_byte_for_byte() {
    let Some(broker) = Broker::start(BrokerOptions::default()) else {
        return;
    };
    let dir = broker.dir.path();
    let cfg = write(
        dir,
        "plant.toml",
        &config(&broker.url(), "fd-replay", "", &library_sensor("axis-x")),
    );
    let status = "feeddiag/fd-replay/status";
    let c = Collector::new(&broker, "collector", &["plant/#", status]);
    let mut svc = Service::start(&cfg);
    wait_online(&c, status);
    let example = root().join(EXAMPLE);
    let msgs = vibration_messages(&example);
    assert_eq!(msgs.len(), 30);
    let mut p = Publisher::new(&broker, "replayer");
    for (_, data) in &msgs {
        p.publish("plant/axis-x/vibration", data.clone());
    }
    p.flush(LONG);
    let want = stream_windows(&example, &["--library", LIB]);
    assert_eq!(want.len(), 5);
    let out = "plant/axis-x/diagnosis";
    c.wait("5 windows", LONG, |m| {
        m.iter().filter(|m| m.topic == out).count() >= 5
    });
    assert_eq!(
        window_payloads(&c.messages(), out),
        want,
        "{}",
        svc.stderr()
    );
    // The running estimate, retained, after every window.
    let states = c.on("plant/axis-x/diagnosis/state");
    assert_eq!(states.len(), 5);
    let last = states.last().unwrap().json();
    assert_eq!(
        (last["type"].as_str(), last["windows"].as_u64()),
        (Some("summary"), Some(5))
    );
    assert!(
        last["verdict"].is_string() && last["quantities"].is_array(),
        "{last}"
    );
    let s = status_of(&c, status, |d| d["windows"] == 5);
    assert_eq!(s["messages"], 30);
    assert_eq!(
        (
            s["drops"].as_u64(),
            s["rejects"].as_u64(),
            s["gaps"].as_u64()
        ),
        (Some(0), Some(0), Some(0))
    );
    assert!(s["sensors"]["axis-x"]["delay"]["p99_ms"].as_f64().unwrap() >= 0.0);
    // SIGTERM: a clean stop, status offline (retained).
    assert!(svc.terminate().success(), "{}", svc.stderr());
    assert!(c.status(status, "offline").is_some());
    assert!(svc.stderr().contains("stopped cleanly"), "{}", svc.stderr());
    assert!(c.on("plant/axis-x/diagnosis/errors").is_empty());
}

#[test]
fn a_broker_restart_mid_replay_loses_no_window_and_duplicates_none() {
    let Some(mut broker) = Broker::start(BrokerOptions::default()) else {
        return;
    };
    let dir = broker.dir.path().to_path_buf();
    let rec = synthetic(12.0, 0x5eed_0015);
    let file = dir.join("bearing.mcap");
    write_mcap(&file, &rec);
    let sensors = format!("{}{}", library_sensor("lib"), bearing_sensor("brg", "json"));
    let cfg = write(
        &dir,
        "plant.toml",
        &config(&broker.url(), "fd-restart", "", &sensors),
    );
    let status = "feeddiag/fd-restart/status";
    let c = Collector::new(&broker, "collector", &["plant/#", status]);
    let mut svc = Service::start(&cfg);
    wait_online(&c, status);
    let lib_msgs = vibration_messages(&root().join(EXAMPLE));
    let brg_msgs = vibration_messages(&file);
    assert_eq!(brg_msgs.len(), 118);
    let mut p = Publisher::new(&broker, "replayer");
    // Interleave the two sensors' blocks; restart the broker after 40 of them.
    let mut all: Vec<(&str, &Vec<u8>)> = Vec::new();
    for (k, b) in brg_msgs.iter().enumerate() {
        all.push(("plant/brg/vibration", &b.1));
        if let Some(m) = lib_msgs.get(k) {
            all.push(("plant/lib/vibration", &m.1));
        }
    }
    for (k, (topic, data)) in all.iter().enumerate() {
        if k == 40 {
            broker.stop();
            // Published while the broker is down: the replayer keeps them and sends them
            // when it is back.
            std::thread::sleep(Duration::from_millis(1500));
            broker.restart();
        }
        p.publish(topic, (*data).clone());
        std::thread::sleep(Duration::from_millis(15));
    }
    p.flush(LONG);
    let want_lib = stream_windows(&root().join(EXAMPLE), &["--library", LIB]);
    let want_brg = stream_windows(&file, &["--bearing", "skf-6205", "--rpm", "1797"]);
    assert_eq!(want_brg.len(), 23);
    let (lo, bo) = ("plant/lib/diagnosis", "plant/brg/diagnosis");
    c.wait("every window", LONG, |m| {
        let n = |t| {
            let mut seen: Vec<&[u8]> = m
                .iter()
                .filter(|x| x.topic == t)
                .map(|x| &x.payload[..])
                .collect();
            seen.sort();
            seen.dedup();
            seen.len()
        };
        n(lo) >= want_lib.len() && n(bo) >= want_brg.len()
    });
    // Let anything late (a duplicate) arrive.
    std::thread::sleep(Duration::from_secs(1));
    let msgs = c.messages();
    for (topic, want) in [(lo, &want_lib), (bo, &want_brg)] {
        // A copy the broker flags DUP is its redelivery to this test's own subscriber
        // (its acknowledgement was lost in the restart), not the service's output.
        let fresh: Vec<&Msg> = msgs.iter().filter(|m| m.topic == topic && !m.dup).collect();
        let redelivered = msgs.iter().filter(|m| m.topic == topic && m.dup).count();
        let mut by_window: BTreeMap<u64, Vec<&[u8]>> = BTreeMap::new();
        for m in &fresh {
            by_window
                .entry(m.json()["window"].as_u64().unwrap())
                .or_default()
                .push(&m.payload);
        }
        let dups: Vec<_> = by_window
            .iter()
            .filter(|(_, v)| v.len() > 1)
            .map(|(k, _)| *k)
            .collect();
        assert!(
            dups.is_empty(),
            "{topic}: windows {dups:?} published twice; {}",
            svc.stderr()
        );
        let mut got: Vec<Vec<u8>> = fresh.iter().map(|m| m.payload.clone()).collect();
        got.sort_by_key(|p| {
            serde_json::from_slice::<serde_json::Value>(p).unwrap()["window"].as_u64()
        });
        assert_eq!(
            &got,
            want,
            "{topic}: windows differ from stream's ({redelivered} redelivered); {}",
            svc.stderr()
        );
    }
    let s = status_of(&c, status, |d| {
        d["windows"] == (want_lib.len() + want_brg.len()) as u64
    });
    assert_eq!(s["drops"], 0, "{s}");
    assert!(s["connections"].as_u64().unwrap() >= 2, "{s}");
    assert_eq!(s["sessions_lost"], 0, "{s}");
    // Blocks the replayer sent again after the restart (not acknowledged before it) were
    // not pushed twice: every sample once.
    assert_eq!(
        s["samples"].as_u64().unwrap(),
        (rec.samples.len() + 30_000) as u64,
        "{s}"
    );
    assert!(svc.terminate().success(), "{}", svc.stderr());
}

#[test]
fn a_wrong_password_or_ca_is_refused_with_a_message_and_the_right_ones_serve() {
    let login = ("feeddiag".to_string(), "s3cret pass".to_string());
    let Some(broker) = Broker::start(BrokerOptions {
        login: Some(login.clone()),
        tls: true,
    }) else {
        return;
    };
    let dir = broker.dir.path();
    let certs = broker.certs.as_ref().unwrap();
    write(dir, "good.pass", "s3cret pass\n");
    write(dir, "bad.pass", "not it\n");
    let sensor = bearing_sensor("a", "json");
    let run = |name: &str, url: &str, extra: &str| -> (std::process::ExitStatus, String) {
        let cfg = write(
            dir,
            &format!("{name}.toml"),
            &config_with(url, name, extra, "", &sensor),
        );
        let mut svc = Service::start(&cfg);
        let s = svc.wait(LONG);
        (s, svc.stderr())
    };
    // A wrong password: refused at the first connection, exit 2, the message names it.
    let (s, err) = run(
        "wrongpw",
        &broker.url(),
        "username = \"feeddiag\"\npassword_file = \"bad.pass\"",
    );
    assert_eq!(s.code(), Some(2), "{err}");
    assert!(
        err.contains("refused the connection") && err.contains("password_file"),
        "{err}"
    );
    // No password at all for a broker that wants one.
    let (s, err) = run("nopw", &broker.url(), "");
    assert_eq!(s.code(), Some(2), "{err}");
    assert!(err.contains("refused the connection"), "{err}");
    // TLS with a CA that did not sign the broker's certificate.
    let (s, err) = run(
        "wrongca",
        &broker.tls_url(),
        &format!(
            "username = \"feeddiag\"\npassword_file = \"good.pass\"\nca_file = \"{}\"",
            certs.other_ca.display()
        ),
    );
    assert_eq!(s.code(), Some(2), "{err}");
    assert!(err.contains("TLS") && err.contains("ca_file"), "{err}");
    // The right CA and password: it serves, over TLS.
    let status = "feeddiag/tls-ok/status";
    let c = Collector::new(&broker, "collector", &["plant/#", status]);
    let cfg = write(
        dir,
        "tls-ok.toml",
        &format!(
            "[broker]\nurl = \"{}\"\nclient_id = \"tls-ok\"\nusername = \"feeddiag\"\npassword_file = \"good.pass\"\nca_file = \"{}\"\n{sensor}",
            broker.tls_url(),
            certs.ca.display()
        ),
    );
    let mut svc = Service::start(&cfg);
    wait_online(&c, status);
    let rec = synthetic(2.0, 11);
    let file = dir.join("a.mcap");
    write_mcap(&file, &rec);
    let mut p = Publisher::new(&broker, "replayer");
    for (_, d) in vibration_messages(&file) {
        p.publish("plant/a/vibration", d);
    }
    p.flush(LONG);
    let want = stream_windows(&file, &["--bearing", "skf-6205", "--rpm", "1797"]);
    c.wait("the windows over TLS", LONG, |m| {
        m.iter().filter(|m| m.topic == "plant/a/diagnosis").count() >= want.len()
    });
    assert_eq!(window_payloads(&c.messages(), "plant/a/diagnosis"), want);
    assert!(svc.terminate().success(), "{}", svc.stderr());
}

#[test]
fn malformed_oversized_and_unknown_topic_payloads_are_refused_while_the_others_are_served() {
    let Some(broker) = Broker::start(BrokerOptions::default()) else {
        return;
    };
    let dir = broker.dir.path();
    let id = "fd-refuse";
    let status = format!("feeddiag/{id}/status");
    let service = "max_payload_bytes = 65536";
    let c = Collector::new(&broker, "collector", &["plant/#", "feeddiag/#"]);
    // A first configuration with a sensor `gone`, so that the persistent session keeps a
    // subscription the second configuration does not name.
    let first = write(
        dir,
        "first.toml",
        &config(
            &broker.url(),
            id,
            service,
            &format!(
                "{}{}",
                bearing_sensor("a", "json"),
                bearing_sensor("gone", "json")
            ),
        ),
    );
    let mut svc = Service::start(&first);
    wait_online(&c, &status);
    assert!(svc.terminate().success(), "{}", svc.stderr());
    let cfg = write(
        dir,
        "plant.toml",
        &config(
            &broker.url(),
            id,
            service,
            &format!(
                "{}{}",
                bearing_sensor("a", "json"),
                bearing_sensor("b", "f32le")
            ),
        ),
    );
    let before = c.messages().len();
    let mut svc = Service::start(&cfg);
    c.wait("online again", LONG, |m| {
        m[before..]
            .iter()
            .any(|m| m.topic == status && m.json()["state"] == "online")
    });
    let mut p = Publisher::new(&broker, "sender");
    let block = |t: u64, samples: &str| {
        format!(
            r#"{{"timestamp":{{"sec":{t},"nsec":0}},"sample_rate_hz":10000.0,"samples":[{samples}]}}"#
        )
    };
    let bad: Vec<(&str, Vec<u8>, &str)> = vec![
        ("plant/a/vibration", b"{not json".to_vec(), "not JSON"),
        (
            "plant/a/vibration",
            block(5, "1.0,null,2.0").into_bytes(),
            "samples[1] is null",
        ),
        (
            "plant/a/vibration",
            br#"{"samples":[1,2]}"#.to_vec(),
            "no 'timestamp'",
        ),
        ("plant/b/vibration", vec![0u8; 7], "7 bytes"),
        ("plant/b/vibration", f32le(&[1.0, f32::NAN]), "NaN"),
    ];
    for (t, d, _) in &bad {
        p.publish(t, d.clone());
    }
    // Oversized: the broker never sends it (the service announced its maximum packet
    // size), and says so in its log.
    let big = block(6, &vec!["1.5"; 40_000].join(","));
    assert!(big.len() > 65536 + 65536);
    p.publish("plant/a/vibration", big.into_bytes());
    // The left-over subscription.
    p.publish("plant/gone/vibration", block(7, "1.0").into_bytes());
    // Then good data for both sensors: served.
    let rec = synthetic(3.0, 77);
    let file = dir.join("a.mcap");
    write_mcap(&file, &rec);
    for (_, d) in vibration_messages(&file) {
        p.publish("plant/a/vibration", d);
    }
    let x: Vec<f32> = rec.samples.iter().map(|&v| v as f32).collect();
    for chunk in x.chunks(1000) {
        p.publish("plant/b/vibration", f32le(chunk));
    }
    p.flush(LONG);
    let want_a = stream_windows(&file, &["--bearing", "skf-6205", "--rpm", "1797"]);
    assert_eq!(want_a.len(), 5);
    c.wait("the good windows", LONG, |m| {
        m.iter().filter(|m| m.topic == "plant/a/diagnosis").count() >= 5
            && m.iter().filter(|m| m.topic == "plant/b/diagnosis").count() >= 5
    });
    assert_eq!(window_payloads(&c.messages(), "plant/a/diagnosis"), want_a);
    let errors: Vec<serde_json::Value> = c
        .messages()
        .iter()
        .filter(|m| m.topic.ends_with("/errors"))
        .map(Msg::json)
        .collect();
    for (t, _, why) in &bad {
        assert!(
            errors
                .iter()
                .any(|e| e["topic"] == *t && e["reason"].as_str().unwrap().contains(why)),
            "no error for {why:?} on {t}: {errors:?}"
        );
    }
    let unknown: Vec<_> = c.on(&format!("feeddiag/{id}/errors"));
    assert_eq!(unknown.len(), 1, "{unknown:?}");
    assert_eq!(unknown[0].json()["topic"], "plant/gone/vibration");
    let s = status_of(&c, &status, |d| d["windows"] == 10);
    assert_eq!(s["sensors"]["a"]["rejects"], 3, "{s}");
    assert_eq!(s["sensors"]["b"]["rejects"], 2, "{s}");
    assert_eq!(s["unknown_topic"], 1, "{s}");
    assert_eq!(s["drops"], 0, "{s}");
    let log = broker.log();
    assert!(
        log.contains(&format!("Dropping too large outgoing PUBLISH for {id}")),
        "{log}"
    );
    assert!(
        svc.stderr()
            .contains("no sensor of the configuration names")
            || svc.stderr().contains("a topic no sensor"),
        "{}",
        svc.stderr()
    );
    assert!(svc.terminate().success(), "{}", svc.stderr());
}

fn f32le(x: &[f32]) -> Vec<u8> {
    x.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// A JSON block of `x` at 10 kHz starting at sample `index` of a stream that starts at
/// `t0_ns`.
fn json_block(t0_ns: u64, index: u64, x: &[f64]) -> Vec<u8> {
    let t = t0_ns + (index as f64 * 1e9 / 10_000.0).round() as u64;
    serde_json::to_vec(&serde_json::json!({
        "timestamp": {"sec": t / 1_000_000_000, "nsec": t % 1_000_000_000},
        "first_sample_index": index,
        "sample_rate_hz": 10000.0,
        "units": "m/s^2",
        "samples": x,
    }))
    .unwrap()
}

#[test]
fn a_gap_restarts_the_window_and_a_redelivered_block_is_not_pushed_twice() {
    let Some(broker) = Broker::start(BrokerOptions::default()) else {
        return;
    };
    let dir = broker.dir.path();
    let id = "fd-gap";
    let status = format!("feeddiag/{id}/status");
    let archive = dir.join("archive");
    let service = format!(
        "archive_dir = \"{}\"\narchive_max_bytes = 65536",
        archive.display()
    );
    let cfg = write(
        dir,
        "plant.toml",
        &config(&broker.url(), id, &service, &bearing_sensor("a", "json")),
    );
    let c = Collector::new(&broker, "collector", &["plant/#", &status]);
    let mut svc = Service::start(&cfg);
    wait_online(&c, &status);
    let rec = synthetic(6.0, 99);
    let t0 = 1_700_000_000_000_000_000u64;
    let mut p = Publisher::new(&broker, "sender");
    let blocks: Vec<(u64, &[f64])> = rec
        .samples
        .chunks(1000)
        .enumerate()
        .map(|(k, b)| (k as u64 * 1000, b))
        .collect();
    // Blocks 0..24, block 12 sent twice (a redelivery), block 25 lost (a gap of 0.1 s),
    // then 26..60.
    let mut pushed = 0;
    for (k, (i, b)) in blocks.iter().enumerate() {
        if k == 25 {
            continue;
        }
        p.publish("plant/a/vibration", json_block(t0, *i, b));
        pushed += b.len();
        if k == 12 {
            p.publish("plant/a/vibration", json_block(t0, *i, b));
        }
    }
    p.flush(LONG);
    // Before the gap: samples 0..25000 give windows starting every 5000 samples up to
    // 15000 (4 windows); after it, 34000 samples from t = 2.6 s: windows at 2.6, 3.1,
    // ..., 4.6 s (5 windows).
    let out = "plant/a/diagnosis";
    c.wait("9 windows", LONG, |m| {
        m.iter().filter(|m| m.topic == out).count() >= 9
    });
    std::thread::sleep(Duration::from_millis(500));
    let w: Vec<serde_json::Value> = c.on(out).iter().map(Msg::json).collect();
    assert_eq!(w.len(), 9, "{}", svc.stderr());
    let starts: Vec<f64> = w
        .iter()
        .map(|d| d["start_time_s"].as_f64().unwrap() - t0 as f64 / 1e9)
        .collect();
    let want = [0.0, 0.5, 1.0, 1.5, 2.6, 3.1, 3.6, 4.1, 4.6];
    for (g, e) in starts.iter().zip(want) {
        assert!((g - e).abs() < 1e-3, "window starts {starts:?}");
    }
    let idx: Vec<u64> = w.iter().map(|d| d["window"].as_u64().unwrap()).collect();
    assert_eq!(idx, (0..9).collect::<Vec<_>>());
    let s = status_of(&c, &status, |d| d["windows"] == 9);
    let a = &s["sensors"]["a"];
    assert_eq!(
        (a["gaps"].as_u64(), a["duplicates"].as_u64()),
        (Some(1), Some(1)),
        "{s}"
    );
    assert_eq!(a["samples"].as_u64(), Some(pushed as u64), "{s}");
    assert!(a["warnings"].to_string().contains("gap of 0.1"), "{s}");
    assert!(svc.stderr().contains("gap of 0.1"), "{}", svc.stderr());
    // The archive: complete files under their final names, every sample once.
    assert!(svc.terminate().success(), "{}", svc.stderr());
    let files: Vec<PathBuf> = std::fs::read_dir(archive.join("a"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert!(files.len() >= 2, "{files:?}");
    assert!(
        files
            .iter()
            .all(|f| f.extension().is_some_and(|e| e == "mcap")
                && !f.file_name().unwrap().to_string_lossy().starts_with('.')),
        "{files:?}"
    );
    let total: usize = files
        .iter()
        .map(|f| {
            feeddiag::io::mcap::read_mcap_file(f, &Default::default())
                .unwrap()
                .samples
                .len()
        })
        .sum();
    assert_eq!(total, pushed);
}

#[test]
fn a_full_queue_drops_blocks_counted_and_sigterm_leaves_the_rest_to_the_next_run() {
    let Some(broker) = Broker::start(BrokerOptions::default()) else {
        return;
    };
    let dir = broker.dir.path();
    let id = "fd-queue";
    let status = format!("feeddiag/{id}/status");
    let cfg = write(
        dir,
        "plant.toml",
        &config(
            &broker.url(),
            id,
            "queue_blocks = 1",
            &library_sensor("lib"),
        ),
    );
    let c = Collector::new(&broker, "collector", &["plant/#", "feeddiag/#"]);
    let mut svc = Service::start(&cfg);
    wait_online(&c, &status);
    let msgs = vibration_messages(&root().join(EXAMPLE));
    let mut p = Publisher::new(&broker, "sender");
    // As fast as the broker takes them: a library window takes milliseconds, so a queue
    // of one block overflows.
    for (_, d) in &msgs {
        p.publish("plant/lib/vibration", d.clone());
    }
    p.flush(LONG);
    // Every block accounted for: diagnosed, or dropped (counted, reported).
    let s = status_of(&c, &status, |d| {
        let a = &d["sensors"]["lib"];
        let n = |k: &str| a[k].as_u64().unwrap_or(0);
        n("blocks") + n("drops") + n("rejects") + n("duplicates") == 30
    });
    let a = &s["sensors"]["lib"];
    let n = |k: &str| a[k].as_u64().unwrap();
    assert_eq!(n("messages"), 30, "{s}");
    assert!(n("drops") > 0, "no block dropped with a queue of one: {s}");
    // One more block, after the file's end, once the queue is empty: the blocks dropped
    // lie before it, so the stream has a gap by then.
    let x: Vec<f64> = (0..1024).map(|i| 1e-7 * (i as f64 * 0.3).sin()).collect();
    let extra = serde_json::json!({
        "timestamp": {"sec": 3, "nsec": 500_000_000},
        "first_sample_index": 30_000,
        "sample_rate_hz": 10000.0,
        "units": "m",
        "samples": x,
    });
    p.publish("plant/lib/vibration", serde_json::to_vec(&extra).unwrap());
    p.flush(LONG);
    let s = status_of(&c, &status, |d| {
        let a = &d["sensors"]["lib"];
        let n = |k: &str| a[k].as_u64().unwrap_or(0);
        n("blocks") + n("drops") + n("rejects") + n("duplicates") == 31
    });
    assert!(
        s["sensors"]["lib"]["gaps"].as_u64() > Some(0),
        "a dropped block is a gap: {s}"
    );
    assert!(svc.terminate().success(), "{}", svc.stderr());

    // SIGTERM while blocks arrive: what the stopping service does not acknowledge, the
    // broker delivers to the next run: every block diagnosed by one run or the other.
    let cfg2 = write(
        dir,
        "plant2.toml",
        &config(&broker.url(), "fd-term", "", &bearing_sensor("a", "json")),
    );
    let status2 = "feeddiag/fd-term/status";
    let mut svc = Service::start(&cfg2);
    wait_online(&c, status2);
    let rec = synthetic(8.0, 5);
    let file = dir.join("a.mcap");
    write_mcap(&file, &rec);
    let blocks = vibration_messages(&file);
    let mut first_run = None;
    for (k, (_, d)) in blocks.iter().enumerate() {
        if k == blocks.len() / 2 {
            assert!(svc.terminate().success(), "{}", svc.stderr());
            let s = c.status(status2, "offline").expect("offline status");
            first_run = Some(s["samples"].as_u64().unwrap());
        }
        p.publish("plant/a/vibration", d.clone());
        std::thread::sleep(Duration::from_millis(5));
    }
    p.flush(LONG);
    let first = first_run.unwrap();
    let rest = rec.samples.len() as u64 - first;
    assert!(first > 0 && rest > 0, "{first}");
    let before = c.messages().len();
    let mut svc = Service::start(&cfg2);
    // The second run diagnoses exactly the samples the first did not.
    c.wait("the second run to diagnose the rest", LONG, |m| {
        m[before..]
            .iter()
            .any(|m| m.topic == status2 && m.json()["samples"].as_u64() == Some(rest))
    });
    std::thread::sleep(Duration::from_millis(700));
    assert!(svc.terminate().success(), "{}", svc.stderr());
    let second = c.status(status2, "offline").unwrap()["samples"]
        .as_u64()
        .unwrap();
    assert_eq!(
        first + second,
        rec.samples.len() as u64,
        "first run {first}, second run {second}"
    );
}
