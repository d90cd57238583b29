//! The build journal: finished cells, appended and synced as they complete, so that a
//! build killed at any moment (SIGKILL included) resumes without redoing or losing them.
//!
//! A journal is a text file beside the output (`LIB.journal`). Every line is a frame
//! `LEN CRC JSON\n`: `LEN` the decimal byte length of `JSON`, `CRC` its CRC-32 as 8 hex
//! digits. The first frame is a [`JournalHeader`] naming the build; every other frame is
//! a [`CellRecord`]. On resume every intact frame is kept: a frame that is cut (the one
//! being written when the process died) or fails its check (a damaged disk block) is
//! dropped and reading goes on at the next line, so the intact frames after it are kept
//! too; the journal is rewritten with the intact frames only (atomically) and appending
//! continues from there. [`Resumed`] says how many frames were dropped.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::format::EntryLine;
use super::shard::Shard;
use super::LibraryError;

/// The `journal` field of every journal header.
pub const JOURNAL_FORMAT: &str = "feeddiag-library-journal";

/// What build a journal belongs to.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JournalHeader {
    /// Always [`JOURNAL_FORMAT`].
    pub journal: String,
    /// CRC-32 of the library header's identity (grid, machine, features, versions).
    pub identity_crc32: String,
    /// The shard being built.
    pub shard: Shard,
}

/// One finished cell: its entries, in grid order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellRecord {
    /// Cell index.
    pub cell: usize,
    /// Its entries.
    pub entries: Vec<EntryLine>,
}

/// What [`Journal::resume`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct Resumed {
    /// The intact cells, in journal order.
    pub cells: Vec<CellRecord>,
    /// Frames dropped: damaged (failing their length or CRC check, or not a cell), or cut
    /// at the end of the file.
    pub dropped_frames: usize,
}

/// An open journal, appending.
#[derive(Debug)]
pub struct Journal {
    path: PathBuf,
    file: File,
}

/// The journal path of output `out`: `out` with `.journal` appended.
pub fn journal_path(out: &Path) -> PathBuf {
    let mut s = out.as_os_str().to_owned();
    s.push(".journal");
    PathBuf::from(s)
}

fn frame(json: &str) -> Vec<u8> {
    let crc = crc32fast::hash(json.as_bytes());
    format!("{} {crc:08x} {json}\n", json.len()).into_bytes()
}

/// The next frame of `bytes` at `at`: its JSON and the offset after it, or `None` if it
/// is cut or fails its check.
fn next_frame(bytes: &[u8], at: usize) -> Option<(&str, usize)> {
    let rest = bytes.get(at..)?;
    let sp = rest.iter().position(|&b| b == b' ')?;
    let len: usize = std::str::from_utf8(&rest[..sp]).ok()?.parse().ok()?;
    let crc_hex = rest.get(sp + 1..sp + 9)?;
    if rest.get(sp + 9) != Some(&b' ') {
        return None;
    }
    let start = sp + 10;
    let json = rest.get(start..start.checked_add(len)?)?;
    if rest.get(start + len) != Some(&b'\n') {
        return None;
    }
    let want = u32::from_str_radix(std::str::from_utf8(crc_hex).ok()?, 16).ok()?;
    if crc32fast::hash(json) != want {
        return None;
    }
    Some((std::str::from_utf8(json).ok()?, at + start + len + 1))
}

impl Journal {
    /// Start a new journal at `path` (replacing any), its header written and synced.
    ///
    /// # Errors
    /// [`LibraryError::Io`].
    pub fn create(path: &Path, header: &JournalHeader) -> Result<Self, LibraryError> {
        let io = |e| LibraryError::io(path, e);
        let mut file = File::create(path).map_err(io)?;
        let json = serde_json::to_string(header).map_err(|e| LibraryError::Internal {
            message: format!("journal header: {e}"),
        })?;
        file.write_all(&frame(&json)).map_err(io)?;
        file.sync_all().map_err(io)?;
        Ok(Journal {
            path: path.to_path_buf(),
            file,
        })
    }

