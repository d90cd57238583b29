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
