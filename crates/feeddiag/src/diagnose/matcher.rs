//! Matching a window's features against the signature library: defect present or not,
//! shape, length and depth, each with an interval, and the nearest entries as evidence.
//!
//! Two models, chosen by the library's features: the **order-line likelihood** when the
//! library holds the raw-spectrum lines at the orders of BPFO (`[features] orders` in its
//! grid; the shipped library does), else the **generic feature distance**.
//!
//! # Order-line likelihood (libraries with `ord_bpfo_*` features)
//! The defect's signature in the feed system's displacement is a pulse train at BPFO
//! whose pulses last as long as a ball takes to cross the defect
//! ([`crate::features::orders`]). Its lines `|X_1|`, `Re Y_k`, `Im Y_k` (`k = 2..K`,
//! phases referred to the fundamental's) are the components `y` matched, in the
//! record's units, with white measurement noise of known variance: the record's `σ_c²`
//! is measured from its own spectrum, each entry's likewise (the library's noise).
//! 1. **Operating point**: as for the generic model (bracketing nodes, linear weights,
//!    refusal outside the grid). Components within two bins of the excitation's first
//!    three harmonics are not compared (the extractor subtracted those lines).
//! 2. **Model error**: for every entry and axis (speed, excitation, length, log-depth)
//!    the leave-one-node-out residual `r²` of its components (an end node takes its
//!    inner neighbour's). Interpolating at `t` between nodes adds `4·(t(1−t))²·r²` to the
//!    variance: a quarter of `r²` at mid-cell where the quadratic error law gives a
//!    sixteenth (a factor 2 of margin in amplitude).
//! 3. **Statistic**: `χ² = Σ_j (y_q − y)² / (σ_q² + σ_e² + model)` over the compared
//!    components (`dof` of them); several windows average `y_q` and divide `σ_q²` by
//!    their number.
//! 4. **Detection**: a defect when the healthy entry is rejected: `χ²_healthy` above the
//!    `1 − false_alarm` point of `χ²_dof` (default 1e-3 per window). This test uses only
//!    the record's own noise floor, so it holds at any SNR, not only the library's.
//! 5. **Size and shape**: `χ²` on a search grid over (shape, length, log-depth), 10
//!    steps per length cell and 4 per depth cell, bilinear between the class nodes. The
//!    estimate is the least-`χ²` point; the intervals span every point the record does
//!    not reject at 5 % (`χ²` below the 95 % point of `χ²_dof`: a confidence set by test
//!    inversion), and at least those within `interval_chi2` (3.84) of the least, one
//!    search step wider on each side. (A band of only "within 3.84 of the least" held the
//!    truth in 92 % of `feeddiag eval --seed 7`'s cases, and in under 65 % for triangles
//!    2.4–20 µm deep, whose least-`χ²` point is biased short; the test-inversion set in
//!    98 % and 86–89 %.) `saturated` when the depth interval reaches the
//!    deepest node: the record only bounds the depth from below (MODEL.md item 8: from
//!    about 2.4 µm the ball unloads completely and a rectangular defect's signature no
//!    longer changes with depth; the ramps of half-sine and triangle shapes keep it
//!    changing a little longer). `shape_share`: `exp(−Δχ²/2)` of each shape's best point,
//!    normalised: about 1/3 each means the record cannot tell the shapes apart.
//! 6. **Fit**: `match_quality` is the tail probability of the best fit's `χ²` (on
//!    `dof − 2` degrees of freedom; the healthy entry's on `dof` when healthy); `no_match`
//!    below `no_match_p` (default 1e-3), or (with `match_quality` 0) when the record's RMS is more than
//!    `level_tolerance` (default 2) times off the healthy entry's at its operating point:
//!    the RMS is the excitation's response, which a defect changes by a few per cent, so a
//!    record far off it is of another machine, sensor gain or unit, and its order lines
//!    cannot be compared.
//!
//! # Generic feature distance (other libraries)
//! 1. **Operating point.** The entries of the record's speed, excitation and force: the
//!    grid node itself, or a linear interpolation of the (transformed, standardised)
//!    features between the two bracketing nodes on each axis. Outside the grid, or for
//!    another quantity than the library's, [`MatchError::OutsideGrid`] /
//!    [`MatchError::Quantity`].
//! 2. **Features.** Those finite in every entry; positive ones spanning more than two
//!    decades are taken as logarithms; each is standardised by its spread across all
//!    entries.
//! 3. **Weights.** Per feature, the Fisher ratio: variance across the entries of one
//!    operating point (between classes), averaged over operating points, over the
//!    *noise* variance, measured in the library itself from two kinds of noise
//!    replicates: entries of the same shape, length and operating point at least
//!    [`REPLICATE_MIN_DEPTH_MM`] deep (from ≈ 0.26 mm, for B = 3 mm, the drop is limited
//!    by the ball, not the depth: MODEL.md item 8), and the healthy entry with the
//!    defects at most [`SHALLOW_MAX_DEPTH_MM`] deep (the ball stays loaded). Features
//!    that only follow the operating point (fault frequencies) get weight 0; the DC
//!    `mean` is never used ([`EXCLUDED`]).
//! 4. **Distance.** `D² = Σ w·Δz² / Σ w` over the features finite in the query.
//!    `s²` = mean `D²` between noise replicates, of the quiet kind when the best match
//!    is healthy-like and of the deep kind otherwise. Between grid nodes `s²` grows by
//!    `4·t(1−t)` times the leave-one-node-out interpolation `D²` of each interpolated
//!    axis.
//! 5. **Estimate.** Classes the library cannot tell from the healthy entry at this
//!    operating point (`D²` to it ≤ `band·s²`) are *healthy-like*: `defect` is false when
//!    the best match is one. The band: every class with `D² ≤ D²_best + band·s²`
//!    (default band 2), weighted `exp(−(D² − D²_best) / (2 s²))`. Length and depth
//!    intervals span the defect classes in the band, widened by half the grid step on
//!    each side. `match_quality` = `D_ref / D_best` capped at 1, with `D_ref` the 95th
//!    percentile of the library's own nearest-neighbour distances; `no_match` when
//!    `D_best² > (no_match_factor · D_ref)² + interpolation` (default factor 3).
//!
//! # Limits (measured)
//! See `feeddiag eval` ([`super::eval`]) and the figures in README.md: with the order
//! lines, one 1 s window at 20 dB detects every defect of the shipped grid's range with
//! no false alarm in the cases drawn, and the length to about 0.1 mm (median); the shape
//! of a defect deeper than the saturation depth is not identifiable. The generic
//! distance, measured before the order lines existed, detected defects at 30 dB but
//! resolved neither shape nor length between the nodes.

use std::collections::BTreeMap;
use std::sync::Arc;

use serde::Serialize;

use super::stream::{WindowEstimate, WindowEstimator};
use crate::features::{
    FeatureConfig, FeatureError, FeatureExtractor, FeatureSchema, FeatureVector,
};
use crate::library::{DefectShape, SignatureLibrary};
use crate::numeric::gamma::{chi2_isf, chi2_sf};
use crate::record::{Record, RecordMeta, Units};
use crate::simulate::Quantity;

/// Defects at most this deep (mm, under half the saturation depth: the ball stays
/// loaded in the defect) serve, with the healthy entry, as noise replicates of a quiet
/// signal.
pub const SHALLOW_MAX_DEPTH_MM: f64 = 0.0012;

/// Per-ball preload deflection of the liu2023 machine, mm (≈ 2.4 µm, MODEL.md item 8):
/// deeper defects unload the ball completely and are indistinguishable in depth.
pub const SATURATION_DEPTH_MM: f64 = 0.0024;

/// Entries at least this deep (mm, ≈ 4 × the saturation depth) serve as noise replicates.
pub const REPLICATE_MIN_DEPTH_MM: f64 = 0.26;

/// Where the machine ran while a record was taken.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OperatingPoint {
    /// Motor speed ω_n, rad/s.
    pub speed_rad_s: f64,
    /// Excitation frequency, Hz.
    pub excitation_hz: f64,
    /// Excitation amplitude F0, N.
    pub force_n: f64,
    /// Output quantity of the record.
    pub quantity: Quantity,
}

impl OperatingPoint {
    /// The operating point a record's metadata states (shaft speed and excitation), with
    /// `quantity` from its units (`None` if speed or excitation is missing).
    pub fn from_meta(meta: &RecordMeta, quantity: Quantity) -> Option<Self> {
        let exc = meta.excitation.as_ref()?;
        Some(OperatingPoint {
            speed_rad_s: meta.shaft_speed_hz? * 2.0 * std::f64::consts::PI,
            excitation_hz: exc.frequency_hz,
            force_n: exc.force_n,
            quantity,
        })
    }
}

