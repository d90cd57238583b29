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
//!    `1 − false_alarm` point of `χ²_dof` (default 1e-3 per window), and also without
//!    the order that departs most from it, and without order 1's amplitude with the
//!    phase reference free (a foreign line on one order, or on order 1, whose phase
//!    every other order is referred to). This test uses only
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
//!    below `no_match_p` (default 1e-3), or (with `match_quality` 0) when the record's
//!    level is more than `level_tolerance` (default 2) times off the healthy entry's at
//!    its operating point: a record far off it is of another machine, sensor gain or
//!    unit, and its order lines cannot be compared. The level is the excitation's line
//!    (`exc_line_amp`) where the library holds it, else the RMS: in displacement the RMS
//!    is the excitation's response, which a defect changes by a few per cent, but in
//!    acceleration a deep defect's ringing doubles it, while the excitation's line moves
//!    by under 2 % (issue 11). A fit that fails is made again without one, then two,
//!    raw orders `k ≥ 2` that no hypothesis explains (a foreign line on the order;
//!    `matcher/outliers.rs`), reported in `masked_orders` with a warning.
//!
//! # Blocks of components (accelerometer libraries)
//! A library may hold the squared-envelope orders `ses_bpfo_*`
//! ([`crate::features::envelope_orders`]) besides or instead of the raw orders; each
//! block has its own noise feature (`ord_bpfo_noise`, `ses_bpfo_noise`), so each
//! component carries its own noise variance, and the blocks are matched together
//! ([`MatcherConfig::components`] restricts them). The raw orders of a velocity or
//! acceleration library are divided by `(2π k f)` or `(2π k f)²` with their noise
//! ([`MatcherConfig::integrate`]): integrated to displacement, they interpolate between
//! speed nodes as the displacement's do. A displacement library with only raw orders is
//! matched exactly as before (one noise variance, no scaling).
//!
//! # Phase reference (issue 11)
//! Each block's lines are referred to the phase of its own order 1 (`Y_k = X_k
//! e^{−ikφ_1}`), which removes the window's start time. In the record `φ_1` is measured
//! with noise, and an error `δ` in it turns order `k` by `kδ`. For the raw displacement
//! orders, whose fundamental stands well above the noise, that error is small and enters
//! the variance linearised (`k²s²` times the crossed component, `s² = σ_1²/|X_1|²`). In
//! acceleration the raw fundamental lies 20–40 dB under the noise (and the envelope's
//! first line may be weak too): `δ` is then anything, the
//! linearisation fails, and with it the fit's calibration. So every other block has its
//! reference *fitted*: per search point the common rotation `e^{ikδ}` of the block's
//! hypothesis lines that minimises the block's `χ²` plus `δ²/s²`, the reference's own
//! term (a well-measured reference stays where it was measured, a noisy one is free),
//! over a grid of `4·K` values of `δ` and then by golden section (`χ²(δ)` is a
//! trigonometric polynomial of degree `2K`); the term is part of the point's `χ²`, and
//! each such block costs the fit a degree of freedom in its quality and its 95 % set.
//! `|X_1|` does not depend on `δ`. The search abandons a point whose rotation-free
//! lower bound (the amplitudes' misfit) already exceeds what could still make it the
//! estimate, its shape's best or a member of the interval, as it abandons the sums of
//! the other blocks.
//!
//! Measured (`feeddiag eval`, acceleration library with 8 raw and 8 envelope orders,
//! development seed 201, 20 dB, one 1 s window): on a one-node library (16 rad/s,
//! 120 Hz, 0.5 mm length nodes; 150 + 50 cases at the node) the length error p90 went
//! from 2.5 mm (no reference term on these blocks, as before) to 2.7 (linearised), 2.3
//! (`δ` free, no `δ²/s²`) and 0.69 mm (fitted as above), the interval's coverage from
//! 85 % to 98.5, 99.3 and 99.3 %, `no_match` from 9.5 % to 3.0, 2.5 and 2.5 %; on the
//! shipped library between its nodes (150 + 30 cases) coverage 92 → 97 %, `no_match`
//! 7.8 → 3.3 %, confident wrong answers 4 → 2, p90 4.6 → 4.7 mm: between operating
//! nodes the interpolation's error, not the reference, limits the accelerometer's
//! length (README, "Accelerometer").
//!
//! Between operating nodes (issue 11, third pass; `orders/align.rs`): the envelope's
//! reference jitters from node to node, so the library's envelope lines are aligned
//! across speed and excitation nodes, mixed aligned and turned back, with the jitter in
//! the reference's prior and in the model error; and an accelerometer library's raw
//! orders are referred to the envelope's reference (feature `ord_bpfo_k1_sesref_*`) and
//! turned by the same fitted rotation, which tells a length from its mirror
//! `13.25 mm − L` ([`crate::features::envelope_orders`]).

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
//!
//! # Layout
//! This module holds the types, the operating-point handling and the streaming face
//! ([`WindowEstimator`]); `grid` the library's classes and axes and the bracketing of an
//! operating point; `orders` the order-line likelihood and the running sums of a
//! stream; `generic` the generic feature distance; [`lines`] what a record's order lines
//! were measured at (the defect's fundamental found in the record, the excitation found
//! or absent, foreign lines, the per-order noise floor: issue 12).
//!
//! # Operating point of a record (issue 12)
//! The record's order lines are measured at the fundamental found within ±3 % of the
//! kinematic BPFO, and the library is interpolated at the speed it implies
//! ([`lines`]). The force is not interpolated on: the order lines do not depend on F0
//! (measured, `examples/order_force.rs`), so any F0 ≥ 0, or an unknown one, is matched
//! at the library's force node; the RMS level check scales with F0 and is skipped below
//! half the node's force. An unknown excitation (NaN) is the line found in the record,
//! or none (F0 = 0, matched at the excitation node that masks the fewest orders).

