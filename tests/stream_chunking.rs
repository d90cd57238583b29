//! The streaming diagnoser: identical output whatever the chunking (whole, 1-sample
//! chunks, seeded random chunk sizes), on a synthetic outer-race fault and on a real CWRU
//! file when the data set is present; and memory that does not grow with the stream.

use feeddiag::diagnose::bearing::{Diagnosis, DiagnosisConfig, Fault};
use feeddiag::diagnose::stream::{
    BearingEstimator, StreamConfig, StreamSummary, StreamingDiagnoser, WindowReport,
};
use feeddiag::io::{read_record, ReadOptions};
use feeddiag::machine::catalogue::lookup;
use feeddiag::record::{Record, RecordMeta, Units};

/// A small xorshift generator: reproducible noise and chunk sizes without a dependency.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    /// Uniform in [-1, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// An outer-race fault of an SKF 6205 at 1797 rpm: a 3 kHz resonance struck at BPFO
/// (with slip), in noise, 12 kHz, `secs` seconds.
fn outer_race(secs: f64) -> Record {
    let fs = 12_000.0;
    let shaft = 1797.0 / 60.0;
    let g = lookup("skf-6205").unwrap().geometry;
    let bpfo = g.fault_frequencies(shaft).bpfo_hz;
    let n = (secs * fs) as usize;
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut x: Vec<f64> = (0..n).map(|_| 0.3 * rng.unit()).collect();
    // Impacts at BPFO with ±1 % random slip, as real rolling elements give.
    let mut t0 = 0.0;
    loop {
        let i0 = (t0 * fs) as usize;
        if i0 >= n {
            break;
        }
        for (j, v) in x[i0..].iter_mut().take(400).enumerate() {
            let t = j as f64 / fs;
            *v += (-t * 800.0).exp() * (2.0 * std::f64::consts::PI * 3000.0 * t).sin();
        }
        t0 += (1.0 + 0.01 * rng.unit()) / bpfo;
    }
    let mut meta = RecordMeta::new(fs, "DE");
    meta.units = Units::StandardGravity;
    meta.shaft_speed_hz = Some(shaft);
    meta.source = "synthetic".into();
    Record::new(x, meta)
}

type Out = (Vec<WindowReport<Diagnosis>>, StreamSummary<Diagnosis>);

fn run(rec: &Record, cfg: StreamConfig, chunks: &mut dyn FnMut() -> usize) -> Out {
    let dc = DiagnosisConfig::new(lookup("skf-6205").unwrap().geometry);
    let mut d = StreamingDiagnoser::bearing(rec.meta.clone(), cfg, dc).unwrap();
    let mut out = Vec::new();
    let mut pos = 0;
    while pos < rec.len() {
        let k = chunks().clamp(1, rec.len() - pos);
        out.extend(d.push(&rec.samples[pos..pos + k]).unwrap());
        pos += k;
    }
    out.extend(d.finish().unwrap());
    (out, d.summary())
}

fn check_chunkings(rec: &Record, cfg: StreamConfig) -> Out {
    let whole = run(rec, cfg, &mut || usize::MAX);
    let ones = run(rec, cfg, &mut || 1);
    assert_eq!(whole, ones, "whole vs 1-sample chunks");
    for seed in [1u64, 7, 12345] {
        let mut rng = Rng(seed.wrapping_mul(0x2545_F491_4F6C_DD1D) | 1);
        // Sizes from 1 to 30 000, log-uniform-ish, so that chunks both split windows and
        // span several.
        let random = run(rec, cfg, &mut || {
            let bits = rng.next() % 15;
            1 + (rng.next() % (1 << bits)) as usize
        });
        assert_eq!(whole, random, "whole vs random chunks (seed {seed})");
    }
    whole
}

