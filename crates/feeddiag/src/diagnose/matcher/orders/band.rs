//! The detection band: a second test of "healthy" on the squared envelope's orders of
//! BPFO in the band of the structure's first mode (`sesd_bpfo_*` features;
//! [`crate::features::envelope_orders`], "Detection band").
//!
//! Why (issue 11, fourth pass, measured with `cargo run --release --example
//! detection_information`): the defects the accelerometer library missed at 10 kHz are
//! shallow ramped triangles (6–14 µm, 7.6–9.8 mm). Their ramps ease the ball in and
//! out, so the ≈ 2 kHz mode that the length block demodulates hardly rings (the
//! matcher's non-centrality λ of the healthy entry's `χ²` was 17–51, against a
//! threshold 30 above the degrees of freedom), but the ≈ 450 Hz mode does: the ideal
//! observer's deflection against the healthy record is `d²` = 7 000–33 000, 93–98 % of
//! it in 300–1000 Hz, at whole orders 35–46 of BPFO. The squared envelope of that band
//! reads those bursts at the first orders of BPFO 250–3 700 in `T` (below) where a
//! healthy record reads 5–50 (χ²₁₆: 15 on average).
//!
//! The test: `T = Σ_k Σ_w |E_k,w|² / σ²` over the orders `k` of the window(s) `w`
//! (`σ²`: the mean of the windows' noise variance of one component), which for a
//! healthy record is non-central `χ²` with `2·K·W` degrees of freedom and the healthy
//! entry's own lines as non-centrality `λ = W·Σ_k |H_k|²/σ²` (the healthy machine's
//! varying compliance modulates its forced response at BPFO). `|H_k|²` is the largest
//! over the healthy entries bracketing the operating point, less the entry's own noise
//! (`2σ_lib²`), so that between nodes the healthy reference errs high. The threshold is
//! the `1 − false_alarm` point of that distribution (Patnaik's two-moment
//! approximation), and, as the order-line test, the test must also hold without the
//! order that departs most (a foreign line beating on one order). An order within two
//! bins of the excitation is left out: the excitation's harmonics in the band beat at
//! multiples of its frequency, a line the squared envelope cannot tell from the
//! defect's. The length and shape still come from the fit: this test only decides
//! "defect" against "healthy"; a defect it alone detects carries a warning that its
//! length and shape are not determined (`OrderStatistic::band_only`).
//!
//! Measured on fresh seeds 9191–9198 (README, "Accelerometer records"): detection of
//! defects ≥ 5 µm 99.6–100 % at 10, 25.6 and 48 kHz and at the nodes (third pass:
//! 98.98–100 %); of 2 800 healthy records, one was taken by this test (at a node). The
//! stream's running estimate does not use the test (its windows overlap, and `T`'s
//! distribution assumes independent windows).

use crate::numeric::gamma::chi2_isf;

/// The detection band's part of the order model: per library entry, the squared
/// magnitudes `(|H_k|² − 2σ²)⁺` of orders `1..=K`.
#[derive(Debug, Clone)]
pub(in crate::diagnose::matcher) struct DetectBand {
    /// Feature names of the magnitudes `sesd_bpfo_k{k}_amp`, `k = 1..=K`.
    pub(in crate::diagnose::matcher) names: Vec<String>,
    /// Per entry and order: the squared line less the entry's noise, at least 0.
    h2: Vec<Vec<f64>>,
}

/// A record's (or a mean of windows') detection-band lines.
#[derive(Debug, Clone, Default)]
pub(in crate::diagnose::matcher) struct DetectSums {
    /// Per order: `Σ_w |E_k,w|²`.
    e2: Vec<f64>,
    /// `Σ_w σ_w²`.
    v: f64,
    /// Windows summed.
    windows: usize,
}

/// The detection band's test at one operating point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(in crate::diagnose::matcher) struct BandTest {
    /// `T`, the record's lines over their noise.
    pub(in crate::diagnose::matcher) t: f64,
    /// The `1 − false_alarm` point of `T` for the healthy entry.
    pub(in crate::diagnose::matcher) threshold: f64,
    /// Whether `T` passes, also without the order departing most.
    pub(in crate::diagnose::matcher) detected: bool,
}

/// The `1 − alpha` point of a non-central `χ²` with `nu` degrees of freedom and
/// non-centrality `lambda` (Patnaik 1949: `c·χ²_ν*`, `c = (ν + 2λ)/(ν + λ)`,
/// `ν* = (ν + λ)²/(ν + 2λ)`, the first two moments matched).
fn ncx2_isf(nu: f64, lambda: f64, alpha: f64) -> f64 {
    let lambda = lambda.max(0.0);
    let c = (nu + 2.0 * lambda) / (nu + lambda);
    let nu_star = (nu + lambda).powi(2) / (nu + 2.0 * lambda);
    c * chi2_isf(nu_star, alpha)
}

impl DetectBand {
    /// The band's features in `names` (a library's schema) with each entry's values
    /// `value(entry, column)`, if the library has them.
    pub(in crate::diagnose::matcher) fn new(
        names: &[String],
        entries: usize,
        value: impl Fn(usize, usize) -> f64,
    ) -> Option<Self> {
        let idx = |n: &str| names.iter().position(|x| x == n);
        let noise = idx("sesd_bpfo_noise")?;
        let cols: Vec<usize> = (1..=20u32)
            .map_while(|k| idx(&format!("sesd_bpfo_k{k}_amp")))
            .collect();
        if cols.is_empty() {
            return None;
        }
        let h2 = (0..entries)
            .map(|i| {
                let s2 = value(i, noise).powi(2);
                cols.iter()
                    .map(|&c| (value(i, c).powi(2) - 2.0 * s2).max(0.0))
                    .collect()
            })
            .collect();
        Some(DetectBand {
            names: (1..=cols.len())
                .map(|k| format!("sesd_bpfo_k{k}_amp"))
                .collect(),
            h2,
        })
    }

