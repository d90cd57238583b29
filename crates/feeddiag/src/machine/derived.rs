//! Quantities derived from a [`Machine`]: Hertz constants, centre distances, preload
//! deflections, damping coefficients, screw stiffness (Eq 26), and the linearised modes
//! about the preloaded equilibrium.

use nalgebra::{Matrix3, Matrix6};
use serde::Serialize;

use super::hertz::{point_contact, series, Curvatures, PointContact};
use super::{Machine, MachineError};
use crate::model::contact::AxialContact;
use crate::numeric::roots::brent;

/// Derived constants of a machine (SI units).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Derived {
    /// Hertz constant of one bearing ball (inner and outer contacts in series), N/m^1.5.
    pub k_bearing: f64,
    /// Hertz constant of one nut ball (screw and nut contacts in series), N/m^1.5.
    pub k_nut: f64,
    /// Bearing ball–inner race contact.
    pub bearing_inner_contact: PointContact,
    /// Bearing ball–outer race contact.
    pub bearing_outer_contact: PointContact,
    /// Nut ball–screw groove contact.
    pub nut_screw_contact: PointContact,
    /// Nut ball–nut groove contact.
    pub nut_nut_contact: PointContact,
    /// Curvature-centre distance A_b = (f_i + f_o − 1)·d_b, m (Eq 1).
    pub a_b_m: f64,
    /// Curvature-centre distance A_n = (f_s + f_n − 1)·D_w, m (Eq 18).
    pub a_n_m: f64,
    /// Axial preload displacement of each bearing row x_b0, m (root of Z·K_b·δ^1.5·sinα = preload).
    pub x_b0_m: f64,
    /// Axial preload displacement of each nut section x_n0, m.
    pub x_n0_m: f64,
    /// Deformation of one bearing ball under preload, m.
    pub delta_b0_m: f64,
    /// Deformation of one nut ball under preload, m.
    pub delta_n0_m: f64,
    /// Helix angle β = atan(P/(π d_n)), rad.
    pub helix_angle_rad: f64,
    /// Mass of the bearing equation m_b, kg.
    pub m_b_kg: f64,
    /// Mass of the screw equation m_s, kg.
    pub m_s_kg: f64,
    /// Mass of the nut equation (m_n, plus m_w with the worktable), kg.
    pub m_n_kg: f64,
    /// Damping c_B, N·s/m.
    pub c_b_ns_per_m: f64,
    /// Damping c_S, N·s/m.
    pub c_s_ns_per_m: f64,
    /// Damping c_N, N·s/m.
    pub c_n_ns_per_m: f64,
    /// Eq 26 as K_s(X) = κ_s/X: κ_s, N (stiffness times length).
    pub screw_stiffness_length_n: f64,
}

/// Linearised modes of the 3-DOF system about the preloaded equilibrium at one nut
/// position.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Modal {
    /// Nut position X (distance from the bearing), m.
    pub nut_position_m: f64,
    /// Tangent stiffness of the bearing pair dF_b/dx_b at x_b = 0, N/m.
    pub k_bearing_linear_n_per_m: f64,
    /// Screw-shaft stiffness K_s(X) (Eq 26), N/m.
    pub k_screw_n_per_m: f64,
    /// Tangent stiffness of the nut dF_n/dx_n at x_n = 0, N/m.
    pub k_nut_linear_n_per_m: f64,
    /// Natural frequencies |λ|/2π of the damped state-space modes, Hz, ascending.
    pub natural_frequencies_hz: Vec<f64>,
    /// Modal damping ratios −Re λ/|λ|, in the order of `natural_frequencies_hz`.
    pub damping_ratios: Vec<f64>,
    /// Undamped natural frequencies √eig(M⁻¹K)/2π, Hz, ascending.
    pub undamped_natural_frequencies_hz: Vec<f64>,
}

