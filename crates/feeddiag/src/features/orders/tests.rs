//! Tests of the order-line measurement.

use super::*;

/// A sum of harmonics with known amplitudes and phases, off the DFT bins.
#[test]
fn recovers_harmonics_and_relative_phase() {
    let fs = 10_000.0;
    let n = 10_000;
    let f0 = 14.1264;
    let amps = [3.0, 1.5, 0.5];
    let phases = [0.3, -1.1, 2.0];
    let make = |t0: f64| -> Vec<f64> {
        (0..n)
            .map(|i| {
                let t = i as f64 / fs + t0;
                7.0 + (0..3)
                    .map(|k| {
                        let kk = (k + 1) as f64;
                        amps[k] * (2.0 * std::f64::consts::PI * kk * f0 * t + phases[k]).cos()
                    })
                    .sum::<f64>()
            })
            .collect()
    };
    let plan = OrderPlan::new(n, fs).unwrap();
    let mut out = Vec::new();
    let x = make(0.0);
    plan.lines(&x, fs, f0, 3, &mut out);
    for (k, l) in out.iter().enumerate() {
        // Leakage of the other lines (≥ 14 bins away) through Hann sidelobes.
        assert!((l.amplitude - amps[k]).abs() < 1e-3 * amps[0], "{l:?}");
    }
    // Relative phase: Y_k has the phase φ_k − k·φ_1 (the DFT of cos(ωt + φ) has
    // phase φ, and a Hann window of whole-sample length keeps it up to the window's
    // own linear phase, which Y_k removes as it removes any start time).
    let mut shifted = Vec::new();
    plan.lines(&make(0.0123), fs, f0, 3, &mut shifted);
    for (a, b) in out.iter().zip(&shifted) {
        assert!((a.in_phase - b.in_phase).abs() < 2e-3, "{a:?} {b:?}");
        assert!((a.quadrature - b.quadrature).abs() < 2e-3, "{a:?} {b:?}");
    }
    assert!(out[0].quadrature.abs() < 1e-9 && out[0].in_phase > 0.0);
}

/// White noise of σ = 2: σ_c² = 3σ²/n, and the spread of Re X over many windows.
#[test]
fn noise_floor_of_white_noise() {
    let n = 4096;
    let fs = 1000.0;
    let mut plan = OrderPlan::new(n, fs).unwrap();
    let mut g = crate::noise::Gaussian::new(3);
    let truth = 2.0 * (3.0 / n as f64).sqrt();
    let mut re = Vec::new();
    let mut out = Vec::new();
    for _ in 0..200 {
        let x: Vec<f64> = (0..n).map(|_| 2.0 * g.sample()).collect();
        let est = plan.component_noise(&x).unwrap();
        // 2047 bins: the median's standard error is about 3 %.
        assert!((est / truth - 1.0).abs() < 0.12, "{est} vs {truth}");
        plan.lines(&x, fs, 37.3, 1, &mut out);
        re.push(out[0].amplitude);
    }
    // |X| of noise is Rayleigh with mean σ_c·√(π/2).
    let mean = re.iter().sum::<f64>() / re.len() as f64;
    let rayleigh = truth * (std::f64::consts::PI / 2.0).sqrt();
    assert!((mean / rayleigh - 1.0).abs() < 0.1, "{mean} vs {rayleigh}");
}

/// A strong line 3.6 bins from the 7th order leaks into it through the Hann
/// sidelobes; subtracted first, it does not.
#[test]
fn interferer_is_removed() {
    let (fs, n, f0) = (10_000.0, 10_000, 17.658);
    let x: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 / fs;
            500.0 * (2.0 * std::f64::consts::PI * 120.0 * t + 0.4).sin()
                + 1.0 * (2.0 * std::f64::consts::PI * 7.0 * f0 * t).cos()
        })
        .collect();
    let plan = OrderPlan::new(n, fs).unwrap();
    let (mut out, mut scratch) = (Vec::new(), Vec::new());
    plan.lines(&x, fs, f0, 8, &mut out);
    let leaked = (out[6].amplitude - 1.0).abs();
    assert!(leaked > 0.5, "the leak this guards against: {leaked}");
    plan.lines_without(&x, fs, f0, 8, &[120.0, 240.0], &mut scratch, &mut out);
    assert!((out[6].amplitude - 1.0).abs() < 0.05, "{:?}", out[6]);
    // 8 × 17.658 = 141.3 Hz is clear of 120 Hz; 7 × 17.658 = 123.6 Hz too (3.6 bins).
    assert!(out.iter().all(|l| l.amplitude.is_finite()));
    plan.lines_without(&x, fs, f0, 8, &[123.0], &mut scratch, &mut out);
    assert!(out[6].amplitude.is_nan(), "within two bins: not measured");
}

