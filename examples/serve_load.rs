//! Load test of `feeddiag serve` (issue 15): N sensors at FS Hz replayed in real time onto
//! a real mosquitto for S seconds; measures the delay from the publication of the block
//! that holds a window's last sample to the window document's arrival at a subscriber
//! (two broker hops and the service), drops, and the service's CPU and memory.
//!
//! `scripts/serve_load.sh` builds and runs it:
//! `cargo run --release --example serve_load -- [--sensors 32] [--seconds 60] [--fs 10000]
//! [--block 1000] [--method bearing|library]`.

#[path = "../tests/common/broker.rs"]
mod broker;

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use broker::{write, Broker, BrokerOptions, Collector, Publisher, Service};

fn arg(args: &[String], name: &str, default: &str) -> String {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .cloned()
        .unwrap_or_else(|| default.to_string())
}

/// utime + stime of a process, s.
fn cpu_s(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let after = stat.rsplit_once(')').map(|(_, a)| a).unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks: f64 = f.get(11).and_then(|v| v.parse().ok()).unwrap_or(0.0)
        + f.get(12).and_then(|v| v.parse().ok()).unwrap_or(0.0);
    ticks / 100.0
}

fn peak_rss_mb(pid: u32) -> f64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .unwrap_or_default()
        .lines()
        .find(|l| l.starts_with("VmHWM:"))
        .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        .map_or(0.0, |kb| kb / 1024.0)
}

