//! Resonances on amplitude–frequency curves: peaks with their half-power widths, typed as
//! primary, super- or sub-harmonic, fault-induced (the paper's "abnormal resonance"), or
//! jumps between neighbouring points and between the up and down branches.

use serde::{Deserialize, Serialize};

use super::sweep::{Direction, SweepPoint};

/// What a resonance is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ResonanceKind {
    /// The excitation meets a linearised natural frequency.
    Primary,
    /// n·f meets a natural frequency (f ≈ f_i/n): a super-harmonic resonance.
    Superharmonic,
    /// f/n meets a natural frequency (f ≈ n·f_i): a sub-harmonic resonance.
    Subharmonic,
    /// Absent from, or much weaker on, the healthy curve of the same machine and
    /// operating point (the paper's abnormal resonance).
    FaultInduced,
    /// A discontinuity: between neighbouring points, or where the up and down branches
    /// part.
    Jump,
    /// A peak none of the above explains.
    Other,
}

/// One resonance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Resonance {
    /// Excitation frequency, Hz.
    pub frequency_hz: f64,
    /// RMS of x there, m.
    pub rms_m: f64,
    /// Width between the half-power (1/√2 amplitude) points, Hz; `None` where the curve
    /// does not fall that far on both sides within the sweep.
    pub half_power_width_hz: Option<f64>,
    /// Type.
    pub kind: ResonanceKind,
    /// Direction of the branch it was found on.
    pub direction: Direction,
    /// The mode (1-based, ascending frequency) it belongs to, for primary, super- and
    /// sub-harmonic resonances.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mode: Option<usize>,
    /// n of a super- or sub-harmonic.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub order: Option<u32>,
    /// RMS of the healthy curve at this frequency, m, where one was computed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub healthy_rms_m: Option<f64>,
    /// For jumps: the ratio of the amplitudes on either side.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub jump_ratio: Option<f64>,
    /// Why it was typed so.
    pub explanation: String,
}

/// A band where the up and down branches differ (hysteresis).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BranchDifference {
    /// First frequency where they differ, Hz.
    pub from_hz: f64,
    /// Last frequency where they differ, Hz.
    pub to_hz: f64,
    /// Largest ratio of the two branches' RMS in the band.
    pub max_ratio: f64,
}

/// What the classifier knows about the machine.
#[derive(Debug, Clone, PartialEq)]
pub struct Context<'a> {
    /// For each mode, the range of its linearised natural frequency over the nut positions
    /// the measurement windows cover, Hz.
    pub natural_ranges_hz: Vec<[f64; 2]>,
    /// BPFO at the operating speed, Hz.
    pub bpfo_hz: f64,
    /// Frequency step of the sweep, Hz.
    pub step_hz: f64,
    /// Healthy curve of the same machine and operating point, same direction.
    pub healthy: Option<&'a [SweepPoint]>,
}

/// A peak must stand this much above the lower of its two flanking minima to count.
pub const MIN_PROMINENCE: f64 = 1.1;
/// A peak is fault-induced where it exceeds the healthy curve by this factor.
pub const FAULT_RATIO: f64 = 1.25;
/// Adjacent points whose RMS differ by this factor, and by twice as much (in log) as their
/// neighbours do, are a jump.
pub const JUMP_RATIO: f64 = 1.5;
/// Branches differ where their RMS differ by more than this fraction.
pub const BRANCH_TOL: f64 = 0.05;

fn sorted(points: &[SweepPoint]) -> Vec<&SweepPoint> {
    let mut v: Vec<&SweepPoint> = points.iter().collect();
    v.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    v
}

/// Linear interpolation of a curve's RMS at `f` (clamped at the ends).
pub fn rms_at(points: &[SweepPoint], f: f64) -> Option<f64> {
    let v = sorted(points);
    let first = v.first()?;
    if f <= first.frequency_hz {
        return Some(first.rms_m);
    }
    for w in v.windows(2) {
        if f <= w[1].frequency_hz {
            let t = (f - w[0].frequency_hz) / (w[1].frequency_hz - w[0].frequency_hz);
            return Some(w[0].rms_m + t * (w[1].rms_m - w[0].rms_m));
        }
    }
    v.last().map(|p| p.rms_m)
}

