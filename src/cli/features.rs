//! `feeddiag features FILE`: every feature of a recorded or simulated file.

use anyhow::{Context, Result};

use super::bearings::{BearingArgs, SpeedArgs};
use super::input::InputArgs;
use feeddiag::documents;
use feeddiag::features::{BandChoice, FeatureConfig, FeatureError, FeatureExtractor};
use feeddiag::io::read_record;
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
    /// Harmonics of each fault frequency, 1 to 10.
    #[arg(long, default_value_t = 3)]
    pub harmonics: u32,
    /// With --json: add the spectra (amplitude spectrum, Welch PSD with 4096-sample
    /// segments, STFT spectral kurtosis with 256-sample frames, envelope spectrum) as
    /// arrays over their bins.
    #[arg(long, requires = "json")]
    pub spectra: bool,
    /// Print one JSON document.
    #[arg(long)]
    pub json: bool,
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
    let bearing = args.bearing.resolve()?;
    let speed = args.speed.shaft_hz()?;
    let band = parse_band(&args.band)?;
    let path = &args.input.file;
    let record = read_record(path, &args.input.read_options())?;
    if bearing.is_some() && speed.or(record.meta.shaft_speed_hz).is_none() {
        anyhow::bail!(
            "'{}': the file carries no shaft speed (expected --rpm R or --speed W with --bearing)",
            path.display()
        );
    }
    let config = FeatureConfig {
        bearing: bearing.as_ref().map(|b| b.1),
        shaft_speed_hz: speed,
        harmonics: args.harmonics,
        band,
        prewhiten: args.prewhiten,
        ..FeatureConfig::default()
    };
    let mut ex = FeatureExtractor::for_record(config, &record)
        .map_err(classify)
        .with_context(|| format!("'{}'", path.display()))?;
    let features = ex
        .extract(&record)
        .map_err(classify)
        .with_context(|| format!("'{}'", path.display()))?;
    let a = ex.last_analysis();

    use std::io::Write;
    let mut out = std::io::stdout().lock();
    if !args.json {
        for (name, value, unit) in features.iter() {
            match value {
                Some(v) => writeln!(out, "{name:<24} {v:>14.6} {unit}")?,
                None => writeln!(out, "{name:<24} {:>14} {unit}", "-")?,
            }
        }
        return Ok(());
    }
    let file = path.display().to_string();
    let ctx = documents::FeaturesContext {
        file: &file,
        bearing: bearing.as_ref().map(|b| b.0.as_str()),
        spectra: args.spectra,
    };
    let doc = documents::features(&ctx, &record, &features, a)?;
    serde_json::to_writer(&mut out, &doc)?;
    writeln!(out)?;
    Ok(())
}
