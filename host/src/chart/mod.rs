//! Line charts of (x, y) series as PNG images: recorded signals against time, or any figure
//! against any other (a prediction-error variance against the model delay, an IAE against the
//! thermocouple, the zeros of a polynomial in the z-plane). A [`Chart`] is panels in a grid
//! (stacked vertically by default), each with its axes (label and unit), its series and vertical
//! marks (a schedule's changes); [`render`] draws it with plotters and
//! says where each panel's data landed in pixels ([`Frame`]), so a test can check that a drawn
//! series is the data it was given.
//!
//! The text is drawn with a font file found at run time ([`font`]): without one, `render` fails
//! with a message that says how to install it.

pub mod font;
mod render;

pub use render::render;

/// One image: a title over panels in a grid, `columns` side by side (1: stacked vertically).
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// Drawn centred above the panels.
    pub title: String,
    /// Width of the image, in pixels (shared evenly by the columns).
    pub width: u32,
    /// Height of each row of panels, in pixels (the title adds its own).
    pub panel_height: u32,
    /// Panels side by side; they fill the grid row by row.
    pub columns: u32,
    /// Row by row, left to right.
    pub panels: Vec<Panel>,
}

impl Chart {
    /// A chart of panels stacked vertically.
    pub fn stacked(title: impl Into<String>, width: u32, panel_height: u32, panels: Vec<Panel>) -> Chart {
        Chart { title: title.into(), width, panel_height, columns: 1, panels }
    }
}

/// One pair of axes and what is drawn on them.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    pub x: Axis,
    pub y: Axis,
    /// Drawn in order (the last on top), coloured from [`PALETTE`], labelled in a row above.
    pub series: Vec<Series>,
    /// Vertical lines across the panel at these x, labelled.
    pub marks: Vec<Mark>,
    /// Draw the unit circle (a z-plane: poles and zeros against stability).
    pub unit_circle: bool,
}

impl Panel {
    /// A panel of these axes and series, without marks or a unit circle.
    pub fn new(x: Axis, y: Axis, series: Vec<Series>) -> Panel {
        Panel { x, y, series, marks: Vec::new(), unit_circle: false }
    }
}

/// An axis: what it shows and in which unit (empty: none), drawn as "label (unit)". The range
/// is the data's unless given.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Axis {
    /// What the axis shows ("exit temperature").
    pub label: String,
    /// Its unit as ports declare it ("degC"); empty: none.
    pub unit: String,
    /// (first, last) value shown; `None`: the data's.
    pub range: Option<(f64, f64)>,
    /// Labels at whole numbers only (an index: a thermocouple, a model delay).
    pub discrete: bool,
}

impl Axis {
    /// An axis with a label and a unit, its range taken from the data.
    pub fn new(label: impl Into<String>, unit: impl Into<String>) -> Axis {
        Axis { label: label.into(), unit: unit.into(), range: None, discrete: false }
    }

    /// The text drawn along the axis.
    pub fn description(&self) -> String {
        if self.unit.is_empty() { self.label.clone() } else { format!("{} ({})", self.label, self.unit) }
    }
}

/// A labelled series of (x, y) points, in x order for a line. Points that are not finite break
/// the line.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// The legend's text.
    pub label: String,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
    pub style: Style,
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// A line through the points (a recorded signal).
    Line,
    /// A line through the points and a marker at each (a few computed figures).
    LineAndMarkers,
    /// A marker at each point, no line (roots in the z-plane).
    Markers,
    /// A cross at each point, larger than a marker, no line (a few points to pick out).
    Crosses,
}

/// A vertical line at `x` with a label (e.g. "TC #2" where the thermocouple switches).
#[derive(Debug, Clone, PartialEq)]
pub struct Mark {
    /// Where, on the x axis.
    pub x: f64,
    /// Written at the top of the line.
    pub label: String,
}

/// A chart drawn: the PNG file's bytes, its size, and where each panel's data went.
#[derive(Debug, Clone)]
pub struct Rendered {
    /// The PNG file's bytes (8-bit RGB).
    pub png: Vec<u8>,
    /// The image's size in pixels.
    pub width: u32,
    pub height: u32,
    /// One per panel, in order.
    pub frames: Vec<Frame>,
}

/// Where a panel's data landed: the pixels of the ends of its axis ranges, as plotters mapped
/// them, and the colour of each series (in series order). Between the ends the mapping is linear.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Frame {
    /// The x range drawn, and the pixel columns of its ends.
    pub x_range: (f64, f64),
    pub x_pixels: (i32, i32),
    /// The y range drawn, and the pixel rows of its ends (the first is the lower, larger row).
    pub y_range: (f64, f64),
    pub y_pixels: (i32, i32),
    /// RGB of each series.
    pub colors: Vec<[u8; 3]>,
}

impl Frame {
    /// The pixel a data point is drawn at (to within a pixel of plotters' rounding).
    pub fn pixel(&self, x: f64, y: f64) -> (f64, f64) {
        let lerp =
            |v: f64, (a, b): (f64, f64), (pa, pb): (i32, i32)| pa as f64 + (v - a) / (b - a) * (pb as f64 - pa as f64);
        (lerp(x, self.x_range, self.x_pixels), lerp(y, self.y_range, self.y_pixels))
    }
}

/// Colours of series, in order: distinguishable, and dark enough on white (the Tableau 10).
pub const PALETTE: [[u8; 3]; 8] = [
    [31, 119, 180],
    [214, 39, 40],
    [44, 160, 44],
    [255, 127, 14],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [23, 190, 207],
];