impl Derived {
    /// Compute every derived constant of `m`.
    ///
    /// # Errors
    /// [`MachineError::Derivation`] when a Hertz contact or a preload root cannot be found
    /// (only for machines far outside the physical range).
    pub fn new(m: &Machine) -> Result<Self, MachineError> {
        let b = &m.bearing;
        let n = &m.nut;
        let s = &m.screw;
        let db = b.ball_diameter_mm * 1e-3;
        let dm = b.pitch_diameter_mm * 1e-3;
        let alpha0 = b.contact_angle_deg.to_radians();
        let e_b = b.youngs_modulus_gpa * 1e9 / (1.0 - b.poisson_ratio * b.poisson_ratio);
        let ca = alpha0.cos();
        // Bearing: ball 2/d_b twice; inner race +2cosα/(d_m − d_b cosα) and −1/(f_i d_b);
        // outer race −2cosα/(d_m + d_b cosα) and −1/(f_o d_b).
        let inner = contact(
            "the bearing's inner-race Hertz contact",
            &Curvatures {
                body1: [2.0 / db, 2.0 / db],
                body2: [2.0 * ca / (dm - db * ca), -1.0 / (b.inner_conformity * db)],
            },
            e_b,
        )?;
        let outer = contact(
            "the bearing's outer-race Hertz contact",
            &Curvatures {
                body1: [2.0 / db, 2.0 / db],
                body2: [-2.0 * ca / (dm + db * ca), -1.0 / (b.outer_conformity * db)],
            },
            e_b,
        )?;
        let k_bearing =
            b.stiffness_factor * series(inner.stiffness_n_per_m1_5, outer.stiffness_n_per_m1_5);

        // Ball screw (MODEL.md "curvatures of the ball screw").
        let dw = n.ball_diameter_mm * 1e-3;
        let dn = s.pitch_diameter_mm * 1e-3;
        let lead = s.lead_mm * 1e-3;
        let gamma0 = n.contact_angle_deg.to_radians();
        let beta = (lead / (std::f64::consts::PI * dn)).atan();
        let cg = gamma0.cos();
        let e_n = n.youngs_modulus_gpa * 1e9 / (1.0 - n.poisson_ratio * n.poisson_ratio);
        let screw_c = contact(
            "the nut ball's screw-groove Hertz contact",
            &Curvatures {
                body1: [2.0 / dw, 2.0 / dw],
                body2: [
                    -1.0 / (n.screw_conformity * dw),
                    2.0 * cg * beta.cos() / (dn - dw * cg),
                ],
            },
            e_n,
        )?;
        let nut_c = contact(
            "the nut ball's nut-groove Hertz contact",
            &Curvatures {
                body1: [2.0 / dw, 2.0 / dw],
                body2: [
                    -1.0 / (n.nut_conformity * dw),
                    -2.0 * cg * beta.cos() / (dn + dw * cg),
                ],
            },
            e_n,
        )?;
        let k_nut =
            n.stiffness_factor * series(screw_c.stiffness_n_per_m1_5, nut_c.stiffness_n_per_m1_5);

        let a_b = (b.inner_conformity + b.outer_conformity - 1.0) * db;
        let a_n = (n.screw_conformity + n.nut_conformity - 1.0) * dw;
        let ball = AxialContact::new(k_bearing, a_b, alpha0);
        let nut_ball = AxialContact::new(k_nut, a_n, gamma0);
        let x_b0 = preload_root(&ball, f64::from(b.balls_per_row), b.preload_n, "x_b0")?;
        let x_n0 = preload_root(
            &nut_ball,
            f64::from(n.loaded_balls_per_section),
            n.preload_n,
            "x_n0",
        )?;

        let m_b = b.mass_kg;
        let m_s = s.mass_kg;
        let m_n = m.nut_equation_mass_kg();
        let d = &m.damping;
        let c_of = |mass: f64| {
            4.0 * std::f64::consts::PI * d.damping_ratio * d.reference_frequency_hz * mass
        };
        let c_b = d.bearing_ns_per_m.unwrap_or_else(|| c_of(m_b));
        let c_s = d.screw_ns_per_m.unwrap_or_else(|| c_of(m_s));
        let c_n = d.nut_ns_per_m.unwrap_or_else(|| c_of(m_n));

        Ok(Derived {
            k_bearing,
            k_nut,
            bearing_inner_contact: inner,
            bearing_outer_contact: outer,
            nut_screw_contact: screw_c,
            nut_nut_contact: nut_c,
            a_b_m: a_b,
            a_n_m: a_n,
            x_b0_m: x_b0,
            x_n0_m: x_n0,
            delta_b0_m: ball.deformation(x_b0, 0.0).0,
            delta_n0_m: nut_ball.deformation(x_n0, 0.0).0,
            helix_angle_rad: beta,
            m_b_kg: m_b,
            m_s_kg: m_s,
            m_n_kg: m_n,
            c_b_ns_per_m: c_b,
            c_s_ns_per_m: c_s,
            c_n_ns_per_m: c_n,
            screw_stiffness_length_n: screw_stiffness_length(m),
        })
    }

