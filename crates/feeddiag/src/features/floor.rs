//! The spectrum around a line: a local noise floor that follows a coloured spectrum, and
//! the strong narrow lines of a window (candidates for foreign lines).
//!
//! Both work on the power `p_i = |X_i|²` of the Hann-windowed DFT bins of one window
//! (amplitude-calibrated as [`super::orders`]' lines), bin spacing `df`.
//!
//! # Local noise floor
//! For Gaussian noise of any smooth spectrum, `|X_i|²` at a bin is exponential with mean
//! `2σ_c²(f_i)`, `σ_c²(f)` the variance of one component of a line at `f` (the
//! periodogram's Whittle approximation: bins a few apart are nearly independent, each
//! exponential about the local spectral density). So `σ_c²(f) = median p / (2 ln 2)`
//! over bins near `f` — the global median of [`super::orders`]'s documentation is the
//! special case of a flat (white) spectrum. Here the bins within [`HALF_WIDTH_BINS`] of
//! `f` are split at `f` into a left and a right set; bins within [`GUARD_BINS`] of a line
//! that is signal (an order of the defect, the excitation and its sidebands, a foreign
//! line) are left out. The medians `m_L`, `m_R` of the two sides, at their mean
//! frequencies `f_L`, `f_R`, are joined by a power law (a straight line in log-log), read
//! at `f`: exact for a `1/f^α` spectrum, the plain median for white noise.
//!
//! What it cannot tell: a floor that changes faster than over ±20 bins (a narrow
//! resonance) is smoothed; with about 15 bins a side, the estimate's own scatter is
//! ±25–30 % (the median of ~30 exponentials), so the diagnosis uses it only where it
//! stands clearly (×1.5) above the global median.
//!
//! # Strong narrow lines
//! Local maxima of `p` more than [`LINE_DB`] above the local floor (by the median of the
//! bins 3 to 20 away on both sides). A noise bin exceeds its floor by 20 dB with
//! probability `2^−100`: every line found is real. Its frequency is refined to a
//! small fraction of a bin by maximising `|X(f)|` within ±0.6 bin (golden section).

/// Bins each side of a frequency over which its local floor is estimated.
pub const HALF_WIDTH_BINS: f64 = 20.0;

/// Bins each side of a signal line left out of a floor estimate.
pub const GUARD_BINS: f64 = 2.5;

/// A line is "strong" this far above its local floor, dB.
pub const LINE_DB: f64 = 20.0;

fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, f64::total_cmp);
    Some(*m)
}

/// A line component's noise variance `σ_c²` at `f_hz` from the local floor
/// ([`local_floor`] over `2 ln 2`), where it stands above 1.5 × `global` (the variance
/// from the whole band's median): coloured noise there. `None` where it does not (the
/// global estimate, over far more bins, is then the better one) or where no floor is
/// found.
#[allow(clippy::too_many_arguments)]
pub fn coloured_variance(
    p: &[f64],
    df: f64,
    f_hz: f64,
    exclude: &[f64],
    first: usize,
    last: usize,
    scratch: &mut Vec<f64>,
    global: f64,
) -> Option<f64> {
    let l =
        local_floor(p, df, f_hz, exclude, first, last, scratch)? / (2.0 * std::f64::consts::LN_2);
    (l > 1.5 * global).then_some(l)
}

/// The local floor of `p` (bin powers, spacing `df`) at `f_hz`: the median power that a
/// noise bin at `f_hz` would have (multiply by `1/(2 ln 2)` for `σ_c²`), leaving out
/// bins within [`GUARD_BINS`] of any frequency in `exclude` (sorted or not) and bins
/// below `first` or at or beyond `last`. With fewer than 4 bins on both sides, the
/// band is widened (to 3 and then 6 times [`HALF_WIDTH_BINS`]); `None` if even that
/// fails.
pub fn local_floor(
    p: &[f64],
    df: f64,
    f_hz: f64,
    exclude: &[f64],
    first: usize,
    last: usize,
    scratch: &mut Vec<f64>,
) -> Option<f64> {
    [1.0, 3.0, 6.0].iter().find_map(|&w| {
        local_floor_within(
            p,
            df,
            f_hz,
            exclude,
            first,
            last,
            w * HALF_WIDTH_BINS,
            scratch,
        )
    })
}

