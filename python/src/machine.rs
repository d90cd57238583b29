//! `feeddiag.Machine` (a machine and its derived quantities, as `machine --json`) and
//! `feeddiag.simulate` (one time response of the model as a `Record`, as `simulate -o`).

use std::path::PathBuf;

use pyo3::prelude::*;

use feeddiag::defect::{Defect, Race, Row, Shape};
use feeddiag::documents::{machine_report, MOTOR_SPEED_RANGE_RAD_S};
use feeddiag::machine::Machine as EngineMachine;
use feeddiag::model::{OperatingPoint, Problem};
use feeddiag::simulate::{simulate as engine_simulate, Quantity, SimulationSpec};
use feeddiag::solve::Method;

use crate::record::Record;
use crate::{chain, detached, err, to_py};

/// A feed-system machine: the paper's (``Machine()``) or one read from a machine file
/// (``Machine.load(path)``), with its derived quantities at a motor speed.
///
/// The attributes are the keys of ``feeddiag machine --json``: ``bpfo_hz``, ``bpfi_hz``,
/// ``bsf_hz``, ``ftf_hz``, ``cage_speed_rad_s``, ``feed_speed_m_s``, ``k_bearing``,
/// ``k_nut``, ``x_b0_m``, ``x_n0_m``, ``natural_frequencies_hz``, ``damping_ratios``,
/// ``modal``, ``derived``, ``machine`` (the machine file's fields) and
/// ``motor_speed_rad_s``; :meth:`to_dict` gives them all.
#[pyclass(module = "feeddiag", name = "Machine")]
pub struct Machine {
    pub(crate) machine: EngineMachine,
    report: serde_json::Value,
}

impl Machine {
    fn with(
        mut m: EngineMachine,
        speed_rad_s: f64,
        worktable: bool,
        nut_position_m: Option<f64>,
    ) -> PyResult<Self> {
        if worktable {
            m.nut.worktable_mounted = true;
        }
        if let Some(x) = nut_position_m {
            m.screw.nut_start_m = x;
        }
        m.validate().map_err(|e| {
            err(format!(
                "{} (with the arguments applied: nut_position_m, worktable)",
                chain(&e)
            ))
        })?;
        let (lo, hi) = MOTOR_SPEED_RANGE_RAD_S;
        if !(speed_rad_s.is_finite() && (lo..=hi).contains(&speed_rad_s)) {
            return Err(err(format!(
                "speed_rad_s={speed_rad_s}: a motor speed of {speed_rad_s} rad/s (expected a speed in [{lo}, {hi}] rad/s)"
            )));
        }
        let r = machine_report(&m, speed_rad_s).map_err(|e| err(chain(&e)))?;
        let report =
            serde_json::to_value(&r).map_err(|e| crate::InternalError::new_err(e.to_string()))?;
        Ok(Machine { machine: m, report })
    }
}

#[pymethods]
impl Machine {
    /// The paper's machine (``signatures/liu2023/machine.toml``), at motor speed
    /// ``speed_rad_s``; ``worktable`` adds the worktable's mass to the nut (the paper's
    /// experiment), ``nut_position_m`` sets X0.
    #[new]
    #[pyo3(signature = (*, speed_rad_s = 16.0, worktable = false, nut_position_m = None))]
    fn new(speed_rad_s: f64, worktable: bool, nut_position_m: Option<f64>) -> PyResult<Self> {
        crate::guarded(|| {
            Machine::with(
                EngineMachine::liu2023(),
                speed_rad_s,
                worktable,
                nut_position_m,
            )
        })
    }

