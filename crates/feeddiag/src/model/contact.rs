//! The axial load–deflection law of one angular-contact ball (bearing Eqs 2–5, 14–15;
//! nut Eqs 19–24): the ball's raceway curvature centres are A apart, at the contact angle
//! α0 when unloaded; an axial approach u of the rings moves them to
//! (A·cosα0, A·sinα0 + u), the ball's elastic deformation is the excess of that distance
//! over A (less a defect drop H), and the axial force is K·δ^1.5·sinα.

/// One ball's contact geometry and Hertz constant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxialContact {
    /// Hertz constant K, N/m^1.5 (both contacts of the ball in series).
    pub k: f64,
    /// Distance A between the raceway curvature centres, m (Eq 1, Eq 18).
    pub a: f64,
    /// A·sinα0, m.
    a_sin: f64,
    /// (A·cosα0)², m².
    a_cos_sq: f64,
}

impl AxialContact {
    /// A contact with constant `k`, centre distance `a` and initial angle `alpha0_rad`.
    pub fn new(k: f64, a: f64, alpha0_rad: f64) -> Self {
        AxialContact {
            k,
            a,
            a_sin: a * alpha0_rad.sin(),
            a_cos_sq: (a * alpha0_rad.cos()).powi(2),
        }
    }

    /// Deformation δ = √((A cosα0)² + (A sinα0 + u)²) − A − h and sinα for an axial
    /// approach `u` (preload offset included) and a defect drop `h` (Eqs 2, 4).
    #[inline]
    pub fn deformation(&self, u: f64, h: f64) -> (f64, f64) {
        let s = self.a_sin + u;
        let r = (self.a_cos_sq + s * s).sqrt();
        (r - self.a - h, s / r)
    }

    /// Axial force λ(δ)·K·δ^1.5·sinα of one ball (Eqs 14–16), N. Zero when out of contact.
    #[inline]
    pub fn force(&self, u: f64, h: f64) -> f64 {
        let (d, sin_a) = self.deformation(u, h);
        if d > 0.0 {
            self.k * d * d.sqrt() * sin_a
        } else {
            0.0
        }
    }

    /// Axial stiffness dF/du of one ball at approach `u` with no defect, N/m:
    /// K·[1.5·δ^0.5·sin²α + δ^1.5·(A cosα0)²/R³].
    pub fn stiffness(&self, u: f64) -> f64 {
        self.stiffness_with_drop(u, 0.0)
    }

    /// Axial stiffness dF/du of one ball at approach `u` over a defect drop `h`, N/m (zero
    /// when the ball is out of contact): the derivative of [`AxialContact::force`] in u.
    pub fn stiffness_with_drop(&self, u: f64, h: f64) -> f64 {
        let s = self.a_sin + u;
        let r = (self.a_cos_sq + s * s).sqrt();
        let d = r - self.a - h;
        if d <= 0.0 {
            return 0.0;
        }
        let sin_a = s / r;
        self.k * (1.5 * d.sqrt() * sin_a * sin_a + d * d.sqrt() * self.a_cos_sq / (r * r * r))
    }

    /// Elastic energy stored in one ball, (2/5)·K·δ^2.5, J. Because dδ/du = sinα, the
    /// force of [`AxialContact::force`] is exactly its derivative: the contact is
    /// conservative.
    pub fn energy(&self, u: f64, h: f64) -> f64 {
        let (d, _) = self.deformation(u, h);
        if d > 0.0 {
            0.4 * self.k * d * d * d.sqrt()
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c() -> AxialContact {
        AxialContact::new(1.2e10, 0.44e-3, 40f64.to_radians())
    }

    #[test]
    fn unloaded_at_zero_approach() {
        let (d, s) = c().deformation(0.0, 0.0);
        assert!(d.abs() < 1e-18);
        assert!((s - 40f64.to_radians().sin()).abs() < 1e-15);
        assert_eq!(c().force(-1e-6, 0.0), 0.0);
        assert_eq!(
            c().force(5e-6, 10e-6),
            0.0,
            "a ball in a deep defect carries nothing"
        );
    }

    /// Force is the derivative of the energy, and the stiffness the derivative of the
    /// force (central differences).
    #[test]
    fn force_energy_stiffness_consistent() {
        let c = c();
        for &u in &[1e-6, 3e-6, 8e-6] {
            let h = 1e-10;
            let fd = (c.energy(u + h, 0.0) - c.energy(u - h, 0.0)) / (2.0 * h);
            assert!((fd - c.force(u, 0.0)).abs() / c.force(u, 0.0) < 1e-6);
            let kd = (c.force(u + h, 0.0) - c.force(u - h, 0.0)) / (2.0 * h);
            assert!((kd - c.stiffness(u)).abs() / c.stiffness(u) < 1e-6);
            let drop = 0.5e-6;
            let kd = (c.force(u + h, drop) - c.force(u - h, drop)) / (2.0 * h);
            let k = c.stiffness_with_drop(u, drop);
            assert!((kd - k).abs() / k < 1e-6, "{kd} {k}");
        }
    }

    /// For u ≪ A the deformation is u·sinα0 (the small-displacement limit).
    #[test]
    fn small_displacement_limit() {
        let u = 1e-9;
        let (d, _) = c().deformation(u, 0.0);
        assert!((d / (u * 40f64.to_radians().sin()) - 1.0).abs() < 1e-4);
    }
}
