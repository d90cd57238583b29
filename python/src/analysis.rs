//! `feeddiag.features` (as `features FILE --json`) and `feeddiag.diagnose_bearing` (as
//! `diagnose FILE --bearing NAME --json`).

use pyo3::prelude::*;

use feeddiag::diagnose::session::{bearing_session, speed_override_warning, SessionError};
use feeddiag::diagnose::stream::StreamConfig;
use feeddiag::documents;
use feeddiag::features::source::{features_of_source, SourceOptions};
use feeddiag::features::{BandChoice, FeatureConfig};
use feeddiag::io::{RecordSource, SampleSource};
use feeddiag::machine::catalogue::{lookup, names};
use feeddiag::machine::geometry::BearingGeometry;

use crate::record::record_of;
use crate::{chain, detached, err, shaft_hz, to_py};

/// Samples asked of the source per read: the command line's (`READ_CHUNK`). The windows do
/// not depend on it (they are placed by sample index alone).
pub(crate) const READ_CHUNK: usize = 8192;

/// Most windows that may start within one window length (the command line's limit).
pub(crate) const MAX_OVERLAP: f64 = 100.0;

/// A catalogue bearing by name.
fn bearing_of(name: &str) -> PyResult<(String, BearingGeometry)> {
    match lookup(name) {
        Some(e) => Ok((e.name.to_string(), e.geometry)),
        None => Err(err(format!(
            "bearing='{name}': not in the catalogue (expected one of: {})",
            names()
        ))),
    }
}

/// `band`: `kurtogram`, `full`, or `LOW:HIGH` in Hz.
fn band_of(s: &str) -> PyResult<BandChoice> {
    match s {
        "kurtogram" => Ok(BandChoice::Kurtogram),
        "full" => Ok(BandChoice::Full),
        _ => {
            let parsed = s.split_once(':').and_then(|(a, b)| {
                Some((a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?))
            });
            match parsed {
                Some((low_hz, high_hz)) => Ok(BandChoice::Fixed { low_hz, high_hz }),
                None => Err(err(format!(
                    "band='{s}' (expected 'kurtogram', 'full', or 'LOW:HIGH' in Hz)"
                ))),
            }
        }
    }
}

/// The reader's warnings about the shaft speed, to follow a "no shaft speed" refusal.
fn speed_notes(warnings: &[String]) -> String {
    let about: Vec<&str> = warnings
        .iter()
        .filter(|w| w.contains("speed") || w.contains("RPM") || w.contains("rpm"))
        .map(String::as_str)
        .collect();
    if about.is_empty() {
        String::new()
    } else {
        format!("; the file: {}", about.join("; "))
    }
}

