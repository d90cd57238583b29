//! The backbone curve of a mode: its natural frequency as a function of vibration
//! amplitude, by single-harmonic balance (the describing function of each nonlinear
//! contact) — an independent prediction of where the forced resonance peak of Eq 29 lies
//! once the amplitude is no longer small against the preload deflections.
//!
//! For a preloaded pair of Hertz contacts F = K[(δ0 + x)^1.5 − (δ0 − x)^1.5], the cubic
//! term is negative: the pair softens with amplitude until one side loses contact
//! (|x| > x_0), after which the single-sided K·(δ0 + x)^1.5 stiffens it again. The backbone
//! says which way the peak moves and by how much.

use nalgebra::Matrix3;
use serde::Serialize;

use crate::machine::derived::chain;
use crate::machine::{Derived, Machine, MachineError};
use crate::model::contact::AxialContact;

/// One point of a backbone curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BackbonePoint {
    /// Single amplitude of x = q3 (Eq 33), m.
    pub amplitude_m: f64,
    /// Natural frequency of the mode at that amplitude, Hz.
    pub frequency_hz: f64,
    /// Relative amplitude across the bearing pair, m.
    pub bearing_amplitude_m: f64,
    /// Relative amplitude across the nut, m.
    pub nut_amplitude_m: f64,
    /// Whether a bearing row loses contact during the cycle (amplitude > x_b0).
    pub bearing_contact_lost: bool,
    /// Whether a nut section loses contact (amplitude > x_n0).
    pub nut_contact_lost: bool,
}

/// First-harmonic (describing-function) stiffness of a preloaded pair of `count`-ball
/// contacts with preload offset `x0`, at amplitude `a`: (1/πa)∫F(a sinθ) sinθ dθ, N/m.
pub fn describing_stiffness(ball: &AxialContact, count: f64, x0: f64, a: f64) -> f64 {
    if a <= 0.0 {
        return 2.0 * count * ball.stiffness(x0);
    }
    let n = 512;
    let mut s = 0.0;
    for k in 0..n {
        let th = (k as f64 + 0.5) * 2.0 * std::f64::consts::PI / n as f64;
        let x = a * th.sin();
        let f = count * (ball.force(x0 + x, 0.0) - ball.force(x0 - x, 0.0));
        s += f * th.sin();
    }
    s * (2.0 / n as f64) / a
}

/// The backbone of mode `mode` (0-based) with the nut at `x_m`, at the amplitudes of x
/// given.
///
/// # Errors
/// [`MachineError`] from the linearisation.
pub fn backbone(
    m: &Machine,
    x_m: f64,
    mode: usize,
    amplitudes_m: &[f64],
) -> Result<Vec<BackbonePoint>, MachineError> {
    let d = Derived::new(m)?;
    let (mass, _, k_lin) = d.matrices(m, x_m);
    let ball = d.bearing_ball(m);
    let nut = d.nut_ball(m);
    let z = f64::from(m.bearing.balls_per_row);
    let ns = f64::from(m.nut.loaded_balls_per_section);
    let ks = -k_lin[(0, 1)];
    let mh = Matrix3::from_diagonal(&mass.diagonal().map(|v| 1.0 / v.sqrt()));
    let solve = |kb: f64, kn: f64| -> Option<(f64, [f64; 3])> {
        let e = (mh * chain(kb, ks, kn) * mh).symmetric_eigen();
        let mut idx: Vec<usize> = (0..3).collect();
        idx.sort_by(|&a, &b| e.eigenvalues[a].total_cmp(&e.eigenvalues[b]));
        let i = *idx.get(mode)?;
        let w2 = e.eigenvalues[i].max(0.0);
        let v = e.eigenvectors.column(i);
        let phi = [v[0] * mh[(0, 0)], v[1] * mh[(1, 1)], v[2] * mh[(2, 2)]];
        Some((w2.sqrt() / (2.0 * std::f64::consts::PI), phi))
    };
    // Tangent stiffnesses of the pair and the nut, from the linear matrix.
    let kb0 = k_lin[(0, 0)] - ks;
    let kn0 = k_lin[(2, 2)];
    let mut out = Vec::with_capacity(amplitudes_m.len());
    for &a in amplitudes_m {
        let (mut kb, mut kn) = (kb0, kn0);
        let mut last = None;
        // Fixed point: mode shape → contact amplitudes → describing stiffness → mode.
        for _ in 0..50 {
            let Some((f, phi)) = solve(kb, kn) else {
                return Err(MachineError::Derivation {
                    what: "the backbone",
                    why: format!("no mode {mode}"),
                });
            };
            let scale = if phi[2].abs() > 0.0 {
                a / phi[2].abs()
            } else {
                0.0
            };
            let ab = (phi[0] * scale).abs();
            let an = ((phi[2] - phi[1]) * scale).abs();
            let kb_new = describing_stiffness(&ball, z, d.x_b0_m, ab);
            let kn_new = describing_stiffness(&nut, ns, d.x_n0_m, an);
            let done = (kb_new - kb).abs() < 1e-10 * kb && (kn_new - kn).abs() < 1e-10 * kn;
            kb = 0.5 * (kb + kb_new);
            kn = 0.5 * (kn + kn_new);
            last = Some(BackbonePoint {
                amplitude_m: a,
                frequency_hz: f,
                bearing_amplitude_m: ab,
                nut_amplitude_m: an,
                bearing_contact_lost: ab > d.x_b0_m,
                nut_contact_lost: an > d.x_n0_m,
            });
            if done {
                break;
            }
        }
        if let Some(p) = last {
            out.push(p);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// At vanishing amplitude the describing stiffness is the tangent stiffness, and the
    /// backbone starts at the linearised natural frequency.
    #[test]
    fn small_amplitude_limit() {
        let m = Machine::liu2023();
        let d = Derived::new(&m).unwrap();
        let ball = d.bearing_ball(&m);
        let k0 = 2.0 * 13.0 * ball.stiffness(d.x_b0_m);
        let k = describing_stiffness(&ball, 13.0, d.x_b0_m, 1e-10);
        assert!((k - k0).abs() / k0 < 1e-6, "{k} vs {k0}");
        let bb = backbone(&m, 0.4, 0, &[1e-12]).unwrap();
        let f0 = d.modal(&m, 0.4).unwrap().undamped_natural_frequencies_hz[0];
        assert!((bb[0].frequency_hz - f0).abs() < 1e-6 * f0);
    }

    /// Below contact loss the pair softens (negative cubic term); far beyond it the
    /// one-sided Hertz law stiffens it above the linear value.
    #[test]
    fn softens_then_stiffens() {
        let m = Machine::liu2023();
        let d = Derived::new(&m).unwrap();
        let ball = d.bearing_ball(&m);
        let k0 = describing_stiffness(&ball, 13.0, d.x_b0_m, 0.0);
        let k_mid = describing_stiffness(&ball, 13.0, d.x_b0_m, 0.9 * d.x_b0_m);
        let k_big = describing_stiffness(&ball, 13.0, d.x_b0_m, 20.0 * d.x_b0_m);
        assert!(k_mid < k0, "{k_mid} !< {k0}");
        assert!(k_big > k0, "{k_big} !> {k0}");
    }
}
