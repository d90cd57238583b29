//! Bounds that let the order-line search skip what cannot matter, each proven to give the
//! same estimate to the bit: a cell's χ² lower bound, the strongest-first probe, and the
//! per-record table of every search point's χ² terms the refits sum from.

use super::*;

impl OrderModel {
    /// The probe of [`OrderModel::probe_exceeds`] and each component's run start: every
    /// compared component, those where the record stands highest above its noise first
    /// (a point far from the record is abandoned after a few; one it does not abandon
    /// is then summed in the order of [`OrderModel::point_chi2`], for its bits); in a
    /// model with profiled blocks a fitted pair is one unit, by its first component.
    pub(super) fn probe_order(
        &self,
        yq: &[f64],
        vq: &[f64],
        mask: &[bool],
    ) -> (Vec<usize>, Vec<usize>) {
        let n = self.len();
        let run_start: Vec<usize> = (0..n)
            .scan(0, |st, j| {
                if j == 0 || self.block[j] != self.block[j - 1] {
                    *st = j;
                }
                Some(*st)
            })
            .collect();
        // The probe's units: components, and for a model with profiled blocks their
        // fitted pairs (by their first component), as `point_chi2_fitted` bounds them.
        let fitted = self.profiled_blocks() > 0;
        let m = n.min(vq.len());
        let mut units: Vec<(usize, f64)> = Vec::new();
        let mut j = 0;
        while j < m {
            let snr = |j: usize| yq[j] * yq[j] / vq[j].max(f64::MIN_POSITIVE);
            if fitted && self.profiled[self.block[j]] && self.pair[j] && j + 1 < m {
                if mask[j] && mask[j + 1] && yq[j].is_finite() && yq[j + 1].is_finite() {
                    units.push((j, snr(j) + snr(j + 1)));
                }
                j += 2;
                continue;
            }
            if mask[j] && yq[j].is_finite() {
                units.push((j, snr(j)));
            }
            j += 1;
        }
        units.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        let probe: Vec<usize> = units.into_iter().map(|(j, _)| j).collect();
        (probe, run_start)
    }

    /// Every search point's `χ²` terms for record `yq` of noise variance `vq` (in the
    /// order of the search of [`OrderModel::estimate_at`]; NaN where a component's
    /// difference is not finite), for the refits of [`super::outliers`]: a refit leaves
    /// some components out (NaN in its record), and a component's term depends on the
    /// record only through its own value (its variance, phase term included, is the
    /// hypothesis' and the noise's), so each refit's `χ²` of a point is the sum of its
    /// other terms, formed in the order of [`OrderModel::point_chi2`] — the same bits.
    /// `None` for a model with profiled blocks (a fitted rotation couples the terms).
    pub(in crate::diagnose::matcher) fn point_terms(
        &self,
        grid: &Grid,
        at: &AtOp,
        yq: &[f64],
        vq: &[f64],
    ) -> Option<PointTerms> {
        if self.profiled_blocks() > 0 {
            return None;
        }
        let n = self.len();
        let mask = vec![true; n];
        let (nl, nd) = (grid.lengths.len(), grid.depths.len());
        let steps = |nodes: usize, per: usize| if nodes > 1 { (nodes - 1) * per + 1 } else { 1 };
        let (mut terms, mut rows) = (Vec::new(), Vec::new());
        let (mut yi, mut vi) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for (si, &shape) in self.shapes.iter().enumerate() {
            for a in 0..steps(nl, SEARCH_STEPS.0) {
                let (li, t) = search_step(a, nl, SEARCH_STEPS.0);
                for b in 0..steps(nd, SEARCH_STEPS.1) {
                    let (di, u) = search_step(b, nd, SEARCH_STEPS.1);
                    let corner = |dl: usize, dd: usize| -> Option<&ClassAt> {
                        let l = (li + dl).min(nl - 1);
                        let d = (di + dd).min(nd - 1);
                        self.grid
                            .get(&(shape, d, l))
                            .and_then(|&c| at.yc[c].as_ref())
                    };
                    let (Some(c00), Some(c10), Some(c01), Some(c11)) =
                        (corner(0, 0), corner(1, 0), corner(0, 1), corner(1, 1))
                    else {
                        continue;
                    };
                    let cs = [c00, c10, c01, c11];
                    let w = [(1.0 - t) * (1.0 - u), t * (1.0 - u), (1.0 - t) * u, t * u];
                    let (gl, gd) = (4.0 * (t * (1.0 - t)).powi(2), 4.0 * (u * (1.0 - u)).powi(2));
                    // Every component and its variance (phase term included).
                    self.point_chi2(
                        &cs,
                        &w,
                        (gl, gd),
                        (yq, vq),
                        &mask,
                        (&mut yi, &mut vi),
                        f64::INFINITY,
                    );
                    rows.push((si, a, b));
                    terms.extend((0..n).map(|j| {
                        let d = yq.get(j).map_or(f64::NAN, |q| q - yi[j]);
                        if d.is_finite() {
                            d * d / vi[j].max(f64::MIN_POSITIVE)
                        } else {
                            f64::NAN
                        }
                    }));
                }
            }
        }
        Some(PointTerms { n, terms, at: rows })
    }

