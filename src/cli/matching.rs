//! Signature-library matching as `diagnose FILE --library` and `stream --library` share
//! it: the flags turned into a [`feeddiag::diagnose::session::LibraryRequest`], and the
//! engine's set-up refusals worded in flags. The JSON documents are
//! [`feeddiag::documents`]'.

use std::path::Path;

use anyhow::{bail, Context, Result};

use super::common::SpeedArgs;
use super::stream::{stream_error, WindowArgs};
use feeddiag::diagnose::matcher::{speed, Matcher, OperatingPoint, SpeedEstimate};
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
    library_diagnoser_tacholess(req, meta, source, None).map(|(d, _)| d)
}

/// Where the shaft speed of a library diagnosis came from.
#[derive(Debug, Clone, Copy)]
pub(crate) enum SpeedSource {
    /// `--speed` / `--rpm`.
    Given,
    /// The source's metadata.
    Metadata,
    /// Estimated from the record's defect lines.
    Estimated(SpeedEstimate),
}

impl SpeedSource {
    /// `given`, `metadata` or `estimated`.
    pub(crate) fn name(&self) -> &'static str {
        match self {
            SpeedSource::Given => "given",
            SpeedSource::Metadata => "metadata",
            SpeedSource::Estimated(_) => "estimated",
        }
    }
}

/// Reads up to `n` samples from the start of the source (for the tacholess estimate).
pub(crate) type ReadStart<'a> = &'a mut dyn FnMut(usize) -> Result<Vec<f64>>;

/// As [`library_diagnoser`]; without a speed given or in `meta`, and with `read_start`,
/// the speed is estimated from the record's defect lines
/// ([`feeddiag::diagnose::matcher::Matcher::estimate_speed`]) or refused, naming
/// `--speed` (exit 2): a healthy record's speed is not observable.
pub(crate) fn library_diagnoser_tacholess(
    req: &LibraryRequest<'_>,
    meta: &RecordMeta,
    source: &str,
    read_start: Option<ReadStart<'_>>,
) -> Result<(LibraryDiagnoser, SpeedSource)> {
    let lib_path = req.library;
    // Its errors name the file.
    let library = SignatureLibrary::load(lib_path).context("--library")?;
    let matcher = Matcher::new(&library)
        .map_err(|e| anyhow::anyhow!("--library '{}': {e}", lib_path.display()))?;
    let given = req.speed.shaft_hz()?;
    let freq = positive("--freq", req.freq)?;
    let (speed_hz, speed_source) = match (given, meta.shaft_speed_hz, read_start) {
        (Some(s), _, _) => (Some(s), SpeedSource::Given),
        (None, Some(s), _) => (Some(s), SpeedSource::Metadata),
        (None, None, Some(read)) => {
            let n = speed::TACHOLESS_WINDOWS * matcher.window_samples_at(meta.sample_rate_hz);
            let x = read(n)?;
            let exc = freq.or(meta.excitation.as_ref().map(|e| e.frequency_hz));
            let est = matcher
                .estimate_speed(&x, meta.sample_rate_hz, exc)
                .map_err(|e| {
                    anyhow::anyhow!(
                        "'{source}': no shaft speed given (expected --speed W or --rpm R) nor in its metadata, and none can be estimated from the record: {e}"
                    )
                })?;
            (
                Some(est.matched_speed_rad_s / (2.0 * std::f64::consts::PI)),
                SpeedSource::Estimated(est),
            )
        }
        (None, None, None) => (None, SpeedSource::Given),
    };
    let request = session::LibraryRequest {
        shaft_speed_hz: speed_hz,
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
    match session::library_session_with(&library, matcher, &request, meta, source) {
        Ok(s) => {
            let mut warnings = s.warnings;
            if let SpeedSource::Estimated(e) = &speed_source {
                warnings.push(format!(
                    "'{source}': no shaft speed given or in its metadata: estimated from the defect's lines, {:.3} rad/s ({:.1} rpm; BPFO {:.3} Hz, comb {:.0} over the threshold {:.0}, {} windows){}",
                    e.speed_rad_s,
                    e.speed_rpm,
                    e.bpfo_hz,
                    e.statistic,
                    e.threshold,
                    e.windows,
                    if e.matched_speed_rad_s == e.speed_rad_s {
                        String::new()
                    } else {
                        format!(
                            "; matched at the library's edge, {:.3} rad/s",
                            e.matched_speed_rad_s
                        )
                    }
                ));
            }
            Ok((
                LibraryDiagnoser {
                    diag: s.diagnoser,
                    op: s.operating_point,
                    warnings,
                    header: library.header().clone(),
                },
                speed_source,
            ))
        }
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
            "'{source}': the operating point is incomplete (its metadata lacks the shaft speed; expected --speed W or --rpm R (`diagnose FILE` estimates it from a defect's lines; a stream cannot); --freq HZ and --force N are optional: without them the excitation is looked for in the record)"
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
