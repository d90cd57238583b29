//! `feeddiag stream` end to end: one flushed JSON line per window and a summary; on a
//! pipe the same windows as `feeddiag diagnose` on the file (MCAP, CSV, raw f32le); and
//! damaged input (truncated MCAP, corrupt chunk, absurd record length, missing field,
//! NaN, too short) exiting 2 with a message saying which, through `stream` and `diagnose`.

use std::io::Write;
use std::path::Path;
use std::process::{Command, Output, Stdio};

use feeddiag::io::{write_record, McapWriter};
use feeddiag::record::{Record, RecordMeta, Units};
use serde_json::Value;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_feeddiag"))
}

/// Run `feeddiag args...` with `stdin` piped in.
fn piped(args: &[&str], stdin: &[u8]) -> Output {
    let mut child = bin()
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut pipe = child.stdin.take().unwrap();
    let data = stdin.to_vec();
    // Write from a thread: the child may exit early (bad input) or fill its stdout.
    let writer = std::thread::spawn(move || {
        let _ = pipe.write_all(&data);
    });
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap();
    out
}

fn lines(out: &Output) -> Vec<Value> {
    String::from_utf8(out.stdout.clone())
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn ok(out: &Output) -> &Output {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// An outer-race-like signal (impacts at BPFO of an SKF 6205 at 1797 rpm) in noise; the
/// samples are exact `f32` values so that the raw f32le stream carries them bit for bit.
fn record(secs: f64) -> Record {
    let fs = 12_000.0;
    let n = (secs * fs) as usize;
    let bpfo = 107.364_740_6;
    let mut state = 0x1234_5678_9ABC_DEF1u64;
    let mut unit = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    };
    let mut x: Vec<f64> = (0..n).map(|_| 0.3 * unit()).collect();
    // Impacts at BPFO with ±1 % random slip.
    let mut t0 = 0.0;
    while ((t0 * fs) as usize) < n {
        let i0 = (t0 * fs) as usize;
        for (j, v) in x[i0..].iter_mut().take(400).enumerate() {
            let t = j as f64 / fs;
            *v += (-t * 800.0).exp() * (2.0 * std::f64::consts::PI * 3000.0 * t).sin();
        }
        t0 += (1.0 + 0.01 * unit()) / bpfo;
    }
    let x: Vec<f64> = x.iter().map(|&v| f64::from(v as f32)).collect();
    let mut meta = RecordMeta::new(fs, "DE");
    meta.units = Units::StandardGravity;
    meta.shaft_speed_hz = Some(1797.0 / 60.0);
    meta.attributes
        .insert("sensor".into(), "accelerometer".into());
    Record::new(x, meta)
}

const BEARING: [&str; 2] = ["--bearing", "skf-6205"];

fn diagnose(file: &Path, extra: &[&str]) -> Value {
    let mut args = vec!["diagnose", file.to_str().unwrap(), "--json"];
    args.extend(BEARING);
    args.extend(extra);
    let out = bin().args(&args).output().unwrap();
    let v = lines(ok(&out));
    assert_eq!(v.len(), 1);
    v.into_iter().next().unwrap()
}

/// Compare the stream's lines with `diagnose --json`'s windows and summary.
fn same_as_diagnose(stream: &[Value], diag: &Value) {
    let (summary, windows) = stream.split_last().unwrap();
    assert_eq!(windows, diag["windows"].as_array().unwrap().as_slice());
    let mut summary = summary.clone();
    assert_eq!(summary["complete"], true);
    summary.as_object_mut().unwrap().remove("complete");
    assert_eq!(summary, diag["summary"]);
}

#[test]
fn stream_on_a_pipe_equals_diagnose_on_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let rec = record(3.2);
    let mcap = dir.path().join("r.mcap");
    let csv = dir.path().join("r.csv");
    write_record(&mcap, &rec).unwrap();
    write_record(&csv, &rec).unwrap();
    let d = diagnose(&mcap, &[]);
    assert_eq!(d["fault"], "outer_race");
    assert_eq!(d["windows"].as_array().unwrap().len(), 5);
    assert_eq!(d["summary"]["fault"], "outer_race");
    for w in d["windows"].as_array().unwrap() {
        assert_eq!(w["type"], "window");
        assert!(w["running"]["share_interval"].is_array());
    }

    let mut args = vec!["stream", "--format", "mcap"];
    args.extend(BEARING);
    let s = lines(ok(&piped(&args, &std::fs::read(&mcap).unwrap()))).to_vec();
    same_as_diagnose(&s, &d);

    // CSV the same way, and the same windows as from MCAP.
    let dc = diagnose(&csv, &[]);
    assert_eq!(dc["windows"], d["windows"]);
    let mut args = vec!["stream", "--format", "csv", "--rpm", "1797"];
    args.extend(BEARING);
    let s = lines(ok(&piped(&args, &std::fs::read(&csv).unwrap())));
    let dcr = diagnose(&csv, &["--rpm", "1797"]);
    same_as_diagnose(&s, &dcr);

    // Raw f32le needs --fs and a speed; its samples are those of the file, bit for bit.
    let raw: Vec<u8> = rec
        .samples
        .iter()
        .flat_map(|&v| (v as f32).to_le_bytes())
        .collect();
    let speed = format!("{}", 1797.0 / 60.0 * 2.0 * std::f64::consts::PI);
    let mut args = vec!["stream", "--fs", "12000", "--speed", &speed];
    args.extend(BEARING);
    let s = lines(ok(&piped(&args, &raw)));
    let dm = diagnose(&mcap, &["--speed", &speed]);
    same_as_diagnose(&s, &dm);

    // Other windows: still the same.
    let w = ["--window", "0.4", "--hop", "0.3"];
    let mut args = vec!["stream", "--format", "mcap"];
    args.extend(BEARING);
    args.extend(w);
    let s = lines(ok(&piped(&args, &std::fs::read(&mcap).unwrap())));
    let dw = diagnose(&mcap, &w);
    assert_eq!(dw["windows"].as_array().unwrap().len(), 10);
    same_as_diagnose(&s, &dw);
}

