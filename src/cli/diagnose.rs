//! `feeddiag diagnose FILE --bearing NAME`: which fault, if any, a recording shows.
//!
//! Without a signature library this is the envelope-analysis diagnosis of
//! [`feeddiag::diagnose::bearing`], run through the streaming diagnoser
//! ([`feeddiag::diagnose::stream`]) over the whole file: one estimate per analysis window
//! (`windows` in the JSON, the same lines `feeddiag stream` prints) and the running
//! estimate at the end (`fault`, `confidence`, `summary`). `severity`, `evidence`,
//! `kurtosis` and `rms` are those of the representative window (the most confident of the
//! verdict's class). `--mcap-out` also writes the samples and the windows to MCAP.
//!
//! With `--library LIB` the windows are matched against a signature library instead
//! ([`feeddiag::diagnose::matcher`]), at the operating point of the file's metadata or of
//! `--speed/--rpm`, `--freq`, `--force`, `--quantity`; the JSON's `defect`, `shape`,
//! `length_mm`, `depth_mm`, `match_quality` are those of all the windows matched
//! together (`estimate_basis`: the order-line model averages their features; with a
//! library without order features, the representative window's, the most confident
//! window of the running verdict's class), `quantities` is the running
//! size estimate over the windows of the verdict's class, `windows` has every window's
//! estimate with the running estimate and `summary` the summary: the very lines
//! `feeddiag stream --library` prints (the setup and the JSON are shared, in
//! `cli/matching.rs`).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};

use super::bearings::{BearingArgs, SpeedArgs};
use super::features::classify;
use super::input::InputArgs;
use super::matching::{library_diagnoser_tacholess, LibraryDiagnoser, LibraryRequest, SpeedSource};
use super::stream::{make_diagnoser, stream_error, WindowArgs, READ_CHUNK};
use feeddiag::atomic::write_atomic;
use feeddiag::diagnose::bearing::DiagnosisConfig;
use feeddiag::diagnose::matcher::Estimate;
use feeddiag::diagnose::plot::envelope_svg;
use feeddiag::diagnose::stream::{
    BearingEstimator, StreamingDiagnoser, WindowEstimator, WindowReport,
};
use feeddiag::documents::{
    self, diagnosis_schema, summary_schema, DIAGNOSIS_SCHEMA_NAME, SUMMARY_SCHEMA_NAME,
};
use feeddiag::io::mcap_write::meta_map;
use feeddiag::io::{open_file_source, McapWriter, SampleSource, VibrationChannel};
use feeddiag::report::{self as rpt, Overview, Provenance, RecordView, WindowRow};
use feeddiag::simulate::Quantity;

/// Diagnose one file.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The file and how to read it.
    #[command(flatten)]
    pub input: InputArgs,
    /// The monitored bearing.
    #[command(flatten)]
    pub bearing: BearingArgs,
    /// The shaft speed, if the file lacks it.
    #[command(flatten)]
    pub speed: SpeedArgs,
    /// Draw the envelope spectrum with the fault harmonics marked (SVG).
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// Print one JSON document.
    #[arg(long)]
    pub json: bool,
    /// Also write the diagnosis report: one self-contained HTML page (verdict, the
    /// record, the evidence, the running estimate, the provenance).
    #[arg(long, value_name = "FILE.html")]
    pub report: Option<PathBuf>,
    /// The analysis windows (as `feeddiag stream`).
    #[command(flatten)]
    pub window: WindowArgs,
    /// Also write an MCAP file: the vibration channel `/vibration/<channel>` and the
    /// per-window diagnoses on `/diagnosis` (JSON with a JSON schema).
    #[arg(long = "mcap-out", value_name = "FILE.mcap")]
    pub mcap_out: Option<PathBuf>,
    /// Match against this signature library instead of the envelope diagnosis: defect,
    /// shape, length and depth with intervals (`--bearing` is then not needed).
    #[arg(long, value_name = "LIB.jsonl", conflicts_with_all = ["plot", "mcap_out"])]
    pub library: Option<PathBuf>,
    /// With `--library`: excitation frequency, Hz, if the file lacks it.
    #[arg(long, value_name = "HZ", requires = "library")]
    pub freq: Option<f64>,
    /// With `--library`: excitation amplitude F0, N, if the file lacks it.
    #[arg(long, value_name = "N", requires = "library")]
    pub force: Option<f64>,
    /// With `--library`: what the samples are (displacement, velocity, acceleration), if
    /// the file's units do not say.
    #[arg(long, value_name = "Q", requires = "library")]
    pub quantity: Option<Quantity>,
}

