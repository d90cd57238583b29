//! Embedding the signature-library diagnosis in a plant pipeline: load the library once,
//! fix the operating point, push the samples as the DAQ delivers them (any chunk size),
//! and read one estimate per analysis window together with the running estimate of all
//! windows so far.
//!
//! `cargo run --release --example embed_library`
//!
//! The stand-in DAQ is the model itself: 4 s of the nut's displacement with a 6.4 mm long,
//! 0.05 mm deep rectangular outer-race defect at 14 rad/s and 50 N at 110 Hz (between the
//! library's nodes), with 20 dB of white noise, delivered in chunks of 1 to 3000 samples.

use std::path::Path;

use feeddiag::diagnose::matcher::{Matcher, OperatingPoint};
use feeddiag::diagnose::stream::{StreamConfig, StreamingDiagnoser};
use feeddiag::library::{DefectNode, DefectShape, Grid, SignatureLibrary};
use feeddiag::simulate::{simulate, Quantity};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("signatures/liu2023");
    // Once, at start-up: the library and its matcher (about 0.3 s).
    let library = SignatureLibrary::load(&dir.join("library.jsonl"))?;
    let op = OperatingPoint {
        speed_rad_s: 14.0,
        excitation_hz: 110.0,
        force_n: 50.0,
        quantity: Quantity::Displacement,
    };
    let matcher = Matcher::new(&library)?;
    // Refuse an operating point outside the grid before any sample arrives.
    matcher.check_operating_point(&op)?;

    // The DAQ's record, simulated.
    let grid = Grid::load(&dir.join("grid.toml"))?;
    let node = DefectNode {
        shape: DefectShape::Rectangle,
        depth_mm: 0.05,
        length_mm: 6.4,
        width_mm: 3.0,
    };
    let problem = grid.problem(&node, op.speed_rad_s, op.excitation_hz, op.force_n);
    let mut spec = grid.simulation_spec();
    spec.duration_s = 4.0;
    let mut record = simulate(&problem, &spec)?
        .record(&problem, Quantity::Displacement)
        .ok_or("no displacement in the simulation")?;
    feeddiag::noise::add_noise(&mut record.samples, 20.0, 1);

    // The pipeline: the stream's metadata (rate, channel) and the library's window.
    let mut diagnoser =
        StreamingDiagnoser::new(record.meta.clone(), StreamConfig::default(), matcher.at(op))?;
    let mut at = 0;
    let mut chunk = 1;
    while at < record.samples.len() {
        let end = (at + chunk).min(record.samples.len());
        for report in diagnoser.push(&record.samples[at..end])? {
            let e = &report.estimate;
            let c = report.combined.as_ref().unwrap_or(e);
            println!(
                "t = {:4.1} s  window: {:9} L {:.1} mm | all windows: {:9} L {:.2} mm [{:.2}, {:.2}], shape share {:.2}",
                report.start_time_s,
                if e.defect { e.shape } else { "healthy" },
                e.length_mm.estimate,
                if c.defect { c.shape } else { "healthy" },
                c.length_mm.estimate,
                c.length_mm.low,
                c.length_mm.high,
                c.shape_share,
            );
        }
        at = end;
        chunk = (chunk * 7 + 13) % 3000 + 1;
    }
    diagnoser.finish()?;
    let summary = diagnoser.summary();
    if let Some(c) = &summary.combined {
        println!(
            "end of stream after {} windows: defect {}, {} (share {:.2}), length {:.2} mm [{:.2}, {:.2}] (truth 6.4 mm, rectangle), depth at least {:.4} mm{}",
            summary.running.windows,
            c.defect,
            c.shape,
            c.shape_share,
            c.length_mm.estimate,
            c.length_mm.low,
            c.length_mm.high,
            c.depth_mm.low,
            if c.depth_mm.saturated { " (saturated)" } else { "" }
        );
    }
    Ok(())
}
