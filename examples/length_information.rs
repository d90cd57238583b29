//! How much a record can tell about a defect's length at all: the ideal observer's
//! bound (Cramér–Rao) on the length from one 1 s window at 20 dB, for the nut's
//! displacement and for its acceleration (issue 11).
//!
//! `cargo run --release --example length_information [-- SNR_DB]`
//!
//! For each defect the record is simulated noise-free as the libraries' entries are
//! (`grid.toml` / `grid-acceleration.toml`: 0.5 s settle, 1 s at 10 kHz, 16 rad/s,
//! 120 Hz at 50 N), and again with the length and the depth moved a little. With white
//! noise of variance `σ² = var(x) / 10^(SNR/10)` (what `feeddiag eval --snr` adds), the
//! Fisher information of the whole waveform about `θ = (L, ln d)` is
//! `I = Jᵀ J / σ²`, `J` the central-difference derivatives of the samples (±0.1 mm,
//! ±5 % in depth, ±0.002 rad in the defect's angle θ0). `σ_L = sqrt((I⁻¹)_LL)` is the
//! least standard error of *any* unbiased estimate of the length from this window, the
//! depth and the defect's angle (when its pulses come, relative to the excitation and
//! the window: a real record does not tell it) being unknown too; `σ_L|d,θ` is the same
//! with both known, which only a simulation knows. The observer is otherwise ideal: it
//! knows the speed, the excitation and the shape, so real methods do worse. Where
//! `σ_L` exceeds about 0.4 mm, a 90th-percentile error of 1 mm is out of reach at that
//! SNR for every method (|error| > 1.645 σ in 10 % of cases for a Gaussian estimate).

use std::path::Path;

use feeddiag::library::{DefectNode, DefectShape, Grid};
use feeddiag::simulate::simulate;

type C64 = realfft::num_complex::Complex<f64>;

/// Bands of the per-band bounds, Hz.
const BANDS: [(f64, f64); 4] = [
    (0.0, 300.0),
    (300.0, 1000.0),
    (1000.0, 3000.0),
    (3000.0, 5000.0),
];

/// The mean-removed samples of a noise-free simulation of `node` on `grid`'s settings.
fn samples(
    grid: &Grid,
    node: &DefectNode,
    angle_shift_rad: f64,
) -> Result<Vec<f64>, Box<dyn std::error::Error>> {
    let mut problem = grid.problem(node, 16.0, 120.0, 50.0);
    let z = f64::from(problem.machine.bearing.balls_per_row);
    for d in &mut problem.defects {
        d.start_angle_rad = Some(std::f64::consts::PI / z + angle_shift_rad);
    }
    let traj = simulate(&problem, &grid.simulation_spec())?;
    let rec = traj
        .record(&problem, grid.spec.simulation.quantity)
        .ok_or("no record of the grid's quantity")?;
    let m = rec.samples.iter().sum::<f64>() / rec.samples.len() as f64;
    Ok(rec.samples.iter().map(|x| x - m).collect())
}

