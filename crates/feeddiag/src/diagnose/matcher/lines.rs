//! What a record's order lines were measured at, as the matcher reports it: the
//! defect's fundamental found in the record, the slip and the speed it implies, the
//! excitation, the lines that are not the defect's, and the warnings they raise.
//!
//! # Fundamental (BPFO) from the record
//! The library's entries are simulated at an exact speed, without slip; a record is not.
//! A real bearing's defect frequency differs from the kinematic BPFO by slip and by the
//! contact angle under load (1–2 % is common), and a drive's speed readout has its own
//! error; an order `k` misplaced by `k·δ` bins is not measured at all once `k·δ`
//! approaches a bin (at 2 % and BPFO 14 Hz, order 8 is 2.3 bins off). So the
//! fundamental is searched ([`crate::features::orders::OrderPlan::measure`]): the
//! phase-free comb `S(f) = Σ_k min(|X(k·f)|²/σ_k², 20)` over the orders (each `X` the
//! Hann-windowed DFT at exactly `k·f`, a zoom DFT; the cap keeps one foreign line in one
//! order's span from making a comb), on a grid of a fifth of a bin at the highest order
//! over ±2·[`SEARCH`], refined by golden section. The fundamental moves off the
//! kinematic BPFO only when the comb is significant (`S` above the χ²₂ₖ point of
//! 10⁻³ divided by the number of independent frequencies searched, and `S` less its
//! largest term above the χ²₂₍ₖ₋₁₎ point: measured, a healthy record with a foreign
//! tone 0.8 Hz off order 8 was measured at −2.5 % slip and called a 1 mm defect,
//! development seed 9242) *and* fits
//! significantly better than at the kinematic BPFO (`S(f) − S(f_kin) > 10.83`, χ²₁ at
//! 10⁻³): a record at the exact speed is measured where the library's entries are.
//! The orders are then measured at `f`, whose phases referred to the fundamental's do
//! not depend on `f` to first order (a frequency error shifts every order's phase by
//! `k` times the fundamental's, which the reference removes).
//!
//! The speed the matcher interpolates the library at is the one `f` implies
//! (`ω·f/f_kin`): right for a speed readout's error; for slip (the speed right, the
//! defect frequency off) it is off by the slip, and the library's order lines change
//! little with speed (their relative lines depend on `k·BPFO·τ`, independent of it).
//! `slip_percent` is `100·(f/f_kin − 1)`: it cannot tell a speed error from slip; a
//! tachometer or the shaft's own line can.
//!
//! Beyond the search range (a comb whose best point lies between ±3 % and ±6 %, or two
//! or more strong lines on the orders of one fundamental there), the lines are measured
//! at the kinematic BPFO and the estimate is `no_match`, with a warning naming the speed
//! given and the one the lines imply. Beyond ±6 %, or for a defect too weak to make a
//! significant comb, nothing is found: the record is matched at the kinematic BPFO as
//! given; a lone strong line within ±6 % of an order masks it with a warning that names
//! the speed it would imply if it were the defect's. Measured (eval, 20 dB, the speed
//! 5 % off, fresh seed 9212, 200 defects): before the strong lines' comb, 171 `no_match`
//! with the speed warning and 29 called healthy with their own lines taken for foreign;
//! with it, 200 of 200 `no_match` with the speed warning.
//!
//! Without any speed, [`super::speed`] estimates it from the defect's comb (tacholess).
//!
//! # Lines that are not the defect's
//! Strong narrow lines (20 dB above their local floor) up to a dozen bins beyond the
//! highest order, that are neither within half a bin of an order of the fundamental nor
//! a sideband `e·h ± m·f` of the excitation (`h ≤ 3`, `|m| ≤ 12`), are foreign: named
//! `mains` (a harmonic of 50 or 60 Hz), `shaft` (1×, 2×) or `foreign`; subtracted before
//! the orders are measured (their Hann sidelobes would leak into orders a few bins
//! away), and an order within two bins of one is not used (`NaN`, and a warning naming
//! it). A mains or shaft harmonic within half a bin of an order masks it too; an
//! unnamed line on an order (within half a bin) cannot be told from the order's own.
//!
//! # Noise
//! Each order's noise is its local floor ([`crate::features::floor`]) where that stands
//! more than 1.5 times above the global (white) estimate, else the global one: a floor
//! that follows 1/f noise and resonances, without the local estimate's ±25 % scatter
//! when the noise is white.

