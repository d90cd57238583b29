//! The payloads the service reads: sample blocks (`json`: the JSON document of one MCAP
//! `/vibration/<channel>` message, [`feeddiag::io::mcap_write::VIBRATION_SCHEMA_NAME`];
//! `f32le`: raw little-endian `f32` samples) and shaft speeds.
//!
//! A `json` block is `{"timestamp": {"sec", "nsec"}, "first_sample_index",
//! "sample_rate_hz", "units", "samples": [...]}` as `feeddiag`'s MCAP writer writes it
//! (`timestamp`, `sample_rate_hz` and `samples` required, as the schema says; other keys
//! are ignored, so a newer writer's additions do not break an older service). A refusal
//! says what is wrong in the payload's own terms (`samples[17] is null`).

use serde::Deserialize;
use serde_json::Value;

/// One block of samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    /// Time of its first sample, ns since the epoch of the sender's clock (`None` for
    /// f32le: raw samples carry no time).
    pub t_ns: Option<i128>,
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Units symbol (`m`, `m/s`, `m/s^2`, ...), if given.
    pub units: Option<String>,
    /// The samples.
    pub samples: Vec<f64>,
}

#[derive(Deserialize)]
struct Timestamp {
    sec: i64,
    nsec: u32,
}

#[derive(Deserialize)]
struct JsonBlock {
    timestamp: Timestamp,
    sample_rate_hz: f64,
    #[serde(default)]
    units: Option<String>,
    samples: Vec<f64>,
}

/// Decode a `json` block.
///
/// # Errors
/// What is wrong, in the payload's terms.
pub fn decode_json(data: &[u8]) -> Result<Block, String> {
    match serde_json::from_slice::<JsonBlock>(data) {
        Ok(b) => {
            if b.timestamp.nsec >= 1_000_000_000 {
                return Err(format!(
                    "timestamp.nsec = {} (expected 0 to 999999999)",
                    b.timestamp.nsec
                ));
            }
            if !(b.sample_rate_hz.is_finite() && b.sample_rate_hz > 0.0) {
                return Err(format!(
                    "sample_rate_hz = {} (expected a finite value > 0)",
                    b.sample_rate_hz
                ));
            }
            if b.samples.is_empty() {
                return Err("samples is empty (expected at least one sample)".into());
            }
            Ok(Block {
                t_ns: Some(
                    i128::from(b.timestamp.sec) * 1_000_000_000 + i128::from(b.timestamp.nsec),
                ),
                sample_rate_hz: b.sample_rate_hz,
                units: b.units,
                samples: b.samples,
            })
        }
        Err(e) => Err(explain(data, e)),
    }
}

/// Why a payload is not a vibration block, said from its JSON tree where it parses.
fn explain(data: &[u8], e: serde_json::Error) -> String {
    let v: Value = match serde_json::from_slice(data) {
        Ok(v) => v,
        Err(_) => return format!("not JSON ({e})"),
    };
    let Value::Object(o) = v else {
        return "a JSON value that is not an object (expected a vibration block {\"timestamp\", \"sample_rate_hz\", \"samples\", ...})".into();
    };
    for k in ["timestamp", "sample_rate_hz", "samples"] {
        if !o.contains_key(k) {
            let keys: Vec<&str> = o.keys().map(String::as_str).take(20).collect();
            return format!(
                "no '{k}' (expected a vibration block with timestamp, sample_rate_hz and samples; has {})",
                keys.join(", ")
            );
        }
    }
    match &o["samples"] {
        Value::Array(a) => {
            if let Some((i, x)) = a.iter().enumerate().find(|(_, x)| x.as_f64().is_none()) {
                let shown: String = x.to_string().chars().take(40).collect();
                return format!("samples[{i}] is {shown} (expected a number)");
            }
        }
        other => {
            let shown: String = other.to_string().chars().take(40).collect();
            return format!("samples is {shown} (expected an array of numbers)");
        }
    }
    format!("not a vibration block ({e})")
}

/// Decode an `f32le` block at `sample_rate_hz`.
///
/// # Errors
/// A length that is not a whole number of samples, an empty payload.
pub fn decode_f32le(data: &[u8], sample_rate_hz: f64) -> Result<Block, String> {
    if data.is_empty() {
        return Err("empty payload (expected little-endian f32 samples)".into());
    }
    if !data.len().is_multiple_of(4) {
        return Err(format!(
            "{} bytes is not a whole number of 4-byte little-endian f32 samples",
            data.len()
        ));
    }
    let samples = data
        .chunks_exact(4)
        .map(|c| f64::from(f32::from_le_bytes([c[0], c[1], c[2], c[3]])))
        .collect();
    Ok(Block {
        t_ns: None,
        sample_rate_hz,
        units: None,
        samples,
    })
}

