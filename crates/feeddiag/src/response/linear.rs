//! The steady-state response of Eq 29 linearised about the preloaded equilibrium (the
//! mass, damping and tangent stiffness matrices of [`Derived::matrices`]) to the
//! excitation F(t) = F0·sin(2πft + φ) on the nut: Q = (K − ω²M + iωC)⁻¹·(0, 0, F0), and
//! q(t) = Im(Q·e^{i(ωt + φ)}). K_s of Eq 26 follows the nut, so Q is formed at the nut's
//! position at every sample (the nut moves a few millimetres over a window, slowly
//! against the excitation: the response is quasi-stationary in it).
//!
//! Far from the linearised natural frequencies the model responds nearly linearly (the
//! contact deformation stays a small fraction of the preload's, and a defect adds its
//! small quasi-static pulse train), so an amplitude–frequency curve's far points can be
//! formed in closed form ([`super::sweep::sweep_with`]); how close that is to the
//! simulated point is measured, not assumed (`cargo run --release --example
//! sweep_study -- linear`).

use nalgebra::{Complex, Matrix3, Vector3};

use crate::machine::{Derived, Machine, MachineError};

type C64 = Complex<f64>;

/// The linearised system of one machine.
#[derive(Debug, Clone)]
pub struct Linearised {
    derived: Derived,
    machine: Machine,
}

impl Linearised {
    /// The linearisation of `machine`.
    ///
    /// # Errors
    /// A machine whose derived quantities cannot be formed.
    pub fn new(machine: &Machine) -> Result<Self, MachineError> {
        Ok(Linearised {
            derived: Derived::new(machine)?,
            machine: machine.clone(),
        })
    }

    /// The complex amplitudes Q of (q1, q2, q3) per newton of F0 at angular frequency
    /// `omega` (rad/s) with the nut at `x_m`; `None` where K − ω²M + iωC is singular.
    pub fn receptance(&self, x_m: f64, omega: f64) -> Option<[C64; 3]> {
        let (m, c, k) = self.derived.matrices(&self.machine, x_m);
        let a: Matrix3<C64> = Matrix3::from_fn(|i, j| {
            C64::new(k[(i, j)] - omega * omega * m[(i, j)], omega * c[(i, j)])
        });
        let rhs = Vector3::new(C64::new(0.0, 0.0), C64::new(0.0, 0.0), C64::new(1.0, 0.0));
        let q = a.lu().solve(&rhs)?;
        Some([q[0], q[1], q[2]])
    }

    /// |Q3(f)| / |Q3(0)| with the nut at `x_m`: how much the nut's linear response at
    /// `f_hz` exceeds the static one (1 far below the first mode, large at a mode).
    pub fn amplification(&self, x_m: f64, f_hz: f64) -> Option<f64> {
        let w = 2.0 * std::f64::consts::PI * f_hz;
        let q = self.receptance(x_m, w)?[2].norm();
        let q0 = self.receptance(x_m, 0.0)?[2].norm();
        (q0 > 0.0 && q.is_finite()).then_some(q / q0)
    }

    /// The state (q1, q2, q3, q̇1, q̇2, q̇3) at time `t` of the steady response to
    /// F0·sin(ωt + φ), with the nut at `x_m`.
    pub fn state(&self, x_m: f64, omega: f64, f0: f64, phase: f64, t: f64) -> Option<[f64; 6]> {
        let q = self.receptance(x_m, omega)?;
        let e = C64::from_polar(f0, omega * t + phase);
        let mut y = [0.0; 6];
        for i in 0..3 {
            let z = q[i] * e;
            y[i] = z.im;
            y[i + 3] = (C64::new(0.0, omega) * z).im;
        }
        Some(y)
    }

    /// q3 (the nut's x of Eq 33 about the equilibrium) of the steady response to
    /// F0·sin(ωt + φ) at the times `t`, the nut at `x_of(t)`.
    pub fn nut_response(
        &self,
        omega: f64,
        f0: f64,
        phase: f64,
        times: impl Iterator<Item = f64>,
        x_of: impl Fn(f64) -> f64,
    ) -> Option<Vec<f64>> {
        times
            .map(|t| {
                let q = self.receptance(x_of(t), omega)?[2];
                Some((q * C64::from_polar(f0, omega * t + phase)).im)
            })
            .collect()
    }
}
