//! The JSON documents feeddiag answers with: the features of a record, each window of a
//! stream, a stream's summary, and the diagnosis of a file — for the library-free bearing
//! diagnosis and for the library diagnosis.
//!
//! One place builds them, so the command line (`features --json`, `diagnose --json`,
//! `stream` lines, MCAP `/diagnosis` messages, `machine --json`, `library info --json`),
//! the Python binding (dicts with the same keys and numbers) and the MQTT service
//! (payloads) say the same thing. Keys are a contract (DESIGN.md): add freely, rename
//! never.

use serde::Serialize;
use serde_json::{json, Map, Value};

use crate::diagnose::bearing::Diagnosis;
use crate::diagnose::matcher::{Estimate, OperatingPoint};
use crate::diagnose::stream::{
    RunningEstimate, StreamSummary, WindowEstimate, WindowReport, NO_SIGNAL,
};
use crate::features::source::SourceFeatures;
use crate::features::{Analysis, FeatureVector};
use crate::library::Header;
use crate::machine::{Derived, Machine, MachineError, Modal};
use crate::record::{Record, RecordMeta};
use crate::signal::window::WindowKind;
use crate::signal::{AmplitudeSpectrumPlan, SpectralKurtosisPlan, WelchPlan};

/// Schema name of the MCAP `/diagnosis` window messages.
pub const DIAGNOSIS_SCHEMA_NAME: &str = "feeddiag.WindowDiagnosis";
/// Schema name of the MCAP `/diagnosis/summary` message.
pub const SUMMARY_SCHEMA_NAME: &str = "feeddiag.DiagnosisSummary";

fn running(r: &RunningEstimate) -> Value {
    json!({
        "fault": r.class,
        "confidence": r.confidence,
        "windows": r.windows,
        "vote_share": r.vote_share,
        "share_interval": r.share_interval,
    })
}

/// One window of the bearing diagnosis: a `stream` line, an entry of `diagnose --json`'s
/// `windows`, an MCAP `/diagnosis` message.
pub fn bearing_window(r: &WindowReport<Diagnosis>) -> Value {
    let d = &r.estimate;
    let mut v = json!({
        "type": "window",
        "window": r.window,
        "start_sample": r.start_sample,
        "samples": r.samples,
        "start_time_s": r.start_time_s,
        "duration_s": r.duration_s,
        "fault": d.fault,
        "confidence": d.confidence,
        "severity": d.severity,
        "best_evidence": d.evidence.first(),
        "shaft_speed_hz": d.shaft_speed_hz,
        "kurtosis": d.time.kurtosis,
        "rms": d.time.rms,
        "running": running(&r.running),
    });
    add_validity(&mut v, r);
    v
}

/// A window without a usable signal says why (`validity`: `kind`, the figures, and
/// `reason` in words); other windows carry no such key.
fn add_validity<T>(v: &mut Value, r: &WindowReport<T>) {
    if let Some(issue) = &r.validity {
        let mut x = serde_json::to_value(issue).unwrap_or(Value::Null);
        x["reason"] = json!(issue.describe());
        v["validity"] = x;
    }
}

/// The summary line of a bearing-diagnosis stream (and `diagnose --json`'s `summary`).
pub fn bearing_summary(
    s: &StreamSummary<Diagnosis>,
    sample_rate_hz: f64,
    warnings: &[String],
) -> Value {
    let r = &s.running;
    json!({
        "type": "summary",
        "samples": s.samples,
        "sample_rate_hz": sample_rate_hz,
        "windows": r.windows,
        "window_samples": s.window_samples,
        "hop_samples": s.hop_samples,
        "unanalysed_tail_samples": s.unanalysed_tail_samples,
        "fault": r.class,
        "confidence": r.confidence,
        "vote_share": r.vote_share,
        "share_interval": r.share_interval,
        "classes": r.classes,
        "representative_window": s.representative.as_ref().map(|w| w.window),
        "no_signal_windows": s.no_signal_windows,
        "warnings": warnings,
    })
}