    /// Whether the terms of the `probe` components alone already put a point's `χ²`
    /// above `bound` (with a relative margin of 1e-12 for the other order of summation):
    /// then [`OrderModel::point_chi2`] would abandon it (`+∞`) too, for its terms are the
    /// same and every term is ≥ 0. The search asks it first, with the components in
    /// the order of the record's strength, so that a point far from the record is
    /// abandoned after a few components rather than after most of them. In a model with
    /// profiled blocks a fitted pair's term is its rotation-free bound
    /// (`(|q| − |h|)² / max(v_re, v_im)`, `point_chi2_fitted`'s own), so the probe
    /// exceeding the bound puts that function's bound above it too. `run_start[j]` is
    /// the first component of `j`'s run of its block.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn probe_exceeds(
        &self,
        cs: &[&ClassAt; 4],
        w: &[f64; 4],
        (gl, gd): (f64, f64),
        (yq, vq): (&[f64], &[f64]),
        probe: &[usize],
        run_start: &[usize],
        bound: f64,
    ) -> bool {
        let n = self.len().min(vq.len());
        let fitted = self.profiled_blocks() > 0;
        // Component j and its variance, with the linearised phase term where the sum
        // of the point has it.
        let component = |j: usize| -> (f64, f64) {
            let (y, mut v) = mix(cs, w, (gl, gd), vq, j);
            let start = run_start[j];
            let b = self.block[j];
            let phase = if fitted {
                !self.profiled[b]
            } else {
                self.raw_block[b] && self.power[j] == 0
            };
            if j != start && phase {
                let s2 = linearised_s2(vq[start], mix(cs, w, (gl, gd), vq, start).0);
                let partner = if (j - start) % 2 == 1 { j + 1 } else { j - 1 };
                if partner < n {
                    let yp = mix(cs, w, (gl, gd), vq, partner).0;
                    if yp.is_finite() {
                        let k = f64::from(self.order[j]);
                        v += k * k * s2 * yp * yp;
                    }
                }
            }
            (y, v)
        };
        let mut sum = 0.0;
        for &j in probe {
            if fitted && self.profiled[self.block[j]] && self.pair[j] && j + 1 < n {
                // A fitted pair: its rotation-free bound, as `point_chi2_fitted`'s.
                let ((y0, v0), (y1, v1)) = (component(j), component(j + 1));
                let dq = yq[j].hypot(yq[j + 1]) - y0.hypot(y1);
                let wmin = 1.0 / v0.max(v1).max(f64::MIN_POSITIVE);
                if dq.is_finite() {
                    sum += wmin * dq * dq;
                }
            } else {
                let (y, v) = component(j);
                let d = yq[j] - y;
                if d.is_finite() {
                    sum += d * d / v.max(f64::MIN_POSITIVE);
                }
            }
            if sum * (1.0 - 1e-12) > bound {
                return true;
            }
        }
        false
    }

    /// A lower bound of [`OrderModel::point_chi2`] over every point of the cell whose
    /// corners are `cs` (any bilinear weights, any `gl`, `gd` in `[0, 1/4]`), for the
    /// record's components `yq` of noise variance `vq` over the `mask`ed components.
    ///
    /// A bilinear function on a rectangle takes its extremes at the corners (it is
    /// affine along each axis), so each component's difference `yq − y` lies between its
    /// corners' (its magnitude is at least the least of theirs when they share a sign,
    /// else 0), a pair's magnitude `|y|` is at most its corners' largest (convex along
    /// each axis) and at least the distance of their bounding box from 0, and the
    /// variance is at most `vq` plus the corners' largest noise and model variance plus a
    /// quarter of their largest length and depth residuals (`gl`, `gd` ≤ 1/4) plus the
    /// phase term with `s²` at its largest over the cell. Each bound is widened by a
    /// relative 1e-12 for the rounding of the point's own sums, and the whole by 1e-9:
    /// a cell whose bound exceeds the search's cut holds only points that
    /// [`OrderModel::point_chi2`] would abandon, so skipping it changes nothing.
    pub(super) fn cell_lower_bound(
        &self,
        cs: &[&ClassAt; 4],
        (yq, vq): (&[f64], &[f64]),
        mask: &[bool],
    ) -> f64 {
        let n = self.len().min(vq.len());
        let fitted_path = self.profiled_blocks() > 0;
        // Per component: (least, largest) corner value, and the variance's upper bound
        // before the phase term.
        let range = |j: usize| -> Option<(f64, f64)> {
            let mut lo = f64::INFINITY;
            let mut hi = f64::NEG_INFINITY;
            for c in cs {
                let y = c.packed[j][0];
                if !y.is_finite() {
                    return None;
                }
                lo = lo.min(y);
                hi = hi.max(y);
            }
            Some((lo, hi))
        };
        let var_ub = |j: usize| -> f64 {
            let (mut vm, mut rl, mut rd) = (0.0f64, 0.0f64, 0.0f64);
            for c in cs {
                let [_, v, l, d] = c.packed[j];
                vm = vm.max(v);
                rl = rl.max(l);
                rd = rd.max(d);
            }
            vq[j] + vm + 0.25 * rl + 0.25 * rd
        };
        const REL: f64 = 1e-12;
        let mut lower = 0.0;
        let mut start = 0;
        let mut s2 = 1.0;
        let mut j = 0;
        while j < n {
            let first = j == 0 || self.block[j] != self.block[j - 1];
            if first {
                start = j;
                // s² = vq₁ / y₁² (at most 1) is largest where y₁ is least.
                s2 = match range(j) {
                    Some((lo, _)) if lo > 0.0 => {
                        let lo = lo * (1.0 - REL);
                        linearised_s2(vq[j], lo)
                    }
                    _ => 1.0,
                };
            }
            // The phase term's largest value, where the point's sum has it.
            let phase = |j: usize| -> f64 {
                if first {
                    return 0.0;
                }
                let b = self.block[j];
                let has = if fitted_path {
                    !self.profiled[b]
                } else {
                    self.raw_block[b] && self.power[j] == 0
                };
                if !has {
                    return 0.0;
                }
                let partner = if (j - start) % 2 == 1 { j + 1 } else { j - 1 };
                if partner >= n {
                    return 0.0;
                }
                let big = cs
                    .iter()
                    .map(|c| c.packed[partner][0].abs())
                    .fold(0.0f64, f64::max);
                let k = f64::from(self.order[j]);
                k * k * s2 * big * big
            };
            if fitted_path && self.profiled[self.block[j]] && self.pair[j] && j + 1 < n {
                // A fitted pair: at least (|q| − |h|)² / max(v_re, v_im), whatever the
                // rotation.
                if mask[j] && mask[j + 1] {
                    if let (Some((a0, a1)), Some((b0, b1))) = (range(j), range(j + 1)) {
                        let q = yq[j].hypot(yq[j + 1]);
                        let hmax = cs
                            .iter()
                            .map(|c| c.packed[j][0].hypot(c.packed[j + 1][0]))
                            .fold(0.0f64, f64::max)
                            * (1.0 + REL);
                        let gap = |lo: f64, hi: f64| {
                            if lo > 0.0 {
                                lo
                            } else if hi < 0.0 {
                                -hi
                            } else {
                                0.0
                            }
                        };
                        let hmin = gap(a0, a1).hypot(gap(b0, b1)) * (1.0 - REL);
                        let d = (q * (1.0 - REL) - hmax)
                            .max(hmin - q * (1.0 + REL))
                            .max(0.0);
                        let v = (var_ub(j) + phase(j)).max(var_ub(j + 1) + phase(j + 1));
                        let v = (v * (1.0 + REL)).max(f64::MIN_POSITIVE);
                        if d.is_finite() && v.is_finite() {
                            lower += d * d / v;
                        }
                    }
                }
                j += 2;
                continue;
            }
            if mask[j] && yq[j].is_finite() {
                if let Some((lo, hi)) = range(j) {
                    // yq − y between yq − hi and yq − lo.
                    let slack = REL * (yq[j].abs() + lo.abs().max(hi.abs()));
                    let d = if yq[j] - hi > 0.0 {
                        yq[j] - hi - slack
                    } else if yq[j] - lo < 0.0 {
                        lo - yq[j] - slack
                    } else {
                        0.0
                    }
                    .max(0.0);
                    let v = ((var_ub(j) + phase(j)) * (1.0 + REL)).max(f64::MIN_POSITIVE);
                    if v.is_finite() {
                        lower += d * d / v;
                    }
                }
            }
            j += 1;
        }
        lower * (1.0 - 1e-9)
    }
}
