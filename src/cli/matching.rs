//! Signature-library matching as `diagnose FILE --library` and `stream --library` share
//! it: the operating point from the flags or else the source's metadata, the checks
//! against the library (rate, window, grid, quantity), the diagnoser, and the JSON of a
//! window and of the summary.

use std::path::Path;

use anyhow::{bail, Context, Result};
use serde_json::{json, Value};

use super::common::SpeedArgs;
use super::stream::{stream_error, WindowArgs};
use feeddiag::diagnose::matcher::{Estimate, MatchError, Matcher, OperatingPoint};
use feeddiag::diagnose::stream::{StreamConfig, StreamSummary, StreamingDiagnoser, WindowReport};
use feeddiag::library::SignatureLibrary;
use feeddiag::record::{RecordMeta, Units};
use feeddiag::simulate::Quantity;

/// What the command line says about the matching.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LibraryRequest<'a> {
    /// `--library`.
    pub library: &'a Path,
    /// `--speed` / `--rpm`.
    pub speed: &'a SpeedArgs,
    /// `--freq`.
    pub freq: Option<f64>,
    /// `--force`.
    pub force: Option<f64>,
    /// `--quantity`.
    pub quantity: Option<Quantity>,
    /// `--fs` (to name it when the rate is wrong).
    pub fs: Option<f64>,
    /// `--window`, `--hop`.
    pub window: &'a WindowArgs,
}

/// A diagnoser matching windows against the library, and what it rests on.
#[derive(Debug)]
pub(crate) struct LibraryDiagnoser {
    /// The diagnoser, planned for the library's window.
    pub diag: StreamingDiagnoser<Matcher>,
    /// The operating point the windows are matched at.
    pub op: OperatingPoint,
    /// The source's warnings and the matching's own (quantity assumed, ...).
    pub warnings: Vec<String>,
}

/// A positive finite flag value.
pub(crate) fn positive(flag: &str, v: Option<f64>) -> Result<Option<f64>> {
    match v {
        Some(x) if !(x.is_finite() && x > 0.0) => bail!("{flag} {x} (expected a finite value > 0)"),
        o => Ok(o),
    }
}

