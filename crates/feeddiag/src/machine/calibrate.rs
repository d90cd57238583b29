//! Calibration of a machine to measured modal data: a natural frequency and a damping
//! ratio (from an impact test's half-power band, or a measured FRF), fitted by adjusting a
//! stated set of uncertain parameters, each by a bracketing root finder on the
//! linearised state-space modes ([`Derived::modal`]).
//!
//! Parameters: `stiffness` (a common factor on both Hertz constants K_b and K_n: the
//! conformities and contact geometry the paper omits), `nut-mass` (the effective mass of
//! the nut equation), `damping` (a common factor on c_B, c_S, c_N, written to the file as
//! explicit coefficients). One frequency fixes one of `stiffness` and `nut-mass`.

use serde::{Deserialize, Serialize};

use super::{Derived, Machine, MachineError};
use crate::numeric::roots::brent;

/// A parameter calibration may adjust.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FitParameter {
    /// Common factor on `bearing.stiffness_factor` and `nut.stiffness_factor`.
    Stiffness,
    /// `nut.mass_kg`.
    NutMass,
    /// Common factor on the three damping coefficients.
    Damping,
}

impl std::str::FromStr for FitParameter {
    type Err = MachineError;
    fn from_str(s: &str) -> Result<Self, MachineError> {
        match s.trim() {
            "stiffness" => Ok(FitParameter::Stiffness),
            "nut-mass" | "nut_mass" => Ok(FitParameter::NutMass),
            "damping" => Ok(FitParameter::Damping),
            other => Err(MachineError::Derivation {
                what: "the --fit list",
                why: format!("unknown parameter '{other}' (expected stiffness, nut-mass, damping)"),
            }),
        }
    }
}

/// Measured modal data of one mode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModalTarget {
    /// Natural frequency, Hz.
    pub natural_frequency_hz: f64,
    /// Modal damping ratio, if measured.
    pub damping_ratio: Option<f64>,
    /// Which mode (0-based, ascending frequency) the measurement is of.
    pub mode: usize,
    /// Nut position at which the machine was measured, m.
    pub nut_position_m: f64,
}

/// Damping ratio from a half-power band: ζ = (f2 − f1)/(2·f_n) (Eq 30, applied to the
/// paper's 255.31–282.5 Hz at 272.7 Hz this gives 0.0499, not the 0.0997 it prints —
/// MODEL.md item 10).
pub fn half_power_damping(f1_hz: f64, f2_hz: f64, fn_hz: f64) -> f64 {
    (f2_hz - f1_hz) / (2.0 * fn_hz)
}

/// One fitted parameter.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FittedValue {
    /// Which parameter.
    pub parameter: FitParameter,
    /// Value before (a factor of 1 for the factors).
    pub before: f64,
    /// Value after.
    pub after: f64,
}

/// The outcome of a calibration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Calibration {
    /// The calibrated machine.
    pub machine: Machine,
    /// Target.
    pub target: ModalTarget,
    /// Linearised natural frequency of the mode after calibration, Hz.
    pub natural_frequency_hz: f64,
    /// Modal damping ratio of the mode after calibration.
    pub damping_ratio: f64,
    /// What was changed.
    pub fitted: Vec<FittedValue>,
    /// Alternations between the frequency and the damping fits.
    pub iterations: usize,
}

fn mode_of(m: &Machine, t: &ModalTarget) -> Result<(f64, f64), MachineError> {
    let d = Derived::new(m)?;
    let modal = d.modal(m, t.nut_position_m)?;
    let f = *modal
        .natural_frequencies_hz
        .get(t.mode)
        .ok_or(MachineError::Derivation {
            what: "the calibration target",
            why: format!("the machine has no mode {}", t.mode + 1),
        })?;
    Ok((f, modal.damping_ratios[t.mode]))
}

