//! Deterministic measurement noise: white Gaussian noise at a stated signal-to-noise ratio,
//! from a seeded ChaCha8 stream (portable: the same seed gives the same samples on every
//! platform and thread count).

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
