//! Setting up a diagnosis of one source (a file, a stream, a message bus topic): what a
//! caller asks for, checked against the source's metadata and the signature library,
//! and the planned [`StreamingDiagnoser`].
//!
//! The command line (`diagnose`, `stream`), the Python binding and the MQTT service all
//! go through here, so they accept and refuse the same requests and derive the same
//! operating point. Errors name the [`RequestField`] they are about and where its value
//! came from ([`Origin`]); each front end words that in its own terms (a flag, a keyword
//! argument, a configuration key).

use serde::Serialize;

use super::bearing::DiagnosisConfig;
use super::matcher::{MatchError, Matcher, OperatingPoint};
use super::stream::{BearingEstimator, StreamConfig, StreamError, StreamingDiagnoser};
use crate::library::SignatureLibrary;
use crate::machine::geometry::BearingGeometry;
use crate::record::{RecordMeta, Units};
use crate::simulate::Quantity;

/// A field of a diagnosis request.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RequestField {
    /// The shaft (motor) speed.
    Speed,
    /// The excitation frequency.
    Excitation,
    /// The excitation amplitude F0.
    Force,
    /// What the samples are.
    Quantity,
    /// The sample rate.
    SampleRate,
    /// The analysis window.
    Window,
}

/// Where a value of the request came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Origin {
    /// The caller gave it.
    Given,
    /// The source's metadata (or, for the quantity, its units).
    Metadata,
}

/// Why a diagnosis could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// A value that must be a finite positive number.
    #[error("{value} (expected a finite value > 0)")]
    NotPositive {
        /// The field.
        field: RequestField,
        /// The value given.
        value: f64,
    },
    /// Neither the caller nor the source's metadata gives a needed value.
    #[error("the operating point is incomplete (the source's metadata lacks {})", missing_names(.missing))]
    Incomplete {
        /// The fields missing.
        missing: Vec<RequestField>,
    },
    /// The source is sampled at a rate that cannot be resampled to the library's (not a
    /// whole multiple of 1 mHz, or a ratio of too many phases).
    #[error("sampled at {got} Hz: cannot be resampled to the library's {library} Hz (rates must be whole multiples of 1 mHz with a ratio L/M of at most 32768 phases); resample it, or use a library built at this rate")]
    SampleRate {
        /// The source's rate, Hz.
        got: f64,
        /// The library's, Hz.
        library: f64,
    },
    /// A window of another length than the library's entries.
    #[error("{got} s: the library's entries are windows of {library} s")]
    Window {
        /// The window asked for, s.
        got: f64,
        /// The library's, s.
        library: f64,
    },
    /// The library cannot be used at the operating point (outside its grid, another
    /// quantity), or cannot be matched against at all.
    #[error("{source}")]
    Match {
        /// The field the refusal is about (`None`: the library itself).
        field: Option<RequestField>,
        /// Where that field's value came from.
        origin: Origin,
        /// The matcher's reason.
        source: MatchError,
    },
    /// The streaming diagnoser refused its settings.
    #[error(transparent)]
    Stream(#[from] StreamError),
}

fn missing_names(fields: &[RequestField]) -> String {
    let names: Vec<&str> = fields
        .iter()
        .map(|f| match f {
            RequestField::Speed => "the shaft speed",
            RequestField::Excitation => "the excitation frequency",
            RequestField::Force => "the excitation amplitude",
            RequestField::Quantity => "the quantity",
            RequestField::SampleRate => "the sample rate",
            RequestField::Window => "the window",
        })
        .collect();
    names.join(", ")
}

/// What a caller asks of a library diagnosis; each `None` is taken from the source's
/// metadata (or, for the window and hop, from the library and the default half-window
/// hop).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LibraryRequest {
    /// Shaft speed, Hz.
    pub shaft_speed_hz: Option<f64>,
    /// Excitation frequency, Hz.
    pub excitation_hz: Option<f64>,
    /// Excitation amplitude F0, N.
    pub force_n: Option<f64>,
    /// What the samples are.
    pub quantity: Option<Quantity>,
    /// Analysis window, s (must equal the library's).
    pub window_s: Option<f64>,
    /// Hop between windows, s.
    pub hop_s: Option<f64>,
}

/// A diagnoser matching a source's windows against a library, and what it rests on.
#[derive(Debug)]
pub struct LibrarySession {
    /// The diagnoser, planned for the library's window.
    pub diagnoser: StreamingDiagnoser<Matcher>,
    /// The operating point the windows are matched at.
    pub operating_point: OperatingPoint,
    /// The source's warnings and the set-up's own (quantity assumed, a value that
    /// contradicts the metadata, ...).
    pub warnings: Vec<String>,
}

fn positive(field: RequestField, v: Option<f64>) -> Result<Option<f64>, SessionError> {
    match v {
        Some(x) if !(x.is_finite() && x > 0.0) => {
            Err(SessionError::NotPositive { field, value: x })
        }
        o => Ok(o),
    }
}

