//! [`OrderPlan::measure`]: a record's order lines with the fundamental searched near the
//! kinematic BPFO, the excitation found, foreign lines named, subtracted and masked, and
//! each order's noise from its local floor (the module docs of [`super`]).

use serde::Serialize;

use super::zoom::ZoomPlan;
use super::{OrderLine, OrderPlan, Samples, RESEED};
use crate::signal::SignalError;

/// What a line that is not the defect's is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LineKind {
    /// The harmonic excitation or one of its first three harmonics.
    Excitation,
    /// Within a bin of a harmonic of 50 Hz or 60 Hz.
    Mains,
    /// Within a bin of the shaft's 1× or 2×.
    Shaft,
    /// Any other strong narrow line.
    Foreign,
    /// A line where the model puts one of its own (a sideband of the excitation at the
    /// defect's or the shaft's frequency, an order's shaft sideband), reported only when
    /// it masks an order.
    Sideband,
}

impl LineKind {
    /// `excitation`, `mains`, `shaft` or `foreign`.
    pub fn name(self) -> &'static str {
        match self {
            LineKind::Excitation => "excitation",
            LineKind::Mains => "mains",
            LineKind::Shaft => "shaft",
            LineKind::Foreign => "foreign",
            LineKind::Sideband => "sideband",
        }
    }
}

/// A line of the window that is not one of the defect's orders.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ForeignLine {
    /// Frequency, Hz (refined to a small fraction of a bin).
    pub frequency_hz: f64,
    /// Amplitude, in the record's units.
    pub amplitude: f64,
    /// What it is taken for.
    pub kind: LineKind,
    /// The order it masks (within two bins of it), if any.
    pub masks_order: Option<u32>,
}

/// How the fundamental search ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SearchOutcome {
    /// No search asked for: the lines at the kinematic frequency.
    NotSearched,
    /// The record's lines are not significantly better fitted off the kinematic
    /// frequency (or are not there at all): the lines at the kinematic frequency.
    Kinematic,
    /// A comb of lines significantly better fitted within the search range.
    Found,
    /// The best comb lies beyond the search range (in the doubled range): the lines are
    /// measured at the kinematic frequency, and the diagnosis should not be trusted.
    Beyond,
}

/// The defect's fundamental as measured ([`OrderPlan::measure`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Fundamental {
    /// The kinematic frequency (the given speed's BPFO), Hz.
    pub kinematic_hz: f64,
    /// The frequency the orders were measured at, Hz.
    pub hz: f64,
    /// The comb's maximum over the doubled search range, Hz.
    pub best_hz: f64,
    /// The capped comb statistic at `best_hz`.
    pub statistic: f64,
    /// The comb statistic at the kinematic frequency.
    pub kinematic_statistic: f64,
    /// The significance threshold the statistic was held to.
    pub threshold: f64,
    /// How the search ended.
    pub outcome: SearchOutcome,
}

/// What [`OrderPlan::measure`] may look for. `Default`: nothing (the lines at the given
/// frequency, as [`OrderPlan::lines_without`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MeasureOptions {
    /// Relative half-width of the fundamental's search (0.03: ±3 %); 0: no search.
    pub search: f64,
    /// The excitation's frequency, Hz, when known.
    pub excitation_hz: Option<f64>,
    /// Look for the excitation among the strong lines in this band, Hz, when it is not
    /// known.
    pub find_excitation: Option<(f64, f64)>,
    /// Find, subtract and mask strong lines that are not the defect's.
    pub foreign_lines: bool,
    /// The noise of each order from the local floor ([`crate::features::floor`]).
    pub local_noise: bool,
    /// The shaft frequency, Hz (to name its lines).
    pub shaft_hz: Option<f64>,
}

/// What [`OrderPlan::measure`] found besides the lines.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Measurement {
    /// The fundamental.
    pub fundamental: Fundamental,
    /// The excitation's frequency used (given or found), Hz; `None`: none.
    pub excitation_hz: Option<f64>,
    /// Whether that excitation was found in the window (not given).
    pub excitation_found: bool,
    /// The noise `σ_c` of one component of each order's line (`orders` values).
    pub noise: Vec<f64>,
    /// The global (white) estimate of `σ_c` ([`OrderPlan::component_noise`]).
    pub global_noise: f64,
    /// The lines found that are not the defect's.
    pub lines: Vec<ForeignLine>,
}

