//! Measurement behind the matcher's treatment of the excitation amplitude F0 (issue 12):
//! how much the order-line components of a defect's signature change with F0 (and with
//! the excitation frequency), against the noise of one component at 20 dB.
//!
//! `cargo run --release --example order_force`
//!
//! For a few defects at 16 rad/s, each simulated noise-free at F0 = 0, 25, 50, 80 N (at
//! 120 Hz) and at 50 N at 100 and 140 Hz, the order lines are measured as the library
//! measures them (at the kinematic BPFO, the excitation's harmonics subtracted) and
//! compared with those at the library's point (50 N, 120 Hz): the RMS difference over
//! the components, relative to the components' RMS and to `σ_c` of the same record at
//! 20 dB.

use std::path::Path;

use feeddiag::features::FeatureExtractor;
use feeddiag::library::{DefectNode, DefectShape, Grid, SignatureLibrary};
use feeddiag::simulate::simulate;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("signatures/liu2023");
    let library = SignatureLibrary::load(&dir.join("library.jsonl"))?;
    let grid = Grid::load(&dir.join("grid.toml"))?;
    let names: Vec<String> = std::iter::once("ord_bpfo_k1_amp".to_string())
        .chain((2..=8).flat_map(|k| [format!("ord_bpfo_k{k}_re"), format!("ord_bpfo_k{k}_im")]))
        .collect();
    let comps = |node: &DefectNode,
                 exc: f64,
                 force: f64|
     -> Result<(Vec<f64>, f64), Box<dyn std::error::Error>> {
        let problem = grid.problem(node, 16.0, exc, force);
        let traj = simulate(&problem, &grid.simulation_spec())?;
        let mut rec = traj
            .record(&problem, grid.spec.simulation.quantity)
            .ok_or("no record")?;
        rec.meta.shaft_speed_hz = Some(16.0 / (2.0 * std::f64::consts::PI));
        rec.meta.excitation = Some(feeddiag::record::Excitation {
            frequency_hz: exc,
            force_n: force,
        });
        let mut ex = FeatureExtractor::for_record(library.feature_config().clone(), &rec)?;
        let v = ex.extract(&rec)?;
        let y = names.iter().map(|n| v.get(n).unwrap_or(f64::NAN)).collect();
        let n = rec.samples.len() as f64;
        let m = rec.samples.iter().sum::<f64>() / n;
        let rms = (rec.samples.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n).sqrt();
        Ok((y, rms))
    };
    println!("shape       L mm  depth mm  case          rel.diff  diff/σc(20 dB at 50 N)  rms nm");
    for (shape, l, d) in [
        (DefectShape::None, 0.0, 0.0),
        (DefectShape::HalfSine, 4.3, 0.1),
        (DefectShape::Rectangle, 2.0, 0.002),
        (DefectShape::Triangle, 8.0, 0.01),
    ] {
        let node = DefectNode {
            shape,
            depth_mm: d,
            length_mm: l,
            width_mm: if shape == DefectShape::None { 0.0 } else { 3.0 },
        };
        let (y0, rms0) = comps(&node, 120.0, 50.0)?;
        // σ_c at 20 dB: 3σ²/n for Hann, σ = rms/10.
        let sc = (3.0 * (rms0 / 10.0).powi(2) / grid.window_samples() as f64).sqrt();
        let ms = |v: &[f64]| {
            let (s, k) = v
                .iter()
                .filter(|x| x.is_finite())
                .fold((0.0, 0), |(s, k), x| (s + x * x, k + 1));
            (s / k.max(1) as f64).sqrt()
        };
        for (label, exc, force) in [
            ("F0 0 N", 120.0, 0.0),
            ("F0 25 N", 120.0, 25.0),
            ("F0 80 N", 120.0, 80.0),
            ("100 Hz", 100.0, 50.0),
            ("140 Hz", 140.0, 50.0),
        ] {
            let (y, rms) = comps(&node, exc, force)?;
            let diff: Vec<f64> = y.iter().zip(&y0).map(|(a, b)| a - b).collect();
            println!(
                "{:<10} {:>5} {:>8} {:<12} {:>9.4} {:>10.3} {:>12.2}",
                shape.name(),
                l,
                d,
                label,
                ms(&diff) / ms(&y0).max(1e-300),
                ms(&diff) / sc,
                rms * 1e9
            );
        }
    }
    Ok(())
}
