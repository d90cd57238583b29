//! The generic feature distance: the matcher's model for libraries without the order
//! lines (module documentation of [`super`], "Generic feature distance").

use std::collections::BTreeMap;

use super::grid::{half_step, percentile, Class, Grid};
use super::{
    DepthInterval, Estimate, Interval, MatchError, MatcherConfig, Neighbour, OperatingPoint,
    EXCLUDED, REPLICATE_MIN_DEPTH_MM, SATURATION_DEPTH_MM, SHALLOW_MAX_DEPTH_MM,
};
use crate::features::{FeatureSchema, FeatureVector};
use crate::library::{DefectShape, SignatureLibrary};

/// Shape, length bits, width bits, operating node of a group of noise replicates.
type ReplicateKey = (DefectShape, u64, u64, (usize, usize, usize));

/// The library's features standardised and weighted for the generic distance.
#[derive(Debug, Clone)]
pub(super) struct GenericModel {
    /// Library feature indices used, their log flag, centre and spread.
    used: Vec<usize>,
    log: Vec<bool>,
    centre: Vec<f64>,
    spread: Vec<f64>,
    weight: Vec<f64>,
    /// Standardised features per entry (over `used`).
    z: Vec<Vec<f64>>,
    pub(super) replicate_d2: f64,
    pub(super) replicate_d2_defect: f64,
    /// Mean `D²` between the entries of an interior speed (0) or excitation (1) node and
    /// their interpolation from the two neighbouring nodes (0 with fewer than 3 nodes).
    pub(super) interpolation_d2: [f64; 2],
    pub(super) reference_distance: f64,
}

impl GenericModel {
    /// Standardise and weigh `library`'s features.
    ///
    /// # Errors
    /// [`MatchError::Library`] when no feature is finite in every entry and varies.
    pub(super) fn new(library: &SignatureLibrary, grid: &Grid) -> Result<Self, MatchError> {
        let entries = library.entries();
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
        let op_of = &grid.op_of;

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

        let mut me = GenericModel {
            used,
            log,
            centre,
            spread,
            weight,
            z,
            replicate_d2: f64::NAN,
            replicate_d2_defect: f64::NAN,
            interpolation_d2: [0.0; 2],
            reference_distance: f64::NAN,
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
            // Each pair once (D² is symmetric, bit for bit), for both entries' nearest.
            let mut least = vec![f64::INFINITY; g.len()];
            for (x, &i) in g.iter().enumerate() {
                for (y, &j) in g.iter().enumerate().skip(x + 1) {
                    let d = me.d2(&me.z[i], &me.z[j]);
                    least[x] = least[x].min(d);
                    least[y] = least[y].min(d);
                }
            }
            nn.extend(least.into_iter().filter(|d| d.is_finite()).map(f64::sqrt));
        }
        me.reference_distance = percentile(nn, 0.95);
        me.interpolation_d2 = [me.leave_out_d2(grid, 0), me.leave_out_d2(grid, 1)];
        if !me.reference_distance.is_finite() || me.reference_distance <= 0.0 {
            me.reference_distance = me.replicate_d2.sqrt();
        }
        Ok(me)
    }

