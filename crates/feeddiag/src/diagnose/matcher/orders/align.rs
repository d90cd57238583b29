//! The phase reference of the library's squared-envelope lines across operating nodes
//! (issue 11, third pass): each entry's own reference jitters, and interpolating
//! between operating nodes mixes lines referred to different references.
//!
//! # What was measured
//! Each block's lines are referred to its order 1's phase (`Y_k = E_k e^{−ikφ_1}`). In
//! acceleration the squared envelope's bursts (the ball entering and leaving the defect)
//! ring the structure's ≈ 2 kHz mode, and what is left of one burst's ringing when the
//! next begins, `τ = L/v` later, adds to it with a phase of `f_mode·τ` cycles: about 60
//! cycles for a 5 mm defect at 14 rad/s, changing by about 4 cycles per rad/s of speed.
//! So `φ_1`, and with it every referred line (order `k` by `k·δ`), jitters from one
//! speed to the next, far faster than the 2 rad/s speed nodes sample. Measured on a
//! noise-free sweep (rectangle 5 mm × 0.032 mm, 120 Hz, speeds 12–20 rad/s every
//! 0.1 rad/s, `F0 = 0` and 50 N): the bursts are periodic at the kinematic BPFO to 0.001
//! cycle, but the referred lines depart from a smooth curve in speed by a common
//! rotation `e^{ikδ}`, `|δ|` 0.01–0.1 rad, with no pattern a denser axis could follow
//! (a 0.1 rad/s axis would be needed). In the shipped library the rotation between
//! neighbouring speed nodes is 0.03–0.06 rad RMS for deep defects. Between two speed
//! nodes the linear interpolation of the referred lines then misses a directly
//! simulated entry by a median `χ²` of 900 for rectangles (80 half-sines, 18
//! triangles), in units of a 20 dB record's noise, over 15 components; the raw orders'
//! interpolation error is under 3. Letting the record's rotation free brings it to 70;
//! aligning the library's entries first, then freeing it, to 38 (p90 30 000 → 940); on
//! the excitation axis (20 Hz nodes) the median goes 34 → 3. (`docs/accel-interp/`:
//! small grids with speeds every 1 rad/s and excitations every 10 Hz, noise-free and at
//! 20 dB, each inner node predicted from its neighbours.) The loose reference is also
//! what let the match take a defect of length `L` for its mirror `13.25 mm − L`
//! ([`crate::features::envelope_orders`], "Both blocks on one reference").
//!
//! # What is done
//! - **Alignment.** Per class, each entry's lines of every fitted non-raw block are
//!   rotated by `δ_i` so that they agree with their neighbours on the speed and
//!   excitation axes (Gauss–Seidel: each entry fitted to the mean of its neighbours'
//!   aligned lines, [`ALIGN_SWEEPS`] sweeps; a rotation that lowers the misfit by less
//!   than [`ALIGN_GATE`] in `χ²` units of the entries' own noise is not made, so a weak
//!   entry's noise is not aligned to noise). Between nodes the matcher mixes the aligned
//!   lines and turns the mix back by the interpolated `δ̄ = Σ w_i δ_i`: at a node this
//!   is the entry itself, to the bit; between nodes no line is mixed with a misaligned
//!   one.
//! - **The reference's jitter in the fit.** Between nodes the record's own reference
//!   departs from `δ̄` by its jitter: its variance, the mean square of the classes'
//!   leave-one-node-out `δ` residuals on the speed and excitation axes, joins the
//!   reference's `s²` in `point_chi2_fitted`, scaled to the weights (`(1 + Σw²)/1.5`:
//!   the leave-one-out residual at mid-cell has 1.5 times a node's variance). At a
//!   node it is 0 (the record's jitter is the entry's).
//! - **The model error between nodes.** What alignment leaves of the jitter is not a
//!   smooth interpolation error: it does not fall towards a node as `4·(t(1−t))²` says.
//!   The aligned group's components take, between nodes, the class's mean of the larger
//!   of their speed and excitation leave-one-node-out residuals (of the aligned lines,
//!   re and im averaged, as the rotation back mixes them), scaled as the jitter; those on
//!   length and depth as before. (Measured, development seed 9151, 400 + 50 cases: with
//!   the smooth weight coverage 93.7 % and `no_match` 5.8 %, with this 97.5 % and 2.4 %,
//!   the length p90 0.83 mm in both.)
//! - A raw block that follows the envelope's reference (features `ord_bpfo_k1_sesref_*`)
//!   is turned with it: aligned by the same `δ_i`, fitted by the same rotation.

