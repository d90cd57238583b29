//! The order-line likelihood: the matcher's model for libraries with the order lines
//! (`ord_bpfo_*` features; module documentation of [`super`], "Order-line likelihood").

use std::collections::BTreeMap;

use super::grid::{find, Brackets, Grid};
use super::{
    DepthInterval, Estimate, Interval, MatchError, MatcherConfig, Neighbour, OperatingPoint,
    OrderStatistic,
};
use crate::features::FeatureVector;
use crate::library::{DefectShape, SignatureLibrary};
use crate::machine::geometry::BearingGeometry;
use crate::numeric::gamma::{chi2_isf, chi2_sf};

pub(super) mod align;
pub(super) mod band;
mod bounds;
pub(super) mod profile;

/// A record's order-line components as matched: the components, the noise variance of
/// each component, and the record's level (for the level check: the excitation's line
/// where the library has it, else the RMS).
#[derive(Debug, Clone, Copy)]
pub(super) struct Query<'a> {
    pub(super) y: &'a [f64],
    pub(super) noise_var: &'a [f64],
    pub(super) rms: f64,
    /// The detection band's lines ([`band`]), where the library and the windows have
    /// them and the windows are independent.
    pub(super) detect: Option<&'a band::DetectSums>,
}

/// Sums of windows' order components, their noise variances and mean squares: the mean
/// of several windows ([`Matcher::estimate_features_mean`]) and the running estimate of
/// a stream ([`WindowEstimator::combined`]), in bounded memory whatever its length.
#[derive(Debug, Clone)]
pub(super) struct RunningSums {
    y: Vec<f64>,
    count: Vec<usize>,
    /// Per component: the sum of the windows' noise variances.
    v: Vec<f64>,
    rms2: f64,
    pub(super) windows: usize,
    pub(super) op: OperatingPoint,
    /// The detection band's lines of the windows ([`band`]).
    pub(super) detect: band::DetectSums,
}

impl RunningSums {
    pub(super) fn new(components: usize, op: OperatingPoint) -> Self {
        RunningSums {
            y: vec![0.0; components],
            count: vec![0; components],
            v: vec![0.0; components],
            rms2: 0.0,
            windows: 0,
            op,
            detect: band::DetectSums::default(),
        }
    }

    /// Add one window's features (components scaled as the model's, at the sums'
    /// operating point); `noise`: the noise `σ_c` of each order's raw-spectrum line
    /// (orders 1, 2, ...: the local floor of [`crate::features::orders`]), else the
    /// features' block noise (`ord_bpfo_noise`, `ses_bpfo_noise`) for every one.
    pub(super) fn add(&mut self, om: &OrderModel, features: &FeatureVector, noise: Option<&[f64]>) {
        let scale = om.scales(self.op.speed_rad_s);
        let mut y = order_components(&om.names, features);
        om.refer_follower(&mut y);
        for (j, x) in y.into_iter().enumerate() {
            if x.is_finite() {
                self.y[j] += x * scale[j];
                self.count[j] += 1;
            }
        }
        let block_noise: Vec<f64> = om
            .noise_names
            .iter()
            .map(|n| features.get(n).unwrap_or(f64::NAN))
            .collect();
        for (j, v) in self.v.iter_mut().enumerate() {
            let b = om.block[j];
            let k = om.order[j] as usize;
            let s = noise
                .filter(|_| om.raw_block[b] && om.power[j] == 0)
                .and_then(|n| n.get(k.wrapping_sub(1)).copied())
                .filter(|s| s.is_finite())
                .unwrap_or(block_noise[b]);
            *v += (s * s) * (scale[j] * scale[j]);
        }
        self.rms2 += features.get(om.level_name).unwrap_or(f64::NAN).powi(2);
        self.windows += 1;
        if let Some(d) = &om.detect {
            let amps: Vec<f64> = d
                .names
                .iter()
                .map(|n| features.get(n).unwrap_or(f64::NAN))
                .collect();
            let sigma = features.get("sesd_bpfo_noise").unwrap_or(f64::NAN);
            self.detect.add(&amps, sigma);
        }
    }

    /// The mean components (`NaN` where no window had one), the mean noise variance of
    /// one window's components, and the level (RMS over the windows of the level
    /// feature).
    pub(super) fn mean(&self) -> (Vec<f64>, Vec<f64>, f64) {
        let k = self.windows as f64;
        let y = self
            .y
            .iter()
            .zip(&self.count)
            .map(|(&s, &c)| if c > 0 { s / c as f64 } else { f64::NAN })
            .collect();
        let v = self.v.iter().map(|v| v / k).collect();
        (y, v, (self.rms2 / k).sqrt())
    }
}

