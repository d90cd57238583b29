//! Evaluation of the library matcher on simulated cases it was not built from: random
//! defects off the grid nodes and healthy cases, simulated by the library's own model and
//! settings, with measurement noise at a stated SNR, diagnosed, and scored.
//!
//! # Cases
//! Case `i` draws from its own seed, `point_seed(seed, i)`, so a case does not depend on
//! the others, on the thread count or on the number of cases:
//! - healthy cases are `i < healthy`, defects the rest;
//! - shape uniform among the library's defect shapes; length uniform and depth
//!   log-uniform over the library's ranges (continuous draws: off the nodes);
//! - operating point: uniform over the library's speed and excitation ranges
//!   ([`OperatingDraw::Random`], interpolated by the matcher) or a random grid node
//!   ([`OperatingDraw::Nodes`]); the force is a random node;
//! - the record: the library's settle time, then `windows` library windows, with white
//!   Gaussian noise at `snr_db` (of the record's variance, [`crate::noise::add_noise`]).
//!
//! # Nuisances (a record as a machine gives it)
//! Drawn from a stream of their own (`point_seed(seed + γ, i)`), after everything above,
//! so that with none of them set every case is exactly what it was without them:
//! - `speed_error_pct = [lo, hi]`: the speed *reported* to the matcher is the simulated
//!   one times `1 ± e/100`, `e` uniform in `[lo, hi]` with a random sign (`[0, p]`:
//!   uniform in ±p %). The simulated speed is drawn from the grid's range `[s0, s1]`
//!   shrunk to `[s0/(1 − hi), s1/(1 + hi)]`, so that the reported one stays inside it;
//! - `noise`: white, pink or brown measurement noise, its total variance at `snr_db`
//!   ([`crate::noise::add_coloured_noise`]);
//! - `tones`: that many foreign sinusoids, frequency uniform in 5–500 Hz, amplitude
//!   RMS log-uniform from 1 % to 30 % of the clean record's, random phase (not counted
//!   as noise in the SNR);
//! - `force_range_n = [lo, hi]`: the force uniform in it (0 allowed) instead of a node;
//! - `nut_position_m = [lo, hi]`: the nut's position X0 at t = 0 (Eq 26) uniform in it
//!   instead of the machine's.
//!
//! # Scores
//! - `detection_rate`: defect cases whose drop H(B, L) (Eq 8) is at least
//!   [`EvalSpec::min_drop_mm`] called defective; `detection_rate_all` over every defect;
//! - `false_alarm_rate`: healthy cases called defective, with a 95 % Wilson upper bound;
//! - `length_error_mm`, `depth_error_mm`: |estimate − truth| over the detected defects
//!   (depth: only those shallower than the saturation depth, where the depth is
//!   identifiable);
//! - coverage: the share of detected defects whose truth lies in the reported interval;
//! - the length's error and coverage leave out the defects detected by the
//!   accelerometer library's detection band alone (`length_undetermined`: the estimate
//!   warns that their length and shape are not determined), counted apart;
//! - `shape_accuracy` over the detected defects, and its confusion matrix.

use rayon::prelude::*;
use serde::Serialize;

use super::matcher::{
    Components, Estimate, MatchError, Matcher, MatcherConfig, OperatingPoint, SATURATION_DEPTH_MM,
};
use crate::defect::Profile;
use crate::library::spec::point_seed;
use crate::library::{DefectNode, DefectShape, Grid, LibraryError, SignatureLibrary};
use crate::noise::{Gaussian, NoiseColour};
use crate::simulate::simulate;

/// Where the cases run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OperatingDraw {
    /// Uniform over the grid's speed and excitation ranges (between the nodes).
    Random,
    /// A random grid node.
    Nodes,
}

