//! Building a library: every point of a grid (or of one shard of it) simulated, given
//! measurement noise if the grid asks, and passed through the same [`FeatureExtractor`]
//! as a measured record; every cell's resonances located on an up-sweep typed against
//! the healthy curve.
//!
//! Parallel with rayon over cells and, inside a cell, over its points and its sweep. The
//! healthy reference curve of each speed is swept once and shared by the cells of that
//! speed; cells whose defects resolve to the same profile (deeper than the ball can
//! fall) share their sweep and their noise-free trajectories ([`Shared`]).
//! Finished cells go to the [journal](super::journal) as they complete, in whatever
//! order; the library file is written at the end, in grid order, so its bytes depend on
//! neither the thread count nor the scheduling nor interruptions.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use super::format::{self, EntryLine, Header, ResonanceSummary};
use super::journal::{journal_path, CellRecord, Journal, JournalHeader, JOURNAL_FORMAT};
use super::shard::Shard;
use super::spec::{point_seed, Grid};
use super::spec::{DefectNode, DefectShape};
use super::LibraryError;
use crate::features::{FeatureExtractor, FeatureSchema};
use crate::machine::Derived;
use crate::model::FeedSystem;
use crate::record::Record;
use crate::response::resonance::{classify, Context};
use crate::response::{sweep_with, Direction, LinearRule, SweepPoint, SweepSpec, WindowRule};
use crate::simulate::simulate;

/// How to build.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BuildOptions {
    /// The part of the grid to build. Default the whole grid.
    pub shard: Shard,
    /// Continue from the journal of an interrupted build of the same grid and shard.
    /// Default false (an existing journal is then an error).
    pub resume: bool,
    /// Worker threads; `None` (default) uses rayon's global pool (all cores).
    pub threads: Option<usize>,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            shard: Shard::WHOLE,
            resume: false,
            threads: None,
        }
    }
}

/// What a build did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BuildReport {
    /// The library written.
    pub output: PathBuf,
    /// The shard built.
    pub shard: Shard,
    /// Cells of the shard.
    pub cells: usize,
    /// Cells taken from the journal of an earlier run.
    pub cells_resumed: usize,
    /// Journal frames of an earlier run dropped as damaged or cut (their cells are built
    /// again).
    pub journal_frames_dropped: usize,
    /// Entries written (grid points of the shard).
    pub entries: usize,
    /// Wall time of this run, s.
    pub elapsed_s: f64,
}

/// What every point needs: the grid's feature schema and the stored subset of it.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Every feature the extractor gives.
    pub full: Arc<FeatureSchema>,
    /// Positions in `full` of the kept features, ascending.
    pub kept: Vec<usize>,
    /// The kept features' schema (stored in the header).
    pub schema: FeatureSchema,
}

impl Plan {
    /// The plan of `grid`.
    ///
    /// # Errors
    /// [`LibraryError::Grid`] for a `features.keep` pattern that matches nothing or a
    /// feature configuration the extractor rejects.
    pub fn new(grid: &Grid) -> Result<Self, LibraryError> {
        let ex = extractor(grid).map_err(|e| LibraryError::grid("features", e.to_string()))?;
        let full = Arc::clone(ex.schema());
        let spec = &grid.spec.features;
        for p in &spec.keep {
            let probe = super::spec::FeatureSpec {
                keep: vec![p.clone()],
                ..spec.clone()
            };
            if !full.names.iter().any(|n| probe.keeps(n)) {
                return Err(LibraryError::grid(
                    "features.keep",
                    format!(
                        "'{p}' matches no feature (the features are: {})",
                        full.names.join(", ")
                    ),
                ));
            }
        }
        let kept: Vec<usize> = (0..full.len())
            .filter(|&i| spec.keeps(&full.names[i]))
            .collect();
        let schema = FeatureSchema {
            names: kept.iter().map(|&i| full.names[i].clone()).collect(),
            units: kept.iter().map(|&i| full.units[i].clone()).collect(),
        };
        Ok(Plan { full, kept, schema })
    }

    /// The header of a library of `grid` (or of `shard` of it).
    pub fn header(&self, grid: &Grid, shard: Shard) -> Header {
        Header::for_grid(grid, self.schema.clone(), Some(shard))
    }
}

fn extractor(grid: &Grid) -> Result<FeatureExtractor, crate::features::FeatureError> {
    FeatureExtractor::new(
        grid.feature_config(),
        grid.spec.simulation.sample_rate_hz,
        grid.window_samples(),
        &grid.spec.simulation.quantity.units(),
    )
}