#[test]
fn each_window_line_is_flushed_as_it_completes() {
    use std::io::BufRead;
    let rec = record(2.0);
    let raw: Vec<u8> = rec
        .samples
        .iter()
        .flat_map(|&v| (v as f32).to_le_bytes())
        .collect();
    let mut child = bin()
        .args(["stream", "--fs", "12000", "--rpm", "1797"])
        .args(BEARING)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let mut stdout = std::io::BufReader::new(child.stdout.take().unwrap());
    // One window and a bit: the first line arrives while stdin is still open.
    stdin.write_all(&raw[..4 * 13_000]).unwrap();
    stdin.flush().unwrap();
    let mut line = String::new();
    stdout.read_line(&mut line).unwrap();
    let v: Value = serde_json::from_str(&line).unwrap();
    assert_eq!(v["window"], 0);
    stdin.write_all(&raw[4 * 13_000..]).unwrap();
    drop(stdin);
    let rest: Vec<String> = stdout.lines().map(Result::unwrap).collect();
    assert!(child.wait().unwrap().success());
    // 2 s: windows at 0, 0.5, 1.0 s, then the summary.
    assert_eq!(rest.len(), 3);
    assert!(rest[2].contains("\"type\":\"summary\""));
}

fn mcap_bytes(rec: &Record, chunk: u64) -> Vec<u8> {
    let mut mw = McapWriter::with_chunk_size(Vec::new(), chunk).unwrap();
    let mut ch = mw.add_vibration_channel(&rec.meta).unwrap();
    mw.write_samples(&mut ch, &rec.samples).unwrap();
    mw.finish().unwrap()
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

/// Both commands on `bytes` exit 2 with `what` in the message, and no panic.
fn exits_2(bytes: &[u8], extra: &[&str], what: &str) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.mcap");
    std::fs::write(&p, bytes).unwrap();
    let mut s = vec!["stream", "--format", "mcap"];
    s.extend(BEARING);
    s.extend(extra);
    let mut d = vec!["diagnose", p.to_str().unwrap()];
    d.extend(BEARING);
    d.extend(extra);
    for (name, out) in [
        ("stream", piped(&s, bytes)),
        ("diagnose", bin().args(&d).output().unwrap()),
    ] {
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name} {what}: {err}");
        assert!(err.contains(what), "{name}: expected '{what}' in: {err}");
        assert!(!err.contains("panic"), "{name} {what}: {err}");
    }
}

