//! MAT-file → [`Record`]: the CWRU and MFPT conventions over the [`mat`] core.
//!
//! **MFPT**: a struct (usually `bearing`) with fields `gs` (samples, g), `sr` (sample rate,
//! Hz), `rate` (shaft speed, Hz) and `load` (lbf, kept in `attributes["load_lbf"]`). The
//! channel is `gs`.
//!
//! **CWRU**: variables `XNNN_DE_time`, `XNNN_FE_time`, `XNNN_BA_time` become channels
//! `DE`, `FE`, `BA` (default `DE`), and `XNNNRPM` gives `shaft_speed_hz = rpm / 60`.
//! Where several numbers appear, the one matching the file name is preferred. CWRU files
//! carry no sample rate, so the rate is decided by this rule, in order:
//! 1. `ReadOptions::sample_rate_hz` (`--fs`) when given;
//! 2. 48 kHz for the normal-baseline recordings `X097`–`X100` (CWRU recorded its normal
//!    baseline at 48 kHz);
//! 3. otherwise 12 kHz, the rate of CWRU's drive-end fault data.
//!
//! Cases 2 and 3 add a warning saying the rate was inferred. CWRU's 48 kHz drive-end
//! fault files (not shipped here) need `--fs 48000`.
//!
//! Any other MAT file: a variable named by `--channel`, or else the longest numeric
//! vector, with `--fs` required.

use std::path::Path;

use super::mat::{self, MatFile, MatOptions, MatValue, DEFAULT_MAX_DECOMPRESSED_BYTES};
use super::{max_in_memory_file_bytes, read_bounded_after, ReadError, ReadOptions};
use crate::record::{Record, RecordMeta, Units};

/// CWRU's drive-end fault data rate, Hz.
pub const CWRU_FAULT_RATE_HZ: f64 = 12_000.0;
/// CWRU's normal-baseline rate, Hz.
pub const CWRU_BASELINE_RATE_HZ: f64 = 48_000.0;

/// Read a MAT-file from disk and map it to a record (not yet validated).
///
/// # Errors
/// [`ReadError::Malformed`] for a malformed file, [`ReadError::NoChannel`] and
/// [`ReadError::NoSampleRate`] when the file does not hold what was asked.
pub fn read_mat(path: &Path, opts: &ReadOptions) -> Result<Record, ReadError> {
    let malformed = |e: mat::MatError| ReadError::Malformed {
        path: path.to_path_buf(),
        format: "MAT v5",
        item: e.item,
        expected: e.expected,
        got: e.got,
    };
    let limit = max_in_memory_file_bytes();
    let bytes = read_bounded_after(path, limit, "MAT file", mat::HEADER_LEN, |head| {
        mat::check_header(head).map(|_| ()).map_err(malformed)
    })?;
    // The variables' values as f64 may take up to 8 times their bytes (int8 data): the
    // whole file's worth is bounded by the memory budget.
    let mat_opts = MatOptions {
        max_decompressed_bytes: DEFAULT_MAX_DECOMPRESSED_BYTES
            .min(usize::try_from(limit).unwrap_or(usize::MAX)),
        max_value_bytes: usize::try_from(crate::limits::budget().bytes / 2).unwrap_or(usize::MAX),
    };
    let file = mat::parse(&bytes, &mat_opts).map_err(malformed)?;
    record_from_mat(path, &file, opts)
}

/// Map a parsed MAT-file to a record following the module's conventions.
///
/// # Errors
/// As [`read_mat`], except for parsing.
pub fn record_from_mat(
    path: &Path,
    file: &MatFile,
    opts: &ReadOptions,
) -> Result<Record, ReadError> {
    if let Some(v) = file
        .variables
        .iter()
        .find(|v| v.value.field("gs").is_some())
    {
        return mfpt(path, &v.name, &v.value, opts);
    }
    let cwru: Vec<(u32, &str, &str)> = file
        .variables
        .iter()
        .filter_map(|v| parse_cwru_name(&v.name).map(|(n, ch)| (n, ch, v.name.as_str())))
        .collect();
    if !cwru.is_empty() {
        return cwru_record(path, file, &cwru, opts);
    }
    generic(path, file, opts)
}

fn malformed(path: &Path, item: &str, expected: &str, got: String) -> ReadError {
    ReadError::Malformed {
        path: path.to_path_buf(),
        format: "MAT v5",
        item: item.to_string(),
        expected: expected.to_string(),
        got,
    }
}

