//! MCAP: bit-exact round trips, streaming from a pipe, timestamps followed across blocks,
//! and each kind of damage named.

use feeddiag::io::mcap::{read_mcap_salvage, McapSource};
use feeddiag::io::{
    collect, read_record, write_record, McapWriter, ReadError, ReadOptions, SampleSource,
};
use feeddiag::record::{Record, RecordMeta, Units};
use serde_json::json;
use std::collections::BTreeMap;

fn record(n: usize) -> Record {
    let mut meta = RecordMeta::new(12_000.0, "DE");
    meta.units = Units::StandardGravity;
    meta.shaft_speed_hz = Some(1797.0 / 60.0);
    meta.start_time_s = 1.25;
    meta.attributes
        .insert("sensor".into(), "accelerometer".into());
    meta.attributes.insert("load_lbf".into(), "0".into());
    let x = (0..n).map(|i| ((i as f64) * 0.01).sin() / 3.0).collect();
    Record::new(x, meta)
}

fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

fn mcap_bytes(rec: &Record, chunk: u64) -> Vec<u8> {
    let mut mw = McapWriter::with_chunk_size(Vec::new(), chunk).unwrap();
    let mut ch = mw.add_vibration_channel(&rec.meta).unwrap();
    mw.write_samples(&mut ch, &rec.samples).unwrap();
    mw.finish().unwrap()
}

/// Hands out at most 7 bytes per read, as a pipe might.
struct Pipe<'a>(&'a [u8]);
impl std::io::Read for Pipe<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = buf.len().min(self.0.len()).min(7);
        buf[..n].copy_from_slice(&self.0[..n]);
        self.0 = &self.0[n..];
        Ok(n)
    }
}

#[test]
fn round_trip_is_bit_exact_with_metadata() {
    let dir = tempfile::tempdir().unwrap();
    let rec = record(10_000);
    let p = dir.path().join("r.mcap");
    write_record(&p, &rec).unwrap();
    let back = read_record(&p, &ReadOptions::default()).unwrap();
    assert!(same_bits(&back.samples, &rec.samples));
    assert!(back.meta.warnings.is_empty(), "{:?}", back.meta.warnings);
    let mut want = rec.meta.clone();
    want.source = p.display().to_string();
    assert_eq!(back.meta, want);
    // From a pipe, in odd chunk sizes: the same samples.
    let bytes = std::fs::read(&p).unwrap();
    let mut src = McapSource::new(Pipe(&bytes), &ReadOptions::default(), "stdin").unwrap();
    let mut out = Vec::new();
    while src.read_chunk(&mut out, 333).unwrap() > 0 {}
    assert!(same_bits(&out, &rec.samples));
    assert_eq!(src.topic(), "/vibration/DE");
    // Picking by topic; a missing topic is named.
    let opts = ReadOptions {
        topic: Some("/vibration/FE".into()),
        ..Default::default()
    };
    let e = read_record(&p, &opts).unwrap_err();
    assert!(
        matches!(e, ReadError::NoChannel { .. }) && e.to_string().contains("/vibration/DE"),
        "{e}"
    );
}