/// Plan a library diagnosis of a source with metadata `meta`, named `source` in warnings
/// (a file name, `stdin`, a topic).
///
/// The operating point: the request's speed, excitation and force, or else the source's
/// metadata (shaft speed, excitation). The speed is needed; the excitation is not: an
/// excitation frequency neither given nor in the metadata is looked for in each window
/// (the strongest line in the library's excitation band, or none: F0 = 0), and an
/// unknown force is left unknown (NaN) — the order lines do not depend on it
/// ([`super::matcher::lines`]). A force of 0 is valid. The quantity: the request's, else the source's
/// units, else the library's (with a warning). A request value that contradicts the
/// metadata is used, with a warning: the order lines sit at multiples of BPFO, so a speed
/// a few tenths of a per cent off moves the higher orders off their lines.
///
/// # Errors
/// [`SessionError`]: a value not positive, an incomplete operating point, another sample
/// rate or window than the library's, an operating point outside the grid or another
/// quantity (each naming its field and origin), a library that cannot be matched.
pub fn library_session(
    library: &SignatureLibrary,
    request: &LibraryRequest,
    meta: &RecordMeta,
    source: &str,
) -> Result<LibrarySession, SessionError> {
    let matcher = Matcher::new(library).map_err(|e| SessionError::Match {
        field: None,
        origin: Origin::Given,
        source: e,
    })?;
    library_session_with(library, matcher, request, meta, source)
}

/// [`library_session`] with `matcher` already prepared from `library` ([`Matcher::new`]):
/// a service diagnosing many streams against one library prepares it once and hands each
/// stream a clone (the clones share the prepared tables).
///
/// # Errors
/// As [`library_session`].
pub fn library_session_with(
    library: &SignatureLibrary,
    matcher: Matcher,
    request: &LibraryRequest,
    meta: &RecordMeta,
    source: &str,
) -> Result<LibrarySession, SessionError> {
    let header = library.header();
    let given_speed = positive(RequestField::Speed, request.shaft_speed_hz)?;
    let given_freq = positive(RequestField::Excitation, request.excitation_hz)?;
    let given_force = match request.force_n {
        Some(x) if !(x.is_finite() && x >= 0.0) => {
            return Err(SessionError::NotPositive {
                field: RequestField::Force,
                value: x,
            })
        }
        o => o,
    };
    let speed_hz = given_speed.or(meta.shaft_speed_hz);
    let freq = given_freq.or(meta.excitation.as_ref().map(|e| e.frequency_hz));
    let force = given_force.or(meta.excitation.as_ref().map(|e| e.force_n));
    let mut warnings = meta.warnings.clone();
    let differs = |a: f64, b: f64, tol: f64| (a - b).abs() > tol * b.abs();
    if let (Some(given), Some(file)) = (given_speed, meta.shaft_speed_hz) {
        if differs(given, file, 0.002) {
            warnings.push(format!(
                "'{source}': the speed given ({:.4} rad/s) differs from the file's metadata ({:.4} rad/s) by {:.1} %; the given speed is used; the order lines are then searched within ±3 % of its BPFO",
                given * 2.0 * std::f64::consts::PI,
                file * 2.0 * std::f64::consts::PI,
                100.0 * (given / file - 1.0)
            ));
        }
    }
    if let (Some(given), Some(e)) = (given_freq, meta.excitation.as_ref()) {
        if differs(given, e.frequency_hz, 1e-3) {
            warnings.push(format!(
                "'{source}': the excitation given ({given} Hz) differs from the file's metadata ({} Hz)",
                e.frequency_hz
            ));
        }
    }
    // The units' quantity and the factor to its SI unit (mm, µm, g, in/s, ...).
    let si = meta.units.in_si().map(|(u, gain)| {
        let q = match u {
            Units::MetrePerSecond => Quantity::Velocity,
            Units::MetrePerSecondSquared => Quantity::Acceleration,
            _ => Quantity::Displacement,
        };
        (q, gain)
    });
    let (quantity, quantity_origin, gain) = match (request.quantity, si) {
        (Some(q), Some((qu, gain))) if qu == q => (q, Origin::Given, gain),
        (Some(q), Some((qu, _))) => {
            warnings.push(format!(
                "'{source}': its units ({}) are of {}, but the samples are taken as {} as asked, unconverted",
                meta.units.symbol(),
                qu.name(),
                q.name()
            ));
            (q, Origin::Given, 1.0)
        }
        (Some(q), None) => (q, Origin::Given, 1.0),
        (None, Some((q, gain))) => (q, Origin::Metadata, gain),
        (None, None) => {
            warnings.push(format!(
                "'{source}': its units ({}) do not say what the samples are; taken as the library's {} in {}",
                if meta.units == Units::Unknown { "none" } else { meta.units.symbol() },
                header.quantity.name(),
                header.quantity.units().symbol()
            ));
            (header.quantity, Origin::Given, 1.0)
        }
    };
    if gain != 1.0 {
        warnings.push(format!(
            "'{source}': samples in {}, converted to {} (× {gain})",
            meta.units.symbol(),
            quantity.units().symbol()
        ));
    }
    let Some(speed_hz) = speed_hz else {
        return Err(SessionError::Incomplete {
            missing: vec![RequestField::Speed],
        });
    };
    // Another rate than the library's: every window is resampled to it (the matcher's
    // anti-alias polyphase filter, crate::signal::resample) before its features.
    let freq = freq.unwrap_or(f64::NAN);
    let force = force.unwrap_or(f64::NAN);
    if freq.is_nan() {
        warnings.push(format!(
            "'{source}': no excitation frequency given: looked for in each window (the strongest line in the library's excitation band, or none: F0 = 0)"
        ));
    }
    if (meta.sample_rate_hz - header.sample_rate_hz).abs() > 1e-9 * header.sample_rate_hz {
        if crate::signal::ResamplePlan::new(meta.sample_rate_hz, header.sample_rate_hz).is_err() {
            return Err(SessionError::SampleRate {
                got: meta.sample_rate_hz,
                library: header.sample_rate_hz,
            });
        }
        if meta.sample_rate_hz < header.sample_rate_hz {
            warnings.push(format!(
                "'{source}': sampled at {} Hz, below the library's {} Hz: it is upsampled, and the library's band above {} Hz is empty in it",
                meta.sample_rate_hz,
                header.sample_rate_hz,
                0.5 * meta.sample_rate_hz
            ));
        }
    }
    let lib_window_s = header.window_samples as f64 / header.sample_rate_hz;
    if let Some(w) = request.window_s {
        if (w - lib_window_s).abs() > 1e-9 {
            return Err(SessionError::Window {
                got: w,
                library: lib_window_s,
            });
        }
    }
    let op = OperatingPoint {
        speed_rad_s: speed_hz * 2.0 * std::f64::consts::PI,
        excitation_hz: freq,
        force_n: force,
        quantity,
    };
    // Refuse an operating point outside the grid before a sample is read, naming the
    // field and where its value came from.
    if let Err(e) = matcher.check_operating_point(&op) {
        let origin_of = |given: Option<f64>| {
            if given.is_some() {
                Origin::Given
            } else {
                Origin::Metadata
            }
        };
        let (field, origin) = match &e {
            MatchError::OutsideGrid { what, .. } if what.starts_with("speed") => {
                (Some(RequestField::Speed), origin_of(given_speed))
            }
            MatchError::OutsideGrid { what, .. } if what.starts_with("excitation") => {
                (Some(RequestField::Excitation), origin_of(given_freq))
            }
            MatchError::OutsideGrid { .. } => (Some(RequestField::Force), origin_of(given_force)),
            MatchError::Quantity { .. } => (Some(RequestField::Quantity), quantity_origin),
            _ => (None, Origin::Given),
        };
        return Err(SessionError::Match {
            field,
            origin,
            source: e,
        });
    }
    let cfg = StreamConfig {
        window_s: lib_window_s,
        hop_s: request.hop_s,
    };
    let diagnoser = StreamingDiagnoser::new(
        meta.clone(),
        cfg,
        matcher.at(op).at_rate(meta.sample_rate_hz).with_gain(gain),
    )?;
    Ok(LibrarySession {
        diagnoser,
        operating_point: op,
        warnings,
    })
}

