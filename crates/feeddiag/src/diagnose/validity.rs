//! Whether a record can be diagnosed at all: the checks every diagnosis runs before an
//! estimator looks at the samples, so that a dead or clipped sensor, or fault frequencies
//! that the record cannot resolve, give a `no_signal` verdict or a refusal — never a
//! confident "healthy".
//!
//! [`StreamingDiagnoser`](super::stream::StreamingDiagnoser) applies them to every
//! estimator (the library-free bearing diagnosis and the library matcher alike):
//! - per window, [`check_signal`]: a window whose samples take fewer than
//!   [`MIN_LEVELS`] distinct values (all zeros, a constant, a channel stuck between two
//!   codes) or whose standard deviation is below [`DEAD_RELATIVE_SD`] of its mean's
//!   magnitude holds no vibration; a window with more than [`CLIP_FRACTION`] of its
//!   samples on its extreme values is clipped (a saturated sensor or DAQ range), its
//!   peaks and envelope cut off. Either is a `no_signal` window;
//! - per plan, [`check_resolution`]: the fault series the diagnosis decides on must have
//!   their fundamental at least [`MIN_PERIODS`] periods long in the window (so at least
//!   that many bins above DC in its envelope spectrum) and at least two harmonics below
//!   the Nyquist frequency; a plan where no series qualifies is refused, a series that
//!   does not is named in a note.

use serde::Serialize;

use crate::features::FaultSeries;
use crate::machine::geometry::FaultFrequencies;

/// Fewest distinct sample values of a live window.
pub const MIN_LEVELS: usize = 4;
/// A standard deviation below this fraction of the mean's magnitude is a constant with
/// round-off on it (a DC offset of a dead channel).
pub const DEAD_RELATIVE_SD: f64 = 1e-9;
/// More than this fraction of a window's samples on its extreme values is clipping (an
/// unclipped signal reaches its extremes a handful of times).
pub const CLIP_FRACTION: f64 = 0.01;
/// Fewest periods of a fault fundamental a window must hold (and so bins of its envelope
/// spectrum above DC): the line search needs a floor on both sides of the line.
pub const MIN_PERIODS: f64 = 10.0;

/// What is wrong with a window's signal.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SignalIssue {
    /// No vibration: a constant or a few stuck values.
    Dead {
        /// Distinct values seen (up to [`MIN_LEVELS`]).
        levels: usize,
        /// The mean, in the record's units.
        mean: f64,
        /// The standard deviation, in the record's units.
        sd: f64,
    },
    /// Samples piled up on the extremes.
    Clipped {
        /// Share of the samples at the lowest or the highest value.
        fraction: f64,
        /// The lowest value.
        low: f64,
        /// The highest value.
        high: f64,
    },
}

impl SignalIssue {
    /// A sentence for people.
    pub fn describe(&self) -> String {
        match self {
            SignalIssue::Dead { levels, mean, sd } => {
                if *levels < MIN_LEVELS {
                    format!(
                        "no signal: the samples take only {levels} distinct value{} (mean {mean:e}): a dead sensor or a disconnected channel",
                        if *levels == 1 { "" } else { "s" }
                    )
                } else {
                    format!(
                        "no signal: a constant {mean:e} with a standard deviation of {sd:e}: a dead sensor or a disconnected channel"
                    )
                }
            }
            SignalIssue::Clipped {
                fraction,
                low,
                high,
            } => format!(
                "no usable signal: {:.1} % of the samples sit on the extremes {low:e} and {high:e}: the sensor or the DAQ's range is clipping",
                fraction * 100.0
            ),
        }
    }
}