fn describe(grid: &Grid, index: usize) -> String {
    let at = grid.locate(index);
    let (node, speed) = grid.cell(at.cell);
    format!(
        "{} depth {} mm length {} mm width {} mm, {speed} rad/s, {} Hz, {} N",
        node.shape.name(),
        node.depth_mm,
        node.length_mm,
        node.width_mm,
        grid.excitations_hz[at.excitation],
        grid.forces_n[at.force]
    )
}

/// The entry of point `index`.
///
/// # Errors
/// [`LibraryError::Point`] when the simulation or the features fail.
pub fn build_point(grid: &Grid, plan: &Plan, index: usize) -> Result<EntryLine, LibraryError> {
    let record = point_record(grid, index).map_err(|e| point_failure(grid, index, e))?;
    let mut ex = extractor(grid).map_err(|e| LibraryError::Point {
        index,
        what: describe(grid, index),
        message: e.to_string(),
    })?;
    point_entry(grid, plan, index, record, &mut ex)
}

/// Why a point's simulation failed: its message, or an internal error.
#[derive(Debug, Clone)]
enum PointFailure {
    Simulation(String),
    Internal(String),
}

fn point_failure(grid: &Grid, index: usize, e: PointFailure) -> LibraryError {
    match e {
        PointFailure::Simulation(message) => LibraryError::Point {
            index,
            what: describe(grid, index),
            message,
        },
        PointFailure::Internal(message) => LibraryError::Internal { message },
    }
}

/// The noise-free record of point `index`.
fn point_record(grid: &Grid, index: usize) -> Result<Record, PointFailure> {
    let at = grid.locate(index);
    let (node, speed) = grid.cell(at.cell);
    let excitation_hz = grid.excitations_hz[at.excitation];
    let force_n = grid.forces_n[at.force];
    let problem = grid.problem(node, speed, excitation_hz, force_n);
    let quantity = grid.spec.simulation.quantity;
    let traj = simulate(&problem, &grid.simulation_spec())
        .map_err(|e| PointFailure::Simulation(e.to_string()))?;
    traj.record(&problem, quantity).ok_or_else(|| {
        PointFailure::Internal(format!(
            "point {index}: the simulation did not produce {quantity:?}"
        ))
    })
}

/// The entry of point `index` from its noise-free `record` (noise added here, seeded by
/// the point), its features by `ex` (an extractor of the grid's configuration; it keeps
/// no state from one record to the next that its output depends on, so one is reused
/// for many points).
fn point_entry(
    grid: &Grid,
    plan: &Plan,
    index: usize,
    mut record: Record,
    ex: &mut FeatureExtractor,
) -> Result<EntryLine, LibraryError> {
    let fail = |message: String| LibraryError::Point {
        index,
        what: describe(grid, index),
        message,
    };
    let at = grid.locate(index);
    let (node, speed) = grid.cell(at.cell);
    let excitation_hz = grid.excitations_hz[at.excitation];
    let force_n = grid.forces_n[at.force];
    let quantity = grid.spec.simulation.quantity;
    let noise_seed = grid.spec.noise.as_ref().map(|n| {
        let seed = point_seed(n.seed, index);
        crate::noise::add_noise(&mut record.samples, n.snr_db, seed);
        seed
    });
    let v = ex.extract(&record).map_err(|e| fail(e.to_string()))?;
    let values = v.values();
    Ok(EntryLine {
        index,
        shape: node.shape,
        depth_mm: node.depth_mm,
        length_mm: node.length_mm,
        width_mm: node.width_mm,
        speed_rad_s: speed,
        excitation_hz,
        force_n,
        quantity,
        noise_seed,
        features: plan
            .kept
            .iter()
            .map(|&i| Some(values[i]).filter(|x| x.is_finite()))
            .collect(),
        resonances: Vec::new(),
    })
}

/// The sweep settings of the grid's `[resonances]`, if any.
pub fn sweep_spec(grid: &Grid) -> Option<SweepSpec> {
    let r = grid.spec.resonances.as_ref()?;
    Some(SweepSpec {
        from_hz: r.from_hz,
        to_hz: r.to_hz,
        step_hz: r.step_hz,
        window: WindowRule::WholePeriods {
            min_s: r.min_window_s,
        },
        rel_tol: r.settle_tol,
        max_windows: r.max_windows,
        sample_rate_hz: grid.spec.simulation.sample_rate_hz,
        method: grid
            .spec
            .simulation
            .method
            .method(grid.spec.simulation.rtol),
    })
}