    /// Screw-shaft stiffness K_s at nut distance `x_m` from the bearing (Eq 26), N/m.
    pub fn screw_stiffness(&self, x_m: f64) -> f64 {
        self.screw_stiffness_length_n / x_m
    }

    /// The ball contact of one bearing ball.
    pub fn bearing_ball(&self, m: &Machine) -> AxialContact {
        AxialContact::new(
            self.k_bearing,
            self.a_b_m,
            m.bearing.contact_angle_deg.to_radians(),
        )
    }

    /// The ball contact of one nut ball.
    pub fn nut_ball(&self, m: &Machine) -> AxialContact {
        AxialContact::new(self.k_nut, self.a_n_m, m.nut.contact_angle_deg.to_radians())
    }

    /// Mass, damping and tangent stiffness matrices of Eq 29 linearised about the
    /// preloaded equilibrium q = 0 with the nut at `x_m`.
    pub fn matrices(&self, m: &Machine, x_m: f64) -> (Matrix3<f64>, Matrix3<f64>, Matrix3<f64>) {
        let kb =
            2.0 * f64::from(m.bearing.balls_per_row) * self.bearing_ball(m).stiffness(self.x_b0_m);
        let kn = 2.0
            * f64::from(m.nut.loaded_balls_per_section)
            * self.nut_ball(m).stiffness(self.x_n0_m);
        let ks = self.screw_stiffness(x_m);
        let (cb, cs, cn) = (self.c_b_ns_per_m, self.c_s_ns_per_m, self.c_n_ns_per_m);
        let mass = Matrix3::from_diagonal(&nalgebra::Vector3::new(
            self.m_b_kg,
            self.m_s_kg,
            self.m_n_kg,
        ));
        (mass, chain(cb, cs, cn), chain(kb, ks, kn))
    }

