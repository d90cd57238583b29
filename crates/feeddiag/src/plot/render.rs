//! Drawing a [`Chart`] with plotters' SVG backend (its text is written as SVG `<text>`
//! and needs no font file; the bitmap backends rasterise text and need one).

use plotters::coord::Shift;
use plotters::prelude::*;

use super::chart::{Axis, Chart, Colour, Layer, Legend, Scale, Theme, Ticks};
use super::PlotError;

fn rgb(c: Colour) -> RGBColor {
    RGBColor(c.0, c.1, c.2)
}

fn draw_err<E: std::fmt::Debug>(what: &str) -> impl Fn(E) -> PlotError + '_ {
    move |e| PlotError::Draw {
        what: what.to_string(),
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

/// Every x (`x = true`) or y value a chart's layers place data at.
fn values(chart: &Chart, x: bool) -> Vec<f64> {
    let pick = |p: &(f64, f64)| if x { p.0 } else { p.1 };
    let mut v = Vec::new();
    for l in &chart.layers {
        match l {
            Layer::Line { points, .. } | Layer::Points { points, .. } => {
                v.extend(points.iter().map(pick));
            }
            Layer::ErrorBars { bars, .. } => {
                for b in bars {
                    if x {
                        v.push(b.x);
                    } else {
                        v.extend([b.y, b.low, b.high]);
                    }
                }
            }
            Layer::Markers { at, .. } => v.extend(at.iter().map(|(p, _)| pick(p))),
            Layer::Cells { cells } => {
                for c in cells {
                    if x {
                        v.extend([c.x0, c.x1]);
                    } else {
                        v.extend([c.y0, c.y1]);
                    }
                }
            }
            Layer::Outline { from, to, .. } => v.extend([pick(from), pick(to)]),
            Layer::Span { from, to, .. } if x => v.extend([*from, *to]),
            Layer::Level { y, .. } if !x => v.push(*y),
            _ => {}
        }
    }
    v
}

/// The range of an axis: its own, or the data's (y padded).
fn fit(axis: &Axis, vals: Vec<f64>, pad: bool, what: &str) -> Result<(f64, f64), PlotError> {
    let log = axis.scale == Scale::Log;
    let empty = |why| PlotError::Empty {
        what: what.to_string(),
        why,
    };
    if let Some((lo, hi)) = axis.range {
        if !(lo.is_finite() && hi.is_finite() && lo < hi && (!log || lo > 0.0)) {
            return Err(empty(
                "an axis range that is empty or not positive on a log scale",
            ));
        }
        return Ok((lo, hi));
    }
    let (lo, hi) = bounds(vals.into_iter().filter(|v| !log || *v > 0.0)).ok_or_else(|| {
        empty(if log {
            "no positive values"
        } else {
            "no points"
        })
    })?;
    Ok(match (log, pad) {
        (true, _) if hi <= lo => (lo * 0.5, lo * 2.0),
        (true, true) => (lo * 0.8, hi * 1.5),
        (true, false) => (lo, hi),
        (false, _) if hi <= lo => (lo - lo.abs().max(1.0) * 0.5, lo + lo.abs().max(1.0) * 0.5),
        (false, true) => {
            let p = 0.05 * (hi - lo);
            (lo - p, hi + p)
        }
        (false, false) => (lo, hi),
    })
}

/// A tick-label formatter for an axis spanning `range`.
fn formatter(axis: &Axis, range: (f64, f64)) -> impl Fn(&f64) -> String {
    let ticks = axis.ticks;
    let log = axis.scale == Scale::Log;
    let span = (range.1 - range.0).abs();
    let decimals = if span > 0.0 {
        (1.0 - span.log10().floor()).clamp(0.0, 6.0) as usize
    } else {
        2
    };
    move |v: &f64| {
        // A tick a rounding error away from zero is zero.
        let v = if span > 0.0 && v.abs() < span * 1e-9 {
            0.0
        } else {
            *v
        };
        match ticks {
            _ if v == 0.0 => "0".into(),
            Ticks::Scientific => format!("{v:.1e}"),
            Ticks::Integer => format!("{v:.0}"),
            Ticks::Auto if log || v.abs() >= 1e5 || v.abs() < 1e-3 => {
                if (1e-4..1e5).contains(&v.abs()) {
                    let s = format!("{v:.4}");
                    s.trim_end_matches('0').trim_end_matches('.').to_string()
                } else {
                    format!("{v:.1e}")
                }
            }
            Ticks::Auto => format!("{v:.decimals$}"),
        }
    }
}

/// A colour for t ∈ [0, 1]: blue → green → yellow → red.
pub(super) fn heat(t: f64) -> RGBColor {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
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

/// The ends of the colour scale and whether it is logarithmic.
fn colour_range(chart: &Chart) -> Option<(f64, f64, bool)> {
    let bar = chart.colour_bar.as_ref()?;
    let vals = chart.layers.iter().flat_map(|l| match l {
        Layer::Cells { cells } => cells.iter().map(|c| c.value).collect::<Vec<_>>(),
        _ => Vec::new(),
    });
    let (lo, hi) = match bar.range {
        Some(r) => r,
        None => bounds(vals.filter(|v| !bar.log || *v > 0.0))?,
    };
    if bar.log && lo <= 0.0 {
        return None;
    }
    let hi = if hi > lo { hi } else { lo * 1.0001 + 1e-12 };
    Some((lo, hi, bar.log))
}

fn colour_of(v: f64, range: Option<(f64, f64, bool)>) -> RGBColor {
    match range {
        Some((lo, hi, true)) if v > 0.0 => heat((v.ln() - lo.ln()) / (hi.ln() - lo.ln())),
        Some((_, _, true)) => heat(0.0),
        Some((lo, hi, false)) => heat((v - lo) / (hi - lo)),
        None => heat(0.0),
    }
}

/// Draw `chart` into `area`.
///
/// # Errors
/// [`PlotError::Empty`] when an axis has nothing to fit; [`PlotError::Draw`].
#[allow(clippy::too_many_lines)]
pub(super) fn draw_on<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    chart: &Chart,
) -> Result<(), PlotError> {
    let th = Theme::STANDARD;
    let what = chart.title.as_str();
    let (x0, x1) = fit(&chart.x, values(chart, true), false, what)?;
    let (y0, y1) = fit(&chart.y, values(chart, false), true, what)?;
    let crange = colour_range(chart);
    let (main, bar) = if crange.is_some() {
        let w = area.dim_in_pixel().0;
        let (a, b) = area.split_horizontally(w.saturating_sub(150));
        (a, Some(b))
    } else {
        (area.clone(), None)
    };
    let y_label_width = match chart.y.ticks {
        Ticks::Scientific => 110,
        _ => 95,
    };
    let mut builder = ChartBuilder::on(&main);
    builder
        .caption(&chart.title, ("sans-serif", th.title))
        .margin(14)
        .margin_right(28)
        .x_label_area_size(th.tick + th.axis_label + 26)
        .y_label_area_size(y_label_width);
    let fx = formatter(&chart.x, (x0, x1));
    let fy = formatter(&chart.y, (y0, y1));
    let inside_x = |x: f64| x >= x0.min(x1) && x <= x0.max(x1);
    let clamp_y = |y: f64| y.clamp(y0, y1);
    let positive = |v: f64, s: Scale| s == Scale::Linear || v > 0.0;
    let (xs, ys) = (chart.x.scale, chart.y.scale);
    let keep = |p: &(f64, f64)| {
        p.0.is_finite()
            && p.1.is_finite()
            && positive(p.0, xs)
            && positive(p.1, ys)
            && inside_x(p.0)
    };
    macro_rules! body {
        ($c:ident) => {{
            $c.configure_mesh()
                .x_desc(chart.x.label.as_str())
                .y_desc(chart.y.label.as_str())
                .x_label_formatter(&fx)
                .y_label_formatter(&fy)
                .x_labels(8)
                .y_labels(7)
                .label_style(("sans-serif", th.tick))
                .axis_desc_style(("sans-serif", th.axis_label))
                .light_line_style(RGBColor(238, 238, 238))
                .bold_line_style(RGBColor(215, 215, 215))
                .draw()
                .map_err(draw_err(what))?;
            for layer in &chart.layers {
                match layer {
                    Layer::Span {
                        label,
                        from,
                        to,
                        colour,
                    } => {
                        let col = rgb(*colour);
                        let (a, b) = (from.max(x0.min(x1)), to.min(x0.max(x1)));
                        let s = $c
                            .draw_series(std::iter::once(Rectangle::new(
                                [(a, y0), (b, y1)],
                                col.mix(0.30).filled(),
                            )))
                            .map_err(draw_err(what))?;
                        if let Some(l) = label {
                            s.label(l.as_str()).legend(move |(x, y)| {
                                Rectangle::new(
                                    [(x, y - 6), (x + 20, y + 6)],
                                    col.mix(0.30).filled(),
                                )
                            });
                        }
                    }
                    Layer::Cells { cells } => {
                        $c.draw_series(cells.iter().map(|c| {
                            Rectangle::new(
                                [(c.x0, c.y0), (c.x1, c.y1)],
                                colour_of(c.value, crange).filled(),
                            )
                        }))
                        .map_err(draw_err(what))?;
                    }
                    Layer::Line {
                        label,
                        points,
                        colour,
                        dashed,
                        width,
                    } => {
                        let col = rgb(*colour);
                        let pts: Vec<(f64, f64)> = points
                            .iter()
                            .filter(|p| keep(&(p.0, if ys == Scale::Log { p.1 } else { 1.0 })))
                            .filter(|p| p.1.is_finite())
                            .map(|p| (p.0, clamp_y(p.1)))
                            .collect();
                        let style = col.stroke_width(*width);
                        let s = if *dashed {
                            $c.draw_series(DashedLineSeries::new(pts, 8, 5, style))
                                .map_err(draw_err(what))?
                        } else {
                            $c.draw_series(LineSeries::new(pts, style))
                                .map_err(draw_err(what))?
                        };
                        if let Some(l) = label {
                            let w = *width;
                            s.label(l.as_str()).legend(move |(x, y)| {
                                PathElement::new(
                                    vec![(x, y), (x + 20, y)],
                                    col.stroke_width(w.max(2)),
                                )
                            });
                        }
                    }
                    Layer::Points {
                        label,
                        points,
                        colour,
                        radius,
                    } => {
                        let col = rgb(*colour);
                        let r = *radius;
                        let s = $c
                            .draw_series(
                                points
                                    .iter()
                                    .filter(|p| keep(p) && p.1 >= y0 && p.1 <= y1)
                                    .map(|p| Circle::new(*p, r, col.filled())),
                            )
                            .map_err(draw_err(what))?;
                        if let Some(l) = label {
                            s.label(l.as_str()).legend(move |(x, y)| {
                                Circle::new((x + 10, y), r.max(4), col.filled())
                            });
                        }
                    }
                    Layer::ErrorBars {
                        label,
                        bars,
                        colour,
                        radius,
                    } => {
                        let col = rgb(*colour);
                        let r = *radius;
                        let ok: Vec<_> = bars
                            .iter()
                            .filter(|b| {
                                keep(&(b.x, b.y)) && b.low.is_finite() && b.high.is_finite()
                            })
                            .collect();
                        $c.draw_series(ok.iter().map(|b| {
                            let lo = if ys == Scale::Log && b.low <= 0.0 {
                                y0
                            } else {
                                clamp_y(b.low)
                            };
                            PathElement::new(
                                vec![(b.x, lo), (b.x, clamp_y(b.high))],
                                col.mix(0.75).stroke_width(2),
                            )
                        }))
                        .map_err(draw_err(what))?;
                        let s = $c
                            .draw_series(
                                ok.iter()
                                    .map(|b| Circle::new((b.x, clamp_y(b.y)), r, col.filled())),
                            )
                            .map_err(draw_err(what))?;
                        if let Some(l) = label {
                            s.label(l.as_str()).legend(move |(x, y)| {
                                EmptyElement::at((x + 10, y))
                                    + PathElement::new(vec![(0, -7), (0, 7)], col.stroke_width(2))
                                    + Circle::new((0, 0), r.max(4), col.filled())
                            });
                        }
                    }
                    Layer::Guides {
                        label,
                        at,
                        colour,
                        dashed,
                    } => {
                        let col = rgb(*colour);
                        let style = col.stroke_width(1);
                        let mut first = true;
                        for (x, text) in at
                            .iter()
                            .filter(|(x, _)| x.is_finite() && inside_x(*x) && positive(*x, xs))
                        {
                            let s = if *dashed {
                                $c.draw_series(DashedLineSeries::new(
                                    vec![(*x, y0), (*x, y1)],
                                    6,
                                    4,
                                    style,
                                ))
                                .map_err(draw_err(what))?
                            } else {
                                $c.draw_series(std::iter::once(PathElement::new(
                                    vec![(*x, y0), (*x, y1)],
                                    style,
                                )))
                                .map_err(draw_err(what))?
                            };
                            if first {
                                if let Some(l) = label {
                                    s.label(l.as_str()).legend(move |(x, y)| {
                                        PathElement::new(
                                            vec![(x, y), (x + 20, y)],
                                            col.stroke_width(2),
                                        )
                                    });
                                }
                                first = false;
                            }
                            if !text.is_empty() {
                                $c.draw_series(std::iter::once(Text::new(
                                    text.clone(),
                                    (*x, y1),
                                    ("sans-serif", th.note).into_font().color(&col).pos(
                                        plotters::style::text_anchor::Pos::new(
                                            plotters::style::text_anchor::HPos::Center,
                                            plotters::style::text_anchor::VPos::Top,
                                        ),
                                    ),
                                )))
                                .map_err(draw_err(what))?;
                            }
                        }
                    }
                    Layer::Level { label, y, colour } => {
                        let col = rgb(*colour);
                        if y.is_finite() && positive(*y, ys) {
                            let s = $c
                                .draw_series(DashedLineSeries::new(
                                    vec![(x0, *y), (x1, *y)],
                                    10,
                                    6,
                                    col.stroke_width(2),
                                ))
                                .map_err(draw_err(what))?;
                            if let Some(l) = label {
                                s.label(l.as_str()).legend(move |(x, y)| {
                                    PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
                                });
                            }
                        }
                    }
                    Layer::Markers { at, colour } => {
                        let col = rgb(*colour);
                        for (p, text) in at.iter().filter(|(p, _)| keep(p)) {
                            $c.draw_series(std::iter::once(Circle::new(*p, 5, col.filled())))
                                .map_err(draw_err(what))?;
                            $c.draw_series(std::iter::once(Text::new(
                                text.clone(),
                                *p,
                                ("sans-serif", th.note),
                            )))
                            .map_err(draw_err(what))?;
                        }
                    }
                    Layer::Outline {
                        label,
                        from,
                        to,
                        colour,
                    } => {
                        let col = rgb(*colour);
                        let s = $c
                            .draw_series(std::iter::once(Rectangle::new(
                                [*from, *to],
                                col.stroke_width(3),
                            )))
                            .map_err(draw_err(what))?;
                        if let Some(l) = label {
                            s.label(l.as_str()).legend(move |(x, y)| {
                                Rectangle::new([(x, y - 6), (x + 20, y + 6)], col.stroke_width(2))
                            });
                        }
                    }
                }
            }
            let labelled = chart.layers.iter().any(|l| match l {
                Layer::Line { label, .. }
                | Layer::Points { label, .. }
                | Layer::ErrorBars { label, .. }
                | Layer::Guides { label, .. }
                | Layer::Level { label, .. }
                | Layer::Span { label, .. }
                | Layer::Outline { label, .. } => label.is_some(),
                _ => false,
            });
            let pos = match chart.legend {
                Legend::UpperLeft => Some(SeriesLabelPosition::UpperLeft),
                Legend::UpperRight => Some(SeriesLabelPosition::UpperRight),
                Legend::LowerRight => Some(SeriesLabelPosition::LowerRight),
                Legend::None => None,
            };
            if let (true, Some(pos)) = (labelled, pos) {
                $c.configure_series_labels()
                    .position(pos)
                    .label_font(("sans-serif", th.legend))
                    .background_style(WHITE.mix(0.88))
                    .border_style(RGBColor(120, 120, 120))
                    .draw()
                    .map_err(draw_err(what))?;
            }
        }};
    }
    match (xs, ys) {
        (Scale::Linear, Scale::Linear) => {
            let mut c = builder
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(draw_err(what))?;
            body!(c);
        }
        (Scale::Linear, Scale::Log) => {
            let mut c = builder
                .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
                .map_err(draw_err(what))?;
            body!(c);
        }
        (Scale::Log, Scale::Linear) => {
            let mut c = builder
                .build_cartesian_2d((x0..x1).log_scale(), y0..y1)
                .map_err(draw_err(what))?;
            body!(c);
        }
        (Scale::Log, Scale::Log) => {
            let mut c = builder
                .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
                .map_err(draw_err(what))?;
            body!(c);
        }
    }
    if let (Some(bar), Some((lo, hi, log)), Some(spec)) = (bar, crange, chart.colour_bar.as_ref()) {
        draw_colour_bar(&bar, &spec.label, lo, hi, log, what)?;
    }
    Ok(())
}

fn draw_colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    label: &str,
    lo: f64,
    hi: f64,
    log: bool,
    what: &str,
) -> Result<(), PlotError> {
    let th = Theme::STANDARD;
    let steps = 64;
    let at = |i: usize| {
        let t = i as f64 / steps as f64;
        if log {
            (lo.ln() + t * (hi.ln() - lo.ln())).exp()
        } else {
            lo + t * (hi - lo)
        }
    };
    let mut b = ChartBuilder::on(area);
    b.margin_top(50)
        .margin_bottom(60)
        .margin_right(10)
        .y_label_area_size(80)
        .caption(label, ("sans-serif", th.legend));
    let cells = (0..steps).map(|i| {
        Rectangle::new(
            [(0.0, at(i)), (1.0, at(i + 1))],
            heat(i as f64 / steps as f64).filled(),
        )
    });
    let f = formatter(
        &Axis {
            scale: if log { Scale::Log } else { Scale::Linear },
            ..Axis::default()
        },
        (lo, hi),
    );
    if log {
        let mut c = b
            .build_cartesian_2d(0.0..1.0, (lo..hi).log_scale())
            .map_err(draw_err(what))?;
        c.configure_mesh()
            .disable_x_axis()
            .disable_mesh()
            .y_label_formatter(&f)
            .label_style(("sans-serif", th.tick))
            .draw()
            .map_err(draw_err(what))?;
        c.draw_series(cells).map_err(draw_err(what))?;
    } else {
        let mut c = b
            .build_cartesian_2d(0.0..1.0, lo..hi)
            .map_err(draw_err(what))?;
        c.configure_mesh()
            .disable_x_axis()
            .disable_mesh()
            .y_label_formatter(&f)
            .label_style(("sans-serif", th.tick))
            .draw()
            .map_err(draw_err(what))?;
        c.draw_series(cells).map_err(draw_err(what))?;
    }
    Ok(())
}

/// `chart` as an SVG document.
///
/// # Errors
/// [`PlotError::Empty`], [`PlotError::Draw`].
pub fn svg(chart: &Chart) -> Result<String, PlotError> {
    row(std::slice::from_ref(chart))
}

/// `charts` side by side as one SVG document (each of its own size; the row is as tall
/// as the tallest).
///
/// # Errors
/// [`PlotError::Empty`] for no chart or an empty one; [`PlotError::Draw`].
pub fn row(charts: &[Chart]) -> Result<String, PlotError> {
    if charts.is_empty() {
        return Err(PlotError::Empty {
            what: "figure".into(),
            why: "no chart",
        });
    }
    let width: u32 = charts.iter().map(|c| c.size.0).sum();
    let height = charts.iter().map(|c| c.size.1).max().unwrap_or(1);
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err("figure"))?;
        let mut rest = root.clone();
        for (i, c) in charts.iter().enumerate() {
            let (this, next) = if i + 1 < charts.len() {
                rest.split_horizontally(c.size.0)
            } else {
                (rest.clone(), rest.clone())
            };
            draw_on(&this, c)?;
            rest = next;
        }
        root.present().map_err(draw_err("figure"))?;
    }
    Ok(out)
}