/// The warning for a given shaft speed that contradicts the source's own (by more than
/// 0.2 %: a tachometer's or a drive's error, not a different speed), naming both in rpm;
/// the given speed is used.
pub fn speed_override_warning(given_hz: Option<f64>, meta: &RecordMeta) -> Option<String> {
    let (given, file) = (given_hz?, meta.shaft_speed_hz?);
    if (given - file).abs() <= 0.002 * file.abs() {
        return None;
    }
    Some(format!(
        "'{}': the shaft speed given ({} rpm, {given} Hz) overrides the file's own ({} rpm, {file} Hz), {:+.1} %",
        meta.source,
        round_rpm(given * 60.0),
        round_rpm(file * 60.0),
        100.0 * (given / file - 1.0)
    ))
}

fn round_rpm(rpm: f64) -> f64 {
    (rpm * 100.0).round() / 100.0
}

/// Plan the library-free bearing diagnosis of a source with metadata `meta`: the shaft
/// speed `shaft_speed_hz` if given, else the source's.
///
/// # Errors
/// [`SessionError::Incomplete`] when neither gives a shaft speed;
/// [`SessionError::NotPositive`]; [`SessionError::Stream`] for bad window settings.
pub fn bearing_session(
    geometry: BearingGeometry,
    shaft_speed_hz: Option<f64>,
    meta: &RecordMeta,
    stream: StreamConfig,
) -> Result<StreamingDiagnoser<BearingEstimator>, SessionError> {
    let speed = positive(RequestField::Speed, shaft_speed_hz)?;
    if speed.or(meta.shaft_speed_hz).is_none() {
        return Err(SessionError::Incomplete {
            missing: vec![RequestField::Speed],
        });
    }
    let mut config = DiagnosisConfig::new(geometry);
    config.shaft_speed_hz = speed;
    Ok(StreamingDiagnoser::bearing(meta.clone(), stream, config)?)
}