/// Tuning of the matcher.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MatcherConfig {
    /// Width of the likelihood band, in units of the replicate distance `s²`.
    pub band: f64,
    /// "No good match" beyond this multiple of the library's nearest-neighbour distance.
    pub no_match_factor: f64,
    /// Nearest entries reported.
    pub nearest: usize,
    /// Order-line model: the false-alarm probability of one window's detection test.
    pub false_alarm: f64,
    /// Order-line model: the rise of `χ²` that bounds the intervals (3.84: 95 % for one
    /// parameter, profiling out the others).
    pub interval_chi2: f64,
    /// Order-line model: "no good match" when the best fit's `χ²` tail probability is
    /// below this.
    pub no_match_p: f64,
    /// Order-line model: "no good match" when the record's RMS differs from the healthy
    /// entry's at its operating point by more than this factor either way (the RMS is
    /// the excitation's response, nearly independent of the defect: another machine,
    /// sensor, gain or unit).
    pub level_tolerance: f64,
}

impl Default for MatcherConfig {
    fn default() -> Self {
        MatcherConfig {
            band: 2.0,
            no_match_factor: 3.0,
            nearest: 5,
            false_alarm: 1e-3,
            interval_chi2: 3.841_458_820_694_124,
            no_match_p: 1e-3,
            level_tolerance: 2.0,
        }
    }
}

/// Why a record could not be matched.
#[derive(Debug, thiserror::Error)]
pub enum MatchError {
    /// An operating value outside the library's grid.
    #[error("{what} {got} is outside the library's grid ({low}–{high}); the library cannot be used at this operating point")]
    OutsideGrid {
        /// Which axis.
        what: &'static str,
        /// The value asked for.
        got: f64,
        /// Grid minimum.
        low: f64,
        /// Grid maximum.
        high: f64,
    },
    /// The record is of another quantity than the library's.
    #[error("the record is {got:?} but the library holds {library:?}")]
    Quantity {
        /// The record's.
        got: Quantity,
        /// The library's.
        library: Quantity,
    },
    /// A record of another length or rate than the library's window.
    #[error("the window has {got} samples at {rate} Hz; the library's entries are windows of {expected} samples at {library_rate} Hz")]
    Window {
        /// Samples given.
        got: usize,
        /// Their rate.
        rate: f64,
        /// Library window.
        expected: usize,
        /// Library rate.
        library_rate: f64,
    },
    /// The library cannot support matching (empty, no usable feature, ...).
    #[error("the library cannot be matched against: {0}")]
    Library(String),
    /// Feature extraction failed.
    #[error(transparent)]
    Features(#[from] FeatureError),
}

/// Features never matched on.
pub const EXCLUDED: &[&str] = &["mean"];

/// A value with its interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    /// Best estimate.
    pub estimate: f64,
    /// Lower bound.
    pub low: f64,
    /// Upper bound.
    pub high: f64,
}

impl Interval {
    /// No size: a healthy estimate's.
    pub const NONE: Interval = Interval {
        estimate: 0.0,
        low: 0.0,
        high: 0.0,
    };
}

/// Depth with its interval; `saturated`: the matching depths reach beyond
/// [`SATURATION_DEPTH_MM`], so the depth is only known to be at least `low`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DepthInterval {
    /// Best estimate, mm.
    pub estimate: f64,
    /// Lower bound, mm.
    pub low: f64,
    /// Upper bound, mm (the library's deepest node when saturated).
    pub high: f64,
    /// Deeper than the depth where the drop saturates.
    pub saturated: bool,
}

impl DepthInterval {
    /// No depth: a healthy estimate's.
    pub const NONE: DepthInterval = DepthInterval {
        estimate: 0.0,
        low: 0.0,
        high: 0.0,
        saturated: false,
    };
}

/// One library entry as evidence.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Neighbour {
    /// Entry index (for an interpolated operating point: the entry of the nearest node).
    pub index: usize,
    /// Distance `D`.
    pub distance: f64,
    /// Its shape.
    pub shape: &'static str,
    /// Its length, mm.
    pub length_mm: f64,
    /// Its depth, mm.
    pub depth_mm: f64,
}

/// The estimate of one record.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Estimate {
    /// A defect is present (the best match is not the healthy entry).
    pub defect: bool,
    /// Shape of the best match (`none` when healthy).
    pub shape: &'static str,
    /// Weight share of that shape among the classes in the band, 0–1.
    pub shape_share: f64,
    /// Weight share of the healthy class in the band, 0–1.
    pub healthy_share: f64,
    /// Length L, mm (0 when healthy).
    pub length_mm: Interval,
    /// Depth H_d, mm (0 when healthy).
    pub depth_mm: DepthInterval,
    /// `D_ref / D_best`, capped at 1: 1 is as close as the library's own neighbours.
    pub match_quality: f64,
    /// Nothing in the library fits (`D_best > no_match_factor · D_ref`).
    pub no_match: bool,
    /// Distance of the best match.
    pub best_distance: f64,
    /// Classes in the band.
    pub band_size: usize,
    /// Nearest entries, nearest first.
    pub nearest: Vec<Neighbour>,
    /// The order-line model's test statistics (`None` for the generic feature distance).
    pub statistic: Option<OrderStatistic>,
}

/// The goodness-of-fit statistics of the order-line model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OrderStatistic {
    /// `χ²` of the record against the healthy entry.
    pub chi2_healthy: f64,
    /// `χ²` of the best fit (the healthy entry's when no defect is detected).
    pub chi2_best: f64,
    /// Components compared.
    pub dof: usize,
    /// Detection threshold on `chi2_healthy`: the `1 − false_alarm` point of `χ²_dof`.
    pub threshold: f64,
    /// The record's RMS over the healthy entry's at its operating point.
    pub level_ratio: f64,
}

impl WindowEstimate for Estimate {
    fn class(&self) -> &str {
        if self.no_match {
            "no_match"
        } else if self.defect {
            self.shape
        } else {
            "healthy"
        }
    }
    fn confidence(&self) -> f64 {
        let share = if self.defect {
            self.shape_share
        } else {
            self.healthy_share
        };
        (share * self.match_quality).clamp(0.0, 1.0)
    }
    /// `length_mm` and `depth_mm` (the point estimates) of a defect; nothing for a
    /// healthy window. A no-match window's class is `no_match`, so its figures never mix
    /// with a matched class's.
    fn quantities(&self) -> Vec<(&'static str, f64)> {
        if self.defect {
            vec![
                ("length_mm", self.length_mm.estimate),
                ("depth_mm", self.depth_mm.estimate),
            ]
        } else {
            Vec::new()
        }
    }
}

/// Shape, length bits, width bits, operating node of a group of noise replicates.
type ReplicateKey = (DefectShape, u64, u64, (usize, usize, usize));

/// A defect class of the grid: shape, depth, length, width.
#[derive(Debug, Clone, Copy)]
struct Class {
    shape: DefectShape,
    depth_mm: f64,
    length_mm: f64,
}

/// A library prepared for matching.
#[derive(Debug, Clone)]
pub struct Matcher {
    config: MatcherConfig,
    schema: Arc<FeatureSchema>,
    /// Library feature indices used, their log flag, centre and spread.
    used: Vec<usize>,
    log: Vec<bool>,
    centre: Vec<f64>,
    spread: Vec<f64>,
    weight: Vec<f64>,
    /// Standardised features per entry (over `used`).
    z: Vec<Vec<f64>>,
    classes: Vec<Class>,
    /// (class, speed, excitation, force) → entry.
    at: BTreeMap<(usize, usize, usize, usize), usize>,
    speeds: Vec<f64>,
    excitations: Vec<f64>,
    forces: Vec<f64>,
    lengths: Vec<f64>,
    depths: Vec<f64>,
    quantity: Quantity,
    sample_rate_hz: f64,
    window_samples: usize,
    replicate_d2: f64,
    replicate_d2_defect: f64,
    /// Mean `D²` between the entries of an interior speed (0) or excitation (1) node and
    /// their interpolation from the two neighbouring nodes (0 with fewer than 3 nodes).
    interpolation_d2: [f64; 2],
    reference_distance: f64,
    extractor: Extractor,
    op: Option<OperatingPoint>,
    /// The order-line model, when the library has the order features.
    orders: Option<OrderModel>,
    /// The windows a stream has matched so far ([`WindowEstimator::combined`]).
    running: Option<RunningSums>,
}

/// The library's extractor, rebuilt on clone (a [`FeatureExtractor`] holds FFT plans and
/// scratch buffers and is not `Clone`).
#[derive(Debug)]
struct Extractor {
    inner: FeatureExtractor,
    config: FeatureConfig,
    rate: f64,
    window: usize,
    units: Units,
}

impl Extractor {
    fn new(
        config: FeatureConfig,
        rate: f64,
        window: usize,
        units: Units,
    ) -> Result<Self, FeatureError> {
        Ok(Extractor {
            inner: FeatureExtractor::new(config.clone(), rate, window, &units)?,
            config,
            rate,
            window,
            units,
        })
    }
}

impl Clone for Extractor {
    fn clone(&self) -> Self {
        // The same arguments succeeded when `self` was built.
        Extractor::new(
            self.config.clone(),
            self.rate,
            self.window,
            self.units.clone(),
        )
        .expect("an extractor rebuilt from arguments that built one")
    }
}

fn axis(values: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut v: Vec<f64> = values.collect();
    v.sort_by(f64::total_cmp);
    v.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * b.abs().max(1.0));
    v
}

