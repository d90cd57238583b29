//! `--report FILE.html` of `diagnose` and `eval`: what the command line adds to the
//! engine's report ([`feeddiag::report`]): the representative window read again from
//! the file, the provenance (the command line as typed), the checks of the output path,
//! and writing the page atomically.

use std::path::Path;

use anyhow::{bail, Context, Result};

use super::stream::READ_CHUNK;
use feeddiag::atomic::write_atomic;
use feeddiag::io::{open_file_source, ReadOptions};
use feeddiag::record::{Record, RecordMeta};

/// Refuse a `--report` path that is not `.html`/`.htm` or that names an input.
///
/// # Errors
/// A wrong extension; the same file as an input.
pub(crate) fn check_path(report: &Path, inputs: &[(&Path, &str)]) -> Result<()> {
    let ext = report
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("html" | "htm")) {
        bail!(
            "--report '{}': expected an .html file (the report is one HTML page)",
            report.display()
        );
    }
    super::paths::writable(report, "--report")?;
    for (input, flag) in inputs {
        super::paths::refuse_same(report, input, "--report", flag)?;
    }
    Ok(())
}

/// The command line as typed, each argument quoted when the shell would need it.
pub(crate) fn command_line() -> String {
    std::env::args()
        .enumerate()
        .map(|(i, a)| {
            let a = if i == 0 {
                Path::new(&a)
                    .file_name()
                    .map_or(a.clone(), |n| n.to_string_lossy().into_owned())
            } else {
                a
            };
            if !a.is_empty()
                && a.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c))
            {
                a
            } else {
                format!("'{}'", a.replace('\'', r"'\''"))
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// The `len` samples from `start` of the file, read again, as a record with `meta`
/// (its start time that of the window).
///
/// # Errors
/// The file cannot be read again.
pub(crate) fn read_window(
    path: &Path,
    opts: &ReadOptions,
    meta: &RecordMeta,
    start: u64,
    start_time_s: f64,
    len: usize,
) -> Result<Record> {
    let mut again = open_file_source(path, opts)?;
    let mut x = Vec::with_capacity(len);
    let mut skip = start;
    let mut buf = Vec::new();
    while x.len() < len {
        buf.clear();
        if again.read_chunk(&mut buf, READ_CHUNK)? == 0 {
            break;
        }
        let k = usize::try_from(skip).unwrap_or(usize::MAX).min(buf.len());
        skip -= k as u64;
        let need = len - x.len();
        x.extend(buf[k..].iter().take(need));
    }
    let mut wmeta = meta.clone();
    wmeta.start_time_s = start_time_s;
    Ok(Record::new(x, wmeta))
}

/// Write the page atomically.
///
/// # Errors
/// The file cannot be written.
pub(crate) fn write(path: &Path, html: &str) -> Result<()> {
    write_atomic(path, |w| w.write_all(html.as_bytes()))
        .with_context(|| format!("--report '{}'", path.display()))?;
    Ok(())
}
