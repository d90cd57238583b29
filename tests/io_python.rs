//! MCAP interchange with the Python `mcap` package: feeddiag writes, Python reads and
//! checks every sample and the metadata; Python writes (none, lz4, zstd chunks), feeddiag
//! reads every sample back. Needs `python3` with `mcap` (`.ci/run` installs it): without
//! them the test is skipped with a message, unless `CI=true`, where it fails.

mod common;
use common::python_with_mcap as python;
use std::path::Path;
use std::process::Command;

use feeddiag::io::{read_record, write_record, ReadOptions};
use feeddiag::record::{Record, RecordMeta, Units};

const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/mcap_interop.py");

fn run(py: &str, args: &[&str]) {
    let o = Command::new(py).arg(SCRIPT).args(args).output().unwrap();
    assert!(
        o.status.success(),
        "python {args:?}:\n{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    eprintln!("{}", String::from_utf8_lossy(&o.stdout).trim());
}

#[test]
fn python_reads_what_feeddiag_writes() {
    let Some(py) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let mut meta = RecordMeta::new(12_000.0, "DE");
    meta.units = Units::StandardGravity;
    meta.shaft_speed_hz = Some(1797.0 / 60.0);
    meta.start_time_s = 0.5;
    meta.attributes
        .insert("sensor".into(), "accelerometer".into());
    let samples: Vec<f64> = (0..12_345)
        .map(|i| ((i as f64) * 0.02).sin() / 3.0 + 1e-300 * i as f64)
        .collect();
    let rec = Record::new(samples, meta);
    let mcap = dir.path().join("fd.mcap");
    write_record(&mcap, &rec).unwrap();
    let expected = serde_json::json!({
        "topic": "/vibration/DE",
        "samples": rec.samples,
        "sample_rate_hz": rec.meta.sample_rate_hz,
        "start_time_s": rec.meta.start_time_s,
        "metadata": {
            "units": "g",
            "channel": "DE",
            "sensor": "accelerometer",
            "shaft_speed_hz": format!("{:?}", 1797.0_f64 / 60.0),
            "start_time_s": "0.5",
        },
    });
    let exp = dir.path().join("expected.json");
    std::fs::write(&exp, serde_json::to_vec(&expected).unwrap()).unwrap();
    run(&py, &["check", path(&mcap), path(&exp)]);
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn feeddiag_reads_what_python_writes() {
    let Some(py) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    for comp in ["none", "lz4", "zstd"] {
        let mcap = dir.path().join(format!("py_{comp}.mcap"));
        let exp = dir.path().join(format!("py_{comp}.json"));
        run(&py, &["write", path(&mcap), path(&exp), comp]);
        let want: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&exp).unwrap()).unwrap();
        let want: Vec<f64> = want["samples"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let r = read_record(&mcap, &ReadOptions::default()).unwrap();
        assert_eq!(r.len(), want.len(), "{comp}");
        assert!(
            r.samples
                .iter()
                .zip(&want)
                .all(|(a, b)| a.to_bits() == b.to_bits()),
            "{comp}"
        );
        assert_eq!(r.meta.sample_rate_hz, 2000.0);
        assert_eq!(r.meta.start_time_s, 1.0);
        assert_eq!(r.meta.units, Units::StandardGravity);
        assert_eq!(r.meta.shaft_speed_hz, Some(25.0));
        assert_eq!(
            r.meta.attributes.get("sensor").map(String::as_str),
            Some("piezo")
        );
        assert!(r.meta.warnings.is_empty(), "{comp}: {:?}", r.meta.warnings);
        // And convert takes it on to CSV, still bit-exact.
        let csv = dir.path().join(format!("py_{comp}.csv"));
        let o = Command::new(env!("CARGO_BIN_EXE_feeddiag"))
            .args(["convert", path(&mcap), path(&csv)])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let c = read_record(&csv, &ReadOptions::default()).unwrap();
        assert!(c
            .samples
            .iter()
            .zip(&want)
            .all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}