/// What to evaluate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalSpec {
    /// Defect cases.
    pub cases: usize,
    /// Healthy cases.
    pub healthy: usize,
    /// Master seed.
    pub seed: u64,
    /// Measurement noise, dB.
    pub snr_db: f64,
    /// Operating points.
    pub operating: OperatingDraw,
    /// Library windows per record (their features are averaged before matching).
    pub windows: usize,
    /// Defects at least this deep in drop H(B, L), mm, count towards `detection_rate`.
    pub min_drop_mm: f64,
    /// Sample rate of the simulated records, Hz; `None`: the library's. Records at
    /// another rate are resampled to the library's by the matcher
    /// ([`crate::signal::resample`]).
    pub record_rate_hz: Option<f64>,
    /// The matcher's settings (blocks of order-line components, integration).
    pub components: Components,
    /// Integrate the raw orders of a velocity or acceleration library
    /// ([`MatcherConfig::integrate`]).
    pub integrate: bool,
    /// Error of the reported speed, %: its magnitude uniform in `[lo, hi]`, random sign
    /// (module documentation, "Nuisances").
    pub speed_error_pct: [f64; 2],
    /// Colour of the measurement noise.
    pub noise: NoiseColour,
    /// Foreign sinusoids added to each record.
    pub tones: usize,
    /// Force range, N (`None`: a random node of the grid's force axis).
    pub force_range_n: Option<[f64; 2]>,
    /// Nut position X0 range, m (`None`: the machine's).
    pub nut_position_m: Option<[f64; 2]>,
    /// Measure the order lines as before issue 12 (at the kinematic BPFO, no foreign
    /// lines, the global noise floor): the comparison the README's tables make.
    pub plain_lines: bool,
    /// Give the matcher neither the excitation frequency nor the force (it looks for
    /// the excitation in the record).
    pub unknown_excitation: bool,
    /// Give the matcher no speed: it is estimated from the record's defect lines
    /// ([`Matcher::estimate_speed`]) or refused (the case is then `speed_refused`, not a
    /// diagnosis).
    pub tacholess: bool,
}

impl Default for EvalSpec {
    fn default() -> Self {
        EvalSpec {
            cases: 200,
            healthy: 200,
            seed: 1,
            snr_db: 20.0,
            operating: OperatingDraw::Random,
            windows: 1,
            min_drop_mm: 0.005,
            record_rate_hz: None,
            components: Components::All,
            integrate: true,
            speed_error_pct: [0.0, 0.0],
            noise: NoiseColour::White,
            tones: 0,
            force_range_n: None,
            nut_position_m: None,
            plain_lines: false,
            unknown_excitation: false,
            tacholess: false,
        }
    }
}

/// One drawn case.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Case {
    /// Index.
    pub index: usize,
    /// The defect (shape `none` when healthy).
    pub shape: DefectShape,
    /// Depth H_d, mm.
    pub depth_mm: f64,
    /// Length L, mm.
    pub length_mm: f64,
    /// Width B, mm.
    pub width_mm: f64,
    /// Drop H(B, L) (Eq 8), mm; 0 when healthy.
    pub drop_mm: f64,
    /// Motor speed, rad/s.
    pub speed_rad_s: f64,
    /// Excitation frequency, Hz.
    pub excitation_hz: f64,
    /// Excitation amplitude, N.
    pub force_n: f64,
    /// Seed of the measurement noise.
    pub noise_seed: u64,
    /// The speed reported to the matcher, rad/s (the simulated one unless
    /// `speed_error_pct` is set).
    pub reported_speed_rad_s: f64,
    /// Nut position X0 at t = 0, m.
    pub nut_position_m: f64,
    /// Foreign tones: frequency (Hz), RMS over the clean record's, phase (rad).
    pub tones: Vec<[f64; 3]>,
}

