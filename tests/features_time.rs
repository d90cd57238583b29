//! Time features against closed forms (sine, square wave, Gaussian noise) and against an
//! independent implementation (NumPy/SciPy values, frozen below).

use std::f64::consts::PI;

use feeddiag::features::{FeatureError, TimeFeatures};

fn close(got: f64, want: f64, tol: f64, what: &str) {
    assert!(
        (got - want).abs() <= tol,
        "{what}: {got} vs {want} (±{tol})"
    );
}

/// Seeded Gaussian samples (xorshift64 + Box–Muller).
fn gaussian(n: usize, mean: f64, sigma: f64, seed: u64) -> Vec<f64> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut u = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| mean + sigma * (-2.0 * u().ln()).sqrt() * (2.0 * PI * u()).cos())
        .collect()
}

#[test]
fn sine_closed_forms() {
    // 5 whole periods of 800 samples: discrete means of sin^p (p ≤ 4) are exact.
    let (a, c) = (3.0, 0.7);
    let x: Vec<f64> = (0..4000)
        .map(|i| c + a * (2.0 * PI * 5.0 * i as f64 / 4000.0).sin())
        .collect();
    let f = TimeFeatures::compute(&x).unwrap();
    close(f.mean, c, 1e-12, "mean");
    close(f.rms, a / 2f64.sqrt(), 1e-12, "rms (about the mean, Eq 31)");
    close(f.ptp, 2.0 * a, 1e-12, "ptp (Eq 32)");
    close(f.peak, a, 1e-12, "peak");
    close(f.crest_factor, 2f64.sqrt(), 1e-12, "crest");
    close(f.kurtosis, 1.5, 1e-12, "kurtosis");
    close(f.skewness, 0.0, 1e-12, "skewness");
    // Mean |sin| = 2/π; the discrete mean converges as 1/N² (smooth between zeros).
    close(f.impulse_factor, PI / 2.0, 1e-5, "impulse");
    close(f.shape_factor, PI / (2.0 * 2f64.sqrt()), 1e-5, "shape");
    // (π / ∫₀^π sqrt(sin))² = 1.7187964…; sqrt|sin| has cusps: error ~N^-1.5.
    close(
        f.clearance_factor,
        1.311_028_777_146_060_3f64.powi(2),
        1e-3,
        "clearance",
    );
}

#[test]
fn square_wave_closed_forms() {
    let (a, c) = (2.0, -1.0);
    let x: Vec<f64> = (0..1000)
        .map(|i| if (i / 50) % 2 == 0 { c + a } else { c - a })
        .collect();
    let f = TimeFeatures::compute(&x).unwrap();
    close(f.mean, c, 1e-12, "mean");
    close(f.rms, a, 1e-12, "rms");
    close(f.ptp, 2.0 * a, 1e-12, "ptp");
    for (v, what) in [
        (f.crest_factor, "crest"),
        (f.kurtosis, "kurtosis"),
        (f.impulse_factor, "impulse"),
        (f.shape_factor, "shape"),
        (f.clearance_factor, "clearance"),
    ] {
        close(v, 1.0, 1e-12, what);
    }
    close(f.skewness, 0.0, 1e-12, "skewness");
}

#[test]
fn gaussian_noise_within_statistical_tolerances() {
    // N = 200 000, σ = 2, μ = 0.5. Tolerances are 5 standard errors of each estimator.
    let (n, mu, sigma) = (200_000usize, 0.5, 2.0);
    let nf = n as f64;
    for seed in [1u64, 2, 3] {
        let f = TimeFeatures::compute(&gaussian(n, mu, sigma, seed)).unwrap();
        close(f.mean, mu, 5.0 * sigma / nf.sqrt(), "mean");
        close(f.rms, sigma, 5.0 * sigma / (2.0 * nf).sqrt(), "rms");
        close(f.kurtosis, 3.0, 5.0 * (24.0 / nf).sqrt(), "kurtosis");
        close(f.skewness, 0.0, 5.0 * (6.0 / nf).sqrt(), "skewness");
        // σ/E|y| = sqrt(π/2); its estimator's relative s.e. is below 1/sqrt(N).
        close(
            f.shape_factor,
            (PI / 2.0).sqrt(),
            5.0 * 1.26 / nf.sqrt() * 2.0,
            "shape",
        );
        // The maximum of 2·10⁵ Gaussians lies within 3.9σ..5.5σ with overwhelming odds.
        assert!(
            (3.9..5.5).contains(&f.crest_factor),
            "crest {}",
            f.crest_factor
        );
        close(
            f.impulse_factor,
            f.crest_factor * f.shape_factor,
            1e-12,
            "impulse = crest·shape",
        );
        // (E sqrt|y|)² = 2^½ Γ(¾)²/π · σ → clearance = crest × 1.4793…
        close(
            f.clearance_factor,
            f.crest_factor * 1.479_337_559_594_320_1,
            0.01 * f.clearance_factor,
            "clearance",
        );
    }
}

#[test]
fn matches_numpy_scipy_on_a_fixed_sequence() {
    // x[i] = (i² mod 17) + 0.25·sin(i), i < 50; reference values from NumPy 2.4 /
    // SciPy 1.17: mean, sqrt(mean(y²)), stats.kurtosis(fisher=False), stats.skew, and the
    // impulse and clearance factors written out in NumPy.
    let x: Vec<f64> = (0..50)
        .map(|i| ((i * i) % 17) as f64 + 0.25 * (i as f64).sin())
        .collect();
    let f = TimeFeatures::compute(&x).unwrap();
    close(f.mean, 8.140_816_260_270_979, 1e-12, "mean");
    close(f.rms, 5.629_865_179_966_935, 1e-12, "rms");
    close(f.kurtosis, 1.521_259_343_292_457_3, 1e-12, "kurtosis");
    close(f.skewness, 0.031_120_047_819_244_2, 1e-12, "skewness");
    close(f.impulse_factor, 1.704_570_955_535_817_7, 1e-12, "impulse");
    close(
        f.clearance_factor,
        1.974_925_753_192_067_4,
        1e-12,
        "clearance",
    );
}

#[test]
fn degenerate_and_bad_windows() {
    assert_eq!(TimeFeatures::compute(&[]), Err(FeatureError::Empty));
    assert!(matches!(
        TimeFeatures::compute(&[1.0, f64::NAN]),
        Err(FeatureError::NonFinite { index: 1, value }) if value.is_nan()
    ));
    let f = TimeFeatures::compute(&[4.0; 10]).unwrap();
    assert_eq!(
        (f.mean, f.rms, f.ptp, f.kurtosis, f.crest_factor),
        (4.0, 0.0, 0.0, 0.0, 0.0)
    );
    assert!(matches!(
        TimeFeatures::compute(&[0.0, f64::INFINITY]),
        Err(FeatureError::NonFinite { index: 1, .. })
    ));
}
