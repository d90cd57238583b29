//! A full amplitude–frequency study of one problem: the requested branches, the healthy
//! reference where there is a defect, and the resonances typed against both.

use serde::Serialize;

use super::resonance::{branch_differences, classify, BranchDifference, Context, Resonance};
use super::sweep::{sweep, Direction, SweepError, SweepPoint, SweepSpec};
use crate::machine::Derived;
use crate::model::Problem;

/// Which branches to sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Directions {
    /// Up only.
    Up,
    /// Down only.
    Down,
    /// Both, compared.
    Both,
}

impl Directions {
    fn list(self) -> &'static [Direction] {
        match self {
            Directions::Up => &[Direction::Up],
            Directions::Down => &[Direction::Down],
            Directions::Both => &[Direction::Up, Direction::Down],
        }
    }
}

/// The outcome of a study.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Study {
    /// Every point of every branch, up first.
    pub points: Vec<SweepPoint>,
    /// Resonances of every branch, and the jumps between branches.
    pub resonances: Vec<Resonance>,
    /// Bands where the up and down branches differ (only with both).
    pub branch_differences: Vec<BranchDifference>,
    /// Healthy reference points (only for a problem with defects, when asked).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub healthy_points: Vec<SweepPoint>,
    /// Range of each linearised natural frequency over the nut positions the windows
    /// covered, Hz.
    pub natural_ranges_hz: Vec<[f64; 2]>,
    /// BPFO at the operating speed, Hz.
    pub bpfo_hz: f64,
    /// Right-hand-side evaluations in all.
    pub rhs_evaluations: u64,
}

/// Sweep `problem` in `directions`; with `healthy_reference` and defects present, also
/// sweep the same problem without defects and type fault-induced resonances against it.
/// The branches run in parallel (each branch is sequential by nature: continuation).
///
/// # Errors
/// [`SweepError`].
pub fn study(
    problem: &Problem,
    spec: &SweepSpec,
    directions: Directions,
    healthy_reference: bool,
    progress: &(dyn Fn() + Sync),
) -> Result<Study, SweepError> {
    let want_healthy = healthy_reference && !problem.defects.is_empty();
    let mut healthy_problem = problem.clone();
    healthy_problem.defects.clear();
    let mut jobs: Vec<(bool, Direction)> = directions.list().iter().map(|d| (false, *d)).collect();
    if want_healthy {
        jobs.extend(directions.list().iter().map(|d| (true, *d)));
    }
    use rayon::prelude::*;
    let results: Vec<Result<Vec<SweepPoint>, SweepError>> = jobs
        .par_iter()
        .map(|&(healthy, dir)| {
            let p = if healthy { &healthy_problem } else { problem };
            sweep(p, spec, dir, progress)
        })
        .collect();
    let mut branches = vec![];
    let mut healthy_branches = vec![];
    for ((healthy, dir), r) in jobs.iter().zip(results) {
        let pts = r?;
        if *healthy {
            healthy_branches.push((*dir, pts));
        } else {
            branches.push((*dir, pts));
        }
    }
    let d = Derived::new(&problem.machine)?;
    let (mut xmin, mut xmax) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, pts) in &branches {
        for p in pts {
            xmin = xmin.min(p.nut_span_m[0]);
            xmax = xmax.max(p.nut_span_m[1]);
        }
    }
    let at = |x: f64| {
        d.modal(&problem.machine, x)
            .map(|m| m.natural_frequencies_hz)
    };
    let (fa, fb) = (at(xmin)?, at(xmax)?);
    let natural_ranges_hz: Vec<[f64; 2]> = fa
        .iter()
        .zip(&fb)
        .map(|(a, b)| [a.min(*b), a.max(*b)])
        .collect();
    let shaft_hz = problem.operating.motor_speed_rad_s / (2.0 * std::f64::consts::PI);
    let bpfo_hz = problem
        .machine
        .bearing_geometry()
        .fault_frequencies(shaft_hz)
        .bpfo_hz;
    let mut resonances = vec![];
    for (dir, pts) in &branches {
        let healthy = healthy_branches
            .iter()
            .find(|(hd, _)| hd == dir)
            .map(|(_, p)| p.as_slice());
        let ctx = Context {
            natural_ranges_hz: natural_ranges_hz.clone(),
            bpfo_hz,
            step_hz: spec.step_hz,
            healthy,
        };
        resonances.extend(classify(pts, &ctx));
    }
    let mut bands = vec![];
    if branches.len() == 2 {
        let (b, j) = branch_differences(&branches[0].1, &branches[1].1);
        bands = b;
        resonances.extend(j);
    }
    resonances.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    let rhs_evaluations = branches
        .iter()
        .chain(&healthy_branches)
        .flat_map(|(_, p)| p.iter().map(|q| q.rhs_evaluations))
        .sum();
    Ok(Study {
        points: branches.into_iter().flat_map(|(_, p)| p).collect(),
        resonances,
        branch_differences: bands,
        healthy_points: healthy_branches.into_iter().flat_map(|(_, p)| p).collect(),
        natural_ranges_hz,
        bpfo_hz,
        rhs_evaluations,
    })
}