use std::sync::Arc;

use serde::Serialize;

use super::stream::{WindowEstimate, WindowEstimator};
use crate::features::extractor::OrderMeasureConfig;
use crate::features::orders::Measurement;
use crate::features::{
    FeatureConfig, FeatureError, FeatureExtractor, FeatureSchema, FeatureVector,
};
use crate::library::SignatureLibrary;
use crate::record::{Record, RecordMeta, Units};
use crate::signal::ResamplePlan;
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
    /// Order-line model: which blocks of components are matched, of those the library
    /// holds.
    pub components: Components,
    /// Order-line model: the raw orders of a velocity or acceleration library are
    /// divided by `(2π k f)` or `(2π k f)²` (integrated to displacement in the frequency
    /// domain), with their noise, before they are matched.
    pub integrate: bool,
    /// Order-line model: how a record's order lines are measured (the fundamental
    /// searched within ±`search`, foreign lines masked, local noise floor; [`lines`]).
    /// The library's entries are always measured at the kinematic BPFO.
    pub measure: OrderMeasureConfig,
}

/// The blocks of order-line components the matcher compares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Components {
    /// Every block the library holds.
    #[default]
    All,
    /// The raw-spectrum orders (`ord_bpfo_*`) only.
    Raw,
    /// The squared-envelope orders (`ses_bpfo_*`) only.
    Envelope,
}

impl Components {
    /// Whether the raw-spectrum block is compared.
    pub fn raw(self) -> bool {
        matches!(self, Components::All | Components::Raw)
    }
    /// Whether the squared-envelope block is compared.
    pub fn envelope(self) -> bool {
        matches!(self, Components::All | Components::Envelope)
    }
}

