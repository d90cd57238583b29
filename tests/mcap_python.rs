//! MCAP interchange of diagnoses with the Python `mcap` package: `diagnose --mcap-out`
//! read back in Python (every sample, every per-window message, schemas, metadata);
//! `simulate -o run.mcap` metadata read in Python; a file written by the Python writer
//! diagnosed by `diagnose` and by `stream --format mcap`, with the same windows. Needs
//! `python3` with `mcap` (`.ci/run` installs it): skipped with a message without it,
//! unless `CI=true`, where it fails.

use std::io::Write;
mod common;
use common::python_with_mcap as python;
use std::path::Path;
use std::process::{Command, Output, Stdio};

use feeddiag::io::{read_record, write_record, ReadOptions};
use feeddiag::record::{Record, RecordMeta, Units};
use serde_json::{json, Value};

const DIAG: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/python/mcap_diagnosis.py"
);
const INTEROP: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/mcap_interop.py");

fn py_run(py: &str, script: &str, args: &[&str]) -> String {
    let o = Command::new(py).arg(script).args(args).output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "python {args:?}:\n{out}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_feeddiag"))
}

fn ok(o: Output) -> Output {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

fn json_lines(o: &Output) -> Vec<Value> {
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn stream_mcap(file: &Path, extra: &[&str]) -> Vec<Value> {
    let mut child = bin()
        .args(["stream", "--format", "mcap", "--bearing", "skf-6205"])
        .args(extra)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let bytes = std::fs::read(file).unwrap();
    let mut pipe = child.stdin.take().unwrap();
    let w = std::thread::spawn(move || pipe.write_all(&bytes));
    let o = ok(child.wait_with_output().unwrap());
    w.join().unwrap().unwrap();
    json_lines(&o)
}

fn same_windows(stream: &[Value], diag: &Value) {
    let (summary, windows) = stream.split_last().unwrap();
    assert_eq!(windows, diag["windows"].as_array().unwrap().as_slice());
    let mut summary = summary.clone();
    summary.as_object_mut().unwrap().remove("complete");
    assert_eq!(summary, diag["summary"]);
}

#[test]
fn python_reads_diagnose_mcap_out() {
    let Some(py) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let mut meta = RecordMeta::new(12_000.0, "DE");
    meta.units = Units::StandardGravity;
    meta.shaft_speed_hz = Some(1797.0 / 60.0);
    meta.start_time_s = 0.25;
    meta.attributes
        .insert("sensor".into(), "accelerometer".into());
    meta.attributes.insert("machine".into(), "test rig".into());
    let bpfo = 107.364_740_6;
    let x: Vec<f64> = (0..30_500)
        .map(|i| {
            let t = i as f64 / 12_000.0;
            let since = t - (t * bpfo).floor() / bpfo;
            (-since * 800.0).exp() * (2.0 * std::f64::consts::PI * 3000.0 * since).sin()
                + 0.2 * ((i as f64) * 1.618).sin()
        })
        .collect();
    let rec = Record::new(x, meta);
    let input = dir.path().join("in.mcap");
    write_record(&input, &rec).unwrap();
    let out = dir.path().join("diag.mcap");
    let o = ok(bin()
        .args(["diagnose", s(&input), "--bearing", "skf-6205", "--json"])
        .args(["--mcap-out", s(&out)])
        .output()
        .unwrap());
    let d = &json_lines(&o)[0];
    assert_eq!(d["fault"], "outer_race");
    let windows = d["windows"].as_array().unwrap();
    assert_eq!(windows.len(), 4);
    let expected = json!({
        "topic": "/vibration/DE",
        "samples": rec.samples,
        "sample_rate_hz": 12_000.0,
        "start_time_s": 0.25,
        "windows": windows,
        "summary": d["summary"],
        "metadata": {
            "bearing": "skf-6205",
            "units": "g",
            "sensor": "accelerometer",
            "attr.machine": "test rig",
            "sample_rate_hz": "12000.0",
            "shaft_speed_hz": format!("{:?}", 1797.0_f64 / 60.0),
            "window_samples": "12000",
            "hop_samples": "6000",
        },
    });
    let exp = dir.path().join("expected.json");
    std::fs::write(&exp, serde_json::to_vec(&expected).unwrap()).unwrap();
    eprintln!(
        "{}",
        py_run(&py, DIAG, &["check-diag", s(&out), s(&exp)]).trim()
    );
    // The diagnosis file is itself a recording: diagnosed again, the same windows.
    same_windows(&stream_mcap(&out, &[]), d);
    // No file is left behind when the input fails.
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, &std::fs::read(&input).unwrap()[..5000]).unwrap();
    let out2 = dir.path().join("never.mcap");
    let o = bin()
        .args(["diagnose", s(&bad), "--bearing", "skf-6205"])
        .args(["--mcap-out", s(&out2)])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(!out2.exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 4);
}

#[test]
fn python_reads_simulate_mcap_metadata() {
    let Some(py) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run.mcap");
    ok(bin()
        .args([
            "simulate", "--speed", "16", "--freq", "120", "--force", "50",
        ])
        .args(["--duration", "0.3", "--fs", "10000", "-o", s(&run)])
        .output()
        .unwrap());
    let v: Value = serde_json::from_str(&py_run(&py, DIAG, &["meta", s(&run)])).unwrap();
    let ch = &v["channels"]["/vibration/x"];
    assert_eq!(ch["sample_rate_hz"], "10000.0");
    assert_eq!(ch["units"], "m");
    let shaft: f64 = ch["shaft_speed_hz"].as_str().unwrap().parse().unwrap();
    assert!((shaft - 16.0 / (2.0 * std::f64::consts::PI)).abs() < 1e-12);
    assert_eq!(ch["excitation_hz"], "120.0");
    assert_eq!(ch["excitation_force_n"], "50.0");
    assert_eq!(v["metadata"]["feeddiag.record"], *ch);
    assert_eq!(v["compression"], json!(["zstd"]));
    let r = read_record(&run, &ReadOptions::default()).unwrap();
    assert_eq!(v["samples"].as_u64().unwrap(), r.len() as u64);
    assert_eq!(r.len(), 3000);
}

#[test]
fn a_python_written_file_is_diagnosed() {
    let Some(py) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("py.mcap");
    let exp = dir.path().join("py.json");
    py_run(&py, INTEROP, &["write", s(&f), s(&exp), "zstd"]);
    // 5000 samples at 2 kHz, shaft 25 Hz in the channel metadata: 4 windows.
    let o = ok(bin()
        .args(["diagnose", s(&f), "--bearing", "skf-6205", "--json"])
        .output()
        .unwrap());
    let d = &json_lines(&o)[0];
    assert_eq!(d["windows"].as_array().unwrap().len(), 4);
    assert!(d["fault"].is_string());
    same_windows(&stream_mcap(&f, &[]), d);
    // And with --topic/--field named explicitly.
    let o = ok(bin()
        .args(["diagnose", s(&f), "--bearing", "skf-6205", "--json"])
        .args(["--topic", "/vibration/py", "--field", "samples"])
        .output()
        .unwrap());
    same_windows(
        &stream_mcap(&f, &["--topic", "/vibration/py", "--field", "samples"]),
        &json_lines(&o)[0],
    );
}
