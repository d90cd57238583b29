//! `feeddiag convert`: bit-exact round trips through every writable format, and exit
//! status 2 with a message that names each kind of damaged MCAP.

use std::path::{Path, PathBuf};
use std::process::Command;

use feeddiag::io::{read_record, write_record, ReadOptions};
use feeddiag::record::{Record, RecordMeta, Units};

fn feeddiag(args: &[&Path]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_feeddiag"))
        .arg("convert")
        .args(args)
        .output()
        .unwrap()
}

fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

fn source() -> (Record, Option<PathBuf>) {
    let p = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/data/mfpt/OuterRaceFault_vload_1.mat"
    ));
    if p.exists() {
        let r = read_record(p, &ReadOptions::default()).unwrap();
        return (r, Some(p.to_path_buf()));
    }
    eprintln!(
        "note: {} absent; converting a generated record",
        p.display()
    );
    let mut meta = RecordMeta::new(48_828.0, "gs");
    meta.units = Units::StandardGravity;
    let x = (0..20_000)
        .map(|i| (i as f64 * 0.123).cos() / 7.0)
        .collect();
    (Record::new(x, meta), None)
}

#[test]
fn every_pair_of_formats_round_trips_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let (rec, mat) = source();
    let start = match mat {
        Some(p) => p,
        None => {
            let p = dir.path().join("start.csv");
            write_record(&p, &rec).unwrap();
            p
        }
    };
    // MAT/start -> mcap -> csv -> wav -> mcap -> wav -> csv -> mcap
    let chain = [
        "a.mcap", "b.csv", "c.wav", "d.mcap", "e.wav", "f.csv", "g.mcap",
    ];
    let mut prev = start;
    for name in chain {
        let out = dir.path().join(name);
        let o = feeddiag(&[&prev, &out]);
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let back = read_record(&out, &ReadOptions::default()).unwrap();
        assert!(same_bits(&back.samples, &rec.samples), "{name}");
        assert_eq!(
            back.meta.sample_rate_hz.to_bits(),
            rec.meta.sample_rate_hz.to_bits()
        );
        assert_eq!(back.meta.units, rec.meta.units, "{name}");
        assert_eq!(back.meta.shaft_speed_hz, rec.meta.shaft_speed_hz, "{name}");
        assert_eq!(back.meta.attributes, rec.meta.attributes, "{name}");
        prev = out;
    }
}

#[test]
fn damaged_inputs_exit_2_naming_the_damage() {
    let dir = tempfile::tempdir().unwrap();
    let mut meta = RecordMeta::new(1000.0, "x");
    meta.units = Units::Metre;
    let rec = Record::new((0..300_000).map(|i| (i as f64).sqrt()).collect(), meta);
    let good = dir.path().join("good.mcap");
    write_record(&good, &rec).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let out = dir.path().join("out.csv");
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "trunc.mcap",
            bytes[..bytes.len() * 2 / 3].to_vec(),
            "truncated MCAP file",
        ),
        (
            "crc.mcap",
            {
                let mut b = bytes.clone();
                // A byte late in the first message chunk's compressed data.
                let pos = find_chunk_end(&b, 1) - 20;
                b[pos] ^= 0xff;
                b
            },
            "corrupt MCAP chunk",
        ),
        (
            "len.mcap",
            {
                let mut b = bytes[..8].to_vec();
                b.push(0x02);
                b.extend(u64::MAX.to_le_bytes());
                b.extend(vec![0u8; 4000]);
                b
            },
            "absurd MCAP record length",
        ),
        ("empty.csv", Vec::new(), "header"),
        (
            "nan.csv",
            b"# sample_rate_hz=5\nx\n1\nnan\n".to_vec(),
            "expected a finite number",
        ),
    ];
    for (name, b, want) in cases {
        let p = dir.path().join(name);
        std::fs::write(&p, b).unwrap();
        let o = feeddiag(&[&p, &out]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(want) && err.contains(name), "{name}: {err}");
        assert!(!out.exists(), "{name} left an output");
    }
    // --salvage converts what precedes the damage, and says so.
    let trunc = dir.path().join("trunc.mcap");
    let o = Command::new(env!("CARGO_BIN_EXE_feeddiag"))
        .args(["convert", "--salvage"])
        .arg(&trunc)
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("before the damage") && err.contains("truncated"),
        "{err}"
    );
    let part = read_record(&out, &ReadOptions::default()).unwrap();
    assert!(!part.is_empty() && part.len() < rec.len());
    assert!(same_bits(&part.samples, &rec.samples[..part.len()]));
    std::fs::remove_file(&out).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_feeddiag"))
        .args(["convert", "--field", "accel"])
        .arg(&good)
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("no sample field 'accel'"), "{err}");
}

/// End offset of the `k`-th chunk record (0-based) of an MCAP file.
fn find_chunk_end(b: &[u8], k: usize) -> usize {
    let mut pos = 8;
    let mut seen = 0;
    loop {
        let len = u64::from_le_bytes(b[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if b[pos] == 0x06 {
            if seen == k {
                return pos + 9 + len;
            }
            seen += 1;
        }
        pos += 9 + len;
    }
}
