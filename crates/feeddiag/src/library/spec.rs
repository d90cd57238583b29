//! The grid spec (TOML) and its expansion into cells and points.
//!
//! A grid is the product of its axes, in this order (the **grid order** of every library
//! file): defect shape, depth, length, width, motor speed, excitation frequency, force.
//! The shape `none` contributes one healthy node (depth, length and width 0), whatever
//! the dimension axes. A **cell** is one (defect, speed): the unit of work, of sharding
//! and of the journal; its points are its (excitation, force) pairs, and its resonances
//! come from one sweep.
//!
//! ```toml
//! machine = "machine.toml"            # relative to the grid file
//! [simulation]
//! settle_s = 0.5
//! duration_s = 1.0
//! sample_rate_hz = 10000
//! quantity = "displacement"           # or velocity, acceleration
//! rtol = 1e-6                         # relative tolerance of the integrator
//! method = "dopri5"                   # or "etd4" (exponential); default dopri5
//! [defects]
//! shapes = ["none", "rectangle", "half-sine", "triangle"]
//! depths_mm = { from = 0.001, to = 1.0, count = 7, scale = "log" }
//! lengths_mm = { from = 1, to = 10, count = 10 }
//! widths_mm = [3.0]
//! [operating]
//! speeds_rad_s = [16.0]
//! excitations_hz = [120.0]
//! forces_n = [50.0]
//! [noise]                             # optional measurement noise
//! snr_db = 30
//! seed = 1
//! [features]                          # optional; these are the defaults
//! harmonics = 3
//! keep = ["*"]                        # names, or prefixes ending in *
//! [resonances]                        # optional sweep for resonance locations
//! from_hz = 60
//! to_hz = 600
//! step_hz = 20
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::LibraryError;
use crate::defect::{Defect, Race, Row, Shape};
use crate::features::{BandChoice, FeatureConfig};
use crate::machine::Machine;
use crate::model::{FeedSystem, OperatingPoint, Problem};
use crate::signal::envelope::EnvelopeKind;
use crate::simulate::{Quantity, SimulationSpec};
use crate::solve::Method;

/// Most points a grid may have.
pub const MAX_POINTS: usize = 10_000_000;

/// Spacing of a range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scale {
    /// Equal steps.
    #[default]
    Linear,
    /// Equal ratios (both ends > 0).
    Log,
}

/// `count` values from `from` to `to` inclusive.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Range {
    /// First value.
    pub from: f64,
    /// Last value.
    pub to: f64,
    /// Number of values (>= 1; 1 gives `from`).
    pub count: usize,
    /// Spacing; default linear.
    #[serde(default)]
    pub scale: Scale,
}

/// An axis of the grid: one value, a list, or a range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Values {
    /// A single value.
    One(f64),
    /// Values as listed (in that order).
    List(Vec<f64>),
    /// A linear or logarithmic range.
    Range(Range),
}

