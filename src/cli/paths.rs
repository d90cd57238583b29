//! Output paths checked against the inputs: no command writes over a file it reads.

use std::path::{Path, PathBuf};

use anyhow::bail;

/// The path as the file system resolves it: canonical if it exists, else its canonical
/// directory joined with its name (an output need not exist yet).
fn resolved(p: &Path) -> PathBuf {
    if let Ok(c) = std::fs::canonicalize(p) {
        return c;
    }
    let dir = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    match (std::fs::canonicalize(dir), p.file_name()) {
        (Ok(d), Some(n)) => d.join(n),
        _ => p.to_path_buf(),
    }
}

/// Whether `a` and `b` name the same file (the same inode where both exist, so a hard or
/// symbolic link counts; else the same resolved path).
pub fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return x.dev() == y.dev() && x.ino() == y.ino();
        }
    }
    resolved(a) == resolved(b)
}

/// Refuse an output `out` (given as `out_flag`) that cannot be written as a file: a
/// directory stands there, or its directory does not exist. Checked before the work, so
/// a long build does not end in a failed rename.
///
/// # Errors
/// Either case, naming the path.
pub fn writable(out: &Path, out_flag: &str) -> anyhow::Result<()> {
    if out.is_dir() {
        bail!(
            "{out_flag} '{}' is a directory: expected the path of a file to write",
            out.display()
        );
    }
    let dir = match out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        bail!(
            "{out_flag} '{}': its directory '{}' does not exist",
            out.display(),
            dir.display()
        );
    }
    Ok(())
}

/// Refuse to write `out` (given as `out_flag`) over the input `input` (`in_flag`), or
/// where it cannot be written ([`writable`]).
///
/// # Errors
/// When both name the same file, or `out` is not writable as a file.
pub fn refuse_same(out: &Path, input: &Path, out_flag: &str, in_flag: &str) -> anyhow::Result<()> {
    writable(out, out_flag)?;
    if same_file(out, input) {
        bail!(
            "{out_flag} '{}' is the input {in_flag} '{}': writing it would destroy what is being read (choose another output)",
            out.display(),
            input.display()
        );
    }
    Ok(())
}
