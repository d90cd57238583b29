//! Streaming diagnosis against the shipped signature library: chunking cannot change the
//! result, `stream --library` prints the windows `diagnose --library --json` finds on the
//! same samples, the operating point comes from MCAP metadata when no flag gives it, and
//! bad flags are refused with exit 2 and a message naming the flag.
//!
//! The library will be rebuilt with other features: nothing here pins a feature value or
//! an estimate, only behaviour and invariants.

mod common;

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use common::feeddiag;
use feeddiag::diagnose::matcher::{Estimate, Matcher, OperatingPoint};
use feeddiag::diagnose::stream::{StreamConfig, StreamingDiagnoser, WindowEstimate, WindowReport};
use feeddiag::io::{open_file_source, ReadOptions};
use feeddiag::library::SignatureLibrary;
use feeddiag::record::RecordMeta;
use feeddiag::simulate::Quantity;
use serde_json::Value;

const LIB: &str = "signatures/liu2023/library.jsonl";
const POINT: [&str; 6] = ["--speed", "16", "--freq", "120", "--force", "50"];

/// Simulate the 4 mm × 0.05 mm rectangular defect at 16 rad/s, 120 Hz, 50 N, 3 s at
/// 20 dB into `dir/name` (the extension picks the format).
fn simulate(dir: &Path, name: &str) -> PathBuf {
    let p = dir.join(name);
    let mut args = vec!["simulate", "--shape", "rectangle", "--depth", "0.05"];
    args.extend(["--length", "4", "--duration", "3", "--noise-snr", "20"]);
    args.extend(["--seed", "1", "-o", p.to_str().unwrap()]);
    args.extend(POINT);
    let (code, _, err) = feeddiag(&args);
    assert_eq!(code, 0, "{err}");
    p
}

/// The samples and metadata of a file.
fn read(path: &Path) -> (Vec<f64>, RecordMeta) {
    let mut src = open_file_source(path, &ReadOptions::default()).unwrap();
    let meta = src.meta().clone();
    let mut x = Vec::new();
    while src.read_chunk(&mut x, 8192).unwrap() > 0 {}
    (x, meta)
}

fn op() -> OperatingPoint {
    OperatingPoint {
        speed_rad_s: 16.0,
        excitation_hz: 120.0,
        force_n: 50.0,
        quantity: Quantity::Displacement,
    }
}

fn matcher() -> Matcher {
    let lib = SignatureLibrary::load(Path::new(LIB)).unwrap();
    Matcher::new(&lib).unwrap().at(op())
}

/// Push `x` in chunks of the sizes `sizes` yields; (window reports, summary) as JSON.
fn run(
    m: &Matcher,
    meta: &RecordMeta,
    x: &[f64],
    mut sizes: impl FnMut() -> usize,
) -> (String, String) {
    let mut d = StreamingDiagnoser::new(meta.clone(), StreamConfig::default(), m.clone()).unwrap();
    let mut reports: Vec<WindowReport<Estimate>> = Vec::new();
    let mut rest = x;
    while !rest.is_empty() {
        let k = sizes().clamp(1, rest.len());
        d.push_with(&rest[..k], |r| reports.push(r)).unwrap();
        rest = &rest[k..];
    }
    reports.extend(d.finish().unwrap());
    (
        serde_json::to_string(&reports).unwrap(),
        serde_json::to_string(&d.summary()).unwrap(),
    )
}

#[test]
fn library_stream_does_not_depend_on_chunking() {
    let dir = tempfile::tempdir().unwrap();
    let (x, meta) = read(&simulate(dir.path(), "x.mcap"));
    let m = matcher();
    let whole = run(&m, &meta, &x, || usize::MAX);
    let ones = run(&m, &meta, &x, || 1);
    assert_eq!(ones, whole, "1-sample chunks");
    let mut state = 0x2545_F491_4F6C_DD1Du64;
    let random = run(&m, &meta, &x, || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        1 + (state % 20_000) as usize
    });
    assert_eq!(random, whole, "random chunks");

    // And the result is not empty: 3 s in 1 s windows with a 0.5 s hop.
    let reports: Vec<Value> = serde_json::from_str(&whole.0).unwrap();
    assert_eq!(reports.len(), 5);
    let summary: Value = serde_json::from_str(&whole.1).unwrap();
    assert_eq!(summary["running"]["windows"], 5);
}

