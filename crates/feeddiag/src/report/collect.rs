//! What a report is made of, gathered while a file is diagnosed: the waveform's
//! overview (in bounded memory, whatever the record's length), the representative
//! window's samples, one row per window, the library-free analysis, and the provenance
//! (files with their SHA-256, machine, operating point, engine, command line).

use std::io::Read;
use std::path::Path;

use serde::Serialize;
use sha2::{Digest, Sha256};

use crate::diagnose::bearing::{BearingDiagnoser, Diagnosis, DiagnosisConfig};
use crate::diagnose::matcher::{Estimate, Interval};
use crate::diagnose::stream::{WindowEstimate, WindowReport};
use crate::features::{Analysis, FeatureError};
use crate::record::Record;

/// The SHA-256 of a file's bytes, as 64 lower-case hex digits, and its length.
///
/// # Errors
/// The file cannot be read.
pub fn sha256_file(path: &Path) -> std::io::Result<(String, u64)> {
    let mut f = std::fs::File::open(path)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut n = 0u64;
    loop {
        let k = f.read(&mut buf)?;
        if k == 0 {
            break;
        }
        h.update(&buf[..k]);
        n += k as u64;
    }
    let digest = h.finalize();
    let mut hex = String::with_capacity(64);
    for b in digest.iter() {
        hex.push_str(&format!("{b:02x}"));
    }
    Ok((hex, n))
}

/// A record's waveform as the minimum and maximum of consecutive buckets of samples:
/// at most `2 × max_buckets` buckets are kept, two merged into one (and the bucket
/// doubled) when more arrive, so a day of samples costs what a second does.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Overview {
    /// Samples per bucket.
    pub bucket: u64,
    /// Each full bucket's (min, max).
    pub buckets: Vec<(f64, f64)>,
    max_buckets: usize,
    partial: Option<(f64, f64)>,
    partial_n: u64,
    /// Samples pushed.
    pub samples: u64,
}

impl Overview {
    /// An overview of at most about `max_buckets` (at least 16) buckets.
    pub fn new(max_buckets: usize) -> Self {
        Overview {
            bucket: 1,
            buckets: Vec::new(),
            max_buckets: max_buckets.max(16),
            partial: None,
            partial_n: 0,
            samples: 0,
        }
    }

    /// Add samples.
    pub fn push(&mut self, chunk: &[f64]) {
        for &x in chunk {
            self.samples += 1;
            if !x.is_finite() {
                continue;
            }
            let p = self.partial.get_or_insert((x, x));
            p.0 = p.0.min(x);
            p.1 = p.1.max(x);
            self.partial_n += 1;
            if self.partial_n >= self.bucket {
                if let Some(p) = self.partial.take() {
                    self.buckets.push(p);
                }
                self.partial_n = 0;
                if self.buckets.len() >= 2 * self.max_buckets {
                    self.buckets = self
                        .buckets
                        .chunks(2)
                        .map(|c| {
                            c.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, b| {
                                (a.0.min(b.0), a.1.max(b.1))
                            })
                        })
                        .collect();
                    self.bucket *= 2;
                }
            }
        }
    }

    /// The overview as a polyline that strokes each bucket from its minimum to its
    /// maximum, at times `t0 + k·bucket/fs`, s.
    pub fn polyline(&self, sample_rate_hz: f64, t0: f64) -> Vec<(f64, f64)> {
        let dt = self.bucket as f64 / sample_rate_hz;
        let mut v = Vec::with_capacity(2 * self.buckets.len() + 2);
        for (k, &(lo, hi)) in self.buckets.iter().chain(self.partial.iter()).enumerate() {
            let t = t0 + (k as f64 + 0.5) * dt;
            if k % 2 == 0 {
                v.extend([(t, lo), (t, hi)]);
            } else {
                v.extend([(t, hi), (t, lo)]);
            }
        }
        v
    }
}

/// One window of a diagnosis, as the report's running-estimate chart needs it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WindowRow {
    /// Window number.
    pub window: u64,
    /// Start, s.
    pub start_time_s: f64,
    /// The window's class (`healthy`, a shape, a fault, `no_match`, `no_signal`).
    pub class: String,
    /// Its confidence, 0–1.
    pub confidence: f64,
    /// The window's length estimate (library, defect windows).
    pub length_mm: Option<Interval>,
    /// All windows so far matched together: the length (library, defect).
    pub combined_length_mm: Option<Interval>,
    /// The running vote's class after this window.
    pub running_class: Option<String>,
    /// Its vote share.
    pub running_share: f64,
}

impl WindowRow {
    /// The row of a window matched against a library.
    pub fn library(r: &WindowReport<Estimate>) -> Self {
        let class = if r.validity.is_some() {
            crate::diagnose::stream::NO_SIGNAL.to_string()
        } else {
            r.estimate.class().to_string()
        };
        WindowRow {
            window: r.window,
            start_time_s: r.start_time_s,
            class,
            confidence: r.estimate.confidence(),
            length_mm: (r.estimate.defect && !r.estimate.no_match).then_some(r.estimate.length_mm),
            combined_length_mm: r
                .combined
                .as_ref()
                .filter(|c| c.defect && !c.no_match)
                .map(|c| c.length_mm),
            running_class: r.running.class.clone(),
            running_share: r.running.vote_share,
        }
    }

    /// The row of a window of the library-free bearing diagnosis.
    pub fn bearing(r: &WindowReport<Diagnosis>) -> Self {
        WindowRow {
            window: r.window,
            start_time_s: r.start_time_s,
            class: r.estimate.fault.as_str().to_string(),
            confidence: r.estimate.confidence,
            length_mm: None,
            combined_length_mm: None,
            running_class: r.running.class.clone(),
            running_share: r.running.vote_share,
        }
    }
}