fn find(axis: &[f64], x: f64) -> Option<usize> {
    axis.iter()
        .position(|&a| (a - x).abs() <= 1e-9 * a.abs().max(1.0))
}

/// Bracketing nodes of `x` on `axis` with linear weights.
fn bracket(axis: &[f64], x: f64, what: &'static str) -> Result<Vec<(usize, f64)>, MatchError> {
    if let Some(i) = find(axis, x) {
        return Ok(vec![(i, 1.0)]);
    }
    let (low, high) = (axis[0], axis[axis.len() - 1]);
    if !(x.is_finite() && x > low && x < high) {
        return Err(MatchError::OutsideGrid {
            what,
            got: x,
            low,
            high,
        });
    }
    let j = axis.iter().position(|&a| a > x).unwrap_or(axis.len() - 1);
    let t = (x - axis[j - 1]) / (axis[j] - axis[j - 1]);
    Ok(vec![(j - 1, 1.0 - t), (j, t)])
}

fn percentile(mut v: Vec<f64>, p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let k = ((v.len() - 1) as f64 * p).round() as usize;
    v[k]
}

impl Matcher {
    /// Prepare `library` for matching with the default configuration.
    ///
    /// # Errors
    /// [`MatchError::Library`] for an empty library or one without a usable feature.
    pub fn new(library: &SignatureLibrary) -> Result<Self, MatchError> {
        Self::with_config(library, MatcherConfig::default())
    }

