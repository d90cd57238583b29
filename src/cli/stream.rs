//! `feeddiag stream --bearing NAME --fs HZ [--rpm R] [--format f32le|csv|mcap] < samples`:
//! the diagnosis of a live stream, one JSON line per analysis window (flushed at once),
//! then one summary line.
//!
//! The windows and their JSON are the very ones of `feeddiag diagnose FILE --json`
//! (its `windows` array and `summary`): both run [`StreamingDiagnoser`].
//!
//! `feeddiag stream --library LIB --fs HZ --speed W [--freq HZ --force N --quantity Q]
//! < samples` matches each window against a signature library instead
//! ([`feeddiag::diagnose::matcher`]; `--bearing` is then not needed). The operating point
//! and quantity are taken as `diagnose FILE --library` takes them (flags, else the
//! stream's metadata, which only MCAP carries; the quantity else from the units, else
//! the library's with a warning), and the window lines and the summary line are
//! `diagnose --library --json`'s `windows` entries and `summary`. The running estimate
//! of every line carries the size estimate of the leading class (`running.quantities`:
//! `length_mm`, `depth_mm` with a 95 % interval of their mean over its windows), which
//! tightens as windows accumulate. The library's entries are windows of one length and
//! rate: another `--fs`, an operating point outside the grid or another quantity is
//! refused before the first sample is read (exit 2).

use std::io::Write;

use anyhow::{bail, Result};
use serde_json::{json, Value};

use super::bearings::{BearingArgs, SpeedArgs};
use super::features::classify;
use super::matching::{library_diagnoser, LibraryDiagnoser, LibraryRequest};
use feeddiag::diagnose::session::{bearing_session, SessionError};
use feeddiag::diagnose::stream::{
    BearingEstimator, StreamConfig, StreamError, StreamSummary, StreamingDiagnoser,
    WindowEstimator, WindowReport,
};
use feeddiag::documents;
use feeddiag::features::FeatureError;
use feeddiag::io::{open_stream, ReadOptions, SampleSource, StreamFormat};
use feeddiag::machine::geometry::BearingGeometry;
use feeddiag::simulate::Quantity;

/// Samples asked of the source per read.
pub(crate) const READ_CHUNK: usize = 8192;

/// Diagnose samples read from stdin.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The monitored bearing.
    #[command(flatten)]
    pub bearing: BearingArgs,
    /// The shaft speed, if the stream does not carry it.
    #[command(flatten)]
    pub speed: SpeedArgs,
    /// Sample rate, Hz (needed for f32le; CSV and MCAP may carry it).
    #[arg(long = "fs", allow_negative_numbers = true, value_parser = super::input::positive_hz)]
    pub fs_hz: Option<f64>,
    /// Stream format: f32le (raw little-endian f32), csv, mcap.
    #[arg(long, default_value = "f32le", value_parser = parse_format)]
    pub format: StreamFormat,
    /// The windows.
    #[command(flatten)]
    pub window: WindowArgs,
    /// Channel name (CSV column, MCAP channel).
    #[arg(long)]
    pub channel: Option<String>,
    /// MCAP topic to read.
    #[arg(long)]
    pub topic: Option<String>,
    /// Name of the sample field inside an MCAP message.
    #[arg(long)]
    pub field: Option<String>,
    /// Accepted for symmetry with the other commands: the output is always JSON lines.
    #[arg(long)]
    pub json: bool,
    /// Match against this signature library instead of the envelope diagnosis: defect,
    /// shape, length and depth with intervals (`--bearing` is then not needed).
    #[arg(long, value_name = "LIB.jsonl")]
    pub library: Option<std::path::PathBuf>,
    /// With `--library`: excitation frequency, Hz, if the stream does not carry it.
    #[arg(long, value_name = "HZ", requires = "library")]
    pub freq: Option<f64>,
    /// With `--library`: excitation amplitude F0, N, if the stream does not carry it.
    #[arg(long, value_name = "N", requires = "library")]
    pub force: Option<f64>,
    /// With `--library`: what the samples are (displacement, velocity, acceleration), if
    /// the stream's units do not say.
    #[arg(long, value_name = "Q", requires = "library")]
    pub quantity: Option<Quantity>,
}

