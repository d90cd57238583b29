//! Deterministic measurement noise: white, pink (1/f) or brown (1/f²) Gaussian noise at a
//! stated signal-to-noise ratio, from a seeded ChaCha8 stream (portable: the same seed
//! gives the same samples on every platform and thread count).
//!
//! Coloured noise is white noise shaped in the frequency domain: the real FFT of `n`
//! white samples, bin `k ≥ 1` multiplied by `k^(−α/2)` (α = 1 pink, 2 brown; the DC bin
//! zeroed), transformed back and scaled to the variance the SNR asks for. Its power
//! spectral density therefore falls as `f^(−α)` from the record's lowest frequency
//! `1/T` to Nyquist, and the *total* noise variance is the stated fraction of the
//! record's: at the same SNR, pink noise puts far more of it near the low orders of a
//! defect frequency than white noise does (at 20 dB on a 1 s, 10 kHz record: about 16 dB
//! more at 14 Hz, 7 dB more at 113 Hz).

use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};

/// A seeded standard-normal generator (Box–Muller on ChaCha8).
#[derive(Debug, Clone)]
pub struct Gaussian {
    rng: ChaCha8Rng,
    spare: Option<f64>,
}

impl Gaussian {
    /// A generator for `seed`.
    pub fn new(seed: u64) -> Self {
        Gaussian {
            rng: ChaCha8Rng::seed_from_u64(seed),
            spare: None,
        }
    }

