//! The library's grid as the matcher sees it: the defect classes, the operating axes,
//! and which entry sits at each (class, speed, excitation, force) node; bracketing an
//! operating point between the nodes.

use std::collections::BTreeMap;

use super::{MatchError, OperatingPoint};
use crate::library::{DefectShape, SignatureLibrary};

/// A defect class of the grid: shape, depth, length (entries of one width).
#[derive(Debug, Clone, Copy)]
pub(super) struct Class {
    pub(super) shape: DefectShape,
    pub(super) depth_mm: f64,
    pub(super) length_mm: f64,
}

/// The bracketing nodes, with linear weights, of an operating point on the speed,
/// excitation and force axes.
pub(super) type Brackets = [Vec<(usize, f64)>; 3];

/// Classes, axes and node index of a library.
#[derive(Debug, Clone)]
pub(super) struct Grid {
    pub(super) classes: Vec<Class>,
    /// (class, speed, excitation, force) → entry.
    pub(super) at: BTreeMap<(usize, usize, usize, usize), usize>,
    /// Per entry: its (speed, excitation, force) node.
    pub(super) op_of: Vec<(usize, usize, usize)>,
    pub(super) speeds: Vec<f64>,
    pub(super) excitations: Vec<f64>,
    pub(super) forces: Vec<f64>,
    /// Lengths of the defect classes, mm.
    pub(super) lengths: Vec<f64>,
    /// Depths of the defect classes, mm.
    pub(super) depths: Vec<f64>,
}

impl Grid {
    /// The grid of `library`'s entries.
    pub(super) fn new(library: &SignatureLibrary) -> Self {
        let entries = library.entries();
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
        Grid {
            classes,
            at,
            op_of,
            speeds,
            excitations,
            forces,
            lengths,
            depths,
        }
    }

    /// The class of the healthy entry, if the library has one.
    pub(super) fn healthy_class(&self) -> Option<usize> {
        self.classes
            .iter()
            .position(|c| c.shape == DefectShape::None)
    }

    /// The bracketing nodes of `op` on the speed, excitation and force axes.
    ///
    /// # Errors
    /// [`MatchError::OutsideGrid`] naming the axis.
    pub(super) fn brackets(&self, op: &OperatingPoint) -> Result<Brackets, MatchError> {
        Ok([
            bracket(&self.speeds, op.speed_rad_s, "speed (rad/s)")?,
            bracket(&self.excitations, op.excitation_hz, "excitation (Hz)")?,
            bracket(&self.forces, op.force_n, "force (N)")?,
        ])
    }

    /// As [`Grid::brackets`], for the order-line model: the force is not interpolated
    /// on. The order lines do not depend on F0 (measured: `cargo run --release
    /// --example order_force`), so any force ≥ 0, or an unknown one (NaN), takes the
    /// force node nearest to it (the shipped library has one, 50 N).
    ///
    /// # Errors
    /// [`MatchError::OutsideGrid`] for speed or excitation, or a negative force.
    pub(super) fn brackets_orders(&self, op: &OperatingPoint) -> Result<Brackets, MatchError> {
        let f = op.force_n;
        if f < 0.0 || f.is_infinite() {
            return Err(MatchError::OutsideGrid {
                what: "force (N)",
                got: f,
                low: 0.0,
                high: f64::INFINITY,
            });
        }
        let target = if f.is_nan() {
            self.forces.iter().sum::<f64>() / self.forces.len().max(1) as f64
        } else {
            f
        };
        let node = self
            .forces
            .iter()
            .enumerate()
            .min_by(|a, b| (a.1 - target).abs().total_cmp(&(b.1 - target).abs()))
            .map_or(0, |(i, _)| i);
        Ok([
            bracket(&self.speeds, op.speed_rad_s, "speed (rad/s)")?,
            bracket(&self.excitations, op.excitation_hz, "excitation (Hz)")?,
            vec![(node, 1.0)],
        ])
    }
}

pub(super) fn axis(values: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut v: Vec<f64> = values.collect();
    v.sort_by(f64::total_cmp);
    v.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * b.abs().max(1.0));
    v
}

pub(super) fn find(axis: &[f64], x: f64) -> Option<usize> {
    axis.iter()
        .position(|&a| (a - x).abs() <= 1e-9 * a.abs().max(1.0))
}

/// Bracketing nodes of `x` on `axis` with linear weights.
pub(super) fn bracket(
    axis: &[f64],
    x: f64,
    what: &'static str,
) -> Result<Vec<(usize, f64)>, MatchError> {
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

pub(super) fn percentile(mut v: Vec<f64>, p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let k = ((v.len() - 1) as f64 * p).round() as usize;
    v[k]
}

/// to each neighbour; the node itself at the ends.
pub(super) fn half_step(axis: &[f64], x: f64, log: bool) -> (f64, f64) {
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
