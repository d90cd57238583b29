//! What one run may allocate: a memory budget derived from what this machine can hold,
//! and the byte limits of the files that are read whole.
//!
//! Every allocation whose size an input decides (a record read whole, a simulation's
//! samples, an analysis window's FFT plans, a library's entries) is checked against
//! [`budget()`] before it is made, so that an absurd value gives an error naming the
//! input and the limit instead of an allocation failure (an abort) or swapping.
//!
//! The budget is half of the smallest of: the physical memory (`MemTotal` of
//! `/proc/meminfo`), the cgroup's memory limit (`memory.max`, v2, or
//! `memory.limit_in_bytes`, v1), and the address-space limit (`RLIMIT_AS`, from
//! `/proc/self/limits`); where none of them can be read (another OS), 4 GiB. The other
//! half is left for the program, its threads, the allocator and the output. The
//! environment variable `FEEDDIAG_MEMORY_LIMIT` (bytes, or with a `K`, `M`, `G` suffix)
//! sets the budget itself. These files are parsed by hand: the crates that report memory
//! (`sysinfo`) do not read the cgroup or address-space limits that decide what this
//! process may really hold.
//!
//! A limit never changes a result: an input within it gives the same bytes on any
//! machine; an input beyond it is refused.

use std::sync::OnceLock;

/// Largest text file of a machine description or a grid spec read whole: 1 MiB (they are
/// a few kilobytes).
pub const MAX_SPEC_FILE_BYTES: u64 = 1 << 20;

/// Budget when the machine's memory cannot be read: 4 GiB.
pub const FALLBACK_BUDGET_BYTES: u64 = 4 << 30;

/// Memory the feature extractor's plans and buffers take per window sample, bytes: its
/// FFT plans, scratch and spectra (real and complex), the kurtogram's filter bank and the
/// pre-whitening cepstrum. Measured: `feeddiag features` on 100 000- and 400 000-sample
/// WAV files peaks at 193 B per sample, the file's own 16 included.
pub const FEATURE_PLAN_BYTES_PER_SAMPLE: f64 = 200.0;

/// Refuse an analysis window of `samples` whose feature plans would not fit in the
/// budget; `what` names it (`--window 2000 s = 24000000 samples at 12000 Hz`).
///
/// # Errors
/// [`OverBudget`].
pub fn check_window(what: &str, samples: usize) -> Result<(), OverBudget> {
    budget().check(
        format!("the feature plans of {what}"),
        samples as f64 * FEATURE_PLAN_BYTES_PER_SAMPLE,
    )
}

/// The memory one run may use for what its inputs decide.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct MemoryBudget {
    /// Bytes.
    pub bytes: u64,
    /// Where the figure comes from, for messages (`half of the 23.5 GiB of RAM`, ...).
    pub basis: String,
}

impl MemoryBudget {
    /// The budget of this process (see the module documentation), detected once.
    pub fn detect() -> MemoryBudget {
        if let Ok(v) = std::env::var("FEEDDIAG_MEMORY_LIMIT") {
            if let Some(b) = parse_bytes(&v) {
                return MemoryBudget {
                    bytes: b,
                    basis: format!("FEEDDIAG_MEMORY_LIMIT={}", v.trim()),
                };
            }
        }
        let mut limits: Vec<(u64, String)> = Vec::new();
        if let Some(ram) = meminfo_total() {
            limits.push((ram, format!("the {} of RAM", human(ram))));
        }
        if let Some(cg) = cgroup_limit() {
            limits.push((cg, format!("the cgroup's {} memory limit", human(cg))));
        }
        if let Some(asl) = address_space_limit() {
            limits.push((
                asl,
                format!("the {} address-space limit (ulimit -v)", human(asl)),
            ));
        }
        match limits.into_iter().min_by_key(|(b, _)| *b) {
            Some((b, what)) => MemoryBudget {
                bytes: b / 2,
                basis: format!("half of {what}"),
            },
            None => MemoryBudget {
                bytes: FALLBACK_BUDGET_BYTES,
                basis: "the default, the machine's memory being unknown".into(),
            },
        }
    }

    /// Whether `need_bytes` fit; `what` names the allocation in the error (e.g.
    /// `"--fs 1e8 Hz × --duration 9 s = 900000000 samples"`).
    ///
    /// # Errors
    /// [`OverBudget`] when they do not (or `need_bytes` is not finite).
    pub fn check(&self, what: impl Into<String>, need_bytes: f64) -> Result<(), OverBudget> {
        if need_bytes.is_finite() && need_bytes <= self.bytes as f64 {
            return Ok(());
        }
        Err(OverBudget {
            what: what.into(),
            need_bytes,
            limit_bytes: self.bytes,
            basis: self.basis.clone(),
        })
    }
}

/// The budget of this process, detected on first use.
pub fn budget() -> &'static MemoryBudget {
    static B: OnceLock<MemoryBudget> = OnceLock::new();
    B.get_or_init(MemoryBudget::detect)
}

/// An allocation an input asks for that this machine cannot hold.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{what} would need about {} of memory; the limit here is {} ({basis})", human_f(*need_bytes), human(*limit_bytes))]
pub struct OverBudget {
    /// What would have been allocated, and why (the input values).
    pub what: String,
    /// Bytes it would need.
    pub need_bytes: f64,
    /// The budget, bytes.
    pub limit_bytes: u64,
    /// Where the budget comes from.
    pub basis: String,
}