    /// Prepare `library` for matching.
    ///
    /// # Errors
    /// As [`Matcher::new`].
    pub fn with_config(
        library: &SignatureLibrary,
        config: MatcherConfig,
    ) -> Result<Self, MatchError> {
        let entries = library.entries();
        if entries.is_empty() {
            return Err(MatchError::Library("no entries".into()));
        }
        let header = library.header();
        let nf = library.schema().names.len();
        // Features finite everywhere and not constant.
        let mut used = Vec::new();
        let mut log = Vec::new();
        for f in 0..nf {
            // The DC level: not a vibration signature (AC-coupled sensors, drifting
            // offsets), and nearly noise-free in simulation, so it would dominate.
            if EXCLUDED.contains(&library.schema().names[f].as_str()) {
                continue;
            }
            let col: Vec<f64> = entries.iter().map(|e| e.features.values()[f]).collect();
            if col.iter().any(|x| !x.is_finite()) {
                continue;
            }
            let (mn, mx) = col
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                    (a.min(x), b.max(x))
                });
            if mx <= mn {
                continue;
            }
            used.push(f);
            log.push(mn > 0.0 && mx / mn > 100.0);
        }
        if used.is_empty() {
            return Err(MatchError::Library(
                "no feature varies across entries".into(),
            ));
        }
        let tr = |k: usize, x: f64| if log[k] { x.ln() } else { x };
        let raw: Vec<Vec<f64>> = entries
            .iter()
            .map(|e| {
                used.iter()
                    .enumerate()
                    .map(|(k, &f)| tr(k, e.features.values()[f]))
                    .collect()
            })
            .collect();
        let n = entries.len() as f64;
        let m = used.len();
        let centre: Vec<f64> = (0..m)
            .map(|k| raw.iter().map(|r| r[k]).sum::<f64>() / n)
            .collect();
        let spread: Vec<f64> = (0..m)
            .map(|k| {
                let v = raw.iter().map(|r| (r[k] - centre[k]).powi(2)).sum::<f64>() / n;
                v.sqrt().max(f64::MIN_POSITIVE)
            })
            .collect();
        let z: Vec<Vec<f64>> = raw
            .iter()
            .map(|r| (0..m).map(|k| (r[k] - centre[k]) / spread[k]).collect())
            .collect();

        let speeds = axis(entries.iter().map(|e| e.inputs.speed_rad_s));
        let excitations = axis(entries.iter().map(|e| e.inputs.excitation_hz));
        let forces = axis(entries.iter().map(|e| e.inputs.force_n));
        let lengths = axis(
            entries
                .iter()
                .filter(|e| e.inputs.shape != DefectShape::None)
                .map(|e| e.inputs.length_mm),
        );
        let depths = axis(
            entries
                .iter()
                .filter(|e| e.inputs.shape != DefectShape::None)
                .map(|e| e.inputs.depth_mm),
        );
        let mut classes: Vec<Class> = Vec::new();
        let mut class_of: BTreeMap<(DefectShape, u64, u64, u64), usize> = BTreeMap::new();
        let mut at = BTreeMap::new();
        let mut op_of = Vec::with_capacity(entries.len());
        for (i, e) in entries.iter().enumerate() {
            let p = &e.inputs;
            let key = (
                p.shape,
                p.depth_mm.to_bits(),
                p.length_mm.to_bits(),
                p.width_mm.to_bits(),
            );
            let c = *class_of.entry(key).or_insert_with(|| {
                classes.push(Class {
                    shape: p.shape,
                    depth_mm: p.depth_mm,
                    length_mm: p.length_mm,
                });
                classes.len() - 1
            });
            let o = (
                find(&speeds, p.speed_rad_s).unwrap_or(0),
                find(&excitations, p.excitation_hz).unwrap_or(0),
                find(&forces, p.force_n).unwrap_or(0),
            );
            at.insert((c, o.0, o.1, o.2), i);
            op_of.push(o);
        }

        // Noise variance from replicates; between-class variance per operating point.
        let mut groups: BTreeMap<ReplicateKey, Vec<usize>> = BTreeMap::new();
        for (i, e) in entries.iter().enumerate() {
            let p = &e.inputs;
            if p.shape != DefectShape::None && p.depth_mm >= REPLICATE_MIN_DEPTH_MM {
                groups
                    .entry((
                        p.shape,
                        p.length_mm.to_bits(),
                        p.width_mm.to_bits(),
                        op_of[i],
                    ))
                    .or_default()
                    .push(i);
            } else if p.shape == DefectShape::None || p.depth_mm <= SHALLOW_MAX_DEPTH_MM {
                // Healthy and barely-loaded shallow defects: the noise of a quiet signal.
                groups
                    .entry((DefectShape::None, 0, 0, op_of[i]))
                    .or_default()
                    .push(i);
            }
        }
        let mut within = vec![0.0; m];
        let mut dof = 0usize;
        for g in groups.values().filter(|g| g.len() > 1) {
            for k in 0..m {
                let mean = g.iter().map(|&i| z[i][k]).sum::<f64>() / g.len() as f64;
                within[k] += g.iter().map(|&i| (z[i][k] - mean).powi(2)).sum::<f64>();
            }
            dof += g.len() - 1;
        }
        let mut by_op: BTreeMap<(usize, usize, usize), Vec<usize>> = BTreeMap::new();
        for (i, o) in op_of.iter().enumerate() {
            by_op.entry(*o).or_default().push(i);
        }
        let mut between = vec![0.0; m];
        for g in by_op.values() {
            for k in 0..m {
                let mean = g.iter().map(|&i| z[i][k]).sum::<f64>() / g.len() as f64;
                between[k] += g.iter().map(|&i| (z[i][k] - mean).powi(2)).sum::<f64>()
                    / g.len() as f64
                    / by_op.len() as f64;
            }
        }
        let weight: Vec<f64> = (0..m)
            .map(|k| {
                if dof == 0 {
                    1.0
                } else {
                    let w = (within[k] / dof as f64).max(1e-12);
                    (between[k] / w).min(1e6)
                }
            })
            .collect();

        let mut me = Matcher {
            config,
            schema: Arc::clone(library.schema()),
            used,
            log,
            centre,
            spread,
            weight,
            z,
            classes,
            at,
            speeds,
            excitations,
            forces,
            lengths,
            depths,
            quantity: header.quantity,
            sample_rate_hz: header.sample_rate_hz,
            window_samples: header.window_samples,
            replicate_d2: f64::NAN,
            replicate_d2_defect: f64::NAN,
            interpolation_d2: [0.0; 2],
            reference_distance: f64::NAN,
            extractor: Extractor::new(
                library.feature_config().clone(),
                header.sample_rate_hz,
                header.window_samples,
                header.quantity.units(),
            )?,
            op: None,
            orders: None,
            running: None,
        };
        // Replicate distance s² and the nearest-neighbour reference D_ref.
        let (mut quiet, mut loud) = (Vec::new(), Vec::new());
        for (key, g) in &groups {
            let rep = if key.0 == DefectShape::None {
                &mut quiet
            } else {
                &mut loud
            };
            for (a, &i) in g.iter().enumerate() {
                for &j in &g[a + 1..] {
                    rep.push(me.d2(&me.z[i], &me.z[j]));
                }
            }
        }
        let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
        me.replicate_d2 = mean(&quiet).or(mean(&loud)).unwrap_or(1.0);
        me.replicate_d2_defect = mean(&loud).unwrap_or(me.replicate_d2);
        let mut nn = Vec::new();
        for g in by_op.values() {
            for &i in g {
                let d = g
                    .iter()
                    .filter(|&&j| j != i)
                    .map(|&j| me.d2(&me.z[i], &me.z[j]))
                    .fold(f64::INFINITY, f64::min);
                if d.is_finite() {
                    nn.push(d.sqrt());
                }
            }
        }
        me.reference_distance = percentile(nn, 0.95);
        me.interpolation_d2 = [me.leave_out_d2(0), me.leave_out_d2(1)];
        if !me.reference_distance.is_finite() || me.reference_distance <= 0.0 {
            me.reference_distance = me.replicate_d2.sqrt();
        }
        if let Some(mut om) = OrderModel::new(library) {
            om.grid = me.class_grid();
            om.shapes = om.grid.keys().map(|k| k.0).collect();
            om.shapes.dedup();
            om.r2 = me.order_residuals(&om);
            om.loo = me.order_loo(&om);
            me.orders = Some(om);
        }
        Ok(me)
    }

    /// The matcher fixed at an operating point, for [`WindowEstimator`] (windows carry no
    /// operating point of their own beyond the stream's metadata).
    pub fn at(mut self, op: OperatingPoint) -> Self {
        self.op = Some(op);
        self
    }

    /// Mean `D²` between noise replicates of the library (`s²`): of quiet signals
    /// (healthy and shallowest defects), and of saturated deep defects.
    pub fn replicate_d2(&self) -> (f64, f64) {
        (self.replicate_d2, self.replicate_d2_defect)
    }

    /// Leave-one-node-out interpolation error on `axis` (0 speed, 1 excitation): mean
    /// `D²` between each interior node's entries and the linear interpolation of its
    /// neighbours'. The neighbours are twice as far apart as in use, so this bounds the
    /// error at mid-cell from above.
    fn leave_out_d2(&self, axis: usize) -> f64 {
        let nodes = if axis == 0 {
            &self.speeds
        } else {
            &self.excitations
        };
        let (mut sum, mut n) = (0.0, 0usize);
        for (&(c, s, e, f), &i) in &self.at {
            let k = if axis == 0 { s } else { e };
            if k == 0 || k + 1 >= nodes.len() {
                continue;
            }
            let key = |k2: usize| {
                if axis == 0 {
                    (c, k2, e, f)
                } else {
                    (c, s, k2, f)
                }
            };
            let (Some(&a), Some(&b)) = (self.at.get(&key(k - 1)), self.at.get(&key(k + 1))) else {
                continue;
            };
            let t = (nodes[k] - nodes[k - 1]) / (nodes[k + 1] - nodes[k - 1]);
            let zi: Vec<f64> = self.z[a]
                .iter()
                .zip(&self.z[b])
                .map(|(x, y)| (1.0 - t) * x + t * y)
                .collect();
            sum += self.d2(&zi, &self.z[i]);
            n += 1;
        }
        if n == 0 {
            0.0
        } else {
            sum / n as f64
        }
    }

    /// The order-line model's leave-one-node-out interpolation error on speed,
    /// excitation, length and log-depth: the residual's RMS relative to the components'
    /// RMS, per component (`None` without order features).
    pub fn order_interpolation_errors(&self) -> Option<[Vec<f64>; 4]> {
        self.orders
            .as_ref()
            .map(|om| om.loo.clone().map(|v| v.iter().map(|x| x.sqrt()).collect()))
    }

    /// Leave-one-node-out interpolation `D²` on speed and excitation.
    pub fn interpolation_d2(&self) -> [f64; 2] {
        self.interpolation_d2
    }

    /// The library's nearest-neighbour reference distance `D_ref`.
    pub fn reference_distance(&self) -> f64 {
        self.reference_distance
    }

    /// Names and weights of the features used, heaviest first.
    pub fn weights(&self) -> Vec<(String, f64)> {
        let mut v: Vec<(String, f64)> = self
            .used
            .iter()
            .zip(&self.weight)
            .map(|(&f, &w)| (self.schema.names[f].clone(), w))
            .collect();
        v.sort_by(|a, b| b.1.total_cmp(&a.1));
        v
    }

    fn d2(&self, a: &[f64], b: &[f64]) -> f64 {
        let (mut s, mut w) = (0.0, 0.0);
        for k in 0..a.len() {
            let d = a[k] - b[k];
            if d.is_finite() {
                s += self.weight[k] * d * d;
                w += self.weight[k];
            }
        }
        if w > 0.0 {
            s / w
        } else {
            f64::INFINITY
        }
    }

    fn standardise(&self, v: &FeatureVector) -> Vec<f64> {
        self.used
            .iter()
            .enumerate()
            .map(|(k, &f)| {
                let x = self
                    .schema
                    .names
                    .get(f)
                    .and_then(|name| v.get(name))
                    .unwrap_or(f64::NAN);
                let t = if self.log[k] {
                    if x > 0.0 {
                        x.ln()
                    } else {
                        f64::NAN
                    }
                } else {
                    x
                };
                (t - self.centre[k]) / self.spread[k]
            })
            .collect()
    }

    /// Whether the library can be used at `op`: its quantity, and every axis inside the
    /// grid.
    ///
    /// # Errors
    /// [`MatchError::Quantity`], [`MatchError::OutsideGrid`].
    pub fn check_operating_point(&self, op: &OperatingPoint) -> Result<(), MatchError> {
        if op.quantity != self.quantity {
            return Err(MatchError::Quantity {
                got: op.quantity,
                library: self.quantity,
            });
        }
        bracket(&self.speeds, op.speed_rad_s, "speed (rad/s)")?;
        bracket(&self.excitations, op.excitation_hz, "excitation (Hz)")?;
        bracket(&self.forces, op.force_n, "force (N)")?;
        Ok(())
    }

    /// Match features (extracted with the library's extractor) at an operating point.
    ///
    /// # Errors
    /// [`MatchError::OutsideGrid`], [`MatchError::Quantity`].
    pub fn estimate_features(
        &self,
        features: &FeatureVector,
        op: &OperatingPoint,
    ) -> Result<Estimate, MatchError> {
        self.estimate_features_mean(std::slice::from_ref(features), op)
    }

    /// Match the mean of several windows' features (each extracted with the library's
    /// extractor): the standardised features are averaged, and the noise part of `s²`
    /// shrinks by the number of windows (independent noise), while the interpolation
    /// part does not.
    ///
    /// # Errors
    /// As [`Matcher::estimate_features`]; [`MatchError::Library`] for no window.
    pub fn estimate_features_mean(
        &self,
        windows: &[FeatureVector],
        op: &OperatingPoint,
    ) -> Result<Estimate, MatchError> {
        if windows.is_empty() {
            return Err(MatchError::Library("no window to match".into()));
        }
        if let Some(om) = &self.orders {
            self.check_operating_point(op)?;
            // The mean of the windows' components; its noise variance is the mean of
            // theirs over the number of windows.
            let mut sums = RunningSums::new(om.len(), *op);
            for w in windows {
                sums.add(om, w);
            }
            let (y, v, rms) = sums.mean();
            let vq = v / windows.len() as f64;
            if !vq.is_finite() {
                return Err(MatchError::Library(
                    "the window's order-line noise floor is not finite: a sample too large to square (near 1e308), or features without `ord_bpfo_noise`".into(),
                ));
            }
            return self.estimate_orders(om, &y, vq, rms, op);
        }
        let m = self.used.len();
        let (mut sum, mut count) = (vec![0.0; m], vec![0usize; m]);
        for w in windows {
            for (k, z) in self.standardise(w).into_iter().enumerate() {
                if z.is_finite() {
                    sum[k] += z;
                    count[k] += 1;
                }
            }
        }
        let q: Vec<f64> = sum
            .iter()
            .zip(&count)
            .map(|(&s, &c)| if c > 0 { s / c as f64 } else { f64::NAN })
            .collect();
        self.estimate_standardised(&q, windows.len(), op)
    }

    /// Match a standardised query, the mean of `windows` windows.
    fn estimate_standardised(
        &self,
        q: &[f64],
        windows: usize,
        op: &OperatingPoint,
    ) -> Result<Estimate, MatchError> {
        if op.quantity != self.quantity {
            return Err(MatchError::Quantity {
                got: op.quantity,
                library: self.quantity,
            });
        }
        let bs = bracket(&self.speeds, op.speed_rad_s, "speed (rad/s)")?;
        let be = bracket(&self.excitations, op.excitation_hz, "excitation (Hz)")?;
        let bf = bracket(&self.forces, op.force_n, "force (N)")?;
        let noise_scale = 1.0 / windows.max(1) as f64;
        let m = self.used.len();
        // (class, representative entry, D²)
        let mut cands: Vec<(usize, usize, f64)> = Vec::new();
        let mut at_op: Vec<(usize, Vec<f64>)> = Vec::new();
        'class: for c in 0..self.classes.len() {
            let mut zi = vec![0.0; m];
            let (mut rep, mut best_w) = (0usize, -1.0);
            for &(s, ws) in &bs {
                for &(e, we) in &be {
                    for &(f, wf) in &bf {
                        let w = ws * we * wf;
                        let Some(&i) = self.at.get(&(c, s, e, f)) else {
                            continue 'class;
                        };
                        if w > best_w {
                            best_w = w;
                            rep = i;
                        }
                        for (acc, x) in zi.iter_mut().zip(&self.z[i]) {
                            *acc += w * x;
                        }
                    }
                }
            }
            cands.push((c, rep, self.d2(q, &zi)));
            at_op.push((c, zi));
        }
        // Classes the library cannot tell from the healthy entry at this operating point
        // (D² to it within the band): a match to one of them is no detection.
        let s2 = self.replicate_d2;
        let healthy_z = at_op
            .iter()
            .find(|(c, _)| self.classes[*c].shape == DefectShape::None)
            .map(|(_, z)| z.clone());
        let mut healthy_like = vec![false; self.classes.len()];
        for (c, zi) in &at_op {
            healthy_like[*c] = self.classes[*c].shape == DefectShape::None
                || healthy_z
                    .as_ref()
                    .is_some_and(|h| self.d2(h, zi) <= self.config.band * s2);
        }
        if cands.is_empty() {
            return Err(MatchError::Library(
                "no class has entries at every bracketing node".into(),
            ));
        }
        cands.sort_by(|a, b| a.2.total_cmp(&b.2));
        let best = cands[0];
        // Noise moves the features of a quiet (healthy-like) signal more than those of an
        // impulsive one: the band uses the replicate distance of the best match's kind.
        // Between nodes, the interpolation error adds to the noise: 4·t(1−t) times the
        // leave-one-node-out error of that axis (its full value at mid-cell).
        let interp: f64 = [(&bs, 0), (&be, 1)]
            .iter()
            .filter(|(b, _)| b.len() == 2)
            .map(|(b, a)| 4.0 * b[0].1 * b[1].1 * self.interpolation_d2[*a])
            .sum();
        let s2 = interp
            + noise_scale
                * if healthy_like[best.0] {
                    s2
                } else {
                    self.replicate_d2_defect
                };
        let band: Vec<(usize, f64)> = cands
            .iter()
            .take_while(|c| c.2 <= best.2 + self.config.band * s2)
            .map(|c| (c.0, (-(c.2 - best.2) / (2.0 * s2)).exp()))
            .collect();
        let total: f64 = band.iter().map(|b| b.1).sum();
        let bc = self.classes[best.0];
        let defect = !healthy_like[best.0];
        let share = |pred: &dyn Fn(&Class) -> bool| {
            band.iter()
                .filter(|b| pred(&self.classes[b.0]))
                .map(|b| b.1)
                .sum::<f64>()
                / total
        };
        let healthy_share = band
            .iter()
            .filter(|b| healthy_like[b.0])
            .map(|b| b.1)
            .sum::<f64>()
            / total;
        let shape_share = share(&|c| c.shape == bc.shape);
        let defects: Vec<(Class, f64)> = band
            .iter()
            .filter(|b| !healthy_like[b.0])
            .map(|b| (self.classes[b.0], b.1))
            .collect();
        let (length_mm, depth_mm) = if defect && !defects.is_empty() {
            let wsum: f64 = defects.iter().map(|d| d.1).sum();
            let l_est = defects.iter().map(|d| d.0.length_mm * d.1).sum::<f64>() / wsum;
            let l_lo = defects
                .iter()
                .map(|d| d.0.length_mm)
                .fold(f64::INFINITY, f64::min);
            let l_hi = defects.iter().map(|d| d.0.length_mm).fold(0.0, f64::max);
            let d_est = (defects.iter().map(|d| d.0.depth_mm.ln() * d.1).sum::<f64>() / wsum).exp();
            let d_lo = defects
                .iter()
                .map(|d| d.0.depth_mm)
                .fold(f64::INFINITY, f64::min);
            let d_hi = defects.iter().map(|d| d.0.depth_mm).fold(0.0, f64::max);
            let saturated = d_hi > SATURATION_DEPTH_MM;
            let (dl, dh) = (
                half_step(&self.depths, d_lo, true),
                half_step(&self.depths, d_hi, true),
            );
            (
                Interval {
                    estimate: l_est,
                    low: half_step(&self.lengths, l_lo, false).0,
                    high: half_step(&self.lengths, l_hi, false).1,
                },
                DepthInterval {
                    estimate: d_est,
                    low: dl.0,
                    high: if saturated {
                        *self.depths.last().unwrap_or(&d_hi)
                    } else {
                        dh.1
                    },
                    saturated,
                },
            )
        } else {
            (Interval::NONE, DepthInterval::NONE)
        };
        let best_distance = best.2.sqrt();
        let nearest = cands
            .iter()
            .take(self.config.nearest)
            .map(|c| {
                let k = self.classes[c.0];
                Neighbour {
                    index: c.1,
                    distance: c.2.sqrt(),
                    shape: k.shape.name(),
                    length_mm: k.length_mm,
                    depth_mm: k.depth_mm,
                }
            })
            .collect();
        Ok(Estimate {
            defect,
            shape: if defect { bc.shape.name() } else { "none" },
            shape_share,
            healthy_share,
            length_mm,
            depth_mm,
            match_quality: (self.reference_distance / best_distance.max(1e-300)).min(1.0),
            no_match: best.2
                > (self.config.no_match_factor * self.reference_distance).powi(2) + interp,
            best_distance,
            band_size: band.len(),
            nearest,
            statistic: None,
        })
    }

    /// Extract the features of one library-sized window and match them at `op`.
    ///
    /// # Errors
    /// [`MatchError::Window`] for another length or rate than the library's; as
    /// [`Matcher::estimate_features`].
    pub fn estimate_record_at(
        &mut self,
        record: &Record,
        op: &OperatingPoint,
    ) -> Result<Estimate, MatchError> {
        let v = self.window_features(record, op)?;
        self.estimate_features(&v, op)
    }

    /// Extract the features of several library-sized windows of one record and match
    /// their mean at `op` ([`Matcher::estimate_features_mean`]).
    ///
    /// # Errors
    /// As [`Matcher::estimate_record_at`].
    pub fn estimate_records_at(
        &mut self,
        windows: &[Record],
        op: &OperatingPoint,
    ) -> Result<Estimate, MatchError> {
        let mut features = Vec::with_capacity(windows.len());
        for w in windows {
            features.push(self.window_features(w, op)?);
        }
        self.estimate_features_mean(&features, op)
    }

    fn window_features(
        &mut self,
        record: &Record,
        op: &OperatingPoint,
    ) -> Result<FeatureVector, MatchError> {
        if record.len() != self.window_samples
            || (record.meta.sample_rate_hz - self.sample_rate_hz).abs() > 1e-9 * self.sample_rate_hz
        {
            return Err(MatchError::Window {
                got: record.len(),
                rate: record.meta.sample_rate_hz,
                expected: self.window_samples,
                library_rate: self.sample_rate_hz,
            });
        }
        // Fault frequencies follow the shaft speed of the operating point.
        let mut r = record.clone();
        r.meta.shaft_speed_hz = Some(op.speed_rad_s / (2.0 * std::f64::consts::PI));
        // The excitation's lines are removed before the order lines are measured.
        r.meta.excitation = Some(crate::record::Excitation {
            frequency_hz: op.excitation_hz,
            force_n: op.force_n,
        });
        Ok(self.extractor.inner.extract(&r)?)
    }

    /// Match one window at the operating point of [`Matcher::at`], or else of the
    /// record's metadata (quantity: the library's).
    ///
    /// # Errors
    /// [`MatchError::Library`] when no operating point is known; as
    /// [`Matcher::estimate_record_at`].
    pub fn estimate_record(&mut self, record: &Record) -> Result<Estimate, MatchError> {
        let op = self.operating_point_of(record)?;
        self.estimate_record_at(record, &op)
    }

    /// The operating point of [`Matcher::at`], or else of the record's metadata.
    fn operating_point_of(&self, record: &Record) -> Result<OperatingPoint, MatchError> {
        self.op
            .or_else(|| OperatingPoint::from_meta(&record.meta, self.quantity))
            .ok_or_else(|| {
                MatchError::Library(
                    "no operating point: the record states no shaft speed and excitation".into(),
                )
            })
    }

    /// Add a window's features to the running sums of [`WindowEstimator::combined`].
    fn accumulate(&mut self, features: &FeatureVector, op: OperatingPoint) {
        let Some(om) = &self.orders else {
            return;
        };
        let r = self
            .running
            .get_or_insert_with(|| RunningSums::new(om.len(), op));
        r.add(om, features);
        r.op = op;
    }
}

