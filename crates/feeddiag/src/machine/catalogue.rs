//! A catalogue of bearings by name: the paper's, and those of the CWRU and MFPT rigs.

use serde::Serialize;

use super::geometry::BearingGeometry;

const INCH_M: f64 = 0.0254;

/// A named bearing of the catalogue.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CatalogueEntry {
    /// Name used on the command line (`--bearing NAME`).
    pub name: &'static str,
    /// Where the bearing is used and where its data come from.
    pub description: &'static str,
    /// Its geometry (SI units).
    pub geometry: BearingGeometry,
}

/// Every bearing of the catalogue, in a fixed order.
pub fn catalogue() -> [CatalogueEntry; 4] {
    [
        CatalogueEntry {
            name: "ntn-7206",
            description: "NTN 7206 angular-contact support bearing of the paper's ball screw (Liu et al. 2023, Table 1)",
            geometry: BearingGeometry {
                rolling_elements: 13,
                ball_diameter_m: 8.8e-3,
                pitch_diameter_m: 46e-3,
                contact_angle_rad: 40f64.to_radians(),
            },
        },
        CatalogueEntry {
            name: "skf-6205",
            description: "SKF 6205-2RS JEM deep-groove ball bearing, CWRU drive end",
            geometry: BearingGeometry {
                rolling_elements: 9,
                ball_diameter_m: 7.940e-3,
                pitch_diameter_m: 39.04e-3,
                contact_angle_rad: 0.0,
            },
        },
        CatalogueEntry {
            name: "skf-6203",
            description: "SKF 6203-2RS JEM deep-groove ball bearing, CWRU fan end",
            geometry: BearingGeometry {
                rolling_elements: 8,
                ball_diameter_m: 0.2656 * INCH_M,
                pitch_diameter_m: 1.122 * INCH_M,
                contact_angle_rad: 0.0,
            },
        },
        CatalogueEntry {
            name: "mfpt-nice",
            description: "NICE bearing of the MFPT fault data set test rig",
            geometry: BearingGeometry {
                rolling_elements: 8,
                ball_diameter_m: 0.235 * INCH_M,
                pitch_diameter_m: 1.245 * INCH_M,
                contact_angle_rad: 0.0,
            },
        },
    ]
}

/// The bearing called `name` (case-insensitive; `_` and `-` alike).
pub fn lookup(name: &str) -> Option<CatalogueEntry> {
    let want = name.trim().to_ascii_lowercase().replace('_', "-");
    catalogue().into_iter().find(|e| e.name == want)
}

/// The catalogue's names, comma-separated, for messages.
pub fn names() -> String {
    catalogue()
        .iter()
        .map(|e| e.name)
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn multiples(name: &str) -> [f64; 4] {
        let f = lookup(name).unwrap().geometry.fault_frequencies(1.0);
        [f.bpfo_hz, f.bpfi_hz, f.ftf_hz, f.bsf_hz]
    }

    /// CWRU's published multiples of shaft speed for the fan-end 6203.
    #[test]
    fn skf_6203_matches_cwru() {
        let [o, i, c, b] = multiples("skf-6203");
        assert!((o - 3.0530).abs() < 1e-3, "{o}");
        assert!((i - 4.9469).abs() < 1e-3, "{i}");
        assert!((c - 0.3817).abs() < 1e-4, "{c}");
        assert!((b - 1.9943).abs() < 1e-3, "{b}");
    }

    #[test]
    fn skf_6205_matches_cwru() {
        let [o, i, c, b] = multiples("SKF_6205");
        assert!((o - 3.5848).abs() < 2e-3 && (i - 5.4152).abs() < 2e-3);
        assert!((c - 0.39828).abs() < 2e-4 && (b - 2.357).abs() < 2e-3);
    }

    /// The MFPT data set's README: BPFO 3.245, BPFI 4.755, FTF 0.4056, BSF 2.555.
    #[test]
    fn mfpt_nice_matches_its_readme() {
        let [o, i, c, b] = multiples("mfpt-nice");
        assert!(
            (o - 3.245).abs() < 2e-3 && (i - 4.755).abs() < 2e-3,
            "{o} {i}"
        );
        assert!(
            (c - 0.4056).abs() < 2e-4 && (b - 2.555).abs() < 3e-3,
            "{c} {b}"
        );
    }

    #[test]
    fn ntn_7206_gives_the_paper_bpfo() {
        let g = lookup("ntn-7206").unwrap().geometry;
        let f = g.fault_frequencies(16.0 / (2.0 * std::f64::consts::PI));
        assert!((f.bpfo_hz - 14.126).abs() < 5e-4);
        assert!(lookup("nope").is_none());
        assert_eq!(names(), "ntn-7206, skf-6205, skf-6203, mfpt-nice");
    }
}