/// What the file-level bearing diagnosis rests on.
#[derive(Debug, Clone, Copy)]
pub struct BearingDiagnosisContext<'a> {
    /// The file, as named to the user.
    pub file: &'a str,
    /// The file's metadata.
    pub meta: &'a RecordMeta,
    /// The bearing's catalogue name (or `custom`).
    pub bearing: &'a str,
    /// The analysis window, s.
    pub window_s: f64,
    /// Every warning: the metadata's and the source's.
    pub warnings: &'a [String],
    /// The source's own warnings (those of the summary line).
    pub source_warnings: &'a [String],
}

/// `diagnose FILE --bearing NAME --json`: the running estimate's verdict, the evidence of
/// the representative window (the most confident of the verdict's class), every window
/// (`windows`, as [`bearing_window`]) and the summary. `None` for a stream without a
/// window.
pub fn bearing_diagnosis(
    ctx: &BearingDiagnosisContext<'_>,
    summary: &StreamSummary<Diagnosis>,
    windows: Vec<Value>,
) -> Option<Value> {
    let rep = summary.representative.as_ref()?;
    let d = &rep.estimate;
    Some(json!({
        "file": ctx.file,
        "channel": ctx.meta.channel,
        "bearing": ctx.bearing,
        "fault": summary.running.class.clone().unwrap_or_default(),
        "confidence": summary.running.confidence,
        "severity": d.severity,
        "evidence": d.evidence,
        "shaft_speed_hz": d.shaft_speed_hz,
        "fault_frequencies_hz": d.fault_frequencies,
        "kurtosis": d.time.kurtosis,
        "rms": d.time.rms,
        "method": d.method,
        "warnings": ctx.warnings,
        "window_s": ctx.window_s,
        "representative_window": rep.window,
        "windows": windows,
        "summary": bearing_summary(summary, ctx.meta.sample_rate_hz, ctx.source_warnings),
    }))
}

/// One window matched against a library: a `stream --library` line, an entry of
/// `diagnose --library --json`'s `windows`.
pub fn library_window(r: &WindowReport<Estimate>) -> Value {
    let mut v = json!({
        "type": "window",
        "window": r.window,
        "start_sample": r.start_sample,
        "samples": r.samples,
        "start_time_s": r.start_time_s,
        "duration_s": r.duration_s,
        "estimate": r.estimate,
        "running": r.running,
        "combined": r.combined,
    });
    add_validity(&mut v, r);
    v
}

/// The summary line of `stream --library` (and `diagnose --library --json`'s `summary`):
/// `verdict`, the file-level answer ([`library_verdict`]: all windows combined where the
/// library allows it) with its `basis`; the windows' vote (`window_vote`, its
/// `confidence`, `vote_share`, `share_interval`, `classes`, and the size `quantities`
/// of its class), which may differ from the verdict where single windows cannot tell
/// the shapes apart; the representative window's estimate; all windows combined.
pub fn library_summary(
    s: &StreamSummary<Estimate>,
    sample_rate_hz: f64,
    op: &OperatingPoint,
    warnings: &[String],
) -> Value {
    let r = &s.running;
    let answer = library_verdict(s);
    json!({
        "type": "summary",
        "samples": s.samples,
        "sample_rate_hz": sample_rate_hz,
        "operating_point": op,
        "windows": r.windows,
        "window_samples": s.window_samples,
        "hop_samples": s.hop_samples,
        "unanalysed_tail_samples": s.unanalysed_tail_samples,
        "verdict": answer.map(|(e, _)| verdict_class(s, e)),
        "basis": answer.map(|(_, b)| b),
        "window_vote": r.class,
        "confidence": r.confidence,
        "vote_share": r.vote_share,
        "share_interval": r.share_interval,
        "classes": r.classes,
        "quantities": r.quantities,
        "representative_window": s.representative.as_ref().map(|w| w.window),
        "representative": s.representative.as_ref().map(|w| &w.estimate),
        "combined": s.combined,
        "no_signal_windows": s.no_signal_windows,
        "warnings": warnings,
    })
}

/// The class of the file-level answer `e` ([`library_verdict`]): `no_signal` when most
/// windows hold none, else the estimate's (`healthy`, a shape or `no_match`).
fn verdict_class<'a>(s: &StreamSummary<Estimate>, e: &'a Estimate) -> &'a str {
    if no_signal_verdict(s) {
        NO_SIGNAL
    } else {
        e.class()
    }
}