/// Sums of windows' order components, their noise variances and mean squares: the mean
/// of several windows ([`Matcher::estimate_features_mean`]) and the running estimate of
/// a stream ([`WindowEstimator::combined`]), in bounded memory whatever its length.
#[derive(Debug, Clone)]
struct RunningSums {
    y: Vec<f64>,
    count: Vec<usize>,
    v: f64,
    rms2: f64,
    windows: usize,
    op: OperatingPoint,
}

impl RunningSums {
    fn new(components: usize, op: OperatingPoint) -> Self {
        RunningSums {
            y: vec![0.0; components],
            count: vec![0; components],
            v: 0.0,
            rms2: 0.0,
            windows: 0,
            op,
        }
    }

    /// Add one window's features.
    fn add(&mut self, om: &OrderModel, features: &FeatureVector) {
        for (j, x) in order_components(&om.names, features)
            .into_iter()
            .enumerate()
        {
            if x.is_finite() {
                self.y[j] += x;
                self.count[j] += 1;
            }
        }
        self.v += features.get("ord_bpfo_noise").unwrap_or(f64::NAN).powi(2);
        self.rms2 += features.get("rms").unwrap_or(f64::NAN).powi(2);
        self.windows += 1;
    }

    /// The mean components (`NaN` where no window had one), the mean noise variance of
    /// one window's component, and the RMS over the windows.
    fn mean(&self) -> (Vec<f64>, f64, f64) {
        let k = self.windows as f64;
        let y = self
            .y
            .iter()
            .zip(&self.count)
            .map(|(&s, &c)| if c > 0 { s / c as f64 } else { f64::NAN })
            .collect();
        (y, self.v / k, (self.rms2 / k).sqrt())
    }
}

