//! A vibration record: samples plus the metadata that travels with them.
//!
//! Simulated and measured signals both become a [`Record`], and every feature, spectrum
//! and diagnosis downstream takes one. Nothing downstream guesses the sample rate, the
//! units or the shaft speed: they are here, or explicitly absent.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// Physical quantity and unit of the samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Units {
    /// Displacement in metres.
    Metre,
    /// Velocity in metres per second.
    MetrePerSecond,
    /// Acceleration in metres per second squared.
    MetrePerSecondSquared,
    /// Acceleration in standard gravities (CWRU, MFPT).
    StandardGravity,
    /// Dimensionless or unknown: the file did not say.
    Unknown,
    /// Anything else, as the source named it.
    Other(String),
}

impl Units {
    /// Short unit symbol for messages, CSV headers and plots.
    pub fn symbol(&self) -> &str {
        match self {
            Units::Metre => "m",
            Units::MetrePerSecond => "m/s",
            Units::MetrePerSecondSquared => "m/s^2",
            Units::StandardGravity => "g",
            Units::Unknown => "1",
            Units::Other(s) => s,
        }
    }

    /// Parse a unit symbol as written in file metadata (`m`, `m/s`, `m/s^2`, `g`, ...).
    pub fn from_symbol(s: &str) -> Units {
        match s.trim() {
            "m" => Units::Metre,
            "m/s" => Units::MetrePerSecond,
            "m/s^2" | "m/s2" | "m/s²" => Units::MetrePerSecondSquared,
            "g" => Units::StandardGravity,
            "" | "1" | "unknown" => Units::Unknown,
            other => Units::Other(other.to_string()),
        }
    }

    /// The SI unit these units measure the same quantity in, and the factor that turns a
    /// sample into it: 1 for `m`, `m/s`, `m/s²`; 9.806 65 for `g` (the standard gravity,
    /// exact by definition); the decimal prefixes `mm`, `µm` (`um`), `nm` of each; and
    /// the inch's (`in`, `mil`, `in/s`, `ips`), 0.0254 m exactly. `None`: dimensionless,
    /// unknown, or units of no kinematic quantity.
    pub fn in_si(&self) -> Option<(Units, f64)> {
        const G: f64 = 9.806_65;
        const INCH: f64 = 0.0254;
        let (u, f) = match self {
            Units::Metre => (Units::Metre, 1.0),
            Units::MetrePerSecond => (Units::MetrePerSecond, 1.0),
            Units::MetrePerSecondSquared => (Units::MetrePerSecondSquared, 1.0),
            Units::StandardGravity => (Units::MetrePerSecondSquared, G),
            Units::Unknown => return None,
            Units::Other(s) => {
                let s = s.trim();
                let (base, rest) = match s.split_once('/') {
                    Some((b, r)) => (b, Some(r)),
                    None => (s, None),
                };
                let length = match base {
                    "mm" => 1e-3,
                    "um" | "µm" | "μm" => 1e-6,
                    "nm" => 1e-9,
                    "in" => INCH,
                    "mil" => 1e-3 * INCH,
                    "ips" if rest.is_none() => return Some((Units::MetrePerSecond, INCH)),
                    "mg" if rest.is_none() => {
                        return Some((Units::MetrePerSecondSquared, 1e-3 * G))
                    }
                    _ => return None,
                };
                match rest {
                    None => (Units::Metre, length),
                    Some("s") => (Units::MetrePerSecond, length),
                    Some("s^2" | "s2" | "s²") => (Units::MetrePerSecondSquared, length),
                    Some(_) => return None,
                }
            }
        };
        Some((u, f))
    }
}

/// A harmonic excitation applied to the machine while it was recorded, if known.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Excitation {
    /// Excitation frequency f, Hz.
    pub frequency_hz: f64,
    /// Excitation amplitude F0, N.
    pub force_n: f64,
}

/// Metadata of a record (compare ObsPy's `Trace.stats`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordMeta {
    /// Sample rate, Hz. Always finite and positive in a valid record.
    pub sample_rate_hz: f64,
    /// Channel name (`DE`, `FE`, `x`, `/vibration/nut`, ...).
    pub channel: String,
    /// Units of the samples.
    pub units: Units,
    /// Shaft (motor) speed, Hz (revolutions per second), if known.
    pub shaft_speed_hz: Option<f64>,
    /// Harmonic excitation, if known.
    pub excitation: Option<Excitation>,
    /// Where the samples came from: a file path, `simulation`, `stdin`.
    pub source: String,
    /// Time of the first sample, s, relative to the source's origin.
    pub start_time_s: f64,
    /// Further descriptive metadata as the source gave it (`sensor`, `load_lbf`,
    /// `machine`, ...). Empty unless a reader or writer fills it.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub attributes: BTreeMap<String, String>,
    /// What a reader noticed but did not treat as an error (an inferred sample rate, a gap
    /// in an MCAP stream, ...). Empty for a clean read.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