/// The first non-finite sample of a block: (index, value).
pub fn non_finite(samples: &[f64]) -> Option<(usize, f64)> {
    samples
        .iter()
        .enumerate()
        .find(|(_, v)| !v.is_finite())
        .map(|(i, &v)| (i, v))
}

/// A shaft speed payload, returned as the shaft frequency in Hz: a bare number (rad/s, as
/// `speed_rad_s`), or an object with one of `speed_rad_s`, `rpm`, `shaft_speed_hz`.
///
/// # Errors
/// Not a number or such an object, or a speed that is not finite and positive.
pub fn decode_speed(data: &[u8]) -> Result<f64, String> {
    let text = std::str::from_utf8(data).map_err(|_| "not UTF-8 text".to_string())?;
    let v: Value = serde_json::from_str(text.trim()).map_err(|e| {
        format!("not a number or JSON object ({e}; expected e.g. 16.0 or {{\"rpm\": 1797}})")
    })?;
    let w = match &v {
        Value::Number(n) => n.as_f64().map(|w| w / (2.0 * std::f64::consts::PI)),
        Value::Object(o) => {
            let get = |k: &str| o.get(k).and_then(Value::as_f64);
            match (get("speed_rad_s"), get("rpm"), get("shaft_speed_hz")) {
                (Some(w), _, _) => Some(w / (2.0 * std::f64::consts::PI)),
                (None, Some(r), _) => Some(r / 60.0),
                (None, None, Some(f)) => Some(f),
                _ => {
                    return Err(
                        "an object without a numeric speed_rad_s, rpm or shaft_speed_hz".into(),
                    )
                }
            }
        }
        _ => None,
    };
    match w {
        Some(f) if f.is_finite() && f > 0.0 => Ok(f),
        Some(f) => Err(format!(
            "speed {} rad/s (expected a finite speed > 0)",
            f * 2.0 * std::f64::consts::PI
        )),
        None => Err("not a number (expected the shaft speed in rad/s)".into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_blocks_and_their_refusals() {
        let ok = br#"{"first_sample_index":1024,"sample_rate_hz":10000.0,"samples":[1.5,-2,3e-8],"timestamp":{"nsec":102400000,"sec":3},"units":"m"}"#;
        let b = decode_json(ok).unwrap();
        assert_eq!(b.t_ns, Some(3_102_400_000));
        assert_eq!(b.samples, vec![1.5, -2.0, 3e-8]);
        assert_eq!(b.units.as_deref(), Some("m"));
        for (bad, want) in [
            (&b"{"[..], "not JSON"),
            (b"[1,2]", "not an object"),
            (br#"{"sample_rate_hz":1,"samples":[1]}"#, "no 'timestamp'"),
            (
                br#"{"timestamp":{"sec":0,"nsec":0},"sample_rate_hz":1,"samples":[1,null]}"#,
                "samples[1] is null",
            ),
            (
                br#"{"timestamp":{"sec":0,"nsec":0},"sample_rate_hz":1,"samples":"x"}"#,
                "samples is \"x\"",
            ),
            (
                br#"{"timestamp":{"sec":0,"nsec":0},"sample_rate_hz":-1,"samples":[1]}"#,
                "sample_rate_hz = -1",
            ),
            (
                br#"{"timestamp":{"sec":0,"nsec":0},"sample_rate_hz":1,"samples":[]}"#,
                "samples is empty",
            ),
        ] {
            let e = decode_json(bad).unwrap_err();
            assert!(e.contains(want), "{want:?} not in {e}");
        }
    }

    #[test]
    fn f32le_and_speed() {
        let data: Vec<u8> = [1.0f32, -0.5]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        assert_eq!(decode_f32le(&data, 10.0).unwrap().samples, vec![1.0, -0.5]);
        assert!(decode_f32le(&data[..7], 10.0)
            .unwrap_err()
            .contains("7 bytes"));
        assert_eq!(
            decode_speed(b"16.0").unwrap(),
            16.0 / (2.0 * std::f64::consts::PI)
        );
        assert!(decode_speed(br#"{"rpm": 60}"#).unwrap() == 1.0);
        assert!(decode_speed(b"-1").is_err());
        assert!(decode_speed(b"fast").is_err());
    }
}
