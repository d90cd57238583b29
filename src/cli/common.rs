//! Flags shared by the commands that build and simulate a model.

use std::path::PathBuf;

use anyhow::{bail, Context};

use feeddiag::defect::{Defect, Race, Row, Shape};
use feeddiag::machine::Machine;
use feeddiag::model::{OperatingPoint, Problem};
use feeddiag::simulate::{Quantity, SimulationSpec};
use feeddiag::solve::Method;

/// The machine and where it stands.
#[derive(Debug, Clone, clap::Args)]
pub struct MachineArgs {
    /// Machine description (TOML); default: the paper's machine
    /// (signatures/liu2023/machine.toml).
    #[arg(long, value_name = "FILE")]
    pub machine: Option<PathBuf>,
    /// Add the worktable's mass to the nut (the paper's experiment).
    #[arg(long)]
    pub worktable: bool,
    /// Nut distance from the bearing at t = 0, m (X0); default from the machine.
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    pub nut_position: Option<f64>,
}

impl MachineArgs {
    /// Load (or default) the machine and apply the flags.
    ///
    /// # Errors
    /// A missing or invalid machine file, or a nut position outside the screw.
    pub fn machine(&self) -> anyhow::Result<Machine> {
        let mut m = match &self.machine {
            Some(p) => Machine::load(p)?,
            None => Machine::liu2023(),
        };
        if self.worktable {
            m.nut.worktable_mounted = true;
        }
        if let Some(x) = self.nut_position {
            m.screw.nut_start_m = x;
        }
        m.validate()
            .context("with the command-line flags applied (--nut-position, --worktable)")?;
        Ok(m)
    }
}

/// Motor (shaft) speed as rad/s or rpm; for recordings, the speed when the file does not
/// carry it (or to override it).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct SpeedArgs {
    /// Motor speed ω_n, rad/s [default: 16].
    #[arg(
        long,
        value_name = "RAD_S",
        conflicts_with = "rpm",
        allow_negative_numbers = true
    )]
    pub speed: Option<f64>,
    /// Motor speed, rev/min (instead of --speed).
    #[arg(long, value_name = "RPM", allow_negative_numbers = true)]
    pub rpm: Option<f64>,
}

impl SpeedArgs {
    /// The speed in rad/s; `default` when neither flag is given.
    pub fn rad_s(&self, default: f64) -> f64 {
        match (self.speed, self.rpm) {
            (Some(w), _) => w,
            (None, Some(r)) => r * 2.0 * std::f64::consts::PI / 60.0,
            (None, None) => default,
        }
    }

    /// The speed given, Hz (revolutions per second), or `None` without either flag.
    ///
    /// # Errors
    /// A speed that is not finite and positive.
    pub fn shaft_hz(&self) -> anyhow::Result<Option<f64>> {
        let (v, hz, flag) = match (self.rpm, self.speed) {
            (Some(r), _) => (r, r / 60.0, "--rpm"),
            (None, Some(w)) => (w, w / (2.0 * std::f64::consts::PI), "--speed"),
            (None, None) => return Ok(None),
        };
        if !(v.is_finite() && v > 0.0) {
            bail!("{flag} {v} (expected a finite speed > 0)");
        }
        Ok(Some(hz))
    }
}

/// A model, an operating point and a defect.
#[derive(Debug, Clone, clap::Args)]
pub struct ProblemArgs {
    /// Machine flags.
    #[command(flatten)]
    pub machine: MachineArgs,
    /// Motor speed flags.
    #[command(flatten)]
    pub speed: SpeedArgs,
    /// Excitation frequency f, Hz.
    #[arg(
        long = "freq",
        value_name = "HZ",
        default_value_t = 120.0,
        allow_negative_numbers = true
    )]
    pub freq_hz: f64,
    /// Excitation amplitude F0, N.
    #[arg(
        long = "force",
        value_name = "N",
        default_value_t = 50.0,
        allow_negative_numbers = true
    )]
    pub force_n: f64,
    /// Defect shape: none, rectangle, half-sine, triangle.
    #[arg(long, default_value = "none")]
    pub shape: String,
    /// Defect depth H_d, mm.
    #[arg(
        long,
        value_name = "MM",
        default_value_t = 1.0,
        allow_negative_numbers = true
    )]
    pub depth: f64,
    /// Defect length L, mm.
    #[arg(
        long,
        value_name = "MM",
        default_value_t = 5.0,
        allow_negative_numbers = true
    )]
    pub length: f64,
    /// Defect width B, mm.
    #[arg(
        long,
        value_name = "MM",
        default_value_t = 3.0,
        allow_negative_numbers = true
    )]
    pub width: f64,
    /// Race of the defect: outer (the paper's case) or inner.
    #[arg(long, default_value = "outer")]
    pub race: String,
    /// Row of the defect: left (the paper's) or right.
    #[arg(long, default_value = "left")]
    pub row: String,
    /// Angle of the defect's leading edge, degrees [default: half a ball pitch, π/Z].
    #[arg(long, value_name = "DEG", allow_negative_numbers = true)]
    pub defect_angle: Option<f64>,
    /// A further defect, as key=value pairs: shape=rectangle,depth=0.01,length=2,width=2,
    /// race=inner,row=left,angle=30 (degrees). Repeatable.
    #[arg(long = "defect", value_name = "SPEC")]
    pub extra_defects: Vec<String>,
}

fn parse_race(s: &str) -> anyhow::Result<Race> {
    match s {
        "outer" => Ok(Race::Outer),
        "inner" => Ok(Race::Inner),
        o => bail!("--race {o}: expected outer or inner"),
    }
}