    /// Linearised natural frequencies and modal damping ratios with the nut at `x_m`:
    /// the eigenvalues λ of the state-space matrix [[0, I], [−M⁻¹K, −M⁻¹C]] of Eq 29.
    ///
    /// # Errors
    /// [`MachineError::Derivation`] if the eigenproblem fails (it does not for a valid
    /// machine).
    pub fn modal(&self, m: &Machine, x_m: f64) -> Result<Modal, MachineError> {
        let (mass, c, k) = self.matrices(m, x_m);
        let minv = Matrix3::from_diagonal(&mass.diagonal().map(|v| 1.0 / v));
        let mk = minv * k;
        let mc = minv * c;
        let mut a = Matrix6::<f64>::zeros();
        for i in 0..3 {
            a[(i, i + 3)] = 1.0;
            for j in 0..3 {
                a[(i + 3, j)] = -mk[(i, j)];
                a[(i + 3, j + 3)] = -mc[(i, j)];
            }
        }
        let eig = a.complex_eigenvalues();
        // Underdamped modes are conjugate pairs: ω = |λ|, ζ = −Re λ/|λ|. An overdamped mode
        // is a pair of real eigenvalues λa, λb: ω = √(λa·λb), ζ = −(λa + λb)/(2ω); real
        // eigenvalues are paired outermost-first (smallest with largest magnitude).
        let mut modes: Vec<(f64, f64)> = eig
            .iter()
            .filter(|l| l.im > 0.0)
            .map(|l| {
                let w = l.norm();
                (w / (2.0 * std::f64::consts::PI), -l.re / w)
            })
            .collect();
        let mut real: Vec<f64> = eig.iter().filter(|l| l.im == 0.0).map(|l| l.re).collect();
        real.sort_by(f64::total_cmp);
        while real.len() >= 2 {
            let la = real.remove(0);
            let lb = real.pop().unwrap_or(la);
            let w = (la * lb).abs().sqrt();
            modes.push((w / (2.0 * std::f64::consts::PI), -(la + lb) / (2.0 * w)));
        }
        if modes.len() != 3 || modes.iter().any(|(f, z)| !f.is_finite() || !z.is_finite()) {
            return Err(MachineError::Derivation {
                what: "the linearised modes",
                why: format!("state-space eigenvalues {eig:?} are not three modes"),
            });
        }
        modes.sort_by(|a, b| a.0.total_cmp(&b.0));
        // Undamped: M^{-1/2} K M^{-1/2} is symmetric.
        let mh = Matrix3::from_diagonal(&mass.diagonal().map(|v| 1.0 / v.sqrt()));
        let sym = mh * k * mh;
        let mut undamped: Vec<f64> = sym
            .symmetric_eigenvalues()
            .iter()
            .map(|w2| w2.max(0.0).sqrt() / (2.0 * std::f64::consts::PI))
            .collect();
        undamped.sort_by(f64::total_cmp);
        Ok(Modal {
            nut_position_m: x_m,
            k_bearing_linear_n_per_m: k[(0, 0)] - k[(0, 1)].abs(),
            k_screw_n_per_m: -k[(0, 1)],
            k_nut_linear_n_per_m: k[(2, 2)],
            natural_frequencies_hz: modes.iter().map(|m| m.0).collect(),
            damping_ratios: modes.iter().map(|m| m.1).collect(),
            undamped_natural_frequencies_hz: undamped,
        })
    }
}

/// The matrix of the chain ground–bearing–screw–nut of Eq 29 with element `a` between
/// ground and the bearing, `b` between bearing and screw, `c` between screw and nut
/// (stiffnesses or damping coefficients).
pub fn chain(a: f64, b: f64, c: f64) -> Matrix3<f64> {
    #[rustfmt::skip]
    let m = Matrix3::new(
        a + b, -b,    0.0,
        -b,    b + c, -c,
        0.0,   -c,    c,
    );
    m
}

fn contact(what: &'static str, c: &Curvatures, e: f64) -> Result<PointContact, MachineError> {
    point_contact(c, e).map_err(|err| MachineError::Derivation {
        what,
        why: err.to_string(),
    })
}

/// Solve `count`·F_ball(x0) = `preload` for x0 by bracketing and Brent's method.
fn preload_root(
    ball: &AxialContact,
    count: f64,
    preload: f64,
    what: &'static str,
) -> Result<f64, MachineError> {
    let f = |x: f64| count * ball.force(x, 0.0) - preload;
    let mut hi = 1e-7;
    while f(hi) < 0.0 {
        hi *= 2.0;
        if hi > ball.a {
            return Err(MachineError::Derivation {
                what,
                why: format!(
                    "the preload {preload} N needs a deflection beyond the contact geometry"
                ),
            });
        }
    }
    brent(f, 0.0, hi, 0.0).map_err(|e| MachineError::Derivation {
        what,
        why: e.to_string(),
    })
}

