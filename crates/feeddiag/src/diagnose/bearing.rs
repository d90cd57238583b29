//! Library-free bearing diagnosis from the squared-envelope spectrum.
//!
//! # Method
//! The benchmark of Smith & Randall (2015) on the CWRU data: envelope analysis after
//! cepstral pre-whitening (their Method 2), and envelope analysis of the band chosen by
//! the fast kurtogram (their Method 1, here on the whitened signal so that discrete
//! components cannot capture the kurtogram). Both squared-envelope spectra (SES) are
//! searched for the first `H = 3` harmonics of BPFO (outer race), BPFI (inner race) and
//! 2×BSF (rolling element) within ±2 % slip.
//!
//! # Decision, from principle
//! - A line is *detected* when it stands `T` dB above the median of its neighbouring bins,
//!   with `T` the level that the largest of the searched noise bins exceeds with
//!   probability `false_alarm` = 10⁻³ under the Rayleigh model of an SES noise floor
//!   ([`rayleigh_threshold_db`]).
//! - A line counts for a series only if it is nearer to that series' harmonic than to any
//!   harmonic of another series (CWRU's 3×BPFO and 2×BPFI are 0.7 % apart).
//! - A series is *present* when its fundamental and at least one more of its first three
//!   harmonics are detected: a bearing fault gives a harmonic series, not a lone line.
//! - The fault is the present series of largest score (Σ dB above `T` of its counted
//!   lines), over both spectra; none present → healthy.
//!
//! `confidence` (0–1) is a heuristic: for a fault, the fraction of the `H` harmonics found
//! times the score's share against the runner-up; for healthy, `1 − (most harmonics
//! counted by any series)/(H + 1)`. `severity` classes the winning series' strongest
//! line: up to 10 dB above `T` "low", up to 20 dB "medium", beyond "high". It is a coarse
//! indicator, not a defect size (that is the signature library's job).

use serde::Serialize;

use crate::features::bands::rayleigh_threshold_db;
use crate::features::{
    Analysis, BandChoice, FaultSeries, FeatureConfig, FeatureError, FeatureExtractor, TimeFeatures,
};
use crate::machine::geometry::{BearingGeometry, FaultFrequencies};
use crate::record::Record;
use crate::signal::Band;

/// The diagnosed condition of the bearing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Fault {
    /// No fault series present.
    Healthy,
    /// Outer-race defect (BPFO series).
    OuterRace,
    /// Inner-race defect (BPFI series).
    InnerRace,
    /// Rolling-element defect (2×BSF series).
    RollingElement,
    /// No usable signal: a dead or clipped sensor ([`super::validity`]); nothing was
    /// analysed.
    NoSignal,
}

impl Fault {
    /// The JSON name (`healthy`, `outer_race`, …).
    pub fn as_str(self) -> &'static str {
        match self {
            Fault::Healthy => "healthy",
            Fault::OuterRace => "outer_race",
            Fault::InnerRace => "inner_race",
            Fault::RollingElement => "rolling_element",
            Fault::NoSignal => "no_signal",
        }
    }

    fn of(series: FaultSeries) -> Fault {
        match series {
            FaultSeries::Bpfo => Fault::OuterRace,
            FaultSeries::Bpfi => Fault::InnerRace,
            _ => Fault::RollingElement,
        }
    }
}

/// The series the decision weighs.
pub const DECISION_SERIES: [FaultSeries; 3] =
    [FaultSeries::Bpfo, FaultSeries::Bpfi, FaultSeries::TwoBsf];

/// Settings of the diagnosis; `new` gives the documented method.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DiagnosisConfig {
    /// The monitored bearing.
    pub bearing: BearingGeometry,
    /// Shaft speed, Hz; overrides the record's.
    pub shaft_speed_hz: Option<f64>,
    /// Harmonics searched per series. Default 3.
    pub harmonics: u32,
    /// Relative slip tolerance. Default 0.02.
    pub slip_tolerance: f64,
    /// Probability that a noise-only search band yields a detected line. Default 10⁻³.
    pub false_alarm: f64,
    /// Detected harmonics (the fundamental among them) for a series to be present.
    /// Default 2.
    pub min_harmonics: u32,
}