impl Values {
    /// The values, validated finite and within `[min, max]` (`min` exclusive when
    /// `min_exclusive`); `field` names the axis in messages.
    ///
    /// # Errors
    /// [`LibraryError::Grid`] naming `field`.
    pub fn expand(
        &self,
        field: &str,
        min: f64,
        min_exclusive: bool,
        max: f64,
    ) -> Result<Vec<f64>, LibraryError> {
        let v = match self {
            Values::One(x) => vec![*x],
            Values::List(v) => v.clone(),
            Values::Range(r) => {
                if r.count == 0 {
                    return Err(LibraryError::grid(
                        format!("{field}.count"),
                        "0: expected at least 1",
                    ));
                }
                if !(r.from.is_finite() && r.to.is_finite()) {
                    return Err(LibraryError::grid(
                        field,
                        format!("from = {}, to = {}: expected finite numbers", r.from, r.to),
                    ));
                }
                if r.count > MAX_POINTS {
                    return Err(LibraryError::grid(
                        format!("{field}.count"),
                        format!("{}: expected at most {MAX_POINTS}", r.count),
                    ));
                }
                if r.scale == Scale::Log && !(r.from > 0.0 && r.to > 0.0) {
                    return Err(LibraryError::grid(
                        field,
                        format!(
                            "a log range needs from and to > 0 (got {} and {})",
                            r.from, r.to
                        ),
                    ));
                }
                let n = r.count;
                (0..n)
                    .map(|k| {
                        if k == 0 {
                            return r.from;
                        }
                        if k + 1 == n {
                            return r.to;
                        }
                        let t = k as f64 / (n - 1) as f64;
                        round_sig(match r.scale {
                            Scale::Linear => r.from + t * (r.to - r.from),
                            Scale::Log => (r.from.ln() + t * (r.to.ln() - r.from.ln())).exp(),
                        })
                    })
                    .collect()
            }
        };
        if v.is_empty() {
            return Err(LibraryError::grid(
                field,
                "empty: expected at least one value",
            ));
        }
        for (i, x) in v.iter().enumerate() {
            let low_ok = if min_exclusive { *x > min } else { *x >= min };
            if !(x.is_finite() && low_ok && *x <= max) {
                let op = if min_exclusive { ">" } else { ">=" };
                return Err(LibraryError::grid(
                    field,
                    format!("value {i} = {x}: expected a finite number {op} {min} and <= {max}"),
                ));
            }
        }
        for w in v.windows(2) {
            if w[0] == w[1] {
                return Err(LibraryError::grid(
                    field,
                    format!("{} appears twice: expected distinct values", w[0]),
                ));
            }
        }
        Ok(v)
    }
}

/// `x` rounded to 12 significant digits, so that interior range nodes read as written
/// (0.01, not 0.009999999999999995). Deterministic: decimal formatting and parsing are
/// exact operations on the bits.
fn round_sig(x: f64) -> f64 {
    format!("{x:.11e}").parse().unwrap_or(x)
}

/// A defect shape of the grid, `none` included.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DefectShape {
    /// No defect: the healthy bearing.
    None,
    /// See [`Shape::Rectangle`].
    Rectangle,
    /// See [`Shape::HalfSine`].
    HalfSine,
    /// See [`Shape::Triangle`].
    Triangle,
}

impl DefectShape {
    /// The model's shape; `None` for a healthy bearing.
    pub fn shape(self) -> Option<Shape> {
        match self {
            DefectShape::None => None,
            DefectShape::Rectangle => Some(Shape::Rectangle),
            DefectShape::HalfSine => Some(Shape::HalfSine),
            DefectShape::Triangle => Some(Shape::Triangle),
        }
    }

    /// The name used in files.
    pub fn name(self) -> &'static str {
        self.shape().map_or("none", Shape::name)
    }
}

/// `[simulation]`: the time window, rate, output and accuracy of every point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationGrid {
    /// Time simulated from rest before the window opens, s.
    pub settle_s: f64,
    /// Window length, s; the features are of the whole window.
    pub duration_s: f64,
    /// Output sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Output quantity of the nut (x of Eq 33 or its derivatives).
    #[serde(default)]
    pub quantity: Quantity,
    /// Relative tolerance of the DOPRI5 integrator (restarted at the defect edges).
    /// Default 1e-6.
    #[serde(default = "default_rtol")]
    pub rtol: f64,
    /// The integrator of every point and sweep: `dopri5` (default) or `etd4`, the
    /// exponential method (see `solve`). Left out of the header when it is the default,
    /// so that libraries built before the option existed keep their bytes.
    #[serde(default, skip_serializing_if = "Integrator::is_default")]
    pub method: Integrator,
}

fn default_rtol() -> f64 {
    1e-6
}

/// The integrator a grid names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Dormand–Prince 5(4), restarted at the defect edges.
    #[default]
    Dopri5,
    /// The exponential Runge–Kutta method in the modes of the linear part.
    Etd4,
}

impl Integrator {
    fn is_default(&self) -> bool {
        *self == Integrator::Dopri5
    }

