//! The `features`, `diagnose` and `bearings` commands end to end: JSON keys scripts rely
//! on, the SVG plot, and bad input exiting 2 with a message, never a panic.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_feeddiag"))
}

fn data(file: &str) -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data")
        .join(file);
    if p.is_file() {
        Some(p)
    } else {
        eprintln!(
            "skipping: {} not found (the CWRU/MFPT data set)",
            p.display()
        );
        None
    }
}

fn run(args: &[&str], file: &Path) -> Output {
    bin()
        .arg(args[0])
        .arg(file)
        .args(&args[1..])
        .output()
        .unwrap()
}

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout.clone()).unwrap();
    assert_eq!(
        text.trim_end().lines().count(),
        1,
        "exactly one JSON document"
    );
    serde_json::from_str(&text).unwrap()
}

#[test]
fn features_json_has_the_keys_scripts_rely_on() {
    let Some(f) = data("cwru/105.mat") else {
        return;
    };
    let v = json(&run(&["features", "--json", "--bearing", "skf-6205"], &f));
    for k in [
        "kurtosis",
        "rms",
        "crest_factor",
        "ptp",
        "env_bpfi_h1_db",
        "features",
        "fault_frequencies_hz",
    ] {
        assert!(!v[k].is_null(), "{k}");
    }
    assert!((v["kurtosis"].as_f64().unwrap() / 5.4 - 1.0).abs() < 0.01);
    assert_eq!(v["units"], "g");
    assert_eq!(v["feature_units"]["rms"], "g");
    // Without a bearing: time features and the band only.
    let v = json(&run(&["features", "--json"], &f));
    assert!(v["kurtosis"].is_number() && v["env_bpfo_h1_db"].is_null());
    // Opt-in spectra.
    let v = json(&run(&["features", "--json", "--spectra"], &f));
    for k in [
        "amplitude_spectrum",
        "welch_psd",
        "spectral_kurtosis",
        "envelope_spectrum",
    ] {
        assert!(
            v["spectra"][k]["values"]
                .as_array()
                .is_some_and(|a| a.len() > 100),
            "{k}"
        );
        assert!(
            v["spectra"][k]["resolution_hz"]
                .as_f64()
                .is_some_and(|r| r > 0.0),
            "{k}"
        );
    }
}

#[test]
fn diagnose_json_and_plot() {
    let Some(f) = data("cwru/130.mat") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("env.svg");
    let v = json(&run(
        &[
            "diagnose",
            "--json",
            "--bearing",
            "skf-6205",
            "--plot",
            svg.to_str().unwrap(),
        ],
        &f,
    ));
    assert_eq!(v["fault"], "outer_race");
    let c = v["confidence"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&c));
    let ev = v["evidence"].as_array().unwrap();
    assert!(!ev.is_empty() && ev[0]["harmonics"].as_array().unwrap().len() == 3);
    assert!(ev[0]["band"]["high_hz"].is_number() && v["severity"]["level"].is_string());
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg") && text.contains("BPFO"));
}

#[test]
fn diagnose_3005_needs_and_takes_rpm() {
    let Some(f) = data("cwru/3005.mat") else {
        return;
    };
    let out = run(&["diagnose", "--json", "--bearing", "skf-6205"], &f);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--rpm"));
    assert!(out.stdout.is_empty());
    let v = json(&run(
        &[
            "diagnose",
            "--json",
            "--bearing",
            "skf-6205",
            "--rpm",
            "1797",
        ],
        &f,
    ));
    assert_eq!(v["fault"], "rolling_element");
}

