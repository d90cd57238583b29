//! `feeddiag diagnose FILE --library LIB`: a CSV of x at 10 kHz with the operating point
//! given by flags.

mod common;

use std::fmt::Write as _;
use std::path::Path;

use common::feeddiag;
use feeddiag::library::{DefectNode, DefectShape, Grid};
use feeddiag::simulate::{simulate, Quantity};

const LIB: &str = "signatures/liu2023/library.jsonl";

/// A CSV (header `x`) of the half-sine L = 4.5 mm, depth 0.3 mm defect at 16 rad/s,
/// 120 Hz, 50 N with 30 dB noise.
fn csv(dir: &Path) -> std::path::PathBuf {
    let grid = Grid::load(Path::new("signatures/liu2023/grid.toml")).unwrap();
    let node = DefectNode {
        shape: DefectShape::HalfSine,
        depth_mm: 0.3,
        length_mm: 4.5,
        width_mm: 3.0,
    };
    let problem = grid.problem(&node, 16.0, 120.0, 50.0);
    let traj = simulate(&problem, &grid.simulation_spec()).unwrap();
    let mut rec = traj.record(&problem, Quantity::Displacement).unwrap();
    feeddiag::noise::add_noise(&mut rec.samples, 30.0, 11);
    let mut text = String::from("x\n");
    for x in &rec.samples {
        writeln!(text, "{x:e}").unwrap();
    }
    let p = dir.join("x.csv");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn csv_with_operating_point_flags() {
    let dir = tempfile::tempdir().unwrap();
    let f = csv(dir.path());
    let f = f.to_str().unwrap();
    let point = ["--speed", "16", "--freq", "120", "--force", "50"];
    let mut args = vec!["diagnose", f, "--fs", "10000", "--library", LIB, "--json"];
    args.extend(point);
    args.extend(["--quantity", "displacement"]);
    let (code, out, err) = feeddiag(&args);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    eprintln!("{v:#}");
    assert_eq!(v["defect"], true);
    assert!(v["shape"].is_string());
    for k in ["estimate", "low", "high"] {
        assert!(v["length_mm"][k].is_f64(), "{k}");
        assert!(v["depth_mm"][k].is_f64(), "{k}");
    }
    assert!(v["depth_mm"]["saturated"].is_boolean());
    assert!(v["match_quality"].is_f64());
    let (lo, hi) = (
        v["length_mm"]["low"].as_f64().unwrap(),
        v["length_mm"]["high"].as_f64().unwrap(),
    );
    assert!(lo <= 4.5 && 4.5 <= hi, "{lo}..{hi}");

    // Outside the grid: a clear refusal, exit 2.
    let mut bad = vec!["diagnose", f, "--fs", "10000", "--library", LIB];
    bad.extend(["--speed", "30", "--freq", "120", "--force", "50"]);
    let (code, _, err) = feeddiag(&bad);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("outside the library's grid"), "{err}");

    // Without the operating point: the excitation looked for and the speed estimated
    // from the defect's lines (issue 12b, tacholess; a healthy record's is refused,
    // tests/field.rs), both said.
    let (code, out, err) = feeddiag(&["diagnose", f, "--fs", "10000", "--library", LIB]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("no excitation frequency given"), "{out}");
    assert!(out.contains("estimated from the defect's lines"), "{out}");

    // Text output.
    let mut text = vec!["diagnose", f, "--fs", "10000", "--library", LIB];
    text.extend(point);
    let (code, out, err) = feeddiag(&text);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("defect") && out.contains("warning"), "{out}");
}

/// The same record in millimetres (1000 times the library's metres) is not diagnosed:
/// its level is far off the machine's at that operating point, so the library answers
/// "no good match" (exit 0, a result), and a NaN sample is refused naming the file.
#[test]
fn wrong_units_are_no_match_and_nan_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let f = csv(dir.path());
    let text = std::fs::read_to_string(&f).unwrap();
    let mut mm = String::from("x\n");
    for l in text.lines().skip(1) {
        let x: f64 = l.parse().unwrap();
        writeln!(mm, "{:e}", x * 1e3).unwrap();
    }
    let p = dir.path().join("x_mm.csv");
    std::fs::write(&p, mm).unwrap();
    let args = [
        "diagnose",
        p.to_str().unwrap(),
        "--fs",
        "10000",
        "--library",
        LIB,
        "--speed",
        "16",
        "--freq",
        "120",
        "--force",
        "50",
        "--quantity",
        "displacement",
        "--json",
    ];
    let (code, out, err) = feeddiag(&args);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["no_match"], true, "{}", v["statistic"]);
    assert_eq!(v["match_quality"], 0.0);
    let ratio = v["statistic"]["level_ratio"].as_f64().unwrap();
    assert!((900.0..1100.0).contains(&ratio), "{ratio}");

    let mut bad = text.clone();
    bad = bad.replacen('\n', "\nNaN\n", 2);
    let q = dir.path().join("nan.csv");
    std::fs::write(&q, bad).unwrap();
    let mut a = args.to_vec();
    a[1] = q.to_str().unwrap();
    let (code, out, err) = feeddiag(&a);
    assert_eq!(code, 2, "{out} {err}");
    assert!(err.contains("nan.csv"), "{err}");
}