    /// The solver method at relative tolerance `rtol`, with breakpoint restarts.
    pub fn method(self, rtol: f64) -> Method {
        match self {
            Integrator::Dopri5 => Method::Dopri5 {
                rtol,
                breakpoints: true,
            },
            Integrator::Etd4 => Method::Etd4 {
                rtol,
                breakpoints: true,
            },
        }
    }
}

/// `[defects]`: the defect axes. Every defect is on the outer race of the left row
/// (the paper's case) at the default start angle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DefectGrid {
    /// Shapes, `none` for the healthy bearing.
    pub shapes: Vec<DefectShape>,
    /// Depths H_d, mm.
    pub depths_mm: Values,
    /// Lengths L, mm.
    pub lengths_mm: Values,
    /// Widths B, mm.
    pub widths_mm: Values,
}

/// `[operating]`: the operating axes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatingGrid {
    /// Motor speeds ω_n, rad/s.
    pub speeds_rad_s: Values,
    /// Excitation frequencies f, Hz.
    pub excitations_hz: Values,
    /// Excitation amplitudes F0, N.
    pub forces_n: Values,
}

/// `[noise]`: white Gaussian measurement noise added to each point's record before its
/// features, at `snr_db`; point `i` uses the seed [`point_seed`]`(seed, i)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseSpec {
    /// Signal-to-noise ratio (variance ratio), dB.
    pub snr_db: f64,
    /// Grid seed.
    pub seed: u64,
}

/// `[features]`: the feature configuration (the machine's support bearing is the
/// monitored bearing) and which features to keep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FeatureSpec {
    /// Harmonics of each fault frequency, 1 to 10. Default 3.
    pub harmonics: u32,
    /// Relative slip tolerance of the line search. Default 0.02.
    pub slip_tolerance: f64,
    /// Demodulation band. Default the kurtogram's.
    pub band: BandChoice,
    /// Deepest kurtogram level. Default 6.
    pub kurtogram_max_level: usize,
    /// Cepstral pre-whitening. Default false.
    pub prewhiten: bool,
    /// Squared envelope (default) or magnitude.
    pub envelope: EnvelopeKind,
    /// Orders of BPFO measured in the raw spectrum, 0 to 20. Default 0.
    pub orders: u32,
    /// Orders of BPFO measured in the squared envelope of `ses_band_hz`, 0 to 20
    /// ([`crate::features::envelope_orders`]). Default 0 (not written).
    #[serde(skip_serializing_if = "is_zero")]
    pub ses_orders: u32,
    /// Demodulation band `[low, high]` of the squared-envelope orders, Hz.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ses_band_hz: Option<[f64; 2]>,
    /// A second demodulation band `[low, high]`, Hz, for detection (the magnitudes of
    /// the same orders, `sesd_bpfo_*`; [`crate::features::envelope_orders`]). Default
    /// none (not written).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ses_detect_band_hz: Option<[f64; 2]>,
    /// Measure the excitation's line (`exc_line_amp`: the matcher's level reference).
    /// Default false (not written).
    #[serde(skip_serializing_if = "is_false")]
    pub excitation_line: bool,
    /// Features kept: exact names, or prefixes ending in `*`. Default `["*"]`: all.
    pub keep: Vec<String>,
}

impl Default for FeatureSpec {
    fn default() -> Self {
        let c = FeatureConfig::default();
        FeatureSpec {
            harmonics: c.harmonics,
            slip_tolerance: c.slip_tolerance,
            band: c.band,
            kurtogram_max_level: c.kurtogram_max_level,
            prewhiten: c.prewhiten,
            envelope: c.envelope,
            orders: c.orders,
            ses_orders: 0,
            ses_band_hz: None,
            ses_detect_band_hz: None,
            excitation_line: false,
            keep: vec!["*".into()],
        }
    }
}

fn is_zero(v: &u32) -> bool {
    *v == 0
}

fn is_false(v: &bool) -> bool {
    !*v
}

