//! The machine: geometry, materials, masses and damping of the feed system (the paper's
//! Tables 1–2 and MODEL.md's defaults), read from and written to TOML, validated, and the
//! quantities derived from it ([`derived`]).
//!
//! Every field carries its unit in its name. [`Machine::liu2023`] is the paper's machine
//! and the default; `signatures/liu2023/machine.toml` is the same machine as a file.

use std::path::Path;

use serde::{Deserialize, Serialize};

pub mod calibrate;
pub mod catalogue;
pub mod derived;
pub mod geometry;
pub mod hertz;

pub use derived::{Derived, Modal};

/// The double-row angular-contact support bearing (Table 1; conformities from MODEL.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupportBearing {
    /// Catalogue designation (informational).
    pub designation: String,
    /// Inner raceway diameter d_bi, mm (Table 1: 37.190).
    pub inner_race_diameter_mm: f64,
    /// Outer raceway diameter d_bo, mm (Table 1: 54.981); sets the defect span (Eqs 12–13).
    pub outer_race_diameter_mm: f64,
    /// Ball diameter d_b, mm (Table 1: 8.8).
    pub ball_diameter_mm: f64,
    /// Pitch diameter d_bm, mm (Table 1: 46).
    pub pitch_diameter_mm: f64,
    /// Balls per row, Z = N_b (Table 1: 13).
    pub balls_per_row: u32,
    /// Initial contact angle α0, degrees (Table 1: 40).
    pub contact_angle_deg: f64,
    /// Inner raceway conformity f_i = r_i/d_b (MODEL.md: 0.52).
    pub inner_conformity: f64,
    /// Outer raceway conformity f_o = r_o/d_b (MODEL.md: 0.53).
    pub outer_conformity: f64,
    /// Axial preload carried by each row at x_b = 0, N (Table 1: 290).
    pub preload_n: f64,
    /// Mass m_b of the bearing inner race assembly, kg (Table 1: 0.397).
    pub mass_kg: f64,
    /// Young's modulus of balls and rings, GPa (Table 1: 206).
    pub youngs_modulus_gpa: f64,
    /// Poisson's ratio of balls and rings (Table 1: 0.3).
    pub poisson_ratio: f64,
    /// Multiplier on the Hertz constant K_b (1 = Harris theory); a calibration handle.
    pub stiffness_factor: f64,
}

/// The screw shaft (Table 2; Eq 26 constants from MODEL.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScrewShaft {
    /// Pitch-circle diameter of the ball screw d_n, mm (Table 2: 42).
    pub pitch_diameter_mm: f64,
    /// Lead P, mm (Table 2: 16).
    pub lead_mm: f64,
    /// Length of the screw shaft, m (Table 2: 0.8).
    pub length_m: f64,
    /// Mass m_s, kg (Table 2: 10.6).
    pub mass_kg: f64,
    /// Young's modulus E in Eq 26, GPa (MODEL.md: 206).
    pub youngs_modulus_gpa: f64,
    /// Shear modulus G in Eq 26, GPa (Table 2: 79.2).
    pub shear_modulus_gpa: f64,
    /// Diameter d in Eq 26, mm (MODEL.md: d = d_n = 42, as printed).
    pub stiffness_diameter_mm: f64,
    /// Distance X0 from the support bearing to the nut at t = 0, m (MODEL.md: 0.4).
    pub nut_start_m: f64,
}

/// The preloaded ball nut and what it carries (Table 2; conformities from MODEL.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Nut {
    /// Ball diameter D_w, mm (Table 2: 7.144).
    pub ball_diameter_mm: f64,
    /// Initial contact angle γ0, degrees (Table 2: 45).
    pub contact_angle_deg: f64,
    /// Screw-groove conformity f_s (MODEL.md: 0.55).
    pub screw_conformity: f64,
    /// Nut-groove conformity f_n (MODEL.md: 0.55).
    pub nut_conformity: f64,
    /// Loaded balls in each of the two nut sections, N_s (MODEL.md: 23).
    pub loaded_balls_per_section: u32,
    /// Axial preload carried by each section at x_n = 0, N (Table 2: 1690).
    pub preload_n: f64,
    /// Mass of the nut m_n, kg (Table 2: 5.3).
    pub mass_kg: f64,
    /// Mass of the worktable m_w, kg (Table 2: 58).
    pub worktable_mass_kg: f64,
    /// Whether the worktable rides on the nut (the paper's experiment): the nut equation's
    /// mass becomes m_n + m_w, and its damping follows.
    pub worktable_mounted: bool,
    /// Young's modulus of balls, screw and nut, GPa (206).
    pub youngs_modulus_gpa: f64,
    /// Poisson's ratio (0.3).
    pub poisson_ratio: f64,
    /// Multiplier on the Hertz constant K_n (1 = Harris theory); a calibration handle.
    pub stiffness_factor: f64,
}