/// Every feature of a record, as ``feeddiag features FILE --json`` (the same dict):
/// time features in the record's units, the demodulation band (Antoni's fast kurtogram
/// by default), and with a ``bearing`` of the catalogue (``feeddiag bearings``) and a
/// shaft speed (the record's, or ``rpm``/``speed_rad_s``) the envelope metrics of its
/// fault frequencies.
///
/// ``record``: a :class:`Record`, or an array of samples with ``sample_rate_hz``.
/// ``band``: ``"kurtogram"``, ``"full"`` or ``"LOW:HIGH"`` Hz; ``spectra=True`` adds the
/// spectra; ``window_s``/``hop_s`` analyse windows and report the spectral features'
/// means (the time features are the whole record's).
#[pyfunction]
#[pyo3(signature = (record, sample_rate_hz = None, bearing = None, rpm = None, *, speed_rad_s = None, band = "kurtogram", prewhiten = false, harmonics = None, spectra = false, window_s = None, hop_s = None))]
#[allow(clippy::too_many_arguments)]
pub fn features<'py>(
    py: Python<'py>,
    record: &Bound<'py, PyAny>,
    sample_rate_hz: Option<f64>,
    bearing: Option<&str>,
    rpm: Option<f64>,
    speed_rad_s: Option<f64>,
    band: &str,
    prewhiten: bool,
    harmonics: Option<u32>,
    spectra: bool,
    window_s: Option<f64>,
    hop_s: Option<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let rec = record_of(py, record, sample_rate_hz)?;
    let bearing = bearing.map(bearing_of).transpose()?;
    let speed = shaft_hz(speed_rad_s, rpm)?;
    let band = band_of(band)?;
    if bearing.is_none() {
        if let Some(h) = harmonics {
            return Err(err(format!("harmonics={h}: the harmonics are of a bearing's fault frequencies (give bearing=NAME)")));
        }
        if let Some(arg) = [("rpm", rpm), ("speed_rad_s", speed_rad_s)]
            .into_iter()
            .find_map(|(f, v)| v.map(|v| format!("{f}={v}")))
        {
            return Err(err(format!(
                "{arg}: the shaft speed places a bearing's fault frequencies (give bearing=NAME)"
            )));
        }
    }
    if hop_s.is_some() && window_s.is_none() {
        return Err(err("hop_s: the hop between windows needs window_s"));
    }
    let meta = rec.meta.clone();
    if bearing.is_some() && speed.or(meta.shaft_speed_hz).is_none() {
        return Err(err(format!(
            "'{}': the record carries no shaft speed (expected rpm=R or speed_rad_s=W with bearing=){}",
            meta.source,
            speed_notes(&meta.warnings)
        )));
    }
    let window = match window_s {
        None => None,
        Some(w) => {
            let hop = hop_s.unwrap_or(w / 2.0);
            for (name, v) in [("window_s", w), ("hop_s", hop)] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(err(format!("{name}={v}: expected a finite length > 0 s")));
                }
            }
            let fs = meta.sample_rate_hz;
            let n = (w * fs).round();
            feeddiag::limits::budget()
                .check(
                    format!("window_s={w} ({n:e} samples at {fs} Hz): its feature plans"),
                    n * feeddiag::limits::FEATURE_PLAN_BYTES_PER_SAMPLE,
                )
                .map_err(|e| err(format!("'{}': {}", meta.source, chain(&e))))?;
            let samples = |s: f64| (s * fs).round().min(usize::MAX as f64) as usize;
            Some((samples(w), samples(hop).max(1)))
        }
    };
    let config = FeatureConfig {
        bearing: bearing.as_ref().map(|b| b.1),
        shaft_speed_hz: speed,
        harmonics: harmonics.unwrap_or(3),
        band,
        prewhiten,
        ..FeatureConfig::default()
    };
    let opts = SourceOptions {
        config,
        window,
        spectra,
    };
    let has_bearing = bearing.is_some();
    let name = bearing.map(|b| b.0);
    let doc = detached(py, move || {
        let first: Box<dyn SampleSource + Send> = Box::new(RecordSource::new(rec.clone()));
        let mut open = || -> Result<Box<dyn SampleSource + Send>, feeddiag::io::ReadError> {
            Ok(Box::new(RecordSource::new(rec.clone())))
        };
        let mut sf = features_of_source(Some(first), &mut open, &opts)
            .map_err(|e| err(format!("'{}': {}", rec.meta.source, chain(&e))))?;
        if has_bearing {
            if let Some(w) = speed_override_warning(speed, &rec.meta) {
                sf.meta.warnings.push(w);
            }
        }
        let ctx = documents::FeaturesContext {
            file: &rec.meta.source,
            bearing: name.as_deref(),
            spectra,
        };
        documents::source_features(&ctx, &sf)
            .map_err(|e| crate::InternalError::new_err(e.to_string()))
    })?;
    to_py(py, &doc)
}

