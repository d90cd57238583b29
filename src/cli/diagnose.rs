//! `feeddiag diagnose FILE --bearing NAME`: which fault, if any, a recording shows.
//!
//! Without a signature library this is the envelope-analysis diagnosis of
//! [`crate::diagnose::bearing`]. The argument struct is meant to grow (a `--library LIB`
//! flag for library matching sits beside `--bearing`).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use serde_json::json;

use super::bearings::{BearingArgs, SpeedArgs};
use super::features::classify;
use super::input::InputArgs;
use crate::atomic::write_atomic;
use crate::diagnose::bearing::{BearingDiagnoser, DiagnosisConfig};
use crate::diagnose::plot::envelope_svg;
use crate::io::read_record;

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
}

/// Run `feeddiag diagnose`.
///
/// # Errors
/// Bad flags or an unreadable or unfit file (exit 2); an internal failure (exit 3).
pub fn run(args: &Args) -> Result<()> {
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
    let record = read_record(path, &args.input.read_options())?;
    if speed.or(record.meta.shaft_speed_hz).is_none() {
        bail!(
            "'{}': the file carries no shaft speed (expected --rpm R or --speed W)",
            path.display()
        );
    }
    let mut config = DiagnosisConfig::new(geometry);
    config.shaft_speed_hz = speed;
    let harmonics = config.harmonics;
    let ctx = || format!("'{}'", path.display());
    let mut diagnoser = BearingDiagnoser::new(config, record.meta.sample_rate_hz, record.len())
        .map_err(classify)
        .with_context(ctx)?;
    let d = diagnoser
        .diagnose(&record)
        .map_err(classify)
        .with_context(ctx)?;

    if let Some(plot) = &args.plot {
        let spectrum = d
            .evidence
            .first()
            .map_or("prewhitened_full_band", |e| e.spectrum);
        let title = format!(
            "{} — {} ({}), {}: {}",
            path.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            record.meta.channel,
            bearing_name,
            spectrum.replace('_', " "),
            d.fault.as_str()
        );
        let svg = envelope_svg(
            diagnoser.analysis(spectrum),
            &d.fault_frequencies,
            harmonics,
            &title,
        )
        .map_err(|e| super::Internal(e.to_string()))?;
        write_atomic(plot, |w| w.write_all(svg.as_bytes()))?;
    }

    use std::io::Write;
    let mut out = std::io::stdout().lock();
    if args.json {
        let doc = json!({
            "file": path.display().to_string(),
            "channel": record.meta.channel,
            "bearing": bearing_name,
            "fault": d.fault,
            "confidence": d.confidence,
            "severity": d.severity,
            "evidence": d.evidence,
            "shaft_speed_hz": d.shaft_speed_hz,
            "fault_frequencies_hz": d.fault_frequencies,
            "kurtosis": d.time.kurtosis,
            "rms": d.time.rms,
            "method": d.method,
            "warnings": record.meta.warnings,
        });
        serde_json::to_writer(&mut out, &doc)?;
        writeln!(out)?;
    } else {
        writeln!(
            out,
            "{}: {} (confidence {:.2}, severity {})",
            path.display(),
            d.fault.as_str(),
            d.confidence,
            d.severity.level
        )?;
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