/// The healthy up-sweep at each of `grid`'s speeds that `cells` need (`None` elsewhere,
/// and everywhere without `[resonances]`): one curve per speed, shared by every defect at
/// that speed, in parallel. Deterministic, so every shard and every resumed run computes
/// the same curves (each costs one sweep; they are not journaled).
///
/// # Errors
/// [`LibraryError::Point`] (naming the first point at that speed) when a sweep fails.
pub fn healthy_curves(
    grid: &Grid,
    cells: &[usize],
) -> Result<Vec<Option<Vec<SweepPoint>>>, LibraryError> {
    let ns = grid.speeds_rad_s.len();
    let Some(spec) = sweep_spec(grid) else {
        return Ok(vec![None; ns]);
    };
    let mut need = vec![false; ns];
    for &c in cells {
        need[c % ns] = true;
    }
    (0..ns)
        .into_par_iter()
        .map(|k| {
            if !need[k] {
                return Ok(None);
            }
            let problem = grid.problem(
                &HEALTHY,
                grid.speeds_rad_s[k],
                spec.from_hz,
                sweep_force(grid),
            );
            sweep_with(&problem, &spec, Direction::Up, linear_rule(grid), &|| ())
                .map(Some)
                .map_err(|e| sweep_failure(grid, k, e.to_string()))
        })
        .collect()
}

const HEALTHY: DefectNode = DefectNode {
    shape: DefectShape::None,
    depth_mm: 0.0,
    length_mm: 0.0,
    width_mm: 0.0,
};

/// The grid's rule for the sweep points formed in closed form (`resonances.linear_below`
/// and `linear_scope`).
pub fn linear_rule(grid: &Grid) -> Option<LinearRule> {
    let r = grid.spec.resonances.as_ref()?;
    Some(LinearRule {
        below: r.linear_below?,
        scope: r.linear_scope.unwrap_or_default(),
    })
}

fn sweep_force(grid: &Grid) -> f64 {
    grid.spec.resonances.as_ref().map_or(0.0, |r| r.force_n)
}

fn sweep_failure(grid: &Grid, cell: usize, message: String) -> LibraryError {
    let index = cell * grid.points_per_cell();
    LibraryError::Point {
        index,
        what: describe(grid, index),
        message: format!("resonance sweep: {message}"),
    }
}

/// The resonances of cell `cell`: its up-sweep over the grid's band, typed against the
/// healthy curve at its speed (`healthy`, from [`healthy_curves`]) exactly as
/// [`crate::response::study()`] types them; empty when the grid has no `[resonances]`.
///
/// # Errors
/// [`LibraryError::Point`] (naming the cell's first point) when the sweep fails or the
/// healthy curve is missing.
pub fn cell_resonances(
    grid: &Grid,
    cell: usize,
    healthy: Option<&[SweepPoint]>,
) -> Result<Vec<ResonanceSummary>, LibraryError> {
    resonances_of(grid, cell, healthy).map_err(|m| sweep_failure(grid, cell, m))
}

/// [`cell_resonances`] with the failure's message only.
fn resonances_of(
    grid: &Grid,
    cell: usize,
    healthy: Option<&[SweepPoint]>,
) -> Result<Vec<ResonanceSummary>, String> {
    let Some(spec) = sweep_spec(grid) else {
        return Ok(Vec::new());
    };
    let fail = |m: String| m;
    let (node, speed) = grid.cell(cell);
    let healthy = healthy.ok_or_else(|| fail("no healthy reference curve".into()))?;
    let problem = grid.problem(node, speed, spec.from_hz, sweep_force(grid));
    let own;
    let (points, reference) = if problem.defects.is_empty() {
        (healthy, None)
    } else {
        own = sweep_with(&problem, &spec, Direction::Up, linear_rule(grid), &|| ())
            .map_err(|e| fail(e.to_string()))?;
        (own.as_slice(), Some(healthy))
    };
    let derived = Derived::new(&problem.machine).map_err(|e| fail(e.to_string()))?;
    let (mut xmin, mut xmax) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in points {
        xmin = xmin.min(p.nut_span_m[0]);
        xmax = xmax.max(p.nut_span_m[1]);
    }
    let at = |x: f64| {
        derived
            .modal(&problem.machine, x)
            .map(|m| m.natural_frequencies_hz)
            .map_err(|e| fail(e.to_string()))
    };
    let (fa, fb) = (at(xmin)?, at(xmax)?);
    let shaft_hz = speed / (2.0 * std::f64::consts::PI);
    let ctx = Context {
        natural_ranges_hz: fa
            .iter()
            .zip(&fb)
            .map(|(a, b)| [a.min(*b), a.max(*b)])
            .collect(),
        bpfo_hz: problem
            .machine
            .bearing_geometry()
            .fault_frequencies(shaft_hz)
            .bpfo_hz,
        step_hz: spec.step_hz,
        healthy: reference,
    };
    let mut resonances = classify(points, &ctx);
    resonances.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    Ok(resonances.iter().map(ResonanceSummary::from).collect())
}