/// Buckets of the report's waveform overview.
const OVERVIEW_BUCKETS: usize = 1500;

/// What the report gathers while the file streams through.
#[derive(Debug)]
struct ReportSink {
    overview: Overview,
    rows: Vec<WindowRow>,
}

impl ReportSink {
    fn new() -> Self {
        ReportSink {
            overview: Overview::new(OVERVIEW_BUCKETS),
            rows: Vec::new(),
        }
    }
}

/// Where `run_stream` also sends what it reads and finds.
struct McapSink<'a, W: std::io::Write> {
    writer: &'a mut McapWriter<W>,
    vibration: &'a mut VibrationChannel,
    diagnosis: u16,
}

/// Read `src` to its end through `diag`, collecting the window JSON if `keep` (and
/// writing samples and windows to `mcap`).
fn run_stream<W: std::io::Write>(
    src: &mut dyn SampleSource,
    diag: &mut StreamingDiagnoser<BearingEstimator>,
    windows: &mut Vec<serde_json::Value>,
    keep: bool,
    mut mcap: Option<&mut McapSink<'_, W>>,
    mut report: Option<&mut ReportSink>,
) -> Result<()> {
    let mut buf = Vec::with_capacity(READ_CHUNK);
    let mut put = |reports: Vec<_>,
                   mcap: &mut Option<&mut McapSink<'_, W>>,
                   report: &mut Option<&mut ReportSink>|
     -> Result<()> {
        for r in &reports {
            if let Some(s) = report.as_mut() {
                s.rows.push(WindowRow::bearing(r));
            }
            let v = documents::bearing_window(r);
            if let Some(m) = mcap.as_mut() {
                let t = m.vibration.time_ns(r.start_sample);
                m.writer.write_json(m.diagnosis, t, &v)?;
            }
            if keep {
                windows.push(v);
            }
        }
        Ok(())
    };
    loop {
        buf.clear();
        if src.read_chunk(&mut buf, READ_CHUNK)? == 0 {
            break;
        }
        if let Some(m) = mcap.as_mut() {
            m.writer.write_samples(m.vibration, &buf)?;
        }
        if let Some(s) = report.as_mut() {
            s.overview.push(&buf);
        }
        let reports = diag.push(&buf).map_err(stream_error)?;
        put(reports, &mut mcap, &mut report)?;
    }
    let reports = diag.finish().map_err(stream_error)?;
    put(reports, &mut mcap, &mut report)
}

