//! Samples per second through the full feature set on one core.
//!
//! `cargo bench --bench features`. The extractor is planned once (as a stream would) and
//! then fed windows; criterion reports throughput in elements = samples per second.

use std::f64::consts::PI;
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use feeddiag::diagnose::bearing::{BearingDiagnoser, DiagnosisConfig};
use feeddiag::features::{FeatureConfig, FeatureExtractor, FeatureVector};
use feeddiag::machine::catalogue::lookup;
use feeddiag::record::{Record, RecordMeta, Units};

fn signal(fs: f64, n: usize) -> Record {
    let mut s = 0x2545_F491_4F6C_DD1Du64;
    let x = (0..n)
        .map(|i| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let noise = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            let t = i as f64 / fs;
            (2.0 * PI * 120.0 * t).sin() + 0.1 * noise + if i % 708 < 20 { 0.5 } else { 0.0 }
        })
        .collect();
    let mut meta = RecordMeta::new(fs, "x");
    meta.units = Units::Metre;
    meta.shaft_speed_hz = Some(16.0 / (2.0 * PI));
    Record::new(x, meta)
}

fn bench(c: &mut Criterion) {
    let bearing = lookup("ntn-7206").map(|e| e.geometry);
    let mut group = c.benchmark_group("features");
    for (label, fs, n, prewhiten) in [
        ("10kHz_1s_kurtogram", 10_000.0, 10_000, false),
        ("10kHz_1s_kurtogram_cpw", 10_000.0, 10_000, true),
        ("12kHz_10s_kurtogram", 12_000.0, 120_000, false),
    ] {
        let r = signal(fs, n);
        let cfg = FeatureConfig {
            bearing,
            prewhiten,
            ..FeatureConfig::default()
        };
        let Ok(mut ex) = FeatureExtractor::for_record(cfg, &r) else {
            return;
        };
        let mut out = FeatureVector::new(ex.schema().clone());
        group.throughput(Throughput::Elements(n as u64));
        group.bench_function(label, |b| {
            b.iter(|| {
                if ex.analyse(black_box(&r)).is_ok() {
                    ex.fill(&mut out);
                }
                black_box(&out);
            })
        });
    }
    group.finish();

    let mut group = c.benchmark_group("diagnose");
    let r = signal(12_000.0, 120_000);
    if let Some(g) = lookup("skf-6205").map(|e| e.geometry) {
        if let Ok(mut d) = BearingDiagnoser::new(DiagnosisConfig::new(g), 12_000.0, r.len()) {
            group.throughput(Throughput::Elements(r.len() as u64));
            group.bench_function("12kHz_10s_two_spectra", |b| {
                b.iter(|| black_box(d.diagnose(black_box(&r)).is_ok()))
            });
        }
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(4));
    targets = bench
}
criterion_main!(benches);
