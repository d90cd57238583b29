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

use super::mat::{self, MatFile, MatOptions, MatValue};
use super::{read_bounded, ReadError, ReadOptions, MAX_IN_MEMORY_FILE_BYTES};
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
    let bytes = read_bounded(path, MAX_IN_MEMORY_FILE_BYTES)?;
    let file = mat::parse(&bytes, &MatOptions::default()).map_err(|e| ReadError::Malformed {
        path: path.to_path_buf(),
        format: "MAT v5",
        item: e.item,
        expected: e.expected,
        got: e.got,
    })?;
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

/// Numeric samples of a variable, or an error saying what it is instead.
fn samples_of<'a>(path: &Path, item: &str, v: &'a MatValue) -> Result<&'a [f64], ReadError> {
    v.numeric()
        .ok_or_else(|| malformed(path, item, "a numeric vector of samples", v.describe()))
}

/// A numeric scalar (or the first element of a numeric array; or a number written as text,
/// as MFPT's `load` is).
fn scalar_of(v: &MatValue) -> Option<f64> {
    match v {
        MatValue::Numeric { data, .. } => data.first().copied(),
        MatValue::Char { text, .. } => text.trim().parse().ok(),
        _ => None,
    }
}

fn mfpt(path: &Path, name: &str, v: &MatValue, opts: &ReadOptions) -> Result<Record, ReadError> {
    if let Some(ch) = &opts.channel {
        if ch != "gs" {
            return Err(ReadError::NoChannel {
                path: path.to_path_buf(),
                wanted: ch.clone(),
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
    let rate = match (opts.sample_rate_hz, v.field("sr").and_then(scalar_of)) {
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
    meta.shaft_speed_hz = v.field("rate").and_then(scalar_of);
    if meta.shaft_speed_hz.is_none() {
        warnings.push(format!("no {name}.rate: shaft speed unknown"));
    }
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
                    wanted: wanted.to_string(),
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

    let rpm_vars: Vec<(u32, f64)> = file
        .variables
        .iter()
        .filter_map(|v| Some((parse_cwru_rpm(&v.name)?, scalar_of(&v.value)?)))
        .collect();
    let rpm = rpm_vars
        .iter()
        .find(|(n, _)| *n == num)
        .or(if rpm_vars.len() == 1 {
            rpm_vars.first()
        } else {
            None
        })
        .map(|(_, r)| *r);
    if rpm.is_none() {
        warnings.push("no XNNNRPM variable: shaft speed unknown (pass --rpm)".into());
    }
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

fn generic(path: &Path, file: &MatFile, opts: &ReadOptions) -> Result<Record, ReadError> {
    let numeric: Vec<(&str, &[f64])> = file
        .variables
        .iter()
        .filter_map(|v| Some((v.name.as_str(), v.value.numeric()?)))
        .collect();
    let chosen = match &opts.channel {
        Some(ch) => numeric.iter().find(|(n, _)| n == ch),
        None => numeric.iter().max_by_key(|(_, d)| d.len()),
    };
    let Some(&(name, data)) = chosen else {
        return Err(ReadError::NoChannel {
            path: path.to_path_buf(),
            wanted: opts
                .channel
                .clone()
                .unwrap_or_else(|| "a numeric vector".into()),
            available: numeric
                .iter()
                .map(|(n, _)| *n)
                .collect::<Vec<_>>()
                .join(", "),
        });
    };
    let rate = opts.sample_rate_hz.ok_or_else(|| ReadError::NoSampleRate {
        path: path.to_path_buf(),
        hint: "not a CWRU or MFPT file".into(),
    })?;
    Ok(Record::new(data.to_vec(), RecordMeta::new(rate, name)))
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