impl DiagnosisConfig {
    /// The documented method for `bearing`.
    pub fn new(bearing: BearingGeometry) -> Self {
        DiagnosisConfig {
            bearing,
            shaft_speed_hz: None,
            harmonics: 3,
            slip_tolerance: 0.02,
            false_alarm: 1e-3,
            min_harmonics: 2,
        }
    }

    fn feature_config(&self, band: BandChoice) -> FeatureConfig {
        FeatureConfig {
            bearing: Some(self.bearing),
            shaft_speed_hz: self.shaft_speed_hz,
            harmonics: self.harmonics,
            slip_tolerance: self.slip_tolerance,
            band,
            prewhiten: true,
            ..FeatureConfig::default()
        }
    }
}

/// One harmonic as evidence.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HarmonicEvidence {
    /// Harmonic order.
    pub order: u32,
    /// Expected frequency, Hz.
    pub target_hz: f64,
    /// Frequency of the peak found, Hz.
    pub peak_hz: f64,
    /// Its height above the local floor, dB.
    pub db_above_floor: f64,
    /// The detection threshold, dB.
    pub threshold_db: f64,
    /// Above the threshold.
    pub detected: bool,
    /// The peak is nearer to a harmonic of this other series, so it does not count here.
    pub nearer_to: Option<String>,
    /// Larger shaft-speed sideband above its floor, dB (inner race).
    pub sideband_db: Option<f64>,
}

/// The evidence for one fault series in one envelope spectrum.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeriesEvidence {
    /// The fault this series indicates.
    pub fault: Fault,
    /// The series (`bpfo`, `bpfi`, `2bsf`).
    pub series: FaultSeries,
    /// Its fundamental, Hz.
    pub base_hz: f64,
    /// Which spectrum: `prewhitened_full_band` or `prewhitened_kurtogram_band`.
    pub spectrum: &'static str,
    /// The demodulation band, Hz.
    pub band: Band,
    /// Harmonics searched (those inside the spectrum).
    pub harmonics: Vec<HarmonicEvidence>,
    /// Harmonics detected and counted.
    pub harmonics_found: u32,
    /// Σ dB above threshold of the counted harmonics.
    pub score_db: f64,
    /// Fundamental and enough harmonics found.
    pub present: bool,
}

/// The severity indicator.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Severity {
    /// `none`, `low`, `medium` or `high`.
    pub level: &'static str,
    /// For a fault, the strongest counted line of the winning series above its floor;
    /// for healthy, the strongest line searched in any series (below the bar), dB.
    pub peak_db_above_floor: f64,
    /// Kurtosis of the raw record (3 for Gaussian), for reference.
    pub kurtosis: f64,
}

/// A diagnosis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnosis {
    /// The verdict.
    pub fault: Fault,
    /// Confidence in it, 0–1 (see the module documentation).
    pub confidence: f64,
    /// Severity indicator.
    pub severity: Severity,
    /// The evidence: every decision series in both spectra, the winner first.
    pub evidence: Vec<SeriesEvidence>,
    /// Shaft speed used, Hz.
    pub shaft_speed_hz: f64,
    /// Fault frequencies at that speed, Hz.
    pub fault_frequencies: FaultFrequencies,
    /// Time features of the record.
    pub time: TimeFeatures,
    /// The method in words.
    pub method: &'static str,
}