/// A case and its diagnosis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaseResult {
    /// The case.
    pub case: Case,
    /// Called defective.
    pub defect: bool,
    /// Estimated shape.
    pub shape: &'static str,
    /// Length estimate and interval, mm.
    pub length_mm: [f64; 3],
    /// Depth estimate and interval, mm.
    pub depth_mm: [f64; 3],
    /// Depth reported as saturated.
    pub saturated: bool,
    /// No good match.
    pub no_match: bool,
    /// Match quality.
    pub match_quality: f64,
    /// The defect's fundamental the orders were measured at, Hz (`NaN` if not reported).
    pub bpfo_hz: f64,
    /// Its departure from the kinematic BPFO of the reported speed, %.
    pub slip_percent: f64,
    /// The excitation used (given or found), Hz (`NaN`: none).
    pub excitation_hz: f64,
    /// Orders not used (a line that is not the defect's on them).
    pub masked_orders: Vec<u32>,
    /// The estimate's warnings.
    pub warnings: Vec<String>,
    /// Tacholess: the speed estimated from the record, rad/s (`NaN`: refused, or not
    /// tacholess).
    pub estimated_speed_rad_s: f64,
    /// Tacholess: the speed could not be estimated (no diagnosis was made).
    pub speed_refused: bool,
    /// Detected by the accelerometer's detection band alone: length and shape not
    /// determined ([`crate::diagnose::matcher::OrderStatistic::band_only`]). Not written
    /// when false.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub length_undetermined: bool,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// Offset of the nuisances' seed stream from the master seed (the golden ratio's bits).
const NUISANCE_STREAM: u64 = 0x9E37_79B9_7F4A_7C15;

/// Median and 90th percentile of a set of errors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ErrorStats {
    /// Cases scored.
    pub n: usize,
    /// Median.
    pub median: f64,
    /// 90th percentile.
    pub p90: f64,
    /// Largest.
    pub max: f64,
}

impl ErrorStats {
    fn of(mut v: Vec<f64>) -> Self {
        v.sort_by(f64::total_cmp);
        let q = |p: f64| {
            if v.is_empty() {
                f64::NAN
            } else {
                // Nearest rank.
                let k = ((p * v.len() as f64).ceil() as usize).clamp(1, v.len());
                v[k - 1]
            }
        };
        ErrorStats {
            n: v.len(),
            median: q(0.5),
            p90: q(0.9),
            max: v.last().copied().unwrap_or(f64::NAN),
        }
    }
}

/// The scores.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalReport {
    /// What was evaluated.
    pub spec: EvalSpec,
    /// Defects with a drop ≥ `min_drop_mm` detected, 0–1.
    pub detection_rate: f64,
    /// How many such defects.
    pub detection_cases: usize,
    /// Every defect case detected, 0–1.
    pub detection_rate_all: f64,
    /// Healthy cases called defective, 0–1.
    pub false_alarm_rate: f64,
    /// 95 % Wilson upper bound of the false-alarm rate.
    pub false_alarm_upper95: f64,
    /// |length estimate − truth| over the detected defects whose length is determined
    /// (all but `length_undetermined`), mm.
    pub length_error_mm: ErrorStats,
    /// Share of those whose length lies in the reported interval.
    pub length_coverage: f64,
    /// Defects detected whose length is not determined (detected by the
    /// accelerometer's detection band alone). Not written when 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub length_undetermined: usize,
    /// |depth estimate − truth| over the detected defects shallower than the saturation
    /// depth, mm.
    pub depth_error_mm: ErrorStats,
    /// Share of the detected defects whose depth lies in the reported interval.
    pub depth_coverage: f64,
    /// Share of the detected defects reported `saturated` (depth bounded from below
    /// only).
    pub saturated_share: f64,
    /// Detected defects with the right shape, 0–1.
    pub shape_accuracy: f64,
    /// Detected defects of depth below the saturation depth with the right shape.
    pub shape_accuracy_unsaturated: f64,
    /// `confusion[true][estimated]` over the detected defects, shapes in `shapes` order.
    pub shape_confusion: Vec<Vec<usize>>,
    /// The shapes of the confusion matrix.
    pub shapes: Vec<&'static str>,
    /// Cases with no good match, 0–1.
    pub no_match_rate: f64,
    /// Cases with at least one warning, 0–1.
    pub warned_rate: f64,
    /// Confident wrong answers: detected defects matched (not `no_match`), without a
    /// warning, whose length interval misses the truth; and healthy cases called
    /// defective the same way.
    pub confident_wrong: usize,
    /// Tacholess: cases whose speed was refused, healthy and defective (drop ≥
    /// `min_drop_mm`) and all defects.
    pub speed_refused: [usize; 3],
    /// Tacholess: |estimated / true speed − 1| over the cases estimated, %.
    pub speed_error_pct: ErrorStats,
    /// Every case.
    pub cases: Vec<CaseResult>,
}

