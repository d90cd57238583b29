//! Matching simulated records against the shipped library `signatures/liu2023`
//! (1 s windows, 30 dB noise, noise seeds other than the library's).
//!
//! Measured with the order-line model (Matcher defaults), 2026-12-14:
//! - healthy at 16 rad/s, 120 Hz, seeds 7 and 8: healthy (χ² against the healthy entry
//!   18.4 and 16.0 on 15 components, detection threshold 37.7; match quality 0.24, 0.38).
//! - half-sine L = 4.5 mm, 0.3 mm deep (off the length nodes) at 16/120, seed 11:
//!   detected, length 4.5 [4.3, 4.9] mm, depth saturated (at least 2.4 µm); best shape
//!   rectangle with a share of 0.41: a defect deeper than the saturation depth does not
//!   show its shape (the note and README quote the `feeddiag eval` figures).
//! - the generic feature distance (libraries without order features) measured before:
//!   detected defects at 30 dB, length interval 1–10 mm off the nodes.

use std::path::Path;

use feeddiag::diagnose::matcher::{Estimate, MatchError, Matcher, OperatingPoint};
use feeddiag::library::{DefectNode, DefectShape, Grid, SignatureLibrary};
use feeddiag::simulate::{simulate, Quantity};

fn load() -> (SignatureLibrary, Grid) {
    let lib = SignatureLibrary::load(Path::new("signatures/liu2023/library.jsonl")).unwrap();
    let grid = Grid::load(Path::new("signatures/liu2023/grid.toml")).unwrap();
    (lib, grid)
}

fn op(speed: f64, exc: f64) -> OperatingPoint {
    OperatingPoint {
        speed_rad_s: speed,
        excitation_hz: exc,
        force_n: 50.0,
        quantity: Quantity::Displacement,
    }
}

/// Simulate `node` at (`speed`, `exc`, 50 N) with 30 dB noise of `seed` and match it.
fn run(
    m: &mut Matcher,
    grid: &Grid,
    node: DefectNode,
    speed: f64,
    exc: f64,
    seed: u64,
) -> Estimate {
    let problem = grid.problem(&node, speed, exc, 50.0);
    let traj = simulate(&problem, &grid.simulation_spec()).unwrap();
    let mut rec = traj.record(&problem, Quantity::Displacement).unwrap();
    feeddiag::noise::add_noise(&mut rec.samples, 30.0, seed);
    m.estimate_record_at(&rec, &op(speed, exc)).unwrap()
}

#[test]
fn healthy_and_off_grid_defect() {
    let (lib, grid) = load();
    let mut m = Matcher::new(&lib).unwrap();
    eprintln!(
        "s2 {:?} interp {:?} dref {} top weights {:?}",
        m.replicate_d2(),
        m.interpolation_d2(),
        m.reference_distance(),
        &m.weights()[..10]
    );
    let healthy = DefectNode {
        shape: DefectShape::None,
        depth_mm: 0.0,
        length_mm: 0.0,
        width_mm: 0.0,
    };
    for seed in [7u64, 8] {
        let e = run(&mut m, &grid, healthy, 16.0, 120.0, seed);
        eprintln!("healthy seed {seed}: {e:?}");
        assert!(!e.defect, "{e:?}");
        assert!(!e.no_match, "{e:?}");
    }
    let node = DefectNode {
        shape: DefectShape::HalfSine,
        depth_mm: 0.3,
        length_mm: 4.5,
        width_mm: 3.0,
    };
    let e = run(&mut m, &grid, node, 16.0, 120.0, 11);
    eprintln!("half-sine 4.5/0.3: {e:?}");
    assert!(e.defect, "{e:?}");
    assert!(e.length_mm.low <= 4.5 && 4.5 <= e.length_mm.high, "{e:?}");
    assert!(e.depth_mm.saturated, "{e:?}");
}

#[test]
fn between_nodes_interpolates_and_widens() {
    let (lib, grid) = load();
    let mut m = Matcher::new(&lib).unwrap();
    let node = DefectNode {
        shape: DefectShape::HalfSine,
        depth_mm: 0.3,
        length_mm: 4.5,
        width_mm: 3.0,
    };
    let e = run(&mut m, &grid, node, 14.0, 110.0, 11);
    assert!(e.defect, "{e:?}");
    assert!(e.length_mm.low <= 4.5 && 4.5 <= e.length_mm.high, "{e:?}");
    assert!(e.match_quality < 1.0, "{e:?}");
}

