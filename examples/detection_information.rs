//! Why the accelerometer library misses a defect (issue 11, fourth pass): how far a
//! defect's record is from the healthy one, for the ideal observer and for the
//! matcher's detection test, at 20 dB.
//!
//! `cargo run --release --example detection_information [-- SEED REPS INDEX...]`
//!
//! For each case `INDEX` of `feeddiag eval --library
//! signatures/liu2023/library-acceleration.jsonl --cases 500 --healthy 500 --seed SEED`
//! (default: seed 9171's four undetected defects), the record is simulated noise-free
//! as `eval` does (the library's settings, the case's operating point), and the healthy
//! record at the same operating point.
//! - **Ideal observer**: with white noise of variance `σ² = var(a)/10^(SNR/10)` (what
//!   `eval` adds), the deflection of the known-signal detector is
//!   `d² = Σ_n (a_n − h_n)²/σ²`, the defect's record `a` against the healthy `h`;
//!   `Φ(d − 3.09)` is its detection probability at a false-alarm probability of 1e-3
//!   (the matcher's). It knows everything (the angle of the defect, the phase of the
//!   excitation): an upper bound for every method. It is split by band (Parseval over
//!   the real FFT's bins) and for the bins within 1.5 bins of the first 8 orders of BPFO
//!   (what the raw orders can hold).
//! - **The matcher**: the record with `REPS` independent noise draws is matched (every
//!   block, the raw orders alone, the squared envelope's orders alone); the mean of the
//!   healthy entry's `χ²` less its degrees of freedom estimates the test's
//!   non-centrality `λ`, and the share detected is its power at this case.

use std::path::Path;

use feeddiag::diagnose::eval::{EvalSpec, Evaluation};
use feeddiag::diagnose::matcher::{Components, Matcher, MatcherConfig, OperatingPoint};
use feeddiag::library::{DefectNode, DefectShape, Grid, SignatureLibrary};
use feeddiag::record::Record;
use feeddiag::simulate::simulate;

type C64 = realfft::num_complex::Complex<f64>;

const BANDS: [(f64, f64); 4] = [
    (0.0, 300.0),
    (300.0, 1000.0),
    (1000.0, 3000.0),
    (3000.0, 5001.0),
];

/// Standard normal CDF (Abramowitz–Stegun 7.1.26 through erf).
fn phi(x: f64) -> f64 {
    let z = x / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * z.abs());
    let y = 1.0
        - (((((1.061_405_429 * t - 1.453_152_027) * t) + 1.421_413_741) * t - 0.284_496_736) * t
            + 0.254_829_592)
            * t
            * (-z * z).exp();
    let erf = if z >= 0.0 { y } else { -y };
    0.5 * (1.0 + erf)
}

