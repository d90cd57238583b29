//! Accelerometer records against the shipped accelerometer library
//! `signatures/liu2023/library-acceleration.jsonl` (issue 11): the squared-envelope
//! signature, the level check on the excitation's line, and records at DAQ rates other
//! than the library's, resampled before their features.
//!
//! Seeds here (9301–9399) were not used while the method was developed (201–210).

mod common;

use std::path::Path;

use feeddiag::diagnose::eval::{EvalSpec, Evaluation};
use feeddiag::diagnose::matcher::{Estimate, Matcher, OperatingPoint};
use feeddiag::library::{DefectNode, DefectShape, Grid, SignatureLibrary};
use feeddiag::record::Record;
use feeddiag::simulate::{simulate, Quantity};

const LIB: &str = "signatures/liu2023/library-acceleration.jsonl";
const GRID: &str = "signatures/liu2023/grid-acceleration.toml";

fn load() -> (SignatureLibrary, Grid) {
    let lib = SignatureLibrary::load(Path::new(LIB)).unwrap();
    let grid = Grid::load(Path::new(GRID)).unwrap();
    (lib, grid)
}

fn op(speed: f64, exc: f64) -> OperatingPoint {
    OperatingPoint {
        speed_rad_s: speed,
        excitation_hz: exc,
        force_n: 50.0,
        quantity: Quantity::Acceleration,
    }
}

/// The nut's acceleration for `node` at (`speed`, `exc`, 50 N), sampled at `fs`, with
/// 20 dB noise of `seed`.
fn record(grid: &Grid, node: DefectNode, speed: f64, exc: f64, fs: f64, seed: u64) -> Record {
    let problem = grid.problem(&node, speed, exc, 50.0);
    let mut spec = grid.simulation_spec();
    spec.sample_rate_hz = fs;
    let traj = simulate(&problem, &spec).unwrap();
    let mut rec = traj.record(&problem, Quantity::Acceleration).unwrap();
    feeddiag::noise::add_noise(&mut rec.samples, 20.0, seed);
    rec
}

fn rect(depth_mm: f64, length_mm: f64) -> DefectNode {
    DefectNode {
        shape: DefectShape::Rectangle,
        depth_mm,
        length_mm,
        width_mm: 3.0,
    }
}

fn estimate(m: &mut Matcher, rec: &Record, speed: f64, exc: f64) -> Estimate {
    m.estimate_record_at(rec, &op(speed, exc)).unwrap()
}

/// A deep defect doubles the acceleration's RMS (the edges ring the structure): the
/// level check on the excitation's line still takes it, and refuses the same record in
/// mm/s² (a unit 1000× off) and a gain of 3.
#[test]
fn level_check_takes_deep_defects_and_refuses_another_unit() {
    let (lib, grid) = load();
    let mut m = Matcher::new(&lib).unwrap();
    let (speed, exc) = (15.3, 127.0);
    let rec = record(&grid, rect(0.5, 6.3), speed, exc, 10_000.0, 9301);
    let healthy = record(
        &grid,
        DefectNode {
            shape: DefectShape::None,
            depth_mm: 0.0,
            length_mm: 0.0,
            width_mm: 0.0,
        },
        speed,
        exc,
        10_000.0,
        9302,
    );
    let rms = |r: &Record| (r.samples.iter().map(|v| v * v).sum::<f64>() / r.len() as f64).sqrt();
    // The RMS check this replaces: the defect's own impacts take the record's RMS far
    // from the healthy one's.
    assert!(
        rms(&rec) > 1.5 * rms(&healthy),
        "{} {}",
        rms(&rec),
        rms(&healthy)
    );
    let e = estimate(&mut m, &rec, speed, exc);
    assert!(e.defect && !e.no_match, "{e:?}");
    let ratio = e.statistic.unwrap().level_ratio;
    assert!((ratio - 1.0).abs() < 0.1, "level ratio {ratio}");
    for gain in [1000.0, 3.0, 1.0 / 3.0] {
        let mut scaled = rec.clone();
        scaled.samples.iter_mut().for_each(|v| *v *= gain);
        let e = estimate(&mut m, &scaled, speed, exc);
        assert!(e.no_match, "gain {gain}: {e:?}");
        assert_eq!(e.match_quality, 0.0);
    }
}

/// A shallow ramped triangle (10 µm × 9 mm at 12.5 rad/s) hardly rings the ≈ 2 kHz mode
/// the length block demodulates; the detection band (the squared envelope of 300–1000
/// Hz, the first mode) reads it far above the healthy entry's threshold, and a healthy
/// record at the same operating point stays under it (fourth pass; seeds 9311–9314).
#[test]
fn detection_band_takes_a_shallow_ramped_triangle() {
    let (lib, grid) = load();
    let mut m = Matcher::new(&lib).unwrap();
    let (speed, exc) = (12.5, 131.0);
    let tri = DefectNode {
        shape: DefectShape::Triangle,
        depth_mm: 0.01,
        length_mm: 9.0,
        width_mm: 3.0,
    };
    let none = DefectNode {
        shape: DefectShape::None,
        depth_mm: 0.0,
        length_mm: 0.0,
        width_mm: 0.0,
    };
    for seed in [9311, 9312] {
        let e = estimate(
            &mut m,
            &record(&grid, tri, speed, exc, 10_000.0, seed),
            speed,
            exc,
        );
        let s = e.statistic.unwrap();
        assert!(s.band_t > 3.0 * s.band_threshold, "seed {seed}: {s:?}");
        assert!(e.defect, "seed {seed}: {e:?}");
    }
    for seed in [9313, 9314] {
        let e = estimate(
            &mut m,
            &record(&grid, none, speed, exc, 10_000.0, seed),
            speed,
            exc,
        );
        let s = e.statistic.unwrap();
        assert!(s.band_t < s.band_threshold, "seed {seed}: {s:?}");
        assert!(!e.defect, "seed {seed}: {e:?}");
    }
}

