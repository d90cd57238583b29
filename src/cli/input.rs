//! Flags shared by every command that reads a recorded file.

use std::path::PathBuf;

use feeddiag::io::ReadOptions;

/// Which file to read and how.
#[derive(Debug, Clone, clap::Args)]
pub struct InputArgs {
    /// The recording (.mat, .wav, .csv, .mcap).
    pub file: PathBuf,
    /// Channel: `DE`, `FE`, `BA` (CWRU), a CSV column header, an MCAP field.
    #[arg(long)]
    pub channel: Option<String>,
    /// Sample rate, Hz, for files that do not carry one (CWRU MAT, CSV without a rate);
    /// for a file that does, it overrides the file's rate, with a warning.
    #[arg(long = "fs", allow_negative_numbers = true, value_parser = positive_hz)]
    pub fs_hz: Option<f64>,
    /// MCAP topic to read.
    #[arg(long)]
    pub topic: Option<String>,
    /// Name of the sample field inside an MCAP message.
    #[arg(long)]
    pub field: Option<String>,
}

/// A sample rate flag: a finite rate > 0 Hz.
pub fn positive_hz(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a number (expected a rate in Hz)"))?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("{v} Hz: expected a finite rate > 0 Hz"))
    }
}

impl InputArgs {
    /// Refuse flags that do not apply to the file's format (`--topic`, `--field`: MCAP
    /// only).
    ///
    /// # Errors
    /// A flag of another format, naming it and the file.
    pub fn check(&self) -> anyhow::Result<()> {
        use feeddiag::io::Format;
        let format = Format::from_extension(&self.file);
        if format.is_some() && format != Some(Format::Mcap) {
            for (flag, v) in [("--topic", &self.topic), ("--field", &self.field)] {
                if let Some(v) = v {
                    anyhow::bail!(
                        "{flag} {v}: applies to MCAP files; '{}' is not one (--channel picks its channel)",
                        self.file.display()
                    );
                }
            }
        }
        Ok(())
    }

    /// The library's read options for these flags.
    pub fn read_options(&self) -> ReadOptions {
        ReadOptions {
            channel: self.channel.clone(),
            sample_rate_hz: self.fs_hz,
            topic: self.topic.clone(),
            field: self.field.clone(),
        }
    }
}
