//! The eigen-decomposition of a system's linear part, A = V·Λ·V⁻¹, for the exponential
//! integrator: in the modal coordinates w = V⁻¹·y the linear part is diagonal, so its
//! exact propagator e^{hA} and the φ-functions of the exponential method are scalars
//! per mode, computed for any step h at the cost of one complex exponential per mode.
//!
//! A real matrix has real eigenvalues and complex-conjugate pairs. Only one mode of each
//! pair is kept (the one with Im λ > 0): a real state is y = Σ weightᵢ·Re(rᵢ·wᵢ) with
//! weight 2 for a kept complex mode and 1 for a real one, so the integrator works on N
//! real degrees of freedom, not 2N.

// Index loops over several small parallel arrays (modes × components) read as the
// formulas do; iterator zips of four or five arrays would not.
#![allow(clippy::needless_range_loop)]

use nalgebra::{Complex, DMatrix, DVector};

/// A complex number.
pub(crate) type C64 = Complex<f64>;

/// The modal basis of one linear part.
#[derive(Debug, Clone)]
pub struct ModalBasis<const N: usize> {
    /// Number of kept modes (≤ N).
    pub(crate) m: usize,
    /// Eigenvalues λᵢ, 1/s.
    pub(crate) lambda: [C64; N],
    /// Right eigenvectors rᵢ (columns of V).
    pub(crate) right: [[C64; N]; N],
    /// Left eigenvectors lᵢ (rows of V⁻¹), so that lᵢ·rⱼ = δᵢⱼ.
    pub(crate) left: [[C64; N]; N],
    /// 2 for a complex mode standing for its conjugate pair, 1 for a real mode.
    pub(crate) weight: [f64; N],
    /// weightₖ·Re rₖ and weightₖ·Im rₖ, so that [`ModalBasis::reconstruct`] is real
    /// multiply–adds only.
    right_w_re: [[f64; N]; N],
    right_w_im: [[f64; N]; N],
}

impl<const N: usize> ModalBasis<N> {
    /// The kept eigenvalues (one of each conjugate pair, Im λ ≥ 0), by frequency, 1/s:
    /// (real part, imaginary part).
    pub fn eigenvalues(&self) -> Vec<(f64, f64)> {
        self.lambda[..self.m].iter().map(|l| (l.re, l.im)).collect()
    }
}

/// Why a linear part has no usable modal basis.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModalError {
    /// The matrix holds a NaN or an infinity.
    #[error("the linear part is not finite")]
    NotFinite,
    /// Repeated or defective eigenvalues: V is singular.
    #[error("the linear part is not diagonalisable (repeated eigenvalues)")]
    NotDiagonalisable,
}

