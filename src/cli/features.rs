//! `feeddiag features FILE`: every feature of a recorded or simulated file.

use anyhow::{Context, Result};

use super::bearings::{BearingArgs, SpeedArgs};
use super::input::InputArgs;
use feeddiag::documents;
use feeddiag::features::{BandChoice, FeatureConfig, FeatureError};
use feeddiag::io::open_file_source;
use feeddiag::signal::SignalError;

/// Features of one file: time features in the record's units, the kurtogram band, and
/// with a bearing and a shaft speed the envelope metrics at its fault frequencies.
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
    /// Cepstral pre-whitening before the envelope analysis (envelope metrics become
    /// dimensionless).
    #[arg(long)]
    pub prewhiten: bool,
    /// Demodulation band: `kurtogram` (default), `full`, or `LOW:HIGH` in Hz.
    #[arg(long, default_value = "kurtogram")]
    pub band: String,
    /// Harmonics of each fault frequency, 1 to 10 [default: 3] (with a bearing).
    #[arg(long)]
    pub harmonics: Option<u32>,
    /// With --json: add the spectra (amplitude spectrum, Welch PSD with 4096-sample
    /// segments, STFT spectral kurtosis with 256-sample frames, envelope spectrum) as
    /// arrays over their bins.
    #[arg(long, requires = "json")]
    pub spectra: bool,
    /// Print one JSON document.
    #[arg(long)]
    pub json: bool,
    /// Analyse windows of this length, s, and report the spectral features' means over
    /// them [default: the record whole up to 524288 samples, else windows of 262144
    /// samples]; the time features are always the whole record's.
    #[arg(long = "window", value_name = "S", allow_negative_numbers = true)]
    pub window_s: Option<f64>,
    /// Hop between windows, s [default: half the window] (with --window).
    #[arg(
        long = "hop",
        value_name = "S",
        requires = "window_s",
        allow_negative_numbers = true
    )]
    pub hop_s: Option<f64>,
}

/// Parse `--band`.
pub(crate) fn parse_band(s: &str) -> Result<BandChoice> {
    match s {
        "kurtogram" => Ok(BandChoice::Kurtogram),
        "full" => Ok(BandChoice::Full),
        _ => {
            let parsed = s.split_once(':').and_then(|(a, b)| {
                Some((a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?))
            });
            match parsed {
                Some((low_hz, high_hz)) => Ok(BandChoice::Fixed { low_hz, high_hz }),
                None => anyhow::bail!("--band '{s}' (expected kurtogram, full, or LOW:HIGH in Hz)"),
            }
        }
    }
}

/// Map a feature error to the CLI's exit classes: an FFT failure is ours (exit 3).
pub(crate) fn classify(e: FeatureError) -> anyhow::Error {
    match e {
        FeatureError::Signal(SignalError::Fft { message }) => {
            super::Internal(format!("FFT: {message}")).into()
        }
        other => other.into(),
    }
}

/// Run `feeddiag features`.
///
/// # Errors
/// Bad flags or an unreadable or unfit file (exit 2); an internal failure (exit 3).
pub fn run(args: &Args) -> Result<()> {
    use feeddiag::features::source::{features_of_source, SourceError, SourceOptions};
    let bearing = args.bearing.resolve()?;
    let speed = args.speed.shaft_hz()?;
    let band = parse_band(&args.band)?;
    let path = &args.input.file;
    args.input.check()?;
    if bearing.is_none() {
        // Without a bearing there are no fault frequencies to measure.
        if let Some(h) = args.harmonics {
            anyhow::bail!("--harmonics {h}: the harmonics are of a bearing's fault frequencies (give --bearing NAME)");
        }
        if let Some(flag) = [("--rpm", args.speed.rpm), ("--speed", args.speed.speed)]
            .into_iter()
            .find_map(|(f, v)| v.map(|v| format!("{f} {v}")))
        {
            anyhow::bail!("{flag}: the shaft speed places a bearing's fault frequencies (give --bearing NAME)");
        }
    }
    let ctx = || format!("'{}'", path.display());
    let opts = args.input.read_options();
    let src = open_file_source(path, &opts)?;
    let meta = src.meta().clone();
    if bearing.is_some() && speed.or(meta.shaft_speed_hz).is_none() {
        anyhow::bail!(
            "'{}': the file carries no shaft speed (expected --rpm R or --speed W with --bearing){}",
            path.display(),
            super::common::speed_notes(src.warnings())
        );
    }
    let window = match args.window_s {
        None => None,
        Some(w) => {
            let hop = args.hop_s.unwrap_or(w / 2.0);
            for (flag, v) in [("--window", w), ("--hop", hop)] {
                if !(v.is_finite() && v > 0.0) {
                    anyhow::bail!("{flag} {v}: expected a finite length > 0 s");
                }
            }
            let fs = meta.sample_rate_hz;
            let n = (w * fs).round();
            feeddiag::limits::budget()
                .check(
                    format!("--window {w} s ({n:e} samples at {fs} Hz): its feature plans"),
                    n * feeddiag::limits::FEATURE_PLAN_BYTES_PER_SAMPLE,
                )
                .map_err(anyhow::Error::from)
                .with_context(ctx)?;
            let samples = |s: f64| (s * fs).round().min(usize::MAX as f64) as usize;
            Some((samples(w), samples(hop).max(1)))
        }
    };
    let config = FeatureConfig {
        bearing: bearing.as_ref().map(|b| b.1),
        shaft_speed_hz: speed,
        harmonics: args.harmonics.unwrap_or(3),
        band,
        prewhiten: args.prewhiten,
        ..FeatureConfig::default()
    };
    let source_opts = SourceOptions {
        config,
        window,
        spectra: args.spectra,
    };
    let mut open = || open_file_source(path, &opts);
    let mut sf = features_of_source(Some(src), &mut open, &source_opts)
        .map_err(|e| match e {
            SourceError::Features(f) => classify(f),
            SourceError::Read(r) => r.into(),
            other => other.into(),
        })
        .with_context(ctx)?;
    if bearing.is_some() {
        if let Some(w) = feeddiag::diagnose::session::speed_override_warning(speed, &meta) {
            sf.meta.warnings.push(w);
        }
    }

    use std::io::Write;
    let mut out = std::io::stdout().lock();
    if !args.json {
        for w in &sf.meta.warnings {
            eprintln!("warning: {w}");
        }
        for (name, value, unit) in sf.features.iter() {
            match value {
                // Six significant digits whatever the scale (a displacement in metres is
                // 1e-7: fixed point would print 0.000000).
                Some(v) if v != 0.0 && !(1e-3..1e6).contains(&v.abs()) => {
                    writeln!(out, "{name:<24} {v:>14.5e} {unit}")?
                }
                Some(v) => writeln!(out, "{name:<24} {v:>14.6} {unit}")?,
                None => writeln!(out, "{name:<24} {:>14} {unit}", "-")?,
            }
        }
        if let Some(w) = &sf.windows {
            eprintln!(
                "note: {} windows of {} samples every {}: the spectral features are their means, the time features the whole record's",
                w.windows, w.window_samples, w.hop_samples
            );
        }
        return Ok(());
    }
    let file = path.display().to_string();
    let ctx = documents::FeaturesContext {
        file: &file,
        bearing: bearing.as_ref().map(|b| b.0.as_str()),
        spectra: args.spectra,
    };
    let doc = documents::source_features(&ctx, &sf)?;
    serde_json::to_writer(&mut out, &doc)?;
    writeln!(out)?;
    Ok(())
}