    /// Reopen the journal at `path` for the build `header` names: the intact cells it
    /// holds (every one, those after a damaged frame included) and how many frames were
    /// dropped; the journal is rewritten with the intact frames only, ready to append.
    ///
    /// # Errors
    /// [`LibraryError::Journal`] for a journal of another build or without a readable
    /// header; [`LibraryError::Io`] (a journal larger than a quarter of the memory budget
    /// included).
    pub fn resume(path: &Path, header: &JournalHeader) -> Result<(Self, Resumed), LibraryError> {
        let io = |e| LibraryError::io(path, e);
        let limit = crate::limits::budget().bytes / 4;
        let bytes =
            crate::limits::read_bounded(path, limit, "a library build journal").map_err(io)?;
        let bad = |message: String| LibraryError::Journal {
            path: path.to_path_buf(),
            message,
        };
        let (json, mut at) = next_frame(&bytes, 0)
            .ok_or_else(|| bad("no intact header frame: remove it and build again".into()))?;
        let found: JournalHeader = serde_json::from_str(json)
            .map_err(|e| bad(format!("header: {e}: remove it and build again")))?;
        if &found != header {
            return Err(bad(format!(
                "it belongs to another build (shard {} of build {}, this is shard {} of build {}): \
                 the grid, machine, features or engine version changed; remove it to start afresh",
                found.shard, found.identity_crc32, header.shard, header.identity_crc32
            )));
        }
        let mut kept: Vec<u8> = bytes[..at].to_vec();
        let mut cells = Vec::new();
        let mut dropped_frames = 0;
        while at < bytes.len() {
            let parsed = next_frame(&bytes, at).and_then(|(json, next)| {
                Some((serde_json::from_str::<CellRecord>(json).ok()?, next))
            });
            match parsed {
                Some((cell, next)) => {
                    kept.extend_from_slice(&bytes[at..next]);
                    cells.push(cell);
                    at = next;
                }
                None => {
                    // A damaged or cut frame: skip to the next line (a frame is one line).
                    dropped_frames += 1;
                    at = match bytes[at..].iter().position(|&b| b == b'\n') {
                        Some(i) => at + i + 1,
                        None => bytes.len(),
                    };
                }
            }
        }
        if kept.len() != bytes.len() {
            crate::atomic::write_atomic(path, |w| w.write_all(&kept))
                .map_err(|e| LibraryError::io(path, e.source))?;
        }
        let file = OpenOptions::new().append(true).open(path).map_err(io)?;
        Ok((
            Journal {
                path: path.to_path_buf(),
                file,
            },
            Resumed {
                cells,
                dropped_frames,
            },
        ))
    }

    /// Append a finished cell and sync it to disk.
    ///
    /// # Errors
    /// [`LibraryError::Io`].
    pub fn append(&mut self, cell: &CellRecord) -> Result<(), LibraryError> {
        let json = serde_json::to_string(cell).map_err(|e| LibraryError::Internal {
            message: format!("journal cell {}: {e}", cell.cell),
        })?;
        let io = |e| LibraryError::io(&self.path, e);
        self.file.write_all(&frame(&json)).map_err(io)?;
        self.file.sync_data().map_err(io)
    }

    /// The journal's path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_check_themselves() {
        let f = frame("{\"a\":1}");
        assert_eq!(next_frame(&f, 0), Some(("{\"a\":1}", f.len())));
        for cut in 0..f.len() {
            assert_eq!(next_frame(&f[..cut], 0), None, "cut at {cut}");
        }
        let mut g = f.clone();
        g[f.len() - 3] = b'2';
        assert_eq!(next_frame(&g, 0), None);
    }

    #[test]
    fn resume_cuts_a_torn_frame() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("lib.journal");
        let h = JournalHeader {
            journal: JOURNAL_FORMAT.into(),
            identity_crc32: "01234567".into(),
            shard: Shard::WHOLE,
        };
        let mut j = Journal::create(&p, &h).unwrap();
        let c = CellRecord {
            cell: 3,
            entries: vec![],
        };
        j.append(&c).unwrap();
        drop(j);
        let good = std::fs::metadata(&p).unwrap().len();
        let mut f = OpenOptions::new().append(true).open(&p).unwrap();
        f.write_all(b"40 deadbeef {\"cell\":4,").unwrap();
        drop(f);
        let (mut j, r) = Journal::resume(&p, &h).unwrap();
        assert_eq!(r.cells, vec![c.clone()]);
        assert_eq!(r.dropped_frames, 1);
        assert_eq!(std::fs::metadata(&p).unwrap().len(), good);
        j.append(&c).unwrap();
        let (_, r) = Journal::resume(&p, &h).unwrap();
        assert_eq!(r.cells.len(), 2);
        assert_eq!(r.dropped_frames, 0);
        let other = JournalHeader {
            shard: Shard { index: 1, count: 2 },
            ..h
        };
        assert!(Journal::resume(&p, &other).is_err());
    }

    #[test]
    fn resume_keeps_the_frames_after_a_damaged_one() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("lib.journal");
        let h = JournalHeader {
            journal: JOURNAL_FORMAT.into(),
            identity_crc32: "89abcdef".into(),
            shard: Shard::WHOLE,
        };
        let mut j = Journal::create(&p, &h).unwrap();
        for cell in 0..6 {
            j.append(&CellRecord {
                cell,
                entries: vec![],
            })
            .unwrap();
        }
        drop(j);
        // Damage the third cell's frame (one flipped byte inside its JSON).
        let mut bytes = std::fs::read(&p).unwrap();
        let third = bytes.windows(9).position(|w| w == b"\"cell\":2,").unwrap();
        bytes[third + 8] = b'7';
        std::fs::write(&p, &bytes).unwrap();
        let (mut j, r) = Journal::resume(&p, &h).unwrap();
        let got: Vec<usize> = r.cells.iter().map(|c| c.cell).collect();
        assert_eq!(got, [0, 1, 3, 4, 5]);
        assert_eq!(r.dropped_frames, 1);
        // The journal now holds only intact frames, and appends after them.
        j.append(&CellRecord {
            cell: 2,
            entries: vec![],
        })
        .unwrap();
        let (_, r) = Journal::resume(&p, &h).unwrap();
        assert_eq!(r.cells.len(), 6);
        assert_eq!(r.dropped_frames, 0);
    }
}
