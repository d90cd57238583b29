//! `feeddiag machine calibrate` reproduces the paper's impact test: 272.7 Hz with the
//! half-power band 255.31–282.5 Hz (ζ = 0.0499 by Eq 30 — MODEL.md item 10). The written
//! machine's linearised first mode is within 0.5 % of 272.7 Hz, and a 1 N sweep of that
//! machine peaks within one half-power width of it.

mod common;
use common::feeddiag;

use feeddiag::machine::Machine;
use feeddiag::model::Problem;
use feeddiag::response::{study, Direction, Directions, SweepSpec};

#[test]
fn calibrated_machine_matches_the_impact_test() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("calibrated.toml");
    let (code, json, err) = feeddiag(&[
        "machine",
        "calibrate",
        "--natural-frequency",
        "272.7",
        "--half-power",
        "255.31",
        "282.5",
        "--worktable",
        "-o",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert!((v["damping_ratio"].as_f64().unwrap() - 0.04985).abs() < 1e-4);
    // The file is accepted everywhere --machine is.
    let (code, mjson, err) = feeddiag(&["machine", "--machine", out.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    let mv: serde_json::Value = serde_json::from_str(&mjson).unwrap();
    let f1 = mv["natural_frequencies_hz"][0].as_f64().unwrap();
    assert!((f1 - 272.7).abs() / 272.7 < 0.005, "{f1}");
    // Swept peak at 1 N.
    let m = Machine::load(&out).unwrap();
    let mut p = Problem::liu2023(vec![]);
    p.machine = m;
    p.operating.force_n = 1.0;
    let spec = SweepSpec {
        from_hz: 240.0,
        to_hz: 300.0,
        step_hz: 1.0,
        ..SweepSpec::default()
    };
    let st = study(&p, &spec, Directions::Up, false, &|| ()).unwrap();
    let pk = st
        .points
        .iter()
        .filter(|q| q.direction == Direction::Up)
        .max_by(|a, b| a.rms_m.total_cmp(&b.rms_m))
        .unwrap();
    let width = 282.5 - 255.31;
    assert!(
        (pk.frequency_hz - 272.7).abs() < width,
        "swept peak {} Hz",
        pk.frequency_hz
    );
    let res = st
        .resonances
        .iter()
        .find(|r| r.mode == Some(1))
        .expect("primary of mode 1");
    let w = res.half_power_width_hz.expect("half-power width");
    assert!(
        (res.frequency_hz - 272.7).abs() <= w,
        "{} Hz, width {w}",
        res.frequency_hz
    );
    // The swept half-power width reflects the fitted damping: 2ζf = 27.2 Hz.
    assert!(
        (w / width - 1.0).abs() < 0.25,
        "swept width {w} vs measured {width}"
    );
}

#[test]
fn calibrate_rejects_bad_requests() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("never.toml");
    let o = out.to_str().unwrap();
    for (args, needle) in [
        (
            vec![
                "machine",
                "calibrate",
                "--natural-frequency",
                "272.7",
                "--fit",
                "stiffness,nut-mass",
                "-o",
                o,
            ],
            "nut-mass",
        ),
        (
            vec![
                "machine",
                "calibrate",
                "--natural-frequency",
                "272.7",
                "--fit",
                "damping",
                "-o",
                o,
            ],
            "damping ratio",
        ),
        (
            vec![
                "machine",
                "calibrate",
                "--natural-frequency",
                "272.7",
                "--half-power",
                "290",
                "300",
                "-o",
                o,
            ],
            "half-power",
        ),
        (
            vec![
                "machine",
                "calibrate",
                "--natural-frequency",
                "272.7",
                "--fit",
                "colour",
                "-o",
                o,
            ],
            "colour",
        ),
        (
            vec!["machine", "calibrate", "--frf", "/no/such/frf.csv", "-o", o],
            "/no/such/frf.csv",
        ),
    ] {
        let (code, _, err) = feeddiag(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!out.exists());
    }
}