/// The library-free diagnosis of one window with its two analyses (full band and
/// kurtogram band), for the report's envelope and kurtogram charts.
#[derive(Debug, Clone, PartialEq)]
pub struct BearingView {
    /// The diagnosis.
    pub diagnosis: Diagnosis,
    /// The full-band analysis (pre-whitened).
    pub full: Analysis,
    /// The kurtogram-band analysis (with the kurtogram).
    pub kurtogram: Analysis,
    /// Harmonics searched per series.
    pub harmonics: u32,
    /// The window's start, s.
    pub start_time_s: f64,
}

impl BearingView {
    /// Diagnose `window` with `config` and keep the analyses.
    ///
    /// # Errors
    /// As [`BearingDiagnoser::diagnose`].
    pub fn of(window: &Record, config: DiagnosisConfig) -> Result<Self, FeatureError> {
        let harmonics = config.harmonics;
        let mut d = BearingDiagnoser::new(config, window.meta.sample_rate_hz, window.len())?;
        let diagnosis = d.diagnose(window)?;
        Ok(BearingView {
            diagnosis,
            full: d.analysis("prewhitened_full_band").clone(),
            kurtogram: d.analysis("prewhitened_kurtogram_band").clone(),
            harmonics,
            start_time_s: window.meta.start_time_s,
        })
    }
}

/// The record as the report shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordView {
    /// The waveform's overview.
    pub overview: Overview,
    /// Time of the record's first sample, s (the file's start time: the overview's
    /// origin, on the windows' clock).
    pub start_time_s: f64,
    /// The representative window (the samples the spectrum is of).
    pub window: Record,
}

/// A library as the provenance names it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LibraryInfo {
    /// The file, as named to the user.
    pub file: String,
    /// Its SHA-256 (`None` when it could not be read again).
    pub sha256: Option<String>,
    /// Its grid and build in words (name, value).
    pub grid: Vec<(String, String)>,
}

/// Where a diagnosis comes from: enough to reproduce it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Provenance {
    /// The file diagnosed, as named to the user.
    pub file: String,
    /// Its SHA-256 and size in bytes (`None` when it could not be read again).
    pub file_sha256: Option<(String, u64)>,
    /// The machine or bearing (name, value).
    pub machine: Vec<(String, String)>,
    /// The operating point and the record's settings (name, value).
    pub operating_point: Vec<(String, String)>,
    /// The library, for a library diagnosis.
    pub library: Option<LibraryInfo>,
    /// The engine's version.
    pub engine_version: String,
    /// The command line that made the report.
    pub command_line: String,
}

impl Provenance {
    /// The engine's version (`CARGO_PKG_VERSION` of the `feeddiag` crate).
    pub fn engine_version() -> String {
        env!("CARGO_PKG_VERSION").to_string()
    }
}

impl LibraryInfo {
    /// A library's provenance from its header: the file's SHA-256 (read again from
    /// `path`), its build and grid.
    pub fn of(file: &str, path: &Path, header: &crate::library::Header) -> Self {
        let json = |v: &dyn erased::Json| v.json();
        let g = &header.grid;
        let mut grid = vec![
            (
                "entries".to_string(),
                format!("{} ({} cells)", header.entries, header.grid_cells),
            ),
            (
                "built by".to_string(),
                format!("feeddiag {}", header.engine_version),
            ),
            (
                "records".to_string(),
                format!(
                    "{} of {} samples at {} Hz",
                    header.quantity.name(),
                    header.window_samples,
                    header.sample_rate_hz
                ),
            ),
            ("machine".to_string(), header.machine.name.clone()),
            ("defects".to_string(), json(&g.defects)),
            ("operating".to_string(), json(&g.operating)),
        ];
        if let Some(n) = &g.noise {
            grid.push((
                "noise".to_string(),
                format!("{} dB SNR, seed {}", n.snr_db, n.seed),
            ));
        }
        LibraryInfo {
            file: file.to_string(),
            sha256: sha256_file(path).ok().map(|(h, _)| h),
            grid,
        }
    }
}

mod erased {
    /// A value written as compact JSON for the provenance table.
    pub(super) trait Json {
        fn json(&self) -> String;
    }
    impl<T: serde::Serialize> Json for T {
        fn json(&self) -> String {
            serde_json::to_string(self).unwrap_or_default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overview_keeps_extremes_in_bounded_buckets() {
        let mut o = Overview::new(16);
        let n = 100_003usize;
        let x: Vec<f64> = (0..n).map(|i| ((i * 7919) % 1000) as f64).collect();
        for c in x.chunks(777) {
            o.push(c);
        }
        assert_eq!(o.samples, n as u64);
        assert!(o.buckets.len() < 32, "{} buckets", o.buckets.len());
        let lo = o.buckets.iter().map(|b| b.0).fold(f64::INFINITY, f64::min);
        let hi = o
            .buckets
            .iter()
            .map(|b| b.1)
            .fold(f64::NEG_INFINITY, f64::max);
        assert_eq!((lo, hi), (0.0, 999.0));
        // Every full bucket's extremes are those of its samples.
        let b = o.bucket as usize;
        for (k, &(mn, mx)) in o.buckets.iter().enumerate() {
            let s = &x[k * b..(k + 1) * b];
            assert_eq!(mn, s.iter().copied().fold(f64::INFINITY, f64::min));
            assert_eq!(mx, s.iter().copied().fold(f64::NEG_INFINITY, f64::max));
        }
    }

    #[test]
    fn sha256_of_a_known_text() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("abc");
        std::fs::write(&p, b"abc").unwrap();
        let (h, n) = sha256_file(&p).unwrap();
        assert_eq!(n, 3);
        // FIPS 180-2, appendix B.1.
        assert_eq!(
            h,
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }
}