/// The bounds of the cell around node `x` on `axis`: halfway (geometric mean if `log`)
/// to each neighbour; the node itself at the ends.
fn half_step(axis: &[f64], x: f64, log: bool) -> (f64, f64) {
    let i = find(axis, x);
    let mid = |a: f64, b: f64| if log { (a * b).sqrt() } else { (a + b) / 2.0 };
    match i {
        None => (x, x),
        Some(i) => (
            if i > 0 { mid(axis[i - 1], x) } else { x },
            if i + 1 < axis.len() {
                mid(x, axis[i + 1])
            } else {
                x
            },
        ),
    }
}

impl WindowEstimator for Matcher {
    type Estimate = Estimate;
    type Error = MatchError;

    /// Match the window, and add it to the running sums of
    /// [`WindowEstimator::combined`].
    fn estimate(&mut self, window: &Record) -> Result<Estimate, MatchError> {
        let op = self.operating_point_of(window)?;
        let features = self.window_features(window, &op)?;
        let estimate = self.estimate_features(&features, &op)?;
        self.accumulate(&features, op);
        Ok(estimate)
    }

    /// The windows so far matched together (order-line model only): the mean of their
    /// components, with the noise variance of one window divided by
    /// `independent_windows`; the model error does not shrink, so once it dominates
    /// (at 20 dB, from the first window) the intervals no longer narrow.
    fn combined(&self, independent_windows: f64) -> Option<Estimate> {
        let (om, r) = (self.orders.as_ref()?, self.running.as_ref()?);
        if r.windows == 0 {
            return None;
        }
        let (y, v, rms) = r.mean();
        let vq = v / independent_windows.max(1.0);
        if !vq.is_finite() {
            return None;
        }
        self.estimate_orders(om, &y, vq, rms, &r.op).ok()
    }

    /// The library's entries are windows of one length: a stream shorter than that
    /// cannot be matched.
    fn replan(&self, len: usize) -> Result<Self, MatchError> {
        if len == self.window_samples {
            Ok(self.clone())
        } else {
            Err(MatchError::Window {
                got: len,
                rate: self.sample_rate_hz,
                expected: self.window_samples,
                library_rate: self.sample_rate_hz,
            })
        }
    }
}

/// Components of the order-line model: `|X_1|`, then `Re Y_k`, `Im Y_k` for `k ≥ 2`
/// ([`crate::features::orders`]).
#[derive(Debug, Clone)]
struct OrderModel {
    /// Feature names of the components.
    names: Vec<String>,
    /// Order of each component.
    order: Vec<u32>,
    /// Per entry: the components (library units).
    y: Vec<Vec<f64>>,
    /// Per entry: the noise variance `σ_c²` of one component.
    v: Vec<f64>,
    /// Per entry: the RMS of the window.
    rms: Vec<f64>,
    /// Per axis (speed, excitation, length, log-depth) and component: the
    /// leave-one-node-out residual's mean square relative to the component's mean square
    /// over the defect entries.
    loo: [Vec<f64>; 4],
    /// Per axis, entry and component: the leave-one-node-out squared residual
    /// ([`Matcher::order_residuals`]).
    r2: [Vec<Vec<f64>>; 4],
    /// (shape, depth node, length node) → class, for the search.
    grid: BTreeMap<(DefectShape, usize, usize), usize>,
    /// The defect shapes of the grid, in order.
    shapes: Vec<DefectShape>,
}

/// Axis of an interpolation-error estimate.
#[derive(Debug, Clone, Copy)]
enum Axis {
    Speed = 0,
    Excitation = 1,
    Length = 2,
    Depth = 3,
}