#[test]
fn gaps_overlaps_and_rate_changes_are_warned() {
    let meta = record(0).meta;
    let mut mw = McapWriter::new(Vec::new()).unwrap();
    let ch = mw.add_vibration_channel(&meta).unwrap();
    let block = |_t_ns: u64, fs: f64, n: usize| {
        json!({"timestamp": {"sec": 0, "nsec": 0}, "sample_rate_hz": fs,
               "samples": vec![0.5; n]})
    };
    // 100 samples at 1 kHz = 0.1 s per block.
    let t = |s: f64| (s * 1e9) as u64;
    mw.write_json(ch.id, t(0.0), &block(0, 1000.0, 100))
        .unwrap();
    mw.write_json(ch.id, t(0.1), &block(0, 1000.0, 100))
        .unwrap(); // contiguous
    mw.write_json(ch.id, t(0.3), &block(0, 1000.0, 100))
        .unwrap(); // 0.1 s gap
    mw.write_json(ch.id, t(0.35), &block(0, 1000.0, 100))
        .unwrap(); // 0.05 s overlap
    mw.write_json(ch.id, t(0.45), &block(0, 2000.0, 100))
        .unwrap(); // rate change
    let bytes = mw.finish().unwrap();
    let mut src = McapSource::new(&bytes[..], &ReadOptions::default(), "mem").unwrap();
    let r = collect(&mut src).unwrap();
    assert_eq!(r.len(), 500);
    assert_eq!(r.meta.sample_rate_hz, 1000.0);
    let w = r.meta.warnings.join("\n");
    assert_eq!(r.meta.warnings.len(), 3, "{w}");
    assert!(w.contains("gap of 0.100000 s (100.0 samples)"), "{w}");
    assert!(w.contains("overlap of 0.050000 s"), "{w}");
    assert!(w.contains("from 1000 Hz to 2000 Hz"), "{w}");

    // `--fs` overriding the file's rate: one warning saying so; the blocks' log times
    // are still followed at the file's own rate (no gap at every block), and the gap
    // and the overlap are still found.
    let opts = ReadOptions {
        sample_rate_hz: Some(2500.0),
        ..Default::default()
    };
    let mut src = McapSource::new(&bytes[..], &opts, "mem").unwrap();
    let r = collect(&mut src).unwrap();
    assert_eq!(r.meta.sample_rate_hz, 2500.0);
    let w = r.meta.warnings.join("\n");
    assert_eq!(r.meta.warnings.len(), 4, "{w}");
    assert!(w.contains("--fs 2500 Hz overrides"), "{w}");
    assert!(
        w.contains("gap of 0.100000 s") && w.contains("overlap of 0.050000 s"),
        "{w}"
    );
}

/// Byte ranges of the records of an MCAP file: (opcode, start, end).
fn records(b: &[u8]) -> Vec<(u8, usize, usize)> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + 9 <= b.len() - 8 {
        let len = u64::from_le_bytes(b[pos + 1..pos + 9].try_into().unwrap()) as usize;
        out.push((b[pos], pos, pos + 9 + len));
        pos += 9 + len;
    }
    out
}

#[test]
fn damage_is_named() {
    let rec = record(50_000);
    let bytes = mcap_bytes(&rec, 64 * 1024);
    let chunks: Vec<_> = records(&bytes)
        .into_iter()
        .filter(|r| r.0 == 0x06)
        .collect();
    assert!(chunks.len() >= 3, "{} chunks", chunks.len());
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.mcap");
    let read = |b: &[u8]| {
        std::fs::write(&p, b).unwrap();
        read_record(&p, &ReadOptions::default())
    };
    // Truncated in the middle of the third chunk (the first holds the schema and channel,
    // the second the first messages).
    let cut = (chunks[2].1 + chunks[2].2) / 2;
    let e = read(&bytes[..cut]).unwrap_err();
    assert!(matches!(e, ReadError::McapTruncated { .. }), "{e}");
    assert!(e.to_string().contains("truncated MCAP file"), "{e}");
    // Salvage keeps the first chunk's samples, and says so.
    let (r, damage) = read_mcap_salvage(&p, &ReadOptions::default()).unwrap();
    assert!(damage.is_some());
    assert!(!r.is_empty() && r.len() < rec.len());
    assert!(same_bits(&r.samples, &rec.samples[..r.len()]));
    assert!(r
        .meta
        .warnings
        .last()
        .unwrap()
        .contains("before the damage"));
    // A flipped byte in the second chunk's compressed records.
    let mut bad = bytes.clone();
    bad[chunks[1].2 - 10] ^= 0x55;
    let e = read(&bad).unwrap_err();
    assert!(matches!(e, ReadError::McapCorruptChunk { .. }), "{e}");
    // An absurd record length: the reader refuses without allocating it.
    let mut bad = bytes[..8].to_vec();
    bad.push(0x01);
    bad.extend((1u64 << 60).to_le_bytes());
    bad.extend([0u8; 5000]);
    let e = read(&bad).unwrap_err();
    assert!(matches!(e, ReadError::McapRecordTooLong { .. }), "{e}");
    let mut bad = bytes.clone();
    bad[chunks[0].1 + 1..chunks[0].1 + 9].copy_from_slice(&u64::MAX.to_le_bytes());
    let e = read(&bad).unwrap_err();
    assert!(matches!(e, ReadError::McapRecordTooLong { .. }), "{e}");
    // A short Attachment record (the mcap crate's parse_record panics on it; found by
    // tests/io_fuzz.rs): skipped, and the file's own damage reported.
    let header_end = records(&bytes)[0].2;
    let mut bad = bytes[..header_end].to_vec();
    bad.push(0x09);
    // log_time, create_time, empty name and media type, data_len: 32 bytes, no CRC.
    bad.extend(32u64.to_le_bytes());
    bad.extend([0u8; 32]);
    bad.extend(&bytes[header_end..]);
    let e = read(&bad);
    assert!(e.is_ok(), "{e:?}");
    // A channel lacking the named field.
    let opts = ReadOptions {
        field: Some("accel".into()),
        ..Default::default()
    };
    std::fs::write(&p, &bytes).unwrap();
    let e = read_record(&p, &opts).unwrap_err();
    assert!(matches!(e, ReadError::MissingField { .. }), "{e}");
    assert!(
        e.to_string().contains("'accel'") && e.to_string().contains("samples"),
        "{e}"
    );
}