/// Pink noise under an excitation line: each order's local floor is the variance of
/// its line's components (the mean of `|X_k|²/(2σ_k²)` over windows near 1), where
/// the global (white) estimate is several times too low.
#[test]
fn local_floor_follows_pink_noise() {
    let (fs, n, f0) = (10_000.0, 10_000, 14.1);
    let mut plan = OrderPlan::new(n, fs).unwrap();
    let opts = MeasureOptions {
        excitation_hz: Some(120.0),
        local_noise: true,
        foreign_lines: true,
        ..MeasureOptions::default()
    };
    let (mut scratch, mut out) = (Vec::new(), Vec::new());
    let trials = 60;
    let mut z = vec![0.0; 8];
    let mut zg = vec![0.0; 8];
    for t in 0..trials {
        let mut x: Vec<f64> = (0..n)
            .map(|i| 350e-9 * (2.0 * std::f64::consts::PI * 120.0 * i as f64 / fs).sin())
            .collect();
        crate::noise::add_coloured_noise(&mut x, 20.0, 900 + t, crate::noise::NoiseColour::Pink);
        let m = plan
            .measure(&x, fs, f0, 8, &opts, &mut scratch, &mut out)
            .unwrap();
        for k in 0..8 {
            let a = out[k].amplitude;
            if a.is_finite() {
                z[k] += a * a / (2.0 * m.noise[k] * m.noise[k]) / trials as f64;
                zg[k] += a * a / (2.0 * m.global_noise * m.global_noise) / trials as f64;
            }
        }
    }
    eprintln!("local {z:?}\nglobal {zg:?}");
    // Order 8 (8 × 14.1 = 112.8 Hz) lies 7 bins from the excitation: not held to it.
    for (k, zk) in z.iter().enumerate().take(7) {
        assert!((0.6..1.6).contains(zk), "order {}: {zk}", k + 1);
    }
    assert!(zg[0] > 5.0, "{zg:?}");
}

/// `Σ w_n (x_n − x̄) e^{iθn}` by a compensated (Neumaier) sum over phases formed
/// exactly: `θ·n` as a product and its rounding error (`mul_add`), each term's
/// `sin_cos` corrected by that error.
fn exact_line(x: &[f64], w: &[f64], mean: f64, theta: f64) -> (f64, f64) {
    let mut acc = [(0.0f64, 0.0f64); 2];
    let mut add = |i: usize, t: f64| {
        let (s, c) = &mut acc[i];
        let u = *s + t;
        *c += if s.abs() >= t.abs() {
            (*s - u) + t
        } else {
            (t - u) + *s
        };
        *s = u;
    };
    for (i, (&xi, &wi)) in x.iter().zip(w).enumerate() {
        let n = i as f64;
        let p = theta * n;
        let e = theta.mul_add(n, -p);
        let (sp, cp) = p.sin_cos();
        let v = wi * (xi - mean);
        add(0, v * (cp - e * sp));
        add(1, v * (sp + e * cp));
    }
    (acc[0].0 + acc[0].1, acc[1].0 + acc[1].1)
}

