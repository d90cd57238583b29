//! The optional MCAP archive of one sensor (`service.archive_dir`): the blocks it received
//! (on `/vibration/<sensor>`, one message per block, at the block's own time, so gaps stay
//! visible) and the windows diagnosed (on `/diagnosis`, the window documents), in files
//! `<archive_dir>/<sensor>/<sensor>-<UTC time of the first block>-<n>.mcap`, rotated when a
//! file reaches `service.archive_max_bytes` (checked as the writer's zstd chunks of about
//! 1 MiB of JSON reach the disk, so a file ends at the first chunk past the size).
//!
//! Each file is written as `.<name>.tmp-<pid>` beside its final name and renamed into place
//! when it is closed (rotation, shutdown): a file under its final name is always complete.
//! After a crash the temporary file holds the chunks written so far (`feeddiag convert
//! --salvage` recovers their samples). A write failure (disk full, ...) stops the sensor's
//! archive with a warning; it never stops the diagnosis.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use anyhow::{Context, Result};
use serde_json::{json, Value};

use feeddiag::atomic::temp_path;
use feeddiag::documents::DIAGNOSIS_SCHEMA_NAME;
use feeddiag::io::mcap_write::{McapWriter, VibrationChannel};
use feeddiag::record::RecordMeta;

/// A writer that counts what it passes on.
struct Counting {
    inner: BufWriter<File>,
    written: Arc<AtomicU64>,
}

impl Write for Counting {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.written.fetch_add(n as u64, Ordering::Relaxed);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

struct OpenFile {
    writer: McapWriter<Counting>,
    written: Arc<AtomicU64>,
    tmp: PathBuf,
    path: PathBuf,
    vibration: VibrationChannel,
    diagnosis: u16,
}

/// One sensor's archive.
pub struct Archive {
    dir: PathBuf,
    name: String,
    max_bytes: u64,
    open: Option<OpenFile>,
    files: u64,
    failed: bool,
}

/// `YYYYmmddTHHMMSS.mmmZ` of `t_ns` since the epoch (proleptic Gregorian, UTC).
fn utc_stamp(t_ns: i128) -> String {
    let ms = t_ns.div_euclid(1_000_000);
    let (secs, milli) = (ms.div_euclid(1000), ms.rem_euclid(1000));
    let (days, sod) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Howard Hinnant's civil_from_days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i128::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}.{milli:03}Z",
        sod / 3600,
        sod % 3600 / 60,
        sod % 60
    )
}