/// Why an evaluation failed.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A bad setting.
    #[error("{0}")]
    Spec(String),
    /// The library's grid cannot be rebuilt.
    #[error(transparent)]
    Library(#[from] LibraryError),
    /// Matching failed.
    #[error("case {index}: {source}")]
    Match {
        /// Case.
        index: usize,
        /// Why.
        source: MatchError,
    },
    /// Simulation failed.
    #[error("case {index}: {message}")]
    Simulation {
        /// Case.
        index: usize,
        /// Why.
        message: String,
    },
}

fn range(v: &[f64]) -> (f64, f64) {
    v.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        })
}

fn pick<T: Copy>(g: &mut Gaussian, v: &[T]) -> T {
    let k = ((g.uniform() * v.len() as f64) as usize).min(v.len() - 1);
    v[k]
}

/// The evaluation of a library: its grid, and the cases.
#[derive(Debug)]
pub struct Evaluation {
    grid: Grid,
    matcher: Matcher,
    spec: EvalSpec,
}

impl Evaluation {
    /// Prepare `spec` against `library` (its own grid, machine and simulation settings).
    ///
    /// # Errors
    /// [`EvalError::Spec`] for zero windows or no cases, a library with no defect shape;
    /// [`EvalError::Library`] when the library's grid cannot be rebuilt.
    pub fn new(library: &SignatureLibrary, spec: EvalSpec) -> Result<Self, EvalError> {
        if spec.windows == 0 {
            return Err(EvalError::Spec("windows: expected at least 1".into()));
        }
        if spec.cases + spec.healthy == 0 {
            return Err(EvalError::Spec(
                "cases 0 and --healthy 0: no cases; expected at least one of either".into(),
            ));
        }
        let ordered = |r: [f64; 2]| r[0].is_finite() && r[1].is_finite() && r[0] <= r[1];
        if !(ordered(spec.speed_error_pct)
            && spec.speed_error_pct[0] >= 0.0
            && spec.speed_error_pct[1] < 50.0)
        {
            return Err(EvalError::Spec(format!(
                "speed-error {}:{}: expected 0 <= low <= high < 50 %",
                spec.speed_error_pct[0], spec.speed_error_pct[1]
            )));
        }
        if let Some(r) = spec.force_range_n.filter(|&r| !(ordered(r) && r[0] >= 0.0)) {
            return Err(EvalError::Spec(format!(
                "force-range {}:{}: expected 0 <= low <= high N",
                r[0], r[1]
            )));
        }
        if let Some(r) = spec.nut_position_m.filter(|&r| !(ordered(r) && r[0] > 0.0)) {
            return Err(EvalError::Spec(format!(
                "nut-position {}:{}: expected 0 < low <= high m",
                r[0], r[1]
            )));
        }
        if spec.tones > 1000 {
            return Err(EvalError::Spec(format!(
                "tones {}: expected at most 1000",
                spec.tones
            )));
        }
        if !spec.snr_db.is_finite() {
            return Err(EvalError::Spec(format!(
                "snr {}: expected a finite ratio in dB",
                spec.snr_db
            )));
        }
        let header = library.header();
        let grid = Grid::new(header.grid.clone(), header.machine.clone())?;
        if !grid.defects.iter().any(|d| d.shape != DefectShape::None) {
            return Err(EvalError::Spec(
                "library: the library holds no defect to evaluate".into(),
            ));
        }
        if let Some(fs) = spec.record_rate_hz {
            if !(fs.is_finite() && (100.0..=1e7).contains(&fs)) {
                return Err(EvalError::Spec(format!(
                    "fs {fs}: expected a sample rate of 100 Hz to 10 MHz"
                )));
            }
            crate::signal::ResamplePlan::new(fs, header.sample_rate_hz).map_err(|e| {
                EvalError::Spec(format!(
                    "fs {fs}: cannot be resampled to the library's {} Hz ({e})",
                    header.sample_rate_hz
                ))
            })?;
        }
        let mut config = MatcherConfig {
            components: spec.components,
            integrate: spec.integrate,
            ..MatcherConfig::default()
        };
        if spec.plain_lines {
            config.measure = Default::default();
        }
        let matcher = Matcher::with_config(library, config)
            .map_err(|source| EvalError::Match { index: 0, source })?;
        Ok(Evaluation {
            grid,
            matcher,
            spec,
        })
    }