/// Run `feeddiag diagnose` (with `--library`: library matching).
///
/// # Errors
/// Bad flags or an unreadable or unfit file (exit 2); an internal failure (exit 3).
pub fn run(args: &Args) -> Result<()> {
    args.input.check()?;
    args.window.check()?;
    if let Some(out) = &args.mcap_out {
        super::paths::refuse_same(out, &args.input.file, "--mcap-out", "FILE")?;
    }
    if let Some(p) = &args.plot {
        super::paths::refuse_same(p, &args.input.file, "--plot", "FILE")?;
        if let Some(out) = &args.mcap_out {
            super::paths::refuse_same(p, out, "--plot", "--mcap-out")?;
        }
    }
    if let Some(r) = &args.report {
        let mut inputs = vec![(args.input.file.as_path(), "FILE")];
        inputs.extend(args.library.as_deref().map(|l| (l, "--library")));
        inputs.extend(args.plot.as_deref().map(|p| (p, "--plot")));
        inputs.extend(args.mcap_out.as_deref().map(|m| (m, "--mcap-out")));
        super::report::check_path(r, &inputs)?;
    }
    if let Some(lib) = &args.library {
        if args.bearing.bearing.is_some() || args.bearing.balls.is_some() {
            bail!("--bearing/--balls: the library diagnosis uses the library's machine and its support bearing; drop them (or drop --library for the envelope diagnosis of that bearing)");
        }
        return run_library(args, lib);
    }
    let Some((bearing_name, geometry)) = args.bearing.resolve()? else {
        bail!("diagnose needs the monitored bearing: --bearing NAME (see `feeddiag bearings`) or --balls/--ball-diameter/--pitch-diameter");
    };
    let speed = args.speed.shaft_hz()?;
    if let Some(p) = &args.plot {
        if p.extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
            != Some("svg")
        {
            bail!(
                "--plot '{}': expected a .svg file (the only plot format)",
                p.display()
            );
        }
    }
    let path = &args.input.file;
    let opts = args.input.read_options();
    let ctx = || format!("'{}'", path.display());
    let harmonics = DiagnosisConfig::new(geometry).harmonics;
    // Offline diagnosis is a stream that happens to end: the same windows as `stream`.
    let mut src = open_file_source(path, &opts)?;
    if speed.or(src.meta().shaft_speed_hz).is_none() {
        bail!(
            "'{}': the file carries no shaft speed (expected --rpm R or --speed W){}",
            path.display(),
            super::common::speed_notes(src.warnings())
        );
    }
    let meta = src.meta().clone();
    let mut diag = make_diagnoser(geometry, speed, src.as_ref(), &args.window)?;
    // What the run noticed besides the reader: a speed that overrides the file's, what
    // the windows cannot resolve.
    let mut notes: Vec<String> = Vec::new();
    notes.extend(feeddiag::diagnose::session::speed_override_warning(
        speed, &meta,
    ));
    notes.extend(diag.notes().iter().cloned());
    // The per-window JSON is kept only for --json (a day of 1 s windows is 170 000 of them).
    let mut windows: Vec<serde_json::Value> = Vec::new();
    let keep = args.json;
    let mut sink = args.report.as_ref().map(|_| ReportSink::new());
    match &args.mcap_out {
        None => run_stream::<std::io::Sink>(
            src.as_mut(),
            &mut diag,
            &mut windows,
            keep,
            None,
            sink.as_mut(),
        )?,
        Some(out) => {
            // Errors of the input are kept aside so that they keep their kind (exit 2).
            let mut failure: Option<anyhow::Error> = None;
            let mut kept_sink: Option<ReportSink> = None;
            let written = write_atomic(out, |w| {
                let mut mw = McapWriter::new(w)?;
                let mut ch = mw.add_vibration_channel(&meta)?;
                let mut dmeta = meta_map(&meta);
                dmeta.insert("bearing".into(), bearing_name.clone());
                dmeta.insert("window_samples".into(), diag.window_len().to_string());
                dmeta.insert("hop_samples".into(), diag.hop().to_string());
                dmeta.insert("vibration_topic".into(), ch.topic.clone());
                if let Some(s) = speed {
                    dmeta.insert("shaft_speed_hz".into(), format!("{s:?}"));
                }
                let id = mw.add_json_channel(
                    "/diagnosis",
                    DIAGNOSIS_SCHEMA_NAME,
                    &diagnosis_schema(),
                    &dmeta,
                )?;
                let sid = mw.add_json_channel(
                    "/diagnosis/summary",
                    SUMMARY_SCHEMA_NAME,
                    &summary_schema(),
                    &dmeta,
                )?;
                let mut report_sink = sink.take();
                let mut sink = McapSink {
                    writer: &mut mw,
                    vibration: &mut ch,
                    diagnosis: id,
                };
                if let Err(e) = run_stream(
                    src.as_mut(),
                    &mut diag,
                    &mut windows,
                    keep,
                    Some(&mut sink),
                    report_sink.as_mut(),
                ) {
                    failure = Some(e);
                    return Err(std::io::Error::other("input failed"));
                }
                let summary = documents::bearing_summary(
                    &diag.summary(),
                    meta.sample_rate_hz,
                    src.warnings(),
                );
                let end = ch.time_ns(diag.samples_pushed());
                mw.write_json(sid, end, &summary)?;
                dmeta.insert(
                    "fault".into(),
                    summary["fault"].as_str().unwrap_or("none").to_string(),
                );
                dmeta.insert("windows".into(), diag.summary().running.windows.to_string());
                mw.write_metadata("feeddiag.diagnosis", dmeta)?;
                mw.finish()?;
                kept_sink = report_sink;
                Ok(())
            });
            if let Some(e) = failure {
                return Err(e);
            }
            written?;
            sink = kept_sink;
        }
    }
    let summary = diag.summary();
    let Some(rep) = summary.representative.clone() else {
        return Err(super::Internal("a finished stream without a window".into()).into());
    };
    let d = &rep.estimate;
    let fault = summary.running.class.clone().unwrap_or_default();
    let confidence = summary.running.confidence;

    if let Some(plot) = &args.plot {
        // The evidence of the representative window, analysed again for its spectrum.
        let window = super::report::read_window(
            path,
            &opts,
            &meta,
            rep.start_sample,
            rep.start_time_s,
            rep.samples,
        )?;
        let mut config = DiagnosisConfig::new(geometry);
        config.shaft_speed_hz = speed;
        let mut est = BearingEstimator::new(config, meta.sample_rate_hz, window.len())
            .map_err(classify)
            .with_context(ctx)?;
        est.estimate(&window).map_err(classify).with_context(ctx)?;
        let spectrum = d
            .evidence
            .first()
            .map_or("prewhitened_full_band", |e| e.spectrum);
        let title = format!(
            "{} — {} ({}), window {} at {:.2} s, {}: {}",
            path.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            meta.channel,
            bearing_name,
            rep.window,
            rep.start_time_s,
            spectrum.replace('_', " "),
            d.fault.as_str()
        );
        let svg = envelope_svg(
            est.analysis(spectrum),
            &d.fault_frequencies,
            harmonics,
            &title,
        )
        .map_err(|e| super::Internal(e.to_string()))?;
        write_atomic(plot, |w| w.write_all(svg.as_bytes()))?;
    }

    let mut warnings = meta.warnings.clone();
    warnings.extend(src.warnings().iter().cloned());
    warnings.extend(notes);
    if let (Some(out), Some(sink)) = (&args.report, sink) {
        let window = super::report::read_window(
            path,
            &opts,
            &meta,
            rep.start_sample,
            rep.start_time_s,
            rep.samples,
        )?;
        let mut config = DiagnosisConfig::new(geometry);
        config.shaft_speed_hz = speed;
        let view = rpt::BearingView::of(&window, config)
            .map_err(classify)
            .with_context(ctx)?;
        let g = geometry;
        let provenance = Provenance {
            file: path.display().to_string(),
            file_sha256: rpt::collect::sha256_file(path).ok(),
            machine: vec![
                ("bearing".into(), bearing_name.clone()),
                (
                    "bearing geometry".into(),
                    format!(
                        "{} elements, ball {:.3} mm, pitch {:.3} mm, contact angle {:.1}°",
                        g.rolling_elements,
                        g.ball_diameter_m * 1e3,
                        g.pitch_diameter_m * 1e3,
                        g.contact_angle_rad.to_degrees()
                    ),
                ),
            ],
            operating_point: vec![
                (
                    "shaft speed".into(),
                    format!(
                        "{:.4} Hz ({:.1} rpm, {})",
                        d.shaft_speed_hz,
                        d.shaft_speed_hz * 60.0,
                        if speed.is_some() {
                            "given on the command line"
                        } else {
                            "from the file"
                        }
                    ),
                ),
                (
                    "windows".into(),
                    format!(
                        "{} samples, hop {} samples",
                        summary.window_samples, summary.hop_samples
                    ),
                ),
            ],
            library: None,
            engine_version: Provenance::engine_version(),
            command_line: super::report::command_line(),
        };
        let record = RecordView {
            overview: sink.overview,
            start_time_s: meta.start_time_s,
            window,
        };
        let html = rpt::bearing_html(&rpt::BearingReport {
            provenance: &provenance,
            record: &record,
            fault: &fault,
            confidence,
            window_count: summary.running.windows,
            no_signal_windows: summary.no_signal_windows,
            bearing: &bearing_name,
            view: &view,
            windows: &sink.rows,
            warnings: &warnings,
        });
        super::report::write(out, &html)?;
    }
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    if args.json {
        let file = path.display().to_string();
        let ctx = documents::BearingDiagnosisContext {
            file: &file,
            meta: &meta,
            bearing: &bearing_name,
            window_s: args.window.window_s,
            warnings: &warnings,
            source_warnings: src.warnings(),
        };
        let doc = documents::bearing_diagnosis(&ctx, &summary, windows)
            .ok_or_else(|| super::Internal("a finished stream without a window".into()))?;
        serde_json::to_writer(&mut out, &doc)?;
        writeln!(out)?;
    } else {
        for w in &warnings {
            eprintln!("warning: {w}");
        }
        writeln!(
            out,
            "{}: {} (confidence {:.2}; {} {} of {} samples; severity {} in window {})",
            path.display(),
            fault,
            confidence,
            summary.running.windows,
            if summary.running.windows == 1 {
                "window"
            } else {
                "windows"
            },
            // A record shorter than the window is diagnosed whole, as one window.
            summary
                .window_samples
                .min(usize::try_from(summary.samples).unwrap_or(usize::MAX)),
            d.severity.level,
            rep.window
        )?;
        if let Some(issue) = &rep.validity {
            writeln!(
                out,
                "  {} ({} of {} windows)",
                issue.describe(),
                summary.no_signal_windows,
                summary.running.windows
            )?;
        }
        for e in d
            .evidence
            .iter()
            .filter(|e| e.present || e.harmonics_found > 0)
        {
            let lines: Vec<String> = e
                .harmonics
                .iter()
                .map(|h| {
                    format!(
                        "{}×{:.1} Hz {:+.1} dB{}",
                        h.order,
                        h.peak_hz,
                        h.db_above_floor,
                        if h.detected && h.nearer_to.is_none() {
                            "*"
                        } else {
                            ""
                        }
                    )
                })
                .collect();
            writeln!(
                out,
                "  {:<5} {:<27} {}",
                e.series.key(),
                e.spectrum,
                lines.join(", ")
            )?;
        }
    }
    Ok(())
}