/// Mean square of the finite components of `y`.
fn mean_square(y: &[f64]) -> f64 {
    let (s, n) = y
        .iter()
        .filter(|v| v.is_finite())
        .fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

/// The order-line components of a feature vector (`NaN` where absent).
fn order_components(names: &[String], v: &FeatureVector) -> Vec<f64> {
    names.iter().map(|n| v.get(n).unwrap_or(f64::NAN)).collect()
}

impl OrderModel {
    /// The model of `library`, if it holds the order features.
    fn new(library: &SignatureLibrary) -> Option<Self> {
        let schema = library.schema();
        let idx = |n: &str| schema.names.iter().position(|x| x == n);
        let noise = idx("ord_bpfo_noise")?;
        let rms_col = idx("rms")?;
        let mut names = vec!["ord_bpfo_k1_amp".to_string()];
        let mut order = vec![1];
        idx(&names[0])?;
        for k in 2..=20u32 {
            let (re, im) = (format!("ord_bpfo_k{k}_re"), format!("ord_bpfo_k{k}_im"));
            if idx(&re).is_none() || idx(&im).is_none() {
                break;
            }
            names.push(re);
            names.push(im);
            order.extend([k, k]);
        }
        let cols: Vec<usize> = names.iter().filter_map(|n| idx(n)).collect();
        let y = library
            .entries()
            .iter()
            .map(|e| cols.iter().map(|&c| e.features.values()[c]).collect())
            .collect();
        let v = library
            .entries()
            .iter()
            .map(|e| e.features.values()[noise].powi(2))
            .collect();
        let rms = library
            .entries()
            .iter()
            .map(|e| e.features.values()[rms_col])
            .collect();
        Some(OrderModel {
            names,
            order,
            y,
            v,
            rms,
            loo: [Vec::new(), Vec::new(), Vec::new(), Vec::new()],
            r2: std::array::from_fn(|_| Vec::new()),
            grid: BTreeMap::new(),
            shapes: Vec::new(),
        })
    }

    fn len(&self) -> usize {
        self.names.len()
    }
}

/// A class at the operating point: its interpolated components, their noise variance,
/// the representative entry, the operating-point interpolation variance, and the
/// length and depth residuals.
#[derive(Debug, Clone)]
struct ClassAt {
    y: Vec<f64>,
    v: f64,
    rms: f64,
    rep: usize,
    model: Vec<f64>,
    r2_length: Vec<f64>,
    r2_depth: Vec<f64>,
}

/// One point of the (shape, length, depth) search.
#[derive(Debug, Clone, Copy)]
struct SearchPoint {
    shape: DefectShape,
    length_mm: f64,
    depth_mm: f64,
    /// χ² with the noise and the model error as variance.
    d2: f64,
}

impl Matcher {
    /// Leave-one-node-out residuals of the order components on every axis, per entry:
    /// `r²` of entry `i` on an axis is the squared difference between its components and
    /// the linear interpolation of its two neighbours on that axis (log scale for depth).
    /// An end node takes the residual of its inner neighbour; an axis of fewer than
    /// three nodes has none (0).
    fn order_residuals(&self, om: &OrderModel) -> [Vec<Vec<f64>>; 4] {
        let n = om.len();
        let e = om.y.len();
        let mut r2: [Vec<Vec<f64>>; 4] = std::array::from_fn(|_| vec![vec![f64::NAN; n]; e]);
        let grid = &om.grid;
        // The entry of the neighbour `k` on `axis` of entry (c, s, x, f).
        let neighbour =
            |axis: Axis, c: usize, s: usize, x: usize, f: usize, k: usize| -> Option<usize> {
                match axis {
                    Axis::Speed => self.at.get(&(c, k, x, f)).copied(),
                    Axis::Excitation => self.at.get(&(c, s, k, f)).copied(),
                    Axis::Length | Axis::Depth => {
                        let cl = self.classes[c];
                        let li = find(&self.lengths, cl.length_mm)?;
                        let di = find(&self.depths, cl.depth_mm)?;
                        let key = if matches!(axis, Axis::Length) {
                            (cl.shape, di, k)
                        } else {
                            (cl.shape, k, li)
                        };
                        grid.get(&key)
                            .and_then(|&c2| self.at.get(&(c2, s, x, f)))
                            .copied()
                    }
                }
            };
        let depth_ln: Vec<f64> = self.depths.iter().map(|d| d.ln()).collect();
        for (&(c, s, x, f), &i) in &self.at {
            let cl = self.classes[c];
            if cl.shape == DefectShape::None {
                continue;
            }
            let li = find(&self.lengths, cl.length_mm).unwrap_or(0);
            let di = find(&self.depths, cl.depth_mm).unwrap_or(0);
            for (axis, k, nodes) in [
                (Axis::Speed, s, &self.speeds),
                (Axis::Excitation, x, &self.excitations),
                (Axis::Length, li, &self.lengths),
                (Axis::Depth, di, &depth_ln),
            ] {
                if nodes.len() < 3 {
                    r2[axis as usize][i] = vec![0.0; n];
                    continue;
                }
                // The interior node whose residual this entry takes.
                let m = k.clamp(1, nodes.len() - 2);
                let mid = if m == k {
                    Some(i)
                } else {
                    neighbour(axis, c, s, x, f, m)
                };
                let (Some(mid), Some(a), Some(b)) = (
                    mid,
                    neighbour(axis, c, s, x, f, m - 1),
                    neighbour(axis, c, s, x, f, m + 1),
                ) else {
                    continue;
                };
                let t = (nodes[m] - nodes[m - 1]) / (nodes[m + 1] - nodes[m - 1]);
                for (j, out) in r2[axis as usize][i].iter_mut().enumerate() {
                    let r = om.y[mid][j] - ((1.0 - t) * om.y[a][j] + t * om.y[b][j]);
                    *out = if r.is_finite() { r * r } else { 0.0 };
                }
            }
        }
        for axis in &mut r2 {
            for row in axis.iter_mut() {
                for v in row.iter_mut() {
                    if !v.is_finite() {
                        *v = 0.0;
                    }
                }
            }
        }
        r2
    }

    /// Summary of the residuals: per axis and component, the RMS residual over the
    /// defect entries relative to their components' RMS.
    fn order_loo(&self, om: &OrderModel) -> [Vec<f64>; 4] {
        let n = om.len();
        std::array::from_fn(|axis| {
            (0..n)
                .map(|j| {
                    let (mut num, mut den) = (0.0, 0.0);
                    for (&(c, _, _, _), &i) in &self.at {
                        if self.classes[c].shape == DefectShape::None {
                            continue;
                        }
                        let ms = mean_square(&om.y[i]);
                        if ms.is_finite() {
                            num += om.r2[axis][i][j];
                            den += ms;
                        }
                    }
                    if den > 0.0 {
                        num / den
                    } else {
                        0.0
                    }
                })
                .collect()
        })
    }

    /// (shape, depth node, length node) → class.
    fn class_grid(&self) -> BTreeMap<(DefectShape, usize, usize), usize> {
        let mut g = BTreeMap::new();
        for (c, cl) in self.classes.iter().enumerate() {
            if cl.shape == DefectShape::None {
                continue;
            }
            if let (Some(d), Some(l)) = (
                find(&self.depths, cl.depth_mm),
                find(&self.lengths, cl.length_mm),
            ) {
                g.insert((cl.shape, d, l), c);
            }
        }
        g
    }

    /// The order-line match (module documentation, "Order-line likelihood").
    #[allow(clippy::too_many_lines)]
    fn estimate_orders(
        &self,
        om: &OrderModel,
        yq: &[f64],
        vq: f64,
        rms_q: f64,
        op: &OperatingPoint,
    ) -> Result<Estimate, MatchError> {
        let bs = bracket(&self.speeds, op.speed_rad_s, "speed (rad/s)")?;
        let be = bracket(&self.excitations, op.excitation_hz, "excitation (Hz)")?;
        let bf = bracket(&self.forces, op.force_n, "force (N)")?;
        let n = om.len();
        // Components the excitation's lines took: an order within two bins of one of the
        // first three harmonics of the excitation is not measured (features::orders).
        let bpfo = self
            .extractor
            .config
            .bearing
            .as_ref()
            .map(|g| {
                g.fault_frequencies(op.speed_rad_s / (2.0 * std::f64::consts::PI))
                    .bpfo_hz
            })
            .ok_or_else(|| MatchError::Library("the library's features name no bearing".into()))?;
        let df = self.sample_rate_hz / self.window_samples as f64;
        let mask: Vec<bool> = (0..n)
            .map(|j| {
                let f = f64::from(om.order[j]) * bpfo;
                yq[j].is_finite()
                    && (1..=3).all(|m| (f - f64::from(m) * op.excitation_hz).abs() > 2.0 * df)
            })
            .collect();
        let nu = mask.iter().filter(|&&m| m).count();
        if nu == 0 {
            return Err(MatchError::Library(
                "no order line of the record can be compared (all beyond Nyquist or under the excitation's lines)".into(),
            ));
        }
        // The weight of the interpolation variance on each bracketed operating axis:
        // 4·(t(1−t))², a quarter of the leave-one-node-out residual at mid-cell (the
        // residual at twice the spacing, for an error growing as the square of it, is 16
        // times the mid-cell error's square: a margin of 2 in amplitude).
        let g_op: Vec<(Axis, f64)> = [(&bs, Axis::Speed), (&be, Axis::Excitation)]
            .iter()
            .filter(|(b, _)| b.len() == 2)
            .map(|(b, a)| (*a, 4.0 * (b[0].1 * b[1].1).powi(2)))
            .collect();
        // Every class at the operating point.
        let mut yc: Vec<Option<ClassAt>> = Vec::with_capacity(self.classes.len());
        'class: for c in 0..self.classes.len() {
            let mut at = ClassAt {
                y: vec![0.0; n],
                v: 0.0,
                rms: 0.0,
                rep: 0,
                model: vec![0.0; n],
                r2_length: vec![0.0; n],
                r2_depth: vec![0.0; n],
            };
            let mut best_w = -1.0;
            for &(s, ws) in &bs {
                for &(e, we) in &be {
                    for &(f, wf) in &bf {
                        let w = ws * we * wf;
                        let Some(&i) = self.at.get(&(c, s, e, f)) else {
                            yc.push(None);
                            continue 'class;
                        };
                        if w > best_w {
                            best_w = w;
                            at.rep = i;
                        }
                        for j in 0..n {
                            at.y[j] += w * om.y[i][j];
                            at.r2_length[j] += w * om.r2[Axis::Length as usize][i][j];
                            at.r2_depth[j] += w * om.r2[Axis::Depth as usize][i][j];
                            for &(axis, g) in &g_op {
                                at.model[j] += w * g * om.r2[axis as usize][i][j];
                            }
                        }
                        at.v += w * om.v[i];
                        at.rms += w * om.rms[i];
                    }
                }
            }
            yc.push(Some(at));
        }
        // χ² of the record against components `y` with component variances `var(j)`
        // (noise of the record and of the library, and model error).
        let d2 = |y: &[f64], var: &dyn Fn(usize) -> f64| -> f64 {
            let mut s = 0.0;
            for j in 0..n {
                if !mask[j] {
                    continue;
                }
                let d = yq[j] - y[j];
                if !d.is_finite() {
                    continue;
                }
                s += d * d / var(j).max(f64::MIN_POSITIVE);
            }
            s
        };
        let node_d2 = |c: &ClassAt| d2(&c.y, &|j| vq + c.v + c.model[j]);
        let healthy = self
            .classes
            .iter()
            .position(|c| c.shape == DefectShape::None)
            .and_then(|c| yc[c].as_ref());
        let d2_healthy = healthy.map_or(f64::INFINITY, node_d2);
        let level_ratio = healthy.map_or(f64::NAN, |h| rms_q / h.rms);

        // The (shape, length, depth) search over the bilinear interpolation of the nodes.
        let (grid, shapes) = (&om.grid, &om.shapes);
        let (nl, nd) = (self.lengths.len(), self.depths.len());
        const LENGTH_STEPS: usize = 10;
        const DEPTH_STEPS: usize = 4;
        let steps = |nodes: usize, per: usize| if nodes > 1 { (nodes - 1) * per + 1 } else { 1 };
        let mut points: Vec<SearchPoint> = Vec::new();
        for &shape in shapes {
            for a in 0..steps(nl, LENGTH_STEPS) {
                let (li, t) = if nl > 1 {
                    (
                        (a / LENGTH_STEPS).min(nl - 2),
                        (a as f64 / LENGTH_STEPS as f64) - (a / LENGTH_STEPS).min(nl - 2) as f64,
                    )
                } else {
                    (0, 0.0)
                };
                for b in 0..steps(nd, DEPTH_STEPS) {
                    let (di, u) = if nd > 1 {
                        (
                            (b / DEPTH_STEPS).min(nd - 2),
                            (b as f64 / DEPTH_STEPS as f64) - (b / DEPTH_STEPS).min(nd - 2) as f64,
                        )
                    } else {
                        (0, 0.0)
                    };
                    let corner = |dl: usize, dd: usize| -> Option<&ClassAt> {
                        let l = (li + dl).min(nl - 1);
                        let d = (di + dd).min(nd - 1);
                        grid.get(&(shape, d, l)).and_then(|&c| yc[c].as_ref())
                    };
                    let (Some(c00), Some(c10), Some(c01), Some(c11)) =
                        (corner(0, 0), corner(1, 0), corner(0, 1), corner(1, 1))
                    else {
                        continue;
                    };
                    let cs = [c00, c10, c01, c11];
                    let w = [(1.0 - t) * (1.0 - u), t * (1.0 - u), (1.0 - t) * u, t * u];
                    let (gl, gd) = (4.0 * (t * (1.0 - t)).powi(2), 4.0 * (u * (1.0 - u)).powi(2));
                    // The bilinear mix of the corners, inline (the hot loop of the search).
                    let v = vq + cs.iter().zip(&w).map(|(c, w)| w * c.v).sum::<f64>();
                    // χ² with the model error as variance, without the Gaussian
                    // likelihood's ln(var) term: the interpolation error is systematic,
                    // not random, and that term (measured: `feeddiag eval --seed 7`)
                    // pulls every estimate onto the nodes, where it vanishes: the median
                    // length error rose from 0.09 to 0.14 mm and the coverage fell from
                    // 93 % to 72 %.
                    let mut chi2 = 0.0;
                    for j in 0..n {
                        if !mask[j] {
                            continue;
                        }
                        let (mut yj, mut var) = (0.0, v);
                        for (c, &wc) in cs.iter().zip(&w) {
                            yj += wc * c.y[j];
                            var += wc * (c.model[j] + gl * c.r2_length[j] + gd * c.r2_depth[j]);
                        }
                        let d = yq[j] - yj;
                        if d.is_finite() {
                            chi2 += d * d / var.max(f64::MIN_POSITIVE);
                        }
                    }
                    let length_mm = if nl > 1 {
                        self.lengths[li] + t * (self.lengths[li + 1] - self.lengths[li])
                    } else {
                        self.lengths[0]
                    };
                    let depth_mm = if nd > 1 {
                        (self.depths[di].ln() + u * (self.depths[di + 1] / self.depths[di]).ln())
                            .exp()
                    } else {
                        self.depths[0]
                    };
                    points.push(SearchPoint {
                        shape,
                        length_mm,
                        depth_mm,
                        d2: chi2,
                    });
                }
            }
        }
        // The estimate: the least χ² with the model error. (By the noise alone, the
        // systematic interpolation error between the nodes biases it: measured with
        // `feeddiag eval --seed 7`, the median length error doubled, 0.08 → 0.16 mm.)
        let best = points.iter().copied().min_by(|a, b| a.d2.total_cmp(&b.d2));
        let d2_least = points.iter().map(|p| p.d2).fold(f64::INFINITY, f64::min);
        let threshold = chi2_isf(nu as f64, self.config.false_alarm);
        let defect = d2_healthy > threshold && best.is_some();
        let d2_min = d2_least.min(d2_healthy);
        // Shape and healthy weights: exp(−ΔD²/2) of each hypothesis' best point.
        let weight = |d: f64| (-(d - d2_min) / 2.0).exp();
        let shape_best = |s: DefectShape| {
            points
                .iter()
                .filter(|p| p.shape == s)
                .map(|p| p.d2)
                .fold(f64::INFINITY, f64::min)
        };
        let w_healthy = weight(d2_healthy);
        let w_shapes: f64 = shapes.iter().map(|&s| weight(shape_best(s))).sum();
        let total = w_healthy + w_shapes;
        let healthy_share = if total > 0.0 { w_healthy / total } else { 1.0 };
        let delta = self.config.interval_chi2;
        let (length_mm, depth_mm, shape, shape_share, band_size, d2_fit, dof_fit) = match best {
            Some(b) if defect => {
                // The 95 % set: every point the record does not reject (χ² with the model
                // error below the 95 % point of χ²_dof), and at least those within
                // `interval_chi2` of the least χ²; the estimate itself always.
                let cut = chi2_isf(nu as f64, 0.05).max(d2_least + delta);
                let band: Vec<&SearchPoint> = points
                    .iter()
                    .filter(|p| {
                        p.d2 <= cut
                            || (p.length_mm == b.length_mm
                                && p.depth_mm == b.depth_mm
                                && p.shape == b.shape)
                    })
                    .collect();
                let (l_lo, l_hi) = band.iter().fold((f64::INFINITY, 0.0f64), |(a, c), p| {
                    (a.min(p.length_mm), c.max(p.length_mm))
                });
                let (d_lo, d_hi) = band.iter().fold((f64::INFINITY, 0.0f64), |(a, c), p| {
                    (a.min(p.depth_mm), c.max(p.depth_mm))
                });
                let deepest = *self.depths.last().unwrap_or(&d_hi);
                let saturated = d_hi >= deepest * (1.0 - 1e-9);
                // The band's edges lie between search points: one search step out.
                let step = |nodes: &[f64], x: f64, per: usize, log: bool| -> f64 {
                    let k = nodes
                        .iter()
                        .rposition(|&a| a <= x * (1.0 + 1e-12))
                        .unwrap_or(0);
                    let k = k.min(nodes.len().saturating_sub(2));
                    match nodes.get(k + 1) {
                        Some(&b) if log => (b / nodes[k]).ln() / per as f64,
                        Some(&b) => (b - nodes[k]) / per as f64,
                        None => 0.0,
                    }
                };
                let (l_first, l_last) = (self.lengths[0], *self.lengths.last().unwrap_or(&l_hi));
                let l_lo = (l_lo - step(&self.lengths, l_lo, LENGTH_STEPS, false)).max(l_first);
                let l_hi = (l_hi + step(&self.lengths, l_hi, LENGTH_STEPS, false)).min(l_last);
                let d_lo = (d_lo * (-step(&self.depths, d_lo, DEPTH_STEPS, true)).exp())
                    .max(self.depths[0]);
                let d_hi = (d_hi * step(&self.depths, d_hi, DEPTH_STEPS, true).exp()).min(deepest);
                let share = weight(shape_best(b.shape)) / w_shapes.max(f64::MIN_POSITIVE);
                (
                    Interval {
                        estimate: b.length_mm,
                        low: l_lo,
                        high: l_hi,
                    },
                    DepthInterval {
                        estimate: b.depth_mm,
                        low: d_lo,
                        high: d_hi,
                        saturated,
                    },
                    b.shape.name(),
                    share,
                    band.len(),
                    b.d2,
                    // Length, depth and shape fitted.
                    nu.saturating_sub(2).max(1),
                )
            }
            _ => (
                Interval::NONE,
                DepthInterval::NONE,
                "none",
                healthy_share,
                1,
                d2_healthy,
                nu,
            ),
        };
        let p_fit = chi2_sf(dof_fit as f64, d2_fit);
        let level_ok = level_ratio.is_finite()
            && level_ratio <= self.config.level_tolerance
            && level_ratio >= 1.0 / self.config.level_tolerance;
        // Evidence: the nodes nearest in D².
        let mut node_d2: Vec<(usize, usize, f64)> = yc
            .iter()
            .enumerate()
            .filter_map(|(c, x)| x.as_ref().map(|a| (c, a.rep, node_d2(a))))
            .collect();
        node_d2.sort_by(|a, b| a.2.total_cmp(&b.2));
        let nearest = node_d2
            .iter()
            .take(self.config.nearest)
            .map(|&(c, rep, d)| {
                let k = self.classes[c];
                Neighbour {
                    index: rep,
                    distance: d.sqrt(),
                    shape: k.shape.name(),
                    length_mm: k.length_mm,
                    depth_mm: k.depth_mm,
                }
            })
            .collect();
        Ok(Estimate {
            defect,
            shape,
            shape_share,
            healthy_share,
            length_mm,
            depth_mm,
            match_quality: if level_ok { p_fit } else { 0.0 },
            no_match: p_fit < self.config.no_match_p || !level_ok,
            best_distance: d2_fit.sqrt(),
            band_size,
            nearest,
            statistic: Some(OrderStatistic {
                chi2_healthy: d2_healthy,
                chi2_best: d2_fit,
                dof: nu,
                threshold,
                level_ratio,
            }),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bracket_exact_between_outside() {
        let a = [12.0, 16.0, 20.0];
        assert_eq!(bracket(&a, 16.0, "s").unwrap(), vec![(1, 1.0)]);
        let b = bracket(&a, 13.0, "s").unwrap();
        assert_eq!(b[0].0, 0);
        assert!((b[0].1 - 0.75).abs() < 1e-12 && (b[1].1 - 0.25).abs() < 1e-12);
        assert!(matches!(
            bracket(&a, 25.0, "s"),
            Err(MatchError::OutsideGrid { .. })
        ));
        assert!(bracket(&a, f64::NAN, "s").is_err());
        assert_eq!(bracket(&[50.0], 50.0, "f").unwrap(), vec![(0, 1.0)]);
        assert!(bracket(&[50.0], 60.0, "f").is_err());
    }

    #[test]
    fn half_steps() {
        let l = [1.0, 2.0, 3.0];
        assert_eq!(half_step(&l, 2.0, false), (1.5, 2.5));
        assert_eq!(half_step(&l, 1.0, false), (1.0, 1.5));
        let d = [0.01, 1.0];
        let (lo, hi) = half_step(&d, 1.0, true);
        assert!((lo - 0.1).abs() < 1e-12 && hi == 1.0);
    }
}