/// The file-level answer of a library diagnosis: all windows matched together where the
/// library allows it (the order-line model), else the representative window's; with its
/// basis (`"all windows combined"` or `"representative window"`). `None` for a stream
/// without a window.
pub fn library_verdict(s: &StreamSummary<Estimate>) -> Option<(&Estimate, &'static str)> {
    // Most windows without a usable signal: the answer is theirs, not a match.
    if no_signal_verdict(s) {
        return s
            .representative
            .as_ref()
            .map(|w| (&w.estimate, "no usable signal"));
    }
    match (&s.combined, &s.representative) {
        (Some(c), _) => Some((c, "all windows combined")),
        (None, Some(rep)) => Some((&rep.estimate, "representative window")),
        (None, None) => None,
    }
}

/// Whether the windows' vote is `no_signal` (a dead or clipped sensor in most windows).
pub fn no_signal_verdict<T: WindowEstimate>(s: &StreamSummary<T>) -> bool {
    s.running.class.as_deref() == Some(NO_SIGNAL)
}

/// What the file-level library diagnosis rests on.
#[derive(Debug, Clone, Copy)]
pub struct LibraryDiagnosisContext<'a> {
    /// The file, as named to the user.
    pub file: &'a str,
    /// The library, as named to the user.
    pub library: &'a str,
    /// The operating point matched at.
    pub operating_point: &'a OperatingPoint,
    /// The record's sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Every warning (set-up and source).
    pub warnings: &'a [String],
}

/// `diagnose FILE --library LIB --json`: the contract keys (`defect`, `shape`,
/// `length_mm`, `depth_mm`, `match_quality`, ...) of [`library_verdict`]'s estimate, every
/// window (as [`library_window`]), the running size estimate and the summary. `None` for a
/// stream without a window.
pub fn library_diagnosis(
    ctx: &LibraryDiagnosisContext<'_>,
    summary: &StreamSummary<Estimate>,
    windows: Vec<Value>,
) -> Option<Value> {
    let rep = summary.representative.as_ref()?;
    let (e, basis) = library_verdict(summary)?;
    Some(json!({
        "file": ctx.file,
        "library": ctx.library,
        "operating_point": ctx.operating_point,
        "defect": e.defect,
        "shape": e.shape,
        "shape_share": e.shape_share,
        "length_mm": e.length_mm,
        "depth_mm": e.depth_mm,
        "match_quality": e.match_quality,
        "no_match": e.no_match,
        "best_distance": e.best_distance,
        "nearest": e.nearest,
        "statistic": e.statistic,
        // What the order lines were measured at (issue 12): the defect's fundamental
        // found in the record, its slip from the kinematic BPFO, the speed it implies,
        // the excitation (given or found; null: none) and the lines not the defect's.
        "bpfo_hz": e.lines.as_ref().map(|l| l.bpfo_hz),
        "slip_percent": e.lines.as_ref().map(|l| l.slip_percent),
        "implied_speed_rad_s": e.lines.as_ref().map(|l| l.implied_speed_rad_s),
        "excitation": e.lines.as_ref().map(|l| json!({
            "frequency_hz": l.excitation_hz,
            "found": l.excitation_found,
        })),
        "lines": e.lines,
        "estimate_basis": basis,
        // The verdict of the estimate above (`healthy`, a shape or `no_match`; or
        // `no_signal` when most windows hold none); the windows' vote is in `summary`.
        "verdict": verdict_class(summary, e),
        "confidence": e.confidence(),
        "representative_window": rep.window,
        "windows": windows,
        "window_count": summary.running.windows,
        "quantities": summary.running.quantities,
        "warnings": ctx.warnings,
        "summary": library_summary(summary, ctx.sample_rate_hz, ctx.operating_point, ctx.warnings),
    }))
}