    /// Case `index`.
    pub fn case(&self, index: usize) -> Case {
        let g = &self.grid;
        let mut r = Gaussian::new(point_seed(self.spec.seed, 2 * index));
        let defects: Vec<&DefectNode> = g
            .defects
            .iter()
            .filter(|d| d.shape != DefectShape::None)
            .collect();
        let mut shapes: Vec<DefectShape> = defects.iter().map(|d| d.shape).collect();
        shapes.dedup();
        let (l0, l1) = range(&defects.iter().map(|d| d.length_mm).collect::<Vec<_>>());
        let (d0, d1) = range(&defects.iter().map(|d| d.depth_mm).collect::<Vec<_>>());
        let widths: Vec<f64> = defects.iter().map(|d| d.width_mm).collect();
        let healthy = index < self.spec.healthy;
        // Draw everything for every case so that case i's operating point does not depend
        // on whether it is healthy.
        let shape = pick(&mut r, &shapes);
        let length_mm = l0 + (l1 - l0) * r.uniform();
        let depth_mm = (d0.ln() + (d1.ln() - d0.ln()) * r.uniform()).exp();
        let width_mm = pick(&mut r, &widths);
        let p = self.spec.speed_error_pct[1] / 100.0;
        let (speed_rad_s, excitation_hz) = match self.spec.operating {
            OperatingDraw::Random => {
                let (s0, s1) = range(&g.speeds_rad_s);
                // Room for the reported speed's error inside the grid.
                let (s0, s1) = if s1 / (1.0 + p) > s0 / (1.0 - p) {
                    (s0 / (1.0 - p), s1 / (1.0 + p))
                } else {
                    (s0, s1)
                };
                let (e0, e1) = range(&g.excitations_hz);
                (s0 + (s1 - s0) * r.uniform(), e0 + (e1 - e0) * r.uniform())
            }
            OperatingDraw::Nodes => (
                pick(&mut r, &g.speeds_rad_s),
                pick(&mut r, &g.excitations_hz),
            ),
        };
        let force_n = pick(&mut r, &g.forces_n);
        // The nuisances, from their own stream (module documentation).
        let mut q = Gaussian::new(point_seed(
            self.spec.seed.wrapping_add(NUISANCE_STREAM),
            index,
        ));
        let [e0, e1] = self.spec.speed_error_pct;
        let e = (e0 + (e1 - e0) * q.uniform()) / 100.0;
        let sign = if q.uniform() < 0.5 { -1.0 } else { 1.0 };
        let reported_speed_rad_s = if e1 > 0.0 {
            // Inside the grid (the draw above leaves room; rounding may not).
            let (s0, s1) = range(&g.speeds_rad_s);
            (speed_rad_s * (1.0 + sign * e)).clamp(s0, s1)
        } else {
            speed_rad_s
        };
        let force_n = match self.spec.force_range_n {
            Some([a, b]) => a + (b - a) * q.uniform(),
            None => force_n,
        };
        let nut_position_m = match self.spec.nut_position_m {
            Some([a, b]) => a + (b - a) * q.uniform(),
            None => g.machine.screw.nut_start_m,
        };
        let tones = (0..self.spec.tones)
            .map(|_| {
                let f = 5.0 + 495.0 * q.uniform();
                let level = (0.01f64.ln() + (0.3f64.ln() - 0.01f64.ln()) * q.uniform()).exp();
                let phase = 2.0 * std::f64::consts::PI * q.uniform();
                [f, level, phase]
            })
            .collect();
        let node = if healthy {
            DefectNode {
                shape: DefectShape::None,
                depth_mm: 0.0,
                length_mm: 0.0,
                width_mm: 0.0,
            }
        } else {
            DefectNode {
                shape,
                depth_mm,
                length_mm,
                width_mm,
            }
        };
        let m = &g.machine;
        let drop_mm = node
            .defect()
            .and_then(|d| {
                Profile::new(
                    &d,
                    m.bearing.outer_race_diameter_mm * 1e-3,
                    m.bearing.ball_diameter_mm * 1e-3,
                )
                .ok()
            })
            .map_or(0.0, |p| p.drop_m * 1e3);
        Case {
            index,
            shape: node.shape,
            depth_mm: node.depth_mm,
            length_mm: node.length_mm,
            width_mm: node.width_mm,
            drop_mm,
            speed_rad_s,
            excitation_hz,
            force_n,
            noise_seed: point_seed(self.spec.seed, 2 * index + 1),
            reported_speed_rad_s,
            nut_position_m,
            tones,
        }
    }