/// Cap of one order's contribution to the comb statistic (`|X_k|²/σ_k²`): one foreign
/// line in the search span of one order cannot make a comb on its own.
pub const COMB_CAP: f64 = 20.0;

/// The comb's maximum must beat the kinematic frequency's statistic by this (the 10⁻³
/// point of χ²₁) to move the fundamental.
pub const COMB_IMPROVEMENT: f64 = 10.83;

/// A line this close to a harmonic of 50 or 60 Hz is taken for mains, Hz.
pub const MAINS_TOLERANCE_HZ: f64 = 0.1;

/// Strong lines examined at most.
pub(super) const MAX_PEAKS: usize = 32;

/// Whether `f` (Hz) is within [`MAINS_TOLERANCE_HZ`] of one of the first 20 harmonics
/// of 50 Hz or 60 Hz.
fn is_mains(f: f64) -> bool {
    (1..=20).any(|m| {
        let m = f64::from(m);
        (f - 50.0 * m).abs() <= MAINS_TOLERANCE_HZ || (f - 60.0 * m).abs() <= MAINS_TOLERANCE_HZ
    })
}

/// A line this close to the order of a fundamental counts as on it, bins (the strong
/// lines are refined to a few hundredths of a bin).
const LINE_ON_ORDER_BINS: f64 = 0.3;

/// The common fundamental of the strong lines `peaks` (frequency, amplitude), if two or
/// more of them (not within two bins of a `known` line, and passing `candidate`) lie on
/// orders `1..=k_max + 1` of one fundamental in `range` and at least one of them is more
/// than a bin off its order of `base_hz` (lines on the kinematic orders say nothing about
/// another fundamental). The fundamental is the least-squares fit `Σ m f / Σ m²` over
/// its lines; the family with the most lines wins, then the strongest. `df` is the bin.
fn lines_fundamental(
    peaks: &[(f64, f64)],
    known: &[f64],
    base_hz: f64,
    range: (f64, f64),
    k_max: f64,
    df: f64,
    candidate: impl Fn(f64) -> bool,
) -> Option<f64> {
    let cand: Vec<(f64, f64)> = peaks
        .iter()
        .copied()
        .filter(|&(f, a)| {
            f.is_finite()
                && a.is_finite()
                && f < (k_max + 1.5) * range.1
                && known.iter().all(|&g| (f - g).abs() > 2.0 * df)
                && candidate(f)
        })
        .collect();
    let tol = LINE_ON_ORDER_BINS * df;
    // The lines on orders of `g`: (order, frequency, amplitude), one per order (the
    // nearest).
    let support = |g: f64| -> Vec<(f64, f64, f64)> {
        let mut s: Vec<(f64, f64, f64)> = Vec::new();
        for &(f, a) in &cand {
            let m = (f / g).round();
            if m < 1.0 || m > k_max + 1.0 || (f - m * g).abs() > tol {
                continue;
            }
            match s.iter_mut().find(|e| e.0 == m) {
                Some(e) if (f - m * g).abs() < (e.1 - m * g).abs() => *e = (m, f, a),
                Some(_) => {}
                None => s.push((m, f, a)),
            }
        }
        s
    };
    let mut best: Option<(usize, f64, f64)> = None;
    for &(f, _) in &cand {
        for k in 1..=(k_max as u32 + 1) {
            let g0 = f / f64::from(k);
            if !(range.0..=range.1).contains(&g0) {
                continue;
            }
            let s0 = support(g0);
            if s0.len() < 2 {
                continue;
            }
            let g = s0.iter().map(|e| e.0 * e.1).sum::<f64>()
                / s0.iter().map(|e| e.0 * e.0).sum::<f64>();
            let s1 = support(g);
            if s1.len() < 2 || !(range.0..=range.1).contains(&g) {
                continue;
            }
            if !s1.iter().any(|e| (e.1 - e.0 * base_hz).abs() > 0.5 * df) {
                continue;
            }
            let strength: f64 = s1.iter().map(|e| e.2).sum();
            if best.is_none_or(|(n, _, a)| s1.len() > n || (s1.len() == n && strength > a)) {
                best = Some((s1.len(), g, strength));
            }
        }
    }
    best.map(|(_, g, _)| g)
}