impl Diagnosis {
    /// The diagnosis of a record without a usable signal: `no_signal`, confidence 1 (the
    /// check is exact), no evidence, `method` saying why; `None` for a record whose time
    /// features cannot be computed (empty, or a non-finite sample).
    pub fn no_signal(
        config: &DiagnosisConfig,
        record: &Record,
        issue: &super::validity::SignalIssue,
    ) -> Option<Diagnosis> {
        let shaft = config
            .shaft_speed_hz
            .or(record.meta.shaft_speed_hz)
            .unwrap_or(f64::NAN);
        let time = TimeFeatures::compute(&record.samples).ok()?;
        Some(Diagnosis {
            fault: Fault::NoSignal,
            confidence: 1.0,
            severity: Severity {
                level: "none",
                peak_db_above_floor: 0.0,
                kurtosis: time.kurtosis,
            },
            evidence: Vec::new(),
            shaft_speed_hz: shaft,
            fault_frequencies: config.bearing.fault_frequencies(shaft),
            time,
            method: match issue {
                super::validity::SignalIssue::Dead { .. } => NO_SIGNAL_DEAD,
                super::validity::SignalIssue::Clipped { .. } => NO_SIGNAL_CLIPPED,
            },
        })
    }
}

const NO_SIGNAL_DEAD: &str = "not analysed: no signal (a constant or a few stuck values: a dead sensor or a disconnected channel)";
const NO_SIGNAL_CLIPPED: &str = "not analysed: the signal is clipped (samples piled on its extremes: the sensor or the DAQ's range saturates)";

const METHOD: &str = "squared envelope spectrum after cepstral pre-whitening, full band and fast-kurtogram band (Smith & Randall 2015 methods 2 and 1); Rayleigh floor threshold at 1e-3 false alarm per line";

/// The diagnosis of records of one length and rate, planned once.
#[derive(Debug)]
pub struct BearingDiagnoser {
    config: DiagnosisConfig,
    full: FeatureExtractor,
    kurtogram: FeatureExtractor,
}

impl BearingDiagnoser {
    /// Plan for records of `len` samples at `sample_rate_hz`.
    ///
    /// # Errors
    /// As [`FeatureExtractor::new`].
    pub fn new(
        config: DiagnosisConfig,
        sample_rate_hz: f64,
        len: usize,
    ) -> Result<Self, FeatureError> {
        let units = crate::record::Units::Unknown;
        let full = FeatureExtractor::new(
            config.feature_config(BandChoice::Full),
            sample_rate_hz,
            len,
            &units,
        )?;
        let kurtogram = FeatureExtractor::new(
            config.feature_config(BandChoice::Kurtogram),
            sample_rate_hz,
            len,
            &units,
        )?;
        Ok(BearingDiagnoser {
            config,
            full,
            kurtogram,
        })
    }