#[test]
fn size_estimate_comes_from_the_defect_windows_of_the_verdict() {
    let dir = tempfile::tempdir().unwrap();
    let (x, meta) = read(&simulate(dir.path(), "x.mcap"));
    let mut d = StreamingDiagnoser::new(meta, StreamConfig::default(), matcher()).unwrap();
    let mut reports = d.push(&x).unwrap();
    reports.extend(d.finish().unwrap());
    for r in &reports {
        let e = &r.estimate;
        let q = e.quantities();
        if e.defect {
            assert_eq!(
                q,
                vec![
                    ("length_mm", e.length_mm.estimate),
                    ("depth_mm", e.depth_mm.estimate)
                ]
            );
        } else {
            assert!(q.is_empty(), "{q:?}");
        }
    }
    let s = d.summary();
    let lead = s.running.class.clone().unwrap();
    let of_lead: Vec<&Estimate> = reports
        .iter()
        .map(|r| &r.estimate)
        .filter(|e| e.class() == lead)
        .collect();
    let defects: Vec<f64> = of_lead
        .iter()
        .filter(|e| e.defect)
        .map(|e| e.length_mm.estimate)
        .collect();
    if defects.is_empty() {
        assert!(s.running.quantities.is_empty());
    } else {
        let l = &s.running.quantities[0];
        assert_eq!(l.name, "length_mm");
        assert_eq!(l.windows, defects.len() as u64);
        let mean = defects.iter().sum::<f64>() / defects.len() as f64;
        assert!((l.mean - mean).abs() <= 1e-9 * mean.abs().max(1.0), "{l:?}");
        assert!(l.low <= l.mean && l.mean <= l.high, "{l:?}");
        assert_eq!(s.running.quantities[1].name, "depth_mm");
    }
}

/// Run `feeddiag args...` with `stdin` piped in.
fn piped(args: &[&str], stdin: Vec<u8>) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_feeddiag"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut pipe = child.stdin.take().unwrap();
    // Write from a thread: the child may exit early (bad input) or fill its stdout.
    let writer = std::thread::spawn(move || {
        let _ = pipe.write_all(&stdin);
    });
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap();
    out
}

fn json_lines(out: &Output) -> Vec<Value> {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone())
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// `a` and `b` are the same JSON, exactly: the matcher iterates its maps in a fixed
/// order (BTreeMap), so its output is the same bytes from one process to the next.
fn assert_close(a: &Value, b: &Value, at: &str) {
    assert_eq!(a, b, "{at}");
}

/// The summary without what names the source.
fn comparable(mut v: Value) -> Value {
    let o = v.as_object_mut().unwrap();
    o.remove("warnings");
    o.remove("complete");
    v
}

#[test]
fn stream_library_prints_the_windows_of_diagnose_library() {
    let dir = tempfile::tempdir().unwrap();
    let (x, _) = read(&simulate(dir.path(), "x.mcap"));
    // Exact f32 values, so that the raw f32le stream carries the same samples as the CSV.
    let x32: Vec<f32> = x.iter().map(|&v| v as f32).collect();
    let raw: Vec<u8> = x32.iter().flat_map(|v| v.to_le_bytes()).collect();
    let mut csv = String::from("x\n");
    for &v in &x32 {
        csv.push_str(&format!("{}\n", f64::from(v)));
    }
    let csv_path = dir.path().join("x.csv");
    std::fs::write(&csv_path, &csv).unwrap();

    let mut args = vec!["diagnose", csv_path.to_str().unwrap(), "--fs", "10000"];
    args.extend(["--library", LIB, "--json"]);
    args.extend(POINT);
    let (code, out, err) = feeddiag(&args);
    assert_eq!(code, 0, "{err}");
    let diag: Value = serde_json::from_str(&out).unwrap();
    let windows = diag["windows"].as_array().unwrap();
    assert_eq!(windows.len(), 5);

    // No --bearing: the library is enough.
    let mut f32le = vec!["stream", "--library", LIB, "--fs", "10000"];
    f32le.extend(POINT);
    let mut csv_args = f32le.clone();
    csv_args.extend(["--format", "csv"]);
    for (what, lines) in [
        ("f32le", json_lines(&piped(&f32le, raw))),
        ("csv", json_lines(&piped(&csv_args, csv.into_bytes()))),
    ] {
        assert_eq!(lines.len(), windows.len() + 1, "{what}");
        assert_close(
            &Value::from(&lines[..windows.len()]),
            &diag["windows"],
            what,
        );
        for (k, w) in lines[..windows.len()].iter().enumerate() {
            assert_eq!(w["type"], "window");
            assert_eq!(w["window"], k);
            assert_eq!(w["running"]["windows"], k + 1);
        }
        let summary = lines.last().unwrap();
        assert_eq!(summary["type"], "summary");
        assert_eq!(summary["complete"], true);
        // The summary's verdict is the file-level answer, the windows' vote beside it.
        assert_eq!(summary["verdict"], diag["verdict"], "{what}");
        assert_eq!(summary["basis"], diag["estimate_basis"], "{what}");
        assert!(summary["window_vote"].is_string(), "{what}");
        assert_close(
            &comparable(summary.clone()),
            &comparable(diag["summary"].clone()),
            what,
        );
    }
}