    /// A machine file (TOML, a unit in every field name); a misspelt or out-of-range field
    /// raises :class:`Error` naming it.
    #[staticmethod]
    #[pyo3(signature = (path, *, speed_rad_s = 16.0, worktable = false, nut_position_m = None))]
    fn load(
        py: Python<'_>,
        path: PathBuf,
        speed_rad_s: f64,
        worktable: bool,
        nut_position_m: Option<f64>,
    ) -> PyResult<Self> {
        let m = detached(py, move || {
            EngineMachine::load(&path).map_err(|e| err(chain(&e)))
        })?;
        crate::guarded(|| Machine::with(m, speed_rad_s, worktable, nut_position_m))
    }

    /// The machine's name.
    #[getter]
    fn name(&self) -> String {
        self.machine.name.clone()
    }

    /// Everything ``feeddiag machine --json`` prints, as a dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report)
    }

    /// The machine as a machine file (TOML), for :meth:`load`.
    fn to_toml(&self) -> String {
        self.machine.to_toml()
    }

    fn __getattr__<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        match self.report.get(name) {
            Some(v) => to_py(py, v),
            None => Err(pyo3::exceptions::PyAttributeError::new_err(format!(
                "'Machine' has no attribute '{name}'"
            ))),
        }
    }

    fn __dir__(&self) -> Vec<String> {
        let mut v: Vec<String> = self
            .report
            .as_object()
            .map(|o| o.keys().cloned().collect())
            .unwrap_or_default();
        v.extend(["name", "to_dict", "to_toml", "load"].map(String::from));
        v
    }

    fn __repr__(&self) -> String {
        format!(
            "Machine({:?} at {} rad/s)",
            self.machine.name, self.report["motor_speed_rad_s"]
        )
    }
}

/// The integrator `method` at `rtol`.
fn method_of(method: &str, rtol: Option<f64>) -> PyResult<Method> {
    if let Some(r) = rtol {
        if !(r.is_finite() && r > 0.0 && r < 1.0) {
            return Err(err(format!("rtol={r} (expected a tolerance in (0, 1))")));
        }
    }
    let rtol = rtol.unwrap_or(1e-6);
    match method {
        "dopri5" => Ok(Method::Dopri5 {
            rtol,
            breakpoints: true,
        }),
        "etd4" => Ok(Method::Etd4 {
            rtol,
            breakpoints: true,
        }),
        o => Err(err(format!("method='{o}': expected 'dopri5' or 'etd4'"))),
    }
}