/// Bracket a root of `g` (in log space) by expanding [−w, w] around 0 until the signs
/// differ or `g` stops being finite, then solve it by Brent's method.
fn log_root<G: FnMut(f64) -> f64>(mut g: G, what: &'static str) -> Result<f64, MachineError> {
    let (mut lo, mut hi) = (-0.5f64, 0.5f64);
    for _ in 0..12 {
        let (a, b) = (g(lo), g(hi));
        if a.is_finite() && b.is_finite() && a.signum() != b.signum() {
            return brent(&mut g, lo, hi, 1e-14).map_err(root_err(what));
        }
        let (nlo, nhi) = (lo * 2.0, hi * 2.0);
        if g(nlo).is_finite() {
            lo = nlo;
        }
        if g(nhi).is_finite() {
            hi = nhi;
        }
    }
    Err(MachineError::Derivation {
        what,
        why: "no value within a factor of e^64 reaches the target".into(),
    })
}

fn root_err(what: &'static str) -> impl Fn(crate::numeric::roots::RootError) -> MachineError {
    move |e| MachineError::Derivation {
        what,
        why: format!("no value reaches the target ({e})"),
    }
}

/// Fit `params` of `machine` so that its mode matches `target`.
///
/// # Errors
/// [`MachineError`] for an invalid combination of parameters, a target outside reach, or a
/// machine that cannot be linearised.
pub fn calibrate(
    machine: &Machine,
    target: &ModalTarget,
    params: &[FitParameter],
) -> Result<Calibration, MachineError> {
    let has = |p| params.contains(&p);
    if has(FitParameter::Stiffness) && has(FitParameter::NutMass) {
        return Err(MachineError::Derivation {
            what: "the calibration",
            why: "one natural frequency fixes one of stiffness and nut-mass, not both".into(),
        });
    }
    if params.is_empty() {
        return Err(MachineError::Derivation {
            what: "the calibration",
            why: "nothing to fit (--fit stiffness,damping for example)".into(),
        });
    }
    if has(FitParameter::Damping) && target.damping_ratio.is_none() {
        return Err(MachineError::Derivation {
            what: "the calibration",
            why: "fitting damping needs a damping ratio (--damping-ratio or --half-power)".into(),
        });
    }
    let ft = target.natural_frequency_hz;
    if !(ft.is_finite() && ft > 0.0) {
        return Err(MachineError::OutOfRange {
            field: "--natural-frequency",
            value: ft,
            expected: "a frequency > 0 Hz",
        });
    }
    if let Some(z) = target.damping_ratio {
        if !(z.is_finite() && z > 0.0 && z < 1.0) {
            return Err(MachineError::OutOfRange {
                field: "damping ratio",
                value: z,
                expected: "a ratio in (0, 1)",
            });
        }
    }
    let mut m = machine.clone();
    m.validate()?;
    // Damping as explicit coefficients, so that a common factor can scale them.
    let d0 = Derived::new(&m)?;
    let c0 = [d0.c_b_ns_per_m, d0.c_s_ns_per_m, d0.c_n_ns_per_m];
    let (kb0, kn0, mn0) = (
        m.bearing.stiffness_factor,
        m.nut.stiffness_factor,
        m.nut.mass_kg,
    );
    let mut stiff = 1.0f64;
    let mut mass = mn0;
    let mut damp = 1.0f64;
    let apply = |m: &mut Machine, stiff: f64, mass: f64, damp: f64| {
        m.bearing.stiffness_factor = kb0 * stiff;
        m.nut.stiffness_factor = kn0 * stiff;
        m.nut.mass_kg = mass;
        if has(FitParameter::Damping) {
            m.damping.bearing_ns_per_m = Some(c0[0] * damp);
            m.damping.screw_ns_per_m = Some(c0[1] * damp);
            m.damping.nut_ns_per_m = Some(c0[2] * damp);
        }
    };
    let mut iterations = 0;
    for it in 0..20 {
        iterations = it + 1;
        if has(FitParameter::Stiffness) {
            let g = |ls: f64| {
                let mut t = m.clone();
                apply(&mut t, ls.exp(), mass, damp);
                mode_of(&t, target).map(|(f, _)| f - ft).unwrap_or(f64::NAN)
            };
            stiff = log_root(g, "the stiffness factor")?.exp();
        }
        if has(FitParameter::NutMass) {
            let g = |lm: f64| {
                let mut t = m.clone();
                apply(&mut t, stiff, lm.exp(), damp);
                mode_of(&t, target).map(|(f, _)| f - ft).unwrap_or(f64::NAN)
            };
            mass = mn0 * log_root(|l| g(mn0.ln() + l), "the nut mass")?.exp();
        }
        if let (true, Some(zt)) = (has(FitParameter::Damping), target.damping_ratio) {
            let g = |ld: f64| {
                let mut t = m.clone();
                apply(&mut t, stiff, mass, ld.exp());
                mode_of(&t, target).map(|(_, z)| z - zt).unwrap_or(f64::NAN)
            };
            damp = log_root(g, "the damping factor")?.exp();
        }
        let mut t = m.clone();
        apply(&mut t, stiff, mass, damp);
        let (f, z) = mode_of(&t, target)?;
        let f_ok = !(has(FitParameter::Stiffness) || has(FitParameter::NutMass))
            || (f - ft).abs() < 1e-9 * ft;
        let z_ok = target
            .damping_ratio
            .is_none_or(|zt| !has(FitParameter::Damping) || (z - zt).abs() < 1e-9 * zt);
        if f_ok && z_ok {
            break;
        }
    }
    apply(&mut m, stiff, mass, damp);
    m.validate()?;
    let (f, z) = mode_of(&m, target)?;
    let mut fitted = vec![];
    if has(FitParameter::Stiffness) {
        fitted.push(FittedValue {
            parameter: FitParameter::Stiffness,
            before: 1.0,
            after: stiff,
        });
    }
    if has(FitParameter::NutMass) {
        fitted.push(FittedValue {
            parameter: FitParameter::NutMass,
            before: mn0,
            after: mass,
        });
    }
    if has(FitParameter::Damping) {
        fitted.push(FittedValue {
            parameter: FitParameter::Damping,
            before: 1.0,
            after: damp,
        });
    }
    m.name = format!(
        "{} — calibrated to mode {} at {} Hz{}",
        machine.name,
        target.mode + 1,
        ft,
        target
            .damping_ratio
            .map(|z| format!(", ζ = {z:.5}"))
            .unwrap_or_default()
    );
    Ok(Calibration {
        machine: m,
        target: *target,
        natural_frequency_hz: f,
        damping_ratio: z,
        fitted,
        iterations,
    })
}

