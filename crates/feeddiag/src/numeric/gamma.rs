//! The regularized incomplete gamma function and the χ² distribution built on it: the
//! tail probabilities and quantiles of the matcher's goodness-of-fit statistics.
//!
//! `P(a, x)` by its series for `x < a + 1` and by Lentz's continued fraction for `Q`
//! otherwise (Press et al., Numerical Recipes, §6.2), to about 1e-14.

/// ln Γ(x) for x > 0 (Lanczos, g = 7, 9 terms; relative error below 1e-15).
pub fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection.
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = G[0];
    let t = x + 7.5;
    for (i, &g) in G.iter().enumerate().skip(1) {
        a += g / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// The regularized lower incomplete gamma function `P(a, x)`, a > 0, x ≥ 0.
pub fn gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x < a + 1.0 {
        // Series: P = e^{-x} x^a / Γ(a+1) Σ x^n / ((a+1)...(a+n)).
        let (mut term, mut sum, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..1000 {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        (sum.ln() - x + a * x.ln() - ln_gamma(a)).exp().min(1.0)
    } else {
        1.0 - gamma_q_cf(a, x)
    }
}

/// `Q(a, x) = 1 − P(a, x)` by the continued fraction (x ≥ a + 1).
fn gamma_q_cf(a: f64, x: f64) -> f64 {
    let tiny = 1e-300;
    let mut b = x + 1.0 - a;
    let mut c = 1.0 / tiny;
    let mut d = 1.0 / b;
    let mut h = d;
    for i in 1..1000 {
        let an = -(i as f64) * (i as f64 - a);
        b += 2.0;
        d = an * d + b;
        if d.abs() < tiny {
            d = tiny;
        }
        c = b + an / c;
        if c.abs() < tiny {
            c = tiny;
        }
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < 1e-16 {
            break;
        }
    }
    (-x + a * x.ln() - ln_gamma(a)).exp() * h
}

/// Upper tail `Pr[χ²_ν > x]`.
pub fn chi2_sf(nu: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    if x < 0.5 * nu + 1.0 {
        1.0 - gamma_p(0.5 * nu, 0.5 * x)
    } else {
        gamma_q_cf(0.5 * nu, 0.5 * x)
    }
}

/// The `x` with `Pr[χ²_ν > x] = tail` (0 < tail < 1), by bisection on the tail (which
/// falls monotonically), to 1e-12 relative.
pub fn chi2_isf(nu: f64, tail: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, nu.max(1.0));
    while chi2_sf(nu, hi) > tail {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if chi2_sf(nu, mid) > tail {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-12 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_gamma_of_integers_and_half() {
        // Γ(n) = (n−1)!, Γ(1/2) = √π.
        let mut f = 1.0f64;
        for n in 1..20 {
            assert!((ln_gamma(n as f64) - f.ln()).abs() < 1e-12, "{n}");
            f *= n as f64;
        }
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-14);
    }

    #[test]
    fn chi2_closed_forms_and_tables() {
        // ν = 2: Pr[χ² > x] = e^{−x/2}.
        for x in [0.1, 1.0, 5.0, 30.0] {
            assert!((chi2_sf(2.0, x) - (-0.5 * x).exp()).abs() < 1e-14, "{x}");
        }
        // ν = 1: Pr[χ² > 3.841459] = 0.05 (the 95 % point of one degree of freedom).
        assert!((chi2_sf(1.0, 3.841_458_820_694_124) - 0.05).abs() < 1e-10);
        // Tabulated quantiles (Abramowitz & Stegun table 26.8).
        for (nu, tail, x) in [
            (15.0, 0.001, 37.697_3),
            (10.0, 0.05, 18.307_0),
            (1.0, 0.05, 3.841_46),
            (30.0, 0.01, 50.892_2),
        ] {
            let q = chi2_isf(nu, tail);
            assert!((q - x).abs() < 1e-3, "{nu} {tail}: {q} vs {x}");
        }
    }
}