    /// Leave-one-node-out interpolation error on `axis` (0 speed, 1 excitation): mean
    /// `D²` between each interior node's entries and the linear interpolation of its
    /// neighbours'. The neighbours are twice as far apart as in use, so this bounds the
    /// error at mid-cell from above.
    fn leave_out_d2(&self, grid: &Grid, axis: usize) -> f64 {
        let nodes = if axis == 0 {
            &grid.speeds
        } else {
            &grid.excitations
        };
        let (mut sum, mut n) = (0.0, 0usize);
        for (&(c, s, e, f), &i) in &grid.at {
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
            let (Some(&a), Some(&b)) = (grid.at.get(&key(k - 1)), grid.at.get(&key(k + 1))) else {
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

    /// Names and weights of the features used, heaviest first.
    pub(super) fn weights(&self, schema: &FeatureSchema) -> Vec<(String, f64)> {
        let mut v: Vec<(String, f64)> = self
            .used
            .iter()
            .zip(&self.weight)
            .map(|(&f, &w)| (schema.names[f].clone(), w))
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

    fn standardise(&self, schema: &FeatureSchema, v: &FeatureVector) -> Vec<f64> {
        self.used
            .iter()
            .enumerate()
            .map(|(k, &f)| {
                let x = schema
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

    /// Match the mean of several windows' standardised features at `op`.
    ///
    /// # Errors
    /// [`MatchError::OutsideGrid`], [`MatchError::Library`].
    pub(super) fn estimate_mean(
        &self,
        grid: &Grid,
        config: &MatcherConfig,
        schema: &FeatureSchema,
        windows: &[FeatureVector],
        op: &OperatingPoint,
    ) -> Result<Estimate, MatchError> {
        let m = self.used.len();
        let (mut sum, mut count) = (vec![0.0; m], vec![0usize; m]);
        for w in windows {
            for (k, z) in self.standardise(schema, w).into_iter().enumerate() {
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
        self.estimate_standardised(grid, config, &q, windows.len(), op)
    }

    /// Match a standardised query, the mean of `windows` windows.
    fn estimate_standardised(
        &self,
        grid: &Grid,
        config: &MatcherConfig,
        q: &[f64],
        windows: usize,
        op: &OperatingPoint,
    ) -> Result<Estimate, MatchError> {
        let [bs, be, bf] = grid.brackets(op)?;
        let noise_scale = 1.0 / windows.max(1) as f64;
        let m = self.used.len();
        // (class, representative entry, D²)
        let mut cands: Vec<(usize, usize, f64)> = Vec::new();
        let mut at_op: Vec<(usize, Vec<f64>)> = Vec::new();
        'class: for c in 0..grid.classes.len() {
            let mut zi = vec![0.0; m];
            let (mut rep, mut best_w) = (0usize, -1.0);
            for &(s, ws) in &bs {
                for &(e, we) in &be {
                    for &(f, wf) in &bf {
                        let w = ws * we * wf;
                        let Some(&i) = grid.at.get(&(c, s, e, f)) else {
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
            .find(|(c, _)| grid.classes[*c].shape == DefectShape::None)
            .map(|(_, z)| z.clone());
        let mut healthy_like = vec![false; grid.classes.len()];
        for (c, zi) in &at_op {
            healthy_like[*c] = grid.classes[*c].shape == DefectShape::None
                || healthy_z
                    .as_ref()
                    .is_some_and(|h| self.d2(h, zi) <= config.band * s2);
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
            .take_while(|c| c.2 <= best.2 + config.band * s2)
            .map(|c| (c.0, (-(c.2 - best.2) / (2.0 * s2)).exp()))
            .collect();
        let total: f64 = band.iter().map(|b| b.1).sum();
        let bc = grid.classes[best.0];
        let defect = !healthy_like[best.0];
        let share = |pred: &dyn Fn(&Class) -> bool| {
            band.iter()
                .filter(|b| pred(&grid.classes[b.0]))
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
            .map(|b| (grid.classes[b.0], b.1))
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
                half_step(&grid.depths, d_lo, true),
                half_step(&grid.depths, d_hi, true),
            );
            (
                Interval {
                    estimate: l_est,
                    low: half_step(&grid.lengths, l_lo, false).0,
                    high: half_step(&grid.lengths, l_hi, false).1,
                },
                DepthInterval {
                    estimate: d_est,
                    low: dl.0,
                    high: if saturated {
                        *grid.depths.last().unwrap_or(&d_hi)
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
            .take(config.nearest)
            .map(|c| {
                let k = grid.classes[c.0];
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
            no_match: best.2 > (config.no_match_factor * self.reference_distance).powi(2) + interp,
            best_distance,
            band_size: band.len(),
            nearest,
            statistic: None,
            lines: None,
        })
    }
}