/// The kernel against the exact sum on a 1 s window at 10 kHz: a unit line at each
/// frequency over noise (both forms of the recurrence: below and above fs/4), 1, 2,
/// 3 and 4 lanes per pass; relative error ≤ 1e-12, and the same line whatever lanes
/// it shares a pass with.
#[test]
fn kernel_matches_exact_sum() {
    let (fs, n) = (10_000.0, 10_000);
    let plan = OrderPlan::new(n, fs).unwrap();
    let mut g = crate::noise::Gaussian::new(77);
    let freqs = [
        0.73, 14.1264, 28.2528, 56.5, 113.0, 119.97, 480.3, 1234.5, 2499.9, 2600.2, 4321.0, 4999.3,
    ];
    let mut worst: f64 = 0.0;
    for &f in &freqs {
        let x: Vec<f64> = (0..n)
            .map(|i| {
                3.0 + (2.0 * std::f64::consts::PI * f * i as f64 / fs + 0.7).cos()
                    + 0.1 * g.sample()
            })
            .collect();
        let mean = x.iter().sum::<f64>() / n as f64;
        let theta = -2.0 * std::f64::consts::PI * f / fs;
        let (er, ei) = exact_line(&x, &plan.window, mean, theta);
        let (er, ei) = (er * plan.gain, ei * plan.gain);
        let raw = Samples::Raw {
            x: &x,
            w: &plan.window,
            mean,
        };
        let (re, im) = plan.line_of(raw, f, fs);
        let rel = (re - er).hypot(im - ei) / er.hypot(ei);
        eprintln!("{f} Hz: relative error {rel:.1e}");
        assert!(rel <= 1e-12, "{f} Hz: {rel:e}");
        worst = worst.max(rel);
        // In a pass with other frequencies, tapered first: the same bits.
        let mut tapered = Vec::new();
        plan.taper(&x, mean, &mut tapered);
        let mut out = Vec::new();
        for lanes in 1..=4 {
            let mut fl = vec![f];
            fl.extend(freqs.iter().take(lanes - 1).map(|&h| h * 1.01));
            plan.lines_at(Samples::Tapered(&tapered), &fl, fs, &mut out);
            assert_eq!(out[0], (re, im), "{f} Hz in {lanes} lanes");
            plan.lines_at(raw, &fl, fs, &mut out);
            assert_eq!(out[0], (re, im), "{f} Hz in {lanes} lanes, raw");
        }
    }
    eprintln!("worst relative error against the exact sum: {worst:e}");
}

#[test]
fn beyond_nyquist_is_nan() {
    let plan = OrderPlan::new(256, 100.0).unwrap();
    let mut out = Vec::new();
    plan.lines(&vec![0.0; 256], 100.0, 30.0, 2, &mut out);
    assert!(out[0].amplitude.is_finite() && out[1].amplitude.is_nan());
}

/// The zoom DFT ([`zoom::ZoomPlan`]) against the exact kernel on a 1 s window at 10 kHz
/// (a strong line, a weak one and noise, Hann-tapered), at frequencies on and off the
/// padded grid from 0.5 Hz to near Nyquist: the error relative to the window's energy
/// `(Σ v²)^{1/2}` is below 1e-11 (the noise line of a window is about 0.6 of it).
#[test]
fn zoom_matches_kernel() {
    let (fs, n) = (10_000.0, 10_000);
    let plan = OrderPlan::new(n, fs).unwrap();
    let mut g = crate::noise::Gaussian::new(91);
    let x: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 / fs;
            5.0 * (2.0 * std::f64::consts::PI * 120.0 * t).sin()
                + 0.02 * (2.0 * std::f64::consts::PI * 14.1264 * t + 0.4).cos()
                + 0.01 * g.sample()
        })
        .collect();
    let mean = x.iter().sum::<f64>() / n as f64;
    let mut tapered = Vec::new();
    plan.taper(&x, mean, &mut tapered);
    let energy = tapered.iter().map(|v| v * v).sum::<f64>().sqrt();
    let mut zoom = zoom::ZoomPlan::new(n).unwrap();
    zoom.load(&tapered).unwrap();
    let mut worst: f64 = 0.0;
    for i in 0..400 {
        let f = 0.5 + 12.4567 * i as f64;
        let f = f.min(4999.0);
        let theta = -2.0 * std::f64::consts::PI * f / fs;
        let (er, ei) = exact_line(&x, &plan.window, mean, theta);
        let (zr, zi) = zoom.line(f, fs);
        let rel = (zr - er).hypot(zi - ei) / energy;
        worst = worst.max(rel);
    }
    eprintln!("zoom: worst error {worst:.1e} of the window's energy");
    assert!(worst < 1e-11, "{worst:e}");
    assert!(zoom.load(&tapered[1..]).is_err());
}