/// Every entry of cell `cell`, in grid order, with the cell's resonances (`healthy`: the
/// curves of [`healthy_curves`]).
///
/// # Errors
/// As [`build_point`] and [`cell_resonances`].
pub fn build_cell(
    grid: &Grid,
    plan: &Plan,
    healthy: &[Option<Vec<SweepPoint>>],
    cell: usize,
) -> Result<CellRecord, LibraryError> {
    build_cell_shared(grid, plan, healthy, &Shared::default(), cell)
}

/// What cells of one build with the same dynamics share: a cell whose system
/// ([`FeedSystem`], built from its problem) equals an earlier cell's of the build
/// (same speed, and defect profiles resolved to the same drop, edges and span: a defect
/// deeper than its ball can fall, `Profile::drop_m` = the geometric limit, is the same
/// defect at every depth) has the same up-sweep and the same noise-free trajectories,
/// bit for bit, so each is computed once, by whichever cell of the group gets to it
/// first (the values are the same whoever computes them). Noise is added per point as
/// before.
#[derive(Debug, Default)]
struct Shared {
    /// Cell → the first cell of the build with the same dynamics (only cells of groups
    /// of two or more).
    group: HashMap<usize, usize>,
    /// First cell of a group → its resonances (or the sweep's failure).
    sweeps: HashMap<usize, OnceLock<Result<Vec<ResonanceSummary>, String>>>,
    /// (first cell of a group, point within the cell) → its noise-free record.
    records: HashMap<(usize, usize), OnceLock<Result<Record, PointFailure>>>,
    /// Feature extractors of the grid's configuration not in use: building one costs
    /// more than extracting a record's features with it (its plans), so a build makes
    /// one per worker, not one per point.
    extractors: Mutex<Vec<FeatureExtractor>>,
}

impl Shared {
    /// The entry of point `i` from its noise-free `record`, with an extractor of the pool.
    fn entry(
        &self,
        grid: &Grid,
        plan: &Plan,
        i: usize,
        record: Record,
    ) -> Result<EntryLine, LibraryError> {
        let pooled = self.extractors.lock().ok().and_then(|mut v| v.pop());
        let mut ex = match pooled {
            Some(ex) => ex,
            None => extractor(grid).map_err(|e| LibraryError::Point {
                index: i,
                what: describe(grid, i),
                message: e.to_string(),
            })?,
        };
        let entry = point_entry(grid, plan, i, record, &mut ex);
        if let Ok(mut v) = self.extractors.lock() {
            v.push(ex);
        }
        entry
    }
}

impl Shared {
    /// The groups of `cells` (a cell whose system cannot be built stays alone and fails
    /// on its own).
    fn new(grid: &Grid, cells: &[usize]) -> Self {
        let ns = grid.speeds_rad_s.len();
        let per = grid.points_per_cell();
        let (exc, force) = (grid.excitations_hz[0], grid.forces_n[0]);
        let mut firsts: Vec<(usize, FeedSystem)> = Vec::new();
        let mut shared = Shared::default();
        for &c in cells {
            let (node, speed) = grid.cell(c);
            if node.shape == DefectShape::None {
                continue;
            }
            let Ok(sys) = FeedSystem::new(&grid.problem(node, speed, exc, force)) else {
                continue;
            };
            match firsts.iter().find(|(k, s)| k % ns == c % ns && *s == sys) {
                Some(&(k, _)) => {
                    shared.group.insert(c, k);
                    shared.group.insert(k, k);
                }
                None => firsts.push((c, sys)),
            }
        }
        for &k in shared.group.values() {
            shared.sweeps.entry(k).or_default();
            for j in 0..per {
                shared.records.entry((k, j)).or_default();
            }
        }
        shared
    }
}