/// The spectra of `x` at `fs`, each `{resolution_hz, values}` (amplitude spectrum, Welch
/// PSD with 4096-sample segments, STFT spectral kurtosis with 256-sample frames, and the
/// envelope spectrum given); a spectrum the record is too short for is `null`.
pub fn spectra(x: &[f64], fs: f64, envelope: &[f64], envelope_df: f64) -> Value {
    let amp = AmplitudeSpectrumPlan::new(x.len(), fs, WindowKind::Hann)
        .and_then(|mut p| Ok(json!({"resolution_hz": p.resolution_hz(), "window": "hann", "values": p.process(x)?})))
        .ok();
    let seg = x.len().min(4096);
    let welch = WelchPlan::new(seg, fs)
        .and_then(|mut p| Ok(json!({"resolution_hz": p.resolution_hz(), "segment_len": seg, "values": p.process(x)?})))
        .ok();
    let sk = SpectralKurtosisPlan::new(256, fs)
        .and_then(|mut p| Ok(json!({"resolution_hz": p.resolution_hz(), "frame_len": 256, "values": p.process(x)?})))
        .ok();
    json!({
        "amplitude_spectrum": amp,
        "welch_psd": welch,
        "spectral_kurtosis": sk,
        "envelope_spectrum": {"resolution_hz": envelope_df, "values": envelope},
    })
}

/// What a features document rests on.
#[derive(Debug, Clone, Copy)]
pub struct FeaturesContext<'a> {
    /// The file, as named to the user.
    pub file: &'a str,
    /// The bearing's catalogue name, if one was given.
    pub bearing: Option<&'a str>,
    /// Add the spectra ([`spectra`]) of the record.
    pub spectra: bool,
}

/// `features FILE --json`: the record's description, every feature as a top-level key
/// (with `feature_units` and `features`), the fault frequencies, the envelope analysis,
/// the kurtogram, the warnings, and optionally the spectra.
///
/// # Errors
/// Never in practice: a [`FeatureVector`] that does not serialise.
pub fn features(
    ctx: &FeaturesContext<'_>,
    record: &Record,
    features: &FeatureVector,
    a: &Analysis,
) -> Result<Value, serde_json::Error> {
    let spectra = ctx.spectra.then(|| {
        spectra(
            &record.samples,
            record.meta.sample_rate_hz,
            &a.envelope_spectrum,
            a.envelope_resolution_hz,
        )
    });
    features_doc(ctx, &record.meta, record.len() as u64, features, a, spectra)
}

/// `features FILE --json` of a record of any length ([`crate::features::source`]): as
/// [`features`], with `analysis` saying how the spectral features were obtained (`mode`
/// `whole`, or `windows` with `window_samples`, `hop_samples`, `windows`,
/// `unanalysed_tail_samples`: the spectral features are then the means over the windows,
/// `envelope` and `kurtogram` the first window's, the spectra the windows' means).
///
/// # Errors
/// Never in practice: a [`FeatureVector`] that does not serialise.
pub fn source_features(
    ctx: &FeaturesContext<'_>,
    sf: &SourceFeatures,
) -> Result<Value, serde_json::Error> {
    let spectra = match (&sf.spectra, ctx.spectra) {
        (Some(s), true) => Some(serde_json::to_value(s)?),
        _ => None,
    };
    let mut doc = features_doc(
        ctx,
        &sf.meta,
        sf.samples,
        &sf.features,
        &sf.analysis,
        spectra,
    )?;
    doc["analysis"] = match &sf.windows {
        None => json!({"mode": "whole", "windows": 1}),
        Some(w) => json!({
            "mode": "windows",
            "window_samples": w.window_samples,
            "hop_samples": w.hop_samples,
            "windows": w.windows,
            "unanalysed_tail_samples": w.unanalysed_tail_samples,
            "spectral_features": "mean over the windows",
        }),
    };
    Ok(doc)
}

