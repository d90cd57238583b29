//! Time-domain features of a window of samples.

use serde::{Deserialize, Serialize};

use super::FeatureError;

/// Time-domain features of one window. Everything except `mean` is taken about the mean,
/// so a constant offset (a DC bias of the sensor) changes nothing but `mean`.
///
/// With `μ` the mean, `σ` the RMS about it and `y = x − μ`:
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TimeFeatures {
    /// Mean `μ`, units of the signal.
    pub mean: f64,
    /// RMS about the mean, `σ = sqrt(⟨y²⟩)` (Eq 31), units of the signal.
    pub rms: f64,
    /// Peak to peak, `max x − min x` (Eq 32), units of the signal.
    pub ptp: f64,
    /// Peak `max |y|`, units of the signal.
    pub peak: f64,
    /// Crest factor `peak/σ` (√2 for a sine), dimensionless.
    pub crest_factor: f64,
    /// Pearson kurtosis `⟨y⁴⟩/σ⁴`, non-excess: 1.5 sine, 3 Gaussian, 1 square wave.
    pub kurtosis: f64,
    /// Skewness `⟨y³⟩/σ³`, dimensionless.
    pub skewness: f64,
    /// Impulse factor `peak/⟨|y|⟩` (π/2 for a sine), dimensionless.
    pub impulse_factor: f64,
    /// Shape factor `σ/⟨|y|⟩` (π/(2√2) for a sine), dimensionless.
    pub shape_factor: f64,
    /// Clearance factor `peak/⟨sqrt|y|⟩²`, dimensionless.
    pub clearance_factor: f64,
}

impl TimeFeatures {
    /// Names of the features in [`TimeFeatures::values`] order.
    pub const NAMES: [&'static str; 10] = [
        "mean",
        "rms",
        "ptp",
        "peak",
        "crest_factor",
        "kurtosis",
        "skewness",
        "impulse_factor",
        "shape_factor",
        "clearance_factor",
    ];

    /// Which of [`TimeFeatures::NAMES`] carry the signal's units (the rest are ratios).
    pub const DIMENSIONAL: [bool; 10] = [
        true, true, true, true, false, false, false, false, false, false,
    ];

    /// Features of `x` in two passes (the mean first, for accuracy).
    ///
    /// For a constant window, whose ratios are 0/0, the ratio features are 0.
    ///
    /// # Errors
    /// [`FeatureError::Empty`] for no samples, [`FeatureError::NonFinite`] for a NaN or
    /// infinite sample.
    pub fn compute(x: &[f64]) -> Result<TimeFeatures, FeatureError> {
        if x.is_empty() {
            return Err(FeatureError::Empty);
        }
        if let Some((index, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(FeatureError::NonFinite { index, value });
        }
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        let (mut m2, mut m3, mut m4, mut abs, mut sqrt_abs) = (0.0, 0.0, 0.0, 0.0, 0.0);
        let (mut lo, mut hi, mut peak) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
        for &v in x {
            let y = v - mean;
            let y2 = y * y;
            m2 += y2;
            m3 += y2 * y;
            m4 += y2 * y2;
            abs += y.abs();
            sqrt_abs += y.abs().sqrt();
            lo = lo.min(v);
            hi = hi.max(v);
            peak = peak.max(y.abs());
        }
        let (m2, m3, m4, abs, sqrt_abs) = (m2 / n, m3 / n, m4 / n, abs / n, sqrt_abs / n);
        let rms = m2.sqrt();
        let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { 0.0 };
        Ok(TimeFeatures {
            mean,
            rms,
            ptp: hi - lo,
            peak,
            crest_factor: ratio(peak, rms),
            kurtosis: ratio(m4, m2 * m2),
            skewness: ratio(m3, m2 * rms),
            impulse_factor: ratio(peak, abs),
            shape_factor: ratio(rms, abs),
            clearance_factor: ratio(peak, sqrt_abs * sqrt_abs),
        })
    }

    /// The values in [`TimeFeatures::NAMES`] order.
    pub fn values(&self) -> [f64; 10] {
        [
            self.mean,
            self.rms,
            self.ptp,
            self.peak,
            self.crest_factor,
            self.kurtosis,
            self.skewness,
            self.impulse_factor,
            self.shape_factor,
            self.clearance_factor,
        ]
    }
}
