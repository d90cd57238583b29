//! What an order-line match rests on, for the report: the record's components against
//! the best fit's, and the `χ²` profile over length. It evaluates the very statistic of
//! [`OrderModel::estimate`] on the same search points, separately (the estimate keeps
//! its own loop, untouched); `tests` check that the profile's least point is the
//! estimate's.

use serde::Serialize;

use super::super::grid::Grid;
use super::super::{MatchError, MatcherConfig, OperatingPoint};
use super::{Axis, ClassAt, OrderModel, Query};
use crate::library::DefectShape;
use crate::numeric::gamma::chi2_isf;

/// One component of the order-line model: the record's and the best fit's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ComponentFit {
    /// The feature's name (`ord_bpfo_k1_amp`, `ord_bpfo_k2_re`, …).
    pub name: String,
    /// Its order of BPFO.
    pub order: u32,
    /// `amp` (|X_1|), `re` or `im` (of `Y_k`, the phase referred to the fundamental's).
    pub part: &'static str,
    /// Compared in the `χ²` (not beyond Nyquist nor under an excitation line).
    pub compared: bool,
    /// The record's value (record units).
    pub record: f64,
    /// The record's noise standard deviation.
    pub record_sd: f64,
    /// The best fit's value (the interpolated library at the least-`χ²` point).
    pub fit: f64,
    /// The best fit's standard deviation: the library's noise and the model error there.
    pub fit_sd: f64,
    /// The healthy entry's value at the operating point.
    pub healthy: f64,
}

/// The `χ²` profile over length of one shape: the least `χ²` over depth at each length
/// of the search.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShapeProfile {
    /// The shape.
    pub shape: &'static str,
    /// (length mm, least `χ²` over depth).
    pub points: Vec<(f64, f64)>,
}

/// The evidence of an order-line match.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MatchDetail {
    /// Every component.
    pub components: Vec<ComponentFit>,
    /// Per shape, the `χ²` profile over length.
    pub profiles: Vec<ShapeProfile>,
    /// The least `χ²` of the search (the estimate's, when a defect is detected).
    pub chi2_least: f64,
    /// Shape, length (mm) and depth (mm) of that point.
    pub least_at: (&'static str, f64, f64),
    /// The `χ²` below which a point is in the 95 % set: the 95 % point of `χ²_dof`, and
    /// at least `chi2_least + interval_chi2`.
    pub interval_cut: f64,
    /// Components compared.
    pub dof: usize,
}

const LENGTH_STEPS: usize = 10;
const DEPTH_STEPS: usize = 4;