/// One time response of the model (Eq 29) as a :class:`Record` of ``quantity`` (x of Eq
/// 33, the nut, feed removed) with the operating point and the machine in its metadata —
/// the record ``feeddiag simulate ... -o run.mcap`` writes, sample for sample.
///
/// The defaults are the command line's: a healthy bearing (``shape="none"``; a defect
/// takes ``depth_mm=1``, ``length_mm=5``, ``width_mm=3`` unless given), 16 rad/s, 120 Hz,
/// 50 N, 1 s after 0.5 s of settling at 10 kHz, displacement, DOPRI5 at rtol 1e-6,
/// no noise; ``noise_snr_db`` adds white Gaussian measurement noise seeded by ``seed``.
#[pyfunction]
#[pyo3(signature = (machine = None, *, shape = "none", depth_mm = None, length_mm = None, width_mm = None, race = "outer", row = "left", speed_rad_s = 16.0, freq_hz = 120.0, force_n = 50.0, duration_s = 1.0, settle_s = 0.5, fs_hz = 10000.0, quantity = "displacement", noise_snr_db = None, seed = None, method = "dopri5", rtol = None))]
#[allow(clippy::too_many_arguments)]
pub fn simulate(
    py: Python<'_>,
    machine: Option<PyRef<'_, Machine>>,
    shape: &str,
    depth_mm: Option<f64>,
    length_mm: Option<f64>,
    width_mm: Option<f64>,
    race: &str,
    row: &str,
    speed_rad_s: f64,
    freq_hz: f64,
    force_n: f64,
    duration_s: f64,
    settle_s: f64,
    fs_hz: f64,
    quantity: &str,
    noise_snr_db: Option<f64>,
    seed: Option<u64>,
    method: &str,
    rtol: Option<f64>,
) -> PyResult<Record> {
    let m = machine
        .map(|m| m.machine.clone())
        .unwrap_or_else(EngineMachine::liu2023);
    let race = match race {
        "outer" => Race::Outer,
        "inner" => Race::Inner,
        o => return Err(err(format!("race='{o}': expected 'outer' or 'inner'"))),
    };
    let row = match row {
        "left" => Row::Left,
        "right" => Row::Right,
        o => return Err(err(format!("row='{o}': expected 'left' or 'right'"))),
    };
    let mut defects = Vec::new();
    if shape != "none" {
        let shape: Shape = shape
            .parse()
            .map_err(|e| err(format!("shape: {}", chain(&e))))?;
        defects.push(Defect {
            shape,
            depth_mm: depth_mm.unwrap_or(1.0),
            length_mm: length_mm.unwrap_or(5.0),
            width_mm: width_mm.unwrap_or(3.0),
            race,
            row,
            start_angle_rad: None,
        });
    } else {
        let given: Vec<String> = [
            depth_mm.map(|x| format!("depth_mm={x}")),
            length_mm.map(|x| format!("length_mm={x}")),
            width_mm.map(|x| format!("width_mm={x}")),
        ]
        .into_iter()
        .flatten()
        .collect();
        if !given.is_empty() {
            return Err(err(format!(
                "{}: no defect to apply {} to (give shape='rectangle', 'half-sine' or 'triangle')",
                given.join(", "),
                if given.len() == 1 { "it" } else { "them" }
            )));
        }
    }
    let quantity: Quantity = quantity
        .parse()
        .map_err(|e: String| err(format!("quantity: {e}")))?;
    for (name, v, what) in [
        ("duration_s", duration_s, "duration > 0 s"),
        ("fs_hz", fs_hz, "sample rate > 0 Hz"),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(err(format!("{name}={v}: expected a finite {what}")));
        }
    }
    if !(settle_s.is_finite() && settle_s >= 0.0) {
        return Err(err(format!(
            "settle_s={settle_s}: expected a finite time >= 0 s"
        )));
    }
    if let Some(snr) = noise_snr_db {
        if !snr.is_finite() || !(-40.0..=200.0).contains(&snr) {
            return Err(err(format!(
                "noise_snr_db={snr}: expected a ratio in [-40, 200] dB"
            )));
        }
    }
    if let (Some(seed), None) = (seed, noise_snr_db) {
        return Err(err(format!(
            "seed={seed}: seeds the measurement noise, but there is none (give noise_snr_db)"
        )));
    }
    let seed = seed.unwrap_or(0);
    let problem = Problem {
        machine: m,
        defects,
        operating: OperatingPoint {
            motor_speed_rad_s: speed_rad_s,
            excitation_hz: freq_hz,
            force_n,
            ..OperatingPoint::default()
        },
    };
    problem.validate_operating().map_err(|e| err(chain(&e)))?;
    let spec = SimulationSpec {
        settle_s,
        duration_s,
        sample_rate_hz: fs_hz,
        method: method_of(method, rtol)?,
        acceleration: quantity == Quantity::Acceleration,
        initial_state: None,
    };
    let rec = detached(py, move || {
        let traj = engine_simulate(&problem, &spec).map_err(|e| match e {
            feeddiag::simulate::SimulationError::TooLarge(o) => err(format!(
                "duration_s={duration_s} at fs_hz={fs_hz}: {}",
                chain(&o)
            )),
            other => err(chain(&other)),
        })?;
        let mut rec = traj
            .record(&problem, quantity)
            .ok_or_else(|| crate::InternalError::new_err("the output quantity was not computed"))?;
        if let Some(snr) = noise_snr_db {
            feeddiag::noise::add_noise(&mut rec.samples, snr, seed);
        }
        Ok(rec)
    })?;
    Ok(Record::from_engine(py, rec))
}