impl<const N: usize> ModalBasis<N> {
    /// Decompose `a` (row-major: `a[i][j]` = ∂fᵢ/∂yⱼ).
    ///
    /// # Errors
    /// [`ModalError`] for a non-finite or non-diagonalisable matrix.
    pub fn new(a: &[[f64; N]; N]) -> Result<Self, ModalError> {
        if a.iter().flatten().any(|v| !v.is_finite()) {
            return Err(ModalError::NotFinite);
        }
        let am = DMatrix::<f64>::from_fn(N, N, |i, j| a[i][j]);
        let scale = am.iter().fold(0.0f64, |s, v| s.max(v.abs())).max(1e-300);
        let eig = am.clone().complex_eigenvalues();
        let ac = am.map(|v| C64::new(v, 0.0));
        // Eigenvectors by inverse iteration at a shift next to each eigenvalue.
        let mut vcols = DMatrix::<C64>::zeros(N, N);
        for (k, lam) in eig.iter().enumerate() {
            let shift = *lam + C64::new(1e-12 * scale.max(lam.norm()), 0.0);
            let mut s = ac.clone();
            for i in 0..N {
                s[(i, i)] -= shift;
            }
            let lu = s.lu();
            let mut x = DVector::<C64>::from_fn(N, |i, _| C64::new(1.0 + 0.1 * i as f64, 0.3));
            for _ in 0..3 {
                x = lu.solve(&x).ok_or(ModalError::NotDiagonalisable)?;
                let n = x.iter().fold(0.0f64, |s, v| s.max(v.norm()));
                if !(n.is_finite() && n > 0.0) {
                    return Err(ModalError::NotDiagonalisable);
                }
                x /= C64::new(n, 0.0);
            }
            vcols.set_column(k, &x);
        }
        let vinv = vcols
            .clone()
            .try_inverse()
            .ok_or(ModalError::NotDiagonalisable)?;
        if vinv.iter().any(|v| !(v.re.is_finite() && v.im.is_finite())) {
            return Err(ModalError::NotDiagonalisable);
        }
        // Keep one mode of each conjugate pair, in a fixed order (by frequency, then
        // decay), so that the basis does not depend on the eigen-solver's ordering.
        let tol = 1e-9 * scale;
        let mut keep: Vec<usize> = (0..N).filter(|&k| eig[k].im >= -tol).collect();
        keep.sort_by(|&p, &q| {
            let (a, b) = (eig[p], eig[q]);
            a.im.abs()
                .total_cmp(&b.im.abs())
                .then(a.re.total_cmp(&b.re))
        });
        let mut basis = ModalBasis {
            m: keep.len(),
            lambda: [C64::new(0.0, 0.0); N],
            right: [[C64::new(0.0, 0.0); N]; N],
            left: [[C64::new(0.0, 0.0); N]; N],
            weight: [0.0; N],
            right_w_re: [[0.0; N]; N],
            right_w_im: [[0.0; N]; N],
        };
        let mut dof = 0;
        for (slot, &k) in keep.iter().enumerate() {
            let real = eig[k].im.abs() <= tol;
            basis.weight[slot] = if real { 1.0 } else { 2.0 };
            dof += if real { 1 } else { 2 };
            for i in 0..N {
                basis.right[slot][i] = vcols[(i, k)];
                basis.left[slot][i] = vinv[(k, i)];
            }
            // λ from the decomposition itself, so that l·A·r = λ exactly in the basis.
            let mut lam = C64::new(0.0, 0.0);
            for i in 0..N {
                let mut ar = C64::new(0.0, 0.0);
                for j in 0..N {
                    ar += basis.right[slot][j] * a[i][j];
                }
                lam += basis.left[slot][i] * ar;
            }
            if real {
                // A real mode: make its vectors and eigenvalue real.
                let (r, l) = (&mut basis.right[slot], &mut basis.left[slot]);
                let piv = (0..N)
                    .max_by(|&p, &q| r[p].norm().total_cmp(&r[q].norm()))
                    .unwrap_or(0);
                let ph = r[piv] / r[piv].norm();
                for i in 0..N {
                    r[i] = C64::new((r[i] / ph).re, 0.0);
                    l[i] = C64::new((l[i] * ph).re, 0.0);
                }
                lam = C64::new(lam.re, 0.0);
            }
            basis.lambda[slot] = lam;
        }
        if dof != N {
            return Err(ModalError::NotDiagonalisable);
        }
        basis.weigh();
        Ok(basis)
    }

    /// Fill the weighted real and imaginary parts of the right vectors.
    fn weigh(&mut self) {
        for k in 0..N {
            let w = if k < self.m { self.weight[k] } else { 0.0 };
            for i in 0..N {
                self.right_w_re[k][i] = w * self.right[k][i].re;
                self.right_w_im[k][i] = w * self.right[k][i].im;
            }
        }
    }