impl RecordMeta {
    /// Metadata with the given rate and channel; everything else unknown.
    pub fn new(sample_rate_hz: f64, channel: impl Into<String>) -> Self {
        RecordMeta {
            sample_rate_hz,
            channel: channel.into(),
            units: Units::Unknown,
            shaft_speed_hz: None,
            excitation: None,
            source: String::new(),
            start_time_s: 0.0,
            attributes: BTreeMap::new(),
            warnings: Vec::new(),
        }
    }
}

/// Samples of one channel with their metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// The samples, uniformly spaced at `meta.sample_rate_hz`.
    pub samples: Vec<f64>,
    /// Metadata.
    pub meta: RecordMeta,
}

/// Why a record is not fit for analysis.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RecordError {
    /// No samples at all.
    #[error("record '{source_name}' has no samples")]
    Empty {
        /// Source of the record.
        source_name: String,
    },
    /// A NaN or infinite sample.
    #[error("record '{source_name}': sample {index} is {value} (expected a finite number)")]
    NonFinite {
        /// Source of the record.
        source_name: String,
        /// Index of the first offending sample.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// Sample rate not finite and positive.
    #[error("record '{source_name}': sample rate {value} Hz (expected a finite rate > 0)")]
    BadSampleRate {
        /// Source of the record.
        source_name: String,
        /// The rate given.
        value: f64,
    },
}

impl Record {
    /// A record from samples and metadata, without checks (see [`Record::validate`]).
    pub fn new(samples: Vec<f64>, meta: RecordMeta) -> Self {
        Record { samples, meta }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Duration covered by the samples, s.
    pub fn duration_s(&self) -> f64 {
        self.samples.len() as f64 / self.meta.sample_rate_hz
    }

    /// Check that the record can be analysed: a positive finite rate, at least one sample,
    /// every sample finite.
    ///
    /// # Errors
    /// The first problem found, naming the source, and for samples the index.
    pub fn validate(&self) -> Result<(), RecordError> {
        let source_name = self.meta.source.clone();
        if !(self.meta.sample_rate_hz.is_finite() && self.meta.sample_rate_hz > 0.0) {
            return Err(RecordError::BadSampleRate {
                source_name,
                value: self.meta.sample_rate_hz,
            });
        }
        if self.samples.is_empty() {
            return Err(RecordError::Empty { source_name });
        }
        if let Some((index, &value)) = self
            .samples
            .iter()
            .enumerate()
            .find(|(_, v)| !v.is_finite())
        {
            return Err(RecordError::NonFinite {
                source_name,
                index,
                value,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validate_names_the_problem() {
        let mut r = Record::new(vec![1.0, f64::NAN], RecordMeta::new(10.0, "x"));
        assert!(matches!(
            r.validate(),
            Err(RecordError::NonFinite { index: 1, .. })
        ));
        r.samples.clear();
        assert!(matches!(r.validate(), Err(RecordError::Empty { .. })));
        r.samples.push(0.0);
        r.meta.sample_rate_hz = 0.0;
        assert!(matches!(
            r.validate(),
            Err(RecordError::BadSampleRate { .. })
        ));
        r.meta.sample_rate_hz = 1.0;
        assert!(r.validate().is_ok());
    }

    #[test]
    fn units_convert_to_si() {
        let si = |s: &str| Units::from_symbol(s).in_si();
        assert_eq!(si("m"), Some((Units::Metre, 1.0)));
        assert_eq!(si("g"), Some((Units::MetrePerSecondSquared, 9.806_65)));
        assert_eq!(si("mm"), Some((Units::Metre, 1e-3)));
        assert_eq!(si("µm"), Some((Units::Metre, 1e-6)));
        assert_eq!(si("um"), Some((Units::Metre, 1e-6)));
        assert_eq!(si("mm/s"), Some((Units::MetrePerSecond, 1e-3)));
        assert_eq!(si("mm/s^2"), Some((Units::MetrePerSecondSquared, 1e-3)));
        assert_eq!(si("ips"), Some((Units::MetrePerSecond, 0.0254)));
        assert_eq!(si("mil"), Some((Units::Metre, 0.0254e-3)));
        assert_eq!(si("V"), None);
        assert_eq!(si("mm/h"), None);
        assert_eq!(si(""), None);
    }

    #[test]
    fn units_round_trip() {
        for u in [
            Units::Metre,
            Units::MetrePerSecond,
            Units::MetrePerSecondSquared,
            Units::StandardGravity,
        ] {
            assert_eq!(Units::from_symbol(u.symbol()), u);
        }
    }
}