    /// A uniform variate in (0, 1).
    pub fn uniform(&mut self) -> f64 {
        // 53 random bits, offset by half an ulp so that 0 never occurs.
        ((self.rng.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// A standard normal variate.
    pub fn sample(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let u1 = self.uniform();
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (2.0 * std::f64::consts::PI * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

/// The colour of measurement noise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoiseColour {
    /// Flat power spectral density.
    #[default]
    White,
    /// PSD ∝ 1/f.
    Pink,
    /// PSD ∝ 1/f² (integrated white noise).
    Brown,
}

impl NoiseColour {
    /// `white`, `pink` or `brown`.
    pub fn name(self) -> &'static str {
        match self {
            NoiseColour::White => "white",
            NoiseColour::Pink => "pink",
            NoiseColour::Brown => "brown",
        }
    }

    /// The colour of a name ([`NoiseColour::name`]).
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "white" => Some(NoiseColour::White),
            "pink" => Some(NoiseColour::Pink),
            "brown" => Some(NoiseColour::Brown),
            _ => None,
        }
    }
}

/// Add Gaussian noise of `colour` to `samples` so that the ratio of the signal's variance
/// to the noise variance is `snr_db` decibels (module documentation). White noise is
/// exactly [`add_noise`]'s. Returns the noise standard deviation used.
pub fn add_coloured_noise(samples: &mut [f64], snr_db: f64, seed: u64, colour: NoiseColour) -> f64 {
    let alpha = match colour {
        NoiseColour::White => return add_noise(samples, snr_db, seed),
        NoiseColour::Pink => 1.0,
        NoiseColour::Brown => 2.0,
    };
    let n = samples.len();
    if n < 4 {
        return add_noise(samples, snr_db, seed);
    }
    let var = variance(samples);
    let sigma = (var / 10f64.powf(snr_db / 10.0)).sqrt();
    let mut g = Gaussian::new(seed);
    let mut white: Vec<f64> = (0..n).map(|_| g.sample()).collect();
    let mut planner = realfft::RealFftPlanner::<f64>::new();
    let fwd = planner.plan_fft_forward(n);
    let inv = planner.plan_fft_inverse(n);
    let mut spec = fwd.make_output_vec();
    // Lengths match the plans by construction.
    if fwd.process(&mut white, &mut spec).is_err() {
        return add_noise(samples, snr_db, seed);
    }
    spec[0] = realfft::num_complex::Complex::new(0.0, 0.0);
    for (k, c) in spec.iter_mut().enumerate().skip(1) {
        *c *= (k as f64).powf(-alpha / 2.0);
    }
    if n.is_multiple_of(2) {
        // The Nyquist bin of an even length is real.
        let last = spec.len() - 1;
        spec[last].im = 0.0;
    }
    let mut shaped = vec![0.0; n];
    if inv.process(&mut spec, &mut shaped).is_err() {
        return add_noise(samples, snr_db, seed);
    }
    let s = variance(&shaped).sqrt();
    if !(s.is_finite() && s > 0.0) {
        return add_noise(samples, snr_db, seed);
    }
    for (x, w) in samples.iter_mut().zip(&shaped) {
        *x += sigma * w / s;
    }
    sigma
}

fn variance(x: &[f64]) -> f64 {
    let n = x.len().max(1) as f64;
    let mean = x.iter().sum::<f64>() / n;
    x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n
}

/// Add white Gaussian noise to `samples` so that the ratio of the signal's variance to the
/// noise variance is `snr_db` decibels. Returns the noise standard deviation used.
pub fn add_noise(samples: &mut [f64], snr_db: f64, seed: u64) -> f64 {
    let n = samples.len().max(1) as f64;
    let mean = samples.iter().sum::<f64>() / n;
    let var = samples.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n;
    let sigma = (var / 10f64.powf(snr_db / 10.0)).sqrt();
    let mut g = Gaussian::new(seed);
    for x in samples.iter_mut() {
        *x += sigma * g.sample();
    }
    sigma
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_and_snr() {
        let mut g = Gaussian::new(7);
        let n = 200_000;
        let v: Vec<f64> = (0..n).map(|_| g.sample()).collect();
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        // Standard errors: 1/sqrt(n) = 0.0022 for the mean, sqrt(2/n) = 0.0032 for the variance.
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.015, "{var}");
        let mut s: Vec<f64> = (0..n).map(|k| (k as f64 * 0.01).sin()).collect();
        let clean = s.clone();
        add_noise(&mut s, 20.0, 1);
        let noise_var = s
            .iter()
            .zip(&clean)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            / n as f64;
        let snr = 10.0 * (0.5 / noise_var).log10();
        assert!((snr - 20.0).abs() < 0.1, "{snr}");
    }

    /// Pink noise at 20 dB: the stated total variance, and a spectrum falling 10 dB a
    /// decade (the mean periodogram of 10–100 Hz bins over that of 100–1000 Hz, 10× for
    /// 1/f, 100× for brown).
    #[test]
    fn coloured_noise_variance_and_slope() {
        let n = 10_000;
        for (colour, want) in [(NoiseColour::Pink, 10.0), (NoiseColour::Brown, 100.0)] {
            let clean: Vec<f64> = (0..n).map(|k| (k as f64 * 0.05).sin()).collect();
            let mut s = clean.clone();
            add_coloured_noise(&mut s, 20.0, 11, colour);
            let noise: Vec<f64> = s.iter().zip(&clean).map(|(a, b)| a - b).collect();
            let snr = 10.0 * (variance(&clean) / variance(&noise)).log10();
            assert!((snr - 20.0).abs() < 1e-6, "{snr}");
            let mut planner = realfft::RealFftPlanner::<f64>::new();
            let fwd = planner.plan_fft_forward(n);
            let mut spec = fwd.make_output_vec();
            let mut x = noise.clone();
            fwd.process(&mut x, &mut spec).unwrap();
            // fs = n Hz: bin k is k Hz. The mean of 1/k over a decade is the same for
            // every decade only in the limit; compare the band powers per bin with
            // their expected ratio under the exact law.
            let band = |a: usize, b: usize| -> f64 {
                spec[a..b].iter().map(|c| c.norm_sqr()).sum::<f64>() / (b - a) as f64
            };
            let law = |a: usize, b: usize| -> f64 {
                (a..b)
                    .map(|k| (k as f64).powf(-if want > 50.0 { 2.0 } else { 1.0 }))
                    .sum::<f64>()
                    / (b - a) as f64
            };
            let got = band(10, 100) / band(100, 1000);
            let exp = law(10, 100) / law(100, 1000);
            // 90 and 900 exponential bins: about ±15 % on the ratio.
            assert!((got / exp - 1.0).abs() < 0.35, "{colour:?}: {got} vs {exp}");
            assert!(exp > 0.5 * want, "{exp}");
        }
    }

    #[test]
    fn same_seed_same_bytes() {
        let a: Vec<u64> = (0..10)
            .map(|_| 0)
            .scan(Gaussian::new(3), |g, _| Some(g.sample().to_bits()))
            .collect();
        let b: Vec<u64> = (0..10)
            .map(|_| 0)
            .scan(Gaussian::new(3), |g, _| Some(g.sample().to_bits()))
            .collect();
        assert_eq!(a, b);
    }
}
