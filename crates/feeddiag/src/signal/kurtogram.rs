//! Antoni's fast kurtogram (Antoni 2007, MSSP 21:108–124) over the 1/3-binary tree.
//!
//! The band `0..fs/2` is split at levels `0, 1, 1.6, 2, 2.6, …`: level `k` holds `2^k`
//! bands of width `fs/2^(k+1)`, level `k + log2(3) − 1` holds `3·2^(k−1)` bands. For each
//! band the spectral kurtosis of its complex envelope `c` is `⟨|c|⁴⟩/⟨|c|²⟩² − 2` (0 for
//! Gaussian noise). Where Antoni's implementation obtains `c` with a tree of quasi-analytic
//! FIR filters and decimation, this one takes it exactly: the band's bins of one FFT of the
//! whole window, shifted to baseband and inverse-transformed at the band's own (decimated)
//! length. Same tree, same estimator, ideal filters, and one `O(n log n)` pass per level.

use std::sync::Arc;

use realfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use serde::Serialize;

use super::error::{check_len, check_rate};
use super::fft::RealFftPlan;
use super::{Band, SignalError};

/// Fewest complex envelope samples a band may have; deeper levels are not planned.
pub const MIN_BAND_BINS: usize = 16;

/// One level of the kurtogram.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KurtogramLevel {
    /// Level in Antoni's numbering (0, 1, 1.585, 2, 2.585, …) = log2 of the band count.
    pub level: f64,
    /// Band width, Hz.
    pub bandwidth_hz: f64,
    /// Spectral kurtosis of each band, lowest band first.
    pub sk: Vec<f64>,
}

/// A kurtogram and its maximum.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Kurtogram {
    /// Every level, coarsest first.
    pub levels: Vec<KurtogramLevel>,
    /// The band of largest spectral kurtosis.
    pub best_band: Band,
    /// Its level.
    pub best_level: f64,
    /// Its spectral kurtosis.
    pub best_sk: f64,
}

impl Kurtogram {
    /// Make `self` equal to `other`, reusing `self`'s buffers when the shapes agree (the
    /// per-window path of a stream does not allocate).
    pub fn copy_from(&mut self, other: &Kurtogram) {
        let same_shape = self.levels.len() == other.levels.len()
            && self
                .levels
                .iter()
                .zip(&other.levels)
                .all(|(a, b)| a.sk.len() == b.sk.len());
        if same_shape {
            for (a, b) in self.levels.iter_mut().zip(&other.levels) {
                a.level = b.level;
                a.bandwidth_hz = b.bandwidth_hz;
                a.sk.copy_from_slice(&b.sk);
            }
        } else {
            self.levels = other.levels.clone();
        }
        self.best_band = other.best_band;
        self.best_level = other.best_level;
        self.best_sk = other.best_sk;
    }
}

struct PlannedBand {
    level: usize,
    index: usize,
    bins: std::ops::Range<usize>,
    ifft: Arc<dyn Fft<f64>>,
}

/// The fast kurtogram of `n`-sample windows at a fixed rate, planned once.
pub struct KurtogramPlan {
    n: usize,
    sample_rate_hz: f64,
    forward: RealFftPlan,
    spectrum: Vec<Complex<f64>>,
    bands: Vec<PlannedBand>,
    buffer: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
    result: Kurtogram,
}

impl std::fmt::Debug for KurtogramPlan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KurtogramPlan")
            .field("n", &self.n)
            .field("sample_rate_hz", &self.sample_rate_hz)
            .field("levels", &self.result.levels.len())
            .finish()
    }
}

/// The deepest whole level whose bands are at least `min_bandwidth_hz` wide.
pub fn max_level_for_bandwidth(sample_rate_hz: f64, min_bandwidth_hz: f64) -> usize {
    if min_bandwidth_hz.is_nan() || min_bandwidth_hz <= 0.0 || !sample_rate_hz.is_finite() {
        return 0;
    }
    let r = 0.5 * sample_rate_hz / min_bandwidth_hz;
    if r < 1.0 {
        0
    } else {
        r.log2().floor().min(16.0) as usize
    }
}