/// Check a window's samples (see the module documentation); `None` when they can be
/// analysed. One pass, no allocation.
pub fn check_signal(x: &[f64]) -> Option<SignalIssue> {
    if x.is_empty() {
        return None;
    }
    let mut levels = [0.0f64; MIN_LEVELS];
    let mut n_levels = 0;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut n_lo, mut n_hi) = (0usize, 0usize);
    let mut mean = 0.0;
    let mut m2 = 0.0;
    for (i, &v) in x.iter().enumerate() {
        if n_levels < MIN_LEVELS && !levels[..n_levels].contains(&v) {
            levels[n_levels] = v;
            n_levels += 1;
        }
        if v < lo {
            lo = v;
            n_lo = 0;
        }
        if v == lo {
            n_lo += 1;
        }
        if v > hi {
            hi = v;
            n_hi = 0;
        }
        if v == hi {
            n_hi += 1;
        }
        let d = v - mean;
        mean += d / (i + 1) as f64;
        m2 += d * (v - mean);
    }
    let sd = (m2.max(0.0) / x.len() as f64).sqrt();
    if n_levels < MIN_LEVELS || sd <= DEAD_RELATIVE_SD * mean.abs() || sd.is_nan() {
        return Some(SignalIssue::Dead {
            levels: n_levels,
            mean,
            sd,
        });
    }
    let fraction = (n_lo + n_hi) as f64 / x.len() as f64;
    // A handful of samples at each extreme is the ordinary case, even for short windows.
    if fraction > CLIP_FRACTION && n_lo + n_hi > 8 {
        return Some(SignalIssue::Clipped {
            fraction,
            low: lo,
            high: hi,
        });
    }
    None
}

/// What [`check_resolution`] found about a plan.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct PlanCheck {
    /// Why nothing can be diagnosed with this plan, if so.
    pub unresolvable: Option<String>,
    /// Series that cannot be seen, and why (the others can).
    pub notes: Vec<String>,
}

/// Whether windows of `window_len` samples at `sample_rate_hz` can resolve the fault
/// `series` at `faults` (their first `harmonics` harmonics, `min_harmonics` of which a
/// verdict needs, within `slip` relative tolerance); see the module documentation.
pub fn check_resolution(
    faults: &FaultFrequencies,
    series: &[FaultSeries],
    sample_rate_hz: f64,
    window_len: usize,
    harmonics: u32,
    min_harmonics: u32,
    slip: f64,
) -> PlanCheck {
    let window_s = window_len as f64 / sample_rate_hz;
    let nyquist = sample_rate_hz / 2.0;
    let df = 1.0 / window_s;
    let need = min_harmonics.clamp(1, harmonics.max(1));
    // Series above Nyquist (too few harmonics below it), and series too slow for the
    // window (too few periods in it).
    let mut high: Vec<String> = Vec::new();
    let mut slow: Vec<(String, f64)> = Vec::new();
    let mut ok = 0;
    for &s in series {
        let base = s.base_hz(faults);
        let name = format!("{} {}", label(s), hz(base));
        // Harmonics whose search band, and a floor beyond it, lie below Nyquist.
        let usable = (1..=harmonics)
            .filter(|&k| f64::from(k) * base * (1.0 + slip) + 4.0 * df < nyquist)
            .count() as u32;
        let periods = base * window_s;
        if !(base.is_finite() && base > 0.0) || usable < need {
            high.push(name);
        } else if periods < MIN_PERIODS {
            slow.push((name, periods));
        } else {
            ok += 1;
        }
    }
    let high_text = (!high.is_empty()).then(|| {
        format!(
            "{} {} fewer than {need} harmonic{} below the Nyquist frequency {nyquist} Hz",
            join(&high),
            if high.len() == 1 { "has" } else { "have" },
            if need == 1 { "" } else { "s" }
        )
    });
    let slow_text = (!slow.is_empty()).then(|| {
        let slowest = slow
            .iter()
            .map(|(_, p)| p / window_s)
            .fold(f64::INFINITY, f64::min);
        format!(
            "a window of {window_s} s holds {} (at least {MIN_PERIODS} periods, a window of {:.4} s, are needed)",
            join(
                &slow
                    .iter()
                    .map(|(n, p)| format!("{p:.2} periods of {n}"))
                    .collect::<Vec<_>>()
            ),
            MIN_PERIODS / slowest
        )
    });
    let reasons: Vec<String> = [high_text, slow_text].into_iter().flatten().collect();
    let mut out = PlanCheck::default();
    if ok == 0 {
        out.unresolvable = Some(format!(
            "nothing can be diagnosed at a shaft speed of {} with {sample_rate_hz} Hz sampling and windows of {window_s} s: {} (is the speed right? is the window long enough?)",
            hz(faults.shaft_hz),
            reasons.join("; ")
        ));
    } else {
        out.notes = reasons
            .into_iter()
            .map(|r| format!("not diagnosable: {r}"))
            .collect();
    }
    out
}

