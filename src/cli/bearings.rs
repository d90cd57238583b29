//! `feeddiag bearings`: the bearing catalogue; and the bearing and speed flags that
//! `features` and `diagnose` share.

use anyhow::{bail, Result};
use serde::Serialize;

use feeddiag::machine::catalogue::{catalogue, lookup, names};
use feeddiag::machine::geometry::BearingGeometry;

/// List the bearings of the catalogue with their geometry and defect-frequency multiples.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Print one JSON document instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Which bearing: a catalogue name or an explicit geometry.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct BearingArgs {
    /// Bearing from the catalogue (`feeddiag bearings` lists them), e.g. `skf-6205`.
    #[arg(long, conflicts_with_all = ["balls", "ball_diameter", "pitch_diameter", "contact_angle"])]
    pub bearing: Option<String>,
    /// Explicit geometry: number of rolling elements.
    #[arg(long, requires_all = ["ball_diameter", "pitch_diameter"])]
    pub balls: Option<u32>,
    /// Explicit geometry: rolling-element diameter, mm.
    #[arg(long = "ball-diameter", requires = "balls")]
    pub ball_diameter: Option<f64>,
    /// Explicit geometry: pitch diameter, mm.
    #[arg(long = "pitch-diameter", requires = "balls")]
    pub pitch_diameter: Option<f64>,
    /// Explicit geometry: contact angle, degrees (default 0).
    #[arg(long = "contact-angle", requires = "balls")]
    pub contact_angle: Option<f64>,
}

impl BearingArgs {
    /// The bearing named or described, with its display name; `None` if neither given.
    ///
    /// # Errors
    /// An unknown name (listing the catalogue) or a geometry that is not physical.
    pub fn resolve(&self) -> Result<Option<(String, BearingGeometry)>> {
        if let Some(name) = &self.bearing {
            return match lookup(name) {
                Some(e) => Ok(Some((e.name.to_string(), e.geometry))),
                None => bail!(
                    "--bearing '{name}': not in the catalogue (expected one of: {})",
                    names()
                ),
            };
        }
        let (Some(z), Some(d), Some(p)) = (self.balls, self.ball_diameter, self.pitch_diameter)
        else {
            return Ok(None);
        };
        let angle = self.contact_angle.unwrap_or(0.0);
        if z == 0 {
            bail!("--balls 0 (expected at least one rolling element)");
        }
        if !(d.is_finite() && d > 0.0 && p.is_finite() && p > d) {
            bail!("--ball-diameter {d} mm, --pitch-diameter {p} mm (expected 0 < ball diameter < pitch diameter)");
        }
        if !(angle.is_finite() && (0.0..90.0).contains(&angle)) {
            bail!("--contact-angle {angle} (expected degrees in 0..90)");
        }
        let g = BearingGeometry {
            rolling_elements: z,
            ball_diameter_m: d * 1e-3,
            pitch_diameter_m: p * 1e-3,
            contact_angle_rad: angle.to_radians(),
        };
        Ok(Some((
            format!("custom ({z} × {d} mm, pitch {p} mm, {angle}°)"),
            g,
        )))
    }
}

/// The shaft-speed flags `features`, `diagnose` and `stream` share (one definition for
/// every command: [`super::common::SpeedArgs`]).
pub use super::common::SpeedArgs;

#[derive(Serialize)]
struct Row {
    name: &'static str,
    description: &'static str,
    rolling_elements: u32,
    ball_diameter_mm: f64,
    pitch_diameter_mm: f64,
    contact_angle_deg: f64,
    /// Defect frequencies as multiples of the shaft speed.
    bpfo_x: f64,
    bpfi_x: f64,
    bsf_x: f64,
    ftf_x: f64,
}

/// Run `feeddiag bearings`.
///
/// # Errors
/// Only a failure to write to stdout.
pub fn run(args: &Args) -> Result<()> {
    let rows: Vec<Row> = catalogue()
        .iter()
        .map(|e| {
            let g = e.geometry;
            let f = g.fault_frequencies(1.0);
            Row {
                name: e.name,
                description: e.description,
                rolling_elements: g.rolling_elements,
                ball_diameter_mm: g.ball_diameter_m * 1e3,
                pitch_diameter_mm: g.pitch_diameter_m * 1e3,
                contact_angle_deg: g.contact_angle_rad.to_degrees(),
                bpfo_x: f.bpfo_hz,
                bpfi_x: f.bpfi_hz,
                bsf_x: f.bsf_hz,
                ftf_x: f.ftf_hz,
            }
        })
        .collect();
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    if args.json {
        serde_json::to_writer(&mut out, &serde_json::json!({ "bearings": rows }))?;
        writeln!(out)?;
    } else {
        writeln!(
            out,
            "{:<10} {:>2} {:>8} {:>8} {:>5}  {:>7} {:>7} {:>7} {:>7}",
            "name", "Z", "d mm", "D mm", "α°", "BPFO×", "BPFI×", "BSF×", "FTF×"
        )?;
        for r in &rows {
            writeln!(
                out,
                "{:<10} {:>2} {:>8.4} {:>8.4} {:>5.1}  {:>7.4} {:>7.4} {:>7.4} {:>7.5}  {}",
                r.name,
                r.rolling_elements,
                r.ball_diameter_mm,
                r.pitch_diameter_mm,
                r.contact_angle_deg,
                r.bpfo_x,
                r.bpfi_x,
                r.bsf_x,
                r.ftf_x,
                r.description
            )?;
        }
    }
    Ok(())
}
