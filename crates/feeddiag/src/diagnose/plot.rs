//! SVG plot of an envelope spectrum with the fault harmonics marked.
//!
//! SVG only: it needs no fonts (the bitmap backends rasterize text and need them).

use plotters::prelude::*;

use crate::features::{Analysis, FaultSeries};
use crate::machine::geometry::FaultFrequencies;

/// Why a plot could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("cannot draw the plot: {message}")]
pub struct PlotError {
    /// The drawing library's message.
    pub message: String,
}

fn err<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError {
        message: e.to_string(),
    }
}

/// The squared-envelope spectrum of `analysis` from 0 to `(harmonics + 1.5) ×` the highest
/// of BPFO, BPFI and 2×BSF, divided by its median over that range, with the first
/// `harmonics` lines of each series marked, as an SVG document.
///
/// # Errors
/// [`PlotError`] if the drawing library fails.
pub fn envelope_svg(
    analysis: &Analysis,
    faults: &FaultFrequencies,
    harmonics: u32,
    title: &str,
) -> Result<String, PlotError> {
    let series = [
        (FaultSeries::Bpfo, "BPFO", RGBColor(200, 30, 30)),
        (FaultSeries::Bpfi, "BPFI", RGBColor(30, 70, 200)),
        (FaultSeries::TwoBsf, "2×BSF", RGBColor(20, 150, 60)),
    ];
    let top = series
        .iter()
        .map(|(s, _, _)| s.base_hz(faults))
        .fold(0.0, f64::max);
    let df = analysis.envelope_resolution_hz;
    let spec = &analysis.envelope_spectrum;
    let fmax = ((f64::from(harmonics) + 1.5) * top).min(df * (spec.len().saturating_sub(1)) as f64);
    let fmax = if fmax > 0.0 {
        fmax
    } else {
        df * spec.len() as f64
    };
    let points: Vec<(f64, f64)> = spec
        .iter()
        .enumerate()
        .skip(1)
        .map(|(k, &a)| (k as f64 * df, a))
        .take_while(|(f, _)| *f <= fmax)
        .collect();
    // Normalized by the median of the plotted bins, so the axis reads "times the floor"
    // whatever the units (the whitened SES is dimensionless and tiny).
    let mut sorted: Vec<f64> = points.iter().map(|p| p.1).collect();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(1.0);
    let norm = if median > 0.0 { median } else { 1.0 };
    let points: Vec<(f64, f64)> = points.into_iter().map(|(f, a)| (f, a / norm)).collect();
    let ymax = points.iter().map(|p| p.1).fold(0.0, f64::max);
    let ymax = if ymax > 0.0 { ymax * 1.1 } else { 1.0 };

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1100, 520)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0f64..fmax, 0f64..ymax)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("frequency (Hz)")
            .y_desc(if analysis.prewhitened {
                "squared envelope spectrum of the whitened signal / its median"
            } else {
                "squared envelope spectrum / its median"
            })
            .y_label_formatter(&|v| format!("{v:.0}"))
            .draw()
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(points, BLACK.stroke_width(1)))
            .map_err(err)?;
        for (s, label, color) in series {
            let base = s.base_hz(faults);
            let lines: Vec<PathElement<(f64, f64)>> = (1..=harmonics)
                .map(|h| f64::from(h) * base)
                .filter(|&f| f <= fmax)
                .map(|f| PathElement::new(vec![(f, 0.0), (f, ymax)], color.stroke_width(1)))
                .collect();
            chart
                .draw_series(lines)
                .map_err(err)?
                .label(format!("{label} {base:.2} Hz ×1..{harmonics}"))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// The evaluation of [`super::eval`] as an SVG document: estimated against true length
/// with the reported intervals, by true shape (left), and detection against the drop
/// H(B, L) (right: detected at 1, missed at 0, healthy cases at drop 0 drawn at the left
/// edge).
///
/// # Errors
/// [`PlotError`] if the drawing library fails.
pub fn eval_svg(report: &super::eval::EvalReport) -> Result<String, PlotError> {
    use crate::library::DefectShape;
    let colours = [
        (DefectShape::Rectangle, RGBColor(200, 30, 30)),
        (DefectShape::HalfSine, RGBColor(30, 70, 200)),
        (DefectShape::Triangle, RGBColor(20, 150, 60)),
    ];
    let colour = |s: DefectShape| colours.iter().find(|c| c.0 == s).map_or(BLACK, |c| c.1);
    let defects: Vec<_> = report
        .cases
        .iter()
        .filter(|c| c.case.shape != DefectShape::None)
        .collect();
    let lmax = defects
        .iter()
        .map(|c| c.case.length_mm.max(c.length_mm[2]))
        .fold(1.0, f64::max)
        * 1.05;
    let drops: Vec<f64> = defects
        .iter()
        .map(|c| c.case.drop_mm)
        .filter(|d| *d > 0.0)
        .collect();
    let dmin = drops
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
        .min(1e-3)
        * 0.5;
    let dmax = drops.iter().copied().fold(0.0, f64::max).max(1e-2) * 2.0;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1300, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (left, right) = root.split_horizontally(700);
        let s = &report.spec;
        let mut chart = ChartBuilder::on(&left)
            .caption(
                format!(
                    "length: median error {:.2} mm, p90 {:.2} mm ({} detected, SNR {} dB)",
                    report.length_error_mm.median,
                    report.length_error_mm.p90,
                    report.length_error_mm.n,
                    s.snr_db
                ),
                ("sans-serif", 16),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(0f64..lmax, 0f64..lmax)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("true length L (mm)")
            .y_desc("estimated length (mm), bar: interval")
            .draw()
            .map_err(err)?;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(0.0, 0.0), (lmax, lmax)],
                RGBColor(150, 150, 150).stroke_width(1),
            )))
            .map_err(err)?;
        for (shape, col) in colours {
            let pts: Vec<_> = defects
                .iter()
                .filter(|c| c.case.shape == shape && c.defect)
                .collect();
            chart
                .draw_series(pts.iter().map(|c| {
                    PathElement::new(
                        vec![
                            (c.case.length_mm, c.length_mm[1]),
                            (c.case.length_mm, c.length_mm[2]),
                        ],
                        col.mix(0.35).stroke_width(1),
                    )
                }))
                .map_err(err)?;
            chart
                .draw_series(
                    pts.iter()
                        .map(|c| Circle::new((c.case.length_mm, c.length_mm[0]), 3, col.filled())),
                )
                .map_err(err)?
                .label(shape.name())
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, col.filled()));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;

        let mut chart = ChartBuilder::on(&right)
            .caption(
                format!(
                    "detection {:.3} (drop >= {} mm), false alarms {:.3}",
                    report.detection_rate, s.min_drop_mm, report.false_alarm_rate
                ),
                ("sans-serif", 16),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d((dmin..dmax).log_scale(), -0.3f64..1.3f64)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("drop H(B, L) (mm)")
            .y_desc("called defective (1) or healthy (0)")
            .draw()
            .map_err(err)?;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![
                    (s.min_drop_mm.max(dmin), -0.3),
                    (s.min_drop_mm.max(dmin), 1.3),
                ],
                RGBColor(150, 150, 150).stroke_width(1),
            )))
            .map_err(err)?;
        // A deterministic jitter so that coincident points stay visible.
        let jitter = |i: usize| ((i * 7919) % 101) as f64 / 101.0 * 0.2 - 0.1;
        chart
            .draw_series(report.cases.iter().map(|c| {
                let x = if c.case.shape == DefectShape::None {
                    dmin * 1.05
                } else {
                    c.case.drop_mm
                };
                let y = f64::from(u8::from(c.defect)) + jitter(c.case.index);
                Circle::new((x, y), 3, colour(c.case.shape).mix(0.7).filled())
            }))
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// [`eval_svg`] written atomically to `path`.
///
/// # Errors
/// [`PlotError`] for a drawing or write failure.
pub fn eval_plot(
    path: &std::path::Path,
    report: &super::eval::EvalReport,
) -> Result<(), PlotError> {
    let svg = eval_svg(report)?;
    crate::atomic::write_atomic(path, |w| w.write_all(svg.as_bytes())).map_err(err)
}
