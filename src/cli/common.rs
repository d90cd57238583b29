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
    /// Motor (shaft) speed ω_n, rad/s. The model's commands (simulate, sweep, machine)
    /// default to 16 rad/s; for a recording, the file's own speed (a given speed that
    /// differs from it is warned about).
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
    /// Excitation frequency f, Hz [default: 120] (not for `sweep`, which sweeps it:
    /// --from, --to).
    #[arg(long = "freq", value_name = "HZ", allow_negative_numbers = true)]
    pub freq_hz: Option<f64>,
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
    /// Defect depth H_d, mm [default: 1] (with --shape).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub depth: Option<f64>,
    /// Defect length L, mm [default: 5] (with --shape).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub length: Option<f64>,
    /// Defect width B, mm [default: 3] (with --shape).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub width: Option<f64>,
    /// Race of the defect: outer (the paper's case) or inner [default: outer] (with
    /// --shape).
    #[arg(long)]
    pub race: Option<String>,
    /// Row of the defect: left (the paper's) or right [default: left] (with --shape).
    #[arg(long)]
    pub row: Option<String>,
    /// Angle of the defect's leading edge, degrees, -360 to 360 [default: half a ball
    /// pitch, π/Z] (with --shape).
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

/// A defect angle in degrees, within one turn either way, as radians.
fn angle(flag: &str, deg: f64) -> anyhow::Result<f64> {
    if !(deg.is_finite() && deg.abs() <= 360.0) {
        bail!("{flag} {deg}: expected an angle in [-360, 360] degrees");
    }
    Ok(deg.to_radians())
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
            "angle" => d.start_angle_rad = Some(angle(&format!("--defect '{spec}': angle"), num()?)?),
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
                depth_mm: self.depth.unwrap_or(1.0),
                length_mm: self.length.unwrap_or(5.0),
                width_mm: self.width.unwrap_or(3.0),
                race: parse_race(self.race.as_deref().unwrap_or("outer"))?,
                row: parse_row(self.row.as_deref().unwrap_or("left"))?,
                start_angle_rad: self
                    .defect_angle
                    .map(|a| angle("--defect-angle", a))
                    .transpose()?,
            });
        } else {
            // The defect flags describe the --shape defect: without one they would be
            // silently ignored.
            let given: Vec<String> = [
                self.depth.map(|x| format!("--depth {x}")),
                self.length.map(|x| format!("--length {x}")),
                self.width.map(|x| format!("--width {x}")),
                self.race.as_ref().map(|x| format!("--race {x}")),
                self.row.as_ref().map(|x| format!("--row {x}")),
                self.defect_angle.map(|x| format!("--defect-angle {x}")),
            ]
            .into_iter()
            .flatten()
            .collect();
            if !given.is_empty() {
                bail!(
                    "{}: no defect to apply {} to (give --shape rectangle, half-sine or triangle; \
                     --defect adds further defects)",
                    given.join(", "),
                    if given.len() == 1 { "it" } else { "them" }
                );
            }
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
                excitation_hz: self.freq_hz.unwrap_or(120.0),
                force_n: self.force_n,
                ..OperatingPoint::default()
            },
        };
        problem.validate_operating()?;
        Ok(problem)
    }
}

/// Most worker threads a command starts (`--threads`): each reserves a stack, and the
/// work is CPU-bound.
pub const MAX_THREADS: usize = 1024;

/// The time window, rate and solver.
#[derive(Debug, Clone, clap::Args)]
pub struct SolverArgs {
    /// Length of the output window, s.
    #[arg(
        long,
        value_name = "S",
        default_value_t = 1.0,
        allow_negative_numbers = true
    )]
    pub duration: f64,
    /// Time simulated from t = 0 before the output window opens, s.
    #[arg(
        long,
        value_name = "S",
        default_value_t = 0.5,
        allow_negative_numbers = true
    )]
    pub settle: f64,
    /// Output sample rate, Hz.
    #[arg(
        long = "fs",
        value_name = "HZ",
        default_value_t = 10_000.0,
        allow_negative_numbers = true
    )]
    pub fs_hz: f64,
    /// Integrator: dopri5 (adaptive, default), etd4 (exponential, adaptive) or rk4 (the paper's
    /// fixed step).
    #[arg(long, default_value = "dopri5")]
    pub method: String,
    /// Relative tolerance of the adaptive integrators (dopri5, etd4) [default: 1e-6].
    #[arg(long, allow_negative_numbers = true)]
    pub rtol: Option<f64>,
    /// Step of the fixed-step integrator (rk4), s [default: 1e-5].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub step: Option<f64>,
    /// Do not restart the adaptive integrators (dopri5, etd4) at the defect's edges.
    #[arg(long)]
    pub no_breakpoints: bool,
    /// Split the fixed steps (rk4) at the defect's edges (off: the paper's plain RK4).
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
        for (flag, v, what) in [
            ("--duration", self.duration, "duration > 0 s"),
            ("--fs", self.fs_hz, "sample rate > 0 Hz"),
        ] {
            if !(v.is_finite() && v > 0.0) {
                bail!("{flag} {v}: expected a finite {what}");
            }
        }
        if !(self.settle.is_finite() && self.settle >= 0.0) {
            bail!("--settle {}: expected a finite time >= 0 s", self.settle);
        }
        let method = match self.method.as_str() {
            "dopri5" => {
                if let Some(s) = self.step {
                    bail!("--step {s}: the step is rk4's (dopri5 chooses its own; --rtol sets its accuracy, or --method rk4)");
                }
                if self.rk4_breakpoints {
                    bail!("--rk4-breakpoints: applies to --method rk4 (dopri5 restarts at the defect's edges unless --no-breakpoints)");
                }
                Method::Dopri5 {
                    rtol: self.rtol.unwrap_or(1e-6),
                    breakpoints: !self.no_breakpoints,
                }
            }
            "rk4" => {
                if let Some(r) = self.rtol {
                    bail!("--rtol {r}: the tolerance is the adaptive integrators' (dopri5, etd4; rk4 takes a fixed --step)");
                }
                if self.no_breakpoints {
                    bail!("--no-breakpoints: applies to dopri5 and etd4 (rk4 splits its steps at the defect's edges only with --rk4-breakpoints)");
                }
                Method::Rk4 {
                    step_s: self.step.unwrap_or(1e-5),
                    breakpoints: self.rk4_breakpoints,
                }
            }
            "etd4" => {
                if let Some(s) = self.step {
                    bail!("--step {s}: the step is rk4's (etd4 chooses its own; --rtol sets its accuracy, or --method rk4)");
                }
                if self.rk4_breakpoints {
                    bail!("--rk4-breakpoints: applies to --method rk4 (etd4 restarts at the defect's edges unless --no-breakpoints)");
                }
                Method::Etd4 {
                    rtol: self.rtol.unwrap_or(1e-6),
                    breakpoints: !self.no_breakpoints,
                }
            }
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

/// The reader's warnings about the shaft speed (a speed vector that varies, a missing
/// RPM variable), as `; the file: ...` to follow a "no shaft speed" refusal.
pub fn speed_notes(warnings: &[String]) -> String {
    let about: Vec<&str> = warnings
        .iter()
        .filter(|w| w.contains("speed") || w.contains("RPM") || w.contains("rpm"))
        .map(String::as_str)
        .collect();
    if about.is_empty() {
        String::new()
    } else {
        format!("; the file: {}", about.join("; "))
    }
}