/// Peak frequency and half-power damping of a measured FRF magnitude curve (frequencies
/// ascending): the peak refined by a parabola through the three highest points, the
/// half-power points by linear interpolation.
///
/// # Errors
/// [`MachineError::Derivation`] when there is no interior peak or the curve does not fall
/// to 1/√2 of it on both sides.
pub fn frf_modal(freq_hz: &[f64], amplitude: &[f64]) -> Result<(f64, f64), MachineError> {
    let bad = |why: &str| MachineError::Derivation {
        what: "modal data from the FRF",
        why: why.to_string(),
    };
    if freq_hz.len() != amplitude.len() || freq_hz.len() < 5 {
        return Err(bad("need at least 5 (frequency, amplitude) rows"));
    }
    let (k, &peak) = amplitude
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .ok_or_else(|| bad("empty curve"))?;
    if k == 0 || k + 1 == amplitude.len() {
        return Err(bad(
            "the largest amplitude is at the curve's end: no interior peak",
        ));
    }
    let (y0, y1, y2) = (amplitude[k - 1], peak, amplitude[k + 1]);
    let denom = y0 - 2.0 * y1 + y2;
    let shift = if denom != 0.0 {
        0.5 * (y0 - y2) / denom
    } else {
        0.0
    };
    let df = 0.5 * (freq_hz[k + 1] - freq_hz[k - 1]);
    let f_peak = freq_hz[k] + shift.clamp(-1.0, 1.0) * df;
    let half = peak / std::f64::consts::SQRT_2;
    let mut left = None;
    for i in (0..k).rev() {
        if amplitude[i] < half {
            let t = (half - amplitude[i]) / (amplitude[i + 1] - amplitude[i]);
            left = Some(freq_hz[i] + t * (freq_hz[i + 1] - freq_hz[i]));
            break;
        }
    }
    let mut right = None;
    for i in k + 1..amplitude.len() {
        if amplitude[i] < half {
            let t = (amplitude[i - 1] - half) / (amplitude[i - 1] - amplitude[i]);
            right = Some(freq_hz[i - 1] + t * (freq_hz[i] - freq_hz[i - 1]));
            break;
        }
    }
    match (left, right) {
        (Some(a), Some(b)) => Ok((f_peak, half_power_damping(a, b, f_peak))),
        _ => Err(bad(
            "the curve does not fall to 1/√2 of its peak on both sides",
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// MODEL.md item 10: Eq 30 on the paper's band gives 0.0499.
    #[test]
    fn paper_half_power_band() {
        let z = half_power_damping(255.31, 282.5, 272.7);
        assert!((z - 0.04985).abs() < 1e-4, "{z}");
    }

    /// The paper's impact test, fitted by stiffness and damping, with and without the
    /// worktable: the mode lands on 272.7 Hz and ζ = 0.0499 to round-off.
    #[test]
    fn calibrates_to_the_impact_test() {
        for worktable in [false, true] {
            let mut m = Machine::liu2023();
            m.nut.worktable_mounted = worktable;
            let target = ModalTarget {
                natural_frequency_hz: 272.7,
                damping_ratio: Some(half_power_damping(255.31, 282.5, 272.7)),
                mode: 0,
                nut_position_m: 0.4,
            };
            let c = calibrate(
                &m,
                &target,
                &[FitParameter::Stiffness, FitParameter::Damping],
            )
            .unwrap();
            assert!(
                (c.natural_frequency_hz - 272.7).abs() < 1e-6,
                "{}",
                c.natural_frequency_hz
            );
            assert!((c.damping_ratio - target.damping_ratio.unwrap()).abs() < 1e-8);
            // Without the worktable the model is too stiff (462 Hz): the factor drops;
            // with it too soft (200 Hz): it rises (MODEL.md item 11).
            let s = c.fitted[0].after;
            assert!(if worktable { s > 1.0 } else { s < 1.0 }, "{s}");
            // Round trip through TOML.
            let back = Machine::from_toml_str(&c.machine.to_toml(), "calibrated").unwrap();
            assert_eq!(back, c.machine);
        }
    }

    /// An FRF of a single-degree-of-freedom oscillator gives back its ζ and f_n.
    #[test]
    fn frf_of_a_known_oscillator() {
        let (fn_hz, z) = (272.7, 0.05);
        let f: Vec<f64> = (0..2001).map(|k| 200.0 + 0.05 * k as f64).collect();
        let a: Vec<f64> = f
            .iter()
            .map(|&x| {
                let r = x / fn_hz;
                1.0 / ((1.0 - r * r).powi(2) + (2.0 * z * r).powi(2)).sqrt()
            })
            .collect();
        let (fp, zp) = frf_modal(&f, &a).unwrap();
        // Peak of |H| at fn·sqrt(1 − 2ζ²); half-power ζ accurate to O(ζ²).
        assert!(
            (fp - fn_hz * (1.0 - 2.0 * z * z).sqrt()).abs() < 0.01,
            "{fp}"
        );
        assert!((zp - z).abs() < 0.003, "{zp}");
    }

    #[test]
    fn rejects_underdetermined_fits() {
        let t = ModalTarget {
            natural_frequency_hz: 272.7,
            damping_ratio: None,
            mode: 0,
            nut_position_m: 0.4,
        };
        let m = Machine::liu2023();
        assert!(calibrate(&m, &t, &[FitParameter::Stiffness, FitParameter::NutMass]).is_err());
        assert!(calibrate(&m, &t, &[FitParameter::Damping]).is_err());
    }
}