    /// The basis of `a`, a small change of the matrix this basis decomposes (a stiffness
    /// that drifted, a ball that lost its load): each mode is refined by up to three steps
    /// of shifted inverse iteration from its old eigenpair (to a relative residual of
    /// 1e-6), and V⁻¹ is rebuilt — about 1 µs
    /// for 6×6, against ~15 µs for [`ModalBasis::new`], which this falls back to when the
    /// refinement does not converge.
    ///
    /// # Errors
    /// As [`ModalBasis::new`].
    pub fn refine(&self, a: &[[f64; N]; N]) -> Result<Self, ModalError> {
        if a.iter().flatten().any(|v| !v.is_finite()) {
            return Err(ModalError::NotFinite);
        }
        let zero = C64::new(0.0, 0.0);
        let mut out = self.clone();
        let second_order = is_second_order(a);
        for k in 0..self.m {
            let real = self.weight[k] == 1.0;
            let mut mu = self.lambda[k];
            let mut x = self.right[k];
            let mut converged = false;
            for _ in 0..3 {
                let shift = mu * (1.0 + 1e-13);
                let solved = if second_order {
                    solve_second_order(a, shift, &x)
                } else {
                    let mut s = [[zero; N]; N];
                    for i in 0..N {
                        for j in 0..N {
                            s[i][j] = C64::new(a[i][j], 0.0);
                        }
                        s[i][i] -= shift;
                    }
                    solve(s, x)
                };
                let Some(nx) = solved else {
                    return Self::new(a);
                };
                let n2 = nx.iter().fold(0.0f64, |m, v| m.max(v.norm_sqr()));
                if !(n2.is_finite() && n2 > 0.0) {
                    return Self::new(a);
                }
                let inv_n = 1.0 / n2.sqrt();
                for i in 0..N {
                    x[i] = nx[i] * inv_n;
                }
                // Two-sided Rayleigh quotient with the old left vector, and the residual.
                let l = &self.left[k];
                let (mut num, mut den) = (zero, zero);
                let mut ax = [zero; N];
                for i in 0..N {
                    for j in 0..N {
                        ax[i] += x[j] * a[i][j];
                    }
                    num += l[i] * ax[i];
                    den += l[i] * x[i];
                }
                if den.norm_sqr() == 0.0 {
                    return Self::new(a);
                }
                mu = num / den;
                if real {
                    // a is real: a·Re(x) = Re(a·x).
                    mu = C64::new(mu.re, 0.0);
                    for (v, av) in x.iter_mut().zip(ax.iter_mut()) {
                        *v = C64::new(v.re, 0.0);
                        *av = C64::new(av.re, 0.0);
                    }
                }
                let mut res = 0.0f64;
                for i in 0..N {
                    res = res.max((ax[i] - mu * x[i]).norm_sqr());
                }
                // x is max-normalised to 1: a relative residual of 1e-6. The exponential
                // integrator propagates exactly the matrix the basis stands for and carries
                // its difference from `a` in the remainder, so the residual only has to be
                // small beside the changes the remainder carries anyway (K_s(t) drifts by
                // 2e-3 between re-linearisations): at 1e-9 (as before issue 16's fourth
                // solver pass) the second iteration cost 4 % of a healthy ETD4 run and
                // changed its global error by under 2 % (`cargo test --release --test
                // model_numerics -- --nocapture`).
                if res <= 1e-12 * mu.norm_sqr() {
                    converged = true;
                    break;
                }
            }
            if !converged {
                return Self::new(a);
            }
            out.lambda[k] = mu;
            out.right[k] = x;
        }
        // V⁻¹ from the full V (kept modes and the conjugates of complex ones).
        let mut v = [[zero; N]; N];
        let mut col = 0;
        let mut owner = [(0usize, false); N];
        for k in 0..out.m {
            for i in 0..N {
                v[i][col] = out.right[k][i];
            }
            owner[col] = (k, false);
            col += 1;
            if out.weight[k] == 2.0 {
                for i in 0..N {
                    v[i][col] = out.right[k][i].conj();
                }
                owner[col] = (k, true);
                col += 1;
            }
        }
        if col != N {
            return Self::new(a);
        }
        let Some(vinv) = invert(v) else {
            return Self::new(a);
        };
        for (c, &(k, conj)) in owner.iter().enumerate() {
            if !conj {
                out.left[k] = vinv[c];
            }
        }
        out.weigh();
        Ok(out)
    }

    /// w = V⁻¹·y for the kept modes.
    #[inline]
    pub(crate) fn project(&self, y: &[f64; N], w: &mut [C64; N]) {
        for k in 0..self.m {
            let l = &self.left[k];
            let mut s = C64::new(0.0, 0.0);
            for i in 0..N {
                s += l[i] * y[i];
            }
            w[k] = s;
        }
    }

    /// y = Σ weightₖ·Re(rₖ·wₖ).
    #[inline(always)]
    pub(crate) fn reconstruct(&self, w: &[C64; N], y: &mut [f64; N]) {
        *y = [0.0; N];
        for k in 0..self.m {
            let (wr, wi) = (w[k].re, w[k].im);
            let (rr, ri) = (&self.right_w_re[k], &self.right_w_im[k]);
            for i in 0..N {
                y[i] += rr[i] * wr - ri[i] * wi;
            }
        }
    }
}

/// LU factors of a square complex matrix with partial pivoting (row swaps in `perm`).
struct Lu<const N: usize> {
    lu: [[C64; N]; N],
    perm: [usize; N],
}

impl<const N: usize> Lu<N> {
    /// Factor `s`; `None` if singular.
    fn new(mut s: [[C64; N]; N]) -> Option<Self> {
        let mut perm = [0usize; N];
        for (i, p) in perm.iter_mut().enumerate() {
            *p = i;
        }
        for c in 0..N {
            let p = (c..N).max_by(|&i, &j| s[i][c].norm_sqr().total_cmp(&s[j][c].norm_sqr()))?;
            if s[p][c].norm_sqr() == 0.0 {
                return None;
            }
            s.swap(c, p);
            perm.swap(c, p);
            let inv = s[c][c].inv();
            for r in c + 1..N {
                let f = s[r][c] * inv;
                s[r][c] = f;
                for j in c + 1..N {
                    let v = s[c][j];
                    s[r][j] -= f * v;
                }
            }
        }
        Some(Lu { lu: s, perm })
    }