#[test]
fn damaged_mcap_exits_2_saying_which() {
    let rec = record(4.5);
    let bytes = mcap_bytes(&rec, 64 * 1024);
    let chunks: Vec<_> = records(&bytes)
        .into_iter()
        .filter(|r| r.0 == 0x06)
        .collect();
    assert!(chunks.len() >= 4, "{} chunks", chunks.len());
    // Truncated in the middle of a late chunk: windows before it are printed by `stream`,
    // and its summary says the stream is incomplete.
    let last = chunks[chunks.len() - 1];
    let cut = &bytes[..(last.1 + last.2) / 2];
    exits_2(cut, &[], "truncated MCAP file");
    let mut s = vec!["stream", "--format", "mcap"];
    s.extend(BEARING);
    let out = piped(&s, cut);
    let v = lines(&out);
    let summary = v.last().unwrap();
    assert_eq!(summary["type"], "summary");
    assert_eq!(summary["complete"], false);
    assert!(summary["error"]
        .as_str()
        .unwrap()
        .contains("truncated MCAP file"));
    assert!(v.len() > 1, "windows before the damage are kept");
    // A flipped byte in a chunk's compressed records.
    let mut bad = bytes.clone();
    bad[chunks[1].2 - 10] ^= 0x55;
    exits_2(&bad, &[], "corrupt MCAP chunk");
    // An absurd record length.
    let mut bad = bytes[..8].to_vec();
    bad.push(0x01);
    bad.extend((1u64 << 60).to_le_bytes());
    bad.extend([0u8; 5000]);
    exits_2(&bad, &[], "absurd MCAP record length");
    let mut bad = bytes.clone();
    bad[chunks[0].1 + 1..chunks[0].1 + 9].copy_from_slice(&u64::MAX.to_le_bytes());
    exits_2(&bad, &[], "absurd MCAP record length");
    // The channel lacks the named field.
    exits_2(&bytes, &["--field", "accel"], "no sample field 'accel'");
}

#[test]
fn windows_before_a_bad_sample_are_printed() {
    // 1.2 s of samples, then a NaN in the same pipe write: window 0 (0-1 s) is printed,
    // then a summary marked incomplete naming the sample, and exit 2.
    let rec = record(1.2);
    let mut raw: Vec<u8> = rec
        .samples
        .iter()
        .flat_map(|&v| (v as f32).to_le_bytes())
        .collect();
    raw.extend(f32::NAN.to_le_bytes());
    let out = piped(
        &[
            "stream",
            "--fs",
            "12000",
            "--rpm",
            "1797",
            "--bearing",
            "skf-6205",
        ],
        &raw,
    );
    assert_eq!(out.status.code(), Some(2));
    let v = lines(&out);
    assert_eq!(v.len(), 2, "{v:?}");
    assert_eq!(v[0]["window"], 0);
    assert_eq!(v[1]["complete"], false);
    assert_eq!(v[1]["samples"], rec.len());
    let err = v[1]["error"].as_str().unwrap();
    assert!(err.contains(&format!("sample {}", rec.len())), "{err}");
}

#[test]
fn bad_streams_exit_2() {
    let expect = |args: &[&str], stdin: &[u8], what: &str| {
        let out = piped(args, stdin);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{what}: {err}");
        assert!(err.contains(what), "expected '{what}' in: {err}");
    };
    let b = ["stream", "--bearing", "skf-6205", "--rpm", "1797"];
    let with = |extra: &[&'static str]| -> Vec<&'static str> {
        b.iter().chain(extra.iter()).copied().collect()
    };
    let nan: Vec<u8> = [0.5f32, 1.0, f32::NAN]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    expect(&with(&["--fs", "1000"]), &nan, "sample 2");
    // The stream is named once ("record 'stdin': ...", not "stdin: record 'stdin': ...").
    let err = String::from_utf8_lossy(&piped(&with(&["--fs", "1000"]), &nan).stderr).to_string();
    assert_eq!(err.matches("stdin").count(), 1, "{err}");
    expect(&with(&["--fs", "1000"]), &[], "no samples");
    expect(&with(&["--fs", "1000"]), &[0u8; 40], "expected at least 64");
    expect(&with(&[]), &[0u8; 40], "--fs");
    expect(
        &with(&["--fs", "1000", "--window", "0"]),
        &[0u8; 4],
        "window",
    );
    expect(
        &with(&["--format", "csv", "--fs", "1000"]),
        b"x\n1\nhello\n",
        "hello",
    );
    expect(&with(&["--format", "mcap"]), b"not an mcap file", "MCAP");
    expect(
        &["stream", "--fs", "1000", "--rpm", "600"],
        &[0u8; 4000],
        "--bearing",
    );
    expect(
        &["stream", "--fs", "1000", "--bearing", "skf-6205"],
        &[0u8; 4000],
        "shaft speed",
    );
}
