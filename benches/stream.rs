//! Samples per second through the streaming diagnoser on one core: the library-free
//! bearing diagnosis (SKF 6205) of 10 kHz and 48 kHz noise in 1 s windows with a 50 % hop,
//! pushed in 4096-sample chunks. MCAP read throughput is in `benches/io_read.rs`.
//!
//! `cargo bench --bench stream`; criterion reports elements/s = samples/s.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use feeddiag::diagnose::bearing::DiagnosisConfig;
use feeddiag::diagnose::stream::{StreamConfig, StreamingDiagnoser};
use feeddiag::machine::catalogue::lookup;
use feeddiag::record::RecordMeta;

fn bench_stream(c: &mut Criterion) {
    let mut g = c.benchmark_group("stream_diagnose");
    g.sample_size(10);
    for fs in [10_000.0, 48_000.0] {
        // 10 s of samples: 19 windows.
        let n = (10.0 * fs) as usize;
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let x: Vec<f64> = (0..n)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
            })
            .collect();
        let mut meta = RecordMeta::new(fs, "x");
        meta.shaft_speed_hz = Some(1797.0 / 60.0);
        let cfg = DiagnosisConfig::new(lookup("skf-6205").unwrap().geometry);
        g.throughput(Throughput::Elements(n as u64));
        g.bench_function(format!("{}kHz_1s_windows", fs / 1000.0), |b| {
            b.iter(|| {
                let mut d =
                    StreamingDiagnoser::bearing(meta.clone(), StreamConfig::default(), cfg.clone())
                        .unwrap();
                let mut windows = 0;
                for chunk in x.chunks(4096) {
                    d.push_with(chunk, |_| windows += 1).unwrap();
                }
                black_box(windows)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench_stream);
criterion_main!(benches);