impl KurtogramPlan {
    /// Plan the kurtogram of `n`-sample windows at `sample_rate_hz` down to level
    /// `max_level` (whole levels; the 1/3 levels between are included). Levels whose
    /// bands would hold fewer than [`MIN_BAND_BINS`] bins are left out.
    ///
    /// # Errors
    /// [`SignalError::TooShort`] if even level 0 has fewer than [`MIN_BAND_BINS`] bins
    /// (`n < 2·MIN_BAND_BINS`), or a bad rate.
    pub fn new(n: usize, sample_rate_hz: f64, max_level: usize) -> Result<Self, SignalError> {
        check_rate(sample_rate_hz)?;
        let usable = n / 2; // bins 1..=n/2
        if usable < MIN_BAND_BINS {
            return Err(SignalError::TooShort {
                what: "kurtogram",
                min: 2 * MIN_BAND_BINS,
                got: n,
            });
        }
        let mut counts: Vec<(f64, usize)> = vec![(0.0, 1)];
        for k in 1..=max_level.min(16) {
            if k >= 2 {
                counts.push(((3.0f64).log2() + (k - 2) as f64, 3 << (k - 2)));
            }
            counts.push((k as f64, 1 << k));
        }
        // Antoni orders 0, 1, 1.6, 2, 2.6, …: sorted by band count already.
        counts.retain(|&(_, b)| usable / b >= MIN_BAND_BINS);
        let mut planner = FftPlanner::new();
        let mut bands = Vec::new();
        let mut levels = Vec::new();
        let mut max_len = 1;
        for (li, &(level, count)) in counts.iter().enumerate() {
            for i in 0..count {
                let lo = 1 + i * usable / count;
                let hi = 1 + (i + 1) * usable / count;
                max_len = max_len.max(hi - lo);
                bands.push(PlannedBand {
                    level: li,
                    index: i,
                    ifft: planner.plan_fft_inverse(hi - lo),
                    bins: lo..hi,
                });
            }
            levels.push(KurtogramLevel {
                level,
                bandwidth_hz: 0.5 * sample_rate_hz / count as f64,
                sk: vec![0.0; count],
            });
        }
        let scratch_len = bands
            .iter()
            .map(|b| b.ifft.get_inplace_scratch_len())
            .max()
            .unwrap_or(0);
        let forward = RealFftPlan::new(n)?;
        Ok(KurtogramPlan {
            n,
            sample_rate_hz,
            spectrum: vec![Complex::new(0.0, 0.0); forward.bins()],
            forward,
            bands,
            buffer: vec![Complex::new(0.0, 0.0); max_len],
            scratch: vec![Complex::new(0.0, 0.0); scratch_len],
            result: Kurtogram {
                levels,
                best_band: Band::new(0.0, 0.5 * sample_rate_hz),
                best_level: 0.0,
                best_sk: 0.0,
            },
        })
    }

    /// Window length `n`.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Always false.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The kurtogram of `x` (length `n`). The best band is the one of largest SK; on a
    /// tie the coarser (wider) band wins.
    ///
    /// # Errors
    /// [`SignalError::LengthMismatch`] for a wrong length.
    pub fn process(&mut self, x: &[f64]) -> Result<&Kurtogram, SignalError> {
        self.process_limited(x, 0.0)
    }

    /// As [`KurtogramPlan::process`], but the best band is chosen only among bands at
    /// least `min_bandwidth_hz` wide (level 0 always qualifies). Envelope analysis needs
    /// this: a band of width `B` carries modulation frequencies up to `B` only.
    ///
    /// # Errors
    /// [`SignalError::LengthMismatch`] for a wrong length.
    pub fn process_limited(
        &mut self,
        x: &[f64],
        min_bandwidth_hz: f64,
    ) -> Result<&Kurtogram, SignalError> {
        check_len("kurtogram input", self.n, x.len())?;
        self.forward.process(x, &mut self.spectrum)?;
        let mut best = (f64::NEG_INFINITY, 0usize);
        for (bi, band) in self.bands.iter().enumerate() {
            let m = band.bins.len();
            let buf = &mut self.buffer[..m];
            buf.copy_from_slice(&self.spectrum[band.bins.clone()]);
            band.ifft.process_with_scratch(
                buf,
                &mut self.scratch[..band.ifft.get_inplace_scratch_len()],
            );
            let (mut s2, mut s4) = (0.0, 0.0);
            for c in buf.iter() {
                let p = c.norm_sqr();
                s2 += p;
                s4 += p * p;
            }
            let mf = m as f64;
            let sk = if s2 > 0.0 {
                (s4 / mf) / (s2 / mf).powi(2) - 2.0
            } else {
                0.0
            };
            self.result.levels[band.level].sk[band.index] = sk;
            let wide_enough =
                band.level == 0 || self.result.levels[band.level].bandwidth_hz >= min_bandwidth_hz;
            if wide_enough && sk > best.0 {
                best = (sk, bi);
            }
        }
        let b = &self.bands[best.1];
        let lv = &self.result.levels[b.level];
        let w = lv.bandwidth_hz;
        self.result.best_band = Band::new(b.index as f64 * w, (b.index + 1) as f64 * w);
        self.result.best_level = lv.level;
        self.result.best_sk = best.0;
        Ok(&self.result)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Seeded Gaussian noise (xorshift + Box–Muller), standard deviation `sigma`.
    pub(crate) fn gaussian(n: usize, sigma: f64, seed: u64) -> Vec<f64> {
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut u = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| sigma * (-2.0 * u().ln()).sqrt() * (2.0 * PI * u()).cos())
            .collect()
    }