#[test]
fn far_from_everything_is_no_match() {
    let (lib, grid) = load();
    let mut m = Matcher::new(&lib).unwrap();
    let healthy = DefectNode {
        shape: DefectShape::None,
        depth_mm: 0.0,
        length_mm: 0.0,
        width_mm: 0.0,
    };
    let problem = grid.problem(&healthy, 16.0, 120.0, 50.0);
    let traj = simulate(&problem, &grid.simulation_spec()).unwrap();
    let mut rec = traj.record(&problem, Quantity::Displacement).unwrap();
    // A spiky signal of another amplitude: nothing like the machine.
    let mut rng = feeddiag::noise::Gaussian::new(5);
    for (i, x) in rec.samples.iter_mut().enumerate() {
        *x = 1e-4 * rng.sample() + if i % 37 == 0 { 1e-3 } else { 0.0 };
    }
    let e = m.estimate_record_at(&rec, &op(16.0, 120.0)).unwrap();
    eprintln!("{e:?}");
    assert!(e.no_match, "{e:?}");
    assert!(e.match_quality < 0.34, "{e:?}");
}

#[test]
fn streaming_diagnoser_runs_the_matcher_chunk_independently() {
    use feeddiag::diagnose::stream::{StreamConfig, StreamingDiagnoser};
    let (lib, grid) = load();
    let m = Matcher::new(&lib).unwrap().at(op(16.0, 120.0));
    let node = DefectNode {
        shape: DefectShape::HalfSine,
        depth_mm: 0.3,
        length_mm: 4.5,
        width_mm: 3.0,
    };
    let problem = grid.problem(&node, 16.0, 120.0, 50.0);
    let spec = feeddiag::simulate::SimulationSpec {
        duration_s: 2.0,
        ..grid.simulation_spec()
    };
    let traj = simulate(&problem, &spec).unwrap();
    let mut rec = traj.record(&problem, Quantity::Displacement).unwrap();
    feeddiag::noise::add_noise(&mut rec.samples, 30.0, 3);
    let run_chunks = |chunk: usize| {
        let mut d =
            StreamingDiagnoser::new(rec.meta.clone(), StreamConfig::default(), m.clone()).unwrap();
        let mut out = Vec::new();
        for c in rec.samples.chunks(chunk) {
            out.extend(d.push(c).unwrap());
        }
        out.extend(d.finish().unwrap());
        serde_json::to_string(&out).unwrap()
    };
    let whole = run_chunks(rec.samples.len());
    assert_eq!(whole, run_chunks(1));
    assert_eq!(whole, run_chunks(777));
    let v: serde_json::Value = serde_json::from_str(&whole).unwrap();
    assert_eq!(
        v.as_array().unwrap().len(),
        3,
        "2 s, 1 s windows, 0.5 s hop"
    );
    for w in v.as_array().unwrap() {
        assert_eq!(w["estimate"]["defect"], true, "{w}");
    }
}

#[test]
fn outside_grid_is_refused() {
    let (lib, _) = load();
    let m = Matcher::new(&lib).unwrap();
    let v = feeddiag::features::FeatureVector::new(lib.schema().clone());
    for (s, f) in [(25.0, 120.0), (16.0, 90.0), (8.0, 100.0)] {
        let e = m.estimate_features(&v, &op(s, f)).unwrap_err();
        assert!(matches!(e, MatchError::OutsideGrid { .. }), "{e}");
        assert!(e.to_string().contains("outside the library's grid"), "{e}");
    }
    // The order lines do not depend on F0 (issue 12, `examples/order_force.rs`): any
    // force >= 0 is accepted, a negative one refused.
    let mut o = op(16.0, 120.0);
    o.force_n = 80.0;
    assert!(m.check_operating_point(&o).is_ok());
    o.force_n = 0.0;
    assert!(m.check_operating_point(&o).is_ok());
    o.force_n = -5.0;
    assert!(matches!(
        m.estimate_features(&v, &o),
        Err(MatchError::OutsideGrid { .. })
    ));
    o = op(16.0, 120.0);
    o.quantity = Quantity::Velocity;
    assert!(matches!(
        m.estimate_features(&v, &o),
        Err(MatchError::Quantity { .. })
    ));
}