impl MatcherConfig {
    /// Whether a record's level over the healthy entry's, `ratio`, is within
    /// [`MatcherConfig::level_tolerance`] either way (`NaN`: not).
    pub fn level_within(&self, ratio: f64) -> bool {
        ratio.is_finite() && ratio <= self.level_tolerance && ratio >= 1.0 / self.level_tolerance
    }

    /// Whether a record's level `ratio` ([`OrderStatistic::level_ratio`]) lets it be
    /// matched: `NaN` (not checked) does; at a known force, within
    /// [`MatcherConfig::level_tolerance`] either way; at an unknown force (its level
    /// then over the healthy entry's at the library's force node) only a ceiling,
    /// [`UNKNOWN_FORCE_SPAN`] times the tolerance: the record may be of any F0 up to
    /// that many times the node's, and a weaker one (F0 down to 0) is no sign of a wrong
    /// gain, but a healthy record in µm or mm read as metres is 10³–10⁶ too strong.
    pub fn level_ok(&self, ratio: f64, force_known: bool) -> bool {
        if ratio.is_nan() {
            true
        } else if force_known {
            self.level_within(ratio)
        } else {
            ratio <= self.level_tolerance * UNKNOWN_FORCE_SPAN
        }
    }
}

/// At an unknown force, the forces up to this many times the library's node that a
/// record's level is taken to allow ([`MatcherConfig::level_ok`]).
pub const UNKNOWN_FORCE_SPAN: f64 = 10.0;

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
            components: Components::All,
            integrate: true,
            measure: OrderMeasureConfig {
                search: lines::SEARCH,
                foreign_lines: true,
                local_noise: true,
                find_excitation: None,
            },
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
    #[error("the record is {got} but the library holds {library}")]
    Quantity {
        /// The record's.
        got: Quantity,
        /// The library's.
        library: Quantity,
    },
    /// A record of another length or rate than the library's window.
    #[error("the window has {got} sample{} at {rate} Hz; the library's entries are windows of {expected} samples at {library_rate} Hz{}", if *got == 1 { "" } else { "s" }, if got < expected { " (a shorter record cannot be matched against them)" } else { "" })]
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
    /// What the record's order lines were measured at: the defect's fundamental (BPFO)
    /// found in it, the slip and speed it implies, the excitation, the lines that are
    /// not the defect's, and the warnings they raise (`None` for the generic feature
    /// distance, or when the lines were measured at the kinematic BPFO unsearched).
    pub lines: Option<LineReport>,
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
    /// The record's level (the excitation's line `exc_line_amp` where the library holds
    /// it, else the RMS) over the healthy entry's at its operating point, scaled to the
    /// record's force; at an unknown force, over the healthy entry's at the library's
    /// force node ([`MatcherConfig::level_ok`]); `NaN`: not checked.
    pub level_ratio: f64,
    /// The detection band's statistic `T` (`NaN` without the band; accelerometer
    /// library, [`crate::features::envelope_orders`], "Detection band").
    #[serde(skip_serializing_if = "f64_is_nan")]
    pub band_t: f64,
    /// The detection band's threshold on `band_t` (`NaN` without the band).
    #[serde(skip_serializing_if = "f64_is_nan")]
    pub band_threshold: f64,
    /// The defect was detected by the detection band alone: the order lines the length
    /// is fitted on do not reject the healthy entry, so the length and shape are not
    /// determined (a warning says so).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub band_only: bool,
}

fn f64_is_nan(x: &f64) -> bool {
    x.is_nan()
}

/// A shape is named only when its share is at least this: twice as likely as every other
/// shape together (the shares are relative likelihoods under equal priors). Below it the
/// record says "defect" and how large, not which profile.
pub const SHAPE_DETERMINED_SHARE: f64 = 2.0 / 3.0;

