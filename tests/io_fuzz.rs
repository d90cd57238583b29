//! Fuzzing every reader with proptest: thousands of mutated and truncated inputs derived
//! from real files (an excerpt of CWRU 105.mat re-encoded, the head of MFPT files) and
//! generated ones. Each input must give `Ok` or `Err` — never a panic, an abort or a huge
//! allocation. `FEEDDIAG_FUZZ_CASES` sets the cases per reader (default 10 000); each test
//! prints how many inputs it ran.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use feeddiag::io::csv::{write_csv, CsvSource};
use feeddiag::io::mat::{self, MatOptions};
use feeddiag::io::mat_record::record_from_mat;
use feeddiag::io::mcap::McapSource;
use feeddiag::io::wav;
use feeddiag::io::{collect, McapWriter, RawF32Source, ReadOptions};
use feeddiag::record::{Record, RecordMeta, Units};
use proptest::prelude::*;

fn cases() -> u32 {
    std::env::var("FEEDDIAG_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000)
}

/// A mutation: (kind, position seed, value seed).
type Mutation = (u8, u32, u32);

fn mutate(seed: &[u8], muts: &[Mutation]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for &(kind, pos, val) in muts {
        let n = b.len().max(1);
        let p = pos as usize % n;
        match kind % 6 {
            0 if !b.is_empty() => b[p] ^= 1 << (val % 8),
            1 if !b.is_empty() => b[p] = val as u8,
            2 => b.truncate(p),
            3 => {
                // An interesting 32-bit value over a length or type field.
                let v: u32 =
                    [0, 1, 0xFFFF_FFFF, 0x7FFF_FFFF, 0x8000_0000, val, 8, 15, 14][val as usize % 9];
                for (i, byte) in v.to_le_bytes().iter().enumerate() {
                    if let Some(x) = b.get_mut(p + i) {
                        *x = *byte;
                    }
                }
            }
            4 => {
                let extra: Vec<u8> = (0..(val % 16)).map(|i| (val >> (i % 4)) as u8).collect();
                let at = p.min(b.len());
                b.splice(at..at, extra);
            }
            _ if b.len() > 8 => {
                // Duplicate a slice (repeated records, overlapping lengths).
                let end = (p + (val as usize % 64)).min(b.len());
                let piece = b[p..end].to_vec();
                b.extend(piece);
            }
            _ => {}
        }
    }
    b
}

fn mutations() -> impl Strategy<Value = (usize, Vec<Mutation>)> {
    (
        any::<usize>(),
        prop::collection::vec((any::<u8>(), any::<u32>(), any::<u32>()), 1..6),
    )
}

fn data(rel: &str) -> Option<Vec<u8>> {
    let p = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data")).join(rel);
    std::fs::read(p).ok()
}

fn test_record(n: usize) -> Record {
    let mut meta = RecordMeta::new(12_000.0, "DE");
    meta.units = Units::StandardGravity;
    meta.shaft_speed_hz = Some(29.95);
    let x = match data("cwru/105.mat") {
        Some(_) => feeddiag::io::read_record(
            Path::new(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../shared/data/cwru/105.mat"
            )),
            &ReadOptions::default(),
        )
        .map(|r| r.samples[..n].to_vec())
        .unwrap_or_else(|_| (0..n).map(|i| (i as f64).sin()).collect()),
        None => (0..n).map(|i| (i as f64).sin()).collect(),
    };
    Record::new(x, meta)
}

// --- MAT seeds: a small encoder for level-5 elements ---

fn el(typ: u32, data: &[u8]) -> Vec<u8> {
    let mut v = typ.to_le_bytes().to_vec();
    v.extend((data.len() as u32).to_le_bytes());
    v.extend(data);
    while !v.len().is_multiple_of(8) {
        v.push(0);
    }
    v
}

fn matrix(class: u8, dims: &[i32], name: &str, body: &[u8]) -> Vec<u8> {
    let mut m = el(6, &[class, 0, 0, 0, 0, 0, 0, 0]);
    let d: Vec<u8> = dims.iter().flat_map(|d| d.to_le_bytes()).collect();
    m.extend(el(5, &d));
    m.extend(el(1, name.as_bytes()));
    m.extend(body);
    el(14, &m)
}