    /// x with S·x = b.
    fn solve(&self, b: &[C64; N]) -> [C64; N] {
        let mut x = [C64::new(0.0, 0.0); N];
        for r in 0..N {
            let mut acc = b[self.perm[r]];
            for j in 0..r {
                acc -= self.lu[r][j] * x[j];
            }
            x[r] = acc;
        }
        for r in (0..N).rev() {
            let mut acc = x[r];
            for j in r + 1..N {
                acc -= self.lu[r][j] * x[j];
            }
            x[r] = acc / self.lu[r][r];
        }
        x
    }
}

/// Whether `a` is the first-order form of a second-order system, y = [q, q̇] with
/// `a` = [[0, I], [A21, A22]] exactly (as the feed system's Jacobian of Eq 29 is).
fn is_second_order<const N: usize>(a: &[[f64; N]; N]) -> bool {
    let n = N / 2;
    N.is_multiple_of(2)
        && n > 0
        && (0..n).all(|i| (0..N).all(|j| a[i][j] == if j == i + n { 1.0 } else { 0.0 }))
}

/// Solve (a − μI)·z = b for a second-order `a` ([`is_second_order`]) through its n×n
/// Schur complement, n = N/2: with z = [x, v] and b = [b1, b2], v = b1 + μx and
/// (A21 + μ·A22 − μ²I)·x = b2 − (A22 − μI)·b1 — no division by μ, and an n×n
/// elimination instead of an N×N one (an eighth of the work for 6×6). `None` if singular.
fn solve_second_order<const N: usize>(
    a: &[[f64; N]; N],
    mu: C64,
    b: &[C64; N],
) -> Option<[C64; N]> {
    let n = N / 2;
    let zero = C64::new(0.0, 0.0);
    // The n×n system in the leading block of N×N arrays.
    let mut s = [[zero; N]; N];
    let mut r = [zero; N];
    for i in 0..n {
        let mut acc = b[n + i];
        for j in 0..n {
            let a21 = a[n + i][j];
            let a22 = a[n + i][n + j];
            s[i][j] = C64::new(a21, 0.0) + mu * a22;
            acc -= b[j] * a22;
        }
        s[i][i] -= mu * mu;
        acc += mu * b[i];
        r[i] = acc;
    }
    // Gaussian elimination with partial pivoting on the leading n×n block.
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| s[i][c].norm_sqr().total_cmp(&s[j][c].norm_sqr()))?;
        if s[p][c].norm_sqr() == 0.0 {
            return None;
        }
        s.swap(c, p);
        r.swap(c, p);
        let inv = s[c][c].inv();
        for i in c + 1..n {
            let f = s[i][c] * inv;
            for j in c + 1..n {
                let v = s[c][j];
                s[i][j] -= f * v;
            }
            let rc = r[c];
            r[i] -= f * rc;
        }
    }
    let mut z = [zero; N];
    for i in (0..n).rev() {
        let mut acc = r[i];
        for j in i + 1..n {
            acc -= s[i][j] * z[j];
        }
        z[i] = acc / s[i][i];
    }
    for i in 0..n {
        z[n + i] = b[i] + mu * z[i];
    }
    if z.iter().all(|v| v.re.is_finite() && v.im.is_finite()) {
        Some(z)
    } else {
        None
    }
}

/// Solve S·x = b; `None` if singular.
fn solve<const N: usize>(s: [[C64; N]; N], b: [C64; N]) -> Option<[C64; N]> {
    Lu::new(s).map(|lu| lu.solve(&b))
}

