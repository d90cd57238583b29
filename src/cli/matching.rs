//! Signature-library matching as `diagnose FILE --library` and `stream --library` share
//! it: the flags turned into a [`feeddiag::diagnose::session::LibraryRequest`], and the
//! engine's set-up refusals worded in flags. The JSON documents are
//! [`feeddiag::documents`]'.

use std::path::Path;

use anyhow::{bail, Context, Result};

use super::common::SpeedArgs;
use super::stream::{stream_error, WindowArgs};
use feeddiag::diagnose::matcher::{Matcher, OperatingPoint};
use feeddiag::diagnose::session::{self, Origin, RequestField, SessionError};
use feeddiag::diagnose::stream::StreamingDiagnoser;
use feeddiag::library::SignatureLibrary;
use feeddiag::record::RecordMeta;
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
    /// The library's header (for the report's provenance).
    pub header: feeddiag::library::Header,
}

/// A positive finite flag value.
pub(crate) fn positive(flag: &str, v: Option<f64>) -> Result<Option<f64>> {
    match v {
        Some(x) if !(x.is_finite() && x > 0.0) => bail!("{flag} {x} (expected a finite value > 0)"),
        o => Ok(o),
    }
}

/// Load the library and plan the diagnoser for a source with metadata `meta`, named
/// `source` in messages (a file name, `stdin`), through
/// [`feeddiag::diagnose::session::library_session`], wording its refusals in flags.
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
    let request = session::LibraryRequest {
        shaft_speed_hz: req.speed.shaft_hz()?,
        excitation_hz: positive("--freq", req.freq)?,
        force_n: match req.force {
            Some(x) if !(x.is_finite() && x >= 0.0) => {
                bail!("--force {x} (expected a finite value >= 0 N)")
            }
            o => o,
        },
        quantity: req.quantity,
        // `--window` has a default (1 s): only another value is a request.
        window_s: ((req.window.window_s - 1.0).abs() > 1e-12).then_some(req.window.window_s),
        hop_s: req.window.hop_s,
    };
    match session::library_session(&library, &request, meta, source) {
        Ok(s) => Ok(LibraryDiagnoser {
            diag: s.diagnoser,
            op: s.operating_point,
            warnings: s.warnings,
            header: library.header().clone(),
        }),
        Err(e) => Err(session_error(e, req, lib_path, meta, source)),
    }
}

/// The flag of a request field, and the value the command line gave it.
fn flag_of(field: RequestField, req: &LibraryRequest<'_>) -> (&'static str, Option<f64>) {
    match field {
        RequestField::Speed => match (req.speed.rpm, req.speed.speed) {
            (Some(r), _) => ("--rpm", Some(r)),
            (None, w) => ("--speed", w),
        },
        RequestField::Excitation => ("--freq", req.freq),
        RequestField::Force => ("--force", req.force),
        RequestField::Quantity => ("--quantity", None),
        RequestField::SampleRate => ("--fs", req.fs),
        RequestField::Window => ("--window", Some(req.window.window_s)),
    }
}

/// A set-up refusal in the command line's words.
fn session_error(
    e: SessionError,
    req: &LibraryRequest<'_>,
    lib_path: &Path,
    meta: &RecordMeta,
    source: &str,
) -> anyhow::Error {
    match e {
        SessionError::NotPositive { field, value } => {
            anyhow::anyhow!("{} {value} (expected a finite value > 0)", flag_of(field, req).0)
        }
        SessionError::Incomplete { .. } => anyhow::anyhow!(
            "'{source}': the operating point is incomplete (its metadata lacks it; expected --speed W or --rpm R; --freq HZ and --force N are optional: without them the excitation is looked for in the record)"
        ),
        SessionError::SampleRate { library, .. } => {
            let given = match req.fs {
                Some(fs) if fs == meta.sample_rate_hz => format!("--fs {fs}"),
                _ => format!("'{source}': sampled at {} Hz", meta.sample_rate_hz),
            };
            anyhow::anyhow!(
                "{given}: cannot be resampled to the library's {library} Hz (rates must be whole multiples of 1 mHz whose ratio has at most 32768 phases); resample it, or use a library built at this rate"
            )
        }
        SessionError::Window { got, library } => {
            anyhow::anyhow!("--window {got} s: the library's entries are windows of {library} s")
        }
        SessionError::Match {
            field: None,
            source: m,
            ..
        } => anyhow::anyhow!("--library '{}': {m}", lib_path.display()),
        SessionError::Match {
            field: Some(field),
            origin,
            source: m,
        } => {
            let origin = match (field, origin) {
                (RequestField::Quantity, Origin::Given) => format!("'{source}': --quantity"),
                (RequestField::Quantity, Origin::Metadata) => {
                    format!("'{source}': the quantity of its units (--quantity to state it)")
                }
                (f, Origin::Given) => {
                    let (flag, given) = flag_of(f, req);
                    match given {
                        Some(v) => format!("'{source}': {flag} {v}"),
                        None => format!("'{source}': {flag}"),
                    }
                }
                (f, Origin::Metadata) => format!(
                    "'{source}': the operating point of its metadata ({} to override)",
                    flag_of(f, req).0
                ),
            };
            anyhow::anyhow!("{origin}: {m}")
        }
        SessionError::Stream(s) => stream_error(s).context(format!("'{source}'")),
    }
}
