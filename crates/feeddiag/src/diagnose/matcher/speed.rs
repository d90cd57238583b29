//! The shaft speed from the record itself (tacholess), for a record that carries none
//! and a caller who gives none.
//!
//! # What a record of this machine shows of its speed
//! Measured on the model's records (`feeddiag simulate`, 3 s at 16 rad/s, 120 Hz, 50 N,
//! displacement): the model has no shaft line at all (no unbalance, no runout: the
//! spectrum at 1× and 2× of the shaft, 2.55 and 5.09 Hz, is at the numerical floor,
//! 1e-15 m); a healthy bearing's varying-compliance line at `Z·f_cage` = BPFO is as
//! small (1e-15 m), and the excitation's sidebands at `f ± BPFO` reach 3e-13 m — three
//! orders of magnitude below the noise of a 1 s window at 20 dB (5e-10 m). **A healthy
//! record's speed is therefore unobservable** at any usable SNR, and the estimate
//! refuses it. What does carry the speed is the defect's own comb at BPFO (Eq 34,
//! `BPFO ∝ ω`).
//!
//! # The estimate
//! The phase-free comb `S(f) = Σ_w Σ_k min(|X_w(k·f)|²/σ_k², 20)` over the first
//! [`TACHOLESS_WINDOWS`] windows and the 8 orders
//! ([`crate::features::orders::OrderPlan::comb_search`]) is maximised over the BPFO of
//! the library's whole speed range, widened by the order search's ±3 %
//! ([`super::lines::SEARCH`]) for slip. The library's range spans less than an octave
//! (12–20 rad/s for the shipped one), so the comb of `f/2` or `2f` cannot win over `f`'s
//! within it. The speed is `ω = 2π·f/BPFO(1 Hz)`; the diagnosis then measures the
//! orders with the ordinary ±3 % search about it. A maximum below the threshold (χ²
//! with `2·8·W` degrees of freedom at 10⁻³ over the independent frequencies searched),
//! or one that is significant only by its two strongest orders (two foreign lines fall
//! on two orders of some frequency in so wide a range often enough: measured, eval
//! seed 9223, pink noise + 2 tones, 9 of 200 healthy records got a speed and 3 were
//! called defective before this), is a refusal: no defect comb, so no speed — the
//! caller must give it.
//!
//! What it cannot tell: slip from speed (the speed reported is the one the defect's
//! lines imply, as `implied_speed_rad_s` is); a foreign harmonic family whose
//! fundamental lies in the BPFO range (it is taken for the defect's comb, and the
//! diagnosis that follows says whether the library has anything like it).

use serde::Serialize;

use super::Matcher;
use crate::features::orders::{CombPeak, OrderPlan};
use crate::signal::ResamplePlan;

/// Windows (of the library's length, from the record's start, not overlapping) that the
/// tacholess estimate sums.
pub const TACHOLESS_WINDOWS: usize = 4;

/// The speed found in a record, and how ([`Matcher::estimate_speed`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SpeedEstimate {
    /// The motor (shaft) speed the defect's lines imply, rad/s.
    pub speed_rad_s: f64,
    /// The speed to match at: `speed_rad_s` within the library's grid (an estimate up
    /// to 3 % beyond the grid's edge, by slip, is matched at the edge, whose ±3 % order
    /// search reaches the lines).
    pub matched_speed_rad_s: f64,
    /// The same, rpm.
    pub speed_rpm: f64,
    /// The defect's fundamental it rests on (BPFO, measured), Hz.
    pub bpfo_hz: f64,
    /// What the estimate rests on: `defect_comb` (the comb of the defect's lines at
    /// BPFO orders).
    pub method: &'static str,
    /// The comb statistic at `bpfo_hz` and its significance threshold.
    pub statistic: f64,
    /// Threshold of `statistic`.
    pub threshold: f64,
    /// Windows summed.
    pub windows: usize,
    /// The BPFO range searched, Hz.
    pub searched_bpfo_hz: [f64; 2],
    /// The speed range that corresponds to, rad/s (the library's, widened by ±3 %).
    pub searched_speed_rad_s: [f64; 2],
    /// The excitation subtracted first, Hz (given, or found; `None`: none).
    pub excitation_hz: Option<f64>,
}