/// Whether `dims` describe a vector (at most one dimension above 1).
fn is_vector(dims: &[usize]) -> bool {
    dims.iter().filter(|&&d| d > 1).count() <= 1
}

fn dims_text(dims: &[usize]) -> String {
    dims.iter()
        .map(|d| d.to_string())
        .collect::<Vec<_>>()
        .join("x")
}

/// Numeric samples of a variable: a real vector, or else an error saying what it is
/// (a complex array would lose its imaginary part, a matrix would have its columns
/// joined end to end).
fn samples_of<'a>(path: &Path, item: &str, v: &'a MatValue) -> Result<&'a [f64], ReadError> {
    match v {
        MatValue::Numeric {
            complex: true,
            dims,
            ..
        } => Err(malformed(
            path,
            item,
            "real samples",
            format!(
                "a complex {} array (its imaginary part would be dropped)",
                dims_text(dims)
            ),
        )),
        MatValue::Numeric { dims, data, .. } if is_vector(dims) => Ok(data),
        MatValue::Numeric { dims, .. } => Err(malformed(
            path,
            item,
            "a vector of samples (one row or one column)",
            format!(
                "a {} matrix (its columns are channels: --channel NAME:K reads column K of a \
                 variable that is not a CWRU or MFPT channel)",
                dims_text(dims)
            ),
        )),
        other => Err(malformed(
            path,
            item,
            "a numeric vector of samples",
            other.describe(),
        )),
    }
}

/// A numeric scalar, or a number written as text (as MFPT's `load` is). A numeric array
/// of several values is not a scalar: `None`.
fn scalar_of(v: &MatValue) -> Option<f64> {
    match v {
        MatValue::Numeric {
            data,
            complex: false,
            ..
        } if data.len() == 1 => data.first().copied(),
        MatValue::Char { text, .. } => text.trim().parse().ok(),
        _ => None,
    }
}

/// Most relative spread (max − min over the mean) of a speed vector taken as one speed:
/// the diagnosis's slip tolerance.
const SPEED_SPREAD: f64 = 0.02;

/// A shaft speed from a variable that may hold one value or a series of them (a
/// tachometer log): one value as it is; a series whose values agree within
/// [`SPEED_SPREAD`] as their mean, with a warning; a wider series as no speed, with a
/// warning saying why. `unit` is `rpm` or `Hz`, `name` the variable.
fn speed_of(v: &MatValue, name: &str, unit: &str, warnings: &mut Vec<String>) -> Option<f64> {
    if let Some(x) = scalar_of(v) {
        return Some(x);
    }
    let MatValue::Numeric {
        data,
        complex: false,
        ..
    } = v
    else {
        warnings.push(format!(
            "{name} is {}, not a number: shaft speed unknown",
            v.describe()
        ));
        return None;
    };
    let finite: Vec<f64> = data.iter().copied().filter(|x| x.is_finite()).collect();
    if finite.is_empty() {
        warnings.push(format!("{name} holds no finite value: shaft speed unknown"));
        return None;
    }
    let (lo, hi) = finite
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let mean = finite.iter().sum::<f64>() / finite.len() as f64;
    if mean > 0.0 && (hi - lo) <= SPEED_SPREAD * mean {
        warnings.push(format!(
            "{name} holds {} values from {lo} to {hi} {unit}: their mean {mean} {unit} is used",
            finite.len()
        ));
        Some(mean)
    } else {
        warnings.push(format!(
            "{name} holds {} values from {lo} to {hi} {unit}, more than {:.0} % apart: the speed \
             is not constant, so no single shaft speed is taken (pass --rpm to state one)",
            finite.len(),
            SPEED_SPREAD * 100.0
        ));
        None
    }
}