/// Local maxima of RMS with their prominence test passed, as (index into the
/// frequency-sorted curve, half-power width).
fn peaks(v: &[&SweepPoint]) -> Vec<(usize, Option<f64>)> {
    let r: Vec<f64> = v.iter().map(|p| p.rms_m).collect();
    let f: Vec<f64> = v.iter().map(|p| p.frequency_hz).collect();
    let mut out = vec![];
    for k in 1..r.len().saturating_sub(1) {
        if !(r[k] > r[k - 1] && r[k] >= r[k + 1]) {
            continue;
        }
        // Flanking minima up to a higher point on each side.
        let mut lmin = r[k];
        let mut i = k;
        while i > 0 && r[i - 1] <= r[k] {
            i -= 1;
            lmin = lmin.min(r[i]);
        }
        let mut rmin = r[k];
        let mut j = k;
        while j + 1 < r.len() && r[j + 1] <= r[k] {
            j += 1;
            rmin = rmin.min(r[j]);
        }
        if r[k] < MIN_PROMINENCE * lmin.max(rmin) {
            continue;
        }
        // Half-power points by linear interpolation.
        let half = r[k] / std::f64::consts::SQRT_2;
        let mut left = None;
        let mut i = k;
        while i > 0 && r[i - 1] <= r[k] {
            if r[i - 1] < half {
                let t = (half - r[i - 1]) / (r[i] - r[i - 1]);
                left = Some(f[i - 1] + t * (f[i] - f[i - 1]));
                break;
            }
            i -= 1;
        }
        let mut right = None;
        let mut j = k;
        while j + 1 < r.len() && r[j + 1] <= r[k] {
            if r[j + 1] < half {
                let t = (r[j] - half) / (r[j] - r[j + 1]);
                right = Some(f[j] + t * (f[j + 1] - f[j]));
                break;
            }
            j += 1;
        }
        out.push((k, left.zip(right).map(|(a, b)| b - a)));
    }
    out
}

/// Distance of `f` from a range, Hz (0 inside it).
fn distance(f: f64, range: [f64; 2]) -> f64 {
    if f < range[0] {
        range[0] - f
    } else if f > range[1] {
        f - range[1]
    } else {
        0.0
    }
}

/// Find and type the resonances of one branch.
pub fn classify(points: &[SweepPoint], ctx: &Context<'_>) -> Vec<Resonance> {
    let v = sorted(points);
    let mut out = vec![];
    for (k, width) in peaks(&v) {
        let p = v[k];
        let f = p.frequency_hz;
        let tol = |fi: f64| width.unwrap_or(0.0).max(2.0 * ctx.step_hz).max(0.03 * fi);
        let healthy = ctx.healthy.and_then(|h| rms_at(h, f));
        let mut res = Resonance {
            frequency_hz: f,
            rms_m: p.rms_m,
            half_power_width_hz: width,
            kind: ResonanceKind::Other,
            direction: p.direction,
            mode: None,
            order: None,
            healthy_rms_m: healthy,
            jump_ratio: None,
            explanation: String::new(),
        };
        // Primary: the nearest natural frequency within tolerance.
        let primary = ctx
            .natural_ranges_hz
            .iter()
            .enumerate()
            .filter(|(_, r)| distance(f, **r) <= tol(r[0]))
            .min_by(|a, b| distance(f, *a.1).total_cmp(&distance(f, *b.1)));
        if let Some((i, r)) = primary {
            res.kind = ResonanceKind::Primary;
            res.mode = Some(i + 1);
            res.explanation = format!(
                "excitation at the linearised mode {} ({:.1}–{:.1} Hz over the window's nut positions)",
                i + 1,
                r[0],
                r[1]
            );
            out.push(res);
            continue;
        }
        if let Some(h) = healthy {
            if p.rms_m >= FAULT_RATIO * h {
                res.kind = ResonanceKind::FaultInduced;
                res.explanation = format!(
                    "{:.2}× the healthy curve ({:.3e} m) at this frequency{}",
                    p.rms_m / h,
                    h,
                    combination(f, ctx)
                );
                out.push(res);
                continue;
            }
        }
        let mut harmonic = None;
        'outer: for n in 2..=5u32 {
            for (i, r) in ctx.natural_ranges_hz.iter().enumerate() {
                let nf = f64::from(n);
                if distance(f * nf, *r) <= tol(r[0]) {
                    harmonic = Some((ResonanceKind::Superharmonic, n, i, *r));
                    break 'outer;
                }
                if n <= 3 && distance(f / nf, *r) <= tol(r[0]) / nf {
                    harmonic = Some((ResonanceKind::Subharmonic, n, i, *r));
                    break 'outer;
                }
            }
        }
        if let Some((kind, n, i, r)) = harmonic {
            res.kind = kind;
            res.mode = Some(i + 1);
            res.order = Some(n);
            res.explanation = match kind {
                ResonanceKind::Superharmonic => format!(
                    "{n}·f = {:.1} Hz meets mode {} ({:.1}–{:.1} Hz)",
                    f64::from(n) * f,
                    i + 1,
                    r[0],
                    r[1]
                ),
                _ => format!(
                    "f/{n} = {:.1} Hz meets mode {} ({:.1}–{:.1} Hz)",
                    f / f64::from(n),
                    i + 1,
                    r[0],
                    r[1]
                ),
            };
        } else {
            res.explanation = format!("not near a mode or a ratio of one{}", combination(f, ctx));
        }
        out.push(res);
    }
    out.extend(jumps(&v, ctx));
    out.extend(fault_bands(&v, ctx, &out));
    out.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    out
}