    /// Diagnose a record of the planned length and rate.
    ///
    /// # Errors
    /// As [`FeatureExtractor::analyse`]: a wrong length or rate, a non-finite sample, an
    /// unknown shaft speed.
    pub fn diagnose(&mut self, record: &Record) -> Result<Diagnosis, FeatureError> {
        let cfg = &self.config;
        let full = self.full.analyse(record)?;
        let kurt = self.kurtogram.analyse(record)?;
        let faults = full
            .fault_frequencies
            .ok_or(FeatureError::MissingShaftSpeed)?;
        let mut evidence = Vec::new();
        for (name, a) in [
            ("prewhitened_full_band", full),
            ("prewhitened_kurtogram_band", kurt),
        ] {
            for s in DECISION_SERIES {
                evidence.push(series_evidence(cfg, name, a, s, &faults));
            }
        }
        // Rank: present series by score, then the rest by harmonics found and score.
        evidence.sort_by(|a, b| {
            (b.present, b.score_db)
                .partial_cmp(&(a.present, a.score_db))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let h = f64::from(cfg.harmonics);
        let (fault, confidence, peak_db) = match evidence.first().filter(|e| e.present) {
            Some(best) => {
                let runner = evidence
                    .iter()
                    .filter(|e| e.present && e.series != best.series)
                    .map(|e| e.score_db)
                    .fold(0.0, f64::max);
                let share = best.score_db / (best.score_db + runner).max(f64::MIN_POSITIVE);
                let peak = best
                    .harmonics
                    .iter()
                    .filter(|x| x.detected && x.nearer_to.is_none())
                    .map(|x| x.db_above_floor)
                    .fold(f64::NEG_INFINITY, f64::max);
                (
                    Fault::of(best.series),
                    (f64::from(best.harmonics_found) / h * share).clamp(0.0, 1.0),
                    peak,
                )
            }
            None => {
                let most = evidence
                    .iter()
                    .map(|e| e.harmonics_found)
                    .max()
                    .unwrap_or(0);
                let peak = evidence
                    .iter()
                    .flat_map(|e| e.harmonics.iter())
                    .map(|x| x.db_above_floor)
                    .fold(f64::NEG_INFINITY, f64::max);
                (Fault::Healthy, 1.0 - f64::from(most) / (h + 1.0), peak)
            }
        };
        let threshold = evidence
            .first()
            .and_then(|e| e.harmonics.first())
            .map_or(f64::INFINITY, |x| x.threshold_db);
        let level = if fault == Fault::Healthy {
            "none"
        } else if peak_db < threshold + 10.0 {
            "low"
        } else if peak_db < threshold + 20.0 {
            "medium"
        } else {
            "high"
        };
        Ok(Diagnosis {
            fault,
            confidence,
            severity: Severity {
                level,
                peak_db_above_floor: if peak_db.is_finite() { peak_db } else { 0.0 },
                kurtosis: full.time.kurtosis,
            },
            evidence,
            shaft_speed_hz: faults.shaft_hz,
            fault_frequencies: faults,
            time: full.time,
            method: METHOD,
        })
    }

    /// The analysis behind the spectrum called `spectrum` in the evidence (the full band
    /// one for any other name), as of the last diagnosis: for plots.
    pub fn analysis(&self, spectrum: &str) -> &Analysis {
        if spectrum == "prewhitened_kurtogram_band" {
            self.kurtogram.last_analysis()
        } else {
            self.full.last_analysis()
        }
    }
}

fn series_evidence(
    cfg: &DiagnosisConfig,
    spectrum: &'static str,
    a: &Analysis,
    series: FaultSeries,
    f: &FaultFrequencies,
) -> SeriesEvidence {
    let sm = a.series.iter().find(|m| m.series == series);
    let mut harmonics = Vec::new();
    let (mut found, mut score, mut fundamental) = (0u32, 0.0, false);
    for hm in sm.iter().flat_map(|m| m.harmonics.iter()).flatten() {
        let l = &hm.line;
        let threshold_db = rayleigh_threshold_db(l.search_bins, cfg.false_alarm);
        let detected = l.db_above_floor >= threshold_db;
        let own = (l.peak_hz - l.target_hz).abs();
        let nearer_to = DECISION_SERIES
            .iter()
            .filter(|&&o| o != series)
            .find(|&&o| {
                let base = o.base_hz(f);
                (1..=cfg.harmonics + 2).any(|k| {
                    let t = f64::from(k) * base;
                    let d = (l.peak_hz - t).abs();
                    d < own && d <= cfg.slip_tolerance * t
                })
            })
            .map(|o| o.key().to_string());
        if detected && nearer_to.is_none() {
            found += 1;
            score += l.db_above_floor - threshold_db;
            fundamental |= hm.order == 1;
        }
        harmonics.push(HarmonicEvidence {
            order: hm.order,
            target_hz: l.target_hz,
            peak_hz: l.peak_hz,
            db_above_floor: l.db_above_floor,
            threshold_db,
            detected,
            nearer_to,
            sideband_db: hm.sideband_db,
        });
    }
    SeriesEvidence {
        fault: Fault::of(series),
        series,
        base_hz: series.base_hz(f),
        spectrum,
        band: a.band,
        harmonics,
        harmonics_found: found,
        score_db: score,
        present: fundamental && found >= cfg.min_harmonics,
    }
}

/// Diagnose one record with the documented method.
///
/// # Errors
/// As [`BearingDiagnoser::diagnose`].
pub fn diagnose(record: &Record, config: &DiagnosisConfig) -> Result<Diagnosis, FeatureError> {
    BearingDiagnoser::new(config.clone(), record.meta.sample_rate_hz, record.len())?
        .diagnose(record)
}
