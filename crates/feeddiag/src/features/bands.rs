//! Band metrics of a spectrum at a target frequency: the peak within a slip tolerance,
//! its band energy, and its height above the local noise floor.

use serde::{Deserialize, Serialize};

/// Bins on each side of a search band that form its local floor, at least.
pub const MIN_FLOOR_BINS: usize = 10;

/// Metrics of one spectral line searched for around a target frequency.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LineMetric {
    /// Where the line was expected, Hz.
    pub target_hz: f64,
    /// Search band searched, Hz: `target·(1 ± tolerance)`, at least ±1 bin.
    pub search_low_hz: f64,
    /// Upper edge of the search band, Hz.
    pub search_high_hz: f64,
    /// Number of bins searched.
    pub search_bins: usize,
    /// Frequency of the largest bin in the search band, Hz.
    pub peak_hz: f64,
    /// Its amplitude, units of the spectrum.
    pub peak_amplitude: f64,
    /// Σ amplitude² over the search band, units of the spectrum squared.
    pub band_energy: f64,
    /// Local floor: median amplitude of the bins on both sides of the search band.
    pub floor_amplitude: f64,
    /// `20·log10(peak/floor)`, dB (capped at 300 dB when the floor is zero).
    pub db_above_floor: f64,
}

/// Measure the line nearest `target_hz` in a one-sided amplitude `spectrum` with bins
/// `df_hz` apart, searching `target·(1 ± tolerance)` (at least the nearest bin ±1).
/// The floor is the median of up to `max(MIN_FLOOR_BINS, 2 × search width)` bins on each
/// side of the search band, bins 0 and 1 (DC) excluded. `scratch` is reused for the
/// median, so a warm caller does not allocate.
///
/// Returns `None` when the search band does not fit inside the spectrum (above its last
/// bin) or fewer than 4 floor bins exist.
pub fn line_metric(
    spectrum: &[f64],
    df_hz: f64,
    target_hz: f64,
    tolerance: f64,
    scratch: &mut Vec<f64>,
) -> Option<LineMetric> {
    if !(target_hz.is_finite() && target_hz > 0.0 && df_hz > 0.0) || spectrum.len() < 8 {
        return None;
    }
    let last = spectrum.len() - 1;
    let centre = (target_hz / df_hz).round() as usize;
    let lo = ((target_hz * (1.0 - tolerance) / df_hz).round() as usize)
        .min(centre.saturating_sub(1))
        .max(2);
    let hi = ((target_hz * (1.0 + tolerance) / df_hz).round() as usize).max(centre + 1);
    if hi >= last || lo > hi {
        return None;
    }
    let width = hi - lo + 1;
    let side = MIN_FLOOR_BINS.max(2 * width);
    scratch.clear();
    let left_start = lo.saturating_sub(side).max(2);
    scratch.extend_from_slice(&spectrum[left_start..lo]);
    let right_end = (hi + 1 + side).min(last + 1);
    scratch.extend_from_slice(&spectrum[hi + 1..right_end]);
    if scratch.len() < 4 {
        return None;
    }
    let mid = scratch.len() / 2;
    let (_, median, _) = scratch.select_nth_unstable_by(mid, f64::total_cmp);
    let floor = *median;
    let (mut peak_k, mut peak, mut energy) = (lo, f64::NEG_INFINITY, 0.0);
    for (k, &a) in spectrum.iter().enumerate().take(hi + 1).skip(lo) {
        energy += a * a;
        if a > peak {
            peak = a;
            peak_k = k;
        }
    }
    Some(LineMetric {
        target_hz,
        search_low_hz: lo as f64 * df_hz,
        search_high_hz: hi as f64 * df_hz,
        search_bins: width,
        peak_hz: peak_k as f64 * df_hz,
        peak_amplitude: peak,
        band_energy: energy,
        floor_amplitude: floor,
        db_above_floor: ratio_db(peak, floor),
    })
}

/// `20·log10(a/b)`, 0 for `a = b = 0`, capped at ±300 dB.
pub fn ratio_db(a: f64, b: f64) -> f64 {
    if a <= 0.0 && b <= 0.0 {
        0.0
    } else if b <= 0.0 {
        300.0
    } else if a <= 0.0 {
        -300.0
    } else {
        (20.0 * (a / b).log10()).clamp(-300.0, 300.0)
    }
}

/// Height above the floor, dB, that the largest of `search_bins` noise-only bins exceeds
/// with probability `false_alarm` — the detection threshold of a line.
///
/// Away from DC the spectrum of the (squared) envelope of Gaussian noise is a sum of many
/// weakly dependent terms, so each bin's amplitude is Rayleigh distributed. If `M` is the
/// median, `P(A > k·M) = 2^(−k²)`; over `m` bins the maximum exceeds `k·M` with probability
/// about `m·2^(−k²)`. Setting that to `false_alarm` gives `k = sqrt(log2(m/false_alarm))`.
pub fn rayleigh_threshold_db(search_bins: usize, false_alarm: f64) -> f64 {
    let m = search_bins.max(1) as f64;
    let p = false_alarm.clamp(1e-12, 0.5);
    let k2 = (m / p).log2().max(1.0);
    10.0 * k2.log10()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_a_line_above_a_flat_floor() {
        let mut s = vec![1.0; 1000];
        s[203] = 10.0;
        let mut scratch = Vec::new();
        let m = line_metric(&s, 0.5, 100.0, 0.02, &mut scratch).unwrap();
        assert_eq!(m.peak_hz, 101.5);
        assert!((m.db_above_floor - 20.0).abs() < 1e-12);
        assert_eq!(m.floor_amplitude, 1.0);
        assert_eq!(m.search_bins, 9); // 98..102 Hz → bins 196..=204
        assert!((m.band_energy - (8.0 + 100.0)).abs() < 1e-12);
        // Beyond the spectrum: no metric.
        assert!(line_metric(&s, 0.5, 600.0, 0.02, &mut scratch).is_none());
        assert!(line_metric(&s, 0.5, f64::NAN, 0.02, &mut scratch).is_none());
    }

    #[test]
    fn rayleigh_threshold_matches_its_derivation() {
        // m = 40, p = 0.01: k² = log2(4000) = 11.97 → 10.78 dB.
        assert!((rayleigh_threshold_db(40, 0.01) - 10.78).abs() < 0.01);
        assert!(rayleigh_threshold_db(400, 0.01) > rayleigh_threshold_db(40, 0.01));
    }

    #[test]
    fn rayleigh_threshold_holds_on_rayleigh_noise() {
        // Rayleigh amplitudes from a seeded generator: the fraction of 40-bin windows whose
        // max exceeds the 5 % threshold must be near 5 % (binomial, 2000 trials: ±1.5 %).
        let mut s = 0x1234_5678_9ABC_DEF1u64;
        let mut u = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let spec: Vec<f64> = (0..200_000).map(|_| (-2.0 * u().ln()).sqrt()).collect();
        let thr = rayleigh_threshold_db(41, 0.05);
        let mut scratch = Vec::new();
        let (mut hits, mut trials) = (0, 0);
        for c in (1..2000).map(|i| i as f64 * 100.0) {
            if let Some(m) = line_metric(&spec, 1.0, c, 20.0 / c, &mut scratch) {
                trials += 1;
                if m.db_above_floor > thr {
                    hits += 1;
                }
            }
        }
        let rate = hits as f64 / trials as f64;
        assert!(rate > 0.02 && rate < 0.065, "{rate} of {trials}");
    }
}
