//! Hertz point contact: the load–deflection constant K of Q = K·δ^1.5 from the principal
//! curvatures of two bodies (Harris, *Rolling Bearing Analysis*, ch. 6), with the complete
//! elliptic integrals solved exactly rather than by a curve fit (MODEL.md, "Hertz constants").

use serde::Serialize;

use crate::numeric::elliptic::complete_k_e;
use crate::numeric::roots::brent;

/// Principal curvatures of the two bodies in contact, 1/m (convex positive, concave
/// negative). Plane 1 and plane 2 are the two principal planes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Curvatures {
    /// Body I (the ball): ρ_I1, ρ_I2.
    pub body1: [f64; 2],
    /// Body II (the raceway or groove): ρ_II1, ρ_II2.
    pub body2: [f64; 2],
}

/// One Hertz point contact, fully resolved.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PointContact {
    /// Curvature sum Σρ, 1/m.
    pub curvature_sum_per_m: f64,
    /// Curvature difference F(ρ), dimensionless.
    pub curvature_difference: f64,
    /// Ellipticity κ = a/b of the contact ellipse.
    pub ellipticity: f64,
    /// Complete elliptic integral of the first kind at e² = 1 − 1/κ².
    pub elliptic_k: f64,
    /// Complete elliptic integral of the second kind at e² = 1 − 1/κ².
    pub elliptic_e: f64,
    /// Dimensionless deflection δ*.
    pub delta_star: f64,
    /// Load–deflection constant K, N/m^1.5.
    pub stiffness_n_per_m1_5: f64,
}

/// The Hertz contact could not be resolved from the curvatures given.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HertzError {
    /// Σρ ≤ 0: the bodies do not form a convex contact.
    #[error("curvature sum {sum} 1/m is not positive: the bodies do not touch in a point contact")]
    NonPositiveCurvatureSum {
        /// Σρ.
        sum: f64,
    },
    /// F(ρ) outside [0, 1).
    #[error(
        "curvature difference F(ρ) = {value} is outside [0, 1): the conformity is not physical"
    )]
    CurvatureDifference {
        /// F(ρ).
        value: f64,
    },
}

/// F(ρ) = [(κ²+1)E(e) − 2K(e)] / [(κ²−1)E(e)], with e² = 1 − 1/κ².
fn curvature_difference_of(kappa: f64) -> f64 {
    let m = 1.0 - 1.0 / (kappa * kappa);
    let (k, e) = complete_k_e(m);
    ((kappa * kappa + 1.0) * e - 2.0 * k) / ((kappa * kappa - 1.0) * e)
}

/// Resolve one point contact: Σρ and F(ρ), κ from F(ρ) by Brent's method, then
/// δ* = (2K/π)·(π/(2κ²E))^{1/3} and K = (2^{1.5}·E′/3)·Σρ^{−1/2}·δ*^{−3/2}.
///
/// `e_prime` is E′ = E/(1 − ν²) for two bodies of the same material, Pa.
///
/// # Errors
/// [`HertzError`] when the curvatures do not describe a point contact.
pub fn point_contact(c: &Curvatures, e_prime: f64) -> Result<PointContact, HertzError> {
    let sum = c.body1[0] + c.body1[1] + c.body2[0] + c.body2[1];
    if sum.is_nan() || sum <= 0.0 {
        return Err(HertzError::NonPositiveCurvatureSum { sum });
    }
    let f = ((c.body1[0] - c.body1[1]) + (c.body2[0] - c.body2[1])).abs() / sum;
    if !(0.0..1.0).contains(&f) {
        return Err(HertzError::CurvatureDifference { value: f });
    }
    let kappa = if f < 1e-12 {
        1.0
    } else {
        // F(κ) rises monotonically from 0 at κ = 1 towards 1; bracket generously.
        let mut hi = 2.0;
        while curvature_difference_of(hi) < f && hi < 1e6 {
            hi *= 2.0;
        }
        brent(|k| curvature_difference_of(k) - f, 1.0 + 1e-9, hi, 1e-15)
            .map_err(|_| HertzError::CurvatureDifference { value: f })?
    };
    let (ek, ee) = complete_k_e(1.0 - 1.0 / (kappa * kappa));
    let delta_star = (2.0 * ek / std::f64::consts::PI)
        * (std::f64::consts::PI / (2.0 * kappa * kappa * ee)).cbrt();
    let stiffness = (2f64.powf(1.5) * e_prime / 3.0) / sum.sqrt() / delta_star.powf(1.5);
    Ok(PointContact {
        curvature_sum_per_m: sum,
        curvature_difference: f,
        ellipticity: kappa,
        elliptic_k: ek,
        elliptic_e: ee,
        delta_star,
        stiffness_n_per_m1_5: stiffness,
    })
}

