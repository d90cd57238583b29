//! SVG charts (plotters' SVG backend; its text needs no font files): line charts with
//! labelled markers, and heat maps. Written to a string, then atomically to a file.

use std::path::Path;

use plotters::prelude::*;

/// A line of a chart.
#[derive(Debug, Clone)]
pub struct Line {
    /// Legend label.
    pub label: String,
    /// (x, y) points, x ascending.
    pub points: Vec<(f64, f64)>,
    /// Dashed (for references such as a healthy curve).
    pub dashed: bool,
}

/// A labelled marker.
#[derive(Debug, Clone)]
pub struct Marker {
    /// Position.
    pub at: (f64, f64),
    /// Text beside it.
    pub label: String,
}

/// A line chart.
#[derive(Debug, Clone)]
pub struct LineChart {
    /// Title.
    pub title: String,
    /// x-axis description with unit.
    pub x_label: String,
    /// y-axis description with unit.
    pub y_label: String,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// Lines.
    pub lines: Vec<Line>,
    /// Markers.
    pub markers: Vec<Marker>,
    /// Vertical guide lines (x, label), e.g. fault-frequency harmonics.
    pub guides: Vec<(f64, String)>,
}

/// A heat map on a regular grid.
#[derive(Debug, Clone)]
pub struct HeatMap {
    /// Title.
    pub title: String,
    /// x-axis description with unit.
    pub x_label: String,
    /// y-axis description with unit.
    pub y_label: String,
    /// Cell centres along x.
    pub xs: Vec<f64>,
    /// Cell centres along y.
    pub ys: Vec<f64>,
    /// `values[iy][ix]`; coloured on a log scale.
    pub values: Vec<Vec<f64>>,
    /// Colour-bar description with unit.
    pub value_label: String,
}

/// A chart could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Nothing to draw.
    #[error("plot '{path}': nothing to draw ({why})")]
    Empty {
        /// Output file.
        path: String,
        /// Why.
        why: &'static str,
    },
    /// The drawing backend failed.
    #[error("plot '{path}': {message}")]
    Draw {
        /// Output file.
        path: String,
        /// The backend's message.
        message: String,
    },
    /// The file could not be written.
    #[error(transparent)]
    Write(#[from] crate::atomic::WriteError),
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

fn draw_err<E: std::fmt::Debug>(path: &Path) -> impl Fn(E) -> PlotError + '_ {
    move |e| PlotError::Draw {
        path: path.display().to_string(),
        message: format!("{e:?}"),
    }
}

fn bounds(vals: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    (lo <= hi).then_some((lo, hi))
}

fn sci(v: &f64) -> String {
    format!("{v:.2e}")
}

/// Draw `chart` to `path` as SVG.
///
/// # Errors
/// [`PlotError`].
pub fn line_chart(path: &Path, chart: &LineChart) -> Result<(), PlotError> {
    let all = || chart.lines.iter().flat_map(|l| l.points.iter());
    let empty = |why| PlotError::Empty {
        path: path.display().to_string(),
        why,
    };
    let (x0, x1) = bounds(all().map(|p| p.0)).ok_or_else(|| empty("no points"))?;
    let positive = |v: f64| !chart.log_y || v > 0.0;
    let (y0, y1) = bounds(all().map(|p| p.1).filter(|v| positive(*v)))
        .ok_or_else(|| empty("no positive values"))?;
    let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1100, 650)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err(path))?;
        let mut builder = ChartBuilder::on(&root);
        builder
            .caption(&chart.title, ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(90);
        macro_rules! body {
            ($c:ident) => {{
                $c.configure_mesh()
                    .x_desc(chart.x_label.as_str())
                    .y_desc(chart.y_label.as_str())
                    .y_label_formatter(&sci)
                    .draw()
                    .map_err(draw_err(path))?;
                for (x, label) in &chart.guides {
                    let style = RGBColor(150, 150, 150).stroke_width(1);
                    $c.draw_series(std::iter::once(PathElement::new(
                        vec![(*x, y0), (*x, y1)],
                        style,
                    )))
                    .map_err(draw_err(path))?;
                    $c.draw_series(std::iter::once(Text::new(
                        label.clone(),
                        (*x, y1),
                        ("sans-serif", 11)
                            .into_font()
                            .color(&RGBColor(100, 100, 100)),
                    )))
                    .map_err(draw_err(path))?;
                }
                for (i, line) in chart.lines.iter().enumerate() {
                    let color = PALETTE[i % PALETTE.len()];
                    let pts: Vec<(f64, f64)> = line
                        .points
                        .iter()
                        .copied()
                        .filter(|p| positive(p.1))
                        .collect();
                    let width = if line.dashed { 1 } else { 2 };
                    let style = color.stroke_width(width);
                    if line.dashed {
                        $c.draw_series(DashedLineSeries::new(pts, 6, 4, style))
                            .map_err(draw_err(path))?
                            .label(line.label.as_str())
                            .legend(move |(x, y)| {
                                PathElement::new(vec![(x, y), (x + 20, y)], color)
                            });
                    } else {
                        $c.draw_series(LineSeries::new(pts, style))
                            .map_err(draw_err(path))?
                            .label(line.label.as_str())
                            .legend(move |(x, y)| {
                                PathElement::new(vec![(x, y), (x + 20, y)], color)
                            });
                    }
                }
                for m in chart.markers.iter().filter(|m| positive(m.at.1)) {
                    $c.draw_series(std::iter::once(Circle::new(m.at, 5, BLACK.filled())))
                        .map_err(draw_err(path))?;
                    $c.draw_series(std::iter::once(Text::new(
                        m.label.clone(),
                        m.at,
                        ("sans-serif", 12),
                    )))
                    .map_err(draw_err(path))?;
                }
                $c.configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .position(SeriesLabelPosition::UpperLeft)
                    .draw()
                    .map_err(draw_err(path))?;
            }};
        }
        if chart.log_y {
            let mut c = builder
                .build_cartesian_2d(x0..x1, (y0 * 0.8..y1 * 1.5).log_scale())
                .map_err(draw_err(path))?;
            body!(c);
        } else {
            let pad = 0.05 * (y1 - y0).max(y1.abs() * 1e-6);
            let lo = if y0 >= 0.0 { 0.0 } else { y0 - pad };
            let mut c = builder
                .build_cartesian_2d(x0..x1, lo..y1 + 3.0 * pad)
                .map_err(draw_err(path))?;
            body!(c);
        }
        root.present().map_err(draw_err(path))?;
    }
    crate::atomic::write_atomic(path, |w| w.write_all(svg.as_bytes()))?;
    Ok(())
}