impl FeatureSpec {
    /// Whether feature `name` is kept.
    pub fn keeps(&self, name: &str) -> bool {
        self.keep.iter().any(|p| match p.strip_suffix('*') {
            Some(prefix) => name.starts_with(prefix),
            None => p == name,
        })
    }
}

/// `[resonances]`: the up-sweep of each cell (healthy reference included) on which
/// resonances are located and typed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResonanceSpec {
    /// First excitation frequency, Hz.
    pub from_hz: f64,
    /// Last excitation frequency, Hz.
    pub to_hz: f64,
    /// Step, Hz.
    pub step_hz: f64,
    /// Excitation amplitude F0 of the sweep, N. Default 50.
    #[serde(default = "default_force")]
    pub force_n: f64,
    /// Shortest measurement window, s. Default 0.1.
    #[serde(default = "default_min_window")]
    pub min_window_s: f64,
    /// Successive windows agree within this fraction. Default 0.01.
    #[serde(default = "default_settle_tol")]
    pub settle_tol: f64,
    /// Windows per frequency before a point is reported unsettled. Default 8.
    #[serde(default = "default_max_windows")]
    pub max_windows: usize,
    /// Points whose linearised amplification |Q3(f)|/|Q3(0)| is below this factor are
    /// formed in closed form, not simulated ([`crate::response::LinearRule`]), where
    /// `linear_scope` says. Default none: every point simulated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub linear_below: Option<f64>,
    /// Where `linear_below` applies: `tail` (default; only after the last point at or
    /// above it, so the simulated points are those of a sweep without it, bit for bit)
    /// or `everywhere`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub linear_scope: Option<crate::response::LinearScope>,
}

fn default_force() -> f64 {
    50.0
}
fn default_min_window() -> f64 {
    0.1
}
fn default_settle_tol() -> f64 {
    0.01
}
fn default_max_windows() -> usize {
    8
}

/// A grid spec as written in its TOML file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    /// Machine file, relative to the grid file.
    pub machine: String,
    /// Window, rate, output, accuracy.
    pub simulation: SimulationGrid,
    /// Defect axes.
    pub defects: DefectGrid,
    /// Operating axes.
    pub operating: OperatingGrid,
    /// Measurement noise, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise: Option<NoiseSpec>,
    /// Feature configuration.
    #[serde(default)]
    pub features: FeatureSpec,
    /// Resonance sweep, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resonances: Option<ResonanceSpec>,
}

/// One defect node of the grid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DefectNode {
    /// Shape (`none` for healthy).
    pub shape: DefectShape,
    /// Depth H_d, mm (0 when healthy).
    pub depth_mm: f64,
    /// Length L, mm (0 when healthy).
    pub length_mm: f64,
    /// Width B, mm (0 when healthy).
    pub width_mm: f64,
}

impl DefectNode {
    /// The model's defect; `None` when healthy.
    pub fn defect(&self) -> Option<Defect> {
        self.shape.shape().map(|shape| Defect {
            shape,
            depth_mm: self.depth_mm,
            length_mm: self.length_mm,
            width_mm: self.width_mm,
            race: Race::Outer,
            row: Row::Left,
            start_angle_rad: None,
        })
    }
}

/// A grid point's position: which cell, which excitation and force.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PointIndex {
    /// Cell index (defect × speed).
    pub cell: usize,
    /// Index into the excitations.
    pub excitation: usize,
    /// Index into the forces.
    pub force: usize,
}

/// A validated grid: the spec, its machine, and its expanded axes.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// The spec as written.
    pub spec: GridSpec,
    /// The machine it names.
    pub machine: Machine,
    /// Defect nodes in grid order.
    pub defects: Vec<DefectNode>,
    /// Motor speeds, rad/s.
    pub speeds_rad_s: Vec<f64>,
    /// Excitation frequencies, Hz.
    pub excitations_hz: Vec<f64>,
    /// Forces, N.
    pub forces_n: Vec<f64>,
}