/// Components of the order-line model: `|X_1|`, then `Re Y_k`, `Im Y_k` for `k ≥ 2`
/// ([`crate::features::orders`]).
#[derive(Debug, Clone)]
pub(super) struct OrderModel {
    /// The bearing whose BPFO the orders are of.
    bearing: BearingGeometry,
    /// The DFT bin of the library's windows, Hz.
    bin_hz: f64,
    /// Feature names of the components.
    names: Vec<String>,
    /// Order of each component.
    order: Vec<u32>,
    /// Block of each component: an index into `noise_names` (raw orders, envelope
    /// orders).
    block: Vec<usize>,
    /// The noise feature of each block (`ord_bpfo_noise`, `ses_bpfo_noise`).
    noise_names: Vec<&'static str>,
    /// Whether each block is of the raw spectrum (masked near the excitation's lines).
    raw_block: Vec<bool>,
    /// Power `p` of the integration of each component: the raw orders of a velocity
    /// (1) or acceleration (2) library divided by `(2π k f)^p`; 0 otherwise.
    power: Vec<i32>,
    /// The level feature: `exc_line_amp` where the library has it, else `rms`.
    level_name: &'static str,
    /// Per entry: the components (library units, scaled by `(2π k f)^−p`).
    y: Vec<Vec<f64>>,
    /// Per entry and component: the noise variance `σ_c²` (scaled likewise).
    v: Vec<Vec<f64>>,
    /// Per entry: the level (the excitation's line, or the RMS of the window).
    rms: Vec<f64>,
    /// Per axis (speed, excitation, length, log-depth) and component: the
    /// leave-one-node-out residual's mean square relative to the component's mean square
    /// over the defect entries.
    pub(super) loo: [Vec<f64>; 4],
    /// Per axis, entry and component: the leave-one-node-out squared residual
    /// ([`Matcher::order_residuals`]).
    r2: [Vec<Vec<f64>>; 4],
    /// The detection band ([`band`]), where the library has it and the envelope is
    /// compared.
    detect: Option<band::DetectBand>,
    /// (shape, depth node, length node) → class, for the search.
    grid: BTreeMap<(DefectShape, usize, usize), usize>,
    /// The defect shapes of the grid, in order.
    shapes: Vec<DefectShape>,
    /// Per block: whether its phase reference is profiled (a common rotation
    /// `e^{ikδ}` of its lines fitted per hypothesis) instead of taken as measured.
    profiled: Vec<bool>,
    /// The component range of each block.
    ranges: Vec<std::ops::Range<usize>>,
    /// The raw block whose lines are referred to the squared envelope's reference, and
    /// that block (features `ord_bpfo_k1_sesref_*`: both blocks on one reference, one
    /// rotation; [`crate::features::envelope_orders`]).
    follower: Option<(usize, usize)>,
    /// Per component: it is the real part of a (re, im) pair that a reference rotation
    /// turns.
    pair: Vec<bool>,
    /// Per block: whether its reference is fitted (profiled, and not following
    /// another's).
    fitted: Vec<bool>,
    /// Per block: the pairs (their real parts' components) its fitted rotation turns:
    /// its own, and a follower's.
    group: Vec<Vec<usize>>,
    /// Per class and component of an aligned group: the mean over the class's entries of
    /// the larger of the speed and excitation leave-one-node-out residuals (of the
    /// aligned lines): the model error between nodes, which does not vanish towards a
    /// node as a smooth error would ([`align`]).
    jitter_r2: Vec<Vec<f64>>,
    /// The squared-envelope lines' references aligned across operating nodes
    /// ([`align`]).
    alignment: align::Alignment,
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
    /// The model of `library` on `grid`, if it holds the order features (raw orders
    /// `ord_bpfo_*`, squared-envelope orders `ses_bpfo_*`, or both), with the blocks
    /// `config.components` selects.
    pub(super) fn new(
        library: &SignatureLibrary,
        grid: &Grid,
        config: &MatcherConfig,
    ) -> Option<Self> {
        let bearing = library.feature_config().bearing?;
        let header = library.header();
        let bin_hz = header.sample_rate_hz / header.window_samples as f64;
        let schema = library.schema();
        let idx = |n: &str| schema.names.iter().position(|x| x == n);
        let rms_col = idx("rms")?;
        let (mut names, mut order, mut block, mut power) = (vec![], vec![], vec![], vec![]);
        let (mut noise_names, mut raw_block) = (Vec::new(), Vec::new());
        let p_raw = match (config.integrate, header.quantity) {
            (true, crate::simulate::Quantity::Acceleration) => 2,
            (true, crate::simulate::Quantity::Velocity) => 1,
            _ => 0,
        };
        for (prefix, noise, raw, wanted) in [
            ("ord_bpfo", "ord_bpfo_noise", true, config.components.raw()),
            (
                "ses_bpfo",
                "ses_bpfo_noise",
                false,
                config.components.envelope(),
            ),
        ] {
            let first = format!("{prefix}_k1_amp");
            if !wanted || idx(noise).is_none() || idx(&first).is_none() {
                continue;
            }
            let b = noise_names.len();
            noise_names.push(noise);
            raw_block.push(raw);
            let p = if raw { p_raw } else { 0 };
            names.push(first);
            order.push(1);
            block.push(b);
            power.push(p);
            for k in 2..=20u32 {
                let (re, im) = (format!("{prefix}_k{k}_re"), format!("{prefix}_k{k}_im"));
                if idx(&re).is_none() || idx(&im).is_none() {
                    break;
                }
                names.push(re);
                names.push(im);
                order.extend([k, k]);
                block.extend([b, b]);
                power.extend([p, p]);
            }
        }
        if names.is_empty() {
            return None;
        }
        // Both blocks on one reference: the raw fundamental referred to the squared
        // envelope's replaces its amplitude (two components, order 1), where the library
        // has it and the raw orders are integrated (their own reference is then noise).
        let follower = match (
            raw_block.iter().position(|&r| r),
            raw_block.iter().position(|&r| !r),
        ) {
            (Some(rb), Some(sb))
                if p_raw > 0
                    && idx("ord_bpfo_k1_sesref_re").is_some()
                    && idx("ord_bpfo_k1_sesref_im").is_some() =>
            {
                let j = names.iter().position(|n| n == "ord_bpfo_k1_amp")?;
                names.splice(
                    j..=j,
                    [
                        "ord_bpfo_k1_sesref_re".to_string(),
                        "ord_bpfo_k1_sesref_im".to_string(),
                    ],
                );
                order.insert(j, 1);
                block.insert(j, rb);
                power.insert(j, p_raw);
                Some((rb, sb))
            }
            _ => None,
        };
        let noise_cols: Vec<usize> = noise_names.iter().filter_map(|n| idx(n)).collect();
        // The level reference: the excitation's line where every entry has it.
        let exc_col = idx("exc_line_amp").filter(|&c| {
            library
                .entries()
                .iter()
                .all(|e| e.features.values()[c].is_finite())
        });
        let (level_name, level_col) = match exc_col {
            Some(c) => ("exc_line_amp", c),
            None => ("rms", rms_col),
        };
        let cols: Vec<usize> = names.iter().filter_map(|n| idx(n)).collect();
        let mut om = OrderModel {
            bearing,
            bin_hz,
            names,
            order,
            block,
            noise_names,
            raw_block,
            power,
            level_name,
            y: Vec::new(),
            v: Vec::new(),
            rms: library
                .entries()
                .iter()
                .map(|e| e.features.values()[level_col])
                .collect(),
            loo: [Vec::new(), Vec::new(), Vec::new(), Vec::new()],
            r2: std::array::from_fn(|_| Vec::new()),
            grid: class_grid(grid),
            shapes: Vec::new(),
            profiled: Vec::new(),
            ranges: Vec::new(),
            follower: None,
            pair: Vec::new(),
            fitted: Vec::new(),
            group: Vec::new(),
            jitter_r2: Vec::new(),
            alignment: align::Alignment::default(),
            detect: if config.components.envelope() {
                band::DetectBand::new(&schema.names, library.entries().len(), |i, c| {
                    library.entries()[i].features.values()[c]
                })
            } else {
                None
            },
        };
        om.follower = follower;
        om.pair = (0..om.names.len())
            .map(|j| {
                j + 1 < om.names.len()
                    && om.names[j].ends_with("_re")
                    && om.names[j + 1].ends_with("_im")
                    && om.order[j] == om.order[j + 1]
                    && om.block[j] == om.block[j + 1]
            })
            .collect();
        for e in library.entries() {
            let scale = om.scales(e.inputs.speed_rad_s);
            let f = e.features.values();
            let mut y: Vec<f64> = cols.iter().map(|&c| f[c]).collect();
            om.refer_follower(&mut y);
            om.y.push(y.iter().zip(&scale).map(|(v, s)| v * s).collect());
            om.v.push(
                om.block
                    .iter()
                    .zip(&scale)
                    .map(|(&b, s)| f[noise_cols[b]].powi(2) * (s * s))
                    .collect(),
            );
        }
        // Every block but the raw displacement orders has its phase reference profiled
        // (module documentation of `super`, "Phase reference").
        om.profiled = (0..om.noise_names.len())
            .map(|b| {
                !(om.raw_block[b]
                    && om
                        .block
                        .iter()
                        .zip(&om.power)
                        .any(|(&bb, &p)| bb == b && p == 0))
            })
            .collect();
        om.shapes = om.grid.keys().map(|k| k.0).collect();
        om.shapes.dedup();
        om.ranges = om.block_ranges();
        om.fitted = (0..om.noise_names.len())
            .map(|b| om.profiled[b] && om.follower.is_none_or(|(f, _)| f != b))
            .collect();
        om.group = (0..om.noise_names.len())
            .map(|b| {
                if !om.fitted[b] {
                    return Vec::new();
                }
                (0..om.len())
                    .filter(|&j| {
                        om.pair[j]
                            && (om.block[j] == b
                                || om.follower.is_some_and(|(f, l)| l == b && om.block[j] == f))
                    })
                    .collect()
            })
            .collect();
        om.alignment = om.align(grid);
        let plain = om.residuals(grid);
        let blocks: Vec<usize> = (0..om.noise_names.len())
            .filter(|&b| om.aligned_block(b))
            .collect();
        om.r2 = if blocks.is_empty() {
            plain
        } else {
            // Speed and excitation residuals of the aligned lines, re and im averaged (the
            // rotation back mixes them); length and depth as they are ([`align`]).
            let y = om.y.clone();
            for (i, yi) in om.y.iter_mut().enumerate() {
                for &b in &blocks {
                    align::rotate_pairs(yi, &om.group[b], &om.order, om.alignment.delta[i][b]);
                }
            }
            let [mut rs, mut rx, _, _] = om.residuals(grid);
            om.y = y;
            for r2 in [&mut rs, &mut rx] {
                for row in r2.iter_mut() {
                    for &b in &blocks {
                        for &j in &om.group[b] {
                            let m = 0.5 * (row[j] + row[j + 1]);
                            row[j] = m;
                            row[j + 1] = m;
                        }
                    }
                }
            }
            let [_, _, rl, rd] = plain;
            [rs, rx, rl, rd]
        };
        if !blocks.is_empty() {
            let n = om.len();
            let mut sum = vec![vec![0.0; n]; grid.classes.len()];
            let mut count = vec![0usize; grid.classes.len()];
            for (&(c, _, _, _), &i) in &grid.at {
                count[c] += 1;
                for &b in &blocks {
                    for &j in &om.group[b] {
                        for j in [j, j + 1] {
                            sum[c][j] += om.r2[Axis::Speed as usize][i][j]
                                .max(om.r2[Axis::Excitation as usize][i][j]);
                        }
                    }
                }
            }
            om.jitter_r2 = sum
                .into_iter()
                .zip(count)
                .map(|(v, k)| v.into_iter().map(|x| x / k.max(1) as f64).collect())
                .collect();
        }
        om.loo = om.loo_summary(grid);
        Some(om)
    }