/// Bands where the defective curve exceeds the healthy one by [`FAULT_RATIO`] or more
/// without a fault-induced peak of its own (the defect moves a jump, or lifts a flank):
/// one fault-induced resonance at each band's largest ratio.
fn fault_bands(v: &[&SweepPoint], ctx: &Context<'_>, found: &[Resonance]) -> Vec<Resonance> {
    let Some(h) = ctx.healthy else {
        return vec![];
    };
    let ratio: Vec<Option<f64>> = v
        .iter()
        .map(|p| {
            rms_at(h, p.frequency_hz)
                .filter(|x| *x > 0.0)
                .map(|x| p.rms_m / x)
        })
        .collect();
    let mut out = vec![];
    let mut k = 0;
    while k < v.len() {
        if ratio[k].is_none_or(|r| r < FAULT_RATIO) {
            k += 1;
            continue;
        }
        let start = k;
        while k < v.len() && ratio[k].is_some_and(|r| r >= FAULT_RATIO) {
            k += 1;
        }
        let (lo, hi) = (v[start].frequency_hz, v[k - 1].frequency_hz);
        let already = found.iter().any(|r| {
            r.kind == ResonanceKind::FaultInduced && r.frequency_hz >= lo && r.frequency_hz <= hi
        });
        if already {
            continue;
        }
        let best = (start..k)
            .max_by(|&a, &b| ratio[a].unwrap_or(0.0).total_cmp(&ratio[b].unwrap_or(0.0)))
            .unwrap_or(start);
        let p = v[best];
        let r = ratio[best].unwrap_or(0.0);
        out.push(Resonance {
            frequency_hz: p.frequency_hz,
            rms_m: p.rms_m,
            half_power_width_hz: None,
            kind: ResonanceKind::FaultInduced,
            direction: p.direction,
            mode: None,
            order: None,
            healthy_rms_m: rms_at(h, p.frequency_hz),
            jump_ratio: None,
            explanation: format!(
                "the defective curve exceeds the healthy one by up to {r:.2}× over {lo:.1}–{hi:.1} Hz{}",
                combination(p.frequency_hz, ctx)
            ),
        });
    }
    out
}

/// A combination n·f ± k·BPFO that meets a mode, as text, if one lies within 2 % of it.
fn combination(f: f64, ctx: &Context<'_>) -> String {
    if ctx.bpfo_hz <= 0.0 {
        return String::new();
    }
    let mut best: Option<(f64, u32, i32, usize)> = None;
    for n in 1..=3u32 {
        for k in -8..=8i32 {
            if k == 0 {
                continue;
            }
            let c = f64::from(n) * f + f64::from(k) * ctx.bpfo_hz;
            for (i, r) in ctx.natural_ranges_hz.iter().enumerate() {
                let d = distance(c, *r) / r[0];
                if d < 0.02 && best.is_none_or(|b| d < b.0) {
                    best = Some((d, n, k, i));
                }
            }
        }
    }
    match best {
        Some((_, n, k, i)) => {
            let nf = if n == 1 {
                "f".to_string()
            } else {
                format!("{n}·f")
            };
            let sign = if k > 0 { '+' } else { '−' };
            format!("; {nf} {sign} {}·BPFO meets mode {}", k.abs(), i + 1)
        }
        None => String::new(),
    }
}