fn case_bpfo(grid: &Grid, speed_rad_s: f64) -> f64 {
    grid.machine
        .bearing_geometry()
        .fault_frequencies(speed_rad_s / (2.0 * std::f64::consts::PI))
        .bpfo_hz
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let num = |i: usize, d: u64| -> Result<u64, String> {
        args.get(i).map_or(Ok(d), |s| {
            s.parse()
                .map_err(|_| format!("argument {s:?}: expected a whole number"))
        })
    };
    let seed = num(0, 9171)?;
    let reps = num(1, 40)? as usize;
    let indices: Vec<usize> = if args.len() > 2 {
        args[2..]
            .iter()
            .map(|s| {
                s.parse()
                    .map_err(|_| format!("INDEX {s:?}: expected a whole number"))
            })
            .collect::<Result<_, _>>()?
    } else {
        vec![561, 578, 800, 988]
    };
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("signatures/liu2023");
    let library = SignatureLibrary::load(&dir.join("library-acceleration.jsonl"))?;
    let header = library.header();
    let grid = Grid::new(header.grid.clone(), header.machine.clone())?;
    let spec = EvalSpec {
        cases: 500,
        healthy: 500,
        seed,
        ..EvalSpec::default()
    };
    let eval = Evaluation::new(&library, spec)?;
    let quantity = grid.spec.simulation.quantity;
    let matchers: Vec<(&str, Matcher)> = [
        ("all", Components::All),
        ("raw", Components::Raw),
        ("envelope", Components::Envelope),
    ]
    .into_iter()
    .map(|(name, components)| {
        let config = MatcherConfig {
            components,
            ..MatcherConfig::default()
        };
        Matcher::with_config(&library, config).map(|m| (name, m))
    })
    .collect::<Result<_, _>>()?;
    println!("seed {seed}, {reps} noise draws per case, 20 dB, false-alarm probability 1e-3");
    for index in indices {
        let case = eval.case(index);
        let node = DefectNode {
            shape: case.shape,
            depth_mm: case.depth_mm,
            length_mm: case.length_mm,
            width_mm: case.width_mm,
        };
        let healthy = DefectNode {
            shape: DefectShape::None,
            depth_mm: 0.0,
            length_mm: 0.0,
            width_mm: 0.0,
        };
        let record = |n: &DefectNode| -> Result<Record, Box<dyn std::error::Error>> {
            let problem = grid.problem(n, case.speed_rad_s, case.excitation_hz, case.force_n);
            let traj = simulate(&problem, &grid.simulation_spec())?;
            Ok(traj.record(&problem, quantity).ok_or("no record")?)
        };
        let a = record(&node)?;
        let h = record(&healthy)?;
        let len = a.samples.len().min(h.samples.len());
        let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
        let (ma, mh) = (mean(&a.samples[..len]), mean(&h.samples[..len]));
        let var = a.samples[..len]
            .iter()
            .map(|x| (x - ma) * (x - ma))
            .sum::<f64>()
            / len as f64;
        let s2 = var / 10f64.powf(2.0);
        let diff: Vec<f64> = (0..len)
            .map(|i| (a.samples[i] - ma) - (h.samples[i] - mh))
            .collect();
        let mut plan = feeddiag::signal::RealFftPlan::new(len)?;
        let mut spec: Vec<C64> = vec![Default::default(); plan.bins()];
        plan.process(&diff, &mut spec)?;
        let fs = a.meta.sample_rate_hz;
        let df = fs / len as f64;
        let d2_where = |keep: &dyn Fn(f64) -> bool| -> f64 {
            spec.iter()
                .enumerate()
                .filter(|(i, _)| keep(*i as f64 * df))
                .map(|(i, c)| {
                    let w = if i == 0 || 2 * i == len { 1.0 } else { 2.0 };
                    w * c.norm_sqr() / (len as f64 * s2)
                })
                .sum()
        };
        let bpfo = grid
            .machine
            .bearing_geometry()
            .fault_frequencies(case.speed_rad_s / (2.0 * std::f64::consts::PI))
            .bpfo_hz;
        let d2_all = d2_where(&|_| true);
        if std::env::var_os("TOP_BINS").is_some() {
            let mut bins: Vec<(f64, f64)> = spec
                .iter()
                .enumerate()
                .map(|(i, c)| (i as f64 * df, 2.0 * c.norm_sqr() / (len as f64 * s2)))
                .collect();
            bins.sort_by(|x, y| y.1.total_cmp(&x.1));
            let top: Vec<String> = bins
                .iter()
                .take(24)
                .map(|(f, d)| {
                    format!(
                        "{f:.0} Hz ({:.2} BPFO) {d:.0}",
                        f / case_bpfo(&grid, case.speed_rad_s)
                    )
                })
                .collect();
            println!("  largest bins: {}", top.join(", "));
        }
        let bands: Vec<f64> = BANDS
            .iter()
            .map(|&(lo, hi)| d2_where(&|f| f >= lo && f < hi))
            .collect();
        let d2_orders = d2_where(&|f| (1..=8).any(|k| (f - f64::from(k) * bpfo).abs() <= 1.5 * df));
        println!();
        println!(
            "case {index}: {} {:.2} um x {:.2} mm, {:.2} rad/s, {:.1} Hz at {:.0} N (BPFO {:.2} Hz)",
            case.shape.name(),
            case.depth_mm * 1e3,
            case.length_mm,
            case.speed_rad_s,
            case.excitation_hz,
            case.force_n,
            bpfo
        );
        println!(
            "  ideal observer d2 {:.1} (power {:.3}); by band 0-0.3/0.3-1/1-3/3-5 kHz: {:.1} / {:.1} / {:.1} / {:.1}; orders 1-8 of BPFO: {:.1}",
            d2_all,
            phi(d2_all.sqrt() - 3.09),
            bands[0],
            bands[1],
            bands[2],
            bands[3],
            d2_orders
        );
        if let Ok(band) = std::env::var("SES_BAND") {
            // Probe: the squared envelope's orders in another band, T = Σ|E_k|²/σ² over
            // orders 1..=8 (χ²_16 for noise alone), defect and healthy, noisy.
            let b: Vec<f64> = band.split(',').filter_map(|v| v.parse().ok()).collect();
            let mut plan = feeddiag::features::envelope_orders::EnvelopeOrderPlan::new(
                len,
                fs,
                feeddiag::signal::Band::new(b[0], b[1]),
            )?;
            let mut out = Vec::new();
            for (name, rec) in [("defect", &a), ("healthy", &h)] {
                let mut ts = Vec::new();
                for r in 0..reps {
                    let mut x = rec.samples[..len].to_vec();
                    feeddiag::noise::add_noise(&mut x, 20.0, 7_000_001 * (r as u64 + 1));
                    let sigma = plan.lines(&x, bpfo, 8, &mut out)?;
                    let t: f64 = out.iter().map(|l| (l.amplitude / sigma).powi(2)).sum();
                    ts.push(t);
                }
                ts.sort_by(f64::total_cmp);
                println!(
                    "  SES {band} {name:<7}: T min {:.1} median {:.1} max {:.1} (chi2_16 0.999 point 39.3)",
                    ts[0],
                    ts[ts.len() / 2],
                    ts[ts.len() - 1]
                );
            }
            continue;
        }
        let op = OperatingPoint {
            speed_rad_s: case.speed_rad_s,
            excitation_hz: case.excitation_hz,
            force_n: case.force_n,
            quantity,
        };
        for (name, matcher) in &matchers {
            let mut m = matcher.clone();
            let (mut sum, mut detected, mut above, mut dof, mut thr) = (0.0, 0, 0, 0, 0.0);
            for r in 0..reps {
                let mut w = a.clone();
                w.samples.truncate(len);
                feeddiag::noise::add_noise(&mut w.samples, 20.0, 1_000_003 * (r as u64 + 1));
                let est = m.estimate_records_at(std::slice::from_ref(&w), &op)?;
                let st = est.statistic.ok_or("no order statistic")?;
                sum += st.chi2_healthy;
                dof = st.dof;
                thr = st.threshold;
                above += usize::from(st.chi2_healthy > st.threshold);
                detected += usize::from(est.defect);
            }
            let mean = sum / reps as f64;
            println!(
                "  matcher {name:<8}: dof {dof}, threshold {thr:.1}, mean chi2_healthy {mean:.1} (lambda {:.1}); above the threshold {above}/{reps}, detected {detected}/{reps}",
                mean - dof as f64
            );
        }
    }
    Ok(())
}