/// The same case recorded at 25.6 and 48 kHz, resampled to the library's 10 kHz: the
/// estimates agree with the library-rate one within its interval.
#[test]
fn other_record_rates_give_the_library_rate_answer() {
    let (lib, grid) = load();
    let mut m = Matcher::new(&lib).unwrap();
    let (speed, exc) = (17.1, 112.0);
    let node = rect(0.2, 4.7);
    let base = estimate(
        &mut m,
        &record(&grid, node, speed, exc, 10_000.0, 9311),
        speed,
        exc,
    );
    assert!(base.defect && !base.no_match, "{base:?}");
    assert!(
        base.length_mm.low <= 4.7 && 4.7 <= base.length_mm.high,
        "{base:?}"
    );
    for fs in [25_600.0, 48_000.0, 12_800.0] {
        let rec = record(&grid, node, speed, exc, fs, 9311);
        assert_eq!(rec.len(), (fs as usize).max(1), "a 1 s window at {fs} Hz");
        let e = estimate(&mut m, &rec, speed, exc);
        assert!(e.defect && !e.no_match, "{fs}: {e:?}");
        let l = e.length_mm.estimate;
        assert!(
            base.length_mm.low <= l && l <= base.length_mm.high,
            "{fs} Hz: {l} mm outside the 10 kHz interval {:?}",
            base.length_mm
        );
        assert!(
            e.length_mm.low <= 4.7 && 4.7 <= e.length_mm.high,
            "{fs}: {e:?}"
        );
    }
    // A window of the wrong length at another rate is refused, not resampled blindly.
    let mut short = record(&grid, node, speed, exc, 25_600.0, 9312);
    short.samples.truncate(25_000);
    assert!(m.estimate_record_at(&short, &op(speed, exc)).is_err());
}

/// A small `feeddiag eval` of the accelerometer library at the library's rate and at
/// 25.6 kHz (engine API; the README's figures are the larger runs).
#[test]
fn eval_detects_and_sizes_at_20_db() {
    let (lib, _) = load();
    for fs in [None, Some(25_600.0)] {
        let spec = EvalSpec {
            cases: 24,
            healthy: 24,
            seed: 9321,
            record_rate_hz: fs,
            ..EvalSpec::default()
        };
        let r = Evaluation::new(&lib, spec).unwrap().run().unwrap();
        eprintln!(
            "{fs:?}: detection {} ({} cases), false alarms {}, length {:?}, coverage {}, no match {}",
            r.detection_rate,
            r.detection_cases,
            r.false_alarm_rate,
            r.length_error_mm,
            r.length_coverage,
            r.no_match_rate
        );
        assert!(r.detection_cases >= 10);
        assert!(r.detection_rate >= 0.9, "{}", r.detection_rate);
        assert!(r.false_alarm_rate <= 1.0 / 24.0, "{}", r.false_alarm_rate);
        assert!(r.length_error_mm.median <= 0.5, "{:?}", r.length_error_mm);
        assert!(r.length_coverage >= 0.8, "{}", r.length_coverage);
        assert!(r.no_match_rate <= 0.1, "{}", r.no_match_rate);
    }
}

/// The shipped example, recorded at 25.6 kHz, through `feeddiag diagnose` against the
/// 10 kHz accelerometer library, and a mm/s² copy of it through `stream` refused as no
/// match; a quantity that is not the library's is refused by `eval --quantity`.
#[test]
fn cli_diagnoses_the_25_6_khz_example_and_refuses_another_unit() {
    let (code, out, err) = common::feeddiag(&[
        "diagnose",
        "signatures/liu2023/examples/rectangle_6.2mm_acceleration_25.6kHz.mcap",
        "--library",
        LIB,
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["defect"], true, "{v}");
    let l = &v["length_mm"];
    let (lo, hi) = (l["low"].as_f64().unwrap(), l["high"].as_f64().unwrap());
    assert!(lo <= 6.2 && 6.2 <= hi, "{l}");
    // 1.4 mm wide since the phase reference of the accelerometer's blocks is fitted
    // (matcher, "Phase reference"): the interval holds the truth in 98 % of eval cases
    // instead of 92 %, and this record's runs to 7.4 mm.
    assert!(hi - lo <= 1.5, "{l}");
    let (code, _, err) = common::feeddiag(&[
        "eval",
        "--library",
        LIB,
        "--cases",
        "1",
        "--healthy",
        "0",
        "--quantity",
        "displacement",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--quantity displacement") && err.contains("acceleration"),
        "{err}"
    );
}

/// Heavy: 300 + 300 cases at the library's rate and at 48 kHz, seeds never used while
/// developing; the figures README.md quotes for the larger runs, as lower bounds.
#[cfg(feature = "heavy")]
#[test]
fn heavy_eval_of_the_accelerometer_library() {
    let (lib, _) = load();
    for (fs, seed) in [(None, 9331), (Some(48_000.0), 9332)] {
        let spec = EvalSpec {
            cases: 300,
            healthy: 300,
            seed,
            record_rate_hz: fs,
            ..EvalSpec::default()
        };
        let r = Evaluation::new(&lib, spec).unwrap().run().unwrap();
        assert!(r.detection_rate >= 0.98, "{}", r.detection_rate);
        assert!(r.false_alarm_rate <= 0.01, "{}", r.false_alarm_rate);
        assert!(r.length_error_mm.median <= 0.5, "{:?}", r.length_error_mm);
        assert!(r.length_coverage >= 0.85, "{}", r.length_coverage);
        assert!(r.no_match_rate <= 0.05, "{}", r.no_match_rate);
    }
}