/// The inverse of `v` (rows of the result are the rows of V⁻¹); `None` if singular.
fn invert<const N: usize>(v: [[C64; N]; N]) -> Option<[[C64; N]; N]> {
    let zero = C64::new(0.0, 0.0);
    let lu = Lu::new(v)?;
    let mut inv = [[zero; N]; N];
    for c in 0..N {
        let mut e = [zero; N];
        e[c] = C64::new(1.0, 0.0);
        let x = lu.solve(&e);
        for r in 0..N {
            inv[r][c] = x[r];
        }
    }
    if inv
        .iter()
        .flatten()
        .any(|z| !(z.re.is_finite() && z.im.is_finite()))
    {
        return None;
    }
    Some(inv)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A damped two-mass chain and a matrix with a real eigenvalue pair: projecting and
    /// reconstructing is the identity, and the basis diagonalises A.
    #[test]
    fn decomposition_round_trips() {
        let (k1, k2, c, m1, m2) = (4.0e8, 2.0e8, 300.0, 0.4, 5.0);
        let a = [
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [-(k1 + k2) / m1, k2 / m1, -c / m1, c / m1],
            [k2 / m2, -k2 / m2, c / m2, -c / m2],
        ];
        let over = [
            [0.0, 1.0, 0.0, 0.0],
            [-1.0, -5.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [0.0, 0.0, -4.0, -1.0],
        ];
        for a in [a, over] {
            let b = ModalBasis::new(&a).unwrap();
            let y = [1e-6, -2e-6, 3e-3, 0.5e-3];
            let mut w = [C64::new(0.0, 0.0); 4];
            b.project(&y, &mut w);
            let mut back = [0.0; 4];
            b.reconstruct(&w, &mut back);
            for i in 0..4 {
                assert!((back[i] - y[i]).abs() <= 1e-10 * y[i].abs(), "{back:?}");
            }
            // A·rₖ = λₖ·rₖ.
            for k in 0..b.m {
                for i in 0..4 {
                    let mut ar = C64::new(0.0, 0.0);
                    for j in 0..4 {
                        ar += b.right[k][j] * a[i][j];
                    }
                    let d = (ar - b.lambda[k] * b.right[k][i]).norm();
                    assert!(d <= 1e-9 * b.lambda[k].norm(), "mode {k}: {d}");
                }
            }
        }
    }

    /// Refining after a 2 % change of one stiffness gives the basis of the new matrix.
    #[test]
    fn refine_follows_a_small_change() {
        let (k1, k2, c, m1, m2) = (4.0e8, 2.0e8, 300.0, 0.4, 5.0);
        let mk = |k1: f64| {
            [
                [0.0, 0.0, 1.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
                [-(k1 + k2) / m1, k2 / m1, -c / m1, c / m1],
                [k2 / m2, -k2 / m2, c / m2, -c / m2],
            ]
        };
        let b0 = ModalBasis::new(&mk(k1)).unwrap();
        let a1 = mk(1.02 * k1);
        let fresh = ModalBasis::new(&a1).unwrap();
        let refined = b0.refine(&a1).unwrap();
        for k in 0..fresh.m {
            let d = (fresh.lambda[k] - refined.lambda[k]).norm();
            assert!(d <= 1e-10 * fresh.lambda[k].norm(), "{d}");
        }
        let y = [1e-6, -2e-6, 3e-3, 0.5e-3];
        let mut w = [C64::new(0.0, 0.0); 4];
        refined.project(&y, &mut w);
        let mut back = [0.0; 4];
        refined.reconstruct(&w, &mut back);
        for i in 0..4 {
            assert!(
                (back[i] - y[i]).abs() <= 1e-10 * y[i].abs(),
                "{back:?} vs {y:?}; m {} weights {:?}",
                refined.m,
                refined.weight
            );
        }
    }

    /// The second-order solve agrees with the general one, and the chain's matrices are
    /// recognised as second order (the over-damped one is not).
    #[test]
    fn second_order_solve_matches_the_general_one() {
        let (k1, k2, c, m1, m2) = (4.0e8, 2.0e8, 300.0, 0.4, 5.0);
        let a = [
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [-(k1 + k2) / m1, k2 / m1, -c / m1, c / m1],
            [k2 / m2, -k2 / m2, c / m2, -c / m2],
        ];
        assert!(is_second_order(&a));
        let over = [
            [0.0, 1.0, 0.0, 0.0],
            [-1.0, -5.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [0.0, 0.0, -4.0, -1.0],
        ];
        assert!(!is_second_order(&over));
        let mu = C64::new(-40.0, 3.1e4);
        let b = [
            C64::new(1.0, 0.5),
            C64::new(-0.3, 2.0),
            C64::new(0.7, -1.0),
            C64::new(0.2, 0.1),
        ];
        let mut s = [[C64::new(0.0, 0.0); 4]; 4];
        for i in 0..4 {
            for j in 0..4 {
                s[i][j] = C64::new(a[i][j], 0.0);
            }
            s[i][i] -= mu;
        }
        let general = solve(s, b).unwrap();
        let reduced = solve_second_order(&a, mu, &b).unwrap();
        for i in 0..4 {
            let d = (general[i] - reduced[i]).norm();
            assert!(
                d <= 1e-10 * general[i].norm().max(1e-30),
                "{i}: {general:?} {reduced:?}"
            );
        }
    }

    #[test]
    fn rejects_non_finite() {
        let a = [[f64::NAN, 0.0], [0.0, 1.0]];
        assert_eq!(ModalBasis::new(&a).unwrap_err(), ModalError::NotFinite);
    }
}