fn mat_header() -> Vec<u8> {
    let mut h = vec![b' '; 128];
    h[..10].copy_from_slice(b"MATLAB 5.0");
    h[124..126].copy_from_slice(&0x0100u16.to_le_bytes());
    h[126..128].copy_from_slice(b"IM");
    h
}

fn compress(el: &[u8]) -> Vec<u8> {
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
    z.write_all(el).unwrap();
    let z = z.finish().unwrap();
    let mut v = 15u32.to_le_bytes().to_vec();
    v.extend((z.len() as u32).to_le_bytes());
    v.extend(z);
    v
}

fn mat_seeds() -> Vec<Vec<u8>> {
    let rec = test_record(200);
    let doubles: Vec<u8> = rec.samples.iter().flat_map(|v| v.to_le_bytes()).collect();
    let de = matrix(6, &[200, 1], "X105_DE_time", &el(9, &doubles));
    let rpm = matrix(11, &[1, 1], "X105RPM", &el(4, &1797u16.to_le_bytes()));
    let mut cwru = mat_header();
    cwru.extend(&de);
    cwru.extend(&rpm);
    // An MFPT-like compressed struct with gs, sr, rate, load (char) fields.
    let mut body = Vec::new();
    let mut len_el = ((4u32 << 16) | 5).to_le_bytes().to_vec();
    len_el.extend(8i32.to_le_bytes());
    body.extend(len_el);
    body.extend(el(
        1,
        b"gs\0\0\0\0\0\0sr\0\0\0\0\0\0rate\0\0\0\0load\0\0\0\0",
    ));
    body.extend(matrix(6, &[200, 1], "", &el(9, &doubles)));
    body.extend(matrix(9, &[1, 1], "", &el(4, &48828u16.to_le_bytes())));
    body.extend(matrix(9, &[1, 1], "", &el(2, &[25])));
    body.extend(matrix(4, &[1, 2], "", &el(4, &[b'2', 0, b'5', 0])));
    let mut mfpt = mat_header();
    mfpt.extend(compress(&matrix(2, &[1, 1], "bearing", &body)));
    // A cell of a char and an int32 vector.
    let cell_body: Vec<u8> = [
        matrix(4, &[1, 3], "", &el(16, b"abc")),
        matrix(12, &[1, 2], "", &el(5, &[1, 0, 0, 0, 2, 0, 0, 0])),
    ]
    .concat();
    let mut cell = mat_header();
    cell.extend(matrix(1, &[1, 2], "c", &cell_body));
    let mut seeds = vec![cwru, mfpt, cell];
    // Heads of real files (their lengths point past the end: truncation paths).
    for f in ["cwru/105.mat", "mfpt/OuterRaceFault_vload_1.mat"] {
        if let Some(b) = data(f) {
            seeds.push(b[..b.len().min(4096)].to_vec());
        }
    }
    seeds
}

fn mcap_seeds() -> Vec<Vec<u8>> {
    let rec = test_record(600);
    let mut mw = McapWriter::with_chunk_size(Vec::new(), 2048).unwrap();
    let mut ch = mw.add_vibration_channel(&rec.meta).unwrap();
    ch.block_len = 100;
    mw.write_samples(&mut ch, &rec.samples).unwrap();
    let ours = mw.finish().unwrap();
    let mut seeds = vec![ours];
    // Uncompressed and lz4 files from the mcap crate's own writer, one number a message.
    for comp in [None, Some(mcap::Compression::Lz4)] {
        let mut w = mcap::WriteOptions::new()
            .compression(comp)
            .chunk_size(Some(1024))
            .create(std::io::Cursor::new(Vec::new()))
            .unwrap();
        let sid = w.add_schema("S", "jsonschema", b"{}").unwrap();
        let mut md = BTreeMap::new();
        md.insert("sample_rate_hz".to_string(), "100.0".to_string());
        let cid = w.add_channel(sid, "/vibration/x", "json", &md).unwrap();
        for i in 0..60u32 {
            let h = mcap::records::MessageHeader {
                channel_id: cid,
                sequence: i,
                log_time: u64::from(i) * 10_000_000,
                publish_time: 0,
            };
            let body = format!("{{\"samples\": [{}.5]}}", i);
            w.write_to_known_channel(&h, body.as_bytes()).unwrap();
        }
        w.finish().unwrap();
        seeds.push(w.into_inner().into_inner());
    }
    seeds
}

