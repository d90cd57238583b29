//! Matching simulated records against the shipped library `signatures/liu2023`.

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
        "s2 {:?} dref {} top weights {:?}",
        m.replicate_d2(),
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
fn outside_grid_is_refused() {
    let (lib, _) = load();
    let m = Matcher::new(&lib).unwrap();
    let v = feeddiag::features::FeatureVector::new(lib.schema().clone());
    for (s, f) in [(25.0, 120.0), (16.0, 90.0), (8.0, 100.0)] {
        let e = m.estimate_features(&v, &op(s, f)).unwrap_err();
        assert!(matches!(e, MatchError::OutsideGrid { .. }), "{e}");
        assert!(e.to_string().contains("outside the library's grid"), "{e}");
    }
    let mut o = op(16.0, 120.0);
    o.force_n = 80.0;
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
