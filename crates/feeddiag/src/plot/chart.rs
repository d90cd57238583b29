//! What a chart holds: axes with their units, and layers drawn in order. Plain data: the
//! diagnosis, the evaluation, the sweeps and the HTML report build these, and
//! [`super::render`] draws them all with one look ([`Theme`]).

/// An RGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Colour(pub u8, pub u8, pub u8);

impl Colour {
    /// Black.
    pub const BLACK: Colour = Colour(0, 0, 0);
    /// Mid grey, for guides.
    pub const GREY: Colour = Colour(130, 130, 130);
    /// Light grey, for shaded spans.
    pub const LIGHT: Colour = Colour(215, 215, 215);
    /// Red: the defect, the fault series, a threshold.
    pub const RED: Colour = Colour(200, 30, 30);
    /// Blue: the measured record.
    pub const BLUE: Colour = Colour(31, 100, 180);
    /// Green.
    pub const GREEN: Colour = Colour(30, 140, 60);
    /// Orange: the excitation.
    pub const ORANGE: Colour = Colour(230, 120, 10);
    /// Purple.
    pub const PURPLE: Colour = Colour(130, 70, 180);

    /// The `i`-th colour of the palette (lines of a family).
    pub fn palette(i: usize) -> Colour {
        const P: [Colour; 8] = [
            Colour(31, 119, 180),
            Colour(214, 39, 40),
            Colour(44, 160, 44),
            Colour(148, 103, 189),
            Colour(255, 127, 14),
            Colour(140, 86, 75),
            Colour(227, 119, 194),
            Colour(23, 190, 207),
        ];
        P[i % P.len()]
    }

    /// The shape colours of the diagnosis (rectangle, half-sine, triangle; black else).
    pub fn of_shape(shape: &str) -> Colour {
        match shape {
            "rectangle" => Colour::RED,
            "half-sine" => Colour::BLUE,
            "triangle" => Colour::GREEN,
            _ => Colour::BLACK,
        }
    }
}

/// How an axis maps values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scale {
    /// Linear.
    #[default]
    Linear,
    /// Logarithmic (non-positive values are not drawn).
    Log,
}

/// How an axis' tick labels are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Ticks {
    /// Plain decimals, as many digits as the axis' span needs.
    #[default]
    Auto,
    /// Scientific (`1.2e-6`).
    Scientific,
    /// Whole numbers.
    Integer,
}

/// An axis: its description with the unit, scale and range.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Axis {
    /// Description with the unit, e.g. `frequency (Hz)`.
    pub label: String,
    /// Linear or logarithmic.
    pub scale: Scale,
    /// The range shown; `None`: the data's, padded.
    pub range: Option<(f64, f64)>,
    /// Tick labels.
    pub ticks: Ticks,
}

impl Axis {
    /// A linear axis fitted to the data.
    pub fn linear(label: impl Into<String>) -> Self {
        Axis {
            label: label.into(),
            ..Axis::default()
        }
    }
    /// A logarithmic axis fitted to the data.
    pub fn log(label: impl Into<String>) -> Self {
        Axis {
            label: label.into(),
            scale: Scale::Log,
            ..Axis::default()
        }
    }
    /// With a fixed range.
    pub fn range(mut self, lo: f64, hi: f64) -> Self {
        self.range = Some((lo, hi));
        self
    }
    /// With tick labels written as `ticks`.
    pub fn ticks(mut self, ticks: Ticks) -> Self {
        self.ticks = ticks;
        self
    }
}

/// A vertical error bar at `x`: a point at `y` and a bar from `low` to `high`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorBar {
    /// Position.
    pub x: f64,
    /// Value.
    pub y: f64,
    /// Bar's lower end.
    pub low: f64,
    /// Bar's upper end.
    pub high: f64,
}

/// A rectangle of a heat map, coloured by `value`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    /// Left edge.
    pub x0: f64,
    /// Right edge.
    pub x1: f64,
    /// Lower edge.
    pub y0: f64,
    /// Upper edge.
    pub y1: f64,
    /// Value (coloured on the chart's [`ColourBar`]).
    pub value: f64,
}