fn pct(v: &[f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let i = ((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
    v[i]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let sensors: usize = arg(&args, "--sensors", "32").parse().expect("--sensors N");
    let seconds: f64 = arg(&args, "--seconds", "60").parse().expect("--seconds S");
    let fs: f64 = arg(&args, "--fs", "10000").parse().expect("--fs HZ");
    let block: usize = arg(&args, "--block", "1000").parse().expect("--block N");
    let method = arg(&args, "--method", "bearing");
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let lib = root.join("signatures/liu2023/library.jsonl");
    let Some(mut broker) = Broker::start(BrokerOptions::default()) else {
        std::process::exit(1);
    };
    let dir = broker.dir.path().to_path_buf();
    let mut cfg = format!(
        "[broker]\nurl = \"{}\"\nclient_id = \"load\"\n\n[service]\nstatus_interval_s = 5\nshutdown_timeout_s = 300\n",
        broker.url()
    );
    for i in 0..sensors {
        let how = match method.as_str() {
            "library" => format!(
                "library = \"{}\"\nspeed_rad_s = 16.0\nfreq_hz = 120.0\nforce_n = 50.0\nquantity = \"displacement\"\n",
                lib.display()
            ),
            _ => "bearing = \"skf-6205\"\nrpm = 1797\n".to_string(),
        };
        cfg.push_str(&format!(
            "\n[[sensor]]\nname = \"s{i:02}\"\ninput_topic = \"load/s{i:02}/vibration\"\noutput_topic = \"load/s{i:02}/diagnosis\"\nformat = \"json\"\n{how}"
        ));
    }
    let cfg = write(&dir, "load.toml", &cfg);
    let c = Collector::new(
        &broker,
        "load-collector",
        &["load/+/diagnosis", "feeddiag/load/status"],
    );
    let mut svc = Service::start(&cfg);
    c.wait("the service online", Duration::from_secs(60), |m| {
        m.iter().any(|m| m.topic == "feeddiag/load/status")
    });
    // The signals: the shipped example looped (library), or a tone with impacts and
    // noise (bearing), each sensor its own seed.
    let example: Vec<f64> = if method == "library" {
        feeddiag::io::mcap::read_mcap_file(
            &root.join("signatures/liu2023/examples/half-sine_4.3mm.mcap"),
            &Default::default(),
        )
        .expect("the example")
        .samples
    } else {
        Vec::new()
    };
    let sample = |s: usize, i: usize| -> f64 {
        if !example.is_empty() {
            return example[(i + 997 * s) % example.len()];
        }
        let t = i as f64 / fs;
        let mut h = (i as u64 ^ (s as u64) << 40).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        h ^= h >> 29;
        let noise = (h >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        (2.0 * std::f64::consts::PI * 157.0 * t).sin()
            + 3.0 * (-(t / 0.0093).fract() * 400.0).exp()
            + noise
    };
    let blocks = (seconds * fs) as usize / block;
    let t0_ns = 1_800_000_000_000_000_000u64;
    let sent: Arc<Mutex<HashMap<(usize, usize), Instant>>> = Arc::default();
    let mut p = Publisher::new(&broker, "load-publisher");
    let start = Instant::now();
    let cpu0 = cpu_s(svc.pid());
    let period = Duration::from_secs_f64(block as f64 / fs);
    let mut buf: Vec<f64> = Vec::with_capacity(block);
    for k in 0..blocks {
        let due = start + period * k as u32;
        if let Some(w) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(w);
        }
        for s in 0..sensors {
            buf.clear();
            buf.extend((k * block..(k + 1) * block).map(|i| sample(s, i)));
            let idx = (k * block) as u64;
            let t = t0_ns + (idx as f64 * 1e9 / fs).round() as u64;
            let payload = serde_json::to_vec(&serde_json::json!({
                "timestamp": {"sec": t / 1_000_000_000, "nsec": t % 1_000_000_000},
                "first_sample_index": idx,
                "sample_rate_hz": fs,
                "units": "m",
                "samples": &buf,
            }))
            .unwrap();
            p.publish(&format!("load/s{s:02}/vibration"), payload);
            sent.lock().unwrap().insert((s, k), Instant::now());
        }
    }
    let fed = start.elapsed().as_secs_f64();
    p.flush(Duration::from_secs(120));
    let n_windows = ((blocks * block) as f64 / fs - 1.0) / 0.5 + 1.0;
    let want = n_windows.floor() as usize * sensors;
    let t_wait = Instant::now();
    while c
        .messages()
        .iter()
        .filter(|m| m.topic.ends_with("/diagnosis"))
        .count()
        < want
        && t_wait.elapsed() < Duration::from_secs(60)
    {
        std::thread::sleep(Duration::from_millis(50));
    }
    let cpu = cpu_s(svc.pid()) - cpu0;
    let rss = peak_rss_mb(svc.pid());
    let broker_cpu = broker.pid().map_or(0.0, cpu_s);
    let wall = start.elapsed().as_secs_f64();
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let exit = svc.terminate();
    if !exit.success() {
        eprintln!("feeddiag serve exited with {exit}: {}", svc.stderr());
    }
    let status = c
        .status("feeddiag/load/status", "offline")
        .expect("the offline status");
    let sent = sent.lock().unwrap();
    let mut delays = Vec::new();
    let mut steady = Vec::new();
    for m in c.timed() {
        if !m.0.topic.ends_with("/diagnosis") {
            continue;
        }
        let s: usize = m.0.topic[6..8].parse().unwrap();
        let d = m.0.json();
        let last = d["start_sample"].as_u64().unwrap() + d["samples"].as_u64().unwrap() - 1;
        let k = last as usize / block;
        if let Some(t) = sent.get(&(s, k)) {
            let ms = m.1.saturating_duration_since(*t).as_secs_f64() * 1e3;
            delays.push(ms);
            if last as f64 / fs >= 5.0 {
                steady.push(ms);
            }
        }
    }
    delays.sort_by(f64::total_cmp);
    steady.sort_by(f64::total_cmp);
    println!("feeddiag serve load: method {method}, {sensors} sensors at {fs} Hz, {blocks} blocks of {block} samples each ({:.1} s fed in {fed:.1} s)", blocks as f64 * block as f64 / fs);
    println!(
        "windows received {} of {want}; drops {}, rejects {}, gaps {}, duplicates {}",
        delays.len(),
        status["drops"],
        status["rejects"],
        status["gaps"],
        status["duplicates"]
    );
    println!(
        "delay, last sample's block published -> window received (ms): p50 {:.1}  p90 {:.1}  p99 {:.1}  max {:.1}; after the first 5 s: p99 {:.1}  max {:.1}  (hop 500 ms)",
        pct(&delays, 0.5),
        pct(&delays, 0.9),
        pct(&delays, 0.99),
        delays.last().copied().unwrap_or(f64::NAN),
        pct(&steady, 0.99),
        steady.last().copied().unwrap_or(f64::NAN)
    );
    let worst = status["sensors"]
        .as_object()
        .unwrap()
        .values()
        .filter_map(|s| s["delay"]["p99_ms"].as_f64())
        .fold(0.0f64, f64::max);
    println!(
        "service: CPU {cpu:.1} s in {wall:.1} s ({:.0} % of one core), peak RSS {rss:.0} MB, its own arrival -> hand-over p99 (worst sensor) {worst:.1} ms; mosquitto CPU {broker_cpu:.1} s",
        100.0 * cpu / wall
    );
    println!(
        "machine load average at the end (1, 5, 15 min): {}",
        load.split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(" ")
    );
    broker.stop();
}