    pub(super) fn len(&self) -> usize {
        self.names.len()
    }

    /// The raw-spectrum components of each order `k ≥ 2`: the orders a foreign line in
    /// the record's spectrum can fall on and be left out of a fit
    /// ([`super::outliers`]; order 1 is every other order's phase reference).
    pub(super) fn raw_orders(&self) -> Vec<(u32, Vec<usize>)> {
        let mut out: Vec<(u32, Vec<usize>)> = Vec::new();
        for j in 0..self.len() {
            let k = self.order[j];
            if k < 2 || !self.raw_block[self.block[j]] {
                continue;
            }
            match out.iter_mut().find(|e| e.0 == k) {
                Some(e) => e.1.push(j),
                None => out.push((k, vec![j])),
            }
        }
        out
    }

    /// The scale of each component at motor speed `speed_rad_s`: `(2π k f)^−p` for the
    /// integrated raw orders (f = BPFO), 1 otherwise (exactly, so that a displacement
    /// library's components are the features themselves).
    pub(super) fn scales(&self, speed_rad_s: f64) -> Vec<f64> {
        let bpfo = self
            .bearing
            .fault_frequencies(speed_rad_s / (2.0 * std::f64::consts::PI))
            .bpfo_hz;
        self.order
            .iter()
            .zip(&self.power)
            .map(|(&k, &p)| {
                if p == 0 {
                    1.0
                } else {
                    (2.0 * std::f64::consts::PI * f64::from(k) * bpfo).powi(-p)
                }
            })
            .collect()
    }

    /// Which of the record's components `yq` are compared at `op`: the measured ones,
    /// less the raw orders the excitation's lines took (an order within two bins of one of
    /// the first three harmonics of the excitation is not measured, features::orders).
    /// One rule for the estimate and for its detail (`orders/profile.rs`).
    pub(super) fn compared(&self, yq: &[f64], op: &OperatingPoint) -> Vec<bool> {
        let bpfo = self.bpfo(op.speed_rad_s);
        let df = self.bin_hz;
        (0..self.len())
            .map(|j| {
                let f = f64::from(self.order[j]) * bpfo;
                yq[j].is_finite()
                    && (!op.excitation_hz.is_finite()
                        || !self.raw_block[self.block[j]]
                        || (1..=3).all(|m| (f - f64::from(m) * op.excitation_hz).abs() > 2.0 * df))
            })
            .collect()
    }