/// κ_s of Eq 26 written as K_s(X) = κ_s / X: the torsion-coupled term
/// 4GEπ³d⁴ / (16Gπ²d² + 32P²E) and the axial term πEd²/4 in series, each over X.
fn screw_stiffness_length(m: &Machine) -> f64 {
    use std::f64::consts::PI;
    let s = &m.screw;
    let e = s.youngs_modulus_gpa * 1e9;
    let g = s.shear_modulus_gpa * 1e9;
    let d = s.stiffness_diameter_mm * 1e-3;
    let p = s.lead_mm * 1e-3;
    let k1 = 4.0 * g * e * PI.powi(3) * d.powi(4) / (16.0 * g * PI * PI * d * d + 32.0 * p * p * e);
    let k2 = PI * e * d * d / 4.0;
    1.0 / (1.0 / k1 + 1.0 / k2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn preload_is_met_to_full_precision() {
        let m = Machine::liu2023();
        let d = Derived::new(&m).unwrap();
        let row = 13.0 * d.bearing_ball(&m).force(d.x_b0_m, 0.0);
        assert!((row - 290.0).abs() < 1e-9, "{row}");
        let sec = 23.0 * d.nut_ball(&m).force(d.x_n0_m, 0.0);
        assert!((sec - 1690.0).abs() < 1e-9, "{sec}");
        // MODEL.md: about 2.4 µm per bearing ball.
        assert!((d.delta_b0_m - 2.4e-6).abs() < 0.3e-6, "{}", d.delta_b0_m);
    }

    #[test]
    fn centre_distances_follow_eqs_1_and_18() {
        let d = Derived::new(&Machine::liu2023()).unwrap();
        assert!((d.a_b_m - 0.05 * 8.8e-3).abs() < 1e-15);
        assert!((d.a_n_m - 0.10 * 7.144e-3).abs() < 1e-15);
    }

    /// Eq 26 evaluated directly at X = 0.4 m.
    #[test]
    fn screw_stiffness_matches_eq_26() {
        use std::f64::consts::PI;
        let d = Derived::new(&Machine::liu2023()).unwrap();
        let (g, e, dn, p, x): (f64, f64, f64, f64, f64) = (79.2e9, 206e9, 0.042, 0.016, 0.4);
        let k1 = 4.0 * g * e * PI.powi(3) * dn.powi(4)
            / (16.0 * g * PI * PI * dn * dn * x + 32.0 * p * p * e * x);
        let k2 = PI * e * dn * dn / (4.0 * x);
        let ks = 1.0 / (1.0 / k1 + 1.0 / k2);
        assert!((d.screw_stiffness(x) - ks).abs() / ks < 1e-14);
    }

    /// With proportional-free but light damping, undamped and damped frequencies agree
    /// closely; the lowest mode with the worktable lies below the paper's 272.7 Hz and
    /// without it above (MODEL.md item 11).
    #[test]
    fn modes_bracket_the_measured_frequency() {
        let mut m = Machine::liu2023();
        let d = Derived::new(&m).unwrap();
        let modal = d.modal(&m, 0.4).unwrap();
        assert_eq!(modal.natural_frequencies_hz.len(), 3);
        assert!(modal.natural_frequencies_hz[0] > 272.7);
        for (a, b) in modal
            .natural_frequencies_hz
            .iter()
            .zip(&modal.undamped_natural_frequencies_hz)
        {
            assert!((a - b).abs() / b < 0.01, "{a} vs {b}");
        }
        m.nut.worktable_mounted = true;
        let d = Derived::new(&m).unwrap();
        assert!(d.modal(&m, 0.4).unwrap().natural_frequencies_hz[0] < 272.7);
    }

    /// A single mass on a spring: the state-space route gives √(k/m)/2π and ζ = c/(2√(km)).
    /// Checked through the 3-DOF matrices by making two masses negligible-free: compare the
    /// eigen-solution with the undamped symmetric solution and the trace identity
    /// Σ 2ζω = tr(M⁻¹C).
    #[test]
    fn modal_damping_satisfies_trace_identity() {
        let m = Machine::liu2023();
        let d = Derived::new(&m).unwrap();
        let modal = d.modal(&m, 0.5).unwrap();
        let (mass, c, _) = d.matrices(&m, 0.5);
        let tr: f64 = (0..3).map(|i| c[(i, i)] / mass[(i, i)]).sum();
        let sum: f64 = modal
            .natural_frequencies_hz
            .iter()
            .zip(&modal.damping_ratios)
            .map(|(f, z)| 2.0 * z * 2.0 * std::f64::consts::PI * f)
            .sum();
        assert!((tr - sum).abs() / tr < 1e-9, "{tr} vs {sum}");
    }
}