fn parse_row(s: &str) -> anyhow::Result<Row> {
    match s {
        "left" => Ok(Row::Left),
        "right" => Ok(Row::Right),
        o => bail!("--row {o}: expected left or right"),
    }
}

/// Parse `shape=...,depth=...` into a defect.
fn parse_defect_spec(spec: &str) -> anyhow::Result<Defect> {
    let mut d = Defect::liu2023_default();
    for part in spec.split(',').filter(|p| !p.trim().is_empty()) {
        let (k, v) = part
            .split_once('=')
            .with_context(|| format!("--defect '{spec}': '{part}' is not key=value"))?;
        let num = || {
            v.trim()
                .parse::<f64>()
                .with_context(|| format!("--defect '{spec}': {k} = '{v}' is not a number"))
        };
        match k.trim() {
            "shape" => d.shape = v.trim().parse::<Shape>()?,
            "depth" => d.depth_mm = num()?,
            "length" => d.length_mm = num()?,
            "width" => d.width_mm = num()?,
            "race" => d.race = parse_race(v.trim())?,
            "row" => d.row = parse_row(v.trim())?,
            "angle" => d.start_angle_rad = Some(num()?.to_radians()),
            other => bail!(
                "--defect '{spec}': unknown key '{other}' (expected shape, depth, length, width, race, row, angle)"
            ),
        }
    }
    Ok(d)
}

impl ProblemArgs {
    /// The defects the flags describe.
    ///
    /// # Errors
    /// An unknown shape, race or row, or a malformed `--defect`.
    pub fn defects(&self) -> anyhow::Result<Vec<Defect>> {
        let mut v = Vec::new();
        if self.shape != "none" {
            let shape: Shape = self.shape.parse().context("--shape")?;
            v.push(Defect {
                shape,
                depth_mm: self.depth,
                length_mm: self.length,
                width_mm: self.width,
                race: parse_race(&self.race)?,
                row: parse_row(&self.row)?,
                start_angle_rad: self.defect_angle.map(f64::to_radians),
            });
        }
        for s in &self.extra_defects {
            v.push(parse_defect_spec(s)?);
        }
        Ok(v)
    }

    /// The problem the flags describe.
    ///
    /// # Errors
    /// As [`MachineArgs::machine`] and [`ProblemArgs::defects`].
    pub fn problem(&self) -> anyhow::Result<Problem> {
        let problem = Problem {
            machine: self.machine.machine()?,
            defects: self.defects()?,
            operating: OperatingPoint {
                motor_speed_rad_s: self.speed.rad_s(16.0),
                excitation_hz: self.freq_hz,
                force_n: self.force_n,
                ..OperatingPoint::default()
            },
        };
        problem.validate_operating()?;
        Ok(problem)
    }
}

/// The time window, rate and solver.
#[derive(Debug, Clone, clap::Args)]
pub struct SolverArgs {
    /// Length of the output window, s.
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub duration: f64,
    /// Time simulated from t = 0 before the output window opens, s.
    #[arg(long, value_name = "S", default_value_t = 0.5)]
    pub settle: f64,
    /// Output sample rate, Hz.
    #[arg(long = "fs", value_name = "HZ", default_value_t = 10_000.0)]
    pub fs_hz: f64,
    /// Integrator: dopri5 (adaptive, default), etd4 (exponential, adaptive) or rk4 (the paper's
    /// fixed step).
    #[arg(long, default_value = "dopri5")]
    pub method: String,
    /// Relative tolerance of the adaptive integrator.
    #[arg(long, default_value_t = 1e-6)]
    pub rtol: f64,
    /// Step of the RK4 integrator, s.
    #[arg(long, value_name = "S", default_value_t = 1e-5)]
    pub step: f64,
    /// Do not restart the adaptive integrator at the defect's edges.
    #[arg(long)]
    pub no_breakpoints: bool,
    /// Split RK4's fixed steps at the defect's edges (off: the paper's plain RK4).
    #[arg(long)]
    pub rk4_breakpoints: bool,
    /// Output quantity of the nut for records and features: displacement, velocity,
    /// acceleration.
    #[arg(long, default_value = "displacement")]
    pub output: String,
}

impl SolverArgs {
    /// The quantity named by `--output`.
    ///
    /// # Errors
    /// An unknown name.
    pub fn quantity(&self) -> anyhow::Result<Quantity> {
        self.output
            .parse::<Quantity>()
            .map_err(|e| anyhow::anyhow!("--output: {e}"))
    }

    /// The simulation spec.
    ///
    /// # Errors
    /// An unknown method or output quantity.
    pub fn spec(&self) -> anyhow::Result<SimulationSpec> {
        let method = match self.method.as_str() {
            "dopri5" => Method::Dopri5 {
                rtol: self.rtol,
                breakpoints: !self.no_breakpoints,
            },
            "rk4" => Method::Rk4 {
                step_s: self.step,
                breakpoints: !self.no_breakpoints && self.rk4_breakpoints,
            },
            "etd4" => Method::Etd4 {
                rtol: self.rtol,
                breakpoints: !self.no_breakpoints,
            },
            o => bail!("--method {o}: expected dopri5, etd4 or rk4"),
        };
        Ok(SimulationSpec {
            settle_s: self.settle,
            duration_s: self.duration,
            sample_rate_hz: self.fs_hz,
            method,
            acceleration: self.quantity()? == Quantity::Acceleration,
            initial_state: None,
        })
    }
}

/// Print `value` as one pretty JSON document on stdout.
///
/// # Errors
/// Only on a closed stdout.
pub fn print_json<T: serde::Serialize>(value: &T) -> anyhow::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    serde_json::to_writer_pretty(&mut out, value)?;
    writeln!(out)?;
    out.flush()?;
    Ok(())
}