/// Why no speed could be estimated from a record.
#[derive(Debug, thiserror::Error)]
pub enum SpeedError {
    /// The library has no order-line model (no bearing, no BPFO orders).
    #[error("the library has no order-line features: a speed cannot be estimated with it")]
    NoOrderModel,
    /// Fewer samples than one window.
    #[error(
        "{got} samples, fewer than one window of {needed}: too short to estimate the speed from"
    )]
    TooShort {
        /// Samples needed (at the record's rate).
        needed: usize,
        /// Samples given.
        got: usize,
    },
    /// The rate cannot be resampled to the library's.
    #[error("sampled at {got} Hz: cannot be resampled to the library's {library} Hz")]
    SampleRate {
        /// The record's rate, Hz.
        got: f64,
        /// The library's, Hz.
        library: f64,
    },
    /// No significant comb: a healthy bearing, or a defect too weak (module
    /// documentation).
    #[error("no defect lines in it: the comb of BPFO orders peaks at {best_hz:.3} Hz with {statistic:.1} (threshold {threshold:.1}), {robust:.1} without its two strongest orders (threshold {robust_threshold:.1}) — a defect's comb exceeds both — over the BPFO of {low_rad_s:.2}–{high_rad_s:.2} rad/s (a healthy bearing's lines are below the noise, and this machine shows no shaft line): the speed cannot be estimated from the record")]
    Unobservable {
        /// Where the comb was best, Hz.
        best_hz: f64,
        /// Its statistic.
        statistic: f64,
        /// The threshold.
        threshold: f64,
        /// The statistic without each window's two largest terms.
        robust: f64,
        /// Its threshold.
        robust_threshold: f64,
        /// Speed range searched, rad/s.
        low_rad_s: f64,
        /// Speed range searched, rad/s.
        high_rad_s: f64,
    },
    /// The comb could not be computed.
    #[error(transparent)]
    Signal(#[from] crate::signal::SignalError),
}

impl Matcher {
    /// The motor speed from the defect's lines in `samples` (at `sample_rate_hz`), for
    /// a record that carries none (module documentation). `excitation_hz`: the
    /// excitation's frequency if known (else it is looked for in the library's band).
    ///
    /// # Errors
    /// [`SpeedError`]: no order model in the library, fewer samples than a window, a
    /// rate that cannot be resampled, or no significant comb (the speed is then
    /// unobservable: a refusal, not a guess).
    pub fn estimate_speed(
        &self,
        samples: &[f64],
        sample_rate_hz: f64,
        excitation_hz: Option<f64>,
    ) -> Result<SpeedEstimate, SpeedError> {
        let om = self.orders.as_ref().ok_or(SpeedError::NoOrderModel)?;
        let (Some(&w_lo), Some(&w_hi)) = (self.grid.speeds.first(), self.grid.speeds.last()) else {
            return Err(SpeedError::NoOrderModel);
        };
        let fs = self.sample_rate_hz;
        let x: Vec<f64> = if (sample_rate_hz - fs).abs() > 1e-9 * fs {
            let mut plan =
                ResamplePlan::new(sample_rate_hz, fs).map_err(|_| SpeedError::SampleRate {
                    got: sample_rate_hz,
                    library: fs,
                })?;
            let mut out = Vec::new();
            plan.process(samples, &mut out)?;
            out
        } else {
            samples.to_vec()
        };
        let n = self.window_samples;
        if n == 0 || x.len() < n {
            return Err(SpeedError::TooShort {
                needed: self.window_samples_at(sample_rate_hz),
                got: samples.len(),
            });
        }
        let windows: Vec<&[f64]> = x.chunks_exact(n).take(TACHOLESS_WINDOWS).collect();
        let margin = super::lines::SEARCH;
        let (s_lo, s_hi) = (w_lo * (1.0 - margin), w_hi * (1.0 + margin));
        let range = (om.bpfo(s_lo), om.bpfo(s_hi));
        let band = match (self.grid.excitations.first(), self.grid.excitations.last()) {
            (Some(&a), Some(&b)) if a.is_finite() && b.is_finite() && b > 0.0 => Some((a, b)),
            _ => None,
        };
        let mut plan = OrderPlan::new(n, fs)?;
        let peak: CombPeak = plan.comb_search(&windows, fs, range, 8, excitation_hz, band)?;
        if !peak.significant() {
            return Err(SpeedError::Unobservable {
                best_hz: peak.hz,
                statistic: peak.statistic,
                threshold: peak.threshold,
                robust: peak.robust_statistic,
                robust_threshold: peak.robust_threshold,
                low_rad_s: s_lo,
                high_rad_s: s_hi,
            });
        }
        // BPFO is proportional to the speed (Eq 34).
        let speed = s_lo * peak.hz / range.0;
        Ok(SpeedEstimate {
            speed_rad_s: speed,
            speed_rpm: speed * 60.0 / (2.0 * std::f64::consts::PI),
            matched_speed_rad_s: speed.clamp(w_lo, w_hi),
            bpfo_hz: peak.hz,
            method: "defect_comb",
            statistic: peak.statistic,
            threshold: peak.threshold,
            windows: peak.windows,
            searched_bpfo_hz: [range.0, range.1],
            searched_speed_rad_s: [s_lo, s_hi],
            excitation_hz: peak.excitation_hz,
        })
    }
}
