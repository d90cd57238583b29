//! `feeddiag eval` on the shipped library: the acceptance figures on cases the
//! matcher was not developed on (seed 2027; the method was developed looking at seed 1),
//! and the report's independence of the thread count.
//!
//! 60 defect and 60 healthy cases at 20 dB, operating points between the grid nodes, one
//! 1 s window each (about 2 s of CPU in release). The larger runs quoted in README.md use
//! other seeds again.

mod common;

use common::feeddiag;
use serde_json::Value;

const LIB: &str = "signatures/liu2023/library.jsonl";

fn eval(extra: &[&str]) -> Value {
    let mut args = vec![
        "eval",
        "--library",
        LIB,
        "--cases",
        "60",
        "--healthy",
        "60",
        "--seed",
        "2027",
        "--snr",
        "20",
        "--json",
    ];
    args.extend_from_slice(extra);
    let (code, out, err) = feeddiag(&args);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str(&out).expect("eval --json prints JSON")
}

#[test]
fn meets_the_acceptance_figures_off_the_grid_at_20_db() {
    let r = eval(&[]);
    let f = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k}: {}", r[k]));
    // Every defect with a drop >= 5 µm detected.
    assert!(r["detection_cases"].as_u64().unwrap() > 30);
    assert_eq!(f("detection_rate"), 1.0);
    // False alarms <= 1 %: none in 60 healthy cases (at a true rate of 1 % this test
    // would still pass with probability 0.55; the larger runs in README.md bound it).
    assert_eq!(f("false_alarm_rate"), 0.0);
    // Median length error <= 0.5 mm.
    let l = &r["length_error_mm"];
    assert!(l["median"].as_f64().unwrap() <= 0.5, "{l}");
    assert!(l["p90"].as_f64().unwrap() <= 1.0, "{l}");
    // Intervals that mean something: most true lengths inside the reported interval.
    assert!(f("length_coverage") >= 0.8, "{}", r["length_coverage"]);
    // Shape accuracy is reported, whatever it is (the note says how poor it is).
    let s = f("shape_accuracy");
    assert!((0.0..=1.0).contains(&s));
    // Every case reported, with its truth.
    let cases = r["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 120);
    let healthy = cases
        .iter()
        .filter(|c| c["case"]["shape"] == "none")
        .count();
    assert_eq!(healthy, 60);
    for c in cases {
        let off = c["case"]["length_mm"].as_f64().unwrap();
        if c["case"]["shape"] != "none" {
            // Off the 1 mm length nodes.
            assert!((off - off.round()).abs() > 1e-6, "{c}");
        }
    }
}

#[test]
fn report_does_not_depend_on_the_thread_count() {
    let run = |threads: &str| {
        feeddiag(&[
            "eval",
            "--library",
            LIB,
            "--cases",
            "8",
            "--healthy",
            "4",
            "--seed",
            "5",
            "--json",
            "--threads",
            threads,
        ])
    };
    let ((c1, one, e1), (c2, two, e2)) = (run("1"), run("2"));
    assert_eq!((c1, c2), (0, 0), "{e1} {e2}");
    assert_eq!(one, two);
}

#[test]
fn writes_the_plot_and_refuses_bad_settings() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("eval.svg");
    let (code, out, err) = feeddiag(&[
        "eval",
        "--library",
        LIB,
        "--cases",
        "4",
        "--healthy",
        "2",
        "--plot",
        svg.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("detection rate"), "{out}");
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg") && text.contains("true length"));

    for (args, needle) in [
        (vec!["--windows", "0"], "windows"),
        (vec!["--threads", "0"], "--threads"),
        (vec!["--cases", "0", "--healthy", "0"], "no cases"),
        (
            vec![
                "--snr",
                "-5",
                "--cases",
                "1",
                "--healthy",
                "0",
                "--windows",
                "0",
            ],
            "--windows",
        ),
        (vec!["--snr", "nan"], "snr"),
    ] {
        let mut a = vec!["eval", "--library", LIB];
        a.extend(args);
        let (code, _, err) = feeddiag(&a);
        assert_eq!(code, 2, "{a:?}: {err}");
        assert!(err.contains(needle), "{a:?}: {err}");
    }
    let missing = dir.path().join("none.jsonl");
    let (code, _, err) = feeddiag(&["eval", "--library", missing.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("none.jsonl"), "{err}");
}
