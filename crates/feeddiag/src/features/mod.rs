//! Features of a vibration record: time-domain statistics, and envelope-spectrum metrics
//! at the bearing's fault frequencies, gathered into a [`FeatureVector`].
//!
//! Simulated and measured records go through the very same code ([`FeatureExtractor`]),
//! so a signature-library entry and a diagnosed window are comparable by construction.

pub mod bands;
pub mod envelope_orders;
mod error;
pub mod extractor;
pub mod floor;
pub mod orders;
pub mod series;
pub mod source;
pub mod time;
pub mod vector;

pub use error::FeatureError;
pub use extractor::{extract, Analysis, BandChoice, FeatureConfig, FeatureExtractor};
pub use series::{FaultSeries, HarmonicMetric, SeriesMetrics};
pub use time::TimeFeatures;
pub use vector::{Feature, FeatureSchema, FeatureVector};
