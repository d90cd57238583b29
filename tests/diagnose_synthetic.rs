//! The library-free diagnosis on synthetic records with known faults: impacts at BPFO, at
//! BPFI modulated by the shaft, at 2×BSF, and none; with ±0.5 % random slip.

use std::f64::consts::PI;

use feeddiag::diagnose::bearing::{diagnose, DiagnosisConfig, Fault};
use feeddiag::machine::catalogue::lookup;
use feeddiag::record::{Record, RecordMeta};

struct Rng(u64);
impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        (-2.0 * self.uniform().ln()).sqrt() * (2.0 * PI * self.uniform()).cos()
    }
}

/// 2 s at 12 kHz, shaft 29.95 Hz, shaft harmonics, noise σ = 0.3; impacts at `rate_hz`
/// ringing 3.5 kHz, each scaled by `1 + m·cos(2π f_shaft t)`.
fn record(rate_hz: Option<f64>, m: f64, seed: u64) -> Record {
    let (fs, secs, shaft) = (12_000.0, 2.0, 1797.0 / 60.0);
    let n = (fs * secs) as usize;
    let mut rng = Rng(seed | 1);
    let mut x: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 / fs;
            0.5 * (2.0 * PI * shaft * t).sin()
                + 0.2 * (2.0 * PI * 3.0 * shaft * t).sin()
                + 0.3 * rng.gauss()
        })
        .collect();
    if let Some(f) = rate_hz {
        let mut t0 = 0.003;
        while t0 < secs {
            let amp = 1.0 + m * (2.0 * PI * shaft * t0).cos();
            let start = (t0 * fs) as usize;
            for (j, v) in x.iter_mut().skip(start).take(120).enumerate() {
                let t = j as f64 / fs;
                *v += amp * (-0.04 * 2.0 * PI * 3500.0 * t).exp() * (2.0 * PI * 3500.0 * t).sin();
            }
            t0 += (1.0 + 0.005 * (2.0 * rng.uniform() - 1.0)) / f;
        }
    }
    let mut meta = RecordMeta::new(fs, "DE");
    meta.shaft_speed_hz = Some(shaft);
    Record::new(x, meta)
}

#[test]
fn names_each_synthetic_fault() {
    let g = lookup("skf-6205").unwrap().geometry;
    let f = g.fault_frequencies(1797.0 / 60.0);
    let cfg = DiagnosisConfig::new(g);
    for seed in [1u64, 2] {
        let cases = [
            (record(Some(f.bpfo_hz), 0.0, seed), Fault::OuterRace),
            (record(Some(f.bpfi_hz), 0.8, seed), Fault::InnerRace),
            (
                record(Some(2.0 * f.bsf_hz), 0.3, seed),
                Fault::RollingElement,
            ),
            (record(None, 0.0, seed), Fault::Healthy),
        ];
        for (r, want) in cases {
            let d = diagnose(&r, &cfg).unwrap();
            assert_eq!(d.fault, want, "seed {seed}: {:?}", d.evidence.first());
            assert!((0.0..=1.0).contains(&d.confidence));
            if want != Fault::Healthy {
                assert!(d.evidence[0].present && d.evidence[0].harmonics_found >= 2);
                assert_ne!(d.severity.level, "none");
            } else {
                assert_eq!(d.severity.level, "none");
            }
        }
    }
}

#[test]
fn healthy_noise_does_not_alarm_over_many_seeds() {
    // With a 10⁻³ per-line false-alarm rate and two lines needed, 20 noise records should
    // all be healthy (expected false alarms ≈ 20 × 6 × 3·10⁻⁶).
    let cfg = DiagnosisConfig::new(lookup("skf-6205").unwrap().geometry);
    for seed in 10..30u64 {
        let d = diagnose(&record(None, 0.0, seed), &cfg).unwrap();
        assert_eq!(d.fault, Fault::Healthy, "seed {seed}");
    }
}