/// Analysis-window flags shared by `stream` and `diagnose`.
#[derive(Debug, Clone, clap::Args)]
pub struct WindowArgs {
    /// Analysis window, s.
    #[arg(
        long = "window",
        value_name = "S",
        default_value_t = 1.0,
        allow_negative_numbers = true
    )]
    pub window_s: f64,
    /// Hop between windows, s (default: half the window).
    #[arg(long = "hop", value_name = "S", allow_negative_numbers = true)]
    pub hop_s: Option<f64>,
}

/// Most windows that may start within one window length: a hop below 1 % of the window
/// analyses every sample a hundred times over, for no new information.
const MAX_OVERLAP: f64 = 100.0;

impl WindowArgs {
    /// Refuse a hop so short that the windows are analysed over and over.
    ///
    /// # Errors
    /// `--hop` below 1 % of `--window`.
    pub fn check(&self) -> Result<()> {
        if let Some(h) = self.hop_s {
            if h.is_finite() && h > 0.0 && h * MAX_OVERLAP < self.window_s {
                bail!(
                    "--hop {h} s: below 1 % of the {} s window, every sample would be analysed over {:.0} times (expected --hop of at least {} s)",
                    self.window_s,
                    self.window_s / h,
                    self.window_s / MAX_OVERLAP
                );
            }
        }
        Ok(())
    }

    /// The library's window settings.
    pub fn config(&self) -> StreamConfig {
        StreamConfig {
            window_s: self.window_s,
            hop_s: self.hop_s,
        }
    }
}

fn parse_format(s: &str) -> Result<StreamFormat, String> {
    s.parse()
}

/// Map a streaming error to the CLI's: an FFT failure is internal (exit 3), the rest is
/// the input's (exit 2).
pub(crate) fn stream_error(e: StreamError) -> anyhow::Error {
    if let StreamError::Estimator {
        window,
        start_sample,
        end_sample,
        source,
    } = e
    {
        return match source.downcast::<FeatureError>() {
            Ok(fe) => classify(*fe).context(format!(
                "window {window} (samples {start_sample}..{end_sample})"
            )),
            Err(other) => {
                anyhow::anyhow!("window {window} (samples {start_sample}..{end_sample}): {other}")
            }
        };
    }
    e.into()
}

/// The bearing, the speed and the diagnoser for a stream with `meta`
/// ([`feeddiag::diagnose::session::bearing_session`]).
pub(crate) fn make_diagnoser(
    geometry: BearingGeometry,
    speed_hz: Option<f64>,
    src: &dyn SampleSource,
    window: &WindowArgs,
) -> Result<StreamingDiagnoser<BearingEstimator>> {
    let meta = src.meta();
    bearing_session(geometry, speed_hz, meta, window.config()).map_err(|e| match e {
        SessionError::Incomplete { .. } => anyhow::anyhow!(
            "'{}': the stream carries no shaft speed (expected --rpm R or --speed W)",
            meta.source
        ),
        SessionError::Stream(s) => stream_error(s).context(format!("'{}'", meta.source)),
        other => anyhow::anyhow!("'{}': {other}", meta.source),
    })
}

