//! The problem: a machine, its defects, and an operating point — plain data that knows
//! the physics and nothing about stepping.

use serde::{Deserialize, Serialize};

use crate::defect::Defect;
use crate::machine::Machine;

/// How the machine is driven.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatingPoint {
    /// Motor (screw) speed ω_n, rad/s (the paper's default 16). The feed speed is
    /// V = ω_n·P/(2π) (MODEL.md item 1).
    pub motor_speed_rad_s: f64,
    /// Excitation frequency f of F(t) = F0·sin(2πft) on the nut, Hz.
    pub excitation_hz: f64,
    /// Excitation amplitude F0, N.
    pub force_n: f64,
    /// Phase φ of the excitation F0·sin(2πft + φ), rad (0 in the paper). A stepped sweep
    /// sets it so that the force is continuous from one frequency to the next.
    #[serde(default)]
    pub excitation_phase_rad: f64,
    /// Time at which the nut is at X0, s (0 in the paper): X(t) = X0 + V·(t − t_X0). A
    /// sweep restarts the nut at X0 at each point while time runs on.
    #[serde(default)]
    pub nut_start_time_s: f64,
}

impl Default for OperatingPoint {
    /// The paper's default: ω_n = 16 rad/s, F0 = 50 N at 120 Hz.
    fn default() -> Self {
        OperatingPoint {
            motor_speed_rad_s: 16.0,
            excitation_hz: 120.0,
            force_n: 50.0,
            excitation_phase_rad: 0.0,
            nut_start_time_s: 0.0,
        }
    }
}

/// A machine, its defects (none, one or several) and an operating point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Problem {
    /// The machine.
    pub machine: Machine,
    /// Localized defects of the support bearing; empty for a healthy bearing.
    pub defects: Vec<Defect>,
    /// Operating point.
    pub operating: OperatingPoint,
}

/// A problem that cannot be simulated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProblemError {
    /// The machine is invalid.
    #[error(transparent)]
    Machine(#[from] crate::machine::MachineError),
    /// A defect is invalid.
    #[error("defect {index}: {source}")]
    Defect {
        /// Index of the defect (0-based).
        index: usize,
        /// What is wrong with it.
        #[source]
        source: crate::defect::DefectError,
    },
    /// An operating quantity out of range.
    #[error("{field} = {value}: expected {expected}")]
    OutOfRange {
        /// Which quantity, with its unit.
        field: &'static str,
        /// The value given.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
    /// The nut would run off the screw during the requested time.
    #[error(
        "the nut starts {start_m} m from the bearing and feeds at {feed_m_s} m/s: it reaches the \
         screw's end ({length_m} m) after {limit_s:.3} s, before the requested {requested_s} s \
         (lower the speed, the duration or the start position)"
    )]
    NutPastEnd {
        /// X0, m.
        start_m: f64,
        /// Feed speed, m/s.
        feed_m_s: f64,
        /// Screw length, m.
        length_m: f64,
        /// Time at which the nut reaches the end, s.
        limit_s: f64,
        /// Time requested, s.
        requested_s: f64,
    },
    /// Too many balls inside defects at the same time for the right-hand side's fixed
    /// scratch.
    #[error("the defects span up to {balls} balls at once (at most {max} are supported)")]
    TooManyBallsInDefects {
        /// Balls that may be inside defects at once.
        balls: usize,
        /// The limit.
        max: usize,
    },
}

impl Problem {
    /// The paper's machine and operating point with `defects`.
    pub fn liu2023(defects: Vec<Defect>) -> Self {
        Problem {
            machine: Machine::liu2023(),
            defects,
            operating: OperatingPoint::default(),
        }
    }

    /// Check the operating point against its ranges.
    ///
    /// # Errors
    /// [`ProblemError::OutOfRange`] naming the quantity.
    pub fn validate_operating(&self) -> Result<(), ProblemError> {
        let op = &self.operating;
        if !(op.motor_speed_rad_s.is_finite() && (0.0..=2000.0).contains(&op.motor_speed_rad_s)) {
            return Err(ProblemError::OutOfRange {
                field: "motor speed (rad/s)",
                value: op.motor_speed_rad_s,
                expected: "a speed in [0, 2000] rad/s",
            });
        }
        if !(op.excitation_hz.is_finite() && (0.0..=1e5).contains(&op.excitation_hz)) {
            return Err(ProblemError::OutOfRange {
                field: "excitation frequency (Hz)",
                value: op.excitation_hz,
                expected: "a frequency in [0, 100000] Hz",
            });
        }
        if !(op.force_n.is_finite() && op.force_n.abs() <= 1e6) {
            return Err(ProblemError::OutOfRange {
                field: "excitation force F0 (N)",
                value: op.force_n,
                expected: "a force of at most 1e6 N in magnitude",
            });
        }
        for (field, v) in [
            ("excitation phase (rad)", op.excitation_phase_rad),
            ("nut start time (s)", op.nut_start_time_s),
        ] {
            if !v.is_finite() {
                return Err(ProblemError::OutOfRange {
                    field,
                    value: v,
                    expected: "a finite value",
                });
            }
        }
        Ok(())
    }

    /// Check that the nut stays on the screw from its start to `end_s`.
    ///
    /// # Errors
    /// [`ProblemError::NutPastEnd`].
    pub fn check_travel(&self, end_s: f64) -> Result<(), ProblemError> {
        let v = self
            .machine
            .feed_speed_m_s(self.operating.motor_speed_rad_s);
        let s = &self.machine.screw;
        let travel_s = end_s - self.operating.nut_start_time_s;
        let reach = s.nut_start_m + v * travel_s;
        if reach > s.length_m {
            return Err(ProblemError::NutPastEnd {
                start_m: s.nut_start_m,
                feed_m_s: v,
                length_m: s.length_m,
                limit_s: (s.length_m - s.nut_start_m) / v,
                requested_s: travel_s,
            });
        }
        Ok(())
    }
}