/// The noise seed of point `index` of a grid seeded `seed`: SplitMix64 of both, so it
/// depends on neither scheduling nor sharding.
pub fn point_seed(seed: u64, index: usize) -> u64 {
    fn mix(mut z: u64) -> u64 {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    // 53 bits, so that JSON readers that hold numbers as doubles (jq, JavaScript) keep it.
    mix(mix(seed) ^ index as u64) & ((1u64 << 53) - 1)
}

impl GridSpec {
    /// Parse a grid spec from TOML; `source` names it in messages.
    ///
    /// # Errors
    /// [`LibraryError::GridParse`] for bad syntax, an unknown or missing field.
    pub fn from_toml_str(text: &str, source: &str) -> Result<Self, LibraryError> {
        toml::from_str(text).map_err(|e| LibraryError::GridParse {
            path: source.to_string(),
            message: e.to_string().trim_end().to_string(),
        })
    }
}

impl Grid {
    /// Read a grid file, its machine (relative to it), and validate both.
    ///
    /// # Errors
    /// An unreadable or invalid grid or machine file, with the field named.
    pub fn load(path: &Path) -> Result<Self, LibraryError> {
        let text = crate::limits::read_to_string_bounded(
            path,
            crate::limits::MAX_SPEC_FILE_BYTES,
            "a grid spec",
        )
        .map_err(|e| LibraryError::io(path, e))?;
        let spec = GridSpec::from_toml_str(&text, &path.display().to_string())?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let machine_path: PathBuf = dir.join(&spec.machine);
        let machine = Machine::load(&machine_path)?;
        Grid::new(spec, machine)
    }

    /// Validate `spec` with `machine` and expand its axes.
    ///
    /// # Errors
    /// [`LibraryError::Grid`] naming the field, or a defect the model rejects.
    pub fn new(spec: GridSpec, machine: Machine) -> Result<Self, LibraryError> {
        machine.validate()?;
        let s = &spec.simulation;
        let check = |field: &str, v: f64, ok: bool, expected: &str| {
            if ok && v.is_finite() {
                Ok(())
            } else {
                Err(LibraryError::grid(
                    field,
                    format!("{v}: expected {expected}"),
                ))
            }
        };
        check(
            "simulation.settle_s",
            s.settle_s,
            s.settle_s >= 0.0,
            "a time >= 0 s",
        )?;
        check(
            "simulation.duration_s",
            s.duration_s,
            s.duration_s > 0.0 && s.duration_s <= 1e3,
            "a time in (0, 1000] s",
        )?;
        check(
            "simulation.sample_rate_hz",
            s.sample_rate_hz,
            s.sample_rate_hz >= 100.0 && s.sample_rate_hz <= 1e7,
            "a rate in [100, 1e7] Hz",
        )?;
        check(
            "simulation.rtol",
            s.rtol,
            s.rtol > 0.0 && s.rtol <= 1e-2,
            "a tolerance in (0, 0.01]",
        )?;
        let n = (s.duration_s * s.sample_rate_hz).round();
        if n < crate::features::extractor::MIN_SPECTRAL_LEN as f64 {
            return Err(LibraryError::grid(
                "simulation.duration_s",
                format!(
                    "{} s at {} Hz gives {n} samples: expected at least {}",
                    s.duration_s,
                    s.sample_rate_hz,
                    crate::features::extractor::MIN_SPECTRAL_LEN
                ),
            ));
        }
        if spec.defects.shapes.is_empty() {
            return Err(LibraryError::grid(
                "defects.shapes",
                "empty: expected at least one of none, rectangle, half-sine, triangle",
            ));
        }
        for (i, a) in spec.defects.shapes.iter().enumerate() {
            if spec.defects.shapes[..i].contains(a) {
                return Err(LibraryError::grid(
                    "defects.shapes",
                    format!("'{}' appears twice", a.name()),
                ));
            }
        }
        let depths = spec
            .defects
            .depths_mm
            .expand("defects.depths_mm", 0.0, true, 100.0)?;
        let lengths = spec
            .defects
            .lengths_mm
            .expand("defects.lengths_mm", 0.0, true, 1000.0)?;
        let widths = spec
            .defects
            .widths_mm
            .expand("defects.widths_mm", 0.0, true, 1000.0)?;
        let speeds =
            spec.operating
                .speeds_rad_s
                .expand("operating.speeds_rad_s", 0.0, true, 1e4)?;
        let excitations = spec.operating.excitations_hz.expand(
            "operating.excitations_hz",
            0.0,
            true,
            0.5 * s.sample_rate_hz,
        )?;
        let forces = spec
            .operating
            .forces_n
            .expand("operating.forces_n", 0.0, false, 1e6)?;
        if let Some(noise) = &spec.noise {
            check(
                "noise.snr_db",
                noise.snr_db,
                (-100.0..=300.0).contains(&noise.snr_db),
                "a ratio in [-100, 300] dB",
            )?;
        }
        let f = &spec.features;
        if !(1..=10).contains(&f.harmonics) {
            return Err(LibraryError::grid(
                "features.harmonics",
                format!("{}: expected 1 to 10", f.harmonics),
            ));
        }
        if f.orders > 20 {
            return Err(LibraryError::grid(
                "features.orders",
                format!("{}: expected 0 to 20", f.orders),
            ));
        }
        if f.ses_orders > 20 {
            return Err(LibraryError::grid(
                "features.ses_orders",
                format!("{}: expected 0 to 20", f.ses_orders),
            ));
        }
        if f.ses_orders > 0 {
            let nyquist = 0.5 * spec.simulation.sample_rate_hz;
            match f.ses_band_hz {
                None => {
                    return Err(LibraryError::grid(
                        "features.ses_band_hz",
                        "missing: ses_orders needs the demodulation band [low_hz, high_hz]",
                    ))
                }
                Some([lo, hi]) if !(lo >= 0.0 && hi > lo && hi <= nyquist) => {
                    return Err(LibraryError::grid(
                        "features.ses_band_hz",
                        format!("[{lo}, {hi}]: expected 0 <= low < high <= {nyquist} Hz (half the sample rate)"),
                    ))
                }
                _ => {}
            }
        }
        if let Some([lo, hi]) = f.ses_detect_band_hz {
            let nyquist = 0.5 * spec.simulation.sample_rate_hz;
            if f.ses_orders == 0 {
                return Err(LibraryError::grid(
                    "features.ses_detect_band_hz",
                    "needs ses_orders > 0 (the detection band measures the same orders)",
                ));
            }
            if !(lo >= 0.0 && hi > lo && hi <= nyquist) {
                return Err(LibraryError::grid(
                    "features.ses_detect_band_hz",
                    format!("[{lo}, {hi}]: expected 0 <= low < high <= {nyquist} Hz (half the sample rate)"),
                ));
            }
        }
        if f.keep.is_empty() {
            return Err(LibraryError::grid(
                "features.keep",
                "empty: expected feature names or prefixes ending in * (\"*\" keeps all)",
            ));
        }
        if let Some(r) = &spec.resonances {
            check(
                "resonances.from_hz",
                r.from_hz,
                r.from_hz > 0.0,
                "a frequency > 0 Hz",
            )?;
            check(
                "resonances.to_hz",
                r.to_hz,
                r.to_hz >= r.from_hz && r.to_hz < 0.5 * s.sample_rate_hz,
                "a frequency >= from_hz and below half the sample rate",
            )?;
            check(
                "resonances.step_hz",
                r.step_hz,
                r.step_hz > 0.0,
                "a step > 0 Hz",
            )?;
            let count = (r.to_hz - r.from_hz) / r.step_hz;
            check(
                "resonances.step_hz",
                r.step_hz,
                count <= 10_000.0,
                "a step giving at most 10000 frequencies",
            )?;
            check(
                "resonances.force_n",
                r.force_n,
                r.force_n >= 0.0,
                "a force >= 0 N",
            )?;
            check(
                "resonances.min_window_s",
                r.min_window_s,
                r.min_window_s > 0.0 && r.min_window_s <= 100.0,
                "a time in (0, 100] s",
            )?;
            check(
                "resonances.settle_tol",
                r.settle_tol,
                r.settle_tol > 0.0 && r.settle_tol < 1.0,
                "a fraction in (0, 1)",
            )?;
            if let Some(a) = r.linear_below {
                check(
                    "resonances.linear_below",
                    a,
                    a.is_finite() && a > 1.0 && a <= 1e6,
                    "an amplification factor > 1",
                )?;
            }
            if r.max_windows < 2 {
                return Err(LibraryError::grid(
                    "resonances.max_windows",
                    format!("{}: expected at least 2", r.max_windows),
                ));
            }
        }

        let mut defects = Vec::new();
        for &shape in &spec.defects.shapes {
            if shape == DefectShape::None {
                defects.push(DefectNode {
                    shape,
                    depth_mm: 0.0,
                    length_mm: 0.0,
                    width_mm: 0.0,
                });
                continue;
            }
            for &depth_mm in &depths {
                for &length_mm in &lengths {
                    for &width_mm in &widths {
                        defects.push(DefectNode {
                            shape,
                            depth_mm,
                            length_mm,
                            width_mm,
                        });
                    }
                }
            }
        }
        let total = defects
            .len()
            .checked_mul(speeds.len())
            .and_then(|c| c.checked_mul(excitations.len()))
            .and_then(|c| c.checked_mul(forces.len()));
        match total {
            Some(t) if t <= MAX_POINTS => {}
            _ => {
                return Err(LibraryError::grid(
                    "defects, operating",
                    format!("the grid has more than {MAX_POINTS} points"),
                ))
            }
        }
        let grid = Grid {
            spec,
            machine,
            defects,
            speeds_rad_s: speeds,
            excitations_hz: excitations,
            forces_n: forces,
        };
        // Every defect must be one the model accepts, and the nut must stay on the screw
        // for the whole window at every speed (and the sweep's windows do not move it:
        // every sweep point restarts the nut at X0).
        for node in &grid.defects {
            let problem = grid.problem(
                node,
                grid.speeds_rad_s[0],
                grid.excitations_hz[0],
                grid.forces_n[0],
            );
            FeedSystem::new(&problem).map_err(|e| {
                LibraryError::grid(
                    "defects",
                    format!(
                        "{} depth {} mm, length {} mm, width {} mm: {e}",
                        node.shape.name(),
                        node.depth_mm,
                        node.length_mm,
                        node.width_mm
                    ),
                )
            })?;
        }
        let end_s = grid.spec.simulation.settle_s + grid.spec.simulation.duration_s;
        for &w in &grid.speeds_rad_s {
            let problem = grid.problem(
                &grid.defects[0],
                w,
                grid.excitations_hz[0],
                grid.forces_n[0],
            );
            problem
                .validate_operating()
                .and_then(|()| problem.check_travel(end_s))
                .map_err(|e| {
                    LibraryError::grid("operating.speeds_rad_s", format!("{w} rad/s: {e}"))
                })?;
        }
        Ok(grid)
    }

    /// Number of cells (defect × speed).
    pub fn cell_count(&self) -> usize {
        self.defects.len() * self.speeds_rad_s.len()
    }

    /// Points per cell (excitation × force).
    pub fn points_per_cell(&self) -> usize {
        self.excitations_hz.len() * self.forces_n.len()
    }

    /// Number of grid points.
    pub fn point_count(&self) -> usize {
        self.cell_count() * self.points_per_cell()
    }

    /// The defect node and speed of cell `cell`.
    pub fn cell(&self, cell: usize) -> (&DefectNode, f64) {
        let ns = self.speeds_rad_s.len();
        (&self.defects[cell / ns], self.speeds_rad_s[cell % ns])
    }

    /// Where point `index` sits.
    pub fn locate(&self, index: usize) -> PointIndex {
        let per = self.points_per_cell();
        let nf = self.forces_n.len();
        let within = index % per;
        PointIndex {
            cell: index / per,
            excitation: within / nf,
            force: within % nf,
        }
    }

    /// The problem of a defect node at an operating point.
    pub fn problem(
        &self,
        node: &DefectNode,
        speed_rad_s: f64,
        excitation_hz: f64,
        force_n: f64,
    ) -> Problem {
        Problem {
            machine: self.machine.clone(),
            defects: node.defect().into_iter().collect(),
            operating: OperatingPoint {
                motor_speed_rad_s: speed_rad_s,
                excitation_hz,
                force_n,
                ..OperatingPoint::default()
            },
        }
    }

    /// The simulation spec of every point.
    pub fn simulation_spec(&self) -> SimulationSpec {
        let s = &self.spec.simulation;
        SimulationSpec {
            settle_s: s.settle_s,
            duration_s: s.duration_s,
            sample_rate_hz: s.sample_rate_hz,
            method: s.method.method(s.rtol),
            acceleration: s.quantity == Quantity::Acceleration,
            initial_state: None,
        }
    }

    /// The feature configuration of every point: the spec's settings with the machine's
    /// support bearing as the monitored bearing (shaft speed from each record).
    pub fn feature_config(&self) -> FeatureConfig {
        let f = &self.spec.features;
        FeatureConfig {
            bearing: Some(self.machine.bearing_geometry()),
            shaft_speed_hz: None,
            harmonics: f.harmonics,
            slip_tolerance: f.slip_tolerance,
            band: f.band,
            kurtogram_max_level: f.kurtogram_max_level,
            prewhiten: f.prewhiten,
            envelope: f.envelope,
            orders: f.orders,
            ses_orders: f.ses_orders,
            ses_band: f
                .ses_band_hz
                .map(|[lo, hi]| crate::signal::Band::new(lo, hi)),
            ses_detect_band: f
                .ses_detect_band_hz
                .map(|[lo, hi]| crate::signal::Band::new(lo, hi)),
            excitation_line: f.excitation_line,
            order_measure: Default::default(),
        }
    }

    /// Samples per window.
    pub fn window_samples(&self) -> usize {
        self.simulation_spec().sample_count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_and_linear_ranges() {
        let v = Values::Range(Range {
            from: 0.001,
            to: 1.0,
            count: 4,
            scale: Scale::Log,
        })
        .expand("d", 0.0, true, 10.0)
        .unwrap();
        assert_eq!(v[0], 0.001);
        assert_eq!(v[3], 1.0);
        assert_eq!(v, [0.001, 0.01, 0.1, 1.0]);
        let v = Values::Range(Range {
            from: 1.0,
            to: 10.0,
            count: 10,
            scale: Scale::Linear,
        })
        .expand("l", 0.0, true, 100.0)
        .unwrap();
        assert_eq!(v, (1..=10).map(f64::from).collect::<Vec<_>>());
    }

    #[test]
    fn errors_name_the_field() {
        let e = Values::List(vec![1.0, -2.0])
            .expand("operating.forces_n", 0.0, false, 10.0)
            .unwrap_err();
        assert!(e.to_string().contains("operating.forces_n"), "{e}");
        let e = Values::Range(Range {
            from: 0.0,
            to: 1.0,
            count: 3,
            scale: Scale::Log,
        })
        .expand("defects.depths_mm", 0.0, true, 10.0)
        .unwrap_err();
        assert!(e.to_string().contains("defects.depths_mm"), "{e}");
    }

    #[test]
    fn point_seeds_differ() {
        assert_ne!(point_seed(1, 0), point_seed(1, 1));
        assert_ne!(point_seed(1, 0), point_seed(2, 0));
        assert_eq!(point_seed(7, 5), point_seed(7, 5));
    }
}