#[test]
fn same_output_whatever_the_chunking_synthetic() {
    let rec = outer_race(3.3);
    let (w, s) = check_chunkings(&rec, StreamConfig::default());
    // 1 s windows, 0.5 s hop over 3.3 s: starts 0, 0.5, ..., 2.0.
    assert_eq!(w.len(), 5);
    let faults: Vec<Fault> = w.iter().map(|r| r.estimate.fault).collect();
    assert!(faults.iter().all(|&f| f == Fault::OuterRace), "{faults:?}");
    assert_eq!(s.running.class.as_deref(), Some("outer_race"));
    assert_eq!(
        s.unanalysed_tail_samples,
        (3.3f64 * 12_000.0) as u64 - 36_000
    );
    // The running estimate tightens: the share interval narrows window by window.
    let widths: Vec<f64> = w
        .iter()
        .map(|r| r.running.share_interval[1] - r.running.share_interval[0])
        .collect();
    assert!(widths.windows(2).all(|p| p[1] < p[0]), "{widths:?}");
    // Window timestamps by sample index.
    for r in &w {
        assert_eq!(r.start_sample, r.window * 6000);
        assert_eq!(r.start_time_s, r.start_sample as f64 / 12_000.0);
    }
    // Other windows and hops, including a hop longer than the window.
    for (win, hop) in [(0.25, Some(0.1)), (0.5, Some(0.8)), (0.37, None)] {
        check_chunkings(
            &rec,
            StreamConfig {
                window_s: win,
                hop_s: hop,
            },
        );
    }
}

#[test]
fn a_stream_shorter_than_a_window_is_diagnosed_whole() {
    let rec = outer_race(0.6);
    let (w, s) = check_chunkings(&rec, StreamConfig::default());
    assert_eq!(w.len(), 1);
    assert_eq!(w[0].samples, rec.len());
    assert_eq!(s.unanalysed_tail_samples, 0);
    // The same as the one-shot diagnosis of the record.
    let dc = DiagnosisConfig::new(lookup("skf-6205").unwrap().geometry);
    let d = feeddiag::diagnose::bearing::diagnose(&rec, &dc).unwrap();
    assert_eq!(w[0].estimate, d);
}

#[test]
fn same_output_whatever_the_chunking_cwru() {
    let p = std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/data/cwru/130.mat"
    ));
    let Ok(rec) = read_record(p, &ReadOptions::default()) else {
        eprintln!("skipping: {} not found", p.display());
        return;
    };
    // The first 3 s keep the 1-sample pass short.
    let rec = Record::new(rec.samples[..36_000].to_vec(), rec.meta);
    let (w, s) = check_chunkings(&rec, StreamConfig::default());
    assert_eq!(w.len(), 5);
    assert_eq!(s.running.class.as_deref(), Some("outer_race"));
}

/// Resident set size of this process, kB, from /proc/self/status (Linux only).
fn rss_kb() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

#[test]
fn memory_does_not_grow_over_ten_million_samples() {
    let fs = 10_000.0;
    let mut meta = RecordMeta::new(fs, "x");
    meta.shaft_speed_hz = Some(1797.0 / 60.0);
    let dc = DiagnosisConfig::new(lookup("skf-6205").unwrap().geometry);
    let (w, _) = StreamConfig::default().lengths(fs).unwrap();
    let est = BearingEstimator::new(dc, fs, w).unwrap();
    let mut d = StreamingDiagnoser::new(meta, StreamConfig::default(), est).unwrap();
    let mut rng = Rng(42);
    let mut chunk = vec![0.0; 4096];
    let total = 10_000_000u64;
    let mut windows = 0u64;
    let mut rss_after_warmup = None;
    let mut pushed = 0u64;
    while pushed < total {
        for v in chunk.iter_mut() {
            *v = rng.unit();
        }
        d.push_with(&chunk, |_| windows += 1).unwrap();
        pushed += chunk.len() as u64;
        if rss_after_warmup.is_none() && pushed >= 1_000_000 {
            rss_after_warmup = rss_kb();
        }
    }
    d.finish().unwrap();
    assert_eq!(windows, (d.samples_pushed() - 10_000) / 5000 + 1);
    let (Some(a), Some(b)) = (rss_after_warmup, rss_kb()) else {
        eprintln!("no /proc/self/status: RSS not checked");
        return;
    };
    eprintln!("RSS after 1 M samples {a} kB, after 10 M {b} kB, {windows} windows");
    // Other tests of this binary run in parallel threads; allow them some slack, far
    // below the 72 MB that keeping 9 M samples would take.
    assert!(b < a + 16 * 1024, "RSS grew from {a} kB to {b} kB");
}