/// `feeddiag diagnose FILE --library LIB`: match the file's windows against the library.
fn run_library(args: &Args, lib_path: &std::path::Path) -> Result<()> {
    let path = &args.input.file;
    let opts = args.input.read_options();
    let mut src = open_file_source(path, &opts)?;
    let meta = src.meta().clone();
    let req = LibraryRequest {
        library: lib_path,
        speed: &args.speed,
        freq: args.freq,
        force: args.force,
        quantity: args.quantity,
        fs: args.input.fs_hz,
        window: &args.window,
    };
    // Without a speed (given or in the file), the tacholess estimate reads the
    // record's start from a second reader; the diagnosis then streams it from the first.
    let mut read_start = |n: usize| -> Result<Vec<f64>> {
        let mut s = open_file_source(path, &opts)?;
        let mut x = Vec::with_capacity(n);
        while x.len() < n {
            let mut chunk = Vec::new();
            if s.read_chunk(&mut chunk, (n - x.len()).min(READ_CHUNK))? == 0 {
                break;
            }
            x.extend_from_slice(&chunk);
        }
        Ok(x)
    };
    let (
        LibraryDiagnoser {
            mut diag,
            op,
            mut warnings,
            header,
        },
        speed_source,
    ) = library_diagnoser_tacholess(
        &req,
        &meta,
        &path.display().to_string(),
        Some(&mut read_start),
    )?;
    let mut windows: Vec<serde_json::Value> = Vec::new();
    let mut buf = Vec::with_capacity(READ_CHUNK);
    let mut sink = args.report.as_ref().map(|_| ReportSink::new());
    let mut put = |reports: Vec<WindowReport<Estimate>>, sink: &mut Option<ReportSink>| {
        if args.json {
            windows.extend(reports.iter().map(documents::library_window));
        }
        if let Some(s) = sink.as_mut() {
            s.rows.extend(reports.iter().map(WindowRow::library));
        }
    };
    loop {
        buf.clear();
        if src.read_chunk(&mut buf, READ_CHUNK)? == 0 {
            break;
        }
        if let Some(s) = sink.as_mut() {
            s.overview.push(&buf);
        }
        let reports = diag
            .push(&buf)
            .map_err(stream_error)
            .with_context(|| format!("'{}'", path.display()))?;
        put(reports, &mut sink);
    }
    let reports = diag
        .finish()
        .map_err(stream_error)
        .with_context(|| format!("'{}'", path.display()))?;
    put(reports, &mut sink);
    let summary = diag.summary();
    warnings.extend(src.warnings().iter().cloned());
    warnings.extend(summary.notes.iter().cloned());
    let Some((e, basis)) = documents::library_verdict(&summary) else {
        return Err(super::Internal("a finished stream without a window".into()).into());
    };
    // What the order lines warn of (a fundamental beyond the search, an order on a
    // foreign line), once each.
    if let Some(l) = &e.lines {
        for w in &l.warnings {
            let w = format!("'{}': {w}", path.display());
            if !warnings.contains(&w) {
                warnings.push(w);
            }
        }
    }
    if let (Some(out), Some(sink)) = (&args.report, sink) {
        let detail = (basis == "all windows combined")
            .then(|| diag.estimator().detail_combined(diag.independent_windows()))
            .flatten();
        let page = library_report_html(&LibraryReportInputs {
            args,
            lib_path,
            header: &header,
            meta: &meta,
            op: &op,
            summary: &summary,
            verdict: (e, basis),
            detail: detail.as_ref(),
            sink,
            warnings: &warnings,
        })?;
        super::report::write(out, &page)?;
    }
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    if args.json {
        let (file, library) = (path.display().to_string(), lib_path.display().to_string());
        let ctx = documents::LibraryDiagnosisContext {
            file: &file,
            library: &library,
            operating_point: &op,
            sample_rate_hz: meta.sample_rate_hz,
            warnings: &warnings,
        };
        let mut doc = documents::library_diagnosis(&ctx, &summary, windows)
            .ok_or_else(|| super::Internal("a finished stream without a window".into()))?;
        if let Some(o) = doc.as_object_mut() {
            o.insert("speed_source".into(), speed_source.name().into());
            o.insert(
                "speed_estimate".into(),
                match &speed_source {
                    SpeedSource::Estimated(e) => serde_json::to_value(e)?,
                    _ => serde_json::Value::Null,
                },
            );
        }
        serde_json::to_writer(&mut out, &doc)?;
        writeln!(out)?;
    } else {
        let no_signal = summary
            .representative
            .as_ref()
            .and_then(|r| r.validity.as_ref())
            .filter(|_| documents::no_signal_verdict(&summary));
        let what = if let Some(issue) = no_signal {
            format!(
                // `describe` starts "no signal: ..." itself.
                "{} ({} of {} windows)",
                issue.describe(),
                summary.no_signal_windows,
                summary.running.windows
            )
        } else if e.no_match {
            "no good match in the library".to_string()
        } else if e.defect {
            format!(
                "defect: {}, length {:.1} mm [{:.1}, {:.1}], depth {:.4} mm [{:.4}, {:.4}]{}",
                e.shape_phrase(),
                e.length_mm.estimate,
                e.length_mm.low,
                e.length_mm.high,
                e.depth_mm.estimate,
                e.depth_mm.low,
                e.depth_mm.high,
                if e.depth_mm.saturated {
                    " (saturated: at least the low bound)"
                } else {
                    ""
                }
            )
        } else {
            "healthy".to_string()
        };
        writeln!(
            out,
            "{}: {what} (match quality {:.2}; {} windows, {basis})",
            path.display(),
            e.match_quality,
            summary.running.windows
        )?;
        for w in &warnings {
            writeln!(out, "  warning: {w}")?;
        }
    }
    Ok(())
}