/// [`build_cell`] with the work shared within a build ([`Shared`]).
fn build_cell_shared(
    grid: &Grid,
    plan: &Plan,
    healthy: &[Option<Vec<SweepPoint>>],
    shared: &Shared,
    cell: usize,
) -> Result<CellRecord, LibraryError> {
    let per = grid.points_per_cell();
    let reference = healthy
        .get(cell % grid.speeds_rad_s.len())
        .and_then(|h| h.as_deref());
    let first = shared.group.get(&cell).copied();
    let (resonances, points) = rayon::join(
        || match first.and_then(|k| Some((k, shared.sweeps.get(&k)?))) {
            Some((k, slot)) => slot
                .get_or_init(|| resonances_of(grid, k, reference))
                .clone()
                .map_err(|m| sweep_failure(grid, cell, m)),
            None => cell_resonances(grid, cell, reference),
        },
        || {
            (cell * per..(cell + 1) * per)
                .into_par_iter()
                .map(|i| {
                    let j = i - cell * per;
                    match first.and_then(|k| Some((k, shared.records.get(&(k, j))?))) {
                        Some((k, slot)) => {
                            let record = slot
                                .get_or_init(|| point_record(grid, k * per + j))
                                .clone()
                                .map_err(|e| point_failure(grid, i, e))?;
                            shared.entry(grid, plan, i, record)
                        }
                        None => {
                            let record =
                                point_record(grid, i).map_err(|e| point_failure(grid, i, e))?;
                            shared.entry(grid, plan, i, record)
                        }
                    }
                })
                .collect::<Result<Vec<_>, _>>()
        },
    );
    let resonances = resonances?;
    let mut entries = points?;
    for e in &mut entries {
        e.resonances.clone_from(&resonances);
    }
    Ok(CellRecord { cell, entries })
}

/// The entries of `cells` (any order; returned in that order), without journal or file:
/// what a rebuild of a slice of a grid compares against a library.
///
/// # Errors
/// As [`build_cell`].
pub fn build_cells(grid: &Grid, cells: &[usize]) -> Result<Vec<CellRecord>, LibraryError> {
    let plan = Plan::new(grid)?;
    if let Some(&c) = cells.iter().find(|&&c| c >= grid.cell_count()) {
        return Err(LibraryError::grid(
            "cells",
            format!("cell {c}: the grid has {}", grid.cell_count()),
        ));
    }
    let healthy = healthy_curves(grid, cells)?;
    let shared = Shared::new(grid, cells);
    cells
        .par_iter()
        .map(|&c| build_cell_shared(grid, &plan, &healthy, &shared, c))
        .collect()
}

/// The journal header of a build of `shard` of the library `header` describes.
pub fn journal_header(header: &Header, shard: Shard) -> Result<JournalHeader, LibraryError> {
    let id = format::header_line(&header.identity())?;
    Ok(JournalHeader {
        journal: JOURNAL_FORMAT.into(),
        identity_crc32: format!("{:08x}", crc32fast::hash(id.as_bytes())),
        shard,
    })
}