#[allow(clippy::too_many_arguments)]
fn local_floor_within(
    p: &[f64],
    df: f64,
    f_hz: f64,
    exclude: &[f64],
    first: usize,
    last: usize,
    half_width: f64,
    scratch: &mut Vec<f64>,
) -> Option<f64> {
    let c = f_hz / df;
    let lo = ((c - half_width).floor().max(first as f64)) as usize;
    let hi = ((c + half_width).ceil() as usize).min(last.min(p.len()));
    let excluded = |i: usize| {
        let fi = i as f64 * df;
        exclude.iter().any(|&g| (fi - g).abs() <= GUARD_BINS * df)
    };
    let mut side = |range: std::ops::Range<usize>| -> Option<(f64, f64)> {
        scratch.clear();
        let mut fsum = 0.0;
        for i in range {
            if (i as f64 - c).abs() <= GUARD_BINS || excluded(i) {
                continue;
            }
            scratch.push(p[i]);
            fsum += i as f64 * df;
        }
        if scratch.len() < 4 {
            return None;
        }
        let fm = fsum / scratch.len() as f64;
        median(scratch).map(|m| (fm, m))
    };
    let split = (c.floor() as usize + 1).clamp(lo, hi.max(lo));
    let left = side(lo..split);
    let right = side(split..hi);
    match (left, right) {
        (Some((fl, ml)), Some((fr, mr))) => {
            if ml > 0.0 && mr > 0.0 && fl > 0.0 && fr > fl {
                let t = (f_hz.ln() - fl.ln()) / (fr.ln() - fl.ln());
                Some((ml.ln() + t * (mr.ln() - ml.ln())).exp())
            } else {
                Some(0.5 * (ml + mr))
            }
        }
        (Some((_, m)), None) | (None, Some((_, m))) => Some(m),
        (None, None) => None,
    }
}

/// Bins of strong narrow lines of `p` (module documentation) between `first` and
/// `last` (exclusive), strongest first, at most `max`.
pub fn strong_peaks(
    p: &[f64],
    first: usize,
    last: usize,
    max: usize,
    scratch: &mut Vec<f64>,
) -> Vec<usize> {
    let last = last.min(p.len().saturating_sub(1));
    let ratio = 10f64.powf(LINE_DB / 10.0);
    let mut out: Vec<usize> = Vec::new();
    for i in first.max(1)..last {
        if !(p[i] >= p[i - 1] && p[i] > p[i + 1] && p[i] > 0.0) {
            continue;
        }
        scratch.clear();
        let lo = i.saturating_sub(20).max(first.max(1));
        let hi = (i + 21).min(last);
        scratch.extend((lo..hi).filter(|&j| j + 3 <= i || j >= i + 3).map(|j| p[j]));
        if scratch.len() < 6 {
            continue;
        }
        if let Some(m) = median(scratch) {
            if p[i] > ratio * m {
                out.push(i);
            }
        }
    }
    out.sort_by(|&a, &b| p[b].total_cmp(&p[a]));
    out.truncate(max);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On exact power laws the floor is read exactly between the sides.
    #[test]
    fn power_law_floor() {
        let df = 1.0;
        for alpha in [0.0, 1.0, 2.0] {
            let p: Vec<f64> = (0..2000)
                .map(|i| if i == 0 { 0.0 } else { (i as f64).powf(-alpha) })
                .collect();
            let mut s = Vec::new();
            let f = 113.3;
            let got = local_floor(&p, df, f, &[], 1, 2000, &mut s).unwrap();
            let want = f.powf(-alpha);
            // The mean frequency of a side is not exactly where its median sits: a few
            // per cent for 1/f² over ±20 bins at 113 Hz.
            assert!(
                (got / want - 1.0).abs() < 0.03,
                "α {alpha}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn finds_lines_not_noise() {
        let mut g = crate::noise::Gaussian::new(5);
        let mut p: Vec<f64> = (0..3000)
            .map(|_| {
                let (a, b) = (g.sample(), g.sample());
                a * a + b * b
            })
            .collect();
        p[500] = 1e3;
        p[1234] = 3e3;
        let mut s = Vec::new();
        assert_eq!(strong_peaks(&p, 1, 3000, 10, &mut s), vec![1234, 500]);
    }
}
