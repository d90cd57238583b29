//! Plots of sweeps: curves with their resonances, families, and speed heat maps.

use std::path::Path;

use feeddiag::plot::{heat_map, line_chart, HeatMap, Line, LineChart, Marker};
use feeddiag::response::{Direction, ResonanceKind, SweepPoint};

use super::sweep::Curve;

fn line(points: &[SweepPoint], dir: Direction) -> Vec<(f64, f64)> {
    let mut v: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.direction == dir)
        .map(|p| (p.frequency_hz, p.rms_m))
        .collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    v
}

fn short(kind: ResonanceKind) -> &'static str {
    match kind {
        ResonanceKind::Primary => "primary",
        ResonanceKind::Superharmonic => "super",
        ResonanceKind::Subharmonic => "sub",
        ResonanceKind::FaultInduced => "fault",
        ResonanceKind::Jump => "jump",
        ResonanceKind::Other => "peak",
    }
}

/// Plot a sweep, a family, or (for a speed study) a heat map.
///
/// # Errors
/// A drawing or write failure.
pub fn sweep_plot(path: &Path, curves: &[Curve], param: &str, log: bool) -> anyhow::Result<()> {
    if param == "speed" && curves.len() > 2 {
        let xs: Vec<f64> = {
            let mut v: Vec<f64> = line(&curves[0].study.points, Direction::Up)
                .iter()
                .map(|p| p.0)
                .collect();
            if v.is_empty() {
                v = line(&curves[0].study.points, Direction::Down)
                    .iter()
                    .map(|p| p.0)
                    .collect();
            }
            v
        };
        let mut ys = vec![];
        let mut values = vec![];
        for c in curves {
            ys.push(c.value.parse::<f64>().unwrap_or(0.0));
            let mut l = line(&c.study.points, Direction::Up);
            if l.is_empty() {
                l = line(&c.study.points, Direction::Down);
            }
            values.push(l.iter().map(|p| p.1).collect());
        }
        heat_map(
            path,
            &HeatMap {
                title: "Amplitude–frequency map over motor speed".into(),
                x_label: "Excitation frequency f (Hz)".into(),
                y_label: "Motor speed ω_n (rad/s)".into(),
                xs,
                ys,
                values,
                value_label: "RMS of x (m)".into(),
            },
        )?;
        return Ok(());
    }
    let mut lines = vec![];
    let mut markers = vec![];
    let family = param != "none";
    for c in curves {
        for dir in [Direction::Up, Direction::Down] {
            let pts = line(&c.study.points, dir);
            if pts.is_empty() {
                continue;
            }
            let d = if dir == Direction::Up { "up" } else { "down" };
            let label = if family {
                format!("{} = {} ({d})", c.parameter, c.value)
            } else {
                format!("RMS of x, sweep {d}")
            };
            lines.push(Line {
                label,
                points: pts,
                dashed: false,
            });
            if !family {
                let h = line(&c.study.healthy_points, dir);
                if !h.is_empty() {
                    lines.push(Line {
                        label: format!("healthy bearing ({d})"),
                        points: h,
                        dashed: true,
                    });
                }
            }
        }
        if !family || curves.len() <= 3 {
            for r in &c.study.resonances {
                markers.push(Marker {
                    at: (r.frequency_hz, r.rms_m),
                    label: format!(" {} {:.1} Hz", short(r.kind), r.frequency_hz),
                });
            }
        }
    }
    let title = if family {
        format!("Amplitude–frequency curves, varying {param}")
    } else {
        "Amplitude–frequency curve".to_string()
    };
    line_chart(
        path,
        &LineChart {
            title,
            x_label: "Excitation frequency f (Hz)".into(),
            y_label: "RMS of x (m)".into(),
            log_y: log,
            lines,
            markers,
            guides: vec![],
        },
    )?;
    Ok(())
}
