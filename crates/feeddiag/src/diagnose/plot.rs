//! The diagnosis' charts, as [`crate::plot::Chart`]s drawn by the one plotting engine:
//! the squared-envelope spectrum with the fault harmonics (`diagnose --plot`, the
//! report's library-free section) and the evaluation's two panels (`eval --plot`, the
//! evaluation report).

use crate::features::{Analysis, FaultSeries};
use crate::machine::geometry::FaultFrequencies;
use crate::plot::{self, Axis, Chart, Colour, ErrorBar, Layer, Legend, Scale};

use super::bearing::SeriesEvidence;

pub use crate::plot::PlotError;

/// The squared-envelope spectrum of `analysis` from 0 to `(harmonics + 1.5) ×` the highest
/// of BPFO, BPFI and 2×BSF, divided by its median over that range, with the first
/// `harmonics` lines of each series marked. With the `evidence` of that spectrum (its
/// [`SeriesEvidence`], any order), the detection threshold of each searched line is
/// drawn at its local floor, the lines that count filled, and the threshold over the
/// median floor as a dashed level.
pub fn envelope_chart(
    analysis: &Analysis,
    faults: &FaultFrequencies,
    harmonics: u32,
    title: &str,
    evidence: &[&SeriesEvidence],
) -> Chart {
    let series = [
        (FaultSeries::Bpfo, "BPFO", Colour::RED),
        (FaultSeries::Bpfi, "BPFI", Colour::BLUE),
        (FaultSeries::TwoBsf, "2×BSF", Colour::GREEN),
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
        df * spec.len().max(2) as f64
    };
    let points: Vec<(f64, f64)> = spec
        .iter()
        .enumerate()
        .skip(1)
        .map(|(k, &a)| (k as f64 * df, a))
        .take_while(|(f, _)| *f <= fmax)
        .collect();
    // Normalised by the median of the plotted bins, so the axis reads "times the floor"
    // whatever the units (the whitened SES is dimensionless and tiny).
    let mut sorted: Vec<f64> = points.iter().map(|p| p.1).collect();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(1.0);
    let norm = if median > 0.0 { median } else { 1.0 };
    let points: Vec<(f64, f64)> = points.into_iter().map(|(f, a)| (f, a / norm)).collect();
    let ymax = points.iter().map(|p| p.1).fold(0.0, f64::max);
    // The thresholds of the evidence must show too (a healthy record's may lie above its
    // spectrum).
    let top_threshold = evidence
        .iter()
        .flat_map(|e| e.harmonics.iter())
        .map(|h| 10f64.powf(h.threshold_db / 20.0) * h_floor(spec, df, norm, h))
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    let ymax = ymax.max(top_threshold);
    let ymax = if ymax > 0.0 { ymax * 1.12 } else { 1.0 };
    let y_label = if analysis.prewhitened {
        "SES of the whitened signal / its median"
    } else {
        "squared envelope spectrum / its median"
    };
    let mut c = Chart::new(
        title,
        Axis::linear("envelope frequency (Hz)").range(0.0, fmax),
        Axis::linear(y_label).range(0.0, ymax),
    )
    .legend(Legend::UpperRight);
    c.push(Layer::Line {
        label: None,
        points,
        colour: Colour::BLACK,
        dashed: false,
        width: 1,
    });
    for (s, label, colour) in series {
        let base = s.base_hz(faults);
        c.push(Layer::Guides {
            label: Some(format!("{label} {base:.2} Hz ×1..{harmonics}")),
            at: (1..=harmonics)
                .map(|h| (f64::from(h) * base, String::new()))
                .collect(),
            colour,
            dashed: true,
        });
    }
    if !evidence.is_empty() {
        let bin = |f: f64| bin_at(spec, df, norm, f);
        let mut thresholds = Vec::new();
        let mut counted = Vec::new();
        let mut level = f64::NAN;
        for e in evidence {
            for h in &e.harmonics {
                let peak = bin(h.peak_hz);
                let floor = peak / 10f64.powf(h.db_above_floor / 20.0);
                let at = floor * 10f64.powf(h.threshold_db / 20.0);
                if at.is_finite() {
                    thresholds.push(ErrorBar {
                        x: h.target_hz,
                        y: at,
                        low: at,
                        high: at,
                    });
                }
                if h.detected && h.nearer_to.is_none() && peak.is_finite() {
                    counted.push((h.peak_hz, peak));
                }
                level = h.threshold_db;
            }
        }
        if level.is_finite() {
            c.push(Layer::Level {
                label: Some(format!("threshold {level:.1} dB over the median floor")),
                y: 10f64.powf(level / 20.0),
                colour: Colour::GREY,
            });
        }
        c.push(Layer::ErrorBars {
            label: Some("threshold at each line's local floor".into()),
            bars: thresholds,
            colour: Colour::PURPLE,
            radius: 4,
        });
        c.push(Layer::Points {
            label: Some("lines detected and counted".into()),
            points: counted,
            colour: Colour::RED,
            radius: 6,
        });
    }
    c
}