#[test]
#[ignore = "exploration: prints estimates"]
fn explore() {
    let (lib, grid) = load();
    let mut m = Matcher::new(&lib).unwrap();
    for (shape, l, d, s, f) in [
        (DefectShape::HalfSine, 5.0, 0.316227766017, 16.0, 120.0),
        (DefectShape::HalfSine, 4.5, 0.3, 16.0, 120.0),
        (DefectShape::Rectangle, 3.0, 0.1, 16.0, 120.0),
        (DefectShape::HalfSine, 4.5, 0.3, 14.0, 110.0),
        (DefectShape::Triangle, 8.0, 0.05, 20.0, 140.0),
    ] {
        let node = DefectNode {
            shape,
            depth_mm: d,
            length_mm: l,
            width_mm: 3.0,
        };
        for seed in [11u64, 12] {
            let e = run(&mut m, &grid, node, s, f, seed);
            let near: Vec<_> = e
                .nearest
                .iter()
                .map(|n| {
                    (
                        n.shape,
                        n.length_mm,
                        n.depth_mm,
                        (n.distance * 1000.0).round() / 1000.0,
                    )
                })
                .collect();
            eprintln!("{shape:?} L{l} d{d} @{s}/{f} seed {seed}: defect {} {} L {:.2} [{}, {}] d {:.3} [{:.4},{}] sat {} q {:.2} band {} near {:?}", e.defect, e.shape, e.length_mm.estimate, e.length_mm.low, e.length_mm.high, e.depth_mm.estimate, e.depth_mm.low, e.depth_mm.high, e.depth_mm.saturated, e.match_quality, e.band_size, &near[..3]);
        }
    }
}

/// A library without the order features (grids from before them, or built without
/// `orders`) is matched by the generic feature distance: it still detects a deep defect
/// and calls the healthy record healthy, and reports no order statistic.
#[test]
fn library_without_order_features_uses_the_generic_distance() {
    use feeddiag::library::{build_library, BuildOptions};
    let dir = tempfile::tempdir().unwrap();
    let machine = Path::new(env!("CARGO_MANIFEST_DIR")).join("signatures/liu2023/machine.toml");
    std::fs::copy(machine, dir.path().join("machine.toml")).unwrap();
    let text = r#"
machine = "machine.toml"
[simulation]
settle_s = 0.2
duration_s = 0.5
sample_rate_hz = 5000
quantity = "displacement"
rtol = 1e-5
[defects]
shapes = ["none", "rectangle"]
depths_mm = [0.001, 0.01, 0.3, 1.0]
lengths_mm = [3.0, 6.0]
widths_mm = 3.0
[operating]
speeds_rad_s = 16.0
excitations_hz = 120.0
forces_n = 50.0
[noise]
snr_db = 30
seed = 7
"#;
    let grid_path = dir.path().join("grid.toml");
    std::fs::write(&grid_path, text).unwrap();
    let grid = Grid::load(&grid_path).unwrap();
    let out = dir.path().join("lib.jsonl");
    build_library(&grid, &out, &BuildOptions::default(), &|_, _| {}).unwrap();
    let lib = SignatureLibrary::load(&out).unwrap();
    assert!(!lib.schema().names.iter().any(|n| n.starts_with("ord_")));
    let mut m = Matcher::new(&lib).unwrap();
    let at = |node: DefectNode, seed: u64| {
        let problem = grid.problem(&node, 16.0, 120.0, 50.0);
        let traj = simulate(&problem, &grid.simulation_spec()).unwrap();
        let mut rec = traj.record(&problem, Quantity::Displacement).unwrap();
        feeddiag::noise::add_noise(&mut rec.samples, 30.0, seed);
        rec
    };
    let deep = at(
        DefectNode {
            shape: DefectShape::Rectangle,
            depth_mm: 0.5,
            length_mm: 6.0,
            width_mm: 3.0,
        },
        101,
    );
    let e = m.estimate_record_at(&deep, &op(16.0, 120.0)).unwrap();
    assert!(e.statistic.is_none(), "{e:?}");
    assert!(e.defect, "{e:?}");
    let healthy = at(
        DefectNode {
            shape: DefectShape::None,
            depth_mm: 0.0,
            length_mm: 0.0,
            width_mm: 0.0,
        },
        102,
    );
    let e = m.estimate_record_at(&healthy, &op(16.0, 120.0)).unwrap();
    assert!(!e.defect, "{e:?}");
}