impl Archive {
    /// The archive of sensor `name` under `dir/<name>/` (created).
    ///
    /// # Errors
    /// The directory cannot be created.
    pub fn new(dir: &Path, name: &str, max_bytes: u64) -> Result<Self> {
        let dir = dir.join(name);
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("service.archive_dir: cannot create '{}'", dir.display()))?;
        Ok(Archive {
            dir,
            name: name.to_string(),
            max_bytes,
            open: None,
            files: 0,
            failed: false,
        })
    }

    fn start(&mut self, meta: &RecordMeta, t_ns: i128) -> Result<&mut OpenFile> {
        let stamp = utc_stamp(t_ns);
        let mut n = self.files;
        let path = loop {
            let p = self.dir.join(format!("{}-{stamp}-{n:04}.mcap", self.name));
            if !p.exists() {
                break p;
            }
            n += 1;
        };
        self.files = n + 1;
        let tmp = temp_path(&path);
        let file = File::create(&tmp).with_context(|| format!("'{}'", tmp.display()))?;
        let written = Arc::new(AtomicU64::new(0));
        let sink = Counting {
            inner: BufWriter::new(file),
            written: Arc::clone(&written),
        };
        let mut writer = McapWriter::new(sink)?;
        let vibration = writer.add_vibration_channel(meta)?;
        let mut md = BTreeMap::new();
        md.insert("sensor".to_string(), self.name.clone());
        let diagnosis = writer.add_json_channel(
            "/diagnosis",
            DIAGNOSIS_SCHEMA_NAME,
            &json!({"type": "object"}),
            &md,
        )?;
        Ok(self.open.insert(OpenFile {
            writer,
            written,
            tmp,
            path,
            vibration,
            diagnosis,
        }))
    }

    /// Close the current file and rename it into place.
    ///
    /// # Errors
    /// I/O errors finishing, syncing or renaming it.
    pub fn close(&mut self) -> Result<Option<PathBuf>> {
        let Some(f) = self.open.take() else {
            return Ok(None);
        };
        let result = (|| -> Result<()> {
            let sink = f.writer.finish()?;
            let file = sink.inner.into_inner().map_err(|e| e.into_error())?;
            file.sync_all()?;
            std::fs::rename(&f.tmp, &f.path)?;
            Ok(())
        })();
        match result {
            Ok(()) => Ok(Some(f.path)),
            Err(e) => {
                let _ = std::fs::remove_file(&f.tmp);
                Err(e.context(format!("archive '{}'", f.path.display())))
            }
        }
    }

    fn guard(&mut self, r: Result<()>) -> Option<String> {
        match r {
            Ok(()) => None,
            Err(e) => {
                self.failed = true;
                self.open = None;
                Some(format!("archive stopped: {e:#}"))
            }
        }
    }

    /// Archive a block of `samples` whose first sample is number `index` of the stream
    /// and lies at `t_ns`. Returns a warning if the archive failed (it is then stopped).
    pub fn block(
        &mut self,
        meta: &RecordMeta,
        t_ns: i128,
        index: u64,
        samples: &[f64],
    ) -> Option<String> {
        if self.failed {
            return None;
        }
        let r = (|| -> Result<()> {
            let full = self
                .open
                .as_ref()
                .is_some_and(|f| f.written.load(Ordering::Relaxed) >= self.max_bytes);
            if full {
                self.close()?;
            }
            let f = match self.open.as_mut() {
                Some(f) => f,
                None => self.start(meta, t_ns)?,
            };
            let t = u64::try_from(t_ns.max(0)).unwrap_or(u64::MAX);
            let msg = json!({
                "timestamp": {"sec": t / 1_000_000_000, "nsec": t % 1_000_000_000},
                "first_sample_index": index,
                "sample_rate_hz": meta.sample_rate_hz,
                "units": meta.units.symbol(),
                "samples": samples,
            });
            f.writer.write_json(f.vibration.id, t, &msg)?;
            Ok(())
        })();
        self.guard(r)
    }

    /// Archive a window document at the time of its first sample.
    pub fn window(&mut self, t_s: f64, doc: &Value) -> Option<String> {
        if self.failed {
            return None;
        }
        let r = (|| -> Result<()> {
            if let Some(f) = self.open.as_mut() {
                let t = (t_s * 1e9).round().max(0.0) as u64;
                f.writer.write_json(f.diagnosis, t, doc)?;
            }
            Ok(())
        })();
        self.guard(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps() {
        assert_eq!(utc_stamp(0), "19700101T000000.000Z");
        assert_eq!(utc_stamp(500_000_000), "19700101T000000.500Z");
        // 2024-02-29T12:34:56.789Z
        assert_eq!(utc_stamp(1_709_210_096_789_000_000), "20240229T123456.789Z");
    }

    #[test]
    fn rotates_and_renames_into_place() {
        let dir = tempfile::tempdir().unwrap();
        let mut a = Archive::new(dir.path(), "axis", 1 << 16).unwrap();
        let meta = RecordMeta::new(1000.0, "axis");
        let mut s = 1u64;
        for k in 0..200u64 {
            // Noise: it does not compress away, so the files reach their size.
            let x: Vec<f64> = (0..1000)
                .map(|_| {
                    s = s
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    (s >> 11) as f64 / (1u64 << 53) as f64
                })
                .collect();
            assert!(a
                .block(&meta, i128::from(k) * 1_000_000_000, k * 1000, &x)
                .is_none());
        }
        a.close().unwrap();
        let mut names: Vec<String> = std::fs::read_dir(dir.path().join("axis"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert!(names.len() > 1, "{names:?}");
        assert!(names
            .iter()
            .all(|n| n.starts_with("axis-") && n.ends_with(".mcap")));
        // Every file reads back whole.
        let mut total = 0;
        for n in &names {
            let rec = feeddiag::io::mcap::read_mcap_file(
                &dir.path().join("axis").join(n),
                &Default::default(),
            )
            .unwrap();
            total += rec.samples.len();
        }
        assert_eq!(total, 200 * 1000);
    }
}