use super::OrderModel;
use crate::diagnose::matcher::grid::Grid;
use crate::library::DefectShape;

/// Gauss–Seidel sweeps of the alignment.
pub(super) const ALIGN_SWEEPS: usize = 4;

/// A rotation is made only if it lowers the entry's misfit to its neighbours by more
/// than this (`χ²` in units of the entries' own noise variance).
pub(super) const ALIGN_GATE: f64 = 9.0;

/// The alignment of a library's entries: per entry and block the rotation `δ_i` (rad),
/// per class and block the variance of the reference's jitter between nodes (rad²).
#[derive(Debug, Clone, Default)]
pub(super) struct Alignment {
    pub(super) delta: Vec<Vec<f64>>,
    pub(super) jitter: Vec<Vec<f64>>,
}

/// Rotate the (re, im) pairs whose real parts are the components `pairs` (`order` of
/// each component) by `e^{ikδ}`.
pub(super) fn rotate_pairs(y: &mut [f64], pairs: &[usize], order: &[u32], delta: f64) {
    if delta == 0.0 {
        return;
    }
    for &j in pairs {
        let k = f64::from(order[j]);
        let (sn, cs) = (k * delta).sin_cos();
        let (hr, hi) = (y[j], y[j + 1]);
        if hr.is_finite() && hi.is_finite() {
            y[j] = hr * cs - hi * sn;
            y[j + 1] = hr * sn + hi * cs;
        }
    }
}

/// `χ²` misfit of the pairs' lines `y` against `target` with variances `var`.
fn misfit(y: &[f64], target: &[f64], var: &[f64], pairs: &[usize]) -> f64 {
    pairs
        .iter()
        .flat_map(|&j| [j, j + 1])
        .map(|j| {
            let d = y[j] - target[j];
            if d.is_finite() {
                d * d / var[j].max(f64::MIN_POSITIVE)
            } else {
                0.0
            }
        })
        .sum()
}

/// The representative of `d` modulo 2π nearest to `near`.
fn nearest_turn(d: f64, near: f64) -> f64 {
    let tau = 2.0 * std::f64::consts::PI;
    d - ((d - near) / tau).round() * tau
}

impl OrderModel {
    /// Blocks whose lines are aligned: the fitted ones that are not raw-spectrum orders
    /// (the squared envelope's, with a raw block that follows its reference).
    pub(super) fn aligned_block(&self, b: usize) -> bool {
        self.fitted[b] && !self.raw_block[b]
    }

    /// The component range of each block.
    pub(super) fn block_ranges(&self) -> Vec<std::ops::Range<usize>> {
        let nb = self.noise_names.len();
        let mut r = vec![0..0; nb];
        let mut start = 0;
        for j in 0..=self.len() {
            if j == self.len() || (j > 0 && self.block[j] != self.block[j - 1]) {
                r[self.block[start]] = start..j;
                start = j;
            }
        }
        r
    }

    /// The rotation `δ` of `y`'s `pairs` that fits `target` best (no prior), and how
    /// much it lowers the misfit.
    fn fit_rotation(&self, pairs: &[usize], y: &[f64], target: &[f64], var: &[f64]) -> (f64, f64) {
        let before = misfit(y, target, var, pairs);
        let mut yr = y.to_vec();
        let mask = vec![true; y.len()];
        let (_, delta) = self.rotate_to_fit(pairs, target, &mask, &mut yr, var, f64::INFINITY);
        let after = misfit(&yr, target, var, pairs);
        (delta, before - after)
    }