/// Viscous damping of the three equations (Eq 29).
///
/// By default c = 4π·ζ·f0·m for each equation's mass (the paper's literal reading,
/// MODEL.md "damping"); any coefficient given explicitly overrides its formula.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Damping {
    /// Damping ratio ζ (the paper reports 0.0997; MODEL.md item 10).
    pub damping_ratio: f64,
    /// Reference natural frequency f0, Hz (the paper's impact test: 272.7).
    pub reference_frequency_hz: f64,
    /// c_B on the bearing, N·s/m, overriding 4πζf0·m_b.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bearing_ns_per_m: Option<f64>,
    /// c_S of the screw shaft, N·s/m, overriding 4πζf0·m_s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub screw_ns_per_m: Option<f64>,
    /// c_N of the nut, N·s/m, overriding 4πζf0·m_n.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nut_ns_per_m: Option<f64>,
}

/// A complete feed-system description.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Machine {
    /// Free-text name.
    pub name: String,
    /// Support bearing (DRACBB).
    pub bearing: SupportBearing,
    /// Screw shaft.
    pub screw: ScrewShaft,
    /// Ball nut.
    pub nut: Nut,
    /// Damping.
    pub damping: Damping,
}

impl Default for Machine {
    fn default() -> Self {
        Machine::liu2023()
    }
}

/// A machine description that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MachineError {
    /// A field outside its physical range.
    #[error("machine field `{field}` = {value}: expected {expected}")]
    OutOfRange {
        /// Dotted field name, as in the TOML file.
        field: &'static str,
        /// The value given.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
    /// Two fields that contradict each other.
    #[error("machine fields `{field}` and `{other}`: {why}")]
    Inconsistent {
        /// First field.
        field: &'static str,
        /// Second field.
        other: &'static str,
        /// Why they do not fit.
        why: String,
    },
    /// The file could not be read.
    #[error("cannot read machine file '{path}': {message}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        message: String,
    },
    /// The file is not a valid machine description (syntax, a misspelt or missing field).
    #[error("machine file '{path}': {message}")]
    Parse {
        /// The file.
        path: String,
        /// The TOML parser's message, which names the field and line.
        message: String,
    },
    /// A derived quantity could not be computed.
    #[error("machine: cannot derive {what}: {why}")]
    Derivation {
        /// What was being derived.
        what: &'static str,
        /// Why it failed.
        why: String,
    },
}

impl Machine {
    /// The paper's machine (Liu et al. 2023, Tables 1–2) with MODEL.md's defaults for
    /// what the paper omits.
    pub fn liu2023() -> Self {
        Machine {
            name: "Liu et al. 2023 ball-screw feed system (NTN 7206BDB, THK SBN4016)".into(),
            bearing: SupportBearing {
                designation: "NTN 7206BDB".into(),
                inner_race_diameter_mm: 37.190,
                outer_race_diameter_mm: 54.981,
                ball_diameter_mm: 8.8,
                pitch_diameter_mm: 46.0,
                balls_per_row: 13,
                contact_angle_deg: 40.0,
                inner_conformity: 0.52,
                outer_conformity: 0.53,
                preload_n: 290.0,
                mass_kg: 0.397,
                youngs_modulus_gpa: 206.0,
                poisson_ratio: 0.3,
                stiffness_factor: 1.0,
            },
            screw: ScrewShaft {
                pitch_diameter_mm: 42.0,
                lead_mm: 16.0,
                length_m: 0.8,
                mass_kg: 10.6,
                youngs_modulus_gpa: 206.0,
                shear_modulus_gpa: 79.2,
                stiffness_diameter_mm: 42.0,
                nut_start_m: 0.4,
            },
            nut: Nut {
                ball_diameter_mm: 7.144,
                contact_angle_deg: 45.0,
                screw_conformity: 0.55,
                nut_conformity: 0.55,
                loaded_balls_per_section: 23,
                preload_n: 1690.0,
                mass_kg: 5.3,
                worktable_mass_kg: 58.0,
                worktable_mounted: false,
                youngs_modulus_gpa: 206.0,
                poisson_ratio: 0.3,
                stiffness_factor: 1.0,
            },
            damping: Damping {
                damping_ratio: 0.0997,
                reference_frequency_hz: 272.7,
                bearing_ns_per_m: None,
                screw_ns_per_m: None,
                nut_ns_per_m: None,
            },
        }
    }