use serde::Serialize;

use super::OperatingPoint;
use crate::features::orders::{ForeignLine, LineKind, Measurement, SearchOutcome};

/// Relative half-width of the search of the defect's fundamental: ±3 %.
pub const SEARCH: f64 = 0.03;

/// What a record's order lines were measured at (module documentation).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LineReport {
    /// The defect's fundamental the orders were measured at (BPFO, measured), Hz.
    pub bpfo_hz: f64,
    /// The kinematic BPFO of the speed given, Hz.
    pub kinematic_bpfo_hz: f64,
    /// `100·(bpfo_hz/kinematic_bpfo_hz − 1)`: slip, or the speed's error.
    pub slip_percent: f64,
    /// The shaft speed `bpfo_hz` implies, rad/s (the library is interpolated at it).
    pub implied_speed_rad_s: f64,
    /// The same, rpm.
    pub implied_speed_rpm: f64,
    /// How the search ended.
    pub search: SearchOutcome,
    /// Where the comb was best within twice the search range, Hz.
    pub best_bpfo_hz: f64,
    /// The excitation used, Hz (given or found; `None`: none).
    pub excitation_hz: Option<f64>,
    /// Whether it was found in the record.
    pub excitation_found: bool,
    /// The lines that are not the defect's (excitation harmonics included).
    pub lines: Vec<ForeignLine>,
    /// Orders not used because a line that is not the defect's falls on them.
    pub masked_orders: Vec<u32>,
    /// What the lines warn of.
    pub warnings: Vec<String>,
}

const RPM: f64 = 60.0 / (2.0 * std::f64::consts::PI);

/// The report of a measurement made at `op`.
pub(super) fn report(m: &Measurement, op: &OperatingPoint, search: f64) -> LineReport {
    let f = &m.fundamental;
    let ratio = f.hz / f.kinematic_hz;
    let implied = op.speed_rad_s * ratio;
    let mut warnings = Vec::new();
    if f.outcome == SearchOutcome::Beyond {
        let pct = 100.0 * (f.best_hz / f.kinematic_hz - 1.0);
        let w2 = op.speed_rad_s * f.best_hz / f.kinematic_hz;
        warnings.push(format!(
            "the defect's lines lie at {:.3} Hz, {pct:+.1} % from the BPFO of the speed given ({:.3} rad/s, {:.1} rpm), beyond the ±{:.0} % searched: the speed given is wrong (the lines imply {w2:.3} rad/s, {:.1} rpm) or they are not this bearing's; no size is given",
            f.best_hz,
            op.speed_rad_s,
            op.speed_rad_s * RPM,
            100.0 * search,
            w2 * RPM
        ));
    }
    let mut masked: Vec<u32> = Vec::new();
    for l in &m.lines {
        if let Some(k) = l.masks_order {
            if !masked.contains(&k) {
                masked.push(k);
            }
            if !matches!(l.kind, LineKind::Excitation | LineKind::Sideband) {
                // A lone foreign line near an order may be that order itself at another
                // speed (a comb of two or more is taken for the defect's, features::orders):
                // name the speed it would imply.
                let rel = l.frequency_hz / (f64::from(k) * f.hz) - 1.0;
                let speed_note = if l.kind == LineKind::Foreign && rel.abs() <= 2.0 * search {
                    let w = op.speed_rad_s * (1.0 + rel) * f.hz / f.kinematic_hz;
                    format!(
                        " (or it is the defect's own order {k} and the speed given, {:.3} rad/s, is {:+.1} % off: it would imply {w:.3} rad/s, {:.1} rpm)",
                        op.speed_rad_s,
                        -100.0 * rel / (1.0 + rel),
                        w * RPM
                    )
                } else {
                    String::new()
                };
                warnings.push(format!(
                    "order {k} of BPFO ({:.2} Hz) falls on a {} line at {:.2} Hz: not used{speed_note}",
                    f64::from(k) * f.hz,
                    l.kind.name(),
                    l.frequency_hz
                ));
            }
        }
    }
    masked.sort_unstable();
    LineReport {
        bpfo_hz: f.hz,
        kinematic_bpfo_hz: f.kinematic_hz,
        slip_percent: 100.0 * (ratio - 1.0),
        implied_speed_rad_s: implied,
        implied_speed_rpm: implied * RPM,
        search: f.outcome,
        best_bpfo_hz: f.best_hz,
        excitation_hz: m.excitation_hz,
        excitation_found: m.excitation_found,
        lines: m.lines.clone(),
        masked_orders: masked,
        warnings,
    }
}