    /// Orders measured.
    fn orders(&self) -> usize {
        self.names.len()
    }

    /// The test of `sums` against the healthy entries `healthy` (those bracketing the
    /// operating point), the orders `k` with `masked(k)` left out; `None` when no
    /// window had the band's lines.
    pub(in crate::diagnose::matcher) fn test(
        &self,
        sums: &DetectSums,
        healthy: &[usize],
        masked: impl Fn(u32) -> bool,
        false_alarm: f64,
    ) -> Option<BandTest> {
        if sums.windows == 0 || healthy.is_empty() || sums.v.is_nan() || sums.v <= 0.0 {
            return None;
        }
        let w = sums.windows as f64;
        let s2 = sums.v / w;
        // Per order: the record's part of T and the healthy entry's non-centrality.
        let per: Vec<(f64, f64)> = (0..self.orders())
            .filter(|&k| !masked(k as u32 + 1))
            .filter_map(|k| {
                let e2 = *sums.e2.get(k)?;
                let h2 = healthy
                    .iter()
                    .map(|&i| self.h2[i][k])
                    .fold(0.0f64, f64::max);
                (e2.is_finite() && h2.is_finite()).then_some((e2 / s2, w * h2 / s2))
            })
            .collect();
        if per.len() < 2 {
            return None;
        }
        let dof = |n: usize| 2.0 * w * n as f64;
        let t: f64 = per.iter().map(|p| p.0).sum();
        let lambda: f64 = per.iter().map(|p| p.1).sum();
        let threshold = ncx2_isf(dof(per.len()), lambda, false_alarm);
        // Without the order that departs most from the healthy entry.
        let worst = per
            .iter()
            .copied()
            .max_by(|a, b| (a.0 - a.1).total_cmp(&(b.0 - b.1)))
            .unwrap_or((0.0, 0.0));
        let robust = t - worst.0 > ncx2_isf(dof(per.len() - 1), lambda - worst.1, false_alarm);
        Some(BandTest {
            t,
            threshold,
            detected: t > threshold && robust,
        })
    }
}

impl DetectSums {
    /// Add one window's lines: the magnitudes `amps` of orders `1..=K` and the noise
    /// `sigma` of one component; a window with a value not finite is not added.
    pub(in crate::diagnose::matcher) fn add(&mut self, amps: &[f64], sigma: f64) {
        if !sigma.is_finite() || sigma <= 0.0 || amps.iter().any(|a| !a.is_finite()) {
            return;
        }
        if self.e2.len() < amps.len() {
            self.e2.resize(amps.len(), 0.0);
        }
        for (s, a) in self.e2.iter_mut().zip(amps) {
            *s += a * a;
        }
        self.v += sigma * sigma;
        self.windows += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Patnaik's approximation against the central case and a known quantile.
    #[test]
    fn patnaik_reduces_to_the_central_quantile() {
        let a = ncx2_isf(16.0, 0.0, 1e-3);
        assert!((a - chi2_isf(16.0, 1e-3)).abs() < 1e-9, "{a}");
        // ncχ²(16, λ = 20): 99.9 % point 76.34 (the Poisson mixture of central χ²'s,
        // Σ_j e^{−λ/2}(λ/2)^j/j! · Q(χ²_{16+2j} > x), solved for 1e-3 independently);
        // Patnaik errs a little high (conservative), within 3 %.
        let b = ncx2_isf(16.0, 20.0, 1e-3);
        assert!((76.34 - 0.5..76.34 * 1.03).contains(&b), "{b}");
    }

    /// Band noise only: T of healthy-like sums passes the test about `false_alarm` of
    /// the time; lines well above the healthy entry's are detected.
    #[test]
    fn noise_is_not_detected_and_lines_are() {
        let band = DetectBand {
            names: (1..=8).map(|k| format!("sesd_bpfo_k{k}_amp")).collect(),
            h2: vec![vec![0.0; 8]],
        };
        let mut g = crate::noise::Gaussian::new(5);
        let mut hits = 0;
        for _ in 0..2000 {
            let amps: Vec<f64> = (0..8)
                .map(|_| (g.sample().powi(2) + g.sample().powi(2)).sqrt())
                .collect();
            let mut s = DetectSums::default();
            s.add(&amps, 1.0);
            hits += usize::from(
                band.test(&s, &[0], |_| false, 1e-2)
                    .is_some_and(|t| t.detected),
            );
        }
        assert!(
            hits < 60,
            "{hits} of 2000 at a false-alarm probability of 1 %"
        );
        let mut s = DetectSums::default();
        s.add(&[9.0, 7.0, 6.0, 5.0, 4.0, 3.0, 2.0, 1.0], 1.0);
        assert!(band.test(&s, &[0], |_| false, 1e-3).map(|t| t.detected) == Some(true));
        // The same lines in the healthy entry: not a defect.
        let healthy = DetectBand {
            names: band.names.clone(),
            h2: vec![[9.0, 7.0, 6.0, 5.0, 4.0, 3.0, 2.0, 1.0]
                .iter()
                .map(|a: &f64| a * a)
                .collect()],
        };
        assert!(healthy.test(&s, &[0], |_| false, 1e-3).map(|t| t.detected) == Some(false));
    }
}
