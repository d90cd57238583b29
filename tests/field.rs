//! Records as a machine gives them (issue 12): the speed off, slip, no excitation given or
//! none at all, coloured noise, foreign lines, another nut position.
//!
//! Developed on `feeddiag eval` seeds 101–110 and the shipped example; the seeds here
//! (9101–9104) were not used while developing. The larger runs of README.md use 9001+;
//! the heavy test (`--features heavy`) runs the acceptance figures at 100 + 100
//! cases per nuisance.

mod common;

use common::feeddiag;
use serde_json::Value;

const LIB: &str = "signatures/liu2023/library.jsonl";
const HALF_SINE: &str = "signatures/liu2023/examples/half-sine_4.3mm.mcap";

fn json_of(args: &[&str]) -> Value {
    let (code, out, err) = feeddiag(args);
    assert_eq!(code, 0, "{args:?}: {err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{args:?}: {e}: {out}"))
}

fn diagnose(extra: &[&str]) -> Value {
    let mut a = vec!["diagnose", HALF_SINE, "--library", LIB, "--json"];
    a.extend_from_slice(extra);
    json_of(&a)
}

/// The speed 2 % off (16.32 for 16 rad/s): the defect's fundamental is found in the
/// record, the slip it implies reported, and the length right (issue 12's first row
/// said 5.7 mm [4.3, 6.8]).
#[test]
fn speed_two_percent_off_is_measured_and_the_length_holds() {
    let d = diagnose(&["--speed", "16.32"]);
    assert_eq!(d["verdict"], "half-sine", "{d}");
    let slip = d["slip_percent"].as_f64().unwrap();
    // 16/16.32 − 1 = −1.96 % (the model's defect line itself sits 0.12 % below the
    // kinematic BPFO: found at −2.08 %).
    assert!((-2.2..=-1.85).contains(&slip), "{slip}");
    let bpfo = d["bpfo_hz"].as_f64().unwrap();
    // The kinematic BPFO at 16 rad/s (13 balls, d cos α / D of the NTN 7206): 14.126 Hz.
    assert!((bpfo - 14.126).abs() < 0.03, "{bpfo}");
    let implied = d["implied_speed_rad_s"].as_f64().unwrap();
    assert!((implied - 16.0).abs() < 0.05, "{implied}");
    let l = &d["length_mm"];
    let (lo, hi) = (l["low"].as_f64().unwrap(), l["high"].as_f64().unwrap());
    assert!(lo <= 4.3 && 4.3 <= hi, "{l}");
    assert!((l["estimate"].as_f64().unwrap() - 4.3).abs() <= 0.5, "{l}");
}