/// Build `options.shard` of `grid` into the library file `out`, journaling finished
/// cells to `out.journal` (removed once `out` is written). `progress(done, total)` is
/// called with grid points finished and to do, at the start and after every cell.
///
/// # Errors
/// A journal in the way (without `resume`) or of another build, a point that fails, an
/// unwritable output.
pub fn build_library(
    grid: &Grid,
    out: &Path,
    options: &BuildOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<BuildReport, LibraryError> {
    let started = Instant::now();
    let plan = Plan::new(grid)?;
    let shard = options.shard;
    let header = plan.header(grid, shard);
    let jpath = journal_path(out);
    let jheader = journal_header(&header, shard)?;
    let (journal, done, mut dropped) = if jpath.exists() {
        if !options.resume {
            return Err(LibraryError::Journal {
                path: jpath,
                message: "an interrupted build left it: pass --resume to continue it, or remove it"
                    .into(),
            });
        }
        let (j, r) = Journal::resume(&jpath, &jheader)?;
        (j, r.cells, r.dropped_frames)
    } else {
        (Journal::create(&jpath, &jheader)?, Vec::new(), 0)
    };
    let cells: Vec<usize> = shard.cells(grid.cell_count()).collect();
    let per = grid.points_per_cell();
    let total = cells.len() * per;
    let mut have: Vec<Option<CellRecord>> = vec![None; grid.cell_count()];
    let mut resumed = 0;
    for rec in done {
        let ok = rec.cell < have.len()
            && shard.contains(rec.cell)
            && rec.entries.len() == per
            && rec
                .entries
                .iter()
                .enumerate()
                .all(|(k, e)| e.index == rec.cell * per + k);
        if ok && have[rec.cell].is_none() {
            let c = rec.cell;
            have[c] = Some(rec);
            resumed += 1;
        } else {
            // Intact but not of this shard's cells (or a repeat): not used.
            dropped += 1;
        }
    }
    let todo: Vec<usize> = cells
        .iter()
        .copied()
        .filter(|&c| have[c].is_none())
        .collect();
    let finished = std::sync::atomic::AtomicUsize::new(resumed * per);
    progress(resumed * per, total);
    let journal = Mutex::new(journal);
    let work = || -> Result<Vec<CellRecord>, LibraryError> {
        let healthy = if todo.is_empty() {
            Vec::new()
        } else {
            healthy_curves(grid, &todo)?
        };
        let shared = Shared::new(grid, &todo);
        todo.par_iter()
            .map(|&c| {
                let rec = build_cell_shared(grid, &plan, &healthy, &shared, c)?;
                journal
                    .lock()
                    .map_err(|_| LibraryError::Internal {
                        message: "journal lock poisoned".into(),
                    })?
                    .append(&rec)?;
                let now = finished.fetch_add(per, std::sync::atomic::Ordering::Relaxed) + per;
                progress(now, total);
                Ok(rec)
            })
            .collect()
    };
    let built = match options.threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| LibraryError::Internal {
                message: format!("thread pool of {n}: {e}"),
            })?
            .install(work)?,
        None => work()?,
    };
    for rec in built {
        let c = rec.cell;
        have[c] = Some(rec);
    }
    let lines: Vec<EntryLine> = cells
        .iter()
        .filter_map(|&c| have[c].take())
        .flat_map(|r| r.entries)
        .collect();
    if lines.len() != total {
        return Err(LibraryError::Internal {
            message: format!("{} entries assembled, {total} expected", lines.len()),
        });
    }
    format::write(out, &header, &lines)?;
    drop(journal);
    std::fs::remove_file(&jpath).map_err(|e| LibraryError::io(&jpath, e))?;
    Ok(BuildReport {
        output: out.to_path_buf(),
        shard,
        cells: cells.len(),
        cells_resumed: resumed,
        journal_frames_dropped: dropped,
        entries: lines.len(),
        elapsed_s: started.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Defects deeper than the ball can fall into them are one group per shape, length
    /// and speed; shallower ones stay alone.
    #[test]
    fn cells_deeper_than_the_ball_falls_are_grouped() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../signatures/liu2023");
        let grid = Grid::load(&dir.join("grid.toml")).unwrap();
        let ns = grid.speeds_rad_s.len();
        // Defect index 1 + shape·100 + depth·10 + length; speed 1.
        let cell = |d: usize| d * ns + 1;
        let cells: Vec<usize> = [1, 11, 61, 71, 81, 91, 185, 195, 175, 0]
            .iter()
            .map(|&d| cell(d))
            .collect();
        let shared = Shared::new(&grid, &cells);
        // Rectangles 1 mm long from 0.032 mm deep (the limit is 0.0285 mm): one group.
        for d in [61, 71, 81, 91] {
            assert_eq!(shared.group.get(&cell(d)), Some(&cell(61)), "defect {d}");
        }
        // Half-sines 5 mm long, 0.316 and 1 mm (the limit 0.264 mm); not 0.1 mm.
        assert_eq!(shared.group.get(&cell(195)), Some(&cell(185)));
        assert_eq!(shared.group.get(&cell(185)), Some(&cell(185)));
        for d in [1, 11, 175, 0] {
            assert!(!shared.group.contains_key(&cell(d)), "defect {d}");
        }
        assert_eq!(shared.sweeps.len(), 2);
        assert_eq!(shared.records.len(), 2 * grid.points_per_cell());
        // Another speed is another group.
        let other = Shared::new(&grid, &[61 * ns, 71 * ns + 1]);
        assert!(other.group.is_empty());
    }
}