/// Golden-section maximisation of `g` on `[a, b]`: the point and its value.
pub(crate) fn golden_max(
    mut a: f64,
    mut b: f64,
    iters: usize,
    g: &mut dyn FnMut(f64) -> f64,
) -> (f64, f64) {
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let mut c = b - r * (b - a);
    let mut d = a + r * (b - a);
    let (mut gc, mut gd) = (g(c), g(d));
    for _ in 0..iters {
        if gc >= gd {
            b = d;
            d = c;
            gd = gc;
            c = b - r * (b - a);
            gc = g(c);
        } else {
            a = c;
            c = d;
            gc = gd;
            d = a + r * (b - a);
            gd = g(d);
        }
    }
    if gc >= gd {
        (c, gc)
    } else {
        (d, gd)
    }
}

impl OrderPlan {
    /// Subtract the line at `f` (estimated on `x` itself) from `x` (zero mean).
    pub(super) fn subtract(&self, x: &mut [f64], f: f64, fs: f64) {
        let (re, im) = self.line(x, 0.0, f, fs);
        // x_n ≈ |X| cos(ωn + arg X) = Re X cos ωn − Im X sin ωn, with the sign of the
        // DFT's e^{−iωn}: X = Σ … (cos ωn − i sin ωn), so a·cos(ωn + φ) gives
        // X = a e^{iφ}. The phasor e^{iωn} turned sample by sample, formed exactly at
        // the start of every block of `RESEED` samples.
        let w = 2.0 * std::f64::consts::PI * f / fs;
        let (s1, c1) = w.sin_cos();
        for (b, block) in x.chunks_mut(RESEED).enumerate() {
            let (mut s, mut c) = (w * (b * RESEED) as f64).sin_cos();
            for v in block {
                *v -= re * c - im * s;
                let c2 = c * c1 - s * s1;
                s = s * c1 + c * s1;
                c = c2;
            }
        }
    }

    /// The power spectrum `|X_i|²` of zero-mean `x`, into `self.power`.
    pub(super) fn power_of(&mut self, x: &[f64]) -> Result<(), SignalError> {
        let a = self.spectrum.process(x)?;
        self.power.clear();
        self.power.extend(a.iter().map(|v| v * v));
        Ok(())
    }