    /// Impacts every `1/rate_hz` s ringing a resonance at `fr_hz` (damping 5 %), plus
    /// Gaussian noise of standard deviation 0.1.
    pub(crate) fn impulses_in_resonance(
        n: usize,
        fs: f64,
        fr_hz: f64,
        rate_hz: f64,
        seed: u64,
    ) -> Vec<f64> {
        let mut x = gaussian(n, 0.1, seed);
        let period = (fs / rate_hz) as usize;
        let decay = 0.05 * 2.0 * PI * fr_hz / fs;
        for start in (17..n).step_by(period) {
            for (j, v) in x[start..].iter_mut().take(period).enumerate() {
                let t = j as f64;
                *v += (-decay * t).exp() * (2.0 * PI * fr_hz * t / fs).sin();
            }
        }
        x
    }

    #[test]
    fn finds_the_resonance_band_of_impacts_in_noise() {
        let fs = 12_000.0;
        let x = impulses_in_resonance(1 << 15, fs, 3700.0, 50.0, 3);
        let mut p = KurtogramPlan::new(x.len(), fs, 5).unwrap();
        let k = p.process(&x).unwrap();
        let b = k.best_band;
        assert!(b.low_hz <= 3700.0 && 3700.0 <= b.high_hz, "{b:?}");
        assert!(b.width_hz() < 3000.0 && k.best_sk > 3.0, "{k:?}");
        let levels: Vec<f64> = k
            .levels
            .iter()
            .map(|l| (l.level * 10.0).round() / 10.0)
            .collect();
        assert_eq!(
            levels,
            vec![0.0, 1.0, 1.6, 2.0, 2.6, 3.0, 3.6, 4.0, 4.6, 5.0]
        );
    }

    #[test]
    fn gaussian_noise_has_a_flat_kurtogram_near_zero() {
        let x = gaussian(1 << 15, 2.0, 5);
        let mut p = KurtogramPlan::new(x.len(), 1000.0, 4).unwrap();
        let k = p.process(&x).unwrap();
        // Band of m complex samples: SK std ≈ 2/sqrt(m); m ≥ 1024 here → 5σ ≈ 0.31.
        for l in &k.levels {
            for &s in &l.sk {
                assert!(s.abs() < 0.31, "level {}: {s}", l.level);
            }
        }
        assert!(KurtogramPlan::new(20, 1000.0, 3).is_err());
        assert!(p.process(&x[..10]).is_err());
    }

    /// Each band's SK against a naive DFT of the window and a naive inverse DFT of the
    /// band's bins (the complex envelope), on a small odd-length window, twice over.
    #[test]
    fn band_sk_matches_naive_dft_reference() {
        use crate::signal::fft::tests::naive_dft;
        let n = 201;
        let x: Vec<f64> = (0..n)
            .map(|i| ((i * 37) % 23) as f64 - 11.0 + if i % 50 == 3 { 40.0 } else { 0.0 })
            .collect();
        let mut p = KurtogramPlan::new(n, 1000.0, 2).unwrap();
        let spec = naive_dft(&x);
        for _ in 0..2 {
            let k = p.process(&x).unwrap().clone();
            let usable = n / 2;
            for (li, count) in [1usize, 2, 3, 4].into_iter().enumerate() {
                for i in 0..count {
                    let (lo, hi) = (1 + i * usable / count, 1 + (i + 1) * usable / count);
                    let m = hi - lo;
                    let (mut s2, mut s4) = (0.0, 0.0);
                    for t in 0..m {
                        let c = (0..m).fold(Complex::new(0.0, 0.0), |acc, j| {
                            let a = 2.0 * PI * (j * t) as f64 / m as f64;
                            acc + spec[lo + j] * Complex::new(a.cos(), a.sin())
                        });
                        s2 += c.norm_sqr();
                        s4 += c.norm_sqr().powi(2);
                    }
                    let want = (s4 / m as f64) / (s2 / m as f64).powi(2) - 2.0;
                    let got = k.levels[li].sk[i];
                    assert!(
                        (got - want).abs() < 1e-9,
                        "level {li} band {i}: {got} vs {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn max_level_follows_bandwidth() {
        assert_eq!(max_level_for_bandwidth(12_000.0, 500.0), 3);
        assert_eq!(max_level_for_bandwidth(12_000.0, 7000.0), 0);
        assert_eq!(max_level_for_bandwidth(12_000.0, 0.0), 0);
    }
}