#[test]
fn generic_json_channels_and_scalar_samples() {
    // A foreign layout: one number per message in field "accel", no rate anywhere.
    let mut mw = McapWriter::new(Vec::new()).unwrap();
    let id = mw
        .add_json_channel("/imu", "Imu", &json!({"type": "object"}), &BTreeMap::new())
        .unwrap();
    for i in 0..10u64 {
        mw.write_json(
            id,
            1_000_000 + i * 500_000,
            &json!({"accel": i as f64 * 0.5}),
        )
        .unwrap();
    }
    mw.write_json_message("/diagnosis", 5, &json!({"fault": "healthy"}))
        .unwrap();
    let bytes = mw.finish().unwrap();
    let opts = ReadOptions {
        topic: Some("/imu".into()),
        field: Some("accel".into()),
        ..Default::default()
    };
    let mut src = McapSource::new(&bytes[..], &opts, "mem").unwrap();
    let r = collect(&mut src).unwrap();
    assert_eq!(r.len(), 10);
    assert_eq!(r.samples[3], 1.5);
    assert_eq!(r.meta.sample_rate_hz, 2000.0);
    assert_eq!(r.meta.start_time_s, 0.001);
    assert!(
        r.meta.warnings[0].contains("inferred"),
        "{:?}",
        r.meta.warnings
    );
}

#[test]
fn empty_files_and_channels_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("e.mcap");
    // A valid MCAP with no channels at all.
    let mw = McapWriter::new(Vec::new()).unwrap();
    std::fs::write(&p, mw.finish().unwrap()).unwrap();
    let e = read_record(&p, &ReadOptions::default()).unwrap_err();
    assert!(matches!(e, ReadError::NoChannel { .. }), "{e}");
    // A vibration channel without messages.
    let mut mw = McapWriter::new(Vec::new()).unwrap();
    mw.add_vibration_channel(&record(0).meta).unwrap();
    std::fs::write(&p, mw.finish().unwrap()).unwrap();
    let e = read_record(&p, &ReadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("no samples"), "{e}");
    // Zero bytes, and bytes that are not MCAP.
    for bytes in [&b""[..], b"not an mcap file at all"] {
        std::fs::write(&p, bytes).unwrap();
        assert!(read_record(&p, &ReadOptions::default()).is_err());
    }
    // Non-numeric samples name the message and the index.
    let mut mw = McapWriter::new(Vec::new()).unwrap();
    let ch = mw.add_vibration_channel(&record(0).meta).unwrap();
    mw.write_json(
        ch.id,
        0,
        &json!({"samples": [1.0, "x"], "sample_rate_hz": 10.0}),
    )
    .unwrap();
    std::fs::write(&p, mw.finish().unwrap()).unwrap();
    let e = read_record(&p, &ReadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("a number at samples[1]"), "{e}");
}