/// Two contacts of one ball in series carry the same load: δ = δ₁ + δ₂ gives
/// K = (K₁^{−2/3} + K₂^{−2/3})^{−3/2}.
pub fn series(k1: f64, k2: f64) -> f64 {
    (k1.powf(-2.0 / 3.0) + k2.powf(-2.0 / 3.0)).powf(-1.5)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two equal spheres: κ = 1, δ* = 1, and K follows the classical sphere–sphere
    /// formula Q = (4/3)·E*·√R_eff·δ^{1.5}, with E* = E′/2 and R_eff = R/2.
    #[test]
    fn equal_spheres_match_classical_hertz() {
        let r = 0.005;
        let c = Curvatures {
            body1: [1.0 / r, 1.0 / r],
            body2: [1.0 / r, 1.0 / r],
        };
        let e_prime = 206e9 / (1.0 - 0.09);
        let pc = point_contact(&c, e_prime).unwrap();
        assert!((pc.ellipticity - 1.0).abs() < 1e-12);
        assert!((pc.delta_star - 1.0).abs() < 1e-12);
        // Sphere on sphere: total approach δ, Q = (4/3) E* sqrt(R_eff) δ^1.5,
        // 1/E* = 2(1-ν²)/E = 2/E′, R_eff = r/2.
        let classical = 4.0 / 3.0 * (e_prime / 2.0) * (r / 2.0).sqrt();
        let rel = (pc.stiffness_n_per_m1_5 - classical).abs() / classical;
        assert!(rel < 1e-12, "{} vs {}", pc.stiffness_n_per_m1_5, classical);
    }

    /// κ solves the defining equation to round-off, and Harris's approximation
    /// κ ≈ 1.0339·(ρ ratio)^0.636 agrees to within its stated few per cent.
    #[test]
    fn ellipticity_solves_its_equation() {
        let d = 8.8e-3;
        let c = Curvatures {
            body1: [2.0 / d, 2.0 / d],
            body2: [2.0 * 0.766 / (46e-3 - d * 0.766), -1.0 / (0.52 * d)],
        };
        let pc = point_contact(&c, 226e9).unwrap();
        assert!((curvature_difference_of(pc.ellipticity) - pc.curvature_difference).abs() < 1e-13);
        // Brewe–Hamrock: κ ≈ (R_y/R_x)^{2/π}.
        let rx = 1.0 / (c.body1[0] + c.body2[0]);
        let ry = 1.0 / (c.body1[1] + c.body2[1]);
        let approx = (ry / rx).powf(2.0 / std::f64::consts::PI);
        assert!(
            (pc.ellipticity - approx).abs() / pc.ellipticity < 0.03,
            "{} vs {approx}",
            pc.ellipticity
        );
    }

    #[test]
    fn rejects_concave_contact() {
        let c = Curvatures {
            body1: [1.0, 1.0],
            body2: [-3.0, -3.0],
        };
        assert!(point_contact(&c, 1e11).is_err());
    }

    #[test]
    fn series_of_equal_contacts() {
        // Two equal springs δ = 2 (Q/K)^{2/3}: K_eff = K / 2^{1.5}.
        assert!((series(8.0, 8.0) - 8.0 / 2f64.powf(1.5)).abs() < 1e-12);
    }
}