/// Load the library and plan the diagnoser for a source with metadata `meta`, named
/// `source` in messages (a file name, `stdin`). The operating point: `--speed/--rpm`,
/// `--freq`, `--force` or else the source's metadata (shaft speed, excitation); the
/// quantity: `--quantity`, else the source's units, else the library's (with a warning).
///
/// # Errors
/// Every refusal names the flag or the file: an unreadable library (`--library`), an
/// incomplete operating point, another sample rate (`--fs` if given) or window
/// (`--window`) than the library's, an operating point outside the grid (`--speed`,
/// `--freq`, `--force`) or another quantity (`--quantity`).
pub(crate) fn library_diagnoser(
    req: &LibraryRequest<'_>,
    meta: &RecordMeta,
    source: &str,
) -> Result<LibraryDiagnoser> {
    let lib_path = req.library;
    let library = SignatureLibrary::load(lib_path)
        .with_context(|| format!("--library '{}'", lib_path.display()))?;
    let header = library.header();
    let matcher = Matcher::new(&library)
        .map_err(|e| anyhow::anyhow!("--library '{}': {e}", lib_path.display()))?;
    let speed_hz = req.speed.shaft_hz()?.or(meta.shaft_speed_hz);
    let freq = positive("--freq", req.freq)?.or(meta.excitation.as_ref().map(|e| e.frequency_hz));
    let force = positive("--force", req.force)?.or(meta.excitation.as_ref().map(|e| e.force_n));
    let mut warnings = meta.warnings.clone();
    // A flag that contradicts the file's own metadata: the order lines sit at multiples
    // of BPFO, so a speed off by a few tenths of a per cent moves the higher orders off
    // their lines and the diagnosis is wrong, not just less sure.
    let differs = |a: f64, b: f64, tol: f64| (a - b).abs() > tol * b.abs();
    if let (Some(given), Some(file)) = (req.speed.shaft_hz()?, meta.shaft_speed_hz) {
        if differs(given, file, 0.002) {
            warnings.push(format!(
                "'{source}': the speed given ({:.4} rad/s) differs from the file's metadata ({:.4} rad/s) by {:.1} %; the library diagnosis needs the speed to about 0.2 %",
                given * 2.0 * std::f64::consts::PI,
                file * 2.0 * std::f64::consts::PI,
                100.0 * (given / file - 1.0)
            ));
        }
    }
    if let (Some(given), Some(e)) = (req.freq, meta.excitation.as_ref()) {
        if differs(given, e.frequency_hz, 1e-3) {
            warnings.push(format!(
                "'{source}': --freq {given} Hz differs from the file's metadata ({} Hz)",
                e.frequency_hz
            ));
        }
    }
    let quantity = match (req.quantity, &meta.units) {
        (Some(q), _) => q,
        (None, Units::Metre) => Quantity::Displacement,
        (None, Units::MetrePerSecond) => Quantity::Velocity,
        (None, Units::MetrePerSecondSquared) => Quantity::Acceleration,
        (None, _) => {
            warnings.push(format!(
                "'{source}': its units do not say what the samples are; taken as the library's {:?} (--quantity to state it)",
                header.quantity
            ));
            header.quantity
        }
    };
    let (Some(speed_hz), Some(freq), Some(force)) = (speed_hz, freq, force) else {
        bail!(
            "'{source}': the operating point is incomplete (its metadata lacks it; expected --speed W or --rpm R, --freq HZ and --force N)"
        );
    };
    if (meta.sample_rate_hz - header.sample_rate_hz).abs() > 1e-9 * header.sample_rate_hz {
        let given = match req.fs {
            Some(fs) if fs == meta.sample_rate_hz => format!("--fs {fs}"),
            _ => format!("'{source}': sampled at {} Hz", meta.sample_rate_hz),
        };
        bail!(
            "{given}: the library's entries are at {} Hz (resample, or use a library built at this rate)",
            header.sample_rate_hz
        );
    }
    let lib_window_s = header.window_samples as f64 / header.sample_rate_hz;
    if (req.window.window_s - 1.0).abs() > 1e-12
        && (req.window.window_s - lib_window_s).abs() > 1e-9
    {
        bail!(
            "--window {} s: the library's entries are windows of {lib_window_s} s",
            req.window.window_s
        );
    }
    let op = OperatingPoint {
        speed_rad_s: speed_hz * 2.0 * std::f64::consts::PI,
        excitation_hz: freq,
        force_n: force,
        quantity,
    };
    // Refuse an operating point outside the grid before reading a sample, naming where
    // the value came from.
    if let Err(e) = matcher.check_operating_point(&op) {
        let origin = match &e {
            MatchError::OutsideGrid { what, .. } => {
                let (flag, given) = if what.starts_with("speed") {
                    match (req.speed.rpm, req.speed.speed) {
                        (Some(r), _) => ("--rpm", Some(r)),
                        (None, w) => ("--speed", w),
                    }
                } else if what.starts_with("excitation") {
                    ("--freq", req.freq)
                } else {
                    ("--force", req.force)
                };
                match given {
                    Some(v) => format!("'{source}': {flag} {v}"),
                    None => format!(
                        "'{source}': the operating point of its metadata ({flag} to override)"
                    ),
                }
            }
            MatchError::Quantity { .. } => match req.quantity {
                Some(_) => format!("'{source}': --quantity"),
                None => format!("'{source}': the quantity of its units (--quantity to state it)"),
            },
            _ => format!("'{source}'"),
        };
        bail!("{origin}: {e}");
    }
    let cfg = StreamConfig {
        window_s: lib_window_s,
        hop_s: req.window.hop_s,
    };
    let diag = StreamingDiagnoser::new(meta.clone(), cfg, matcher.at(op))
        .map_err(stream_error)
        .with_context(|| format!("'{source}'"))?;
    Ok(LibraryDiagnoser { diag, op, warnings })
}

/// The JSON of one matched window: the same for `stream --library` lines and
/// `diagnose --library --json` `windows`.
pub(crate) fn library_window_json(r: &WindowReport<Estimate>) -> Value {
    json!({
        "type": "window",
        "window": r.window,
        "start_sample": r.start_sample,
        "samples": r.samples,
        "start_time_s": r.start_time_s,
        "duration_s": r.duration_s,
        "estimate": r.estimate,
        "running": r.running,
        "combined": r.combined,
    })
}

/// The JSON of the summary line of `stream --library` (and `diagnose --library --json`'s
/// `summary`): the running estimate, with the size estimate of the verdict's class, and
/// the representative window's estimate.
pub(crate) fn library_summary_json(
    s: &StreamSummary<Estimate>,
    sample_rate_hz: f64,
    op: &OperatingPoint,
    warnings: &[String],
) -> Value {
    let r = &s.running;
    json!({
        "type": "summary",
        "samples": s.samples,
        "sample_rate_hz": sample_rate_hz,
        "operating_point": op,
        "windows": r.windows,
        "window_samples": s.window_samples,
        "hop_samples": s.hop_samples,
        "unanalysed_tail_samples": s.unanalysed_tail_samples,
        "verdict": r.class,
        "confidence": r.confidence,
        "vote_share": r.vote_share,
        "share_interval": r.share_interval,
        "classes": r.classes,
        "quantities": r.quantities,
        "representative_window": s.representative.as_ref().map(|w| w.window),
        "representative": s.representative.as_ref().map(|w| &w.estimate),
        "combined": s.combined,
        "warnings": warnings,
    })
}