fn features_doc(
    ctx: &FeaturesContext<'_>,
    meta: &RecordMeta,
    samples: u64,
    features: &FeatureVector,
    a: &Analysis,
    spectra: Option<Value>,
) -> Result<Value, serde_json::Error> {
    let mut doc = Map::new();
    doc.insert("file".into(), json!(ctx.file));
    doc.insert("channel".into(), json!(meta.channel));
    doc.insert("units".into(), json!(meta.units.symbol()));
    doc.insert("sample_rate_hz".into(), json!(meta.sample_rate_hz));
    doc.insert("samples".into(), json!(samples));
    doc.insert(
        "duration_s".into(),
        json!(samples as f64 / meta.sample_rate_hz),
    );
    doc.insert("shaft_speed_hz".into(), json!(a.shaft_speed_hz));
    doc.insert("bearing".into(), json!(ctx.bearing));
    let mut units = Map::new();
    for (name, value, unit) in features.iter() {
        doc.insert(name.to_string(), json!(value));
        units.insert(name.to_string(), json!(unit));
    }
    doc.insert("feature_units".into(), Value::Object(units));
    doc.insert("features".into(), serde_json::to_value(features)?);
    doc.insert("fault_frequencies_hz".into(), json!(a.fault_frequencies));
    doc.insert(
        "envelope".into(),
        json!({
            "band": a.band,
            "band_source": a.band_source,
            "prewhitened": a.prewhitened,
            "resolution_hz": a.envelope_resolution_hz,
            "series": a.series,
        }),
    );
    doc.insert("kurtogram".into(), json!(a.kurtogram));
    doc.insert("warnings".into(), json!(meta.warnings));
    if let Some(sp) = spectra {
        doc.insert("spectra".into(), sp);
    }
    Ok(Value::Object(doc))
}

/// `machine --json`: a machine's derived constants at a motor speed — the bearing's
/// defect frequencies, the Hertz constants, the preload deflections, and the linearised
/// modes of Eq 29 about the preloaded equilibrium at the nut's start — with the machine
/// itself.
#[derive(Debug, Clone, Serialize)]
pub struct MachineReport {
    /// Motor speed ω_n, rad/s.
    pub motor_speed_rad_s: f64,
    /// Ball-pass frequency of the outer race, Hz.
    pub bpfo_hz: f64,
    /// Ball-pass frequency of the inner race, Hz.
    pub bpfi_hz: f64,
    /// Ball spin frequency, Hz.
    pub bsf_hz: f64,
    /// Fundamental train (cage) frequency, Hz.
    pub ftf_hz: f64,
    /// Cage speed ω_c, rad/s.
    pub cage_speed_rad_s: f64,
    /// Feed speed of the nut, m/s.
    pub feed_speed_m_s: f64,
    /// Hertz constant of one bearing ball, N/m^1.5.
    pub k_bearing: f64,
    /// Hertz constant of one nut ball, N/m^1.5.
    pub k_nut: f64,
    /// Axial preload displacement of each bearing row, m.
    pub x_b0_m: f64,
    /// Axial preload displacement of each nut section, m.
    pub x_n0_m: f64,
    /// Natural frequencies of the damped modes (Eq 29 linearised), Hz, ascending.
    pub natural_frequencies_hz: Vec<f64>,
    /// Their modal damping ratios.
    pub damping_ratios: Vec<f64>,
    /// The modal analysis at the nut's start.
    pub modal: Modal,
    /// Every derived constant.
    pub derived: Derived,
    /// The machine.
    pub machine: Machine,
}

/// The lowest and highest motor speeds the model takes, rad/s (those of
/// [`crate::model::Problem::validate_operating`]): a front end refuses a speed outside
/// them, in its own words, before calling [`machine_report`].
pub const MOTOR_SPEED_RANGE_RAD_S: (f64, f64) = (0.0, 2000.0);

/// `machine --json` of `m` at motor speed `speed_rad_s`.
///
/// # Errors
/// A machine whose preload or modes cannot be solved ([`Derived::new`], [`Derived::modal`]).
pub fn machine_report(m: &Machine, speed_rad_s: f64) -> Result<MachineReport, MachineError> {
    let d = Derived::new(m)?;
    let modal = d.modal(m, m.screw.nut_start_m)?;
    let geo = m.bearing_geometry();
    let ff = geo.fault_frequencies(speed_rad_s / (2.0 * std::f64::consts::PI));
    Ok(MachineReport {
        motor_speed_rad_s: speed_rad_s,
        bpfo_hz: ff.bpfo_hz,
        bpfi_hz: ff.bpfi_hz,
        bsf_hz: ff.bsf_hz,
        ftf_hz: ff.ftf_hz,
        cage_speed_rad_s: geo.cage_speed_rad_s(speed_rad_s),
        feed_speed_m_s: m.feed_speed_m_s(speed_rad_s),
        k_bearing: d.k_bearing,
        k_nut: d.k_nut,
        x_b0_m: d.x_b0_m,
        x_n0_m: d.x_n0_m,
        natural_frequencies_hz: modal.natural_frequencies_hz.clone(),
        damping_ratios: modal.damping_ratios.clone(),
        modal,
        derived: d,
        machine: m.clone(),
    })
}

