//! Rolling-bearing kinematics: cage speed and the defect frequencies BPFO, BPFI, BSF, FTF.

use serde::{Deserialize, Serialize};

/// The geometry that fixes a rolling bearing's kinematics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BearingGeometry {
    /// Number of rolling elements per row, Z (Table 1: 13 for the NTN 7206).
    pub rolling_elements: u32,
    /// Rolling-element (ball) diameter d_b, m.
    pub ball_diameter_m: f64,
    /// Pitch diameter d_bm, m.
    pub pitch_diameter_m: f64,
    /// Contact angle α0, rad (0 for a deep-groove bearing under radial load).
    pub contact_angle_rad: f64,
}

/// Defect frequencies of a bearing at a shaft speed, Hz.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FaultFrequencies {
    /// Shaft speed, Hz.
    pub shaft_hz: f64,
    /// Ball-pass frequency of the outer race (Eq 34).
    pub bpfo_hz: f64,
    /// Ball-pass frequency of the inner race.
    pub bpfi_hz: f64,
    /// Ball spin frequency (one revolution of a ball about its own axis).
    pub bsf_hz: f64,
    /// Fundamental train (cage) frequency.
    pub ftf_hz: f64,
}

impl BearingGeometry {
    /// d_b·cosα0 / d_bm, the ratio that enters every kinematic frequency.
    pub fn ratio(&self) -> f64 {
        self.ball_diameter_m * self.contact_angle_rad.cos() / self.pitch_diameter_m
    }

    /// Cage angular speed ω_c for an inner race turning at `shaft_rad_s` and a fixed outer
    /// race, rad/s (Eq 7 with the initial contact angle α0, MODEL.md item 9).
    pub fn cage_speed_rad_s(&self, shaft_rad_s: f64) -> f64 {
        0.5 * shaft_rad_s * (1.0 - self.ratio())
    }

    /// Defect frequencies at a shaft speed in Hz (revolutions per second).
    /// BPFO = f·Z/2·(1 − d_b cosα/d_bm) is Eq 34.
    pub fn fault_frequencies(&self, shaft_hz: f64) -> FaultFrequencies {
        let r = self.ratio();
        let z = f64::from(self.rolling_elements);
        let ftf = 0.5 * shaft_hz * (1.0 - r);
        FaultFrequencies {
            shaft_hz,
            bpfo_hz: z * ftf,
            bpfi_hz: 0.5 * z * shaft_hz * (1.0 + r),
            bsf_hz: 0.5 * shaft_hz * self.pitch_diameter_m / self.ball_diameter_m * (1.0 - r * r),
            ftf_hz: ftf,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's NTN 7206 at 16 rad/s: BPFO 14.126 Hz (MODEL.md), ω_c 6.8276 rad/s.
    #[test]
    fn paper_bpfo_and_cage_speed() {
        let g = BearingGeometry {
            rolling_elements: 13,
            ball_diameter_m: 8.8e-3,
            pitch_diameter_m: 46e-3,
            contact_angle_rad: 40f64.to_radians(),
        };
        let f = g.fault_frequencies(16.0 / (2.0 * std::f64::consts::PI));
        assert!((f.bpfo_hz - 14.126).abs() < 5e-4, "{}", f.bpfo_hz);
        assert!((g.cage_speed_rad_s(16.0) - 6.8276).abs() < 5e-5);
    }

    /// CWRU's SKF 6205 multiples of shaft speed as the data set's README gives them.
    #[test]
    fn cwru_multiples() {
        let g = BearingGeometry {
            rolling_elements: 9,
            ball_diameter_m: 7.940e-3,
            pitch_diameter_m: 39.04e-3,
            contact_angle_rad: 0.0,
        };
        let f = g.fault_frequencies(1.0);
        assert!((f.bpfo_hz - 3.5848).abs() < 2e-3, "{}", f.bpfo_hz);
        assert!((f.bpfi_hz - 5.4152).abs() < 2e-3, "{}", f.bpfi_hz);
        assert!((f.ftf_hz - 0.39828).abs() < 2e-4);
        assert!((f.bsf_hz - 2.357).abs() < 2e-3, "{}", f.bsf_hz);
    }
}