/// A series' name as people write it.
fn label(s: FaultSeries) -> &'static str {
    match s {
        FaultSeries::Bpfo => "BPFO",
        FaultSeries::Bpfi => "BPFI",
        FaultSeries::TwoBsf => "2×BSF",
        FaultSeries::Bsf => "BSF",
        FaultSeries::Ftf => "FTF",
    }
}

/// A frequency with four significant digits.
fn hz(f: f64) -> String {
    if f.is_finite() && f.abs() >= 1e5 {
        format!("{f:.3e} Hz")
    } else {
        format!("{f:.4} Hz")
    }
}

/// `a`, `a and b`, `a, b and c`.
fn join(items: &[String]) -> String {
    match items {
        [] => String::new(),
        [a] => a.clone(),
        [init @ .., last] => format!("{} and {last}", init.join(", ")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::machine::catalogue::lookup;

    #[test]
    fn dead_and_clipped_windows_are_found() {
        assert!(matches!(
            check_signal(&[0.0; 1000]),
            Some(SignalIssue::Dead { levels: 1, .. })
        ));
        let stuck: Vec<f64> = (0..1000).map(|i| f64::from(i % 2) * 3e-5).collect();
        assert!(matches!(
            check_signal(&stuck),
            Some(SignalIssue::Dead { levels: 2, .. })
        ));
        let offset: Vec<f64> = (0..1000).map(|i| 5.0 + 1e-12 * f64::from(i % 7)).collect();
        assert!(matches!(
            check_signal(&offset),
            Some(SignalIssue::Dead { levels: 4, .. })
        ));
        let sine: Vec<f64> = (0..12_000).map(|i| (f64::from(i) * 0.0123).sin()).collect();
        assert_eq!(check_signal(&sine), None);
        let clipped: Vec<f64> = sine.iter().map(|v| (1.5 * v).clamp(-1.0, 1.0)).collect();
        let issue = check_signal(&clipped).unwrap();
        assert!(
            matches!(issue, SignalIssue::Clipped { fraction, .. } if fraction > 0.3),
            "{issue:?}"
        );
        assert!(issue.describe().contains("clipping"));
        // Gaussian-like noise quantized to 16 bits is alive and unclipped.
        let mut s = 1u64;
        let noise: Vec<f64> = (0..12_000)
            .map(|_| {
                let mut u = 0.0;
                for _ in 0..12 {
                    s ^= s << 13;
                    s ^= s >> 7;
                    s ^= s << 17;
                    u += (s >> 11) as f64 / (1u64 << 53) as f64;
                }
                ((u - 6.0) * 200.0).round() / 32768.0
            })
            .collect();
        assert_eq!(check_signal(&noise), None);
    }

    #[test]
    fn fault_frequencies_beyond_nyquist_or_resolution_are_unresolvable() {
        let g = lookup("skf-6205").unwrap().geometry;
        let series = [FaultSeries::Bpfo, FaultSeries::Bpfi, FaultSeries::TwoBsf];
        let at = |shaft: f64, fs: f64, n: usize| {
            check_resolution(&g.fault_frequencies(shaft), &series, fs, n, 3, 2, 0.02)
        };
        // CWRU at 1797 rpm, 12 kHz, 1 s windows: all three series.
        let c = at(29.95, 12_000.0, 12_000);
        assert_eq!(c, PlanCheck::default());
        // --rpm 1e12: far beyond Nyquist.
        let c = at(1e12 / 60.0, 12_000.0, 12_000);
        assert!(
            c.unresolvable.as_deref().unwrap().contains("Nyquist"),
            "{c:?}"
        );
        // --window 0.01: BPFO 107 Hz holds one period.
        let c = at(29.95, 12_000.0, 120);
        let why = c.unresolvable.unwrap();
        assert!(
            why.contains("1.07 periods of BPFO") && why.contains("0.0931 s"),
            "{why}"
        );
        // 2 kHz sampling at 1797 rpm: BPFI's third harmonic (487 Hz) is fine, but at
        // 6000 rpm BPFI (541 Hz) keeps only its fundamental below 1 kHz: a note.
        let c = at(100.0, 2_000.0, 2_000);
        assert!(c.unresolvable.is_none());
        assert!(c.notes.iter().any(|n| n.contains("BPFI")), "{c:?}");
    }
}