    /// Parse a machine from TOML text; `source` names it in messages. Unknown (misspelt)
    /// and missing fields are errors; the machine is validated.
    ///
    /// # Errors
    /// [`MachineError::Parse`] or the first validation failure.
    pub fn from_toml_str(text: &str, source: &str) -> Result<Self, MachineError> {
        let m: Machine = toml::from_str(text).map_err(|e| MachineError::Parse {
            path: source.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        m.validate()?;
        Ok(m)
    }

    /// Read and validate a machine file (at most
    /// [`MAX_SPEC_FILE_BYTES`](crate::limits::MAX_SPEC_FILE_BYTES): a machine description
    /// is a few kilobytes).
    ///
    /// # Errors
    /// [`MachineError::Io`] (a larger file included), [`MachineError::Parse`] or a
    /// validation failure.
    pub fn load(path: &Path) -> Result<Self, MachineError> {
        let text = crate::limits::read_to_string_bounded(
            path,
            crate::limits::MAX_SPEC_FILE_BYTES,
            "a machine description",
        )
        .map_err(|e| MachineError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Machine::from_toml_str(&text, &path.display().to_string())
    }

    /// The machine as TOML.
    pub fn to_toml(&self) -> String {
        // Serialising plain structs of numbers, strings and booleans cannot fail.
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// Mass carried by the nut equation, kg: m_n, plus m_w when the worktable is mounted.
    pub fn nut_equation_mass_kg(&self) -> f64 {
        if self.nut.worktable_mounted {
            self.nut.mass_kg + self.nut.worktable_mass_kg
        } else {
            self.nut.mass_kg
        }
    }

    /// Kinematic geometry of the support bearing.
    pub fn bearing_geometry(&self) -> geometry::BearingGeometry {
        geometry::BearingGeometry {
            rolling_elements: self.bearing.balls_per_row,
            ball_diameter_m: self.bearing.ball_diameter_mm * 1e-3,
            pitch_diameter_m: self.bearing.pitch_diameter_mm * 1e-3,
            contact_angle_rad: self.bearing.contact_angle_deg.to_radians(),
        }
    }

    /// Feed speed V = ω_n·P/(2π), m/s, at motor speed `motor_rad_s` (MODEL.md item 1).
    pub fn feed_speed_m_s(&self, motor_rad_s: f64) -> f64 {
        motor_rad_s * self.screw.lead_mm * 1e-3 / (2.0 * std::f64::consts::PI)
    }

    /// Check every field against its physical range and the fields against each other.
    ///
    /// # Errors
    /// The first [`MachineError`] found, naming the field.
    pub fn validate(&self) -> Result<(), MachineError> {
        let b = &self.bearing;
        let s = &self.screw;
        let n = &self.nut;
        let d = &self.damping;
        positive("bearing.inner_race_diameter_mm", b.inner_race_diameter_mm)?;
        positive("bearing.outer_race_diameter_mm", b.outer_race_diameter_mm)?;
        positive("bearing.ball_diameter_mm", b.ball_diameter_mm)?;
        positive("bearing.pitch_diameter_mm", b.pitch_diameter_mm)?;
        count("bearing.balls_per_row", b.balls_per_row, 3, 200)?;
        angle("bearing.contact_angle_deg", b.contact_angle_deg)?;
        conformity("bearing.inner_conformity", b.inner_conformity)?;
        conformity("bearing.outer_conformity", b.outer_conformity)?;
        positive("bearing.preload_n", b.preload_n)?;
        positive("bearing.mass_kg", b.mass_kg)?;
        positive("bearing.youngs_modulus_gpa", b.youngs_modulus_gpa)?;
        poisson("bearing.poisson_ratio", b.poisson_ratio)?;
        factor("bearing.stiffness_factor", b.stiffness_factor)?;
        if b.ball_diameter_mm >= b.pitch_diameter_mm {
            return Err(MachineError::Inconsistent {
                field: "bearing.ball_diameter_mm",
                other: "bearing.pitch_diameter_mm",
                why: "the ball must be smaller than the pitch diameter".into(),
            });
        }
        if b.inner_race_diameter_mm >= b.outer_race_diameter_mm {
            return Err(MachineError::Inconsistent {
                field: "bearing.inner_race_diameter_mm",
                other: "bearing.outer_race_diameter_mm",
                why: "the inner raceway must be smaller than the outer".into(),
            });
        }
        // The balls' centres lie between the raceways (d_bm ≈ (d_bi + d_bo)/2).
        if !(b.inner_race_diameter_mm < b.pitch_diameter_mm
            && b.pitch_diameter_mm < b.outer_race_diameter_mm)
        {
            return Err(MachineError::Inconsistent {
                field: "bearing.pitch_diameter_mm",
                other: "bearing.inner_race_diameter_mm",
                why: format!(
                    "the pitch circle ({} mm) must lie between the raceways ({} and {} mm)",
                    b.pitch_diameter_mm, b.inner_race_diameter_mm, b.outer_race_diameter_mm
                ),
            });
        }
        let balls_arc = f64::from(b.balls_per_row) * b.ball_diameter_mm;
        if balls_arc >= std::f64::consts::PI * b.pitch_diameter_mm {
            return Err(MachineError::Inconsistent {
                field: "bearing.balls_per_row",
                other: "bearing.ball_diameter_mm",
                why: format!(
                    "{} balls of {} mm do not fit on a {} mm pitch circle",
                    b.balls_per_row, b.ball_diameter_mm, b.pitch_diameter_mm
                ),
            });
        }
        positive("screw.pitch_diameter_mm", s.pitch_diameter_mm)?;
        positive("screw.lead_mm", s.lead_mm)?;
        if s.pitch_diameter_mm > 1000.0 {
            return Err(MachineError::OutOfRange {
                field: "screw.pitch_diameter_mm",
                value: s.pitch_diameter_mm,
                expected: "a ball screw's pitch diameter in mm (at most 1000; Table 2: 42)",
            });
        }
        if s.lead_mm >= std::f64::consts::PI * s.pitch_diameter_mm {
            return Err(MachineError::Inconsistent {
                field: "screw.lead_mm",
                other: "screw.pitch_diameter_mm",
                why: format!(
                    "a lead of {} mm on a {} mm pitch circle is a helix steeper than 45°: no ball screw",
                    s.lead_mm, s.pitch_diameter_mm
                ),
            });
        }
        positive("screw.length_m", s.length_m)?;
        positive("screw.mass_kg", s.mass_kg)?;
        positive("screw.youngs_modulus_gpa", s.youngs_modulus_gpa)?;
        positive("screw.shear_modulus_gpa", s.shear_modulus_gpa)?;
        positive("screw.stiffness_diameter_mm", s.stiffness_diameter_mm)?;
        positive("screw.nut_start_m", s.nut_start_m)?;
        if s.nut_start_m >= s.length_m {
            return Err(MachineError::Inconsistent {
                field: "screw.nut_start_m",
                other: "screw.length_m",
                why: format!(
                    "the nut starts at {} m, at or past the screw's end at {} m",
                    s.nut_start_m, s.length_m
                ),
            });
        }
        positive("nut.ball_diameter_mm", n.ball_diameter_mm)?;
        angle("nut.contact_angle_deg", n.contact_angle_deg)?;
        conformity("nut.screw_conformity", n.screw_conformity)?;
        conformity("nut.nut_conformity", n.nut_conformity)?;
        count(
            "nut.loaded_balls_per_section",
            n.loaded_balls_per_section,
            1,
            10_000,
        )?;
        positive("nut.preload_n", n.preload_n)?;
        positive("nut.mass_kg", n.mass_kg)?;
        non_negative("nut.worktable_mass_kg", n.worktable_mass_kg)?;
        positive("nut.youngs_modulus_gpa", n.youngs_modulus_gpa)?;
        poisson("nut.poisson_ratio", n.poisson_ratio)?;
        factor("nut.stiffness_factor", n.stiffness_factor)?;
        if n.ball_diameter_mm >= s.pitch_diameter_mm {
            return Err(MachineError::Inconsistent {
                field: "nut.ball_diameter_mm",
                other: "screw.pitch_diameter_mm",
                why: "the nut's balls must be smaller than the screw's pitch diameter".into(),
            });
        }
        if !(d.damping_ratio.is_finite() && (0.0..1.0).contains(&d.damping_ratio)) {
            return Err(MachineError::OutOfRange {
                field: "damping.damping_ratio",
                value: d.damping_ratio,
                expected: "a ratio in [0, 1)",
            });
        }
        positive("damping.reference_frequency_hz", d.reference_frequency_hz)?;
        for (field, v) in [
            ("damping.bearing_ns_per_m", d.bearing_ns_per_m),
            ("damping.screw_ns_per_m", d.screw_ns_per_m),
            ("damping.nut_ns_per_m", d.nut_ns_per_m),
        ] {
            if let Some(v) = v {
                non_negative(field, v)?;
            }
        }
        Ok(())
    }
}

/// A correction factor on a Hertz constant: within three orders of magnitude of the
/// theory's 1 (a frequency 30 times off), else the "correction" is a different machine.
fn factor(field: &'static str, value: f64) -> Result<(), MachineError> {
    if value.is_finite() && (1e-3..=1e3).contains(&value) {
        Ok(())
    } else {
        Err(MachineError::OutOfRange {
            field,
            value,
            expected: "a correction factor in [0.001, 1000]",
        })
    }
}

fn positive(field: &'static str, value: f64) -> Result<(), MachineError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(MachineError::OutOfRange {
            field,
            value,
            expected: "a finite value > 0",
        })
    }
}

fn non_negative(field: &'static str, value: f64) -> Result<(), MachineError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(MachineError::OutOfRange {
            field,
            value,
            expected: "a finite value >= 0",
        })
    }
}