fn csv_seeds() -> Vec<Vec<u8>> {
    let mut a = Vec::new();
    write_csv(&mut a, &test_record(100)).unwrap();
    vec![
        a,
        b"t;x;y\n0;1;2\n0.001;3;4\n0.002;5;6\n".to_vec(),
        b"time_s,a [m/s]\n0,1e-3\n0.5,-2.5E+2\n1.0,inf\n".to_vec(),
    ]
}

fn wav_seeds() -> Vec<Vec<u8>> {
    let rec = test_record(100);
    let mut f64wav = Vec::new();
    wav::write_wav(&mut f64wav, &rec).unwrap();
    let x: Vec<f64> = rec.samples.iter().map(|v| v / 3.0).collect();
    vec![
        f64wav,
        wav::encode_pcm(&x, 12_000, 16),
        wav::encode_pcm(&x, 12_000, 24),
        wav::encode_pcm(&x, 8_000, 8),
    ]
}

fn run_mcap(b: &[u8]) {
    if let Ok(mut src) = McapSource::new(b, &ReadOptions::default(), "fuzz") {
        let _ = collect(&mut src);
    }
    let opts = ReadOptions {
        topic: Some("/vibration/x".into()),
        field: Some("samples".into()),
        ..Default::default()
    };
    if let Ok(mut src) = McapSource::new(b, &opts, "fuzz") {
        let _ = collect(&mut src);
    }
}

fn run_csv(b: &[u8]) {
    if let Ok(mut src) = CsvSource::new(b, &ReadOptions::default(), "fuzz") {
        let _ = collect(&mut src);
    }
}

macro_rules! fuzz {
    ($name:ident, $seeds:expr, $run:expr) => {
        #[test]
        fn $name() {
            let seeds: Vec<Vec<u8>> = $seeds;
            // The seeds themselves, and every truncation of the smallest.
            for s in &seeds {
                $run(s);
            }
            let small = seeds.iter().min_by_key(|s| s.len()).unwrap();
            for n in 0..small.len() {
                $run(&small[..n]);
            }
            let n = cases();
            let mut config = ProptestConfig::with_cases(n);
            config.failure_persistence = None;
            let mut runner = proptest::test_runner::TestRunner::new(config);
            runner
                .run(&mutations(), |(i, muts)| {
                    let input = mutate(&seeds[i % seeds.len()], &muts);
                    $run(&input);
                    Ok(())
                })
                .unwrap();
            eprintln!(
                "{}: {} mutated inputs + {} seeds + {} truncations ran without a panic",
                stringify!($name),
                n,
                seeds.len(),
                small.len()
            );
        }
    };
}

fuzz!(fuzz_mat, mat_seeds(), |b: &[u8]| {
    if let Ok(file) = mat::parse(b, &MatOptions::default()) {
        // And the CWRU/MFPT mapping over whatever parsed.
        for ch in [None, Some("FE"), Some("gs")] {
            let opts = ReadOptions {
                channel: ch.map(String::from),
                ..Default::default()
            };
            if let Ok(r) = record_from_mat(Path::new("105.mat"), &file, &opts) {
                let _ = r.validate();
            }
        }
    }
});
fuzz!(fuzz_wav, wav_seeds(), |b: &[u8]| {
    let parsed = wav::parse(b);
    if let Ok(w) = &parsed {
        for c in 0..usize::from(w.channels.min(4)) {
            let _ = w.channel(c);
        }
    }
    // The streaming reader (what files are read through) agrees with the parser on
    // what is a WAV file, and on its samples.
    match wav::WavSource::new(std::io::Cursor::new(b), &ReadOptions::default(), "fuzz") {
        Ok(mut src) => {
            let got = collect(&mut src);
            if let (Ok(w), Ok(r)) = (&parsed, &got) {
                assert!(
                    w.channel(0)
                        .iter()
                        .zip(&r.samples)
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                    "WavSource and parse disagree"
                );
            }
        }
        Err(_) => assert!(parsed.is_err(), "WavSource refused a file parse reads"),
    }
});
fuzz!(fuzz_csv, csv_seeds(), run_csv);
fuzz!(fuzz_mcap, mcap_seeds(), run_mcap);
fuzz!(
    fuzz_f32le,
    vec![(0..64u8).collect::<Vec<u8>>()],
    |b: &[u8]| {
        let mut src = RawF32Source::new(b, RecordMeta::new(1.0, "x"));
        let _ = collect(&mut src);
    }
);