fn mfpt(path: &Path, name: &str, v: &MatValue, opts: &ReadOptions) -> Result<Record, ReadError> {
    if let Some(ch) = &opts.channel {
        if ch != "gs" {
            return Err(ReadError::NoChannel {
                path: path.to_path_buf(),
                wanted: Some(ch.clone()),
                looked_for: "channel",
                available: "gs".into(),
            });
        }
    }
    let gs_item = format!("variable '{name}.gs'");
    let gs = v
        .field("gs")
        .ok_or_else(|| malformed(path, &gs_item, "a field gs", "no such field".into()))?;
    let samples = samples_of(path, &gs_item, gs)?.to_vec();
    let mut warnings = Vec::new();
    let sr_item = format!("variable '{name}.sr'");
    let file_rate = match v.field("sr") {
        None => None,
        Some(sr) => Some(
            scalar_of(sr)
                .ok_or_else(|| malformed(path, &sr_item, "one sample rate, Hz", sr.describe()))?,
        ),
    };
    let rate = match (opts.sample_rate_hz, file_rate) {
        (Some(fs), file_rate) => {
            if let Some(r) = file_rate.filter(|r| *r != fs) {
                warnings.push(format!(
                    "--fs {fs} Hz overrides the file's {name}.sr = {r} Hz"
                ));
            }
            fs
        }
        (None, Some(r)) => r,
        (None, None) => {
            return Err(ReadError::NoSampleRate {
                path: path.to_path_buf(),
                hint: format!("no numeric field {name}.sr"),
            })
        }
    };
    let mut meta = RecordMeta::new(rate, "gs");
    meta.units = Units::StandardGravity;
    meta.shaft_speed_hz = match v.field("rate") {
        Some(r) => speed_of(r, &format!("{name}.rate"), "Hz", &mut warnings),
        None => {
            warnings.push(format!("no {name}.rate: shaft speed unknown"));
            None
        }
    };
    if let Some(load) = v.field("load").and_then(scalar_of) {
        meta.attributes.insert("load_lbf".into(), load.to_string());
    }
    meta.attributes
        .insert("sensor".into(), "accelerometer".into());
    meta.warnings = warnings;
    Ok(Record::new(samples, meta))
}

/// `X105_DE_time` → `(105, "DE")`.
fn parse_cwru_name(name: &str) -> Option<(u32, &str)> {
    let rest = name.strip_prefix('X')?;
    let (num, rest) = rest.split_once('_')?;
    let ch = rest.strip_suffix("_time")?;
    if !matches!(ch, "DE" | "FE" | "BA") || num.is_empty() {
        return None;
    }
    Some((num.parse().ok()?, ch))
}

/// `X105RPM` → `105`.
fn parse_cwru_rpm(name: &str) -> Option<u32> {
    name.strip_prefix('X')?.strip_suffix("RPM")?.parse().ok()
}