    /// The kinematic BPFO at `speed_rad_s`, Hz.
    /// The feature the level check reads: `exc_line_amp` or `rms`.
    pub(super) fn level_name(&self) -> &'static str {
        self.level_name
    }

    pub(super) fn bpfo(&self, speed_rad_s: f64) -> f64 {
        self.bearing
            .fault_frequencies(speed_rad_s / (2.0 * std::f64::consts::PI))
            .bpfo_hz
    }

    /// The DFT bin of the library's windows, Hz.
    pub(super) fn bin_hz(&self) -> f64 {
        self.bin_hz
    }

    /// The highest order of the components.
    pub(super) fn max_order(&self) -> u32 {
        self.order.iter().copied().max().unwrap_or(1)
    }

    /// The `χ²` of one point of the search: the bilinear mix `w` of the corners `cs`
    /// (with the interpolation's model error, `gl`/`gd` of length and depth), against
    /// the record's components `yq` of noise variance `vq`, over the `mask`ed
    /// components; `yi`/`vi` receive the point's components and their variance. The
    /// phase reference (order 1's phase of each block, measured with noise) rotates
    /// order k's line by k times its error δ (variance s² = σ_1²/|X_1|², capped at
    /// 1 rad²): the error k·δ·|Y_k| lies across Y_k, so Re gets k²s²·Im² and Im
    /// k²s²·Re² of the hypothesis' line. [`profile`] evaluates the same.
    ///
    /// The sum runs over the components in order, each formed when it is reached (a
    /// component's partner, whose line its phase term needs, just before); once the
    /// partial sum exceeds `bound` the rest cannot bring it back (every term is ≥ 0),
    /// and the point is abandoned: `+∞`, with `yi`/`vi` incomplete. Below the bound the
    /// value is the full sum, to the bit (`bound` = `+∞`: always).
    #[allow(clippy::too_many_arguments)]
    fn point_chi2(
        &self,
        cs: &[&ClassAt; 4],
        w: &[f64; 4],
        (gl, gd): (f64, f64),
        (yq, vq): (&[f64], &[f64]),
        mask: &[bool],
        (yi, vi): (&mut Vec<f64>, &mut Vec<f64>),
        bound: f64,
    ) -> f64 {
        if self.profiled_blocks() > 0 {
            return self.point_chi2_fitted(cs, w, (gl, gd), (yq, vq), mask, (yi, vi), bound);
        }
        let n = self.len().min(vq.len());
        yi.clear();
        vi.clear();
        let component = |j: usize| mix(cs, w, (gl, gd), vq, j);
        let mut start = 0;
        let mut s2 = 1.0;
        let mut chi2 = 0.0;
        for j in 0..n {
            if yi.len() <= j {
                let (y, v) = component(j);
                yi.push(y);
                vi.push(v);
            }
            // The phase-reference term, per block (each block's first component is its
            // order 1's amplitude, then (re, im) of orders 2, 3, ...).
            if j == 0 || self.block[j] != self.block[j - 1] {
                start = j;
                s2 = linearised_s2(vq[j], yi[j]);
            } else if self.raw_block[self.block[j]] && self.power[j] == 0 {
                // Only the raw displacement orders (where it was measured:
                // tests/field.rs); the other blocks fit their reference
                // (`point_chi2_fitted`).
                let partner = if (j - start) % 2 == 1 { j + 1 } else { j - 1 };
                if partner < n && yi.len() <= partner {
                    let (y, v) = component(partner);
                    yi.push(y);
                    vi.push(v);
                }
                let k = f64::from(self.order[j]);
                if let Some(&yp) = yi.get(partner) {
                    if yp.is_finite() {
                        vi[j] += k * k * s2 * yp * yp;
                    }
                }
            }
            if mask[j] {
                let d = yq[j] - yi[j];
                if d.is_finite() {
                    chi2 += d * d / vi[j].max(f64::MIN_POSITIVE);
                    if chi2 > bound {
                        return f64::INFINITY;
                    }
                }
            }
        }
        chi2
    }

    /// [`OrderModel::point_chi2`] for a model with blocks whose phase reference is
    /// fitted ([`OrderModel::rotate_to_fit`]; module documentation of `super`, "Phase
    /// reference"). A rotation-free lower bound is formed first (a fitted pair's term is
    /// at least `(|q| − |h|)² / max(v_re, v_im)` whatever the rotation): above `bound`,
    /// the point is abandoned (`+∞`), as there.
    #[allow(clippy::too_many_arguments)]
    fn point_chi2_fitted(
        &self,
        cs: &[&ClassAt; 4],
        w: &[f64; 4],
        (gl, gd): (f64, f64),
        (yq, vq): (&[f64], &[f64]),
        mask: &[bool],
        (yi, vi): (&mut Vec<f64>, &mut Vec<f64>),
        bound: f64,
    ) -> f64 {
        let n = self.len().min(vq.len());
        yi.clear();
        vi.clear();
        for j in 0..n {
            let (y, v) = mix(cs, w, (gl, gd), vq, j);
            yi.push(y);
            vi.push(v);
        }
        // The linearised reference term of the blocks that are not fitted.
        let mut start = 0;
        let mut s2 = 1.0;
        for j in 0..n {
            if j == 0 || self.block[j] != self.block[j - 1] {
                start = j;
                s2 = linearised_s2(vq[j], yi[j]);
                continue;
            }
            if self.profiled[self.block[j]] {
                continue;
            }
            let partner = if (j - start) % 2 == 1 { j + 1 } else { j - 1 };
            let k = f64::from(self.order[j]);
            if let Some(&yp) = yi.get(partner) {
                if yp.is_finite() {
                    vi[j] += k * k * s2 * yp * yp;
                }
            }
        }
        if bound.is_finite() {
            let mut lower = 0.0;
            let mut j = 0;
            while j < n {
                let paired = self.profiled[self.block[j]] && self.pair[j] && j + 1 < n;
                if paired {
                    if mask[j] && mask[j + 1] {
                        let dq = yq[j].hypot(yq[j + 1]) - yi[j].hypot(yi[j + 1]);
                        let wmin = 1.0 / vi[j].max(vi[j + 1]).max(f64::MIN_POSITIVE);
                        if dq.is_finite() {
                            lower += wmin * dq * dq;
                        }
                    }
                    j += 2;
                    continue;
                }
                if mask[j] {
                    let d = yq[j] - yi[j];
                    if d.is_finite() {
                        lower += d * d / vi[j].max(f64::MIN_POSITIVE);
                    }
                }
                j += 1;
            }
            if lower > bound {
                return f64::INFINITY;
            }
        }
        let mut start = 0;
        let mut chi2 = 0.0;
        for j in 0..=n {
            if j == n || (j > 0 && self.block[j] != self.block[j - 1]) {
                if self.fitted[self.block[start]] {
                    // The reference's uncertainty: s² = σ_1²/|X_1|², σ_1² the whole
                    // variance of the fundamental's amplitude (the record's noise, the
                    // library's, the interpolation's), |X_1| the hypothesis'.
                    // Between operating nodes, the reference's own jitter ([`align`]).
                    let y1 = yi[start];
                    let b = self.block[start];
                    let jitter: f64 = cs
                        .iter()
                        .zip(w)
                        .map(|(c, &wc)| wc * c.jitter.get(b).copied().unwrap_or(0.0))
                        .sum();
                    let s2 = if y1 > 0.0 {
                        vi[start] / (y1 * y1) + jitter
                    } else {
                        f64::INFINITY
                    };
                    chi2 += self.rotate_to_fit(&self.group[b], yq, mask, yi, vi, s2).0;
                }
                start = j;
            }
        }
        for j in 0..n {
            if !mask[j] {
                continue;
            }
            let d = yq[j] - yi[j];
            if d.is_finite() {
                chi2 += d * d / vi[j].max(f64::MIN_POSITIVE);
            }
        }
        if chi2 > bound {
            return f64::INFINITY;
        }
        chi2
    }

    /// Rotate the hypothesis' lines of one block (`range`: its order-1 amplitude, then
    /// (re, im) of orders 2, 3, ...) by the common phase ramp `e^{ikδ}` that fits the
    /// record's best: the record's reference phase (its order 1's, measured with
    /// noise, variance `s2`) is a nuisance parameter: `δ` minimises the block's `χ²`
    /// plus `δ²/s2`, the reference's own term (a well-measured reference stays put, a
    /// noisy one is free), over a grid of `δ` and then by golden section. Returns that
    /// term, which belongs to the point's `χ²`, and `δ`.
    fn rotate_to_fit(
        &self,
        group: &[usize],
        yq: &[f64],
        mask: &[bool],
        yi: &mut [f64],
        vi: &[f64],
        s2: f64,
    ) -> (f64, f64) {
        let mut pairs: Vec<(usize, f64)> = group
            .iter()
            .filter(|&&j| mask[j] && mask[j + 1] && yq[j].is_finite() && yq[j + 1].is_finite())
            .map(|&j| (j, f64::from(self.order[j])))
            .collect();
        // Ascending orders (e^{ikδ} is formed by powers of e^{iδ}).
        pairs.sort_by(|a, b| a.1.total_cmp(&b.1));
        if pairs.is_empty() {
            return (0.0, 0.0);
        }
        // Per pair: χ²(δ) = Σ A + B·cos kδ + C·sin kδ + D·cos² kδ + E·sin² kδ + G·cos sin.
        let coef: Vec<[f64; 6]> = pairs
            .iter()
            .map(|&(j, _)| {
                let (wr, wi) = (
                    1.0 / vi[j].max(f64::MIN_POSITIVE),
                    1.0 / vi[j + 1].max(f64::MIN_POSITIVE),
                );
                let (qr, qi, hr, hi) = (yq[j], yq[j + 1], yi[j], yi[j + 1]);
                [
                    wr * qr * qr + wi * qi * qi,
                    -2.0 * (wr * qr * hr + wi * qi * hi),
                    2.0 * (wr * qr * hi - wi * qi * hr),
                    wr * hr * hr + wi * hi * hi,
                    wr * hi * hi + wi * hr * hr,
                    2.0 * hr * hi * (wi - wr),
                ]
            })
            .collect();
        let prior = |delta: f64| -> f64 {
            // The principal value of δ.
            let d = (delta + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
                - std::f64::consts::PI;
            if s2 > 0.0 {
                d * d / s2
            } else {
                0.0
            }
        };
        let cost = |delta: f64| -> f64 {
            let (s1, c1) = delta.sin_cos();
            let mut c = prior(delta);
            // e^{ikδ} by powers of e^{iδ} (orders are whole numbers, ≤ 20).
            let (mut ck, mut sk, mut k_at) = (1.0, 0.0, 0.0);
            for (&(_, k), m) in pairs.iter().zip(&coef) {
                while k_at < k {
                    let t = ck * c1 - sk * s1;
                    sk = sk * c1 + ck * s1;
                    ck = t;
                    k_at += 1.0;
                }
                c +=
                    m[0] + m[1] * ck + m[2] * sk + m[3] * ck * ck + m[4] * sk * sk + m[5] * ck * sk;
            }
            c
        };
        let kmax = pairs.iter().map(|p| p.1).fold(1.0, f64::max);
        let g = (4.0 * kmax).ceil() as usize;
        let step = 2.0 * std::f64::consts::PI / g as f64;
        let vals: Vec<f64> = (0..g).map(|i| cost(i as f64 * step)).collect();
        let (ib, &vb) = vals
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))
            .unwrap_or((0, &0.0));
        // Golden section within one grid step on each side of the best grid point.
        let (delta, neg) = crate::features::orders::golden_max(
            (ib as f64 - 1.0) * step,
            (ib as f64 + 1.0) * step,
            12,
            &mut |d| -cost(d),
        );
        let fbest = -neg;
        let delta = if fbest <= vb { delta } else { ib as f64 * step };
        for &(j, k) in &pairs {
            let (sn, cs) = (k * delta).sin_cos();
            let (hr, hi) = (yi[j], yi[j + 1]);
            yi[j] = hr * cs - hi * sn;
            yi[j + 1] = hr * sn + hi * cs;
        }
        (prior(delta), delta)
    }

    /// Class `c` at the operating point of the brackets `[speed, excitation, force]`:
    /// its entries mixed with the brackets' weights, the operating-point model error
    /// (`g_op`: each bracketed axis' weight of its residuals), or `None` when an entry is
    /// missing. Between nodes the squared-envelope lines are mixed aligned and turned
    /// back by the mixed rotation, and carry the reference's jitter ([`align`]); at a
    /// node the entry is taken as it is.
    fn class_at(
        &self,
        grid: &Grid,
        c: usize,
        [bs, be, bf]: [&[(usize, f64)]; 3],
        g_op: &[(Axis, f64)],
    ) -> Option<ClassAt> {
        let n = self.len();
        let nb = self.noise_names.len();
        let mut at = ClassAt {
            y: vec![0.0; n],
            v: vec![0.0; n],
            rms: 0.0,
            rep: 0,
            model: vec![0.0; n],
            r2_length: vec![0.0; n],
            r2_depth: vec![0.0; n],
            packed: Vec::new(),
            jitter: vec![0.0; nb],
        };
        let blocks: Vec<usize> = (0..nb).filter(|&b| self.aligned_block(b)).collect();
        let rotate = (bs.len() == 2 || be.len() == 2) && !blocks.is_empty();
        // Components whose model error between nodes is the jitter's.
        let mut jittery = vec![false; n];
        if rotate {
            for &b in &blocks {
                for &j in &self.group[b] {
                    jittery[j] = true;
                    jittery[j + 1] = true;
                }
            }
        }
        let (mut mixed, mut w2) = (vec![0.0; nb], 0.0);
        let mut yr = Vec::with_capacity(n);
        let mut best_w = -1.0;
        for &(s, ws) in bs {
            for &(e, we) in be {
                for &(f, wf) in bf {
                    let w = ws * we * wf;
                    let &i = grid.at.get(&(c, s, e, f))?;
                    if w > best_w {
                        best_w = w;
                        at.rep = i;
                    }
                    let yi: &[f64] = if rotate {
                        yr.clear();
                        yr.extend_from_slice(&self.y[i]);
                        for &b in &blocks {
                            let d = self.alignment.delta[i][b];
                            align::rotate_pairs(&mut yr, &self.group[b], &self.order, d);
                            mixed[b] += w * d;
                        }
                        &yr
                    } else {
                        &self.y[i]
                    };
                    w2 += w * w;
                    for j in 0..n {
                        at.y[j] += w * yi[j];
                        at.v[j] += w * self.v[i][j];
                        at.r2_length[j] += w * self.r2[Axis::Length as usize][i][j];
                        at.r2_depth[j] += w * self.r2[Axis::Depth as usize][i][j];
                        if jittery[j] {
                            continue;
                        }
                        for &(axis, g) in g_op {
                            at.model[j] += w * g * self.r2[axis as usize][i][j];
                        }
                    }
                    at.rms += w * self.rms[i];
                }
            }
        }
        if rotate {
            for (j, _) in jittery.iter().enumerate().filter(|(_, &x)| x) {
                at.model[j] = self.jitter_r2[c][j] * (1.0 + w2) / 1.5;
            }
            for &b in &blocks {
                align::rotate_pairs(&mut at.y, &self.group[b], &self.order, -mixed[b]);
                at.jitter[b] = self.alignment.jitter[c][b] * (1.0 + w2) / 1.5;
            }
        }
        at.pack();
        Some(at)
    }

    /// Blocks whose phase reference is fitted (each costs the fit a degree of freedom).
    pub(super) fn profiled_blocks(&self) -> usize {
        self.fitted.iter().filter(|&&p| p).count()
    }

    /// Refer a follower block's lines (`y`: the components as read, unscaled) to its
    /// leader's reference: `Y_k e^{ikΔ}`, `Δ = arg` of the raw fundamental referred to
    /// the leader's (its first pair), so that `Y_k` is `X_k e^{−ikφ_leader}`. Exact: the
    /// raw fundamental's phase, however noisy, is the one the raw lines were referred to.
    fn refer_follower(&self, y: &mut [f64]) {
        let Some((f, _)) = self.follower else {
            return;
        };
        let r = self.ranges_of(f);
        let delta = y[r.start + 1].atan2(y[r.start]);
        if !delta.is_finite() {
            return;
        }
        let pairs: Vec<usize> = (r.start + 2..r.end).filter(|&j| self.pair[j]).collect();
        align::rotate_pairs(y, &pairs, &self.order, delta);
    }

    /// The component range of block `b` (also before `ranges` is filled).
    fn ranges_of(&self, b: usize) -> std::ops::Range<usize> {
        let start = self.block.iter().position(|&x| x == b).unwrap_or(0);
        let end = self
            .block
            .iter()
            .rposition(|&x| x == b)
            .map_or(start, |e| e + 1);
        start..end
    }

    /// `χ²` of the record against hypothesis `h` with the raw-spectrum blocks' order-1
    /// amplitude left out and their phase reference free (the common rotation `e^{ikδ}`
    /// fitted without a prior), and the degrees of freedom that leaves (components
    /// compared less one per such block). A foreign line on order 1 both stands in
    /// `|X_1|` and sets the reference every other order's phase is referred to, which
    /// turns the healthy entry's own lines at BPFO's orders (the bearing's varying
    /// compliance) away from the record's: robust detection holds the healthy entry to
    /// this too.
    fn chi2_free_reference(
        &self,
        h: &ClassAt,
        yq: &[f64],
        vq: &[f64],
        mask: &[bool],
    ) -> (f64, usize) {
        let n = self.len().min(vq.len());
        let mut yi: Vec<f64> = h.y[..n].to_vec();
        let vi: Vec<f64> = (0..n).map(|j| vq[j] + h.v[j] + h.model[j]).collect();
        let mut skip = vec![false; n];
        let mut fitted = 0;
        let mut start = 0;
        for j in 0..=n {
            if j == n || (j > 0 && self.block[j] != self.block[j - 1]) {
                if self.raw_block[self.block[start]] && self.order[start] == 1 {
                    // Order 1 left out (its amplitude, or its pair when the block follows
                    // the envelope's reference), the other orders' rotation free.
                    let pairs: Vec<usize> = (start..j)
                        .filter(|&i| self.pair[i] && self.order[i] > 1)
                        .collect();
                    for (s, &k) in skip[start..j].iter_mut().zip(&self.order[start..j]) {
                        *s |= k == 1;
                    }
                    self.rotate_to_fit(&pairs, yq, mask, &mut yi, &vi, f64::INFINITY);
                    fitted += 1;
                }
                start = j;
            }
        }
        let mut chi2 = 0.0;
        let mut dof = 0usize;
        for j in 0..n {
            if !mask[j] || skip[j] {
                continue;
            }
            let d = yq[j] - yi[j];
            if d.is_finite() {
                chi2 += d * d / vi[j].max(f64::MIN_POSITIVE);
                dof += 1;
            }
        }
        (chi2, dof.saturating_sub(fitted))
    }
}

