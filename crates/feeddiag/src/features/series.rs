//! Fault-frequency series and their metrics in an envelope spectrum.

use serde::{Deserialize, Serialize};

use super::bands::LineMetric;
use crate::machine::geometry::FaultFrequencies;

/// A family of envelope-spectrum lines that a bearing defect produces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultSeries {
    /// Outer-race defect: harmonics of BPFO.
    Bpfo,
    /// Inner-race defect: harmonics of BPFI, with shaft-speed sidebands.
    Bpfi,
    /// Ball spin frequency harmonics.
    Bsf,
    /// Rolling-element defect striking both races: harmonics of 2×BSF (JSON `2bsf`).
    #[serde(rename = "2bsf")]
    TwoBsf,
    /// Cage (fundamental train) frequency harmonics.
    Ftf,
}

impl FaultSeries {
    /// Every series, in feature order.
    pub const ALL: [FaultSeries; 5] = [
        FaultSeries::Bpfo,
        FaultSeries::Bpfi,
        FaultSeries::Bsf,
        FaultSeries::TwoBsf,
        FaultSeries::Ftf,
    ];

    /// Key used in feature names (`env_<key>_h1_db`).
    pub fn key(self) -> &'static str {
        match self {
            FaultSeries::Bpfo => "bpfo",
            FaultSeries::Bpfi => "bpfi",
            FaultSeries::Bsf => "bsf",
            FaultSeries::TwoBsf => "2bsf",
            FaultSeries::Ftf => "ftf",
        }
    }

    /// Fundamental of the series, Hz.
    pub fn base_hz(self, f: &FaultFrequencies) -> f64 {
        match self {
            FaultSeries::Bpfo => f.bpfo_hz,
            FaultSeries::Bpfi => f.bpfi_hz,
            FaultSeries::Bsf => f.bsf_hz,
            FaultSeries::TwoBsf => 2.0 * f.bsf_hz,
            FaultSeries::Ftf => f.ftf_hz,
        }
    }

    /// True for the series whose lines carry shaft-speed sidebands (inner race: the
    /// defect turns with the shaft through the load zone).
    pub fn has_shaft_sidebands(self) -> bool {
        self == FaultSeries::Bpfi
    }
}

/// One harmonic of a series: the line, and for inner-race lines the larger of the two
/// shaft-speed sidebands `peak ± f_shaft`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HarmonicMetric {
    /// Harmonic order, 1 = fundamental.
    pub order: u32,
    /// The line at `order × base`.
    pub line: LineMetric,
    /// Height of the larger shaft sideband above its own floor, dB (inner race only).
    pub sideband_db: Option<f64>,
}

/// Metrics of the first harmonics of one series.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeriesMetrics {
    /// Which series.
    pub series: FaultSeries,
    /// Its fundamental, Hz.
    pub base_hz: f64,
    /// Harmonics `1..=H`; `None` where the harmonic lies beyond the spectrum.
    pub harmonics: Vec<Option<HarmonicMetric>>,
}
