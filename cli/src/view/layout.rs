//! Where everything lies on the page, px: the header, the filmstrip's panels (sized to hold
//! every figure) and the grid of joint-angle plots below them.

use sim_core::skeleton::Pose;

/// Pixels per metre of the filmstrip.
pub const SCALE_PX_PER_M: f64 = 150.0;
/// Outer margin, px.
pub const MARGIN: f64 = 24.0;
/// Gap between filmstrip panels, px.
const PANEL_GAP: f64 = 4.0;
/// Padding inside a panel around the figures, px.
const PANEL_PAD: f64 = 10.0;
/// Narrowest panel, px.
const MIN_PANEL_WIDTH: f64 = 110.0;
/// Room below the figures of a panel for its ground marks and time label, px.
const PANEL_FOOTER: f64 = 34.0;
/// Narrowest plot frame, px.
const MIN_PLOT_WIDTH: f64 = 260.0;
/// Height of a plot frame, px.
pub const PLOT_HEIGHT: f64 = 190.0;
/// Room left of a plot frame for its value labels, px.
const PLOT_LEFT: f64 = 50.0;
/// Gap between plot columns, px.
const PLOT_GAP: f64 = 16.0;
/// Most plot columns.
const MAX_PLOT_COLUMNS: usize = 4;
/// Narrowest page inside the margins, px.
const MIN_INNER_WIDTH: f64 = 900.0;
/// Height of the header (title, subtitle, legend), px.
const HEADER: f64 = 86.0;

/// How far the figures reach: across, relative to their pelvis, and up, in ground, m.
#[derive(Debug, Clone, Copy)]
pub struct FigureExtent {
    /// Leftmost point less its figure's pelvis x, m.
    pub min_dx: f64,
    /// Rightmost point less its figure's pelvis x, m.
    pub max_dx: f64,
    /// Lowest point (the ground at the least), m.
    pub min_y: f64,
    /// Highest point (the ground at the least), m.
    pub max_y: f64,
}

impl FigureExtent {
    /// The extent of every drawn point of `poses` and of the ground at `ground_y` (m).
    pub fn of<'a>(poses: impl Iterator<Item = &'a Pose>, ground_y: f64) -> Self {
        let (mut min_dx, mut max_dx) = (f64::INFINITY, f64::NEG_INFINITY);
        let (mut min_y, mut max_y) = (ground_y, ground_y);
        for pose in poses {
            for p in pose.extent_points() {
                min_dx = min_dx.min(p.x - pose.root.x);
                max_dx = max_dx.max(p.x - pose.root.x);
                min_y = min_y.min(p.y);
                max_y = max_y.max(p.y);
            }
        }
        Self {
            min_dx,
            max_dx,
            min_y,
            max_y,
        }
    }
}

/// The page's geometry, px.
pub struct Layout {
    /// Page width, px.
    pub width: f64,
    /// Page height, px.
    pub height: f64,
    /// The figures' extent the panels are sized for.
    extent: FigureExtent,
    /// Ground height, m.
    ground_y: f64,
    /// Width of one panel, px.
    pub panel_width: f64,
    /// Height of one panel, px.
    pub panel_height: f64,
    /// Left edge of the first panel, px.
    strip_left: f64,
    /// Top of the panels, px.
    pub strip_top: f64,
    /// Plots per row.
    columns: usize,
    /// Width of one plot frame, px.
    pub plot_width: f64,
    /// Top of the first row of plots, px.
    plots_top: f64,
    /// Distance between the tops of two rows of plots, px.
    plot_row_height: f64,
}

/// Maps ground (m) to the pixels of one panel: the figure's pelvis at `root_px`.
#[derive(Clone, Copy)]
pub struct PanelTransform {
    /// The pelvis's forward position, m.
    pub root_x_m: f64,
    /// Where it is drawn, px.
    pub root_px: f64,
    /// Ground height, m.
    pub ground_y_m: f64,
    /// Where it is drawn, px.
    pub ground_px: f64,
}

impl PanelTransform {
    /// The pixel of ground point `p` (m).
    pub fn at(&self, p: nalgebra::Vector2<f64>) -> (f64, f64) {
        (
            self.root_px + (p.x - self.root_x_m) * SCALE_PX_PER_M,
            self.ground_px - (p.y - self.ground_y_m) * SCALE_PX_PER_M,
        )
    }

    /// The forward ground position (m) drawn at pixel column `px`.
    pub fn x_m(&self, px: f64) -> f64 {
        self.root_x_m + (px - self.root_px) / SCALE_PX_PER_M
    }
}

impl Layout {
    /// The page for `frames` panels holding figures of `extent` over the ground at `ground_y`
    /// (m), above `plots` joint-angle plots.
    pub fn new(extent: FigureExtent, ground_y: f64, frames: usize, plots: usize) -> Self {
        let FigureExtent {
            min_dx,
            max_dx,
            min_y,
            max_y,
        } = extent;
        let panel_width =
            ((max_dx - min_dx) * SCALE_PX_PER_M + 2.0 * PANEL_PAD).max(MIN_PANEL_WIDTH);
        let figure_height = (max_y - min_y) * SCALE_PX_PER_M + 2.0 * PANEL_PAD;
        let panel_height = figure_height + PANEL_FOOTER;
        let strip_width = frames as f64 * panel_width + (frames - 1) as f64 * PANEL_GAP;
        let columns = plots.clamp(1, MAX_PLOT_COLUMNS);
        let plots_min_width =
            columns as f64 * (MIN_PLOT_WIDTH + PLOT_LEFT) + (columns - 1) as f64 * PLOT_GAP;
        let inner_width = strip_width.max(plots_min_width).max(MIN_INNER_WIDTH);
        let plot_width =
            (inner_width - columns as f64 * PLOT_LEFT - (columns - 1) as f64 * PLOT_GAP)
                / columns as f64;
        let plot_rows = plots.div_ceil(columns);
        let strip_top = MARGIN + HEADER;
        let plots_top = strip_top + panel_height + 40.0;
        let plot_row_height = PLOT_HEIGHT + 70.0;
        Self {
            width: inner_width + 2.0 * MARGIN,
            height: plots_top + plot_rows as f64 * plot_row_height + MARGIN - 20.0,
            extent,
            ground_y,
            panel_width,
            panel_height,
            strip_left: MARGIN + (inner_width - strip_width) / 2.0,
            strip_top,
            columns,
            plot_width,
            plots_top,
            plot_row_height,
        }
    }

    /// Left edge of panel `i`, px.
    pub fn panel_left(&self, i: usize) -> f64 {
        self.strip_left + i as f64 * (self.panel_width + PANEL_GAP)
    }

    /// The transform of a figure whose pelvis is at forward position `root_x_m` (m) into the
    /// panel whose left edge is `left` (px).
    pub fn panel_transform(&self, left: f64, root_x_m: f64) -> PanelTransform {
        PanelTransform {
            root_x_m,
            root_px: left + PANEL_PAD - self.extent.min_dx * SCALE_PX_PER_M,
            ground_y_m: self.ground_y,
            ground_px: self.strip_top
                + PANEL_PAD
                + (self.extent.max_y - self.ground_y) * SCALE_PX_PER_M,
        }
    }

    /// Top-left corner of the frame of plot `g` (row by row), px.
    pub fn plot_origin(&self, g: usize) -> (f64, f64) {
        let (row, column) = (g / self.columns, g % self.columns);
        (
            MARGIN + PLOT_LEFT + column as f64 * (self.plot_width + PLOT_LEFT + PLOT_GAP),
            self.plots_top + row as f64 * self.plot_row_height,
        )
    }
}