/// The variance `s² = σ_1²/|X_1|²` (capped at 1 rad²) of a block's phase reference in
/// the linearised term, from the record's noise `vq1` of the fundamental and the
/// hypothesis' amplitude `y1` of it.
fn linearised_s2(vq1: f64, y1: f64) -> f64 {
    if y1 > 0.0 {
        (vq1 / (y1 * y1)).min(1.0)
    } else {
        1.0
    }
}

/// Component `j` of a search point: the bilinear mix `w` of the corners `cs` and its
/// variance (the record's noise `vq[j]`, the corners' noise and operating-point model
/// error, and the length and depth interpolation errors weighted by `gl`, `gd`).
fn mix(cs: &[&ClassAt; 4], w: &[f64; 4], (gl, gd): (f64, f64), vq: &[f64], j: usize) -> (f64, f64) {
    let (mut yj, mut var) = (0.0, vq[j]);
    for (c, &wc) in cs.iter().zip(w) {
        let [y, vm, r2l, r2d] = c.packed[j];
        yj += wc * y;
        var += wc * (vm + gl * r2l + gd * r2d);
    }
    (yj, var)
}

/// A class at the operating point: its interpolated components, their noise variance,
/// the representative entry, the operating-point interpolation variance, and the
/// length and depth residuals.
#[derive(Debug, Clone)]
struct ClassAt {
    y: Vec<f64>,
    v: Vec<f64>,
    rms: f64,
    rep: usize,
    model: Vec<f64>,
    r2_length: Vec<f64>,
    r2_depth: Vec<f64>,
    /// Per component, what the search reads of it side by side ([`ClassAt::pack`]).
    packed: Vec<[f64; 4]>,
    /// Per block: the variance of the record's phase reference about the interpolated
    /// one, rad² (0 at a node; [`align`]).
    jitter: Vec<f64>,
}

