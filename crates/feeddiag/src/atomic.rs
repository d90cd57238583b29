//! Atomic output: write to a temporary file beside the target, then rename into place.
//!
//! A failed or interrupted run never leaves a half-written output behind: a failure
//! removes the temporary file, and every temporary file being written is registered so
//! that a program's signal handler can remove them all ([`remove_temporaries`]) before
//! it exits on SIGINT or SIGTERM (the binary does).

use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

/// Temporary files being written (created, not yet renamed or removed).
static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());
/// Set by [`remove_temporaries`]: no new temporary file is created after it.
static TERMINATING: AtomicBool = AtomicBool::new(false);

fn live() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    LIVE.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Remove every temporary file of a [`write_atomic`] in progress, and refuse new ones:
/// for a signal handler about to end the process. Returns how many were removed.
pub fn remove_temporaries() -> usize {
    TERMINATING.store(true, Ordering::SeqCst);
    let mut files = live();
    let n = files.iter().filter(|p| fs::remove_file(p).is_ok()).count();
    files.clear();
    n
}

/// Create `tmp` and register it, unless the process is terminating.
fn create_registered(tmp: &Path) -> io::Result<File> {
    let mut files = live();
    if TERMINATING.load(Ordering::SeqCst) {
        return Err(io::Error::new(
            io::ErrorKind::Interrupted,
            "interrupted: not starting a new output file",
        ));
    }
    let f = File::create(tmp)?;
    files.push(tmp.to_path_buf());
    Ok(f)
}

/// Rename the registered `tmp` to `path` (or remove it when `keep` is false) and forget it.
fn finish_registered(tmp: &Path, path: &Path, keep: bool) -> io::Result<()> {
    let mut files = live();
    files.retain(|p| p != tmp);
    if keep && !TERMINATING.load(Ordering::SeqCst) {
        // A rename that fails (the target a directory, another file system) leaves
        // nothing behind either.
        fs::rename(tmp, path).inspect_err(|_| {
            let _ = fs::remove_file(tmp);
        })
    } else {
        let _ = fs::remove_file(tmp);
        if keep {
            Err(io::Error::new(io::ErrorKind::Interrupted, "interrupted"))
        } else {
            Ok(())
        }
    }
}

/// Failure to write an output file.
#[derive(Debug, thiserror::Error)]
#[error("cannot write '{path}': {source}")]
pub struct WriteError {
    /// The output path.
    pub path: PathBuf,
    /// The underlying error.
    #[source]
    pub source: io::Error,
}

/// Write `path` atomically: `fill` writes into a buffered temporary file in the same
/// directory, which is flushed, synced and renamed over `path` only if `fill` succeeds.
///
/// # Errors
/// Any I/O error, with the path; the temporary file is removed.
pub fn write_atomic<F>(path: &Path, fill: F) -> Result<(), WriteError>
where
    F: FnOnce(&mut dyn Write) -> io::Result<()>,
{
    let tmp = temp_path(path);
    let wrap = |source| WriteError {
        path: path.to_path_buf(),
        source,
    };
    let file = create_registered(&tmp).map_err(wrap)?;
    let result = (|| {
        let mut w = BufWriter::new(file);
        fill(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()
    })();
    match result {
        Ok(()) => finish_registered(&tmp, path, true).map_err(wrap),
        Err(e) => {
            let _ = finish_registered(&tmp, path, false);
            Err(wrap(e))
        }
    }
}

/// The temporary name used for `path`: `.<name>.tmp-<pid>` in the same directory.
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".to_string());
    let tmp_name = format!(".{name}.tmp-{}", std::process::id());
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir.join(tmp_name),
        _ => PathBuf::from(tmp_name),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_fill_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("x.csv");
        let r = write_atomic(&out, |w| {
            w.write_all(b"partial")?;
            Err(io::Error::other("boom"))
        });
        assert!(r.is_err());
        assert!(!out.exists());
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);
        write_atomic(&out, |w| w.write_all(b"ok")).unwrap();
        assert_eq!(fs::read(&out).unwrap(), b"ok");
    }

    /// A target the rename cannot replace (a directory) fails naming it, and leaves
    /// no temporary file.
    #[test]
    fn failed_rename_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("d.html");
        fs::create_dir(&out).unwrap();
        let e = write_atomic(&out, |w| w.write_all(b"x")).unwrap_err();
        assert!(e.to_string().contains("d.html"), "{e}");
        let names: Vec<_> = fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, [std::ffi::OsString::from("d.html")]);
    }
}