fn conformity(field: &'static str, value: f64) -> Result<(), MachineError> {
    // r/d ≤ 0.5 would make the groove tighter than the ball; ≥ 1 is no groove at all.
    if value.is_finite() && value > 0.5 && value < 1.0 {
        Ok(())
    } else {
        Err(MachineError::OutOfRange {
            field,
            value,
            expected: "a conformity r/d in (0.5, 1.0)",
        })
    }
}

fn angle(field: &'static str, value: f64) -> Result<(), MachineError> {
    if value.is_finite() && value > 0.0 && value < 90.0 {
        Ok(())
    } else {
        Err(MachineError::OutOfRange {
            field,
            value,
            expected: "a contact angle in (0, 90) degrees",
        })
    }
}

fn poisson(field: &'static str, value: f64) -> Result<(), MachineError> {
    if value.is_finite() && value > 0.0 && value < 0.5 {
        Ok(())
    } else {
        Err(MachineError::OutOfRange {
            field,
            value,
            expected: "a Poisson's ratio in (0, 0.5)",
        })
    }
}

fn count(field: &'static str, value: u32, lo: u32, hi: u32) -> Result<(), MachineError> {
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(MachineError::OutOfRange {
            field,
            value: f64::from(value),
            expected: "a count in the physical range (3..=200 balls per bearing row, 1..=10000 per nut section)",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_round_trips_through_toml() {
        let m = Machine::liu2023();
        m.validate().unwrap();
        let text = m.to_toml();
        let back = Machine::from_toml_str(&text, "test").unwrap();
        assert_eq!(m, back);
    }

    #[test]
    fn shipped_file_is_the_default() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../signatures/liu2023/machine.toml"
        );
        let m = Machine::load(Path::new(path)).unwrap();
        assert_eq!(m, Machine::liu2023());
    }

    #[test]
    fn misspelt_field_is_named() {
        let text = Machine::liu2023()
            .to_toml()
            .replace("mass_kg = 0.397", "mas_kg = 0.397");
        let e = Machine::from_toml_str(&text, "m.toml").unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("m.toml") && msg.contains("mas_kg"), "{msg}");
    }

    #[test]
    fn out_of_range_values_are_named() {
        let mut m = Machine::liu2023();
        m.bearing.mass_kg = -1.0;
        assert!(m
            .validate()
            .unwrap_err()
            .to_string()
            .contains("bearing.mass_kg"));
        let mut m = Machine::liu2023();
        m.bearing.outer_conformity = 0.5;
        assert!(m
            .validate()
            .unwrap_err()
            .to_string()
            .contains("outer_conformity"));
        let mut m = Machine::liu2023();
        m.nut.contact_angle_deg = 95.0;
        assert!(m
            .validate()
            .unwrap_err()
            .to_string()
            .contains("nut.contact_angle_deg"));
        let mut m = Machine::liu2023();
        m.screw.nut_start_m = 0.9;
        assert!(m
            .validate()
            .unwrap_err()
            .to_string()
            .contains("nut_start_m"));
        // Absurd geometry that every positive check lets through.
        for (edit, field) in [
            (
                (|m: &mut Machine| m.bearing.pitch_diameter_mm = 1e300) as fn(&mut Machine),
                "bearing.pitch_diameter_mm",
            ),
            (
                |m: &mut Machine| m.bearing.pitch_diameter_mm = 30.0,
                "bearing.pitch_diameter_mm",
            ),
            (
                |m: &mut Machine| m.screw.pitch_diameter_mm = 1e300,
                "screw.pitch_diameter_mm",
            ),
            (|m: &mut Machine| m.screw.lead_mm = 500.0, "screw.lead_mm"),
        ] {
            let mut m = Machine::liu2023();
            edit(&mut m);
            let e = m.validate().unwrap_err().to_string();
            assert!(e.contains(field), "{field}: {e}");
        }
    }
}