/// The library-free bearing diagnosis of a record, as ``feeddiag diagnose FILE --bearing
/// NAME --json`` (the same dict): squared envelope spectra after cepstral pre-whitening
/// (Smith & Randall 2015) in 1 s windows with a 50 % hop, the running verdict
/// (``fault``, ``confidence``), the evidence of the most confident window of that class,
/// every window (``windows``) and the ``summary``.
///
/// ``bearing``: a catalogue name (``skf-6205``, ``ntn-7206``, ...); the shaft speed is the
/// record's unless ``rpm``/``speed_rad_s`` gives it (a speed that contradicts the
/// record's is used, with a warning).
#[pyfunction]
#[pyo3(signature = (record, bearing, rpm = None, *, speed_rad_s = None, sample_rate_hz = None, window_s = 1.0, hop_s = None))]
#[allow(clippy::too_many_arguments)]
pub fn diagnose_bearing<'py>(
    py: Python<'py>,
    record: &Bound<'py, PyAny>,
    bearing: &str,
    rpm: Option<f64>,
    speed_rad_s: Option<f64>,
    sample_rate_hz: Option<f64>,
    window_s: f64,
    hop_s: Option<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let rec = record_of(py, record, sample_rate_hz)?;
    let (name, geometry) = bearing_of(bearing)?;
    let speed = shaft_hz(speed_rad_s, rpm)?;
    check_hop(window_s, hop_s)?;
    let doc = detached(py, move || {
        let mut src = RecordSource::new(rec);
        let meta = src.meta().clone();
        if speed.or(meta.shaft_speed_hz).is_none() {
            return Err(err(format!(
                "'{}': the record carries no shaft speed (expected rpm=R or speed_rad_s=W){}",
                meta.source,
                speed_notes(src.warnings())
            )));
        }
        let cfg = StreamConfig { window_s, hop_s };
        let mut diag = bearing_session(geometry, speed, &meta, cfg).map_err(|e| match e {
            SessionError::Stream(s) => err(format!("'{}': {}", meta.source, chain(&s))),
            other => err(format!("'{}': {}", meta.source, chain(&other))),
        })?;
        let mut notes: Vec<String> = Vec::new();
        notes.extend(speed_override_warning(speed, &meta));
        notes.extend(diag.notes().iter().cloned());
        let mut windows = Vec::new();
        let mut buf = Vec::with_capacity(READ_CHUNK);
        let stream = |e: feeddiag::diagnose::stream::StreamError| {
            err(format!("'{}': {}", meta.source, chain(&e)))
        };
        loop {
            buf.clear();
            if src
                .read_chunk(&mut buf, READ_CHUNK)
                .map_err(|e| err(chain(&e)))?
                == 0
            {
                break;
            }
            let reports = diag.push(&buf).map_err(stream)?;
            windows.extend(reports.iter().map(documents::bearing_window));
        }
        let reports = diag.finish().map_err(stream)?;
        windows.extend(reports.iter().map(documents::bearing_window));
        let summary = diag.summary();
        let mut warnings = meta.warnings.clone();
        warnings.extend(src.warnings().iter().cloned());
        warnings.extend(notes);
        let ctx = documents::BearingDiagnosisContext {
            file: &meta.source,
            meta: &meta,
            bearing: &name,
            window_s,
            warnings: &warnings,
            source_warnings: src.warnings(),
        };
        documents::bearing_diagnosis(&ctx, &summary, windows)
            .ok_or_else(|| crate::InternalError::new_err("a finished stream without a window"))
    })?;
    to_py(py, &doc)
}

/// Refuse a hop so short that every sample would be analysed over and over (as the
/// command line does).
pub(crate) fn check_hop(window_s: f64, hop_s: Option<f64>) -> PyResult<()> {
    if let Some(h) = hop_s {
        if h.is_finite() && h > 0.0 && h * MAX_OVERLAP < window_s {
            return Err(err(format!(
                "hop_s={h}: below 1 % of the {window_s} s window, every sample would be analysed over {:.0} times (expected hop_s of at least {} s)",
                window_s / h,
                window_s / MAX_OVERLAP
            )));
        }
    }
    Ok(())
}