/// What the report of a library diagnosis is made of, on the command line's side.
struct LibraryReportInputs<'a> {
    args: &'a Args,
    lib_path: &'a std::path::Path,
    header: &'a feeddiag::library::Header,
    meta: &'a feeddiag::record::RecordMeta,
    op: &'a feeddiag::diagnose::matcher::OperatingPoint,
    summary: &'a feeddiag::diagnose::stream::StreamSummary<Estimate>,
    verdict: (&'a Estimate, &'a str),
    detail: Option<&'a feeddiag::diagnose::matcher::MatchDetail>,
    sink: ReportSink,
    warnings: &'a [String],
}

/// The report page of a library diagnosis: the representative window read again, its
/// library-free diagnosis with the library's support bearing, the provenance.
fn library_report_html(r: &LibraryReportInputs<'_>) -> Result<String> {
    let path = &r.args.input.file;
    let opts = r.args.input.read_options();
    let Some(rep) = r.summary.representative.as_ref() else {
        return Err(super::Internal("a finished stream without a window".into()).into());
    };
    let window = super::report::read_window(
        path,
        &opts,
        r.meta,
        rep.start_sample,
        rep.start_time_s,
        rep.samples,
    )?;
    let shaft_hz = r.op.speed_rad_s / (2.0 * std::f64::consts::PI);
    let fc = &r.header.feature_config;
    let bpfo_hz = fc
        .bearing
        .map_or(f64::NAN, |b| b.fault_frequencies(shaft_hz).bpfo_hz);
    // The library-free view of the same window (a window too short or without a signal
    // has none; the report says so).
    let view = fc.bearing.and_then(|b| {
        let mut c = DiagnosisConfig::new(b);
        c.shaft_speed_hz = Some(shaft_hz);
        rpt::BearingView::of(&window, c).ok()
    });
    let m = &r.header.machine;
    let machine = vec![
        ("machine".into(), m.name.clone()),
        (
            "support bearing (orders of its BPFO)".into(),
            fc.bearing.map_or("none".into(), |g| {
                format!(
                    "{} elements, ball {:.3} mm, pitch {:.3} mm, contact angle {:.1}°",
                    g.rolling_elements,
                    g.ball_diameter_m * 1e3,
                    g.pitch_diameter_m * 1e3,
                    g.contact_angle_rad.to_degrees()
                )
            }),
        ),
    ];
    let op = r.op;
    let operating_point = vec![
        (
            "motor speed".into(),
            format!(
                "{} rad/s ({:.2} rpm, shaft {:.4} Hz)",
                op.speed_rad_s,
                op.speed_rad_s * 60.0 / (2.0 * std::f64::consts::PI),
                shaft_hz
            ),
        ),
        (
            "excitation".into(),
            format!("{} Hz, F0 {} N", op.excitation_hz, op.force_n),
        ),
        ("quantity".into(), op.quantity.name().to_string()),
        (
            "windows".into(),
            format!(
                "{} samples at {} Hz, hop {} samples",
                r.summary.window_samples, r.meta.sample_rate_hz, r.summary.hop_samples
            ),
        ),
    ];
    let lib_name = r.lib_path.display().to_string();
    let provenance = Provenance {
        file: path.display().to_string(),
        file_sha256: rpt::collect::sha256_file(path).ok(),
        machine,
        operating_point,
        library: Some(rpt::LibraryInfo::of(&lib_name, r.lib_path, r.header)),
        engine_version: Provenance::engine_version(),
        command_line: super::report::command_line(),
    };
    let record = RecordView {
        overview: r.sink.overview.clone(),
        start_time_s: r.meta.start_time_s,
        window,
    };
    Ok(rpt::library_html(&rpt::LibraryReport {
        provenance: &provenance,
        record: &record,
        summary: r.summary,
        verdict: r.verdict,
        no_signal: documents::no_signal_verdict(r.summary),
        detail: r.detail,
        operating_point: r.op,
        bpfo_hz,
        orders: fc.orders,
        library_free: view.as_ref(),
        windows: &r.sink.rows,
        warnings: r.warnings,
    }))
}