impl Estimate {
    /// The defect's shape, or `None` when the shares do not single one out
    /// ([`SHAPE_DETERMINED_SHARE`]) or there is no defect.
    pub fn determined_shape(&self) -> Option<&'static str> {
        (self.defect && self.shape_share >= SHAPE_DETERMINED_SHARE).then_some(self.shape)
    }

    /// The defect's shape for people: `rectangle (shape share 0.91)`, or `shape
    /// undetermined (half-sine most likely, share 0.40)`.
    pub fn shape_phrase(&self) -> String {
        match self.determined_shape() {
            Some(shape) => format!("{shape} (shape share {:.2})", self.shape_share),
            None => format!(
                "shape undetermined ({} most likely, share {:.2})",
                self.shape, self.shape_share
            ),
        }
    }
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

mod generic;
mod grid;
pub mod lines;
mod orders;
mod outliers;
pub mod speed;

pub use lines::LineReport;
pub use speed::{SpeedError, SpeedEstimate};

use generic::GenericModel;
use grid::Grid;
pub use orders::profile::{ComponentFit, MatchDetail, ShapeProfile};
use orders::{OrderModel, Query, RunningSums};

/// A library prepared for matching.
#[derive(Debug, Clone)]
pub struct Matcher {
    config: MatcherConfig,
    schema: Arc<FeatureSchema>,
    // The prepared tables are immutable after `with_config` and shared by the clones a
    // service makes for its sensors (one preparation per library, not per stream).
    grid: Arc<Grid>,
    /// The generic feature distance (always prepared; used without order features).
    generic: Arc<GenericModel>,
    quantity: Quantity,
    sample_rate_hz: f64,
    window_samples: usize,
    extractor: Extractor,
    op: Option<OperatingPoint>,
    /// The order-line model, when the library has the order features.
    orders: Option<Arc<OrderModel>>,
    /// The windows a stream has matched so far ([`WindowEstimator::combined`]).
    running: Option<RunningSums>,
    /// The rate of the records a stream gives ([`Matcher::at_rate`]), when it is not the
    /// library's.
    record_rate_hz: Option<f64>,
    /// The resampler from the last record rate to the library's, kept between windows.
    resampler: Option<ResamplePlan>,
    resampled: Vec<f64>,
    /// What the last window's order lines were measured at.
    last_lines: Option<LineReport>,
    /// The factor that turns a record's samples into the library's SI units
    /// ([`Matcher::with_gain`]).
    gain: f64,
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
        if library.entries().is_empty() {
            return Err(MatchError::Library("no entries".into()));
        }
        let header = library.header();
        if let Some(sh) = header.shard {
            return Err(MatchError::Library(format!(
                "it is shard {sh} of a build, not a whole library: merge the shards first (`feeddiag library merge`)"
            )));
        }
        let grid = Grid::new(library);
        if grid.healthy_class().is_none() {
            return Err(MatchError::Library(
                "it has no healthy entry (shape `none`), which every match is judged against: build it with `none` among the grid's shapes".into(),
            ));
        }
        let generic = GenericModel::new(library, &grid)?;
        let orders = OrderModel::new(library, &grid, &config);
        // A record's order lines are measured as the configuration says; the library's
        // entries were at the kinematic BPFO.
        let mut feature_config = library.feature_config().clone();
        if orders.is_some() {
            let mut m = config.measure;
            if let (Some(lo), Some(hi)) = (grid.excitations.first(), grid.excitations.last()) {
                m.find_excitation = Some([*lo, *hi]);
            }
            feature_config.order_measure = m;
        }
        Ok(Matcher {
            config,
            schema: Arc::clone(library.schema()),
            generic: Arc::new(generic),
            orders: orders.map(Arc::new),
            grid: Arc::new(grid),
            quantity: header.quantity,
            sample_rate_hz: header.sample_rate_hz,
            window_samples: header.window_samples,
            extractor: Extractor::new(
                feature_config,
                header.sample_rate_hz,
                header.window_samples,
                header.quantity.units(),
            )?,
            op: None,
            running: None,
            record_rate_hz: None,
            resampler: None,
            resampled: Vec::new(),
            last_lines: None,
            gain: 1.0,
        })
    }

    /// The matcher for a stream of records sampled at `sample_rate_hz`: its windows
    /// ([`WindowEstimator::replan`]) are the library's window in seconds at that rate,
    /// resampled to the library's rate before their features are extracted
    /// ([`crate::signal::resample`]).
    pub fn at_rate(mut self, sample_rate_hz: f64) -> Self {
        self.record_rate_hz = Some(sample_rate_hz);
        self
    }

    /// The matcher for records in another unit than the library's SI one: each window's
    /// samples are multiplied by `gain`, the record's unit in the library's (1e-3 for
    /// mm, 9.806 65 for g; [`crate::record::Units::in_si`]), before its features.
    pub fn with_gain(mut self, gain: f64) -> Self {
        self.gain = gain;
        self
    }

    /// Samples of the library's window at `sample_rate_hz`: `round(window_s · fs)`.
    pub fn window_samples_at(&self, sample_rate_hz: f64) -> usize {
        (self.window_samples as f64 * sample_rate_hz / self.sample_rate_hz).round() as usize
    }

    /// The library's sample rate, Hz.
    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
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
        (self.generic.replicate_d2, self.generic.replicate_d2_defect)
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
        self.generic.interpolation_d2
    }

    /// The library's nearest-neighbour reference distance `D_ref`.
    pub fn reference_distance(&self) -> f64 {
        self.generic.reference_distance
    }

    /// Names and weights of the features used, heaviest first.
    pub fn weights(&self) -> Vec<(String, f64)> {
        self.generic.weights(&self.schema)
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
        if self.orders.is_some() {
            // The order-line model does not interpolate on the force, and an unknown
            // excitation (NaN) is looked for in each window.
            let mut o = *op;
            if o.excitation_hz.is_nan() {
                o.excitation_hz = self.grid.excitations[self.grid.excitations.len() / 2];
            }
            self.grid.brackets_orders(&o)?;
        } else {
            self.grid.brackets(op)?;
        }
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
        let measured: Vec<(&FeatureVector, Option<&Measurement>)> =
            windows.iter().map(|w| (w, None)).collect();
        self.estimate_measured(&measured, op)
    }

    /// As [`Matcher::estimate_features_mean`], with what the extractor measured of each
    /// window's order lines ([`lines`]): the fundamental found, the per-order noise, the
    /// lines that are not the defect's. The library is interpolated at the speed the
    /// fundamental implies; a fundamental beyond the search range gives `no_match`.
    fn estimate_measured(
        &self,
        windows: &[(&FeatureVector, Option<&Measurement>)],
        op: &OperatingPoint,
    ) -> Result<Estimate, MatchError> {
        if windows.is_empty() {
            return Err(MatchError::Library("no window to match".into()));
        }
        if let Some(om) = &self.orders {
            self.check_operating_point(op)?;
            let reports: Vec<LineReport> = windows
                .iter()
                .filter_map(|(_, m)| m.map(|m| lines::report(m, op, self.config.measure.search)))
                .collect();
            let op_m = self.measured_op(op, &reports);
            // The mean of the windows' components; its noise variance is the mean of
            // theirs over the number of windows.
            let mut sums = RunningSums::new(om.len(), op_m);
            for (w, m) in windows {
                sums.add(om, w, m.map(|m| &m.noise[..]));
            }
            let (y, v, rms) = sums.mean();
            let vq: Vec<f64> = v.iter().map(|v| v / windows.len() as f64).collect();
            if !vq.iter().all(|v| v.is_finite()) {
                return Err(MatchError::Library(
                    "the window's order-line noise floor is not finite: a sample too large to square (near 1e308), or features without `ord_bpfo_noise`".into(),
                ));
            }
            let query = Query {
                y: &y,
                noise_var: &vq,
                rms,
                detect: Some(&sums.detect),
            };
            let mut e = om.estimate(&self.grid, &self.config, &query, &op_m)?;
            // (A fundamental beyond the search makes it `no_match` whatever the fit.)
            let left_out = if self.config.measure.foreign_lines && !lines::beyond(&reports) {
                match outliers::refit(om, &self.grid, &self.config, &query, &op_m, &e)? {
                    Some((refit, k)) => {
                        e = refit;
                        k
                    }
                    None => Vec::new(),
                }
            } else {
                Vec::new()
            };
            lines::attach(&mut e, reports);
            lines::left_out(&mut e, &left_out, om.bpfo(op_m.speed_rad_s));
            lines::level_refused(&mut e, &self.config, &op_m, om.level_name());
            if e.statistic.is_some_and(|s| s.band_only) {
                if let Some(r) = e.lines.as_mut() {
                    r.warnings.push(
                        "detected in the squared envelope of the first mode's band alone (a gently ramped or shallow defect): the order lines the length is fitted on do not tell it from healthy, so its length and shape are not determined".into(),
                    );
                }
            }
            return Ok(e);
        }
        let windows: Vec<FeatureVector> = windows.iter().map(|(w, _)| (*w).clone()).collect();
        let windows = &windows[..];
        self.check_operating_point(op)?;
        self.generic
            .estimate_mean(&self.grid, &self.config, &self.schema, windows, op)
    }

    /// What the order-line match of [`Matcher::estimate_features_mean`] rests on: the
    /// record's components against the best fit's, and the `χ²` profile over length
    /// (`None` without order features). The estimate is not changed by asking.
    ///
    /// # Errors
    /// As [`Matcher::estimate_features_mean`].
    pub fn detail_features_mean(
        &self,
        windows: &[FeatureVector],
        op: &OperatingPoint,
    ) -> Result<Option<MatchDetail>, MatchError> {
        let Some(om) = &self.orders else {
            return Ok(None);
        };
        if windows.is_empty() {
            return Err(MatchError::Library("no window to match".into()));
        }
        self.check_operating_point(op)?;
        // The operating point of the estimate (an unknown excitation's node as there).
        let op = &self.measured_op(op, &[]);
        let mut sums = RunningSums::new(om.len(), *op);
        for w in windows {
            sums.add(om, w, None);
        }
        let (y, v, rms) = sums.mean();
        let vq: Vec<f64> = v.iter().map(|v| v / windows.len() as f64).collect();
        let query = Query {
            y: &y,
            noise_var: &vq,
            rms,
            detect: None,
        };
        om.detail(&self.grid, &self.config, &query, op).map(Some)
    }

    /// What the running estimate of a stream ([`WindowEstimator::combined`] with
    /// `independent_windows`) rests on, as [`Matcher::detail_features_mean`]; `None`
    /// without order features or before the first window.
    pub fn detail_combined(&self, independent_windows: f64) -> Option<MatchDetail> {
        let (om, r) = (self.orders.as_ref()?, self.running.as_ref()?);
        if r.windows == 0 {
            return None;
        }
        let (y, v, rms) = r.mean();
        let vq: Vec<f64> = v.iter().map(|v| v / independent_windows.max(1.0)).collect();
        let query = Query {
            y: &y,
            noise_var: &vq,
            rms,
            detect: None,
        };
        om.detail(&self.grid, &self.config, &query, &r.op).ok()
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
        let (v, m) = self.window_features(record, op)?;
        self.estimate_measured(&[(&v, m.as_ref())], op)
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
        let measured: Vec<(&FeatureVector, Option<&Measurement>)> =
            features.iter().map(|(v, m)| (v, m.as_ref())).collect();
        self.estimate_measured(&measured, op)
    }

    /// The operating point the library is interpolated at: the speed the measured
    /// fundamental implies (the mean over the windows; kept inside the grid), and the
    /// excitation found when none was given.
    fn measured_op(&self, op: &OperatingPoint, reports: &[LineReport]) -> OperatingPoint {
        let mut m = *op;
        if m.excitation_hz.is_nan() {
            let ex = &self.grid.excitations;
            let found = reports.iter().find_map(|r| r.excitation_hz);
            m.excitation_hz = match (found, ex.first(), ex.last()) {
                (Some(f), Some(&lo), Some(&hi)) => f.clamp(lo, hi),
                // None: F0 = 0, and the node whose harmonics mask the fewest orders
                // (the order lines do not depend on the excitation when there is none).
                _ => {
                    if found.is_none() && !reports.is_empty() {
                        m.force_n = 0.0;
                    }
                    self.quietest_excitation(op, reports)
                }
            };
        }
        if reports.is_empty() {
            return m;
        }
        let speed =
            reports.iter().map(|r| r.implied_speed_rad_s).sum::<f64>() / reports.len() as f64;
        if let (Some(&lo), Some(&hi)) = (self.grid.speeds.first(), self.grid.speeds.last()) {
            if speed.is_finite() {
                m.speed_rad_s = speed.clamp(lo, hi);
            }
        }
        m
    }

    fn window_features(
        &mut self,
        record: &Record,
        op: &OperatingPoint,
    ) -> Result<(FeatureVector, Option<Measurement>), MatchError> {
        let rate = record.meta.sample_rate_hz;
        let same_rate = (rate - self.sample_rate_hz).abs() <= 1e-9 * self.sample_rate_hz;
        let window_error = || MatchError::Window {
            got: record.len(),
            rate,
            expected: self.window_samples,
            library_rate: self.sample_rate_hz,
        };
        if (same_rate && record.len() != self.window_samples)
            || (!same_rate
                && (!(rate.is_finite() && rate > 0.0)
                    || record.len() != self.window_samples_at(rate)))
        {
            return Err(window_error());
        }
        // Fault frequencies follow the shaft speed of the operating point.
        let mut r = record.clone();
        if !same_rate {
            // Another rate: the window resampled to the library's (anti-alias low-pass
            // included), so the library's extractor sees what it was built on.
            let plan = match self.resampler.take() {
                Some(p) if p.from_hz() == rate => p,
                _ => ResamplePlan::new(rate, self.sample_rate_hz)
                    .map_err(|e| MatchError::Features(FeatureError::from(e)))?,
            };
            let plan = self.resampler.insert(plan);
            plan.process(&record.samples, &mut self.resampled)
                .map_err(|e| MatchError::Features(FeatureError::from(e)))?;
            if self.resampled.len() != self.window_samples {
                return Err(window_error());
            }
            r.samples.clear();
            r.samples.extend_from_slice(&self.resampled);
            r.meta.sample_rate_hz = self.sample_rate_hz;
        }
        if self.gain != 1.0 {
            for v in &mut r.samples {
                *v *= self.gain;
            }
        }
        r.meta.shaft_speed_hz = Some(op.speed_rad_s / (2.0 * std::f64::consts::PI));
        // The excitation's lines are removed before the order lines are measured (an
        // unknown excitation, NaN, is looked for).
        r.meta.excitation = op
            .excitation_hz
            .is_finite()
            .then_some(crate::record::Excitation {
                frequency_hz: op.excitation_hz,
                force_n: op.force_n,
            });
        let v = self.extractor.inner.extract(&r)?;
        let m = self
            .extractor
            .inner
            .last_analysis()
            .order_measurement
            .clone();
        Ok((v, m))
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

    /// The excitation node whose first three harmonics come within two bins of the
    /// fewest orders of the (measured) BPFO.
    fn quietest_excitation(&self, op: &OperatingPoint, reports: &[LineReport]) -> f64 {
        let ex = &self.grid.excitations;
        let Some(om) = &self.orders else {
            return ex[ex.len() / 2];
        };
        let bpfo = reports
            .first()
            .map_or_else(|| om.bpfo(op.speed_rad_s), |r| r.bpfo_hz);
        let df = om.bin_hz();
        let masked = |e: f64| {
            (1..=om.max_order())
                .filter(|&k| {
                    let f = f64::from(k) * bpfo;
                    (1..=3).any(|m| (f - f64::from(m) * e).abs() <= 2.0 * df)
                })
                .count()
        };
        // Ties: the middle node first.
        let mid = ex.len() / 2;
        let mut order: Vec<usize> = (0..ex.len()).collect();
        order.sort_by_key(|&i| (i as isize - mid as isize).unsigned_abs());
        order
            .into_iter()
            .min_by_key(|&i| masked(ex[i]))
            .map_or(ex[mid], |i| ex[i])
    }

    /// Add a window's features to the running sums of [`WindowEstimator::combined`].
    fn accumulate(
        &mut self,
        features: &FeatureVector,
        m: Option<&Measurement>,
        op: OperatingPoint,
    ) {
        let Some(om) = &self.orders else {
            return;
        };
        let report = m.map(|m| lines::report(m, &op, self.config.measure.search));
        let op = self.measured_op(&op, report.as_slice());
        let r = self
            .running
            .get_or_insert_with(|| RunningSums::new(om.len(), op));
        r.add(om, features, m.map(|m| &m.noise[..]));
        r.op = op;
        if let Some(rep) = report {
            self.last_lines = Some(rep);
        }
    }
}

