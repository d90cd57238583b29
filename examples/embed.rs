//! Embedding feeddiag in a plant pipeline: create a streaming diagnoser with the record's
//! metadata, push samples as the DAQ delivers them (any chunk size), read one estimate
//! per analysis window and the running estimate; then the same stream through a custom
//! per-window estimator (the trait a signature-library matcher implements).
//!
//! `cargo run --release --example embed`

use feeddiag::diagnose::bearing::DiagnosisConfig;
use feeddiag::diagnose::stream::{
    StreamConfig, StreamingDiagnoser, WindowEstimate, WindowEstimator,
};
use feeddiag::machine::catalogue::lookup;
use feeddiag::record::{Record, RecordMeta, Units};

/// A stand-in DAQ: an SKF 6205 outer-race fault at 1797 rpm (impacts at BPFO with 1 %
/// slip exciting a 3 kHz resonance) in noise, 12 kHz, delivered in uneven chunks.
struct Daq {
    fs: f64,
    n: u64,
    last_impact_s: f64,
    next_impact_s: f64,
    state: u64,
}

impl Daq {
    fn unit(&mut self) -> f64 {
        self.state ^= self.state << 13;
        self.state ^= self.state >> 7;
        self.state ^= self.state << 17;
        (self.state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    fn read(&mut self, out: &mut Vec<f64>, len: usize) {
        let bpfo = 107.36;
        out.clear();
        for _ in 0..len {
            let t = self.n as f64 / self.fs;
            if t >= self.next_impact_s {
                self.last_impact_s = self.next_impact_s;
                self.next_impact_s += (1.0 + 0.01 * self.unit()) / bpfo;
            }
            let since = t - self.last_impact_s;
            let ring = if since >= 0.0 {
                (-since * 800.0).exp() * (2.0 * std::f64::consts::PI * 3000.0 * since).sin()
            } else {
                0.0
            };
            out.push(ring + 0.3 * self.unit());
            self.n += 1;
        }
    }
}

/// A custom estimator: a kurtosis alarm (impulsive vibration above kurtosis 4).
struct KurtosisAlarm;

#[derive(Clone, serde::Serialize)]
struct Alarm {
    kurtosis: f64,
    alarm: bool,
}

impl WindowEstimate for Alarm {
    fn class(&self) -> &str {
        if self.alarm {
            "impulsive"
        } else {
            "normal"
        }
    }
    fn confidence(&self) -> f64 {
        (self.kurtosis - 4.0).abs().min(1.0)
    }
}

impl WindowEstimator for KurtosisAlarm {
    type Estimate = Alarm;
    type Error = std::convert::Infallible;
    fn estimate(&mut self, w: &Record) -> Result<Alarm, Self::Error> {
        let n = w.len() as f64;
        let mean = w.samples.iter().sum::<f64>() / n;
        let m2 = w.samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        let m4 = w.samples.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n;
        let kurtosis = if m2 > 0.0 { m4 / (m2 * m2) } else { 0.0 };
        Ok(Alarm {
            kurtosis,
            alarm: kurtosis > 4.0,
        })
    }
    fn replan(&self, _len: usize) -> Result<Self, Self::Error> {
        Ok(KurtosisAlarm)
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // What the pipeline knows about the channel.
    let mut meta = RecordMeta::new(12_000.0, "DE");
    meta.units = Units::StandardGravity;
    meta.shaft_speed_hz = Some(1797.0 / 60.0);
    meta.source = "daq0".into();
    let bearing = lookup("skf-6205").ok_or("skf-6205 not in the catalogue")?;
    let windows = StreamConfig {
        window_s: 1.0,
        hop_s: Some(0.5),
    };
    let mut diag = StreamingDiagnoser::bearing(
        meta.clone(),
        windows,
        DiagnosisConfig::new(bearing.geometry),
    )?;
    let mut alarm = StreamingDiagnoser::new(meta, windows, KurtosisAlarm)?;

    let mut daq = Daq {
        fs: 12_000.0,
        n: 0,
        last_impact_s: 0.0,
        next_impact_s: 0.0,
        state: 0x2545_F491_4F6C_DD1D,
    };
    let mut chunk = Vec::new();
    for i in 0..40 {
        // 5 s in 40 uneven DAQ transfers.
        daq.read(&mut chunk, 1000 + (i * 389) % 1500);
        for w in diag.push(&chunk)? {
            println!(
                "window {:>2} at {:>4.1} s: {:<10} confidence {:.2} | running: {} {:.2} over {} windows, share in [{:.2}, {:.2}]",
                w.window,
                w.start_time_s,
                w.estimate.fault.as_str(),
                w.estimate.confidence,
                w.running.class.as_deref().unwrap_or("-"),
                w.running.confidence,
                w.running.windows,
                w.running.share_interval[0],
                w.running.share_interval[1],
            );
        }
        alarm.push(&chunk)?;
    }
    diag.finish()?;
    alarm.finish()?;
    let s = diag.summary();
    println!(
        "summary: {} (confidence {:.2}) from {} windows, {} samples; representative window {:?}",
        s.running.class.as_deref().unwrap_or("-"),
        s.running.confidence,
        s.running.windows,
        s.samples,
        s.representative.map(|w| w.window)
    );
    let a = alarm.running();
    println!(
        "kurtosis alarm: {} in {} windows",
        a.class.as_deref().unwrap_or("-"),
        a.windows
    );
    Ok(())
}
