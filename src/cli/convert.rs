//! `feeddiag convert IN OUT`: between MCAP, WAV and CSV (and from MAT), every sample bit
//! for bit.
//!
//! The output format follows OUT's extension (`.mcap`, `.wav`, `.csv`); the input is read
//! with the shared input flags (`--channel`, `--fs`, `--topic`, `--field`). Reader
//! warnings go to stderr; `--json` prints one summary document on stdout. The output is
//! written atomically: a failed conversion leaves no file.

use std::path::PathBuf;

use anyhow::Context;

use super::input::InputArgs;
use feeddiag::io::mcap::read_mcap_salvage;
use feeddiag::io::{read_record, write_record, Format};

/// Arguments of `feeddiag convert`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// The input recording and how to read it.
    #[command(flatten)]
    pub input: InputArgs,
    /// The output file; its extension (.mcap, .wav, .csv) picks the format.
    pub output: PathBuf,
    /// Print a JSON summary (samples, rate, channel, warnings) on stdout.
    #[arg(long)]
    pub json: bool,
    /// For a damaged MCAP input, convert the samples before the damage (with a warning)
    /// instead of failing. Without it, damage exits 2.
    #[arg(long)]
    pub salvage: bool,
}

/// Run the conversion.
///
/// # Errors
/// Unreadable input or unwritable output (exit status 2).
pub fn run(args: &Args) -> anyhow::Result<()> {
    args.input.check()?;
    super::paths::refuse_same(&args.output, &args.input.file, "OUT", "IN")?;
    if feeddiag::io::Format::from_extension(&args.output)
        .filter(|f| *f != feeddiag::io::Format::Mat)
        .is_none()
    {
        anyhow::bail!(
            "OUT '{}': expected a .mcap, .wav or .csv file (the extension picks the format)",
            args.output.display()
        );
    }
    if args.salvage
        && feeddiag::io::Format::from_extension(&args.input.file)
            != Some(feeddiag::io::Format::Mcap)
    {
        anyhow::bail!(
            "--salvage: recovers the samples before the damage of an MCAP file; '{}' is not one",
            args.input.file.display()
        );
    }
    let opts = args.input.read_options();
    let is_mcap = Format::from_extension(&args.input.file) == Some(Format::Mcap);
    let record = if args.salvage && is_mcap {
        let (mut record, _damage) = read_mcap_salvage(&args.input.file, &opts)?;
        record.meta.source = args.input.file.display().to_string();
        record.validate()?;
        record
    } else {
        read_record(&args.input.file, &opts)?
    };
    for w in &record.meta.warnings {
        eprintln!("warning: {w}");
    }
    write_record(&args.output, &record)
        .with_context(|| format!("converting '{}'", args.input.file.display()))?;
    if args.json {
        let summary = serde_json::json!({
            "input": args.input.file.display().to_string(),
            "output": args.output.display().to_string(),
            "samples": record.len(),
            "sample_rate_hz": record.meta.sample_rate_hz,
            "channel": record.meta.channel,
            "units": record.meta.units.symbol(),
            "warnings": record.meta.warnings,
        });
        outln!("{summary}")?;
    }
    Ok(())
}