/// The spectrum's value at the bin of `f`, over `norm`.
fn bin_at(spec: &[f64], df: f64, norm: f64, f: f64) -> f64 {
    let k = (f / df).round();
    if k.is_finite() && k >= 0.0 {
        spec.get(k as usize).copied().unwrap_or(f64::NAN) / norm
    } else {
        f64::NAN
    }
}

/// The local floor of a harmonic's line (over `norm`): its peak over its height.
fn h_floor(spec: &[f64], df: f64, norm: f64, h: &super::bearing::HarmonicEvidence) -> f64 {
    bin_at(spec, df, norm, h.peak_hz) / 10f64.powf(h.db_above_floor / 20.0)
}

/// [`envelope_chart`] without the evidence, as an SVG document.
///
/// # Errors
/// [`PlotError`] if the drawing library fails.
pub fn envelope_svg(
    analysis: &Analysis,
    faults: &FaultFrequencies,
    harmonics: u32,
    title: &str,
) -> Result<String, PlotError> {
    plot::svg(&envelope_chart(analysis, faults, harmonics, title, &[]))
}

/// The evaluation of [`super::eval`] as two charts: estimated against true length with
/// the reported intervals, by true shape, and detection against the drop H(B, L)
/// (detected at 1, missed at 0, healthy cases at drop 0 drawn at the left edge).
pub fn eval_charts(report: &super::eval::EvalReport) -> [Chart; 2] {
    use crate::library::DefectShape;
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
    let s = &report.spec;
    let mut left = Chart::new(
        format!(
            "length: median error {:.2} mm, p90 {:.2} mm ({} detected, {} dB)",
            report.length_error_mm.median,
            report.length_error_mm.p90,
            report.length_error_mm.n,
            s.snr_db
        ),
        Axis::linear("true length L (mm)").range(0.0, lmax),
        Axis::linear("estimated length (mm), bar: 95 % interval").range(0.0, lmax),
    )
    .size(700, 560);
    left.push(Layer::Line {
        label: None,
        points: vec![(0.0, 0.0), (lmax, lmax)],
        colour: Colour::GREY,
        dashed: false,
        width: 1,
    });
    for shape in [
        DefectShape::Rectangle,
        DefectShape::HalfSine,
        DefectShape::Triangle,
    ] {
        left.push(Layer::ErrorBars {
            label: Some(shape.name().to_string()),
            bars: defects
                .iter()
                .filter(|c| c.case.shape == shape && c.defect)
                .map(|c| ErrorBar {
                    x: c.case.length_mm,
                    y: c.length_mm[0],
                    low: c.length_mm[1],
                    high: c.length_mm[2],
                })
                .collect(),
            colour: Colour::of_shape(shape.name()),
            radius: 3,
        });
    }
    let mut right = Chart::new(
        format!(
            "detection {:.3} (drop >= {} mm), false alarms {:.3}",
            report.detection_rate, s.min_drop_mm, report.false_alarm_rate
        ),
        Axis {
            scale: Scale::Log,
            ..Axis::linear("drop H(B, L) (mm); healthy cases at the left edge")
        }
        .range(dmin, dmax),
        Axis::linear("called defective (1) or healthy (0)").range(-0.3, 1.3),
    )
    .size(640, 560)
    .legend(Legend::LowerRight);
    right.push(Layer::Guides {
        label: Some(format!("drop {} mm", s.min_drop_mm)),
        at: vec![(s.min_drop_mm.max(dmin), String::new())],
        colour: Colour::GREY,
        dashed: true,
    });
    // A deterministic jitter so that coincident points stay visible.
    let jitter = |i: usize| ((i * 7919) % 101) as f64 / 101.0 * 0.2 - 0.1;
    for (shape, label) in [
        (DefectShape::None, "healthy"),
        (DefectShape::Rectangle, "rectangle"),
        (DefectShape::HalfSine, "half-sine"),
        (DefectShape::Triangle, "triangle"),
    ] {
        let points: Vec<(f64, f64)> = report
            .cases
            .iter()
            .filter(|c| c.case.shape == shape)
            .map(|c| {
                let x = if shape == DefectShape::None {
                    dmin * 1.05
                } else {
                    c.case.drop_mm
                };
                (x, f64::from(u8::from(c.defect)) + jitter(c.case.index))
            })
            .collect();
        right.push(Layer::Points {
            label: Some(label.to_string()),
            points,
            colour: if shape == DefectShape::None {
                Colour::GREY
            } else {
                Colour::of_shape(shape.name())
            },
            radius: 3,
        });
    }
    [left, right]
}

/// [`eval_charts`] side by side as one SVG document.
///
/// # Errors
/// [`PlotError`] if the drawing library fails.
pub fn eval_svg(report: &super::eval::EvalReport) -> Result<String, PlotError> {
    plot::row(&eval_charts(report))
}

/// [`eval_svg`] written atomically to `path`.
///
/// # Errors
/// [`PlotError`] for a drawing or write failure.
pub fn eval_plot(
    path: &std::path::Path,
    report: &super::eval::EvalReport,
) -> Result<(), PlotError> {
    plot::write_row(path, &eval_charts(report))
}
