//! [`OrderPlan::comb_search`]: the defect's fundamental over a whole speed range, for a
//! record without a speed.

use serde::Serialize;

use super::measure::{golden_max, COMB_CAP, MAX_PEAKS};
use super::OrderPlan;
use crate::signal::SignalError;

/// The best comb of a wide search ([`OrderPlan::comb_search`]): where the defect's
/// lines are, when nothing says where to look (a record without a speed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CombPeak {
    /// The fundamental at the comb's maximum, Hz.
    pub hz: f64,
    /// The capped comb statistic there, summed over the windows.
    pub statistic: f64,
    /// The significance threshold (10⁻³ over the whole search).
    pub threshold: f64,
    /// The statistic without each window's [`ROBUST_DROP`] largest terms.
    pub robust_statistic: f64,
    /// Its threshold: the χ² point with `2·(K − 2)·W` degrees of freedom at the same
    /// level (the sum of the smallest `K − 2` of `K` terms lies below a sum of `K − 2`,
    /// so noise exceeds it less often still).
    pub robust_threshold: f64,
    /// The median statistic over the searched frequencies (what noise alone gives).
    pub median_statistic: f64,
    /// Windows summed.
    pub windows: usize,
    /// Orders per window.
    pub orders: u32,
    /// The excitation subtracted (given or found), Hz.
    pub excitation_hz: Option<f64>,
}

impl CombPeak {
    /// Whether the comb's maximum is significant, and not by two lines alone (its
    /// robust statistic too).
    pub fn significant(&self) -> bool {
        self.statistic > self.threshold && self.robust_statistic > self.robust_threshold
    }
}

/// Terms per window that [`CombPeak::robust_statistic`] leaves out.
pub const ROBUST_DROP: usize = 2;