#[test]
fn operating_point_from_mcap_metadata() {
    let dir = tempfile::tempdir().unwrap();
    let mcap = simulate(dir.path(), "x.mcap");
    let mcap = mcap.to_str().unwrap();
    let (code, bare, err) = feeddiag(&["diagnose", mcap, "--library", LIB, "--json"]);
    assert_eq!(code, 0, "{err}");
    let mut flags = vec!["diagnose", mcap, "--library", LIB, "--json"];
    flags.extend(POINT);
    flags.extend(["--quantity", "displacement"]);
    let (code, with_flags, err) = feeddiag(&flags);
    assert_eq!(code, 0, "{err}");
    let mut bare: Value = serde_json::from_str(&bare).unwrap();
    let mut with_flags: Value = serde_json::from_str(&with_flags).unwrap();
    // Where the speed came from differs, and says so; the rest is the same.
    assert_eq!(bare["speed_source"], "metadata");
    assert_eq!(with_flags["speed_source"], "given");
    for v in [&mut bare, &mut with_flags] {
        v.as_object_mut().unwrap().remove("speed_source");
    }
    assert_close(&bare, &with_flags, "metadata vs flags");
    assert_eq!(bare["operating_point"]["speed_rad_s"], 16.0);
    assert_eq!(bare["operating_point"]["excitation_hz"], 120.0);
    assert_eq!(bare["operating_point"]["force_n"], 50.0);
    assert_eq!(bare["window_count"], 5);

    // The same MCAP on a pipe: the stream's metadata gives the operating point too.
    let bytes = std::fs::read(mcap).unwrap();
    let lines = json_lines(&piped(
        &["stream", "--library", LIB, "--format", "mcap"],
        bytes,
    ));
    assert_eq!(lines.len(), 6);
    assert_close(&Value::from(&lines[..5]), &bare["windows"], "stream mcap");

    // Without metadata (CSV) and without flags: the speed is estimated from the
    // defect's lines (issue 12b, tacholess; tests/field.rs has the refusal of a healthy
    // record), the length as with the metadata.
    let (x, _) = read(Path::new(mcap));
    let mut csv = String::from("x\n");
    for v in &x {
        csv.push_str(&format!("{v:e}\n"));
    }
    let csv_path = dir.path().join("x.csv");
    std::fs::write(&csv_path, csv).unwrap();
    let csv_path = csv_path.to_str().unwrap();
    let (code, out, err) = feeddiag(&[
        "diagnose",
        csv_path,
        "--fs",
        "10000",
        "--library",
        LIB,
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let d: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(d["speed_source"], "estimated", "{d}");
    let w = d["speed_estimate"]["speed_rad_s"].as_f64().unwrap();
    assert!((w / 16.0 - 1.0).abs() < 0.005, "{w}");
    let l = &d["length_mm"];
    assert!(
        l["low"].as_f64().unwrap() <= 4.0 && 4.0 <= l["high"].as_f64().unwrap(),
        "{l}"
    );
    // A stream cannot estimate it (it is set up before a sample is read): refused,
    // naming the flag.
    let (code, out, err) = feeddiag(&["stream", "--library", LIB, "--fs", "10000"]);
    assert_eq!(code, 2, "{err}");
    assert!(out.is_empty(), "{out}");
    assert!(err.contains("operating point is incomplete"), "{err}");
    assert!(err.contains("--speed"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// `stream --library` on one second of zeros with `args`: (exit code, stdout, stderr).
fn stream_with(args: &[&str]) -> (i32, String, String) {
    let zeros = vec![0u8; 4 * 10_000];
    let out = piped(args, zeros);
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_flags_are_refused_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let bad_lib = dir.path().join("bad.jsonl");
    std::fs::write(&bad_lib, "this is not a library\n").unwrap();
    let bad_lib = bad_lib.to_str().unwrap();
    let base = |fs: &'static str, speed: &'static str, freq: &'static str| {
        vec![
            "stream",
            "--library",
            LIB,
            "--fs",
            fs,
            "--speed",
            speed,
            "--freq",
            freq,
            "--force",
            "50",
        ]
    };
    let cases: Vec<(Vec<&str>, &[&str])> = vec![
        (
            base("10000", "30", "120"),
            &["--speed 30", "outside the library's grid"],
        ),
        (
            base("10000", "16", "200"),
            &["--freq 200", "outside the library's grid"],
        ),
        (
            base("8000.0001", "16", "120"),
            &["--fs 8000.0001", "10000 Hz", "cannot be resampled"],
        ),
        (
            {
                let mut a = base("10000", "16", "120");
                a.extend(["--quantity", "velocity"]);
                a
            },
            &[
                "--quantity",
                "the record is velocity but the library holds displacement",
            ],
        ),
        (
            vec!["stream", "--library", LIB, "--speed", "16", "--freq", "120"],
            &["--fs"],
        ),
        (
            vec![
                "stream",
                "--library",
                bad_lib,
                "--fs",
                "10000",
                "--speed",
                "16",
            ],
            &["--library", "bad.jsonl"],
        ),
        // --freq and --force are optional (issue 12); the speed is not.
        (
            vec!["stream", "--library", LIB, "--fs", "10000", "--freq", "120"],
            &["operating point is incomplete", "--speed"],
        ),
    ];
    for (args, want) in cases {
        let (code, out, err) = stream_with(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(out.is_empty(), "{args:?}: {out}");
        for w in want {
            assert!(err.contains(w), "{args:?}: expected {w:?} in {err}");
        }
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}
