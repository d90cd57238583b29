//! One time response of the feed-system model: problem + solver options → [`Trajectory`].
//!
//! The integration runs from t = 0 (rest in the preloaded equilibrium, or a given state)
//! through a settling time, then samples the output window at a fixed rate.

use serde::{Deserialize, Serialize};

use crate::model::{FeedSystem, Problem, ProblemError};
use crate::record::{Excitation, Record, RecordMeta, Units};
use crate::solve::{integrate, Method, Sampling, SolveError, SolverOptions, SolverStats};

/// Which signal of the nut a record carries (all feed-removed: the response x of Eq 33
/// and its derivatives).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// x = q3 (Eq 33), m.
    #[default]
    Displacement,
    /// ẋ, m/s.
    Velocity,
    /// ẍ, m/s².
    Acceleration,
}

impl Quantity {
    /// The quantity's name as the command line and the files spell it.
    pub fn name(self) -> &'static str {
        match self {
            Quantity::Displacement => "displacement",
            Quantity::Velocity => "velocity",
            Quantity::Acceleration => "acceleration",
        }
    }

    /// Units of the quantity.
    pub fn units(self) -> Units {
        match self {
            Quantity::Displacement => Units::Metre,
            Quantity::Velocity => Units::MetrePerSecond,
            Quantity::Acceleration => Units::MetrePerSecondSquared,
        }
    }
}

impl std::fmt::Display for Quantity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Quantity {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "displacement" => Ok(Quantity::Displacement),
            "velocity" => Ok(Quantity::Velocity),
            "acceleration" => Ok(Quantity::Acceleration),
            o => Err(format!(
                "unknown quantity '{o}' (expected displacement, velocity or acceleration)"
            )),
        }
    }
}

/// Position scale for the absolute tolerance, m: the preload deflections are µm.
pub const POSITION_SCALE_M: f64 = 1e-6;
/// Velocity scale for the absolute tolerance, m/s.
pub const VELOCITY_SCALE_M_S: f64 = 1e-3;

/// What to simulate and how.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimulationSpec {
    /// Time simulated before the output window opens, s.
    pub settle_s: f64,
    /// Length of the output window, s.
    pub duration_s: f64,
    /// Output sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Integrator.
    pub method: Method,
    /// Also compute the nut's acceleration at every sample.
    pub acceleration: bool,
    /// Start state [q1, q2, q3, q̇1, q̇2, q̇3] (m, m/s); `None` is rest in the preloaded
    /// equilibrium.
    pub initial_state: Option<[f64; 6]>,
}

impl Default for SimulationSpec {
    /// 1 s at 10 kHz after 0.5 s of settling, DOPRI5 at rtol 1e-6 with breakpoints.
    fn default() -> Self {
        SimulationSpec {
            settle_s: 0.5,
            duration_s: 1.0,
            sample_rate_hz: 10_000.0,
            method: Method::default(),
            acceleration: false,
            initial_state: None,
        }
    }
}

impl SimulationSpec {
    /// Number of output samples: round(duration·fs).
    pub fn sample_count(&self) -> usize {
        (self.duration_s * self.sample_rate_hz).round() as usize
    }

    /// Absolute tolerances scaled to the relative one: rtol·(1 µm) on positions,
    /// rtol·(1 mm/s) on velocities.
    pub fn atol(&self) -> [f64; 6] {
        let rtol = match self.method {
            Method::Dopri5 { rtol, .. } | Method::Etd4 { rtol, .. } => rtol,
            Method::Rk4 { .. } | Method::Etd4Fixed { .. } => 1e-6,
        };
        let p = rtol * POSITION_SCALE_M;
        let v = rtol * VELOCITY_SCALE_M_S;
        [p, p, p, v, v, v]
    }
}

/// The sampled response.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trajectory {
    /// Time of the first sample, s.
    pub start_s: f64,
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
    /// q1, q2, q3 at each sample, m (q3 is x of Eq 33).
    pub positions: [Vec<f64>; 3],
    /// q̇1, q̇2, q̇3 at each sample, m/s.
    pub velocities: [Vec<f64>; 3],
    /// q̈3 at each sample, m/s², when requested.
    pub nut_acceleration: Option<Vec<f64>>,
    /// State at the end of the integration.
    pub final_state: [f64; 6],
    /// Time at the end of the integration, s.
    pub final_time_s: f64,
    /// Solver statistics.
    pub stats: SolverStats,
}