    /// The lines of orders `1..=orders` of a defect whose kinematic fundamental is
    /// `base_hz`, in window `x` at `fs`, with the fundamental searched, the excitation
    /// found, foreign lines masked and the noise of each order measured as `opts` asks
    /// (module documentation). `cleaned` is scratch; the lines go into `out`.
    ///
    /// # Errors
    /// [`SignalError`] for another length than planned.
    #[allow(clippy::too_many_lines, clippy::too_many_arguments)]
    pub fn measure(
        &mut self,
        x: &[f64],
        fs: f64,
        base_hz: f64,
        orders: u32,
        opts: &MeasureOptions,
        cleaned: &mut Vec<f64>,
        out: &mut Vec<OrderLine>,
    ) -> Result<Measurement, SignalError> {
        let global_noise = self.component_noise(x)?;
        let n = x.len().min(self.window.len());
        let df = fs / n.max(1) as f64;
        let nyq = 0.5 * fs;
        let mean = x[..n].iter().sum::<f64>() / n.max(1) as f64;
        cleaned.clear();
        cleaned.extend(x[..n].iter().map(|v| v - mean));
        let first = (1.0 / df).ceil().max(1.0) as usize;
        let last = (n / 2).max(first + 1);
        let k_max = f64::from(orders.max(1));
        let s = opts.search.max(0.0);
        let span = 2.0 * s;
        // The band where lines matter: leakage reaches a dozen bins.
        let top = ((k_max + 1.0) * base_hz * (1.0 + span) + 12.0 * df).min(nyq);
        let exc_top = opts
            .find_excitation
            .map_or(0.0, |(_, hi)| hi * 1.02 + 2.0 * df);
        let mut peaks: Vec<(f64, f64)> = Vec::new();
        if opts.foreign_lines || (opts.excitation_hz.is_none() && opts.find_excitation.is_some()) {
            self.power_of(cleaned)?;
            let hi_bin = ((top.max(exc_top) / df).ceil() as usize).min(last);
            let mut scratch = std::mem::take(&mut self.scratch);
            let bins = super::super::floor::strong_peaks(
                &self.power,
                first,
                hi_bin,
                MAX_PEAKS,
                &mut scratch,
            );
            self.scratch = scratch;
            let mut tapered = std::mem::take(&mut self.tapered);
            self.taper(cleaned, 0.0, &mut tapered);
            for i in bins {
                let c = i as f64 * df;
                let (f, a2) = golden_max(c - 0.6 * df, c + 0.6 * df, 24, &mut |f| {
                    let (re, im) = self.line_of(Samples::Tapered(&tapered), f, fs);
                    re * re + im * im
                });
                peaks.push((f, a2.sqrt()));
            }
            self.tapered = tapered;
        }
        // The excitation: given, or the strongest line in its band that is not an order
        // line (one near an order counts if ten times its neighbouring orders).
        let mut excitation_found = false;
        let excitation = match (opts.excitation_hz, opts.find_excitation) {
            (Some(e), _) => Some(e),
            (None, Some((lo, hi))) => {
                let near_order = |f: f64| {
                    let k = (f / base_hz).round().max(1.0);
                    ((f - k * base_hz).abs() <= k * base_hz * span + 2.0 * df).then_some(k)
                };
                let mut best: Option<(f64, f64)> = None;
                for &(f, a) in &peaks {
                    if f < lo * 0.98 || f > hi * 1.02 {
                        continue;
                    }
                    if let Some(k) = near_order(f) {
                        let nb = [k - 1.0, k + 1.0]
                            .iter()
                            .filter(|&&m| m >= 1.0)
                            .map(|&m| {
                                let (re, im) = self.line(cleaned, 0.0, m * base_hz, fs);
                                re.hypot(im)
                            })
                            .fold(0.0, f64::max);
                        if a < 10.0 * nb {
                            continue;
                        }
                    }
                    if best.is_none_or(|(_, b)| a > b) {
                        best = Some((f, a));
                    }
                }
                excitation_found = best.is_some();
                best.map(|(f, _)| f)
            }
            (None, None) => None,
        };
        let known: Vec<f64> = excitation
            .map(|e| {
                (1..=3)
                    .map(|m| f64::from(m) * e)
                    .filter(|&f| f.is_finite() && f > 2.0 * df && f < nyq - 2.0 * df)
                    .collect()
            })
            .unwrap_or_default();
        for &f in &known {
            self.subtract(cleaned, f, fs);
        }
        // The global floor, for the comb and as the floor's lower bound.
        let g2 = global_noise * global_noise;
        // The fundamental.
        let mut fundamental = Fundamental {
            kinematic_hz: base_hz,
            hz: base_hz,
            best_hz: base_hz,
            statistic: f64::NAN,
            kinematic_statistic: f64::NAN,
            threshold: f64::NAN,
            outcome: SearchOutcome::NotSearched,
        };
        if s > 0.0 && base_hz.is_finite() && base_hz > 0.0 {
            // Orders whose whole span stays clear of the known lines and below Nyquist.
            let used: Vec<f64> = (1..=orders)
                .map(f64::from)
                .filter(|&k| {
                    let (a, b) = (k * base_hz * (1.0 - span), k * base_hz * (1.0 + span));
                    b < nyq - 2.0 * df
                        && known.iter().all(|&g| g < a - 2.0 * df || g > b + 2.0 * df)
                })
                .collect();
            if let Some(&kt) = used.last() {
                // The noise of each used order: the local floor at its kinematic place
                // (when asked), else the global one.
                let var: Vec<f64> = if opts.local_noise {
                    self.power_of(cleaned)?;
                    let excl: Vec<f64> = known
                        .iter()
                        .copied()
                        .chain(peaks.iter().map(|p| p.0))
                        .collect();
                    let mut scratch = std::mem::take(&mut self.scratch);
                    let v = used
                        .iter()
                        .map(|&k| {
                            let f = k * base_hz;
                            // The whole span of this order is signal.
                            let mut ex = excl.clone();
                            ex.push(f * (1.0 - span));
                            ex.push(f * (1.0 + span));
                            ex.push(f);
                            super::super::floor::coloured_variance(
                                &self.power,
                                df,
                                f,
                                &ex,
                                first,
                                last,
                                &mut scratch,
                                g2,
                            )
                            .unwrap_or(g2)
                        })
                        .collect();
                    self.scratch = scratch;
                    v
                } else {
                    vec![g2; used.len()]
                };
                // The comb's lines: every used order in one pass over the samples,
                // tapered once.
                let mut tapered = std::mem::take(&mut self.tapered);
                self.taper(cleaned, 0.0, &mut tapered);
                let mut zoom = match self.zoom.take() {
                    Some(z) => z,
                    None => ZoomPlan::new(n)?,
                };
                zoom.load(&tapered)?;
                let (mut freqs, mut xs) = (Vec::with_capacity(used.len()), Vec::new());
                // The capped comb at `f` and its largest term.
                let mut comb_terms = |f: f64| -> (f64, f64) {
                    freqs.clear();
                    freqs.extend(used.iter().map(|&k| k * f));
                    self.lines_at(Samples::Tapered(&tapered), &freqs, fs, &mut xs);
                    xs.iter()
                        .zip(&var)
                        .fold((0.0, 0.0), |(sum, big), (&(re, im), &v)| {
                            let t = ((re * re + im * im) / v.max(f64::MIN_POSITIVE)).min(COMB_CAP);
                            (sum + t, f64::max(big, t))
                        })
                };
                // The same comb from the zoom DFT of the tapered window ([`ZoomPlan`]:
                // every line from one padded FFT, to about 1e-14 of the window's energy),
                // for the grid and the golden section; the values the decisions rest on
                // (the grid's best, the refined best, the kinematic frequency's) are
                // the exact kernel's.
                let gain = self.gain;
                let mut approx = |f: f64| -> f64 {
                    used.iter().zip(&var).fold(0.0, |sum, (&k, &v)| {
                        let (re, im) = zoom.line(k * f, fs);
                        let (re, im) = (re * gain, im * gain);
                        sum + ((re * re + im * im) / v.max(f64::MIN_POSITIVE)).min(COMB_CAP)
                    })
                };
                let (lo, hi) = (base_hz * (1.0 - span), base_hz * (1.0 + span));
                let step = 0.2 * df / kt;
                let steps = (((hi - lo) / step).ceil() as usize).max(2);
                let mut best = (base_hz, f64::NEG_INFINITY);
                for i in 0..=steps {
                    let f = lo + (hi - lo) * i as f64 / steps as f64;
                    let v = approx(f);
                    if v > best.1 {
                        best = (f, v);
                    }
                }
                let (bf, _) = golden_max(
                    (best.0 - step).max(lo),
                    (best.0 + step).min(hi),
                    16,
                    &mut approx,
                );
                let best = (best.0, comb_terms(best.0).0);
                let bv = comb_terms(bf).0;
                let (bf, bv) = if bv >= best.1 { (bf, bv) } else { best };
                let kin = comb_terms(base_hz).0;
                // The comb at its best without its largest term: a foreign line within
                // the span of one order (capped at `COMB_CAP`) and the noise peaks of the
                // other orders, picked by the search, make no comb (a defect changes many
                // orders; detection holds the healthy entry to the same rule).
                let robust = bv - comb_terms(bf).1;
                let looks = (2.0 * span * base_hz * kt / df).max(1.0);
                let threshold =
                    crate::numeric::gamma::chi2_isf(2.0 * used.len() as f64, 1e-3 / looks);
                let robust_threshold = crate::numeric::gamma::chi2_isf(
                    2.0 * (used.len().saturating_sub(1)).max(1) as f64,
                    1e-3 / looks,
                );
                // A best comb on the edge of the doubled range is no located line: it
                // may lie anywhere beyond.
                let interior = (bf - lo) > 1.5 * step && (hi - bf) > 1.5 * step;
                let outcome =
                    if bv > threshold && robust > robust_threshold && bv - kin > COMB_IMPROVEMENT {
                        if (bf / base_hz - 1.0).abs() <= s {
                            SearchOutcome::Found
                        } else if interior {
                            SearchOutcome::Beyond
                        } else {
                            SearchOutcome::Kinematic
                        }
                    } else {
                        SearchOutcome::Kinematic
                    };
                // The strong lines themselves: two or more on the orders of one
                // fundamental in the doubled range, off the kinematic orders, are the
                // defect's comb. The capped comb is flat over the span where its strong
                // orders stay within their main lobes, so its maximum can sit anywhere
                // on that plateau (on the range's edge, or where only two orders make
                // it barely better than the kinematic BPFO, whose main lobes still hold
                // them); the lines' own frequencies place it to a fraction of a bin.
                let sh = opts.shaft_hz.unwrap_or(f64::NAN);
                let from_lines =
                    lines_fundamental(&peaks, &known, base_hz, (lo, hi), k_max, df, |f| {
                        // A shaft frequency not given (NaN) names nothing.
                        let shaft = sh.is_finite()
                            && ((f - sh).abs() <= 0.3 * df || (f - 2.0 * sh).abs() <= 0.3 * df);
                        !is_mains(f) && !shaft
                    });
                let (outcome, bf, bv) = match from_lines {
                    Some(fl) if (fl / base_hz - 1.0).abs() > s => {
                        // Beyond the search: no size at any comb statistic (a wrong speed
                        // makes the defect's strong lines look foreign otherwise).
                        (SearchOutcome::Beyond, fl, comb_terms(fl).0)
                    }
                    Some(fl) if outcome != SearchOutcome::Found => {
                        // Strong lines more than half a bin off the kinematic orders are
                        // no noise to stay put against: significance alone moves it.
                        let vl = comb_terms(fl).0;
                        if vl > threshold {
                            (SearchOutcome::Found, fl, vl)
                        } else {
                            (outcome, bf, bv)
                        }
                    }
                    Some(fl) if (fl - bf).abs() > 0.5 * df / kt => {
                        // The comb found a point of its plateau; the strong lines place
                        // the fundamental there to a fraction of a bin, unless their comb
                        // is significantly worse than the plateau's best (two foreign
                        // lines that happen to lie on two orders of some frequency).
                        // Measured: a 7.2 mm triangle, the speed 1.5 % off, measured at
                        // −2.7 % with its orders 3, 5 and 7 taken for foreign lines
                        // (development seed 9245).
                        let vl = comb_terms(fl).0;
                        if vl > threshold && vl > bv - COMB_IMPROVEMENT {
                            (SearchOutcome::Found, fl, vl)
                        } else {
                            (outcome, bf, bv)
                        }
                    }
                    _ => (outcome, bf, bv),
                };
                self.tapered = tapered;
                self.zoom = Some(zoom);
                fundamental = Fundamental {
                    kinematic_hz: base_hz,
                    hz: if outcome == SearchOutcome::Found {
                        bf
                    } else {
                        base_hz
                    },
                    best_hz: bf,
                    statistic: bv,
                    kinematic_statistic: kin,
                    threshold,
                    outcome,
                };
            } else {
                fundamental.outcome = SearchOutcome::Kinematic;
            }
        }
        let f0 = fundamental.hz;
        // Beyond the search the orders are measured at the kinematic frequency, but the
        // strong lines are the defect's at the comb's best: classified against it.
        let f_lines = if fundamental.outcome == SearchOutcome::Beyond {
            fundamental.best_hz
        } else {
            f0
        };
        // The lines: the excitation's, and the strong ones that are neither an order of
        // f0 (within half a bin) nor a sideband of the excitation.
        let mut lines: Vec<ForeignLine> = Vec::new();
        for &g in &known {
            lines.push(ForeignLine {
                frequency_hz: g,
                amplitude: f64::NAN,
                kind: LineKind::Excitation,
                masks_order: None,
            });
        }
        if opts.foreign_lines {
            let sh = opts.shaft_hz.unwrap_or(f64::NAN);
            let named = |f: f64| -> LineKind {
                let near = |h: f64| (f - h).abs() <= 0.3 * df;
                if is_mains(f) {
                    LineKind::Mains
                } else if near(sh) || near(2.0 * sh) {
                    LineKind::Shaft
                } else {
                    LineKind::Foreign
                }
            };
            for &(f, a) in &peaks {
                if f > top || known.iter().any(|&g| (f - g).abs() <= 2.0 * df) {
                    continue;
                }
                let k = (f / f_lines).round();
                let on_order = k >= 1.0 && (f - k * f_lines).abs() <= 0.5 * df;
                // The model's own lines besides the orders: the excitation's sidebands at
                // the defect's orders and at the shaft's 1× and 2×, and the orders'
                // shaft sidebands.
                let near = |h: f64| (f - h).abs() <= 0.3 * df;
                let sideband = known.iter().any(|&g| {
                    let m = ((f - g) / f_lines).round();
                    (m != 0.0 && m.abs() <= 12.0 && near(g + m * f_lines))
                        || [-2.0, -1.0, 1.0, 2.0].iter().any(|&n| near(g + n * sh))
                }) || (k >= 1.0
                    && [-2.0, -1.0, 1.0, 2.0].iter().any(|&n| {
                        near(k * f_lines + n * sh) || near((k + 1.0) * f_lines + n * sh)
                    }));
                let kind = named(f);
                if on_order && kind == LineKind::Foreign {
                    continue;
                }
                // A sideband is the model's own line (the library has it too), but one
                // within two bins of a measured order cannot be told from a foreign line
                // there: it masks the order (without a warning), and is not subtracted.
                let kind = if sideband && kind == LineKind::Foreign {
                    let near_order = k >= 1.0 && k <= k_max && (f - k * f_lines).abs() <= 2.0 * df;
                    if !near_order {
                        continue;
                    }
                    LineKind::Sideband
                } else {
                    kind
                };
                lines.push(ForeignLine {
                    frequency_hz: f,
                    amplitude: a,
                    kind,
                    masks_order: None,
                });
            }
            // Subtract the lines that are not orders (one on an order cannot be: it is
            // only masked).
            for l in lines
                .iter()
                .filter(|l| !matches!(l.kind, LineKind::Excitation | LineKind::Sideband))
            {
                let k = (l.frequency_hz / f_lines).round();
                if !(k >= 1.0 && (l.frequency_hz - k * f_lines).abs() <= 0.5 * df) {
                    self.subtract(cleaned, l.frequency_hz, fs);
                }
            }
        }
        // Masks: an order within two bins of a line that is not the defect's.
        for l in &mut lines {
            let k = (l.frequency_hz / f0).round();
            if k >= 1.0 && k <= k_max && (l.frequency_hz - k * f0).abs() <= 2.0 * df {
                l.masks_order = Some(k as u32);
            }
        }
        // The noise of each order.
        let mut noise = vec![global_noise; orders as usize];
        if opts.local_noise {
            self.power_of(cleaned)?;
            let mut excl: Vec<f64> = lines.iter().map(|l| l.frequency_hz).collect();
            excl.extend(peaks.iter().map(|p| p.0));
            let top_k = ((top + HALF_WIDTH_MARGIN * df) / f0).ceil().max(1.0) as usize;
            excl.extend((1..=top_k).map(|k| k as f64 * f0));
            let mut scratch = std::mem::take(&mut self.scratch);
            for (k, v) in noise.iter_mut().enumerate() {
                let f = (k + 1) as f64 * f0;
                if f >= nyq {
                    continue;
                }
                if let Some(l) = super::super::floor::coloured_variance(
                    &self.power,
                    df,
                    f,
                    &excl,
                    first,
                    last,
                    &mut scratch,
                    g2,
                ) {
                    *v = l.sqrt();
                }
            }
            self.scratch = scratch;
        }
        // The lines at f0.
        let masked: Vec<u32> = lines.iter().filter_map(|l| l.masks_order).collect();
        let mut known_masks = known.clone();
        known_masks.extend(
            lines
                .iter()
                .filter(|l| l.masks_order.is_some())
                .map(|l| l.frequency_hz),
        );
        self.lines_of(cleaned, 0.0, fs, f0, orders, &known_masks, out);
        for l in out.iter_mut() {
            if masked.contains(&l.order) {
                l.amplitude = f64::NAN;
                l.in_phase = f64::NAN;
                l.quadrature = f64::NAN;
            }
        }
        Ok(Measurement {
            fundamental,
            excitation_hz: excitation,
            excitation_found,
            noise,
            global_noise,
            lines,
        })
    }
}

/// Bins beyond the band's top whose orders are left out of the floor estimates.
const HALF_WIDTH_MARGIN: f64 = super::super::floor::HALF_WIDTH_BINS;