    /// The alignment of the entries (module documentation).
    pub(super) fn align(&self, grid: &Grid) -> Alignment {
        let nb = self.noise_names.len();
        let ne = self.y.len();
        let mut al = Alignment {
            delta: vec![vec![0.0; nb]; ne],
            jitter: vec![vec![0.0; nb]; grid.classes.len()],
        };
        let blocks: Vec<usize> = (0..nb).filter(|&b| self.aligned_block(b)).collect();
        if blocks.is_empty() {
            return al;
        }
        let (ns, nx) = (grid.speeds.len(), grid.excitations.len());
        let n = self.len();
        for c in 0..grid.classes.len() {
            if grid.classes[c].shape == DefectShape::None {
                continue;
            }
            for f in 0..grid.forces.len() {
                let at = |s: usize, x: usize| grid.at.get(&(c, s, x, f)).copied();
                let neighbours = |s: usize, x: usize| -> Vec<usize> {
                    let mut v = Vec::with_capacity(4);
                    if s > 0 {
                        v.extend(at(s - 1, x));
                    }
                    v.extend(at(s + 1, x));
                    if x > 0 {
                        v.extend(at(s, x - 1));
                    }
                    v.extend(at(s, x + 1));
                    v
                };
                for &b in &blocks {
                    let g = &self.group[b];
                    let (mut target, mut var) = (vec![0.0; n], vec![0.0; n]);
                    for _ in 0..ALIGN_SWEEPS {
                        for s in 0..ns {
                            for x in 0..nx {
                                let Some(i) = at(s, x) else { continue };
                                let nb_i = neighbours(s, x);
                                if nb_i.is_empty() {
                                    continue;
                                }
                                let m = nb_i.len() as f64;
                                for &j in g {
                                    for j in [j, j + 1] {
                                        target[j] = 0.0;
                                        var[j] = self.v[i][j];
                                    }
                                }
                                let mut mean_delta = 0.0;
                                for &e in &nb_i {
                                    let mut ye = self.y[e].clone();
                                    rotate_pairs(&mut ye, g, &self.order, al.delta[e][b]);
                                    mean_delta += al.delta[e][b] / m;
                                    for &j in g {
                                        for j in [j, j + 1] {
                                            target[j] += ye[j] / m;
                                            var[j] += self.v[e][j] / (m * m);
                                        }
                                    }
                                }
                                let (d, gain) = self.fit_rotation(g, &self.y[i], &target, &var);
                                al.delta[i][b] = if gain > ALIGN_GATE && d.is_finite() {
                                    nearest_turn(d, mean_delta)
                                } else {
                                    0.0
                                };
                            }
                        }
                    }
                    // The jitter: the leave-one-node-out residual of δ on each axis.
                    let (mut sum, mut count) = (0.0, 0usize);
                    let mut loo = |a: Option<usize>, i: Option<usize>, z: Option<usize>, t: f64| {
                        if let (Some(a), Some(i), Some(z)) = (a, i, z) {
                            let d =
                                al.delta[i][b] - ((1.0 - t) * al.delta[a][b] + t * al.delta[z][b]);
                            sum += d * d;
                            count += 1;
                        }
                    };
                    for s in 1..ns.saturating_sub(1) {
                        let t = (grid.speeds[s] - grid.speeds[s - 1])
                            / (grid.speeds[s + 1] - grid.speeds[s - 1]);
                        for x in 0..nx {
                            loo(at(s - 1, x), at(s, x), at(s + 1, x), t);
                        }
                    }
                    for x in 1..nx.saturating_sub(1) {
                        let t = (grid.excitations[x] - grid.excitations[x - 1])
                            / (grid.excitations[x + 1] - grid.excitations[x - 1]);
                        for s in 0..ns {
                            loo(at(s, x - 1), at(s, x), at(s, x + 1), t);
                        }
                    }
                    if count > 0 {
                        al.jitter[c][b] = sum / count as f64;
                    }
                }
            }
        }
        al
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A rotation by `δ` turns order `k`'s pair by `kδ` and leaves order 1's amplitude;
    /// `−δ` undoes it.
    #[test]
    fn pairs_turn_by_their_order() {
        // [|X_1|, re_2, im_2, re_3, im_3]
        let order = [1, 2, 2, 3, 3];
        let y0 = vec![0.5, 1.0, 0.0, 0.0, 2.0];
        let mut y = y0.clone();
        rotate_pairs(&mut y, &[1, 3], &order, 0.25);
        assert_eq!(y[0], 0.5);
        assert!((y[1] - 0.5f64.cos()).abs() < 1e-15 && (y[2] - 0.5f64.sin()).abs() < 1e-15);
        assert!((y[3] + 2.0 * 0.75f64.sin()).abs() < 1e-15);
        assert!((y[4] - 2.0 * 0.75f64.cos()).abs() < 1e-15);
        rotate_pairs(&mut y, &[1, 3], &order, -0.25);
        for (a, b) in y.iter().zip(&y0) {
            assert!((a - b).abs() < 1e-15);
        }
    }

    #[test]
    fn nearest_turn_keeps_rotations_continuous() {
        let tau = 2.0 * std::f64::consts::PI;
        assert!((nearest_turn(-3.1, 3.1) - (tau - 3.1)).abs() < 1e-12);
        assert!((nearest_turn(0.2, 0.0) - 0.2).abs() < 1e-12);
        assert!((nearest_turn(0.2 + 2.0 * tau, 0.1) - 0.2).abs() < 1e-12);
    }
}