fn cwru_record(
    path: &Path,
    file: &MatFile,
    vars: &[(u32, &str, &str)],
    opts: &ReadOptions,
) -> Result<Record, ReadError> {
    let wanted = opts.channel.as_deref().unwrap_or("DE");
    let stem_num: Option<u32> = path
        .file_stem()
        .and_then(|s| s.to_str())
        .and_then(|s| s.parse().ok());
    let mut warnings = Vec::new();
    let matching: Vec<&(u32, &str, &str)> = vars
        .iter()
        .filter(|(_, ch, _)| ch.eq_ignore_ascii_case(wanted))
        .collect();
    let chosen = matching
        .iter()
        .find(|(n, _, _)| Some(*n) == stem_num)
        .or(matching.first())
        .copied();
    let (num, channel, var_name) = match chosen {
        Some(&(n, ch, name)) => (n, ch.to_string(), name),
        None => {
            // A variable named outright (`--channel X105_DE_time`) is accepted too.
            if let Some(v) = file.variables.iter().find(|v| v.name == wanted) {
                if let Some((n, ch)) = parse_cwru_name(&v.name) {
                    (n, ch.to_string(), v.name.as_str())
                } else {
                    return generic(path, file, opts);
                }
            } else {
                let mut available: Vec<&str> = vars.iter().map(|(_, ch, _)| *ch).collect();
                available.dedup();
                return Err(ReadError::NoChannel {
                    path: path.to_path_buf(),
                    wanted: Some(wanted.to_string()),
                    looked_for: "channel",
                    available: available.join(", "),
                });
            }
        }
    };
    if matching.len() > 1 {
        warnings.push(format!(
            "several {channel} variables; read {var_name} (others: {})",
            matching
                .iter()
                .filter(|(_, _, n)| *n != var_name)
                .map(|(_, _, n)| *n)
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    if let Some(s) = stem_num.filter(|s| *s != num) {
        warnings.push(format!(
            "variables are named X{num:03}_* although the file is {s}.mat (as in CWRU's \
             0.028 in files)"
        ));
    }
    let item = format!("variable '{var_name}'");
    let value = file
        .get(var_name)
        .ok_or_else(|| malformed(path, &item, "the variable", "nothing".into()))?;
    let samples = samples_of(path, &item, value)?.to_vec();

    let rpm_vars: Vec<(u32, &str, &MatValue)> = file
        .variables
        .iter()
        .filter_map(|v| Some((parse_cwru_rpm(&v.name)?, v.name.as_str(), &v.value)))
        .collect();
    let rpm_var = rpm_vars
        .iter()
        .find(|(n, _, _)| *n == num)
        .or(if rpm_vars.len() == 1 {
            rpm_vars.first()
        } else {
            None
        });
    let rpm = match rpm_var {
        Some((_, name, v)) => speed_of(v, name, "rpm", &mut warnings),
        None => {
            warnings.push("no XNNNRPM variable: shaft speed unknown (pass --rpm)".into());
            None
        }
    };
    let rate = match opts.sample_rate_hz {
        Some(fs) => fs,
        None => {
            let (rate, why) = if (97..=100).contains(&num) {
                (CWRU_BASELINE_RATE_HZ, "CWRU normal baseline X097-X100")
            } else {
                (CWRU_FAULT_RATE_HZ, "CWRU drive-end fault data")
            };
            warnings.push(format!(
                "sample rate {rate} Hz inferred ({why}; the file carries no rate); --fs \
                 overrides"
            ));
            // CWRU's 12 kHz recordings last about 10 s; a much longer one is probably
            // one of its 48 kHz drive-end files.
            let secs = samples.len() as f64 / rate;
            if rate == CWRU_FAULT_RATE_HZ && secs > 15.0 {
                warnings.push(format!(
                    "{} samples would be {secs:.1} s at 12 kHz, longer than CWRU's ~10 s \
                     recordings: if this is a 48 kHz file, pass --fs 48000",
                    samples.len()
                ));
            }
            rate
        }
    };
    let mut meta = RecordMeta::new(rate, channel);
    meta.units = Units::StandardGravity;
    meta.shaft_speed_hz = rpm.map(|r| r / 60.0);
    meta.attributes
        .insert("variable".into(), var_name.to_string());
    meta.attributes
        .insert("sensor".into(), "accelerometer".into());
    meta.warnings = warnings;
    Ok(Record::new(samples, meta))
}

/// `NAME:K` → (`NAME`, column K ≥ 1), if the part after the last colon is a number.
fn split_column(ch: &str) -> Option<(&str, usize)> {
    let (name, k) = ch.rsplit_once(':')?;
    let k: usize = k.trim().parse().ok()?;
    Some((name, k))
}

fn generic(path: &Path, file: &MatFile, opts: &ReadOptions) -> Result<Record, ReadError> {
    let numeric: Vec<(&str, &MatValue)> = file
        .variables
        .iter()
        .filter(|v| matches!(v.value, MatValue::Numeric { .. }))
        .map(|v| (v.name.as_str(), &v.value))
        .collect();
    let listing = || {
        numeric
            .iter()
            .map(|(n, v)| format!("{n} ({})", v.describe()))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let (name, samples): (&str, Vec<f64>) = match &opts.channel {
        Some(ch) => {
            let by_name = numeric.iter().find(|(n, _)| n == ch);
            match (by_name, split_column(ch)) {
                (Some(&(name, v)), _) => {
                    let item = format!("variable '{name}'");
                    (name, samples_of(path, &item, v)?.to_vec())
                }
                (None, Some((base, k))) => {
                    let Some(&(name, v)) = numeric.iter().find(|(n, _)| *n == base) else {
                        return Err(ReadError::NoChannel {
                            path: path.to_path_buf(),
                            wanted: Some(ch.clone()),
                            looked_for: "numeric vector",
                            available: listing(),
                        });
                    };
                    (name, column(path, name, v, k)?)
                }
                (None, None) => {
                    return Err(ReadError::NoChannel {
                        path: path.to_path_buf(),
                        wanted: Some(ch.clone()),
                        looked_for: "numeric vector",
                        available: listing(),
                    })
                }
            }
        }
        None => {
            let vectors = numeric.iter().filter(|(_, v)| match v {
                MatValue::Numeric { dims, complex, .. } => !complex && is_vector(dims),
                _ => false,
            });
            let Some(&(name, v)) = vectors.max_by_key(|(_, v)| v.numeric().map_or(0, <[f64]>::len))
            else {
                return Err(ReadError::NoChannel {
                    path: path.to_path_buf(),
                    wanted: None,
                    looked_for: "real numeric vector of samples (--channel NAME:K reads column K of a matrix)",
                    available: listing(),
                });
            };
            let item = format!("variable '{name}'");
            (name, samples_of(path, &item, v)?.to_vec())
        }
    };
    let rate = opts.sample_rate_hz.ok_or_else(|| ReadError::NoSampleRate {
        path: path.to_path_buf(),
        hint: "not a CWRU or MFPT file".into(),
    })?;
    let channel = opts.channel.clone().unwrap_or_else(|| name.to_string());
    Ok(Record::new(samples, RecordMeta::new(rate, channel)))
}

/// Column `k` (from 1, as MATLAB counts) of the 2-D real matrix `v` called `name`.
fn column(path: &Path, name: &str, v: &MatValue, k: usize) -> Result<Vec<f64>, ReadError> {
    let item = format!("variable '{name}'");
    let MatValue::Numeric {
        dims,
        data,
        complex,
    } = v
    else {
        return Err(malformed(path, &item, "a numeric matrix", v.describe()));
    };
    if *complex {
        return Err(malformed(
            path,
            &item,
            "real samples",
            format!("a complex {} array", dims_text(dims)),
        ));
    }
    let (rows, cols) = match dims.as_slice() {
        [r, c] => (*r, *c),
        _ => {
            return Err(malformed(
                path,
                &item,
                "a 2-D matrix whose columns are channels",
                format!("a {} array", dims_text(dims)),
            ))
        }
    };
    if k == 0 || k > cols {
        return Err(ReadError::NoChannel {
            path: path.to_path_buf(),
            wanted: Some(format!("{name}:{k}")),
            looked_for: "column",
            available: format!("{name}:1 to {name}:{cols} ({rows} rows each)"),
        });
    }
    Ok(data[(k - 1) * rows..k * rows].to_vec())
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::io::mat::MatVariable;

    fn var(name: &str, data: Vec<f64>) -> MatVariable {
        MatVariable {
            name: name.into(),
            value: MatValue::Numeric {
                dims: vec![data.len(), 1],
                data,
                complex: false,
            },
        }
    }

    #[test]
    fn cwru_rate_rule() {
        let file = |num: &str, n: usize| MatFile {
            header_text: String::new(),
            variables: vec![
                var(&format!("X{num}_DE_time"), vec![0.0; n]),
                var(&format!("X{num}RPM"), vec![1797.0]),
            ],
        };
        let p = Path::new("x.mat");
        let opts = ReadOptions::default();
        let r = record_from_mat(p, &file("099", 10), &opts).unwrap();
        assert_eq!(r.meta.sample_rate_hz, 48_000.0);
        assert_eq!(r.meta.shaft_speed_hz, Some(1797.0 / 60.0));
        let r = record_from_mat(p, &file("109", 120_000), &opts).unwrap();
        assert_eq!(r.meta.sample_rate_hz, 12_000.0);
        assert_eq!(r.meta.warnings.len(), 1, "{:?}", r.meta.warnings);
        let r = record_from_mat(p, &file("109", 480_000), &opts).unwrap();
        assert!(
            r.meta.warnings[1].contains("--fs 48000"),
            "{:?}",
            r.meta.warnings
        );
        let fs = ReadOptions {
            sample_rate_hz: Some(48_000.0),
            ..Default::default()
        };
        let r = record_from_mat(p, &file("109", 480_000), &fs).unwrap();
        assert!(r.meta.warnings.is_empty(), "{:?}", r.meta.warnings);
    }

    #[test]
    fn cwru_names() {
        assert_eq!(parse_cwru_name("X105_DE_time"), Some((105, "DE")));
        assert_eq!(parse_cwru_name("X048_BA_time"), Some((48, "BA")));
        assert_eq!(parse_cwru_name("X105_XX_time"), None);
        assert_eq!(parse_cwru_rpm("X097RPM"), Some(97));
        assert_eq!(parse_cwru_rpm("X097_DE_time"), None);
    }
}