impl WindowEstimator for Matcher {
    type Estimate = Estimate;
    type Error = MatchError;

    /// Match the window, and add it to the running sums of
    /// [`WindowEstimator::combined`].
    fn estimate(&mut self, window: &Record) -> Result<Estimate, MatchError> {
        let op = self.operating_point_of(window)?;
        let (features, m) = self.window_features(window, &op)?;
        let estimate = self.estimate_measured(&[(&features, m.as_ref())], &op)?;
        self.accumulate(&features, m.as_ref(), op);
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
        let vq: Vec<f64> = v.iter().map(|v| v / independent_windows.max(1.0)).collect();
        if !vq.iter().all(|v| v.is_finite()) {
            return None;
        }
        let query = Query {
            y: &y,
            noise_var: &vq,
            rms,
            detect: None,
        };
        let mut e = om.estimate(&self.grid, &self.config, &query, &r.op).ok()?;
        // The lines of the last window.
        lines::attach(&mut e, self.last_lines.iter().cloned().collect());
        lines::level_refused(&mut e, &self.config, &r.op, om.level_name());
        Some(e)
    }

    /// A window without a usable signal (a dead or clipped sensor) is not matched, nor
    /// added to the windows taken together: its estimate is "no match", at quality 0
    /// (the streaming diagnoser gives it the class `no_signal`).
    fn no_signal(
        &mut self,
        _window: &Record,
        _issue: &super::validity::SignalIssue,
    ) -> Option<Estimate> {
        Some(Estimate {
            defect: false,
            shape: "none",
            shape_share: 0.0,
            healthy_share: 0.0,
            length_mm: Interval::NONE,
            depth_mm: DepthInterval::NONE,
            match_quality: 0.0,
            no_match: true,
            best_distance: f64::NAN,
            band_size: 0,
            nearest: Vec::new(),
            statistic: None,
            lines: None,
        })
    }

    /// The library's entries are windows of one length: a stream shorter than that
    /// cannot be matched.
    fn replan(&self, len: usize) -> Result<Self, MatchError> {
        let rate = self.record_rate_hz.unwrap_or(self.sample_rate_hz);
        if len == self.window_samples_at(rate) {
            Ok(self.clone())
        } else {
            Err(MatchError::Window {
                got: len,
                rate,
                expected: self.window_samples,
                library_rate: self.sample_rate_hz,
            })
        }
    }
}