impl OrderModel {
    /// The components and the `χ²` profile of the match of [`OrderModel::estimate`].
    #[allow(clippy::too_many_lines)]
    pub(in super::super) fn detail(
        &self,
        grid: &Grid,
        config: &MatcherConfig,
        query: &Query<'_>,
        op: &OperatingPoint,
    ) -> Result<MatchDetail, MatchError> {
        let (yq, vq) = (query.y, query.noise_var);
        let [bs, be, bf] = grid.brackets_orders(op)?;
        let n = self.len();
        let mask = self.compared(yq, op);
        let nu = mask.iter().filter(|&&m| m).count();
        let g_op: Vec<(Axis, f64)> = [(&bs, Axis::Speed), (&be, Axis::Excitation)]
            .iter()
            .filter(|(b, _)| b.len() == 2)
            .map(|(b, a)| (*a, 4.0 * (b[0].1 * b[1].1).powi(2)))
            .collect();
        let yc: Vec<Option<ClassAt>> = (0..grid.classes.len())
            .map(|c| self.class_at(grid, c, [&bs, &be, &bf], &g_op))
            .collect();
        let healthy = grid.healthy_class().and_then(|c| yc[c].as_ref());
        let (nl, nd) = (grid.lengths.len(), grid.depths.len());
        let steps = |nodes: usize, per: usize| if nodes > 1 { (nodes - 1) * per + 1 } else { 1 };
        let mut profiles = Vec::new();
        let mut least = (f64::INFINITY, "none", f64::NAN, f64::NAN);
        let mut fit = vec![f64::NAN; n];
        let mut fit_var = vec![f64::NAN; n];
        for &shape in &self.shapes {
            let mut points = Vec::new();
            for a in 0..steps(nl, LENGTH_STEPS) {
                let (li, t) = if nl > 1 {
                    let li = (a / LENGTH_STEPS).min(nl - 2);
                    (li, a as f64 / LENGTH_STEPS as f64 - li as f64)
                } else {
                    (0, 0.0)
                };
                let length_mm = if nl > 1 {
                    grid.lengths[li] + t * (grid.lengths[li + 1] - grid.lengths[li])
                } else {
                    grid.lengths[0]
                };
                let mut best_here = f64::INFINITY;
                for b in 0..steps(nd, DEPTH_STEPS) {
                    let (di, u) = if nd > 1 {
                        let di = (b / DEPTH_STEPS).min(nd - 2);
                        (di, b as f64 / DEPTH_STEPS as f64 - di as f64)
                    } else {
                        (0, 0.0)
                    };
                    let corner = |dl: usize, dd: usize| -> Option<&ClassAt> {
                        let l = (li + dl).min(nl - 1);
                        let d = (di + dd).min(nd - 1);
                        self.grid.get(&(shape, d, l)).and_then(|&c| yc[c].as_ref())
                    };
                    let (Some(c00), Some(c10), Some(c01), Some(c11)) =
                        (corner(0, 0), corner(1, 0), corner(0, 1), corner(1, 1))
                    else {
                        continue;
                    };
                    let cs = [c00, c10, c01, c11];
                    let w = [(1.0 - t) * (1.0 - u), t * (1.0 - u), (1.0 - t) * u, t * u];
                    let (gl, gd) = (4.0 * (t * (1.0 - t)).powi(2), 4.0 * (u * (1.0 - u)).powi(2));
                    let mut ys = Vec::with_capacity(n);
                    let mut vs = Vec::with_capacity(n);
                    let chi2 = self.point_chi2(
                        &cs,
                        &w,
                        (gl, gd),
                        (yq, vq),
                        &mask,
                        (&mut ys, &mut vs),
                        f64::INFINITY,
                    );
                    best_here = best_here.min(chi2);
                    if chi2 < least.0 {
                        let depth_mm = if nd > 1 {
                            (grid.depths[di].ln()
                                + u * (grid.depths[di + 1] / grid.depths[di]).ln())
                            .exp()
                        } else {
                            grid.depths[0]
                        };
                        least = (chi2, shape.name(), length_mm, depth_mm);
                        fit = ys;
                        fit_var = vs;
                    }
                }
                if best_here.is_finite() {
                    points.push((length_mm, best_here));
                }
            }
            if shape != DefectShape::None {
                profiles.push(ShapeProfile {
                    shape: shape.name(),
                    points,
                });
            }
        }
        let components = (0..n)
            .map(|j| {
                let name = self.names[j].clone();
                let part = if name.ends_with("_re") {
                    "re"
                } else if name.ends_with("_im") {
                    "im"
                } else {
                    "amp"
                };
                ComponentFit {
                    name,
                    order: self.order[j],
                    part,
                    compared: mask[j],
                    record: yq[j],
                    record_sd: vq[j].sqrt(),
                    fit: fit[j],
                    fit_sd: (fit_var[j] - vq[j]).max(0.0).sqrt(),
                    healthy: healthy.map_or(f64::NAN, |h| h.y[j]),
                }
            })
            .collect();
        Ok(MatchDetail {
            components,
            profiles,
            chi2_least: least.0,
            least_at: (least.1, least.2, least.3),
            interval_cut: chi2_isf(
                nu.saturating_sub(self.profiled_blocks()).max(1) as f64,
                0.05,
            )
            .max(least.0 + config.interval_chi2),
            dof: nu,
        })
    }
}
