//! Shards joined into one library: the same bytes as a build of the whole grid.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::format::{self, EntryLine, Header};
use super::LibraryError;

/// What a merge did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MergeReport {
    /// The library written.
    pub output: PathBuf,
    /// The files merged.
    pub inputs: Vec<PathBuf>,
    /// Entries written.
    pub entries: usize,
}

/// The first header field in which `a` and `b` differ.
fn difference(a: &Header, b: &Header) -> Option<&'static str> {
    let (a, b) = (a.identity(), b.identity());
    if a.format_version != b.format_version {
        return Some("format_version");
    }
    if a.engine_version != b.engine_version {
        return Some("engine_version");
    }
    if a.machine != b.machine {
        return Some("machine");
    }
    if a.grid != b.grid {
        return Some("grid");
    }
    if a.features != b.features || a.feature_config != b.feature_config {
        return Some("features");
    }
    (a != b).then_some("header")
}

/// Merge library files (shards, usually) into `out`. They must come from the same grid,
/// machine, feature set and versions, and together hold every grid point exactly once.
///
/// # Errors
/// [`LibraryError::Merge`] naming the files and the problem; any error reading them.
pub fn merge_files(inputs: &[PathBuf], out: &Path) -> Result<MergeReport, LibraryError> {
    let Some(first_path) = inputs.first() else {
        return Err(LibraryError::Merge {
            message: "no input files".into(),
        });
    };
    let mut first: Option<Header> = None;
    let mut all: Vec<(EntryLine, usize)> = Vec::new();
    for (k, path) in inputs.iter().enumerate() {
        let (header, lines, _) = format::read_file(path)?;
        match &first {
            None => first = Some(header),
            Some(h) => {
                if let Some(field) = difference(h, &header) {
                    return Err(LibraryError::Merge {
                        message: format!(
                            "'{}' and '{}' come from different builds: their {field} differ",
                            first_path.display(),
                            path.display()
                        ),
                    });
                }
            }
        }
        all.extend(lines.into_iter().map(|l| (l, k)));
    }
    let Some(header) = first else {
        return Err(LibraryError::Merge {
            message: "no input files".into(),
        });
    };
    all.sort_by_key(|(l, _)| l.index);
    for w in all.windows(2) {
        if w[0].0.index == w[1].0.index {
            return Err(LibraryError::Merge {
                message: format!(
                    "grid point {} is in both '{}' and '{}': the inputs overlap",
                    w[0].0.index,
                    inputs[w[0].1].display(),
                    inputs[w[1].1].display()
                ),
            });
        }
    }
    if all.len() != header.grid_points {
        let missing = (0..header.grid_points)
            .zip(
                all.iter()
                    .map(|(l, _)| l.index)
                    .chain(std::iter::repeat(usize::MAX)),
            )
            .find(|(want, got)| want != got)
            .map_or(0, |(want, _)| want);
        return Err(LibraryError::Merge {
            message: format!(
                "incomplete: the inputs hold {} of the grid's {} points (point {missing} is \
                 missing: is a shard left out?)",
                all.len(),
                header.grid_points
            ),
        });
    }
    let lines: Vec<EntryLine> = all.into_iter().map(|(l, _)| l).collect();
    let whole = Header {
        shard: None,
        ..header.identity()
    };
    format::write(out, &whole, &lines)?;
    Ok(MergeReport {
        output: out.to_path_buf(),
        inputs: inputs.to_vec(),
        entries: lines.len(),
    })
}