#[test]
fn bearings_lists_the_catalogue() {
    let out = bin().args(["bearings", "--json"]).output().unwrap();
    let v = json(&out);
    let names: Vec<&str> = v["bearings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["ntn-7206", "skf-6205", "skf-6203", "mfpt-nice"]);
    assert!(bin().arg("bearings").output().unwrap().status.success());
}

fn expect_exit_2(args: &[&str], file: &Path, what: &str) {
    let out = run(args, file);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{what}: {err}");
    assert!(err.contains("error"), "{what}: {err}");
    assert!(!err.contains("panic"), "{what}: {err}");
}

#[test]
fn bad_input_exits_2_with_a_message() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str, bytes: &[u8]| {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        path
    };
    let empty = p("empty.mat", b"");
    let garbage = p("garbage.mat", &[0xAB; 300]);
    let text = p("words.csv", b"x\nhello\nworld\n");
    let nan = p("nan.csv", b"x\n1\nNaN\n2\n");
    let short = p("short.csv", b"x\n1\n2\n3\n");
    let long: String = std::iter::once("x\n".to_string())
        .chain((0..2000).map(|i| format!("{}\n", (i as f64 * 0.3).sin())))
        .collect();
    let fine = p("fine.csv", long.as_bytes());
    let missing = dir.path().join("absent.mat");
    for cmd in ["features", "diagnose"] {
        let b = ["--bearing", "skf-6205", "--rpm", "1797", "--fs", "12000"];
        let args: Vec<&str> = std::iter::once(cmd).chain(b).collect();
        expect_exit_2(&args, &empty, "empty");
        expect_exit_2(&args, &garbage, "garbage");
        expect_exit_2(&args, &text, "non-numeric");
        expect_exit_2(&args, &nan, "NaN");
        expect_exit_2(&args, &short, "too short");
        expect_exit_2(&args, &missing, "missing");
        if let Some(real) = data("cwru/105.mat") {
            let bytes = std::fs::read(real).unwrap();
            let truncated = p("truncated.mat", &bytes[..bytes.len() / 3]);
            expect_exit_2(&args, &truncated, "truncated");
        }
    }
    expect_exit_2(
        &["diagnose", "--bearing", "nope", "--fs", "1000"],
        &fine,
        "unknown bearing",
    );
    expect_exit_2(
        &["diagnose", "--fs", "1000", "--rpm", "600"],
        &fine,
        "no bearing",
    );
    expect_exit_2(
        &["diagnose", "--bearing", "skf-6205", "--fs", "1000"],
        &fine,
        "no speed",
    );
    expect_exit_2(
        &[
            "diagnose",
            "--bearing",
            "skf-6205",
            "--fs",
            "1000",
            "--rpm",
            "-5",
        ],
        &fine,
        "negative rpm",
    );
    expect_exit_2(
        &["features", "--fs", "1000", "--band", "9:x"],
        &fine,
        "bad band",
    );
    expect_exit_2(
        &["features", "--fs", "1000", "--band", "100:900"],
        &fine,
        "band above Nyquist",
    );
    expect_exit_2(
        &["features", "--fs", "1000", "--harmonics", "0"],
        &fine,
        "zero harmonics",
    );
    expect_exit_2(
        &[
            "diagnose",
            "--bearing",
            "skf-6205",
            "--fs",
            "1000",
            "--rpm",
            "600",
            "--plot",
            "x.png",
        ],
        &fine,
        "png plot",
    );
    expect_exit_2(
        &[
            "features",
            "--fs",
            "1000",
            "--balls",
            "9",
            "--ball-diameter",
            "50",
            "--pitch-diameter",
            "39",
            "--rpm",
            "600",
        ],
        &fine,
        "unphysical geometry",
    );
    // A custom geometry works.
    let ok = run(
        &[
            "features",
            "--json",
            "--fs",
            "1000",
            "--balls",
            "9",
            "--ball-diameter",
            "7.94",
            "--pitch-diameter",
            "39.04",
            "--rpm",
            "600",
        ],
        &fine,
    );
    assert!(json(&ok)["env_bpfo_h1_db"].is_number());
}

/// A dead channel (a constant, or a few stuck values) gives features of rounding: crest
/// factor 1, kurtosis 1. `features` says so, whole or in windows; a live signal does not.
#[test]
fn features_of_a_dead_channel_are_flagged() {
    let dir = std::env::temp_dir().join(format!("feeddiag_dead_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let dead = dir.join("dead.csv");
    let live = dir.join("live.csv");
    let mut d = String::from("x\n");
    let mut l = String::from("x\n");
    for i in 0..20_000 {
        d.push_str("0.001\n");
        // A sine plus a deterministic irrational-step sequence: many distinct values.
        let t = i as f64 / 10_000.0;
        let v = (2.0 * std::f64::consts::PI * 97.0 * t).sin()
            + ((i as f64 * 0.618_034) % 1.0 - 0.5) * 0.1;
        l.push_str(&format!("{v}\n"));
    }
    std::fs::write(&dead, d).unwrap();
    std::fs::write(&live, l).unwrap();
    for extra in [&[][..], &["--window", "0.5"][..]] {
        let mut args = vec!["features", "--fs", "10000"];
        args.extend_from_slice(extra);
        let out = run(&args, &dead);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("no signal") && err.contains("not a vibration"),
            "{extra:?}: {err}"
        );
        let out = run(&args, &live);
        assert!(out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("no signal"), "{extra:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