impl OrderPlan {
    /// The phase-free comb `S(f) = Σ_w Σ_k min(|X_w(k·f)|²/σ_k²(f), 20)` over the
    /// `windows` (each of the planned length, at `fs`) and orders `1..=orders`, maximised
    /// over `range` (Hz) on a grid of a fifth of a bin at the highest order and refined
    /// by golden section. Before it, each window's mean and the first three harmonics of
    /// the excitation (`excitation_hz`, else the strongest line in `excitation_band`
    /// that is 20 dB above its floor, else none) are removed; `σ_k²(f)` is the local
    /// floor ([`crate::features::floor`]) at `k·f` where it stands above 1.5 × the global
    /// estimate, else the global one (pink noise does not make a comb of its own). An
    /// order within two bins of an excitation harmonic contributes its noise expectation
    /// (2) instead, so that every frequency is held to the same number of terms. The
    /// threshold is the χ² point with `2·K·W` degrees of freedom at 10⁻³ divided by the
    /// independent frequencies searched (`(hi − lo)·K/df`): the capped statistic lies
    /// below the χ² variable, so noise exceeds it with probability below 10⁻³. Over a
    /// range this wide two foreign lines fall on two orders of some frequency often
    /// enough, so the peak is also held to [`CombPeak::robust_statistic`] (each
    /// window's two largest terms left out).
    ///
    /// # Errors
    /// [`SignalError`] for a window of another length than planned.
    pub fn comb_search(
        &mut self,
        windows: &[&[f64]],
        fs: f64,
        range: (f64, f64),
        orders: u32,
        excitation_hz: Option<f64>,
        excitation_band: Option<(f64, f64)>,
    ) -> Result<CombPeak, SignalError> {
        let n = self.window.len();
        let df = fs / n.max(1) as f64;
        let nyq = 0.5 * fs;
        let k_max = f64::from(orders.max(1));
        let first = (1.0 / df).ceil().max(1.0) as usize;
        let last = (n / 2).max(first + 1);
        let (lo, hi) = range;
        // Each window cleaned, with its floor σ² per bin up to the top order's reach.
        let top_bin = (((k_max * hi + 4.0 * df) / df).ceil() as usize).min(last);
        let mut cleaned_all: Vec<Vec<f64>> = Vec::with_capacity(windows.len());
        let mut floors: Vec<Vec<f64>> = Vec::with_capacity(windows.len());
        let mut knowns: Vec<Vec<f64>> = Vec::with_capacity(windows.len());
        let mut used_exc = excitation_hz;
        for x in windows {
            let global = self.component_noise(x)?;
            let g2 = global * global;
            let mean = x.iter().sum::<f64>() / x.len().max(1) as f64;
            let mut c: Vec<f64> = x.iter().map(|v| v - mean).collect();
            self.power_of(&c)?;
            let mut scratch = std::mem::take(&mut self.scratch);
            let hi_bin = excitation_band
                .map_or(top_bin, |(_, h)| {
                    ((h * 1.02 / df).ceil() as usize).max(top_bin)
                })
                .min(last);
            let bins = super::super::floor::strong_peaks(
                &self.power,
                first,
                hi_bin,
                MAX_PEAKS,
                &mut scratch,
            );
            let peaks: Vec<f64> = bins.iter().map(|&i| i as f64 * df).collect();
            let exc = excitation_hz.or_else(|| {
                let (elo, ehi) = excitation_band?;
                bins.iter()
                    .copied()
                    .filter(|&i| {
                        let f = i as f64 * df;
                        f >= elo * 0.98 && f <= ehi * 1.02
                    })
                    .max_by(|&a, &b| self.power[a].total_cmp(&self.power[b]))
                    .map(|i| {
                        let cf = i as f64 * df;
                        golden_max(cf - 0.6 * df, cf + 0.6 * df, 24, &mut |f| {
                            let (re, im) = self.line(&c, 0.0, f, fs);
                            re * re + im * im
                        })
                        .0
                    })
            });
            if used_exc.is_none() {
                used_exc = exc;
            }
            let known: Vec<f64> = exc
                .map(|e| {
                    (1..=3)
                        .map(|m| f64::from(m) * e)
                        .filter(|&f| f > 2.0 * df && f < nyq - 2.0 * df)
                        .collect()
                })
                .unwrap_or_default();
            for &f in &known {
                self.subtract(&mut c, f, fs);
            }
            self.power_of(&c)?;
            let mut excl = known.clone();
            excl.extend(peaks);
            let floor: Vec<f64> = (0..=top_bin)
                .map(|i| {
                    let f = i as f64 * df;
                    super::super::floor::coloured_variance(
                        &self.power,
                        df,
                        f,
                        &excl,
                        first,
                        last,
                        &mut scratch,
                        g2,
                    )
                    .unwrap_or(g2)
                })
                .collect();
            self.scratch = scratch;
            cleaned_all.push(c);
            floors.push(floor);
            knowns.push(known);
        }
        // (capped comb, Σ ln(1 + |X|²/σ²)): the capped one is flat where its strong
        // orders stay within their main lobes; the logarithmic one peaks where the lines
        // are, without one strong line ruling it.
        let comb = |f: f64| -> (f64, f64) {
            let (mut sum, mut logs) = (0.0, 0.0);
            for ((c, floor), known) in cleaned_all.iter().zip(&floors).zip(&knowns) {
                for k in 1..=orders {
                    let fk = f64::from(k) * f;
                    if fk >= nyq - 2.0 * df || known.iter().any(|&g| (fk - g).abs() <= 2.0 * df) {
                        sum += 2.0;
                        logs += 3f64.ln();
                        continue;
                    }
                    let i = ((fk / df).round() as usize).min(floor.len() - 1);
                    let (re, im) = self.line(c, 0.0, fk, fs);
                    let z = (re * re + im * im) / floor[i].max(f64::MIN_POSITIVE);
                    sum += z.min(COMB_CAP);
                    logs += z.ln_1p();
                }
            }
            (sum, logs)
        };
        let step = 0.2 * df / k_max;
        let steps = (((hi - lo) / step).ceil() as usize).max(2);
        let mut values: Vec<(f64, f64, f64)> = Vec::with_capacity(steps + 1);
        let mut top = f64::NEG_INFINITY;
        for i in 0..=steps {
            let f = lo + (hi - lo) * i as f64 / steps as f64;
            let (v, l) = comb(f);
            values.push((f, v, l));
            top = top.max(v);
        }
        // On the capped comb's plateau (within 1 of its maximum), the logarithmic
        // comb's best, refined by golden section.
        let (f1, _, _) = values
            .iter()
            .copied()
            .filter(|v| v.1 >= top - 1.0)
            .max_by(|a, b| a.2.total_cmp(&b.2))
            .unwrap_or((lo, top, 0.0));
        let (bf, _) = golden_max((f1 - step).max(lo), (f1 + step).min(hi), 16, &mut |f| {
            comb(f).1
        });
        let bv = comb(bf).0;
        // Without each window's two largest terms: two foreign lines that happen to sit
        // on two orders of some frequency in a wide range make no comb.
        let robust: f64 = cleaned_all
            .iter()
            .zip(&floors)
            .zip(&knowns)
            .map(|((c, floor), known)| {
                let mut t: Vec<f64> = (1..=orders)
                    .map(|k| {
                        let fk = f64::from(k) * bf;
                        if fk >= nyq - 2.0 * df || known.iter().any(|&g| (fk - g).abs() <= 2.0 * df)
                        {
                            return 2.0;
                        }
                        let i = ((fk / df).round() as usize).min(floor.len() - 1);
                        let (re, im) = self.line(c, 0.0, fk, fs);
                        ((re * re + im * im) / floor[i].max(f64::MIN_POSITIVE)).min(COMB_CAP)
                    })
                    .collect();
                t.sort_by(f64::total_cmp);
                t.iter()
                    .take(t.len().saturating_sub(ROBUST_DROP))
                    .sum::<f64>()
            })
            .sum();
        let mut caps: Vec<f64> = values.iter().map(|v| v.1).collect();
        let mid = caps.len() / 2;
        let median = *caps.select_nth_unstable_by(mid, f64::total_cmp).1;
        let looks = ((hi - lo) * k_max / df).max(1.0);
        let w = windows.len().max(1) as f64;
        let dof = 2.0 * k_max * w;
        let kept = (k_max - ROBUST_DROP as f64).max(1.0);
        Ok(CombPeak {
            hz: bf,
            statistic: bv,
            threshold: crate::numeric::gamma::chi2_isf(dof, 1e-3 / looks),
            robust_statistic: robust,
            robust_threshold: crate::numeric::gamma::chi2_isf(2.0 * kept * w, 1e-3 / looks),
            median_statistic: median,
            windows: windows.len(),
            orders,
            excitation_hz: used_exc,
        })
    }
}