/// A colour for t ∈ [0, 1]: blue → green → yellow → red.
fn colour(t: f64) -> RGBColor {
    let t = t.clamp(0.0, 1.0);
    let stops = [
        (0.0, (49.0, 54.0, 149.0)),
        (0.33, (116.0, 173.0, 209.0)),
        (0.66, (254.0, 224.0, 144.0)),
        (1.0, (215.0, 48.0, 39.0)),
    ];
    for w in stops.windows(2) {
        let (a, ca) = w[0];
        let (b, cb) = w[1];
        if t <= b {
            let u = (t - a) / (b - a);
            let mix = |p: f64, q: f64| (p + u * (q - p)).round() as u8;
            return RGBColor(mix(ca.0, cb.0), mix(ca.1, cb.1), mix(ca.2, cb.2));
        }
    }
    RGBColor(215, 48, 39)
}

/// Draw `map` to `path` as SVG, log-scaled colours with a colour bar.
///
/// # Errors
/// [`PlotError`].
pub fn heat_map(path: &Path, map: &HeatMap) -> Result<(), PlotError> {
    let empty = |why| PlotError::Empty {
        path: path.display().to_string(),
        why,
    };
    let (x0, x1) = bounds(map.xs.iter().copied()).ok_or_else(|| empty("no x values"))?;
    let (y0, y1) = bounds(map.ys.iter().copied()).ok_or_else(|| empty("no y values"))?;
    let (v0, v1) = bounds(map.values.iter().flatten().copied().filter(|v| *v > 0.0))
        .ok_or_else(|| empty("no positive values"))?;
    let (l0, l1) = (v0.log10(), v1.log10().max(v0.log10() + 1e-9));
    let half = |v: &[f64]| {
        if v.len() > 1 {
            0.5 * (v[v.len() - 1] - v[0]) / (v.len() - 1) as f64
        } else {
            0.5
        }
    };
    let (hx, hy) = (half(&map.xs), half(&map.ys));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1100, 650)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err(path))?;
        let (main, bar) = root.split_horizontally(980);
        let mut c = ChartBuilder::on(&main)
            .caption(&map.title, ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(x0 - hx..x1 + hx, y0 - hy..y1 + hy)
            .map_err(draw_err(path))?;
        c.configure_mesh()
            .x_desc(map.x_label.as_str())
            .y_desc(map.y_label.as_str())
            .disable_mesh()
            .draw()
            .map_err(draw_err(path))?;
        let cells = map.ys.iter().enumerate().flat_map(|(iy, &y)| {
            map.xs.iter().enumerate().filter_map(move |(ix, &x)| {
                let v = *map.values.get(iy)?.get(ix)?;
                let t = if v > 0.0 {
                    (v.log10() - l0) / (l1 - l0)
                } else {
                    0.0
                };
                Some(Rectangle::new(
                    [(x - hx, y - hy), (x + hx, y + hy)],
                    colour(t).filled(),
                ))
            })
        });
        c.draw_series(cells).map_err(draw_err(path))?;
        let mut cb = ChartBuilder::on(&bar)
            .margin_top(60)
            .margin_bottom(60)
            .y_label_area_size(60)
            .caption(&map.value_label, ("sans-serif", 12))
            .build_cartesian_2d(0.0..1.0, (v0..v1).log_scale())
            .map_err(draw_err(path))?;
        cb.configure_mesh()
            .disable_x_axis()
            .disable_mesh()
            .y_label_formatter(&sci)
            .draw()
            .map_err(draw_err(path))?;
        let steps = 64;
        cb.draw_series((0..steps).map(|i| {
            let a = l0 + (l1 - l0) * i as f64 / steps as f64;
            let b = l0 + (l1 - l0) * (i + 1) as f64 / steps as f64;
            Rectangle::new(
                [(0.0, 10f64.powf(a)), (1.0, 10f64.powf(b))],
                colour(i as f64 / steps as f64).filled(),
            )
        }))
        .map_err(draw_err(path))?;
        root.present().map_err(draw_err(path))?;
    }
    crate::atomic::write_atomic(path, |w| w.write_all(svg.as_bytes()))?;
    Ok(())
}