/// Jumps between neighbouring points of one branch.
fn jumps(v: &[&SweepPoint], _ctx: &Context<'_>) -> Vec<Resonance> {
    let lr: Vec<f64> = v
        .windows(2)
        .map(|w| (w[1].rms_m.max(f64::MIN_POSITIVE) / w[0].rms_m.max(f64::MIN_POSITIVE)).ln())
        .collect();
    let mut out = vec![];
    for i in 0..lr.len() {
        let a = lr[i].abs();
        if a < JUMP_RATIO.ln() {
            continue;
        }
        let before = if i > 0 { lr[i - 1].abs() } else { 0.0 };
        let after = if i + 1 < lr.len() {
            lr[i + 1].abs()
        } else {
            0.0
        };
        if a < 2.0 * before || a < 2.0 * after {
            continue;
        }
        let (lo, hi) = (v[i], v[i + 1]);
        let up = lr[i] > 0.0;
        out.push(Resonance {
            frequency_hz: 0.5 * (lo.frequency_hz + hi.frequency_hz),
            rms_m: lo.rms_m.max(hi.rms_m),
            half_power_width_hz: None,
            kind: ResonanceKind::Jump,
            direction: lo.direction,
            mode: None,
            order: None,
            healthy_rms_m: None,
            jump_ratio: Some(a.exp()),
            explanation: format!(
                "the amplitude jumps {} by {:.2}× between {:.2} and {:.2} Hz",
                if up { "up" } else { "down" },
                a.exp(),
                lo.frequency_hz,
                hi.frequency_hz
            ),
        });
    }
    out
}

/// Bands where the up and down branches differ by more than [`BRANCH_TOL`], and a jump
/// resonance at each band's edges.
pub fn branch_differences(
    up: &[SweepPoint],
    down: &[SweepPoint],
) -> (Vec<BranchDifference>, Vec<Resonance>) {
    let u = sorted(up);
    let d = sorted(down);
    let mut bands: Vec<BranchDifference> = vec![];
    let mut open: Option<BranchDifference> = None;
    for (a, b) in u.iter().zip(d.iter()) {
        if (a.frequency_hz - b.frequency_hz).abs() > 1e-9 {
            continue;
        }
        let hi = a.rms_m.max(b.rms_m);
        let lo = a.rms_m.min(b.rms_m).max(f64::MIN_POSITIVE);
        let differ = hi > 0.0 && (hi - lo) / hi > BRANCH_TOL;
        match (&mut open, differ) {
            (Some(band), true) => {
                band.to_hz = a.frequency_hz;
                band.max_ratio = band.max_ratio.max(hi / lo);
            }
            (None, true) => {
                open = Some(BranchDifference {
                    from_hz: a.frequency_hz,
                    to_hz: a.frequency_hz,
                    max_ratio: hi / lo,
                })
            }
            (Some(_), false) => bands.extend(open.take()),
            (None, false) => {}
        }
    }
    bands.extend(open);
    let mut jumps = vec![];
    for b in &bands {
        for (f, dir) in [(b.from_hz, Direction::Down), (b.to_hz, Direction::Up)] {
            let rms = rms_at(up, f)
                .unwrap_or(0.0)
                .max(rms_at(down, f).unwrap_or(0.0));
            jumps.push(Resonance {
                frequency_hz: f,
                rms_m: rms,
                half_power_width_hz: None,
                kind: ResonanceKind::Jump,
                direction: dir,
                mode: None,
                order: None,
                healthy_rms_m: None,
                jump_ratio: Some(b.max_ratio),
                explanation: format!(
                    "up and down branches differ from {:.2} to {:.2} Hz (up to {:.2}×): hysteresis; the {} branch jumps here",
                    b.from_hz,
                    b.to_hz,
                    b.max_ratio,
                    if dir == Direction::Up { "up" } else { "down" }
                ),
            });
        }
    }
    (bands, jumps)
}