    fn node(case: &Case) -> DefectNode {
        DefectNode {
            shape: case.shape,
            depth_mm: case.depth_mm,
            length_mm: case.length_mm,
            width_mm: case.width_mm,
        }
    }

    /// Simulate and diagnose case `index` with `matcher` (a clone of this evaluation's).
    ///
    /// # Errors
    /// [`EvalError::Simulation`], [`EvalError::Match`].
    pub fn run_case(&self, matcher: &mut Matcher, index: usize) -> Result<CaseResult, EvalError> {
        let case = self.case(index);
        let node = Self::node(&case);
        let mut problem =
            self.grid
                .problem(&node, case.speed_rad_s, case.excitation_hz, case.force_n);
        problem.machine.screw.nut_start_m = case.nut_position_m;
        let mut sim = self.grid.simulation_spec();
        let window = sim.duration_s;
        sim.duration_s = window * self.spec.windows as f64;
        if let Some(fs) = self.spec.record_rate_hz {
            sim.sample_rate_hz = fs;
        }
        let quantity = self.grid.spec.simulation.quantity;
        let fail = |message: String| EvalError::Simulation { index, message };
        let traj = simulate(&problem, &sim).map_err(|e| fail(e.to_string()))?;
        let mut record = traj
            .record(&problem, quantity)
            .ok_or_else(|| fail(format!("no {quantity:?} in the simulation")))?;
        let clean_rms = {
            let n = record.samples.len().max(1) as f64;
            let m = record.samples.iter().sum::<f64>() / n;
            (record
                .samples
                .iter()
                .map(|x| (x - m) * (x - m))
                .sum::<f64>()
                / n)
                .sqrt()
        };
        crate::noise::add_coloured_noise(
            &mut record.samples,
            self.spec.snr_db,
            case.noise_seed,
            self.spec.noise,
        );
        let fs = record.meta.sample_rate_hz;
        for &[f, level, phase] in &case.tones {
            let w = 2.0 * std::f64::consts::PI * f / fs;
            let a = level * clean_rms * std::f64::consts::SQRT_2;
            for (i, x) in record.samples.iter_mut().enumerate() {
                *x += a * (w * i as f64 + phase).sin();
            }
        }
        let (excitation_hz, force_n) = if self.spec.unknown_excitation {
            (f64::NAN, f64::NAN)
        } else {
            (case.excitation_hz, case.force_n)
        };
        let mut speed_rad_s = case.reported_speed_rad_s;
        let mut estimated_speed_rad_s = f64::NAN;
        if self.spec.tacholess {
            let exc = excitation_hz.is_finite().then_some(excitation_hz);
            match matcher.estimate_speed(&record.samples, record.meta.sample_rate_hz, exc) {
                Ok(e) => {
                    estimated_speed_rad_s = e.speed_rad_s;
                    speed_rad_s = e.matched_speed_rad_s;
                }
                Err(e) => {
                    return Ok(CaseResult {
                        case,
                        defect: false,
                        shape: DefectShape::None.name(),
                        length_mm: [0.0; 3],
                        depth_mm: [0.0; 3],
                        saturated: false,
                        no_match: true,
                        match_quality: 0.0,
                        bpfo_hz: f64::NAN,
                        slip_percent: f64::NAN,
                        excitation_hz: f64::NAN,
                        masked_orders: Vec::new(),
                        warnings: vec![format!("speed not estimated: {e}")],
                        estimated_speed_rad_s,
                        speed_refused: true,
                        length_undetermined: false,
                    })
                }
            }
        }
        let op = OperatingPoint {
            speed_rad_s,
            excitation_hz,
            force_n,
            quantity,
        };
        let n = matcher.window_samples_at(record.meta.sample_rate_hz);
        if record.samples.len() < n * self.spec.windows {
            return Err(fail(format!(
                "{} samples simulated, {} windows of {n} expected",
                record.samples.len(),
                self.spec.windows
            )));
        }
        let windows: Vec<_> = (0..self.spec.windows)
            .map(|k| {
                let mut w = record.clone();
                w.samples = record.samples[k * n..(k + 1) * n].to_vec();
                w.meta.start_time_s += (k * n) as f64 / record.meta.sample_rate_hz;
                w
            })
            .collect();
        let est: Estimate = matcher
            .estimate_records_at(&windows, &op)
            .map_err(|source| EvalError::Match { index, source })?;
        Ok(CaseResult {
            case,
            defect: est.defect,
            shape: est.shape,
            length_mm: [
                est.length_mm.estimate,
                est.length_mm.low,
                est.length_mm.high,
            ],
            depth_mm: [est.depth_mm.estimate, est.depth_mm.low, est.depth_mm.high],
            saturated: est.depth_mm.saturated,
            no_match: est.no_match,
            match_quality: est.match_quality,
            bpfo_hz: est.lines.as_ref().map_or(f64::NAN, |l| l.bpfo_hz),
            slip_percent: est.lines.as_ref().map_or(f64::NAN, |l| l.slip_percent),
            excitation_hz: est
                .lines
                .as_ref()
                .and_then(|l| l.excitation_hz)
                .unwrap_or(f64::NAN),
            masked_orders: est
                .lines
                .as_ref()
                .map(|l| l.masked_orders.clone())
                .unwrap_or_default(),
            warnings: est
                .lines
                .as_ref()
                .map(|l| l.warnings.clone())
                .unwrap_or_default(),
            estimated_speed_rad_s,
            speed_refused: false,
            length_undetermined: est.statistic.is_some_and(|s| s.band_only),
        })
    }

