//! A long f32le stream of simulated displacement on stdout, for `feeddiag stream`
//! memory and throughput runs (`scripts/stream_rss.sh`), without holding the stream.
//!
//! One second of the liu2023 machine with a 4 mm × 0.05 mm rectangular defect at
//! 16 rad/s, 120 Hz, 50 N (10 kHz, the shipped library's grid node) is simulated once;
//! second `k` of the stream is that second with fresh 20 dB white noise of seed `k`. Memory:
//! the one clean second, one noisy copy and the write buffer.
//!
//! `cargo run --release --example f32le_source -- SECONDS > samples.f32le`

use std::io::Write;
use std::path::Path;

use feeddiag::library::{DefectNode, DefectShape, Grid};
use feeddiag::simulate::{simulate, Quantity};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let arg = std::env::args().nth(1).unwrap_or_else(|| "60".into());
    let seconds: u64 = arg
        .parse()
        .map_err(|_| format!("SECONDS '{arg}': expected a whole number of seconds"))?;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("signatures/liu2023");
    let grid = Grid::load(&dir.join("grid.toml"))?;
    let node = DefectNode {
        shape: DefectShape::Rectangle,
        depth_mm: 0.05,
        length_mm: 4.0,
        width_mm: 3.0,
    };
    let problem = grid.problem(&node, 16.0, 120.0, 50.0);
    let mut spec = grid.simulation_spec();
    spec.duration_s = 1.0;
    let clean = simulate(&problem, &spec)?
        .record(&problem, Quantity::Displacement)
        .ok_or("no displacement output")?
        .samples;
    let mut noisy = clean.clone();
    let mut bytes = Vec::with_capacity(4 * clean.len());
    let mut out = std::io::stdout().lock();
    for k in 0..seconds {
        noisy.copy_from_slice(&clean);
        feeddiag::noise::add_noise(&mut noisy, 20.0, k);
        bytes.clear();
        bytes.extend(noisy.iter().flat_map(|&v| (v as f32).to_le_bytes()));
        match out.write_all(&bytes) {
            Ok(()) => {}
            // The reader stopped: so do we.
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => return Ok(()),
            Err(e) => return Err(e.into()),
        }
    }
    out.flush()?;
    Ok(())
}