/// A simulation that could not run or finish.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimulationError {
    /// The problem is invalid.
    #[error(transparent)]
    Problem(#[from] ProblemError),
    /// The solver failed.
    #[error("solver: {0}")]
    Solve(#[from] SolveError),
    /// A window or rate out of range.
    #[error("{field} = {value}: expected {expected}")]
    OutOfRange {
        /// Which quantity.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
}

impl Trajectory {
    /// The response x of Eq 33 (= q3), m.
    pub fn x(&self) -> &[f64] {
        &self.positions[2]
    }

    /// The samples of `quantity`; `None` for acceleration when it was not computed.
    pub fn signal(&self, quantity: Quantity) -> Option<&[f64]> {
        match quantity {
            Quantity::Displacement => Some(&self.positions[2]),
            Quantity::Velocity => Some(&self.velocities[2]),
            Quantity::Acceleration => self.nut_acceleration.as_deref(),
        }
    }

    /// A [`Record`] of `quantity` with the problem's operating point as metadata.
    pub fn record(&self, problem: &Problem, quantity: Quantity) -> Option<Record> {
        let samples = self.signal(quantity)?.to_vec();
        let op = &problem.operating;
        let mut meta = RecordMeta::new(self.sample_rate_hz, "x");
        meta.units = quantity.units();
        meta.shaft_speed_hz = Some(op.motor_speed_rad_s / (2.0 * std::f64::consts::PI));
        meta.excitation = Some(Excitation {
            frequency_hz: op.excitation_hz,
            force_n: op.force_n,
        });
        meta.source = "simulation".into();
        meta.start_time_s = self.start_s;
        let a = &mut meta.attributes;
        a.insert("machine".into(), problem.machine.name.clone());
        a.insert(
            "sensor".into(),
            format!("model: {quantity:?} of x = q3 (Eq 33), the nut, feed removed").to_lowercase(),
        );
        a.insert("motor_speed_rad_s".into(), op.motor_speed_rad_s.to_string());
        a.insert(
            "nut_start_m".into(),
            problem.machine.screw.nut_start_m.to_string(),
        );
        a.insert(
            "worktable_mounted".into(),
            problem.machine.nut.worktable_mounted.to_string(),
        );
        a.insert(
            "defects".into(),
            serde_json::to_string(&problem.defects).unwrap_or_default(),
        );
        Some(Record::new(samples, meta))
    }
}

/// Simulate `problem` as `spec` says.
///
/// # Errors
/// [`SimulationError`] for an invalid problem, window or rate, a nut that would leave the
/// screw, or a solver failure.
pub fn simulate(problem: &Problem, spec: &SimulationSpec) -> Result<Trajectory, SimulationError> {
    let sys = FeedSystem::new(problem)?;
    simulate_system(problem, &sys, spec)
}

/// Simulate with an already built system (for callers that run many windows of one
/// problem).
///
/// # Errors
/// As [`simulate`].
pub fn simulate_system(
    problem: &Problem,
    sys: &FeedSystem,
    spec: &SimulationSpec,
) -> Result<Trajectory, SimulationError> {
    check(
        "settle time (s)",
        spec.settle_s,
        0.0,
        1e5,
        "a time in [0, 1e5] s",
    )?;
    check(
        "duration (s)",
        spec.duration_s,
        0.0,
        1e5,
        "a time in (0, 1e5] s",
    )?;
    check(
        "sample rate (Hz)",
        spec.sample_rate_hz,
        1.0,
        1e8,
        "a rate in [1, 1e8] Hz",
    )?;
    let count = spec.sample_count();
    if count == 0 {
        return Err(SimulationError::OutOfRange {
            field: "duration (s)",
            value: spec.duration_s,
            expected: "at least one sample period",
        });
    }
    let sampling = Sampling {
        start_s: spec.settle_s,
        rate_hz: spec.sample_rate_hz,
        count,
    };
    problem.check_travel(sampling.end_s())?;
    let y0 = spec.initial_state.unwrap_or([0.0; 6]);
    if let Some(v) = y0.iter().find(|v| !v.is_finite()) {
        return Err(SimulationError::OutOfRange {
            field: "initial state",
            value: *v,
            expected: "finite values",
        });
    }
    let opts = SolverOptions::new(spec.method, spec.atol());
    let mut pos = [vec![0.0; count], vec![0.0; count], vec![0.0; count]];
    let mut vel = [vec![0.0; count], vec![0.0; count], vec![0.0; count]];
    let mut acc = if spec.acceleration {
        Some(vec![0.0; count])
    } else {
        None
    };
    let sol = integrate(sys, 0.0, y0, &sampling, &opts, |k, t, y| {
        for i in 0..3 {
            pos[i][k] = y[i];
            vel[i][k] = y[i + 3];
        }
        if let Some(a) = acc.as_mut() {
            a[k] = sys.accelerations(t, y)[2];
        }
    })?;
    Ok(Trajectory {
        start_s: spec.settle_s,
        sample_rate_hz: spec.sample_rate_hz,
        positions: pos,
        velocities: vel,
        nut_acceleration: acc,
        final_state: sol.y,
        final_time_s: sol.t_s,
        stats: sol.stats,
    })
}

fn check(
    field: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    expected: &'static str,
) -> Result<(), SimulationError> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(SimulationError::OutOfRange {
            field,
            value,
            expected,
        })
    }
}