/// Read the file at `path` whole, refusing it (an `InvalidData` error saying so) when it
/// holds more than `limit` bytes: a regular file by its size, before reading; anything
/// else (a pipe, `/dev/zero`) as soon as more than `limit` bytes arrive. `what` names the
/// file's role in the message (`a machine description`).
///
/// # Errors
/// The I/O error, or `InvalidData` for a file over the limit.
pub fn read_bounded(path: &std::path::Path, limit: u64, what: &str) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let f = std::fs::File::open(path)?;
    let meta = f.metadata()?;
    let over = |got: String| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("it holds {got}, and {what} is read up to {}", human(limit)),
        )
    };
    if meta.is_file() && meta.len() > limit {
        return Err(over(format!("{} bytes", meta.len())));
    }
    let mut buf = Vec::new();
    f.take(limit.saturating_add(1)).read_to_end(&mut buf)?;
    if buf.len() as u64 > limit {
        return Err(over(format!("more than {}", human(limit))));
    }
    Ok(buf)
}

/// As [`read_bounded`], as UTF-8 text.
///
/// # Errors
/// As [`read_bounded`], and `InvalidData` for text that is not UTF-8.
pub fn read_to_string_bounded(
    path: &std::path::Path,
    limit: u64,
    what: &str,
) -> std::io::Result<String> {
    String::from_utf8(read_bounded(path, limit, what)?).map_err(|e| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("not UTF-8 text (at byte {})", e.utf8_error().valid_up_to()),
        )
    })
}

/// `bytes` for people: `512 MiB`, `1.5 GiB`, `800 B`.
pub fn human(bytes: u64) -> String {
    human_f(bytes as f64)
}

fn human_f(b: f64) -> String {
    if !b.is_finite() {
        return "an unbounded amount".into();
    }
    const UNITS: [&str; 6] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB"];
    let mut v = b;
    let mut i = 0;
    while v >= 1024.0 && i + 1 < UNITS.len() {
        v /= 1024.0;
        i += 1;
    }
    if i == 0 {
        format!("{v:.0} B")
    } else if v < 10.0 {
        format!("{v:.1} {}", UNITS[i])
    } else if v < 1e6 {
        format!("{v:.0} {}", UNITS[i])
    } else {
        format!("{v:.1e} {}", UNITS[i])
    }
}

/// `1234`, `512M`, `1.5G`, `64k` → bytes.
fn parse_bytes(s: &str) -> Option<u64> {
    let s = s.trim();
    let (num, mul) = match s.char_indices().last()? {
        (i, 'k' | 'K') => (&s[..i], 1u64 << 10),
        (i, 'm' | 'M') => (&s[..i], 1 << 20),
        (i, 'g' | 'G') => (&s[..i], 1 << 30),
        (i, 't' | 'T') => (&s[..i], 1 << 40),
        _ => (s, 1),
    };
    let v: f64 = num.trim().parse().ok()?;
    (v.is_finite() && v > 0.0).then(|| (v * mul as f64).min(u64::MAX as f64) as u64)
}

fn read_small(path: &str) -> Option<String> {
    use std::io::Read;
    let mut s = String::new();
    std::fs::File::open(path)
        .ok()?
        .take(1 << 16)
        .read_to_string(&mut s)
        .ok()?;
    Some(s)
}

fn meminfo_total() -> Option<u64> {
    let text = read_small("/proc/meminfo")?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb.saturating_mul(1024))
}

fn cgroup_limit() -> Option<u64> {
    for p in [
        "/sys/fs/cgroup/memory.max",
        "/sys/fs/cgroup/memory/memory.limit_in_bytes",
    ] {
        if let Some(t) = read_small(p) {
            // "max" (v2) or a huge number (v1) mean no limit.
            if let Ok(v) = t.trim().parse::<u64>() {
                if v < (1 << 60) {
                    return Some(v);
                }
            }
        }
    }
    None
}

fn address_space_limit() -> Option<u64> {
    let text = read_small("/proc/self/limits")?;
    let line = text.lines().find(|l| l.starts_with("Max address space"))?;
    let soft = line
        .trim_start_matches("Max address space")
        .split_whitespace()
        .next()?;
    soft.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_and_print() {
        assert_eq!(parse_bytes("512M"), Some(512 << 20));
        assert_eq!(parse_bytes("1.5G"), Some(3 << 29));
        assert_eq!(parse_bytes("4096"), Some(4096));
        assert_eq!(parse_bytes("-1"), None);
        assert_eq!(parse_bytes("lots"), None);
        assert_eq!(human(512 << 20), "512 MiB");
        assert_eq!(human(3 << 29), "1.5 GiB");
        assert_eq!(human(800), "800 B");
    }

    #[test]
    fn the_budget_refuses_what_it_cannot_hold() {
        let b = MemoryBudget {
            bytes: 1 << 30,
            basis: "test".into(),
        };
        assert!(b.check("x", 1e9).is_ok());
        let e = b.check("--fs 1e8 Hz", 7.2e10).unwrap_err();
        let m = e.to_string();
        assert!(
            m.contains("--fs 1e8 Hz") && m.contains("1.0 GiB") && m.contains("67 GiB"),
            "{m}"
        );
        assert!(b.check("nan", f64::NAN).is_err());
        assert!(budget().bytes > 0);
    }
}