/// What a library description rests on besides its header.
#[derive(Debug, Clone, Copy)]
pub struct LibraryInfoContext<'a> {
    /// The file, as named to the user.
    pub file: &'a str,
    /// Its size, bytes.
    pub size_bytes: u64,
    /// Why the file does not load, if it does not (`whole` is then false).
    pub problem: Option<&'a str>,
    /// Whether it loads and holds every point of its grid (no shard).
    pub complete: bool,
}

/// `library info --json`: the header of a library file (format, versions, entries,
/// checksums, grid, features, machine) and whether the file is whole and complete.
pub fn library_info(ctx: &LibraryInfoContext<'_>, header: &Header) -> Value {
    json!({
        "file": ctx.file,
        "size_bytes": ctx.size_bytes,
        "format": header.format,
        "format_version": header.format_version,
        "engine_version": header.engine_version,
        "whole": ctx.problem.is_none(),
        "problem": ctx.problem,
        "complete": ctx.complete,
        "entries": header.entries,
        // null for a library written before the header had its own checksum.
        "header_crc32": header.header_crc32,
        "grid_points": header.grid_points,
        "grid_cells": header.grid_cells,
        "shard": header.shard,
        "features": header.features.names,
        "feature_units": header.features.units,
        "feature_config": header.feature_config,
        "sample_rate_hz": header.sample_rate_hz,
        "window_samples": header.window_samples,
        "quantity": header.quantity,
        "units": header.units,
        "grid_order": header.grid_order,
        "grid": header.grid,
        "machine": header.machine,
    })
}

/// The JSON schema of a bearing window message ([`bearing_window`]).
pub fn diagnosis_schema() -> Value {
    let num = json!({"type": "number"});
    let int = json!({"type": "integer"});
    json!({
        "title": DIAGNOSIS_SCHEMA_NAME,
        "description": "The library-free bearing diagnosis of one analysis window; log_time is the time of the window's first sample",
        "type": "object",
        "properties": {
            "type": {"type": "string", "const": "window"},
            "window": int,
            "start_sample": int,
            "samples": int,
            "start_time_s": num,
            "duration_s": num,
            "fault": {"type": "string", "enum": ["healthy", "outer_race", "inner_race", "rolling_element", "no_signal"]},
            "validity": {"type": "object", "description": "present when the window holds no usable signal: kind (dead, clipped), reason"},
            "confidence": num,
            "severity": {"type": "object", "properties": {
                "level": {"type": "string"}, "peak_db_above_floor": num, "kurtosis": num}},
            "best_evidence": {"type": ["object", "null"]},
            "shaft_speed_hz": num,
            "kurtosis": num,
            "rms": num,
            "running": {"type": "object", "properties": {
                "fault": {"type": ["string", "null"]}, "confidence": num, "windows": int,
                "vote_share": num, "share_interval": {"type": "array", "items": num}}}
        },
        "required": ["window", "start_sample", "samples", "start_time_s", "fault", "confidence", "running"]
    })
}

/// The JSON schema of the summary message ([`bearing_summary`]).
pub fn summary_schema() -> Value {
    json!({
        "title": SUMMARY_SCHEMA_NAME,
        "description": "The running estimate at the end of the stream",
        "type": "object",
        "properties": {
            "type": {"type": "string", "const": "summary"},
            "samples": {"type": "integer"},
            "windows": {"type": "integer"},
            "fault": {"type": ["string", "null"]},
            "confidence": {"type": "number"},
            "classes": {"type": "array"}
        },
        "required": ["samples", "windows", "fault", "confidence"]
    })
}