/// Something drawn on a chart, in data coordinates.
#[derive(Debug, Clone, PartialEq)]
pub enum Layer {
    /// A polyline.
    Line {
        /// Legend entry (`None`: not in the legend).
        label: Option<String>,
        /// Points, in drawing order.
        points: Vec<(f64, f64)>,
        /// Colour.
        colour: Colour,
        /// Dashed (a reference such as a healthy curve).
        dashed: bool,
        /// Stroke width, px.
        width: u32,
    },
    /// Filled dots.
    Points {
        /// Legend entry.
        label: Option<String>,
        /// Positions.
        points: Vec<(f64, f64)>,
        /// Colour.
        colour: Colour,
        /// Radius, px.
        radius: u32,
    },
    /// Points with vertical error bars.
    ErrorBars {
        /// Legend entry.
        label: Option<String>,
        /// The bars.
        bars: Vec<ErrorBar>,
        /// Colour.
        colour: Colour,
        /// Dot radius, px.
        radius: u32,
    },
    /// Vertical guide lines across the whole plot, each with a short label at the top.
    Guides {
        /// Legend entry.
        label: Option<String>,
        /// Positions and labels.
        at: Vec<(f64, String)>,
        /// Colour.
        colour: Colour,
        /// Dashed.
        dashed: bool,
    },
    /// A horizontal line across the whole plot (a threshold).
    Level {
        /// Legend entry.
        label: Option<String>,
        /// Value.
        y: f64,
        /// Colour.
        colour: Colour,
    },
    /// A shaded vertical span across the whole plot (an interval).
    Span {
        /// Legend entry.
        label: Option<String>,
        /// From.
        from: f64,
        /// To.
        to: f64,
        /// Colour.
        colour: Colour,
    },
    /// Labelled dots (resonances).
    Markers {
        /// Positions and labels.
        at: Vec<((f64, f64), String)>,
        /// Colour.
        colour: Colour,
    },
    /// Heat-map cells, coloured on the chart's colour bar.
    Cells {
        /// The cells.
        cells: Vec<Cell>,
    },
    /// The outline of a rectangle (a chosen cell).
    Outline {
        /// Legend entry.
        label: Option<String>,
        /// Corners.
        from: (f64, f64),
        /// Corners.
        to: (f64, f64),
        /// Colour.
        colour: Colour,
    },
}

/// Where the legend goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Legend {
    /// Upper left.
    #[default]
    UpperLeft,
    /// Upper right.
    UpperRight,
    /// Lower right.
    LowerRight,
    /// No legend.
    None,
}

/// The colour scale of [`Layer::Cells`]: drawn as a bar right of the plot.
#[derive(Debug, Clone, PartialEq)]
pub struct ColourBar {
    /// Description with the unit.
    pub label: String,
    /// Logarithmic colours.
    pub log: bool,
    /// The values of the ends; `None`: the cells'.
    pub range: Option<(f64, f64)>,
}

/// A chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// Title (short: the report's captions say the rest).
    pub title: String,
    /// The horizontal axis.
    pub x: Axis,
    /// The vertical axis.
    pub y: Axis,
    /// What is drawn, in order.
    pub layers: Vec<Layer>,
    /// The legend's place.
    pub legend: Legend,
    /// The colour bar of heat-map cells.
    pub colour_bar: Option<ColourBar>,
    /// Size in px (width, height); the report scales it to the page.
    pub size: (u32, u32),
}

impl Chart {
    /// An empty chart of the theme's size.
    pub fn new(title: impl Into<String>, x: Axis, y: Axis) -> Self {
        Chart {
            title: title.into(),
            x,
            y,
            layers: Vec::new(),
            legend: Legend::UpperLeft,
            colour_bar: None,
            size: Theme::STANDARD.size,
        }
    }
    /// With one more layer.
    pub fn with(mut self, layer: Layer) -> Self {
        self.layers.push(layer);
        self
    }
    /// Add a layer.
    pub fn push(&mut self, layer: Layer) {
        self.layers.push(layer);
    }
    /// With the legend at `legend`.
    pub fn legend(mut self, legend: Legend) -> Self {
        self.legend = legend;
        self
    }
    /// Of `size` px.
    pub fn size(mut self, width: u32, height: u32) -> Self {
        self.size = (width, height);
        self
    }
}

/// The one look of every chart: sizes in px for a chart of about 1000 px wide, which
/// the report draws at the width of the page (about 180 mm printed: a 17 px tick label
/// is then about 8 pt).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Theme {
    /// Default chart size, px.
    pub size: (u32, u32),
    /// Title font, px.
    pub title: u32,
    /// Axis descriptions, px.
    pub axis_label: u32,
    /// Tick labels, px.
    pub tick: u32,
    /// Legend, px.
    pub legend: u32,
    /// Labels of guides and markers, px.
    pub note: u32,
}

impl Theme {
    /// The theme.
    pub const STANDARD: Theme = Theme {
        size: (1000, 520),
        title: 24,
        axis_label: 20,
        tick: 17,
        legend: 16,
        note: 15,
    };
}
