//! Every chart of feeddiag, drawn one way: `diagnose --plot`, `eval --plot`, the sweep
//! plots and the HTML report ([`crate::report`]) build a [`Chart`] (plain data: axes
//! with units, layers) and [`svg`] draws it with plotters' SVG backend, with one
//! [`Theme`] (fonts sized to be read on paper when the chart is printed at a page's
//! width).
//!
//! # Where plotters falls short
//! - **Text.** Its bitmap backends rasterise text and need a font feature (`ttf`,
//!   `ab_glyph`) and font files; without one they panic on the first label. Charts are
//!   therefore SVG only (the browser sets the text); the README's PNG screenshots are
//!   Chromium's rendering of the report.
//! - **Text metrics.** With no font loaded, plotters estimates a label's width as
//!   0.7 em per *byte* (`style/font/naive.rs`), so the legend box and the label areas are
//!   guesses: non-ASCII labels (χ², µm) get boxes a little too wide, and the y label
//!   area is a fixed width here rather than measured.
//! - **Primitives.** No error bars without its `errorbar` feature, no shaded span, no
//!   horizontal or vertical reference line, no colour bar: they are drawn here from
//!   rectangles and paths in data coordinates ([`Layer`]).
//! - **Clipping.** Paths are not clipped to the plotting area: the layers clamp or drop
//!   what lies outside the axes' ranges themselves.
//! - **Size.** Its SVG has a fixed pixel size; the report rewrites the root element so
//!   the chart scales to the page ([`responsive`]).
//! - **Log axes** get plotters' tick placement (plenty of light lines between decades);
//!   the tick labels are formatted here ([`Ticks`]).

use std::path::Path;

pub mod chart;
mod render;

pub use chart::{
    Axis, Cell, Chart, Colour, ColourBar, ErrorBar, Layer, Legend, Scale, Theme, Ticks,
};
pub use render::{row, svg};

/// A chart could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Nothing to draw.
    #[error("plot '{what}': nothing to draw ({why})")]
    Empty {
        /// The chart (its title) or the output file.
        what: String,
        /// Why.
        why: &'static str,
    },
    /// The drawing backend failed.
    #[error("plot '{what}': {message}")]
    Draw {
        /// The chart (its title) or the output file.
        what: String,
        /// The backend's message.
        message: String,
    },
    /// The file could not be written.
    #[error(transparent)]
    Write(#[from] crate::atomic::WriteError),
}

impl PlotError {
    /// The error naming `path` instead of the chart.
    fn for_file(self, path: &Path) -> Self {
        let what = path.display().to_string();
        match self {
            PlotError::Empty { why, .. } => PlotError::Empty { what, why },
            PlotError::Draw { message, .. } => PlotError::Draw { what, message },
            e => e,
        }
    }
}

/// Write an SVG document atomically to `path`.
///
/// # Errors
/// [`PlotError::Write`].
pub fn write_svg(path: &Path, svg: &str) -> Result<(), PlotError> {
    crate::atomic::write_atomic(path, |w| w.write_all(svg.as_bytes()))?;
    Ok(())
}

/// Draw `chart` to `path` as SVG (atomically).
///
/// # Errors
/// [`PlotError`], naming `path`.
pub fn write_chart(path: &Path, chart: &Chart) -> Result<(), PlotError> {
    let s = svg(chart).map_err(|e| e.for_file(path))?;
    write_svg(path, &s)
}

/// Draw `charts` side by side to `path` as SVG (atomically).
///
/// # Errors
/// [`PlotError`], naming `path`.
pub fn write_row(path: &Path, charts: &[Chart]) -> Result<(), PlotError> {
    let s = row(charts).map_err(|e| e.for_file(path))?;
    write_svg(path, &s)
}

/// An SVG document of [`svg`] as an element to put inside an HTML page: the XML
/// namespace dropped (HTML needs none) and the fixed pixel size replaced by the width of
/// the container, keeping the aspect ratio (`viewBox`).
pub fn responsive(svg: &str) -> String {
    let Some(start) = svg.find("<svg") else {
        return svg.to_string();
    };
    let Some(end) = svg[start..].find('>').map(|e| start + e) else {
        return svg.to_string();
    };
    let head = &svg[start..end];
    let view = head
        .find("viewBox=\"")
        .and_then(|i| {
            let rest = &head[i + 9..];
            rest.find('"').map(|j| &rest[..j])
        })
        .unwrap_or("0 0 1000 520");
    format!(
        "<svg viewBox=\"{view}\" role=\"img\" preserveAspectRatio=\"xMidYMid meet\">{}",
        &svg[end + 1..]
    )
}

/// A line of a [`LineChart`].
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

/// A line chart (the sweep plots'): lines in the palette's colours, markers, guides.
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