/// Run `feeddiag stream` (with `--library`: library matching).
///
/// # Errors
/// Bad flags or a malformed stream (exit 2, after the windows before the damage and a
/// summary line marked `"complete": false`); an internal failure (exit 3).
pub fn run(args: &Args) -> Result<()> {
    // Flags of another format or mode are refused, not ignored.
    let mcap_only = [("--topic", &args.topic), ("--field", &args.field)];
    if args.format != StreamFormat::Mcap {
        for (flag, v) in mcap_only {
            if let Some(v) = v {
                bail!("{flag} {v}: applies to --format mcap");
            }
        }
    }
    if args.format == StreamFormat::F32Le {
        if let Some(c) = &args.channel {
            bail!("--channel {c}: raw f32le samples are one channel (--channel picks a CSV column or an MCAP channel)");
        }
    }
    args.window.check()?;
    if args.library.is_some() && (args.bearing.bearing.is_some() || args.bearing.balls.is_some()) {
        bail!("--bearing/--balls: the library diagnosis uses the library's machine and its support bearing; drop them (or drop --library)");
    }
    let opts = ReadOptions {
        channel: args.channel.clone(),
        sample_rate_hz: args.fs_hz,
        topic: args.topic.clone(),
        field: args.field.clone(),
    };
    if let Some(lib) = &args.library {
        let mut src = open_stream(Box::new(std::io::stdin()), args.format, &opts, "stdin")?;
        let meta = src.meta().clone();
        let req = LibraryRequest {
            library: lib,
            speed: &args.speed,
            freq: args.freq,
            force: args.force,
            quantity: args.quantity,
            fs: args.fs_hz,
            window: &args.window,
        };
        let LibraryDiagnoser {
            mut diag,
            op,
            warnings,
            ..
        } = library_diagnoser(&req, &meta, "stdin")?;
        return pump(
            src.as_mut(),
            &mut diag,
            documents::library_window,
            |s, src_warnings| {
                let mut w = warnings.clone();
                w.extend(src_warnings.iter().cloned());
                w.extend(s.notes.iter().cloned());
                documents::library_summary(s, meta.sample_rate_hz, &op, &w)
            },
        );
    }
    let Some((_, geometry)) = args.bearing.resolve()? else {
        bail!("stream needs the monitored bearing: --bearing NAME (see `feeddiag bearings`) or --balls/--ball-diameter/--pitch-diameter, or a signature library: --library LIB");
    };
    let speed = args.speed.shaft_hz()?;
    let mut src = open_stream(Box::new(std::io::stdin()), args.format, &opts, "stdin")?;
    let mut diag = make_diagnoser(geometry, speed, src.as_ref(), &args.window)?;
    let fs = src.meta().sample_rate_hz;
    let mut notes: Vec<String> = Vec::new();
    notes.extend(feeddiag::diagnose::session::speed_override_warning(
        speed,
        src.meta(),
    ));
    notes.extend(diag.notes().iter().cloned());
    pump(
        src.as_mut(),
        &mut diag,
        documents::bearing_window,
        |s, w| {
            let mut all = w.to_vec();
            all.extend(notes.iter().cloned());
            documents::bearing_summary(s, fs, &all)
        },
    )
}

/// Read `src` to its end through `diag`, printing one JSON line per window (flushed at
/// once) and then the summary line (`summary(summary, source warnings)` with `complete`,
/// and `error` after a failure).
///
/// # Errors
/// A malformed stream or a window that cannot be estimated, after the windows before it
/// and the summary line; a failed write to stdout.
fn pump<E: WindowEstimator>(
    src: &mut dyn SampleSource,
    diag: &mut StreamingDiagnoser<E>,
    window: impl Fn(&WindowReport<E::Estimate>) -> Value,
    summary: impl Fn(&StreamSummary<E::Estimate>, &[String]) -> Value,
) -> Result<()> {
    let mut out = std::io::stdout().lock();
    let mut buf = Vec::with_capacity(READ_CHUNK);
    let mut line = Vec::new();
    let mut emit = |out: &mut std::io::StdoutLock, v: &Value| -> Result<()> {
        line.clear();
        serde_json::to_writer(&mut line, v)?;
        line.push(b'\n');
        out.write_all(&line)?;
        out.flush()?;
        Ok(())
    };
    let failure: Option<anyhow::Error> = loop {
        buf.clear();
        // On a read error, the samples the source appended before it are still used.
        let read = src.read_chunk(&mut buf, READ_CHUNK);
        if matches!(read, Ok(0)) {
            break None;
        }
        // Windows completed before an error in this chunk are still printed.
        let mut done = Vec::new();
        let pushed = diag.push_with(&buf, |w| done.push(w));
        for w in &done {
            emit(&mut out, &window(w))?;
        }
        if let Err(e) = pushed {
            break Some(stream_error(e));
        }
        if let Err(e) = read {
            break Some(e.into());
        }
    };
    let failure = match failure {
        Some(e) => Some(e),
        None => match diag.finish() {
            Ok(windows) => {
                for w in &windows {
                    emit(&mut out, &window(w))?;
                }
                None
            }
            Err(e) => Some(stream_error(e)),
        },
    };
    let mut last = summary(&diag.summary(), src.warnings());
    last["complete"] = json!(failure.is_none());
    if let Some(e) = &failure {
        last["error"] = json!(super::error_text(e));
    }
    emit(&mut out, &last)?;
    match failure {
        // A read error names the stream already ("record 'stdin': ...").
        Some(e) if super::error_text(&e).contains("'stdin'") => Err(e),
        Some(e) => Err(e.context("stdin")),
        None => Ok(()),
    }
}