/// The speed 5 % off: no confident answer — `no_match`, and a warning naming the speed
/// given and the one the lines imply (issue 12 said 9.5 mm).
#[test]
fn speed_five_percent_off_is_refused_with_a_warning() {
    for speed in ["16.8", "15.2"] {
        let d = diagnose(&["--speed", speed]);
        assert_eq!(d["verdict"], "no_match", "{speed}: {d}");
        assert_eq!(d["no_match"], true);
        let w: Vec<&str> = d["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|w| w.as_str())
            .collect();
        let beyond = w
            .iter()
            .find(|w| w.contains("beyond the ±3 % searched"))
            .unwrap_or_else(|| panic!("{speed}: {w:?}"));
        assert!(beyond.contains(&format!("{speed}00 rad/s")), "{beyond}");
        // The lines imply the record's own 16 rad/s (the model's line sits a little
        // below the kinematic BPFO: 0.04 % by the strong lines' own frequencies).
        let implied: f64 = beyond
            .split("imply ")
            .nth(1)
            .and_then(|t| t.split(' ').next())
            .and_then(|t| t.parse().ok())
            .unwrap_or_else(|| panic!("{beyond}"));
        assert!((implied / 16.0 - 1.0).abs() < 0.002, "{beyond}");
        assert_eq!(d["length_mm"]["high"], 0.0, "no size: {d}");
        // No order is called foreign: they are the defect's, at the comb's best.
        assert!(!w.iter().any(|w| w.contains("foreign line")), "{w:?}");
    }
}

/// Without --freq and --force (a CSV without metadata): the excitation is found in the
/// record (120 Hz), and the length is the one found with them.
#[test]
fn excitation_found_when_not_given() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.csv");
    let (code, _, err) = feeddiag(&["convert", HALF_SINE, full.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    // Only the samples and the rate: no speed, no excitation.
    let text = std::fs::read_to_string(&full).unwrap();
    let bare: String = text
        .lines()
        .filter(|l| !l.starts_with('#') || l.contains("sample_rate_hz"))
        .map(|l| format!("{l}\n"))
        .collect();
    let csv = dir.path().join("bare.csv");
    std::fs::write(&csv, bare).unwrap();
    let csv = csv.to_str().unwrap();
    let d = json_of(&["diagnose", csv, "--library", LIB, "--speed", "16", "--json"]);
    assert_eq!(d["verdict"], "half-sine", "{d}");
    let e = &d["excitation"];
    assert_eq!(e["found"], true, "{e}");
    let f = e["frequency_hz"].as_f64().unwrap();
    assert!((f - 120.0).abs() < 0.01, "{f}");
    let l = &d["length_mm"];
    let (lo, hi) = (l["low"].as_f64().unwrap(), l["high"].as_f64().unwrap());
    assert!(lo <= 4.3 && 4.3 <= hi, "{l}");
}

/// F0 = 0 (a machine traversing idle, no excitation at all): found absent, and the
/// defect sized as with the excitation (the order lines do not depend on F0:
/// `cargo run --release --example order_force`); a healthy record stays healthy.
#[test]
fn no_excitation_at_all() {
    use feeddiag::diagnose::matcher::{Matcher, OperatingPoint};
    use feeddiag::library::{DefectNode, DefectShape, Grid, SignatureLibrary};
    use feeddiag::simulate::{simulate, Quantity};
    let library = SignatureLibrary::load(std::path::Path::new(LIB)).unwrap();
    let grid = Grid::load(std::path::Path::new("signatures/liu2023/grid.toml")).unwrap();
    let mut matcher = Matcher::new(&library).unwrap();
    let op = OperatingPoint {
        speed_rad_s: 14.5,
        excitation_hz: f64::NAN,
        force_n: f64::NAN,
        quantity: Quantity::Displacement,
    };
    for (shape, length, seed) in [
        (DefectShape::Triangle, 6.3, 9104),
        (DefectShape::None, 0.0, 9105),
    ] {
        let node = DefectNode {
            shape,
            depth_mm: if shape == DefectShape::None {
                0.0
            } else {
                0.05
            },
            length_mm: length,
            width_mm: if shape == DefectShape::None { 0.0 } else { 3.0 },
        };
        let problem = grid.problem(&node, 14.5, 120.0, 0.0);
        let traj = simulate(&problem, &grid.simulation_spec()).unwrap();
        let mut rec = traj.record(&problem, Quantity::Displacement).unwrap();
        // The noise of a sensor: 1 nm RMS (the record itself is 20–80 nm RMS).
        let mut g = feeddiag::noise::Gaussian::new(seed);
        for x in rec.samples.iter_mut() {
            *x += 1e-9 * g.sample();
        }
        let e = matcher.estimate_record_at(&rec, &op).unwrap();
        let lines = e.lines.as_ref().unwrap();
        assert_eq!(lines.excitation_hz, None, "{lines:?}");
        if shape == DefectShape::None {
            assert!(!e.defect, "{e:?}");
        } else {
            assert!(e.defect && !e.no_match, "{e:?}");
            assert!(
                e.length_mm.low <= length && length <= e.length_mm.high,
                "{:?}",
                e.length_mm
            );
        }
    }
}

fn eval(extra: &[&str], cases: &str, seed: &str) -> Value {
    let mut a = vec![
        "eval",
        "--library",
        LIB,
        "--cases",
        cases,
        "--healthy",
        cases,
        "--seed",
        seed,
        "--json",
    ];
    a.extend_from_slice(extra);
    json_of(&a)
}

fn check(r: &Value, what: &str, coverage: f64, false_alarms: f64) {
    let f = |k: &str| {
        r[k].as_f64()
            .unwrap_or_else(|| panic!("{what}: {k}: {}", r[k]))
    };
    assert_eq!(f("detection_rate"), 1.0, "{what}");
    assert!(
        f("false_alarm_rate") <= false_alarms,
        "{what}: {}",
        r["false_alarm_rate"]
    );
    let l = &r["length_error_mm"];
    assert!(l["median"].as_f64().unwrap() <= 0.5, "{what}: {l}");
    assert!(l["p90"].as_f64().unwrap() <= 1.0, "{what}: {l}");
    assert!(
        f("length_coverage") >= coverage,
        "{what}: {}",
        r["length_coverage"]
    );
}

/// Every nuisance at once (speed ±2 %, pink noise with two foreign tones, F0 uniform in
/// 0–80 N, nut position 0.1–0.7 m), 30 + 30 cases: every defect ≥ 5 µm detected, at
/// most one false alarm in 30 (a smoke test: the README's 200 + 200 runs give the
/// measured rate), the length to the figures (coverage at least 75 % here).
#[test]
fn all_nuisances_at_once() {
    let r = eval(
        &[
            "--speed-error",
            "2",
            "--noise",
            "pink",
            "--tones",
            "2",
            "--force-range",
            "0:80",
            "--nut-position",
            "0.1:0.7",
        ],
        "30",
        "9101",
    );
    check(&r, "all at once", 0.75, 1.0 / 30.0 + 1e-9);
}

/// The speed 5 % off in eval: no confident wrong answer.
#[test]
fn eval_speed_five_percent_off_gives_no_confident_wrong_answer() {
    let r = eval(&["--speed-error", "5:5"], "20", "9102");
    assert_eq!(r["confident_wrong"], 0, "{}", r["confident_wrong"]);
    // Every defect case warned (its lines lie beyond the search).
    let cases = r["cases"].as_array().unwrap();
    let defects: Vec<&Value> = cases
        .iter()
        .filter(|c| c["case"]["shape"] != "none")
        .collect();
    let warned = defects
        .iter()
        .filter(|c| !c["warnings"].as_array().unwrap().is_empty())
        .count();
    assert!(
        warned as f64 >= 0.9 * defects.len() as f64,
        "{warned} of {}",
        defects.len()
    );
}

/// The nuisance flags refuse what they cannot mean, naming the flag.
#[test]
fn nuisance_flags_refuse_bad_values() {
    for (flag, v) in [
        ("--speed-error", "60"),
        ("--speed-error", "3:1"),
        ("--force-range", "-1:5"),
        ("--force-range", "10"),
        ("--nut-position", "0:0.5"),
        ("--nut-position", "a:b"),
    ] {
        let arg = format!("{flag}={v}");
        let (code, out, err) = feeddiag(&["eval", "--library", LIB, "--cases", "1", &arg]);
        assert_eq!(code, 2, "{flag} {v}: {err}");
        assert!(out.is_empty(), "{out}");
        assert!(err.contains(flag), "{flag} {v}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// The acceptance figures of issue 12, per nuisance, 100 + 100 cases each.
#[cfg(feature = "heavy")]
#[test]
fn acceptance_figures_per_nuisance() {
    for (what, extra) in [
        ("speed ±2 %", vec!["--speed-error", "2"]),
        ("pink + 2 tones", vec!["--noise", "pink", "--tones", "2"]),
        ("force 0–80 N", vec!["--force-range", "0:80"]),
        ("nut 0.1–0.7 m", vec!["--nut-position", "0.1:0.7"]),
    ] {
        let r = eval(&extra, "100", "9103");
        check(&r, what, 0.9, 0.0);
    }
}

/// The speed 5 % off, on fresh seeds (issue 12b; developed on eval seed 103 and two
/// simulated records): every defect whose drop is ≥ 5 µm is `no_match` with the warning
/// naming the speed given — none is called healthy with its own lines taken for
/// foreign ones (before the lines' comb was used, 22 of 200 were, seed 9212).
#[test]
fn eval_speed_five_percent_off_every_defect_gets_the_speed_warning() {
    let r = json_of(&[
        "eval",
        "--library",
        LIB,
        "--cases",
        "40",
        "--healthy",
        "0",
        "--seed",
        "9231",
        "--speed-error",
        "5:5",
        "--json",
    ]);
    assert_eq!(r["confident_wrong"], 0, "{}", r["confident_wrong"]);
    let cases = r["cases"].as_array().unwrap();
    let mut n = 0;
    for c in cases {
        if c["case"]["drop_mm"].as_f64().unwrap() < 0.005 {
            continue;
        }
        n += 1;
        let reported = c["case"]["reported_speed_rad_s"].as_f64().unwrap();
        let w: Vec<&str> = c["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|w| w.as_str())
            .collect();
        assert_eq!(c["no_match"], true, "{c}");
        assert!(
            w.iter().any(|w| w.contains("beyond the ±3 % searched")
                && w.contains(&format!("{reported:.3} rad/s"))),
            "{c}"
        );
        assert!(!w.iter().any(|w| w.contains("foreign line")), "{c}");
    }
    assert!(n >= 20, "{n}");
}

/// Two strong lines at orders 1 and 2 of a fundamental 5 % above the kinematic BPFO
/// (a defect whose higher orders are weak, the speed given 5 % low): the capped comb
/// is as high at the kinematic BPFO (both lines within their main lobes there), so
/// only the lines' own frequencies tell it — the search ends `Beyond` at their
/// fundamental, and neither line is called foreign.
#[test]
fn two_strong_lines_off_the_kinematic_orders_are_the_defects_comb() {
    use feeddiag::features::orders::{LineKind, MeasureOptions, OrderPlan, SearchOutcome};
    let (fs, n, base) = (10_000.0, 10_000, 14.126);
    let f = 1.05 * base;
    let mut g = feeddiag::noise::Gaussian::new(9233);
    let x: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 / fs;
            let w = 2.0 * std::f64::consts::PI * f * t;
            500.0 * (2.0 * std::f64::consts::PI * 120.0 * t).sin()
                + 3.0 * (w + 0.3).cos()
                + 1.5 * (2.0 * w - 1.0).cos()
                + 0.1 * g.sample()
        })
        .collect();
    let mut plan = OrderPlan::new(n, fs).unwrap();
    let opts = MeasureOptions {
        search: 0.03,
        excitation_hz: Some(120.0),
        foreign_lines: true,
        local_noise: true,
        ..MeasureOptions::default()
    };
    let (mut scratch, mut out) = (Vec::new(), Vec::new());
    let m = plan
        .measure(&x, fs, base, 8, &opts, &mut scratch, &mut out)
        .unwrap();
    let fu = m.fundamental;
    assert_eq!(fu.outcome, SearchOutcome::Beyond, "{fu:?}");
    assert!((fu.best_hz / f - 1.0).abs() < 2e-4, "{fu:?}");
    assert!(
        !m.lines.iter().any(|l| l.kind == LineKind::Foreign),
        "{:?}",
        m.lines
    );
    // The same lines at 2 % off are found within the search, and measured there.
    let f2 = 1.02 * base;
    let y: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 / fs;
            let w = 2.0 * std::f64::consts::PI * f2 * t;
            3.0 * (w + 0.3).cos() + 1.5 * (2.0 * w - 1.0).cos() + 0.1 * g.sample()
        })
        .collect();
    let m = plan
        .measure(&y, fs, base, 8, &opts, &mut scratch, &mut out)
        .unwrap();
    assert_eq!(
        m.fundamental.outcome,
        SearchOutcome::Found,
        "{:?}",
        m.fundamental
    );
    assert!(
        (m.fundamental.hz / f2 - 1.0).abs() < 2e-4,
        "{:?}",
        m.fundamental
    );
    assert!((out[0].amplitude - 3.0).abs() < 0.05, "{:?}", out[0]);
}

/// A CSV with the samples and the rate only (no speed, no excitation).
fn bare_csv(dir: &std::path::Path, from: &str, name: &str) -> std::path::PathBuf {
    let full = dir.join(format!("{name}-full.csv"));
    let (code, _, err) = feeddiag(&["convert", from, full.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(&full).unwrap();
    let bare: String = text
        .lines()
        .filter(|l| !l.starts_with('#') || l.contains("sample_rate_hz"))
        .map(|l| format!("{l}\n"))
        .collect();
    let csv = dir.join(format!("{name}.csv"));
    std::fs::write(&csv, bare).unwrap();
    csv
}

/// Tacholess (issue 12b): the shipped half-sine record without its speed (nor its
/// excitation) — the speed is estimated from the defect's comb (the model's line sits
/// 0.12 % below the kinematic BPFO of 16 rad/s), reported as `speed_source:
/// estimated`, and the length is the one diagnosed with the speed given; the healthy
/// record's speed is unobservable (no shaft line in this machine, the varying-compliance
/// line far below the noise): refused, exit 2, naming `--speed`.
#[test]
fn tacholess_speed_estimated_from_the_defect_or_refused() {
    let dir = tempfile::tempdir().unwrap();
    let csv = bare_csv(dir.path(), HALF_SINE, "defect");
    let csv = csv.to_str().unwrap();
    let d = json_of(&["diagnose", csv, "--library", LIB, "--json"]);
    assert_eq!(d["speed_source"], "estimated", "{d}");
    let e = &d["speed_estimate"];
    let w = e["speed_rad_s"].as_f64().unwrap();
    assert!((w / 16.0 - 1.0).abs() < 0.005, "{e}");
    assert_eq!(e["method"], "defect_comb");
    assert!(e["statistic"].as_f64().unwrap() > e["threshold"].as_f64().unwrap());
    assert_eq!(d["verdict"], "half-sine", "{d}");
    let l = &d["length_mm"];
    let (lo, hi) = (l["low"].as_f64().unwrap(), l["high"].as_f64().unwrap());
    assert!(lo <= 4.3 && 4.3 <= hi, "{l}");
    let implied = d["implied_speed_rad_s"].as_f64().unwrap();
    assert!((implied - 16.0).abs() < 0.05, "{implied}");
    // Given or from the metadata, it says so.
    let g = json_of(&["diagnose", csv, "--library", LIB, "--speed", "16", "--json"]);
    assert_eq!(g["speed_source"], "given");
    assert!(g["speed_estimate"].is_null());
    assert_eq!(diagnose(&[])["speed_source"], "metadata");
    // Healthy: refused.
    let h = bare_csv(
        dir.path(),
        "signatures/liu2023/examples/healthy.mcap",
        "healthy",
    );
    let (code, out, err) = feeddiag(&["diagnose", h.to_str().unwrap(), "--library", LIB, "--json"]);
    assert_eq!(code, 2, "{err}");
    assert!(out.is_empty(), "{out}");
    assert!(
        err.contains("--speed") && err.contains("cannot be estimated"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

/// Tacholess in eval, fresh seeds: every healthy case refused (its speed is not
/// observable), no defect with a drop ≥ 5 µm refused, the speed within 1 % (p90) and
/// every such defect detected, no false alarm.
#[test]
fn eval_tacholess() {
    let r = eval(&["--tacholess"], "24", "9234");
    let refused: Vec<u64> = r["speed_refused"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(refused[0], 24, "{refused:?}");
    assert_eq!(refused[1], 0, "{refused:?}");
    let s = &r["speed_error_pct"];
    assert!(s["p90"].as_f64().unwrap() <= 1.0, "{s}");
    assert_eq!(
        r["detection_rate"].as_f64().unwrap(),
        1.0,
        "{}",
        r["detection_rate"]
    );
    assert_eq!(r["false_alarm_rate"].as_f64().unwrap(), 0.0);
    assert_eq!(r["confident_wrong"], 0);
}

/// A foreign tone on an order (0.1 Hz off order 3 of BPFO, where its frequency cannot
/// tell it from the order's own line, so it is not masked): the healthy record's fit
/// fails with it (every hypothesis predicts a line tens of dB weaker there), and is made
/// again without order 3 — healthy, not `no_match`, order 3 reported as left out; a
/// defect record with the same tone is sized with its interval holding the length
/// (matcher/outliers.rs; the seeds here, 9351–9352, were not used while developing it).
#[test]
fn a_foreign_tone_on_an_order_is_left_out_of_the_fit() {
    use feeddiag::diagnose::matcher::{Matcher, OperatingPoint};
    use feeddiag::library::{DefectNode, DefectShape, Grid, SignatureLibrary};
    use feeddiag::simulate::{simulate, Quantity};
    let library = SignatureLibrary::load(std::path::Path::new(LIB)).unwrap();
    let grid = Grid::load(std::path::Path::new("signatures/liu2023/grid.toml")).unwrap();
    let mut matcher = Matcher::new(&library).unwrap();
    let op = OperatingPoint {
        speed_rad_s: 14.5,
        excitation_hz: 110.0,
        force_n: 50.0,
        quantity: Quantity::Displacement,
    };
    for (shape, length, seed) in [
        (DefectShape::None, 0.0, 9351),
        (DefectShape::Rectangle, 5.3, 9352),
    ] {
        let healthy = shape == DefectShape::None;
        let node = DefectNode {
            shape,
            depth_mm: if healthy { 0.0 } else { 0.05 },
            length_mm: length,
            width_mm: if healthy { 0.0 } else { 3.0 },
        };
        let problem = grid.problem(&node, 14.5, 110.0, 50.0);
        let traj = simulate(&problem, &grid.simulation_spec()).unwrap();
        let mut rec = traj.record(&problem, Quantity::Displacement).unwrap();
        let n = rec.samples.len() as f64;
        let mean = rec.samples.iter().sum::<f64>() / n;
        let rms = (rec.samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
        // White noise at 20 dB.
        let mut g = feeddiag::noise::Gaussian::new(seed);
        for x in rec.samples.iter_mut() {
            *x += 0.1 * rms * g.sample();
        }
        let clean = matcher.estimate_record_at(&rec, &op).unwrap();
        assert!(!clean.no_match && clean.defect != healthy, "{clean:?}");
        let bpfo = clean.lines.as_ref().unwrap().bpfo_hz;
        // The tone: 5 % of the record's RMS, 0.1 Hz above order 3.
        let (f, fs) = (3.0 * bpfo + 0.1, rec.meta.sample_rate_hz);
        for (i, x) in rec.samples.iter_mut().enumerate() {
            *x += 0.05 * rms * (2.0 * std::f64::consts::PI * f * i as f64 / fs + 0.7).sin();
        }
        let e = matcher.estimate_record_at(&rec, &op).unwrap();
        let lines = e.lines.as_ref().unwrap();
        assert!(!e.no_match, "{e:?}");
        assert_eq!(e.defect, !healthy, "{e:?}");
        assert!(lines.masked_orders.contains(&3), "{lines:?}");
        assert!(
            lines
                .warnings
                .iter()
                .any(|w| w.contains("order 3") && w.contains("left out of the fit")),
            "{lines:?}"
        );
        if !healthy {
            assert!(
                e.length_mm.low <= length && length <= e.length_mm.high,
                "{:?}",
                e.length_mm
            );
        }
    }
}