impl LineChart {
    /// As a [`Chart`]: a linear y axis from 0 (when every value is positive) to a little
    /// above the largest value, scientific tick labels on y.
    pub fn chart(&self) -> Chart {
        let y = if self.log_y {
            Axis::log(self.y_label.as_str())
        } else {
            let ys = self.lines.iter().flat_map(|l| l.points.iter().map(|p| p.1));
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for v in ys.filter(|v| v.is_finite()) {
                lo = lo.min(v);
                hi = hi.max(v);
            }
            let mut a = Axis::linear(self.y_label.as_str());
            if lo <= hi {
                let pad = 0.05 * (hi - lo).max(hi.abs() * 1e-6);
                let low = if lo >= 0.0 { 0.0 } else { lo - pad };
                let high = hi + 3.0 * pad;
                if high > low {
                    a = a.range(low, high);
                }
            }
            a
        }
        .ticks(Ticks::Scientific);
        let mut c =
            Chart::new(self.title.as_str(), Axis::linear(self.x_label.as_str()), y).size(1100, 650);
        if !self.guides.is_empty() {
            c.push(Layer::Guides {
                label: None,
                at: self.guides.clone(),
                colour: Colour::GREY,
                dashed: false,
            });
        }
        for (i, l) in self.lines.iter().enumerate() {
            c.push(Layer::Line {
                label: Some(l.label.clone()),
                points: l.points.clone(),
                colour: Colour::palette(i),
                dashed: l.dashed,
                width: if l.dashed { 1 } else { 2 },
            });
        }
        if !self.markers.is_empty() {
            c.push(Layer::Markers {
                at: self
                    .markers
                    .iter()
                    .map(|m| (m.at, m.label.clone()))
                    .collect(),
                colour: Colour::BLACK,
            });
        }
        c
    }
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

impl HeatMap {
    /// As a [`Chart`] of cells with a logarithmic colour bar.
    pub fn chart(&self) -> Chart {
        let half = |v: &[f64]| {
            if v.len() > 1 {
                0.5 * (v[v.len() - 1] - v[0]) / (v.len() - 1) as f64
            } else {
                0.5
            }
        };
        let (hx, hy) = (half(&self.xs), half(&self.ys));
        let cells = self
            .ys
            .iter()
            .enumerate()
            .flat_map(|(iy, &y)| {
                self.xs.iter().enumerate().filter_map(move |(ix, &x)| {
                    let v = *self.values.get(iy)?.get(ix)?;
                    Some(Cell {
                        x0: x - hx,
                        x1: x + hx,
                        y0: y - hy,
                        y1: y + hy,
                        value: v,
                    })
                })
            })
            .collect();
        let mut c = Chart::new(
            self.title.as_str(),
            Axis::linear(self.x_label.as_str()),
            Axis::linear(self.y_label.as_str()),
        )
        .size(1100, 650)
        .with(Layer::Cells { cells });
        c.colour_bar = Some(ColourBar {
            label: self.value_label.clone(),
            log: true,
            range: None,
        });
        c
    }
}

/// Draw `chart` to `path` as SVG.
///
/// # Errors
/// [`PlotError`].
pub fn line_chart(path: &Path, chart: &LineChart) -> Result<(), PlotError> {
    write_chart(path, &chart.chart())
}

/// Draw `map` to `path` as SVG, log-scaled colours with a colour bar.
///
/// # Errors
/// [`PlotError`].
pub fn heat_map(path: &Path, map: &HeatMap) -> Result<(), PlotError> {
    if !map.values.iter().flatten().any(|v| *v > 0.0) {
        return Err(PlotError::Empty {
            what: path.display().to_string(),
            why: "no positive values",
        });
    }
    write_chart(path, &map.chart())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chart_is_an_svg_with_its_labels_and_scales_in_a_page() {
        let c = Chart::new("t", Axis::linear("time (s)"), Axis::log("amplitude (m)"))
            .with(Layer::Line {
                label: Some("x".into()),
                points: vec![(0.0, 1e-6), (1.0, 1e-3), (2.0, 0.0)],
                colour: Colour::BLUE,
                dashed: false,
                width: 1,
            })
            .with(Layer::Span {
                label: Some("interval".into()),
                from: 0.5,
                to: 1.5,
                colour: Colour::ORANGE,
            });
        let s = svg(&c).unwrap();
        assert!(s.starts_with("<svg") && s.contains("time (s)") && s.contains("amplitude (m)"));
        let r = responsive(&s);
        assert!(
            r.starts_with("<svg viewBox=\"0 0 1000 520\""),
            "{}",
            &r[..80]
        );
        assert!(!r.contains("xmlns") && !r.contains("http"));
    }

    #[test]
    fn nothing_to_draw_is_an_error_not_a_panic() {
        let c = Chart::new("empty", Axis::linear("x"), Axis::log("y")).with(Layer::Line {
            label: None,
            points: vec![(0.0, 0.0), (1.0, -1.0)],
            colour: Colour::BLUE,
            dashed: false,
            width: 1,
        });
        assert!(matches!(svg(&c), Err(PlotError::Empty { .. })));
        let bad = Chart::new("bad", Axis::linear("x").range(1.0, 1.0), Axis::linear("y"));
        assert!(matches!(svg(&bad), Err(PlotError::Empty { .. })));
    }
}