fn node(shape: DefectShape, length_mm: f64, depth_mm: f64) -> DefectNode {
    DefectNode {
        shape,
        depth_mm,
        length_mm,
        width_mm: 3.0,
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let snr_db: f64 = match std::env::args().nth(1) {
        Some(s) => s
            .parse()
            .map_err(|_| format!("SNR_DB {s:?}: expected a number"))?,
        None => 20.0,
    };
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("signatures/liu2023");
    let grids = [
        ("displacement", Grid::load(&dir.join("grid.toml"))?),
        (
            "acceleration",
            Grid::load(&dir.join("grid-acceleration.toml"))?,
        ),
    ];
    println!("ideal-observer bound on the length, one 1 s window at {snr_db} dB (16 rad/s, 120 Hz, 50 N)");
    println!("σ_L in mm: from the whole window; with depth and angle known; from each band alone");
    println!("shape       L mm  depth mm   quantity         σ_L   σ_L|d,θ   0-300 Hz  0.3-1 kHz   1-3 kHz   3-5 kHz");
    let (hl, hd) = (0.1, 0.05);
    let mut families = Vec::new();
    for shape in [
        DefectShape::Rectangle,
        DefectShape::HalfSine,
        DefectShape::Triangle,
    ] {
        for &(l, d) in &[
            (2.0, 0.003),
            (4.3, 0.003),
            (4.3, 0.01),
            (4.3, 0.03),
            (8.0, 0.01),
            (4.3, 0.3),
        ] {
            for (quantity, grid) in &grids {
                let bpfo = grid
                    .machine
                    .bearing_geometry()
                    .fault_frequencies(16.0 / (2.0 * std::f64::consts::PI))
                    .bpfo_hz;
                let at = |l: f64, d: f64, a: f64| samples(grid, &node(shape, l, d), a);
                let x = at(l, d, 0.0)?;
                let n = x.len() as f64;
                let var = x.iter().map(|v| v * v).sum::<f64>() / n;
                let s2 = var / 10f64.powf(snr_db / 10.0);
                let diff = |p: Vec<f64>, m: Vec<f64>, h: f64| -> Vec<f64> {
                    p.iter().zip(&m).map(|(a, b)| (a - b) / h).collect()
                };
                let ha = 0.002;
                let j = [
                    diff(at(l + hl, d, 0.0)?, at(l - hl, d, 0.0)?, 2.0 * hl),
                    diff(
                        at(l, d * (1.0 + hd), 0.0)?,
                        at(l, d / (1.0 + hd), 0.0)?,
                        2.0 * (1.0 + hd).ln(),
                    ),
                    diff(at(l, d, ha)?, at(l, d, -ha)?, 2.0 * ha),
                ];
                // The information per band (Parseval over the real FFT's bins).
                let mut plan = feeddiag::signal::RealFftPlan::new(x.len())?;
                let mut spec = vec![vec![Default::default(); plan.bins()]; 3];
                for (r, jr) in j.iter().enumerate() {
                    plan.process(jr, &mut spec[r])?;
                }
                let fs = grid.spec.simulation.sample_rate_hz;
                let df = fs / n;
                let fim_where = |keep: &dyn Fn(f64) -> bool| {
                    let mut m = [[0.0; 3]; 3];
                    for (i, _) in spec[0].iter().enumerate() {
                        let f = i as f64 * df;
                        if !keep(f) {
                            continue;
                        }
                        let w = if i == 0 || 2 * i == x.len() { 1.0 } else { 2.0 };
                        for r in 0..3 {
                            for c in 0..3 {
                                let (u, v): (C64, C64) = (spec[r][i], spec[c][i]);
                                m[r][c] += w * (u.re * v.re + u.im * v.im) / (n * s2);
                            }
                        }
                    }
                    m
                };
                let sigma_of = |m: [[f64; 3]; 3]| -> f64 {
                    // σ_L² = 1 / (I_LL − bᵀ C⁻¹ b), C the nuisances' block (depth, angle). The
                    // depth of a defect deeper than the ball's drop does not change the
                    // waveform (saturated): its row is zero and is left out.
                    let ill = m[0][0];
                    let nuis: Vec<usize> = [1, 2]
                        .into_iter()
                        .filter(|&r| m[r][r] > 1e-12 * ill)
                        .collect();
                    let schur = match nuis.as_slice() {
                        [r] => ill - m[0][*r].powi(2) / m[*r][*r],
                        [p, q] => {
                            let (a, b, c) = (m[*p][*p], m[*p][*q], m[*q][*q]);
                            let det = a * c - b * b;
                            let (u, v) = (m[0][*p], m[0][*q]);
                            ill - (c * u * u - 2.0 * b * u * v + a * v * v) / det
                        }
                        _ => ill,
                    };
                    if schur > 0.0 {
                        schur.recip().sqrt()
                    } else {
                        f64::INFINITY
                    }
                };
                let band_fim = |lo: f64, hi: f64| fim_where(&|f| f >= lo && f < hi);
                // Line families below 1 kHz: the defect's orders k·BPFO, and the
                // excitation's first three harmonics with their sidebands m·fe ± k·BPFO
                // (the defect modulating the forced response), each ±1.5 bins.
                let near = |f: f64, c: f64| (f - c).abs() <= 1.5 * df;
                let is_carrier = |f: f64| (1..=3).any(|m| near(f, f64::from(m) * 120.0));
                let is_exc = |f: f64| {
                    !is_carrier(f)
                        && (1..=3).any(|m| {
                            (-40..=40)
                                .filter(|&k| k != 0)
                                .any(|k| near(f, f64::from(m) * 120.0 + f64::from(k) * bpfo))
                        })
                };
                let is_order = |f: f64| {
                    (1..=70).any(|k| near(f, f64::from(k) * bpfo)) && !is_exc(f) && !is_carrier(f)
                };
                let fam = [
                    sigma_of(fim_where(&|f| f < 300.0 && is_order(f))),
                    sigma_of(fim_where(&|f| f < 1000.0 && is_order(f))),
                    sigma_of(fim_where(&|f| f < 1000.0 && is_exc(f))),
                    sigma_of(fim_where(&|f| f < 1000.0 && is_carrier(f))),
                    sigma_of(fim_where(&|f| {
                        f < 1000.0 && !is_exc(f) && !is_order(f) && !is_carrier(f)
                    })),
                ];
                families.push(format!(
                    "{:<10} {:>5} {:>8}   {:<13} {:>10.4} {:>10.4} {:>10.4} {:>10.4} {:>10.4}",
                    shape.name(),
                    l,
                    d,
                    quantity,
                    fam[0],
                    fam[1],
                    fam[2],
                    fam[3],
                    fam[4]
                ));
                let all = band_fim(0.0, f64::INFINITY);
                let ill = all[0][0];
                let sigma_l = sigma_of(all);
                let bands: Vec<f64> = BANDS
                    .iter()
                    .map(|&(lo, hi)| sigma_of(band_fim(lo, hi)))
                    .collect();
                let sigma_l_known = ill.recip().sqrt();
                println!(
                    "{:<10} {:>5} {:>8}   {:<13} {:>7.4} {:>9.4} {:>10.4} {:>10.4} {:>9.4} {:>9.4}",
                    shape.name(),
                    l,
                    d,
                    quantity,
                    sigma_l,
                    sigma_l_known,
                    bands[0],
                    bands[1],
                    bands[2],
                    bands[3]
                );
            }
        }
    }
    println!();
    println!("σ_L in mm from the lines below 1 kHz: the defect's orders k·BPFO (to 300 Hz, to 1 kHz), the");
    println!("excitation's sidebands m·fe ± k·BPFO (k ≠ 0), its harmonics m·fe themselves, and the bins between");
    println!("shape       L mm  depth mm   quantity       orders<300  orders<1k  sidebands   carriers    between");
    for line in &families {
        println!("{line}");
    }
    Ok(())
}