/// Whether any window's fundamental lies beyond the search range (the estimate is then
/// `no_match`, [`attach`]).
pub(super) fn beyond(reports: &[LineReport]) -> bool {
    reports.iter().any(|r| r.search == SearchOutcome::Beyond)
}

/// Attach the windows' reports to an estimate: the first window's, with every window's
/// warnings (once each); a fundamental beyond the search range in any window makes it
/// `no_match` at quality 0.
pub(super) fn attach(e: &mut super::Estimate, reports: Vec<LineReport>) {
    let beyond = beyond(&reports);
    let mut it = reports.into_iter();
    let Some(mut first) = it.next() else {
        return;
    };
    for r in it {
        for w in r.warnings {
            if !first.warnings.contains(&w) {
                first.warnings.push(w);
            }
        }
    }
    if beyond {
        // The orders were measured off the defect's lines: no size.
        e.no_match = true;
        e.match_quality = 0.0;
        e.length_mm = super::Interval::NONE;
        e.depth_mm = super::DepthInterval::NONE;
    }
    e.lines = Some(first);
}

/// Report the orders `left_out` of the fit ([`super::outliers`]) on an estimate whose
/// lines are attached: in `masked_orders`, with a warning each (`bpfo_hz` where no
/// line report says where the orders were measured).
pub(super) fn left_out(e: &mut super::Estimate, left_out: &[u32], bpfo_hz: f64) {
    let Some(r) = e.lines.as_mut() else {
        return;
    };
    let f = if r.bpfo_hz.is_finite() {
        r.bpfo_hz
    } else {
        bpfo_hz
    };
    for &k in left_out {
        if !r.masked_orders.contains(&k) {
            r.masked_orders.push(k);
        }
        r.warnings.push(format!(
            "order {k} of BPFO ({:.2} Hz) departs from every hypothesis of the library (a foreign line on the order?): left out of the fit",
            f64::from(k) * f
        ));
    }
    r.masked_orders.sort_unstable();
}

/// Say why an estimate refused by the level check ([`super::MatcherConfig::level_ok`]) is
/// not matched: a warning on its lines naming the level, the factor and the force it was
/// judged at (no warning when the level passed or was not checked).
pub(super) fn level_refused(
    e: &mut super::Estimate,
    config: &super::MatcherConfig,
    op: &OperatingPoint,
    level_name: &str,
) {
    let Some(ratio) = e.statistic.as_ref().map(|s| s.level_ratio) else {
        return;
    };
    let force_known = op.force_n.is_finite();
    if !ratio.is_finite() || config.level_ok(ratio, force_known) {
        return;
    }
    let what = if level_name == "exc_line_amp" {
        "the excitation's line"
    } else {
        "the RMS"
    };
    let at = if force_known {
        format!(
            "within {}× of the healthy entry's at F0 = {} N",
            config.level_tolerance, op.force_n
        )
    } else {
        format!(
            "at most {}× the healthy entry's at the library's force (F0 not given; give it to check the level both ways)",
            config.level_tolerance * super::UNKNOWN_FORCE_SPAN
        )
    };
    let factor = if (0.01..1e4).contains(&ratio) {
        format!("{ratio:.2}")
    } else {
        format!("{ratio:.2e}")
    };
    let w = format!(
        "the record's level ({what}) is {factor}× the healthy entry's, where {at} is expected: another sensor gain or unit (a file in mm or µm read as metres, in g read as m/s²), or another machine; not matched"
    );
    if let Some(r) = e.lines.as_mut() {
        if !r.warnings.contains(&w) {
            r.warnings.push(w);
        }
    }
}
