//! Complete elliptic integrals of the first and second kind by the arithmetic–geometric
//! mean, to full double precision.

/// Complete elliptic integrals K(m) and E(m) of parameter m = k² (0 ≤ m < 1).
///
/// K(m) = ∫₀^{π/2} dφ / √(1 − m sin²φ), E(m) = ∫₀^{π/2} √(1 − m sin²φ) dφ.
/// Computed by the AGM: K = π / (2·AGM(1, √(1−m))), E = K·(1 − Σ 2^{n−1} c_n²).
/// Returns `(NaN, NaN)` outside the domain.
pub fn complete_k_e(m: f64) -> (f64, f64) {
    if !(0.0..1.0).contains(&m) {
        return (f64::NAN, f64::NAN);
    }
    let mut a = 1.0_f64;
    let mut b = (1.0 - m).sqrt();
    let mut c = m.sqrt();
    let mut sum = 0.5 * c * c; // n = 0 term: 2^{-1} c_0²
    let mut pow = 0.5;
    for _ in 0..64 {
        if (a - b).abs() <= f64::EPSILON * a {
            break;
        }
        let an = 0.5 * (a + b);
        let bn = (a * b).sqrt();
        c = 0.5 * (a - b);
        pow *= 2.0;
        sum += pow * c * c;
        a = an;
        b = bn;
    }
    let k = std::f64::consts::FRAC_PI_2 / a;
    (k, k * (1.0 - sum))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference values from Abramowitz & Stegun Table 17.1 / DLMF 19.
    #[test]
    fn known_values() {
        let (k0, e0) = complete_k_e(0.0);
        assert!((k0 - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert!((e0 - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        let (k, e) = complete_k_e(0.5);
        assert!((k - 1.854_074_677_301_372).abs() < 1e-14, "{k}");
        assert!((e - 1.350_643_881_047_675_5).abs() < 1e-14, "{e}");
        let (k, e) = complete_k_e(0.9);
        assert!((k - 2.578_092_113_348_173).abs() < 1e-13, "{k}");
        assert!((e - 1.104_774_732_704_073).abs() < 1e-13, "{e}");
    }

    /// Legendre's relation E K' + E' K − K K' = π/2 holds to round-off.
    #[test]
    fn legendre_relation() {
        for &m in &[0.01, 0.2, 0.5, 0.73, 0.99] {
            let (k, e) = complete_k_e(m);
            let (kp, ep) = complete_k_e(1.0 - m);
            let lhs = e * kp + ep * k - k * kp;
            assert!(
                (lhs - std::f64::consts::FRAC_PI_2).abs() < 1e-13,
                "m={m}: {lhs}"
            );
        }
    }
}