    /// Run every case (in parallel on the current rayon pool; the result does not depend
    /// on the thread count) and score them.
    ///
    /// # Errors
    /// The first failing case's.
    pub fn run(&self) -> Result<EvalReport, EvalError> {
        let total = self.spec.cases + self.spec.healthy;
        let results: Result<Vec<CaseResult>, EvalError> = (0..total)
            .into_par_iter()
            .map_init(|| self.matcher.clone(), |m, i| self.run_case(m, i))
            .collect();
        Ok(self.score(results?))
    }

    /// Score a set of results.
    pub fn score(&self, cases: Vec<CaseResult>) -> EvalReport {
        let spec = self.spec.clone();
        let healthy: Vec<&CaseResult> = cases
            .iter()
            .filter(|c| c.case.shape == DefectShape::None)
            .collect();
        let defects: Vec<&CaseResult> = cases
            .iter()
            .filter(|c| c.case.shape != DefectShape::None)
            .collect();
        let rate = |v: &[&CaseResult]| {
            if v.is_empty() {
                f64::NAN
            } else {
                v.iter().filter(|c| c.defect).count() as f64 / v.len() as f64
            }
        };
        let big: Vec<&CaseResult> = defects
            .iter()
            .copied()
            .filter(|c| c.case.drop_mm >= spec.min_drop_mm)
            .collect();
        let detected: Vec<&CaseResult> = defects.iter().copied().filter(|c| c.defect).collect();
        let sized: Vec<&CaseResult> = detected
            .iter()
            .copied()
            .filter(|c| !c.length_undetermined)
            .collect();
        let share = |v: &[&CaseResult], f: &dyn Fn(&CaseResult) -> bool| {
            if v.is_empty() {
                f64::NAN
            } else {
                v.iter().filter(|c| f(c)).count() as f64 / v.len() as f64
            }
        };
        let unsat: Vec<&CaseResult> = detected
            .iter()
            .copied()
            .filter(|c| c.case.depth_mm < SATURATION_DEPTH_MM)
            .collect();
        let mut shapes: Vec<&'static str> = Vec::new();
        for d in &self.grid.defects {
            if d.shape != DefectShape::None && !shapes.contains(&d.shape.name()) {
                shapes.push(d.shape.name());
            }
        }
        let mut confusion = vec![vec![0usize; shapes.len()]; shapes.len()];
        for c in &detected {
            if let (Some(t), Some(e)) = (
                shapes.iter().position(|s| *s == c.case.shape.name()),
                shapes.iter().position(|s| *s == c.shape),
            ) {
                confusion[t][e] += 1;
            }
        }
        let false_alarms = healthy.iter().filter(|c| c.defect).count();
        let inside = |x: f64, iv: [f64; 3]| x >= iv[1] - 1e-12 && x <= iv[2] + 1e-12;
        EvalReport {
            detection_rate: rate(&big),
            detection_cases: big.len(),
            detection_rate_all: rate(&defects),
            false_alarm_rate: rate(&healthy),
            false_alarm_upper95: super::stream::wilson(false_alarms as u64, healthy.len() as u64)
                [1],
            length_error_mm: ErrorStats::of(
                sized
                    .iter()
                    .map(|c| (c.length_mm[0] - c.case.length_mm).abs())
                    .collect(),
            ),
            length_coverage: share(&sized, &|c| inside(c.case.length_mm, c.length_mm)),
            length_undetermined: detected.len() - sized.len(),
            depth_error_mm: ErrorStats::of(
                unsat
                    .iter()
                    .map(|c| (c.depth_mm[0] - c.case.depth_mm).abs())
                    .collect(),
            ),
            depth_coverage: share(&detected, &|c| {
                inside(c.case.depth_mm, c.depth_mm)
                    || (c.saturated && c.case.depth_mm >= c.depth_mm[1])
            }),
            saturated_share: share(&detected, &|c| c.saturated),
            shape_accuracy: share(&detected, &|c| c.shape == c.case.shape.name()),
            shape_accuracy_unsaturated: share(&unsat, &|c| c.shape == c.case.shape.name()),
            shape_confusion: confusion,
            shapes,
            no_match_rate: share(&cases.iter().collect::<Vec<_>>(), &|c| c.no_match),
            warned_rate: share(&cases.iter().collect::<Vec<_>>(), &|c| {
                !c.warnings.is_empty()
            }),
            confident_wrong: cases
                .iter()
                .filter(|c| c.defect && !c.no_match && c.warnings.is_empty())
                .filter(|c| {
                    c.case.shape == DefectShape::None || !inside(c.case.length_mm, c.length_mm)
                })
                .count(),
            speed_refused: [
                healthy.iter().filter(|c| c.speed_refused).count(),
                big.iter().filter(|c| c.speed_refused).count(),
                defects.iter().filter(|c| c.speed_refused).count(),
            ],
            speed_error_pct: ErrorStats::of(
                cases
                    .iter()
                    .filter(|c| c.estimated_speed_rad_s.is_finite())
                    .map(|c| 100.0 * (c.estimated_speed_rad_s / c.case.speed_rad_s - 1.0).abs())
                    .collect(),
            ),
            cases,
            spec,
        }
    }
}