impl ClassAt {
    /// Fill `packed`: per component `[y, v + model, r2_length, r2_depth]` (the sum
    /// `v + model` is the one `point_chi2` would form first).
    fn pack(&mut self) {
        self.packed = (0..self.y.len())
            .map(|j| {
                [
                    self.y[j],
                    self.v[j] + self.model[j],
                    self.r2_length[j],
                    self.r2_depth[j],
                ]
            })
            .collect();
    }
}

/// Every class at one operating point ([`OrderModel::at_op`]).
#[derive(Debug)]
pub(super) struct AtOp {
    brackets: Brackets,
    yc: Vec<Option<ClassAt>>,
}

/// Every search point's `χ²` terms ([`OrderModel::point_terms`]).
#[derive(Debug)]
pub(super) struct PointTerms {
    n: usize,
    terms: Vec<f64>,
    /// Each row's point: (shape index, length step, depth step).
    at: Vec<(usize, usize, usize)>,
}

/// Search steps per node interval of length and of depth.
const SEARCH_STEPS: (usize, usize) = (10, 4);

/// Step `a` of an axis of `nodes` nodes searched in `per` steps per interval: its
/// interval and the fraction `t` into it (the expressions of the search loop).
fn search_step(a: usize, nodes: usize, per: usize) -> (usize, f64) {
    if nodes > 1 {
        (
            (a / per).min(nodes - 2),
            (a as f64 / per as f64) - (a / per).min(nodes - 2) as f64,
        )
    } else {
        (0, 0.0)
    }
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

impl OrderModel {
    /// Leave-one-node-out residuals of the order components on every axis, per entry:
    /// `r²` of entry `i` on an axis is the squared difference between its components and
    /// the linear interpolation of its two neighbours on that axis (log scale for depth).
    /// An end node takes the residual of its inner neighbour; an axis of fewer than
    /// three nodes has none (0).
    fn residuals(&self, grid: &Grid) -> [Vec<Vec<f64>>; 4] {
        let n = self.len();
        let e = self.y.len();
        let mut r2: [Vec<Vec<f64>>; 4] = std::array::from_fn(|_| vec![vec![f64::NAN; n]; e]);
        let class_grid = &self.grid;
        // The entry of the neighbour `k` on `axis` of entry (c, s, x, f).
        let neighbour =
            |axis: Axis, c: usize, s: usize, x: usize, f: usize, k: usize| -> Option<usize> {
                match axis {
                    Axis::Speed => grid.at.get(&(c, k, x, f)).copied(),
                    Axis::Excitation => grid.at.get(&(c, s, k, f)).copied(),
                    Axis::Length | Axis::Depth => {
                        let cl = grid.classes[c];
                        let li = find(&grid.lengths, cl.length_mm)?;
                        let di = find(&grid.depths, cl.depth_mm)?;
                        let key = if matches!(axis, Axis::Length) {
                            (cl.shape, di, k)
                        } else {
                            (cl.shape, k, li)
                        };
                        class_grid
                            .get(&key)
                            .and_then(|&c2| grid.at.get(&(c2, s, x, f)))
                            .copied()
                    }
                }
            };
        let depth_ln: Vec<f64> = grid.depths.iter().map(|d| d.ln()).collect();
        for (&(c, s, x, f), &i) in &grid.at {
            let cl = grid.classes[c];
            if cl.shape == DefectShape::None {
                continue;
            }
            let li = find(&grid.lengths, cl.length_mm).unwrap_or(0);
            let di = find(&grid.depths, cl.depth_mm).unwrap_or(0);
            for (axis, k, nodes) in [
                (Axis::Speed, s, &grid.speeds),
                (Axis::Excitation, x, &grid.excitations),
                (Axis::Length, li, &grid.lengths),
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
                    let r = self.y[mid][j] - ((1.0 - t) * self.y[a][j] + t * self.y[b][j]);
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
    fn loo_summary(&self, grid: &Grid) -> [Vec<f64>; 4] {
        let n = self.len();
        std::array::from_fn(|axis| {
            (0..n)
                .map(|j| {
                    let (mut num, mut den) = (0.0, 0.0);
                    for (&(c, _, _, _), &i) in &grid.at {
                        if grid.classes[c].shape == DefectShape::None {
                            continue;
                        }
                        let ms = mean_square(&self.y[i]);
                        if ms.is_finite() {
                            num += self.r2[axis][i][j];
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

    /// The order-line match (module documentation, "Order-line likelihood").
    #[allow(clippy::too_many_lines)]
    pub(super) fn estimate(
        &self,
        grid: &Grid,
        config: &MatcherConfig,
        query: &Query<'_>,
        op: &OperatingPoint,
    ) -> Result<Estimate, MatchError> {
        let at = self.at_op(grid, op)?;
        self.estimate_at(grid, config, query, op, &at, None)
    }

    /// Every class interpolated at the operating point `op` (what
    /// [`OrderModel::estimate`] needs of `op` alone, whatever the record): formed once
    /// for the refits of one record ([`super::outliers`]).
    ///
    /// # Errors
    /// [`MatchError::OutsideGrid`] for an operating point outside the grid.
    pub(super) fn at_op(&self, grid: &Grid, op: &OperatingPoint) -> Result<AtOp, MatchError> {
        let [bs, be, bf] = grid.brackets_orders(op)?;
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
        let yc: Vec<Option<ClassAt>> = (0..grid.classes.len())
            .map(|c| self.class_at(grid, c, [&bs, &be, &bf], &g_op))
            .collect();
        Ok(AtOp {
            brackets: [bs, be, bf],
            yc,
        })
    }

    /// [`OrderModel::estimate`] with the classes at `op` formed ([`OrderModel::at_op`]
    /// of the same `op`), and, for a record that differs from the one `terms` were
    /// formed of ([`OrderModel::point_terms`]) only by components it leaves out (NaN),
    /// every search point's terms: the same estimate, each point's `χ²` summed from
    /// them.
    ///
    /// # Errors
    /// As [`OrderModel::estimate`].
    pub(super) fn estimate_at(
        &self,
        grid: &Grid,
        config: &MatcherConfig,
        query: &Query<'_>,
        op: &OperatingPoint,
        at: &AtOp,
        terms: Option<&PointTerms>,
    ) -> Result<Estimate, MatchError> {
        let (yq, vq, rms_q) = (query.y, query.noise_var, query.rms);
        let [bs, be, bf] = &at.brackets;
        let yc = &at.yc;
        let n = self.len();
        let mask = self.compared(yq, op);
        let nu = mask.iter().filter(|&&m| m).count();
        if nu == 0 {
            return Err(MatchError::Library(
                "no order line of the record can be compared (all beyond Nyquist or under the excitation's lines)".into(),
            ));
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
        let node_d2 = |c: &ClassAt| d2(&c.y, &|j| vq[j] + c.v[j] + c.model[j]);
        let healthy = grid.healthy_class().and_then(|c| yc[c].as_ref());
        let d2_healthy = healthy.map_or(f64::INFINITY, node_d2);
        // The RMS is the excitation's response, proportional to F0 (measured: `cargo
        // run --release --example order_force`, 175, 350 and 560 nm at 25, 50 and 80 N
        // healthy); the check compares it with the healthy entry's scaled to the force.
        // Below half the node's force (or unknown) the defect's own lines (50–80 nm)
        // weigh in the RMS and the check is not made (`level_ratio` NaN).
        // Where the library has the excitation's own line (`exc_line_amp`, which the
        // defect hardly changes), that line is the level: compared with the healthy
        // entry's, scaled likewise to the force, whenever the force is known. Else the
        // RMS, with the half-force limit above.
        let node_force = bf.first().map_or(f64::NAN, |&(i, _)| grid.forces[i]);
        let scale = op.force_n / node_force;
        let level_checked = if self.level_name == "exc_line_amp" {
            scale.is_finite() && scale > 0.0
        } else {
            scale.is_finite() && scale >= 0.5
        };
        // An unknown force: the level over the healthy entry's at the node, held only to
        // a ceiling (`MatcherConfig::level_ok`).
        let force_known = op.force_n.is_finite();
        let level_ratio = if level_checked {
            healthy.map_or(f64::NAN, |h| rms_q / (h.rms * scale))
        } else if !force_known {
            healthy.map_or(f64::NAN, |h| rms_q / h.rms)
        } else {
            f64::NAN
        };

        let nu_fit = nu.saturating_sub(self.profiled_blocks()).max(1);
        // The (shape, length, depth) search over the bilinear interpolation of the nodes.
        let (class_grid, shapes) = (&self.grid, &self.shapes);
        let (nl, nd) = (grid.lengths.len(), grid.depths.len());
        const LENGTH_STEPS: usize = SEARCH_STEPS.0;
        const DEPTH_STEPS: usize = SEARCH_STEPS.1;
        let steps = |nodes: usize, per: usize| if nodes > 1 { (nodes - 1) * per + 1 } else { 1 };
        let mut points: Vec<SearchPoint> =
            Vec::with_capacity(shapes.len() * steps(nl, LENGTH_STEPS) * steps(nd, DEPTH_STEPS));
        let (mut yi, mut vi): (Vec<f64>, Vec<f64>) = (Vec::with_capacity(n), Vec::with_capacity(n));
        // What of the search is used: the least χ² (overall and per shape) and the
        // points within the 95 % cut (below). A point whose χ² exceeds the 95 % point
        // of χ²_dof, the least χ² so far plus `interval_chi2`, and its shape's least so
        // far is none of these (the least only fall as the search goes on), so its sum
        // is abandoned there (`point_chi2`): the same estimate, interval and shares.
        let cut95 = chi2_isf(nu as f64, 0.05);
        let mut least_so_far = f64::INFINITY;
        // Dense (shape, depth node, length node) → class at the operating point.
        let corners: Vec<Option<&ClassAt>> = shapes
            .iter()
            .flat_map(|&shape| (0..nd).flat_map(move |d| (0..nl).map(move |l| (shape, d, l))))
            .map(|key| class_grid.get(&key).and_then(|&c| yc[c].as_ref()))
            .collect();
        // Per cell (length node, depth node) of the current shape: the lower bound of
        // every point's χ² in it ([`OrderModel::cell_lower_bound`]), formed when first
        // needed.
        let (probe, run_start) = self.probe_order(yq, vq, &mask);
        let terms = terms.filter(|t| t.n == n && self.profiled_blocks() == 0);
        let cells = nl.saturating_sub(1).max(1) * nd.saturating_sub(1).max(1);
        let mut cell_lb: Vec<Option<f64>> = vec![None; cells];
        // Each search step's length and depth (the same for every shape).
        let length_at: Vec<f64> = (0..steps(nl, LENGTH_STEPS))
            .map(|a| {
                if nl > 1 {
                    let li = (a / LENGTH_STEPS).min(nl - 2);
                    let t = (a as f64 / LENGTH_STEPS as f64) - li as f64;
                    grid.lengths[li] + t * (grid.lengths[li + 1] - grid.lengths[li])
                } else {
                    grid.lengths[0]
                }
            })
            .collect();
        let depth_at: Vec<f64> = (0..steps(nd, DEPTH_STEPS))
            .map(|b| {
                if nd > 1 {
                    let di = (b / DEPTH_STEPS).min(nd - 2);
                    let u = (b as f64 / DEPTH_STEPS as f64) - di as f64;
                    (grid.depths[di].ln() + u * (grid.depths[di + 1] / grid.depths[di]).ln()).exp()
                } else {
                    grid.depths[0]
                }
            })
            .collect();
        if let Some(tt) = terms {
            // The points of the search in its order, each `χ²` summed from its terms in
            // the order of `point_chi2` over this query's compared components (its
            // partial sums only grow, so it abandons exactly the points whose whole
            // sum is above the bound): the loop below, without forming the points.
            let mut shape_least = f64::INFINITY;
            let mut last_shape = usize::MAX;
            for (r, &(si, a, b)) in tt.at.iter().enumerate() {
                if si != last_shape {
                    shape_least = f64::INFINITY;
                    last_shape = si;
                }
                let bound = cut95
                    .max(least_so_far + config.interval_chi2.max(0.0))
                    .max(shape_least);
                let row = &tt.terms[r * tt.n..(r + 1) * tt.n];
                let mut sum = 0.0;
                for (j, &term) in row.iter().enumerate() {
                    if mask[j] && !term.is_nan() {
                        sum += term;
                    }
                }
                let chi2 = if sum > bound { f64::INFINITY } else { sum };
                least_so_far = least_so_far.min(chi2);
                shape_least = shape_least.min(chi2);
                points.push(SearchPoint {
                    shape: shapes[si],
                    length_mm: length_at[a],
                    depth_mm: depth_at[b],
                    d2: chi2,
                });
            }
        }
        // (Searched point by point without the terms.)
        let searched: &[DefectShape] = if terms.is_some() { &[] } else { shapes };
        for (si, &shape) in searched.iter().enumerate() {
            let mut shape_least = f64::INFINITY;
            cell_lb.iter_mut().for_each(|c| *c = None);
            for (a, &length_mm) in length_at.iter().enumerate() {
                let (li, t) = if nl > 1 {
                    (
                        (a / LENGTH_STEPS).min(nl - 2),
                        (a as f64 / LENGTH_STEPS as f64) - (a / LENGTH_STEPS).min(nl - 2) as f64,
                    )
                } else {
                    (0, 0.0)
                };
                for (b, &depth_mm) in depth_at.iter().enumerate() {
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
                        corners[(si * nd + d) * nl + l]
                    };
                    let (Some(c00), Some(c10), Some(c01), Some(c11)) =
                        (corner(0, 0), corner(1, 0), corner(0, 1), corner(1, 1))
                    else {
                        continue;
                    };
                    let cs = [c00, c10, c01, c11];
                    let bound = cut95
                        .max(least_so_far + config.interval_chi2.max(0.0))
                        .max(shape_least);
                    // The whole cell's lower bound above the bound: the point would be
                    // abandoned (`+∞`) whatever its (t, u), so its sum is not formed.
                    let cell = di * nl.saturating_sub(1).max(1) + li;
                    let skipped = bound.is_finite()
                        && *cell_lb[cell]
                            .get_or_insert_with(|| self.cell_lower_bound(&cs, (yq, vq), &mask))
                            > bound;
                    let w = [(1.0 - t) * (1.0 - u), t * (1.0 - u), (1.0 - t) * u, t * u];
                    let (gl, gd) = (4.0 * (t * (1.0 - t)).powi(2), 4.0 * (u * (1.0 - u)).powi(2));
                    // χ² with the model error as variance, without the Gaussian
                    // likelihood's ln(var) term: the interpolation error is systematic,
                    // not random, and that term (measured: `feeddiag eval --seed 7`)
                    // pulls every estimate onto the nodes, where it vanishes: the median
                    // length error rose from 0.09 to 0.14 mm and the coverage fell from
                    // 93 % to 72 %.
                    let probed = !skipped
                        && bound.is_finite()
                        && !probe.is_empty()
                        && self.probe_exceeds(
                            &cs,
                            &w,
                            (gl, gd),
                            (yq, vq),
                            &probe,
                            &run_start,
                            bound,
                        );
                    let chi2 = if skipped || probed {
                        f64::INFINITY
                    } else {
                        self.point_chi2(
                            &cs,
                            &w,
                            (gl, gd),
                            (yq, vq),
                            &mask,
                            (&mut yi, &mut vi),
                            bound,
                        )
                    };
                    least_so_far = least_so_far.min(chi2);
                    shape_least = shape_least.min(chi2);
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
        let threshold = chi2_isf(nu as f64, config.false_alarm);
        // Robust to one order: a defect changes many orders, a foreign line that sits
        // on an order (within half a bin, where it cannot be told from the order's own
        // line) one. The healthy entry must also be rejected without the order that
        // departs most from it.
        // (Asked only of a rejected healthy entry: `defect` below.)
        let robust = || {
            healthy.is_none_or(|h| {
                let mut per: BTreeMap<u32, (f64, usize)> = BTreeMap::new();
                for j in 0..n {
                    if !mask[j] {
                        continue;
                    }
                    let d = yq[j] - h.y[j];
                    if d.is_finite() {
                        let e = per.entry(self.order[j]).or_insert((0.0, 0));
                        e.0 += d * d / (vq[j] + h.v[j] + h.model[j]).max(f64::MIN_POSITIVE);
                        e.1 += 1;
                    }
                }
                let without_worst = match per.values().copied().max_by(|a, b| a.0.total_cmp(&b.0)) {
                    Some((worst, comps)) if nu > comps => {
                        d2_healthy - worst > chi2_isf((nu - comps) as f64, config.false_alarm)
                    }
                    _ => true,
                };
                // And without order 1's amplitude, its phase reference free (a foreign line
                // on order 1; measured: a healthy record with a tone 0.4 Hz off order 1
                // called a 10 mm defect, development seed 9306 with every nuisance).
                without_worst && {
                    let (chi2, dof) = self.chi2_free_reference(h, yq, vq, &mask);
                    dof == 0 || chi2 > chi2_isf(dof as f64, config.false_alarm)
                }
            })
        };
        // The detection band ([`band`]): the squared envelope in the first mode's band
        // against the healthy entries bracketing the operating point.
        let band = match (&self.detect, query.detect, grid.healthy_class()) {
            (Some(d), Some(sums), Some(hc)) => {
                let mut entries = Vec::new();
                for &(s, ws) in bs {
                    for &(e, we) in be {
                        for &(f, wf) in bf {
                            if ws * we * wf > 0.0 {
                                entries.extend(grid.at.get(&(hc, s, e, f)).copied());
                            }
                        }
                    }
                }
                let bpfo = self.bpfo(op.speed_rad_s);
                let bin = self.bin_hz;
                let exc = op.excitation_hz;
                let masked =
                    |k: u32| exc.is_finite() && (f64::from(k) * bpfo - exc).abs() <= 2.0 * bin;
                d.test(sums, &entries, masked, config.false_alarm)
            }
            _ => None,
        };
        let by_lines = d2_healthy > threshold && best.is_some() && robust();
        let defect = by_lines || (best.is_some() && band.is_some_and(|b| b.detected));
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
        let delta = config.interval_chi2;
        let (length_mm, depth_mm, shape, shape_share, band_size, d2_fit, dof_fit) = match best {
            Some(b) if defect => {
                // The 95 % set: every point the record does not reject (χ² with the model
                // error below the 95 % point of χ²_dof), and at least those within
                // `interval_chi2` of the least χ²; the estimate itself always.
                // (Each block whose reference is fitted costs a degree of freedom.)
                let cut = chi2_isf(nu_fit as f64, 0.05).max(d2_least + delta);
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
                let deepest = *grid.depths.last().unwrap_or(&d_hi);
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
                let (l_first, l_last) = (grid.lengths[0], *grid.lengths.last().unwrap_or(&l_hi));
                let l_lo = (l_lo - step(&grid.lengths, l_lo, LENGTH_STEPS, false)).max(l_first);
                let l_hi = (l_hi + step(&grid.lengths, l_hi, LENGTH_STEPS, false)).min(l_last);
                let d_lo = (d_lo * (-step(&grid.depths, d_lo, DEPTH_STEPS, true)).exp())
                    .max(grid.depths[0]);
                let d_hi = (d_hi * step(&grid.depths, d_hi, DEPTH_STEPS, true).exp()).min(deepest);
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
                    // Length, depth and shape fitted, and each profiled block's phase.
                    nu.saturating_sub(2 + self.profiled_blocks()).max(1),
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
        let level_ok = if level_checked {
            config.level_within(level_ratio)
        } else {
            config.level_ok(level_ratio, force_known)
        };
        // Evidence: the nodes nearest in D².
        let mut node_d2: Vec<(usize, usize, f64)> = yc
            .iter()
            .enumerate()
            .filter_map(|(c, x)| x.as_ref().map(|a| (c, a.rep, node_d2(a))))
            .collect();
        node_d2.sort_by(|a, b| a.2.total_cmp(&b.2));
        let nearest = node_d2
            .iter()
            .take(config.nearest)
            .map(|&(c, rep, d)| {
                let k = grid.classes[c];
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
            no_match: p_fit < config.no_match_p || !level_ok,
            best_distance: d2_fit.sqrt(),
            band_size,
            nearest,
            lines: None,
            statistic: Some(OrderStatistic {
                chi2_healthy: d2_healthy,
                chi2_best: d2_fit,
                dof: nu,
                threshold,
                level_ratio,
                band_t: band.map_or(f64::NAN, |b| b.t),
                band_threshold: band.map_or(f64::NAN, |b| b.threshold),
                band_only: defect && !by_lines,
            }),
        })
    }
}

/// (shape, depth node, length node) → class.
fn class_grid(grid: &Grid) -> BTreeMap<(DefectShape, usize, usize), usize> {
    let mut g = BTreeMap::new();
    for (c, cl) in grid.classes.iter().enumerate() {
        if cl.shape == DefectShape::None {
            continue;
        }
        if let (Some(d), Some(l)) = (
            find(&grid.depths, cl.depth_mm),
            find(&grid.lengths, cl.length_mm),
        ) {
            g.insert((cl.shape, d, l), c);
        }
    }
    g
}

#[cfg(test)]
mod search_bound_tests;
