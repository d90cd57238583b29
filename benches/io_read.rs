//! Read throughput, samples per second: MAT (CWRU 105.mat uncompressed, MFPT compressed
//! struct) and MCAP (a generated 1 M-sample zstd file, from memory and from disk).
//!
//! `cargo bench --bench io_read`; criterion reports elements/s = samples/s.

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use feeddiag::io::mcap::McapSource;
use feeddiag::io::{collect, read_record, write_record, ReadOptions};
use feeddiag::record::{Record, RecordMeta, Units};

fn bench_mat(c: &mut Criterion) {
    let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data"));
    let mut g = c.benchmark_group("read_mat");
    g.sample_size(10);
    for f in ["cwru/105.mat", "mfpt/OuterRaceFault_vload_1.mat"] {
        let p = dir.join(f);
        let Ok(r) = read_record(&p, &ReadOptions::default()) else {
            eprintln!("skipping {f}: {} is absent or unreadable", p.display());
            continue;
        };
        g.throughput(Throughput::Elements(r.len() as u64));
        g.bench_function(f, |b| {
            b.iter(|| black_box(read_record(&p, &ReadOptions::default()).unwrap().len()))
        });
    }
    g.finish();
}

fn bench_mcap(c: &mut Criterion) {
    let n = 1_000_000;
    let mut meta = RecordMeta::new(48_000.0, "DE");
    meta.units = Units::StandardGravity;
    let x = (0..n).map(|i| ((i as f64) * 0.001).sin() * 0.37).collect();
    let rec = Record::new(x, meta);
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bench.mcap");
    write_record(&p, &rec).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    let mut g = c.benchmark_group("read_mcap");
    g.sample_size(10);
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("memory_1M_samples", |b| {
        b.iter(|| {
            let mut src = McapSource::new(&bytes[..], &ReadOptions::default(), "mem").unwrap();
            black_box(collect(&mut src).unwrap().len())
        })
    });
    g.bench_function("file_1M_samples", |b| {
        b.iter(|| black_box(read_record(&p, &ReadOptions::default()).unwrap().len()))
    });
    g.finish();
}

criterion_group!(benches, bench_mat, bench_mcap);
criterion_main!(benches);
