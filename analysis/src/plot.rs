//! Charts written as both PNG and SVG.
//!
//! Each chart function writes `<dir>/<name>.png` and `<dir>/<name>.svg` (creating `dir` if
//! needed) and returns their paths as [`PlotFiles`]. Text is rendered with the embedded DejaVu
//! Sans font (registered with plotters on first use), so no system font library is needed. The
//! SVG files name the font family `sans-serif` and are laid out with DejaVu Sans metrics.
//!
//! * [`loglog_convergence`]: error against resolution on log–log axes, each series with its
//!   fitted power law and order in the legend, plus optional dashed reference slopes.
//! * [`line_plot`]: x–y lines plus scatter reference data (e.g. Ghia et al. profiles or
//!   experimental time series), linear axes with an optional log y axis.
//! * [`scatter_plot`]: point clouds as filled dots, one colour per group (e.g. particles by
//!   classification), linear axes with an optional equal aspect ratio.
//!
//! Invalid input (no series, empty or mismatched series, NaN, non-positive values on a log
//! axis, an empty range) is reported as an [`AnalysisError`]; nothing is written in that case.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, Ranged, ValueFormatter};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{register_font, FontDesc, FontFamily, FontStyle};

use crate::convergence::{fit_order, OrderFit};
use crate::error::{check_finite, check_len, AnalysisError, Result};

// ---------------------------------------------------------------------------------------------
// Font
// ---------------------------------------------------------------------------------------------

/// DejaVu Sans (see `assets/fonts/LICENSE-DejaVu.txt`).
static DEJAVU_SANS: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
static FONT_REGISTERED: OnceLock<bool> = OnceLock::new();
/// The family name our text uses. plotters writes it verbatim into the SVG `font-family`
/// attribute, where it is a CSS list: viewers use DejaVu Sans (whose metrics the layout was
/// computed with) if installed, and their generic sans-serif otherwise.
const FAMILY: &str = "DejaVu Sans, sans-serif";

/// Registers the embedded font with plotters (once per process), as `sans-serif` (plotters'
/// default family) and as [`FAMILY`].
fn ensure_font() -> Result<()> {
    let ok = *FONT_REGISTERED.get_or_init(|| {
        register_font("sans-serif", FontStyle::Normal, DEJAVU_SANS).is_ok()
            && register_font(FAMILY, FontStyle::Normal, DEJAVU_SANS).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(AnalysisError::Plot("the embedded DejaVu Sans font could not be parsed".to_string()))
    }
}

/// Width and height of `text` at `px` pixels (DejaVu Sans metrics).
fn text_size(text: &str, px: f64) -> (f64, f64) {
    FontDesc::new(FontFamily::Name(FAMILY), px, FontStyle::Normal)
        .box_size(text)
        .map(|(w, h)| (f64::from(w), f64::from(h)))
        .unwrap_or((0.6 * px * text.chars().count() as f64, px))
}

// ---------------------------------------------------------------------------------------------
// Public types
// ---------------------------------------------------------------------------------------------

/// The two files written by a chart function.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlotFiles {
    /// `<dir>/<name>.png`
    pub png: PathBuf,
    /// `<dir>/<name>.svg`
    pub svg: PathBuf,
}

/// Where the legend goes, inside the plotting area.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LegendPosition {
    /// The corner where the legend box covers the fewest data (default).
    #[default]
    Auto,
    /// Top left corner.
    UpperLeft,
    /// Top right corner.
    UpperRight,
    /// Bottom left corner.
    LowerLeft,
    /// Bottom right corner.
    LowerRight,
    /// No legend.
    Hidden,
}

/// One x–y data series with its legend label.
#[derive(Debug, Clone, PartialEq)]
pub struct XySeries {
    /// Legend label (an empty label leaves the series out of the legend).
    pub label: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates (same length as `x`).
    pub y: Vec<f64>,
}

impl XySeries {
    /// A series from separate x and y values (slices or vectors).
    pub fn new(label: impl Into<String>, x: impl Into<Vec<f64>>, y: impl Into<Vec<f64>>) -> Self {
        XySeries { label: label.into(), x: x.into(), y: y.into() }
    }

    /// A series from `(x, y)` pairs.
    pub fn from_points(label: impl Into<String>, points: &[(f64, f64)]) -> Self {
        XySeries {
            label: label.into(),
            x: points.iter().map(|p| p.0).collect(),
            y: points.iter().map(|p| p.1).collect(),
        }
    }
}

/// Which power law is drawn through a convergence series.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum FitLine {
    /// Fit all points of the series with [`fit_order`] if it has at least two (default); the
    /// fit's errors (e.g. all `dx` equal) are returned by the chart function.
    #[default]
    Auto,
    /// Draw this fit (e.g. one made on the asymptotic range only).
    Given(OrderFit),
    /// Markers only.
    None,
}

/// One convergence series: errors at several resolutions.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvergenceSeries {
    /// Legend label; the fitted order is appended (`"interp, regular: p = 2.01 ± 0.03"`).
    pub label: String,
    /// Resolutions (particle spacings), all > 0.
    pub dx: Vec<f64>,
    /// Errors, all > 0, same length as `dx`.
    pub error: Vec<f64>,
    /// The fitted line to draw.
    pub fit: FitLine,
}

impl ConvergenceSeries {
    /// A series whose order is fitted automatically over all its points.
    pub fn new(label: impl Into<String>, dx: impl Into<Vec<f64>>, error: impl Into<Vec<f64>>) -> Self {
        ConvergenceSeries { label: label.into(), dx: dx.into(), error: error.into(), fit: FitLine::Auto }
    }

    /// Draws (over the series' dx range) and reports in the legend this fit instead of
    /// fitting all points, e.g. a fit of the asymptotic range only.
    pub fn with_fit(mut self, fit: OrderFit) -> Self {
        self.fit = FitLine::Given(fit);
        self
    }

    /// Draws markers only, with no fitted line and no order in the legend.
    pub fn without_fit(mut self) -> Self {
        self.fit = FitLine::None;
        self
    }
}

/// Options of [`loglog_convergence`].
#[derive(Debug, Clone, PartialEq)]
pub struct ConvergencePlotOptions {
    /// Chart title (empty for none).
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// Orders of the dashed reference lines to draw (e.g. `vec![1.0, 2.0]`).
    pub reference_slopes: Vec<f64>,
    /// Legend placement.
    pub legend: LegendPosition,
    /// Image size in pixels (the SVG has the same nominal size).
    pub size: (u32, u32),
}

impl Default for ConvergencePlotOptions {
    fn default() -> Self {
        ConvergencePlotOptions {
            title: String::new(),
            x_label: "Δx".to_string(),
            y_label: "error".to_string(),
            reference_slopes: Vec::new(),
            legend: LegendPosition::Auto,
            size: (1000, 700),
        }
    }
}

impl ConvergencePlotOptions {
    /// Default options with this title (axes "Δx" and "error", 1000 × 700 px).
    pub fn new(title: impl Into<String>) -> Self {
        ConvergencePlotOptions { title: title.into(), ..Default::default() }
    }

    /// Sets the axis labels.
    pub fn labels(mut self, x_label: impl Into<String>, y_label: impl Into<String>) -> Self {
        self.x_label = x_label.into();
        self.y_label = y_label.into();
        self
    }

    /// Sets the reference slopes.
    pub fn reference_slopes(mut self, slopes: &[f64]) -> Self {
        self.reference_slopes = slopes.to_vec();
        self
    }

    /// Sets the legend position.
    pub fn legend(mut self, legend: LegendPosition) -> Self {
        self.legend = legend;
        self
    }

    /// Sets the image size in pixels.
    pub fn size(mut self, width: u32, height: u32) -> Self {
        self.size = (width, height);
        self
    }
}

/// Options of [`line_plot`].
#[derive(Debug, Clone, PartialEq)]
pub struct LinePlotOptions {
    /// Chart title (empty for none).
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// Logarithmic y axis (all y values must then be > 0).
    pub log_y: bool,
    /// Logarithmic x axis (all x values must then be > 0).
    pub log_x: bool,
    /// Fixed x range; by default the data range plus a small margin.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range; by default the data range plus a small margin.
    pub y_range: Option<(f64, f64)>,
    /// Legend placement.
    pub legend: LegendPosition,
    /// Image size in pixels (the SVG has the same nominal size).
    pub size: (u32, u32),
    /// A line with at most this many points also marks each point (filled, the line's
    /// colour, a shape per line), so that a sweep of a few values shows where it was measured;
    /// 0 marks none.
    pub marker_limit: usize,
}

/// The default [`LinePlotOptions::marker_limit`]: a sweep's few points are marked, a time
/// series or a profile of many is a bare line.
pub const MARKED_LINE_POINTS: usize = 30;

impl Default for LinePlotOptions {
    fn default() -> Self {
        LinePlotOptions {
            title: String::new(),
            x_label: "x".to_string(),
            y_label: "y".to_string(),
            log_y: false,
            log_x: false,
            x_range: None,
            y_range: None,
            legend: LegendPosition::Auto,
            size: (1000, 700),
            marker_limit: MARKED_LINE_POINTS,
        }
    }
}

impl LinePlotOptions {
    /// Options with this title and axis labels (linear axes, 1000 × 700 px).
    pub fn new(title: impl Into<String>, x_label: impl Into<String>, y_label: impl Into<String>) -> Self {
        LinePlotOptions { title: title.into(), x_label: x_label.into(), y_label: y_label.into(), ..Default::default() }
    }

    /// Makes the y axis logarithmic.
    pub fn log_y(mut self, log_y: bool) -> Self {
        self.log_y = log_y;
        self
    }

    /// Logarithmic x axis.
    pub fn log_x(mut self, log_x: bool) -> Self {
        self.log_x = log_x;
        self
    }

    /// Fixes the x range.
    pub fn x_range(mut self, lo: f64, hi: f64) -> Self {
        self.x_range = Some((lo, hi));
        self
    }

    /// Fixes the y range.
    pub fn y_range(mut self, lo: f64, hi: f64) -> Self {
        self.y_range = Some((lo, hi));
        self
    }

    /// Sets the legend position.
    pub fn legend(mut self, legend: LegendPosition) -> Self {
        self.legend = legend;
        self
    }

    /// Sets the image size in pixels.
    pub fn size(mut self, width: u32, height: u32) -> Self {
        self.size = (width, height);
        self
    }

    /// Sets how many points a line may have and still mark them ([`Self::marker_limit`]).
    pub fn marker_limit(mut self, limit: usize) -> Self {
        self.marker_limit = limit;
        self
    }
}

/// Options of [`scatter_plot`].
#[derive(Debug, Clone, PartialEq)]
pub struct ScatterPlotOptions {
    /// Chart title (empty for none).
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// Dot radius in base pixels (scaled with the image).
    pub radius: f64,
    /// One unit on x as long as one unit on y (the data ranges are widened to fit the plot).
    pub equal_aspect: bool,
    /// Colour of each group as `[r, g, b]`; groups beyond the list take the default palette.
    pub colors: Vec<[u8; 3]>,
    /// Legend placement.
    pub legend: LegendPosition,
    /// Image size in pixels (the SVG has the same nominal size).
    pub size: (u32, u32),
}

impl Default for ScatterPlotOptions {
    fn default() -> Self {
        ScatterPlotOptions {
            title: String::new(),
            x_label: "x".to_string(),
            y_label: "y".to_string(),
            radius: 3.0,
            equal_aspect: false,
            colors: Vec::new(),
            legend: LegendPosition::Auto,
            size: (1000, 700),
        }
    }
}

impl ScatterPlotOptions {
    /// Options with this title and axis labels (linear axes, 1000 × 700 px, dots of radius 3).
    pub fn new(title: impl Into<String>, x_label: impl Into<String>, y_label: impl Into<String>) -> Self {
        ScatterPlotOptions {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            ..Default::default()
        }
    }

    /// Sets the dot radius in base pixels.
    pub fn radius(mut self, radius: f64) -> Self {
        self.radius = radius;
        self
    }

    /// Makes one unit on x as long as one unit on y.
    pub fn equal_aspect(mut self, equal: bool) -> Self {
        self.equal_aspect = equal;
        self
    }

    /// Sets the group colours (`[r, g, b]`, in group order).
    pub fn colors(mut self, colors: &[[u8; 3]]) -> Self {
        self.colors = colors.to_vec();
        self
    }

    /// Sets the legend position.
    pub fn legend(mut self, legend: LegendPosition) -> Self {
        self.legend = legend;
        self
    }

    /// Sets the image size in pixels.
    pub fn size(mut self, width: u32, height: u32) -> Self {
        self.size = (width, height);
        self
    }
}

// ---------------------------------------------------------------------------------------------
// Public chart functions
// ---------------------------------------------------------------------------------------------

/// Log–log convergence chart: `error` against `dx` for each series, with markers, its fitted
/// power law (solid line over the series' dx range) and the fitted order in the legend as
/// `"<label>: p = 2.01 ± 0.03"`, where `±` is the 95 % confidence half-width
/// ([`OrderFit::ci95_half_width`]; omitted for two-point fits). Each reference slope `q` is a
/// dashed grey line `∝ dx^q` across the data's dx range, placed below the data at the coarse
/// end.
///
/// Writes `<dir>/<name>.png` and `<dir>/<name>.svg`.
pub fn loglog_convergence(
    dir: impl AsRef<Path>,
    name: &str,
    series: &[ConvergenceSeries],
    options: &ConvergencePlotOptions,
) -> Result<PlotFiles> {
    let spec = convergence_spec(series, options)?;
    write_chart(dir.as_ref(), name, &spec)
}

/// Line chart: each of `lines` as a solid coloured line (with filled markers on its points when
/// it has at most [`LinePlotOptions::marker_limit`]), each of `references` as hollow black
/// markers (distinct shapes), e.g. simulated velocity profiles against Ghia et al.'s points.
/// Linear axes, or log axes with [`LinePlotOptions::log_y`] and [`LinePlotOptions::log_x`].
///
/// Writes `<dir>/<name>.png` and `<dir>/<name>.svg`.
pub fn line_plot(
    dir: impl AsRef<Path>,
    name: &str,
    lines: &[XySeries],
    references: &[XySeries],
    options: &LinePlotOptions,
) -> Result<PlotFiles> {
    let spec = line_spec(lines, references, options)?;
    write_chart(dir.as_ref(), name, &spec)
}

/// Scatter chart: each group of `groups` as filled dots of one colour (from
/// [`ScatterPlotOptions::colors`], else the palette), drawn in order (later groups on top),
/// with the group's label and point count in the legend. Empty groups are left out, legend
/// included; at least one group must have points.
///
/// Writes `<dir>/<name>.png` and `<dir>/<name>.svg`.
pub fn scatter_plot(
    dir: impl AsRef<Path>,
    name: &str,
    groups: &[XySeries],
    options: &ScatterPlotOptions,
) -> Result<PlotFiles> {
    let spec = scatter_spec(groups, options)?;
    write_chart(dir.as_ref(), name, &spec)
}

// ---------------------------------------------------------------------------------------------
// Chart description (backend independent)
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Marker {
    Circle,
    /// A filled circle without the white rim (for dense point clouds).
    Dot,
    Square,
    TriangleUp,
    Diamond,
    TriangleDown,
    Pentagon,
    Cross,
    Plus,
}

const MARKERS: [Marker; 8] = [
    Marker::Circle,
    Marker::Square,
    Marker::TriangleUp,
    Marker::Diamond,
    Marker::TriangleDown,
    Marker::Pentagon,
    Marker::Cross,
    Marker::Plus,
];

/// Tableau-10 without its grey (kept for reference lines).
const PALETTE: [RGBColor; 9] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Line style; widths and dashes in base pixels (scaled with the image).
#[derive(Debug, Clone, Copy)]
struct LineStyle {
    color: RGBColor,
    width: f64,
    dash: Option<(f64, f64)>,
}

#[derive(Debug, Clone, Copy)]
struct MarkerStyle {
    kind: Marker,
    color: RGBColor,
    filled: bool,
    radius: f64,
}

#[derive(Debug, Clone)]
enum Item {
    Line { pts: Vec<(f64, f64)>, style: LineStyle },
    Markers { pts: Vec<(f64, f64)>, style: MarkerStyle },
}

#[derive(Debug, Clone)]
struct LegendEntry {
    text: String,
    line: Option<LineStyle>,
    marker: Option<MarkerStyle>,
}

#[derive(Debug, Clone)]
struct Spec {
    title: String,
    x_label: String,
    y_label: String,
    x_log: bool,
    y_log: bool,
    x_range: (f64, f64),
    y_range: (f64, f64),
    items: Vec<Item>,
    legend: Vec<LegendEntry>,
    legend_pos: LegendPosition,
    size: (u32, u32),
    /// Preferred major x ticks (the resolutions of a convergence study), used if they fit.
    x_ticks_at: Option<Vec<f64>>,
}

fn check_xy(what: &str, x: &[f64], y: &[f64], x_log: bool, y_log: bool) -> Result<()> {
    if x.is_empty() {
        return Err(AnalysisError::Empty(format!("{what} has no points")));
    }
    check_len(&format!("{what}: y values"), x.len(), y.len())?;
    let xs = format!("{what}: x values");
    let ys = format!("{what}: y values");
    check_finite(&xs, x)?;
    check_finite(&ys, y)?;
    if x_log {
        crate::error::check_positive(&format!("{xs} (log axis)"), x)?;
    }
    if y_log {
        crate::error::check_positive(&format!("{ys} (log axis)"), y)?;
    }
    Ok(())
}

fn check_size(size: (u32, u32)) -> Result<()> {
    if size.0 < 200 || size.1 < 150 || size.0 > 10_000 || size.1 > 10_000 {
        return Err(AnalysisError::InvalidArgument(format!(
            "image size {}x{} px is outside 200x150 ..= 10000x10000",
            size.0, size.1
        )));
    }
    Ok(())
}

fn extent(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)))
}

/// Data extent plus a margin (5 % of the span on each side, in log space for a log axis).
fn padded_range(lo: f64, hi: f64, log: bool) -> (f64, f64) {
    if log {
        let (a, b) = (lo.log10(), hi.log10());
        let (a, b) = if b - a < 1e-9 { (a - 0.3, b + 0.3) } else { (a, b) };
        let pad = 0.05 * (b - a);
        (10f64.powf(a - pad), 10f64.powf(b + pad))
    } else {
        let span = hi - lo;
        if span <= 1e-12 * lo.abs().max(hi.abs()) || span == 0.0 {
            let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
            (lo - d, hi + d)
        } else {
            (lo - 0.04 * span, hi + 0.04 * span)
        }
    }
}

fn user_range(what: &str, r: (f64, f64), log: bool) -> Result<(f64, f64)> {
    let (lo, hi) = r;
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return Err(AnalysisError::InvalidArgument(format!("{what} ({lo}, {hi}) must be finite with lo < hi")));
    }
    if log && lo <= 0.0 {
        return Err(AnalysisError::NonPositive { what: format!("{what} (log axis)"), index: 0, value: lo });
    }
    Ok(r)
}

/// Legend text of a convergence series.
fn fit_label(label: &str, fit: Option<&OrderFit>) -> String {
    let Some(f) = fit else {
        return label.to_string();
    };
    let p = match f.ci95_half_width() {
        Some(h) => format!("p = {:.2} ± {:.2}", f.order, h),
        None => format!("p = {:.2}", f.order),
    };
    if label.is_empty() {
        p
    } else {
        format!("{label}: {p}")
    }
}

fn fmt_order(q: f64) -> String {
    if q == q.round() {
        format!("{q:.0}")
    } else {
        format!("{q}")
    }
}

fn convergence_spec(series: &[ConvergenceSeries], opt: &ConvergencePlotOptions) -> Result<Spec> {
    check_size(opt.size)?;
    if series.is_empty() {
        return Err(AnalysisError::Empty("no convergence series to plot".to_string()));
    }
    if let Some((i, q)) = opt.reference_slopes.iter().enumerate().find(|(_, q)| !q.is_finite()) {
        return Err(AnalysisError::NonFinite { what: "reference slopes".to_string(), index: i, value: *q });
    }
    let mut items = Vec::new();
    let mut legend = Vec::new();
    let mut fit_pts: Vec<(f64, f64)> = Vec::new();
    for (i, s) in series.iter().enumerate() {
        let what = format!("convergence series {i} (\"{}\")", s.label);
        check_xy(&what, &s.dx, &s.error, true, true)?;
        let fit = match s.fit {
            FitLine::Auto if s.dx.len() >= 2 => Some(fit_order(&s.dx, &s.error)?),
            FitLine::Given(f) => {
                if !(f.order.is_finite() && f.log_constant.is_finite()) {
                    return Err(AnalysisError::InvalidArgument(format!(
                        "{what}: the given fit has a non-finite order or constant"
                    )));
                }
                Some(f)
            }
            _ => None,
        };
        let color = PALETTE[i % PALETTE.len()];
        let marker = MarkerStyle { kind: MARKERS[i % MARKERS.len()], color, filled: true, radius: 6.0 };
        let line = LineStyle { color, width: 2.0, dash: None };
        let pts: Vec<(f64, f64)> = s.dx.iter().copied().zip(s.error.iter().copied()).collect();
        if let Some(f) = &fit {
            let (lo, hi) = extent(s.dx.iter().copied());
            let ends = vec![(lo, f.predict(lo)), (hi, f.predict(hi))];
            if ends.iter().any(|p| !(p.1.is_finite() && p.1 > 0.0)) {
                return Err(AnalysisError::InvalidArgument(format!(
                    "{what}: the fitted line leaves the positive range"
                )));
            }
            fit_pts.extend(&ends);
            items.push(Item::Line { pts: ends, style: line });
        }
        items.push(Item::Markers { pts, style: marker });
        let text = fit_label(&s.label, fit.as_ref());
        if !text.is_empty() {
            legend.push(LegendEntry { text, line: fit.map(|_| line), marker: Some(marker) });
        }
    }
    let all = || series.iter().flat_map(|s| s.dx.iter().copied().zip(s.error.iter().copied()));
    let (xlo, xhi) = extent(all().map(|p| p.0));
    // Reference lines end at the coarse end, a factor 2.5 below the lowest series there.
    let anchor = series
        .iter()
        .map(|s| {
            let j = (0..s.dx.len()).max_by(|&a, &b| s.dx[a].total_cmp(&s.dx[b])).unwrap_or(0);
            s.error[j]
        })
        .fold(f64::INFINITY, f64::min)
        / 2.5;
    const REF_STYLES: [(u8, (f64, f64)); 4] =
        [(60, (10.0, 6.0)), (110, (4.0, 4.0)), (40, (16.0, 5.0)), (140, (2.0, 4.0))];
    for (k, &q) in opt.reference_slopes.iter().enumerate() {
        let (g, dash) = REF_STYLES[k % REF_STYLES.len()];
        let style = LineStyle { color: RGBColor(g, g, g), width: 1.5, dash: Some(dash) };
        let pts: Vec<(f64, f64)> = if xhi > xlo {
            vec![(xlo, anchor * (xlo / xhi).powf(q)), (xhi, anchor)]
        } else {
            vec![(xlo * 0.8, anchor * 0.8f64.powf(q)), (xhi, anchor)]
        };
        if pts.iter().any(|p| !(p.1.is_finite() && p.1 > 0.0)) {
            return Err(AnalysisError::InvalidArgument(format!("reference slope {q} leaves the representable range")));
        }
        fit_pts.extend(&pts);
        items.push(Item::Line { pts, style });
        legend.push(LegendEntry { text: format!("slope {}", fmt_order(q)), line: Some(style), marker: None });
    }
    // Draw reference lines first, then fits, then markers (on top).
    items.sort_by_key(|it| match it {
        Item::Line { style, .. } if style.dash.is_some() => 0,
        Item::Line { .. } => 1,
        Item::Markers { .. } => 2,
    });
    let (ylo, yhi) = extent(all().map(|p| p.1).chain(fit_pts.iter().map(|p| p.1)));
    let (xlo, xhi) = extent(all().map(|p| p.0).chain(fit_pts.iter().map(|p| p.0)));
    // Label the resolutions themselves when there are few distinct ones.
    let mut dxs: Vec<f64> = all().map(|p| p.0).collect();
    dxs.sort_by(f64::total_cmp);
    dxs.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * b.abs());
    let x_ticks_at = (2..=10).contains(&dxs.len()).then_some(dxs);
    Ok(Spec {
        title: opt.title.clone(),
        x_label: opt.x_label.clone(),
        y_label: opt.y_label.clone(),
        x_log: true,
        y_log: true,
        x_range: padded_range(xlo, xhi, true),
        y_range: padded_range(ylo, yhi, true),
        items,
        legend,
        legend_pos: opt.legend,
        size: opt.size,
        x_ticks_at,
    })
}

fn line_spec(lines: &[XySeries], refs: &[XySeries], opt: &LinePlotOptions) -> Result<Spec> {
    check_size(opt.size)?;
    if lines.is_empty() && refs.is_empty() {
        return Err(AnalysisError::Empty("no series to plot".to_string()));
    }
    let mut items = Vec::new();
    let mut legend = Vec::new();
    for (i, s) in lines.iter().enumerate() {
        check_xy(&format!("line {i} (\"{}\")", s.label), &s.x, &s.y, opt.log_x, opt.log_y)?;
        let style = LineStyle {
            color: PALETTE[i % PALETTE.len()],
            width: 2.5,
            dash: ((i / PALETTE.len()) % 2 == 1).then_some((12.0, 6.0)),
        };
        let pts: Vec<(f64, f64)> = s.x.iter().copied().zip(s.y.iter().copied()).collect();
        let marker = (pts.len() <= opt.marker_limit).then_some(MarkerStyle {
            kind: MARKERS[i % MARKERS.len()],
            color: style.color,
            filled: true,
            radius: 5.0,
        });
        items.push(Item::Line { pts: pts.clone(), style });
        if let Some(marker) = marker {
            items.push(Item::Markers { pts, style: marker });
        }
        if !s.label.is_empty() {
            legend.push(LegendEntry { text: s.label.clone(), line: Some(style), marker });
        }
    }
    const REF_COLORS: [RGBColor; 3] = [BLACK, RGBColor(90, 90, 90), RGBColor(150, 0, 0)];
    for (i, s) in refs.iter().enumerate() {
        check_xy(&format!("reference {i} (\"{}\")", s.label), &s.x, &s.y, opt.log_x, opt.log_y)?;
        let style = MarkerStyle {
            kind: MARKERS[i % MARKERS.len()],
            color: REF_COLORS[(i / MARKERS.len()) % REF_COLORS.len()],
            filled: false,
            radius: 5.5,
        };
        let pts = s.x.iter().copied().zip(s.y.iter().copied()).collect();
        items.push(Item::Markers { pts, style });
        if !s.label.is_empty() {
            legend.push(LegendEntry { text: s.label.clone(), line: None, marker: Some(style) });
        }
    }
    let all = || lines.iter().chain(refs).flat_map(|s| s.x.iter().copied().zip(s.y.iter().copied()));
    let x_range = match opt.x_range {
        Some(r) => user_range("x range", r, opt.log_x)?,
        None => {
            let (lo, hi) = extent(all().map(|p| p.0));
            padded_range(lo, hi, opt.log_x)
        }
    };
    let y_range = match opt.y_range {
        Some(r) => user_range("y range", r, opt.log_y)?,
        None => {
            let (lo, hi) = extent(all().map(|p| p.1));
            padded_range(lo, hi, opt.log_y)
        }
    };
    Ok(Spec {
        title: opt.title.clone(),
        x_label: opt.x_label.clone(),
        y_label: opt.y_label.clone(),
        x_log: opt.log_x,
        y_log: opt.log_y,
        x_range,
        y_range,
        items,
        legend,
        legend_pos: opt.legend,
        size: opt.size,
        x_ticks_at: None,
    })
}

fn scatter_spec(groups: &[XySeries], opt: &ScatterPlotOptions) -> Result<Spec> {
    check_size(opt.size)?;
    if !(opt.radius.is_finite() && opt.radius > 0.0) {
        return Err(AnalysisError::InvalidArgument(format!("dot radius {} must be positive", opt.radius)));
    }
    let mut items = Vec::new();
    let mut legend = Vec::new();
    for (i, g) in groups.iter().enumerate() {
        if g.x.is_empty() && g.y.is_empty() {
            continue;
        }
        check_xy(&format!("group {i} (\"{}\")", g.label), &g.x, &g.y, false, false)?;
        let color = opt.colors.get(i).map(|&[r, g, b]| RGBColor(r, g, b)).unwrap_or(PALETTE[i % PALETTE.len()]);
        let style = MarkerStyle { kind: Marker::Dot, color, filled: true, radius: opt.radius };
        items.push(Item::Markers { pts: g.x.iter().copied().zip(g.y.iter().copied()).collect(), style });
        if !g.label.is_empty() {
            let legend_dot = MarkerStyle { radius: opt.radius.max(4.0), ..style };
            legend.push(LegendEntry {
                text: format!("{} ({})", g.label, g.x.len()),
                line: None,
                marker: Some(legend_dot),
            });
        }
    }
    if items.is_empty() {
        return Err(AnalysisError::Empty("no points to plot".to_string()));
    }
    let all = || groups.iter().flat_map(|g| g.x.iter().copied().zip(g.y.iter().copied()));
    let (xlo, xhi) = extent(all().map(|p| p.0));
    let (ylo, yhi) = extent(all().map(|p| p.1));
    let mut x_range = padded_range(xlo, xhi, false);
    let mut y_range = padded_range(ylo, yhi, false);
    let mut spec = Spec {
        title: opt.title.clone(),
        x_label: opt.x_label.clone(),
        y_label: opt.y_label.clone(),
        x_log: false,
        y_log: false,
        x_range,
        y_range,
        items,
        legend,
        legend_pos: opt.legend,
        size: opt.size,
        x_ticks_at: None,
    };
    if opt.equal_aspect {
        // Widen the range that is short for its side of the plotting area (the layout of the
        // widened ranges differs from this one only by the width of the y tick labels).
        let (w, h) = layout(&spec).plot_size;
        let (dx, dy) = (x_range.1 - x_range.0, y_range.1 - y_range.0);
        if dx / w < dy / h {
            let grow = 0.5 * (dy / h * w - dx);
            x_range = (x_range.0 - grow, x_range.1 + grow);
        } else {
            let grow = 0.5 * (dx / w * h - dy);
            y_range = (y_range.0 - grow, y_range.1 + grow);
        }
        spec.x_range = x_range;
        spec.y_range = y_range;
    }
    Ok(spec)
}

// ---------------------------------------------------------------------------------------------
// Axes and ticks
// ---------------------------------------------------------------------------------------------

/// A linear or logarithmic axis with precomputed ticks; implements plotters' [`Ranged`].
#[derive(Debug, Clone)]
struct Axis {
    lo: f64,
    hi: f64,
    log: bool,
    major: Vec<f64>,
    labels: Vec<String>,
    minor: Vec<f64>,
}

impl Axis {
    /// Position of `v` as a fraction of the axis (0 at `lo`, 1 at `hi`).
    fn frac(&self, v: f64) -> f64 {
        if self.log {
            (v.ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln())
        } else {
            (v - self.lo) / (self.hi - self.lo)
        }
    }
}

impl Ranged for Axis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let t = self.frac(*v);
        let p = f64::from(limit.0) + t * f64::from(limit.1 - limit.0);
        p.round().clamp(-1e7, 1e7) as i32
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.max_num_points() == 0 {
            Vec::new()
        } else if hint.weight().allow_light_points() {
            self.minor.clone()
        } else {
            self.major.clone()
        }
    }

    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

impl ValueFormatter<f64> for Axis {
    fn format_ext(&self, v: &f64) -> String {
        self.major.iter().position(|m| m == v).map(|i| self.labels[i].clone()).unwrap_or_default()
    }
}

#[derive(Debug, Clone, Default)]
struct Ticks {
    major: Vec<f64>,
    labels: Vec<String>,
    minor: Vec<f64>,
}

/// Typographic minus sign for a leading `-`.
fn minus(s: String) -> String {
    match s.strip_prefix('-') {
        Some(rest) => format!("−{rest}"),
        None => s,
    }
}

fn superscript(n: i32) -> String {
    n.to_string()
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            '0' => '⁰',
            '1' => '¹',
            '2' => '²',
            '3' => '³',
            '4' => '⁴',
            '5' => '⁵',
            '6' => '⁶',
            '7' => '⁷',
            '8' => '⁸',
            _ => '⁹',
        })
        .collect()
}

/// `m·10^k` as the nearest `f64`.
fn mk(m: u32, k: i32) -> f64 {
    format!("{m}e{k}").parse().unwrap_or(f64::NAN)
}

/// Ticks `m·10^k` (for the given mantissas) inside `[lo, hi]`.
fn log_candidates(lo: f64, hi: f64, mantissas: &[u32], stride: i32) -> Vec<(u32, i32)> {
    let k0 = lo.log10().floor() as i32 - 1;
    let k1 = hi.log10().ceil() as i32 + 1;
    let mut out = Vec::new();
    for k in k0..=k1 {
        if k.rem_euclid(stride) != 0 {
            continue;
        }
        for &m in mantissas {
            let v = mk(m, k);
            if v >= lo * (1.0 - 1e-12) && v <= hi * (1.0 + 1e-12) {
                out.push((m, k));
            }
        }
    }
    out
}

fn log_label(m: u32, k: i32, plain: bool) -> String {
    if plain {
        let d = (-k).max(0) as usize;
        format!("{:.*}", d, mk(m, k))
    } else if m == 1 {
        format!("10{}", superscript(k))
    } else {
        format!("{m}×10{}", superscript(k))
    }
}

/// Label of an arbitrary positive tick value with at most `sig` significant figures:
/// plain decimal (`0.0025`) or `2.5×10⁻⁴`.
fn value_label(v: f64, sig: usize, plain: bool) -> String {
    let s = format!("{:.*e}", sig - 1, v);
    let (mant, ex) = s.split_once('e').unwrap_or((&s, "0"));
    let ex: i32 = ex.parse().unwrap_or(0);
    let trim = |t: String| {
        if t.contains('.') {
            t.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            t
        }
    };
    if plain {
        let d = (sig as i32 - 1 - ex).max(0) as usize;
        trim(format!("{v:.d$}"))
    } else {
        let m = trim(mant.to_string());
        if m == "1" {
            format!("10{}", superscript(ex))
        } else {
            format!("{m}×10{}", superscript(ex))
        }
    }
}

/// Major ticks at given values (e.g. the resolutions of a study) on a log axis, if they all
/// have short plain-decimal labels (at most three significant figures, `1e-3 ≤ v < 1e4`);
/// otherwise `None` (1/N spacings such as 0.003125 read better on a standard log axis).
fn value_ticks(lo: f64, hi: f64, values: &[f64]) -> Option<Ticks> {
    let major: Vec<f64> = values.iter().copied().filter(|&v| v >= lo && v <= hi).collect();
    let nice = major.iter().all(|&v| (1e-3..1e4).contains(&v) && value_label(v, 3, true).parse() == Ok(v));
    if !nice {
        return None;
    }
    let labels = major.iter().map(|&v| value_label(v, 3, true)).collect();
    let minor = log_candidates(lo, hi, &[1, 2, 3, 4, 5, 6, 7, 8, 9], 1).into_iter().map(|(m, k)| mk(m, k)).collect();
    Some(Ticks { major, labels, minor })
}

fn log_ticks(lo: f64, hi: f64, mantissas: &[u32], stride: i32) -> Ticks {
    let mk_list = log_candidates(lo, hi, mantissas, stride);
    let decades = (hi / lo).log10();
    let plain = decades < 4.0 && mk_list.iter().all(|&(m, k)| (1e-3..1e4).contains(&mk(m, k)));
    let major: Vec<f64> = mk_list.iter().map(|&(m, k)| mk(m, k)).collect();
    let labels = mk_list.iter().map(|&(m, k)| log_label(m, k, plain)).collect();
    // Minor grid: the remaining 1..9 multiples (or the skipped decades when thinned).
    let minor_set: Vec<(u32, i32)> = if stride == 1 {
        if mantissas.len() < 9 {
            log_candidates(lo, hi, &[1, 2, 3, 4, 5, 6, 7, 8, 9], 1)
        } else {
            Vec::new()
        }
    } else if decades <= 30.0 {
        log_candidates(lo, hi, &[1], 1)
    } else {
        Vec::new()
    };
    let minor = minor_set.into_iter().filter(|mk_| !mk_list.contains(mk_)).map(|(m, k)| mk(m, k)).collect();
    Ticks { major, labels, minor }
}

fn linear_ticks(lo: f64, hi: f64, target: usize) -> Ticks {
    let raw = (hi - lo) / target.max(1) as f64;
    let e = raw.log10().floor() as i32;
    let mag = 10f64.powi(e);
    let (m, extra) = [(1.0, 0), (2.0, 0), (2.5, 1), (5.0, 0), (10.0, -1)]
        .into_iter()
        .find(|(m, _)| m * mag >= raw * (1.0 - 1e-9))
        .unwrap_or((10.0, -1));
    let step = m * mag;
    let step_exp = e - extra; // decimal exponent of the last significant digit of the step
    let i0 = (lo / step - 1e-9).ceil() as i64;
    let i1 = (hi / step + 1e-9).floor() as i64;
    let major: Vec<f64> = (i0..=i1).map(|i| i as f64 * step).collect();
    let amax = major.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    let sci = amax >= 1e6 || (amax > 0.0 && amax < 1e-3);
    let labels = major
        .iter()
        .map(|&v| {
            if v.abs() < step * 1e-6 {
                "0".to_string()
            } else if sci {
                let s = format!("{v:.12e}");
                let ex: i32 = s.rsplit_once('e').and_then(|t| t.1.parse().ok()).unwrap_or(0);
                let d = (ex - step_exp).max(0) as usize;
                minus(format!("{:.*}×10{}", d, v / 10f64.powi(ex), superscript(ex)))
            } else {
                let d = (-step_exp).max(0) as usize;
                minus(format!("{v:.d$}"))
            }
        })
        .collect();
    Ticks { major, labels, minor: Vec::new() }
}

/// Whether the labels fit along an axis of `len` pixels without overlapping.
/// `extent(label)` is the label's size along the axis, `gap` the minimum clear space.
fn labels_fit(axis: &Axis, len: f64, extent: impl Fn(&str) -> f64, gap: f64) -> bool {
    let pos: Vec<f64> = axis.major.iter().map(|&v| axis.frac(v) * len).collect();
    pos.windows(2)
        .zip(axis.labels.windows(2))
        .all(|(p, l)| (p[1] - p[0]).abs() >= 0.5 * (extent(&l[0]) + extent(&l[1])) + gap)
}

/// Chooses the richest tick set whose labels fit.
#[allow(clippy::too_many_arguments)]
fn make_axis(
    lo: f64,
    hi: f64,
    log: bool,
    preferred: Option<&[f64]>,
    len: f64,
    extent: impl Fn(&str) -> f64,
    gap: f64,
    min_spacing: f64,
) -> Axis {
    let build = |t: Ticks| Axis { lo, hi, log, major: t.major, labels: t.labels, minor: t.minor };
    let ok = |a: &Axis| labels_fit(a, len, &extent, gap.max(0.0)) && spacing_ok(a, len, min_spacing);
    let mut candidates: Vec<Axis> = Vec::new();
    if let Some(t) = preferred.filter(|_| log).and_then(|v| value_ticks(lo, hi, v)) {
        candidates.push(build(t));
    }
    if log {
        let mut standard: Vec<Axis> = Vec::new();
        let decades = log_candidates(lo, hi, &[1], 1).len();
        if decades >= 3 {
            for stride in [1, 2, 3, 4, 5, 10, 20, 50] {
                standard.push(build(log_ticks(lo, hi, &[1], stride)));
            }
        } else {
            let b = log_ticks(lo, hi, &[1, 2, 5], 1);
            let a = log_ticks(lo, hi, &[1], 1);
            let c = log_ticks(lo, hi, &[1, 2, 3, 4, 5, 6, 7, 8, 9], 1);
            let nb = b.major.len();
            if nb >= 3 {
                standard.push(build(b.clone()));
            }
            if a.major.len() >= 2 {
                standard.push(build(a));
            }
            if c.major.len() >= 2 {
                standard.push(build(c));
            }
            if nb == 2 {
                standard.push(build(b));
            }
        }
        if standard.is_empty() {
            // Less than a factor ~2 between the ends: linear ticks on the log axis.
            for target in (2..=6).rev() {
                standard.push(build(linear_ticks(lo, hi, target)));
            }
        }
        candidates.extend(standard);
    } else {
        for target in (2..=8).rev() {
            candidates.push(build(linear_ticks(lo, hi, target)));
        }
    }
    let fallback = candidates.last().cloned();
    candidates.into_iter().find(|a| ok(a) && a.major.len() >= 2).or(fallback).unwrap_or_else(|| build(Ticks::default()))
}

fn spacing_ok(a: &Axis, len: f64, min_spacing: f64) -> bool {
    let pos: Vec<f64> = a.major.iter().map(|&v| a.frac(v) * len).collect();
    pos.windows(2).all(|p| (p[1] - p[0]).abs() >= min_spacing)
}

// ---------------------------------------------------------------------------------------------
// Layout and rendering
// ---------------------------------------------------------------------------------------------

struct Layout {
    scale: f64,
    title_px: f64,
    desc_px: f64,
    tick_px: f64,
    legend_px: f64,
    margin: (u32, u32, u32, u32), // top, right, bottom, left
    x_area: u32,
    y_area: u32,
    x_axis: Axis,
    y_axis: Axis,
    /// Width and height of the plotting area in pixels (as laid out; plotters' caption
    /// spacing can move the height by a few pixels).
    plot_size: (f64, f64),
}

/// Tick mark length in pixels at scale `s` (plotters puts labels at twice this distance).
fn tick_len(s: f64) -> i32 {
    (5.0 * s).round().max(3.0) as i32
}

/// Width of thin rules (frame, axes, grid) at scale `s`.
fn rule(s: f64) -> u32 {
    s.round().max(1.0) as u32
}

fn layout(spec: &Spec) -> Layout {
    let (w, h) = (f64::from(spec.size.0), f64::from(spec.size.1));
    let s = (w / 1000.0).min(h / 700.0).max(0.4);
    let title_px = (26.0 * s).round();
    let desc_px = (22.0 * s).round();
    let tick_px = (18.0 * s).round();
    let legend_px = (17.0 * s).round();
    let margin_top = if spec.title.is_empty() { 20.0 * s } else { 14.0 * s };
    let title_h = if spec.title.is_empty() { 0.0 } else { text_size(&spec.title, title_px).1 + 10.0 + 12.0 * s };
    let margin =
        (margin_top.round() as u32, (36.0 * s).round() as u32, (12.0 * s).round() as u32, (14.0 * s).round() as u32);
    let label_dist = f64::from(2 * tick_len(s));
    let desc_h = if spec.x_label.is_empty() { 0.0 } else { text_size(&spec.x_label, desc_px).1 + 12.0 * s };
    let x_area = label_dist + text_size("0123456789", tick_px).1 + 6.0 * s + desc_h;
    let plot_h = h - f64::from(margin.0 + margin.2) - title_h - x_area - f64::from(title_h > 0.0) * 2.0;
    let y_axis = make_axis(
        spec.y_range.0,
        spec.y_range.1,
        spec.y_log,
        None,
        plot_h.max(50.0),
        |l| text_size(l, tick_px).1,
        0.8 * tick_px,
        45.0 * s,
    );
    let y_label_w = y_axis.labels.iter().map(|l| text_size(l, tick_px).0).fold(0.0, f64::max);
    let y_desc_w = if spec.y_label.is_empty() { 0.0 } else { text_size(&spec.y_label, desc_px).1 + 14.0 * s };
    let y_area = label_dist + y_label_w + 4.0 * s + y_desc_w;
    let plot_w = w - f64::from(margin.1 + margin.3) - y_area;
    let x_axis = make_axis(
        spec.x_range.0,
        spec.x_range.1,
        spec.x_log,
        spec.x_ticks_at.as_deref(),
        plot_w.max(50.0),
        |l| text_size(l, tick_px).0,
        1.2 * tick_px,
        60.0 * s,
    );
    Layout {
        scale: s,
        title_px,
        desc_px,
        tick_px,
        legend_px,
        margin,
        x_area: x_area.round() as u32,
        y_area: y_area.round() as u32,
        x_axis,
        y_axis,
        plot_size: (plot_w.max(50.0), plot_h.max(50.0)),
    }
}

type Pt = (f64, f64);

/// Plot rectangle in backend pixels (f64): left, right, top, bottom.
#[derive(Debug, Clone, Copy)]
struct PixRect {
    l: f64,
    r: f64,
    t: f64,
    b: f64,
}

impl PixRect {
    fn contains(&self, p: Pt, tol: f64) -> bool {
        p.0 >= self.l - tol && p.0 <= self.r + tol && p.1 >= self.t - tol && p.1 <= self.b + tol
    }
}

/// Liang–Barsky clipping of segment `p–q` to `r`.
fn clip(p: Pt, q: Pt, r: &PixRect) -> Option<(Pt, Pt)> {
    let (dx, dy) = (q.0 - p.0, q.1 - p.1);
    let mut t0 = 0.0_f64;
    let mut t1 = 1.0_f64;
    for (pk, qk) in [(-dx, p.0 - r.l), (dx, r.r - p.0), (-dy, p.1 - r.t), (dy, r.b - p.1)] {
        if pk == 0.0 {
            if qk < 0.0 {
                return None;
            }
        } else {
            let t = qk / pk;
            if pk < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t0 <= t1).then_some(((p.0 + t0 * dx, p.1 + t0 * dy), (p.0 + t1 * dx, p.1 + t1 * dy)))
}

/// Splits a pixel polyline into the visible pieces inside `r`.
fn clip_polyline(pts: &[Pt], r: &PixRect) -> Vec<Vec<Pt>> {
    let mut out: Vec<Vec<Pt>> = Vec::new();
    let mut cur: Vec<Pt> = Vec::new();
    for w in pts.windows(2) {
        match clip(w[0], w[1], r) {
            Some((a, b)) => {
                let continues = cur.last().is_some_and(|l| (l.0 - a.0).abs() < 1e-9 && (l.1 - a.1).abs() < 1e-9);
                if !continues {
                    if cur.len() >= 2 {
                        out.push(std::mem::take(&mut cur));
                    }
                    cur.clear();
                    cur.push(a);
                }
                cur.push(b);
            }
            None => {
                if cur.len() >= 2 {
                    out.push(std::mem::take(&mut cur));
                }
                cur.clear();
            }
        }
    }
    if cur.len() >= 2 {
        out.push(cur);
    }
    out
}

fn ipt(p: Pt) -> (i32, i32) {
    (p.0.round() as i32, p.1.round() as i32)
}

fn draw_line<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    pts: &[Pt],
    style: &LineStyle,
    s: f64,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let width = (style.width * s).round().max(1.0) as u32;
    let shape = style.color.stroke_width(width);
    let ip: Vec<(i32, i32)> = pts.iter().map(|&p| ipt(p)).collect();
    match style.dash {
        None => area.draw(&PathElement::new(ip, shape)),
        Some((on, off)) => {
            let on = (on * s).round().max(1.0) as i32;
            let off = (off * s).round().max(1.0) as i32;
            area.draw(&DashedPathElement::new(ip, on, off + width as i32, shape))
        }
    }
}

fn marker_outline(kind: Marker, c: Pt, r: f64) -> Vec<(i32, i32)> {
    let poly = |n: usize, rot: f64, rr: f64| -> Vec<(i32, i32)> {
        (0..n)
            .map(|i| {
                let a = rot + i as f64 * std::f64::consts::TAU / n as f64;
                ipt((c.0 + rr * a.cos(), c.1 + rr * a.sin()))
            })
            .collect()
    };
    use std::f64::consts::FRAC_PI_2;
    match kind {
        Marker::Square => {
            let d = 0.9 * r;
            vec![ipt((c.0 - d, c.1 - d)), ipt((c.0 + d, c.1 - d)), ipt((c.0 + d, c.1 + d)), ipt((c.0 - d, c.1 + d))]
        }
        Marker::TriangleUp => poly(3, -FRAC_PI_2, 1.25 * r),
        Marker::TriangleDown => poly(3, FRAC_PI_2, 1.25 * r),
        Marker::Diamond => poly(4, -FRAC_PI_2, 1.25 * r),
        Marker::Pentagon => poly(5, -FRAC_PI_2, 1.1 * r),
        _ => Vec::new(),
    }
}

fn draw_marker<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    c: Pt,
    m: &MarkerStyle,
    s: f64,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let r = m.radius * s;
    let stroke = (1.8 * s).round().max(1.0) as u32;
    let outline = m.color.stroke_width(stroke);
    match m.kind {
        Marker::Dot => area.draw(&Circle::new(ipt(c), r.round().max(1.0) as i32, m.color.filled())),
        Marker::Circle => {
            let rr = r.round() as i32;
            if m.filled {
                area.draw(&Circle::new(ipt(c), rr, m.color.filled()))?;
                area.draw(&Circle::new(ipt(c), rr, WHITE.stroke_width(rule(s))))
            } else {
                area.draw(&Circle::new(ipt(c), rr, outline))
            }
        }
        Marker::Cross | Marker::Plus => {
            let d = if m.kind == Marker::Cross { r * 0.9 } else { r * 1.2 };
            let segs = if m.kind == Marker::Cross {
                [[(c.0 - d, c.1 - d), (c.0 + d, c.1 + d)], [(c.0 - d, c.1 + d), (c.0 + d, c.1 - d)]]
            } else {
                [[(c.0 - d, c.1), (c.0 + d, c.1)], [(c.0, c.1 - d), (c.0, c.1 + d)]]
            };
            let st = m.color.stroke_width(stroke + u32::from(m.filled));
            for seg in segs {
                area.draw(&PathElement::new(vec![ipt(seg[0]), ipt(seg[1])], st))?;
            }
            Ok(())
        }
        kind => {
            let pts = marker_outline(kind, c, r);
            if m.filled {
                area.draw(&Polygon::new(pts.clone(), m.color.filled()))?;
                let mut closed = pts;
                closed.push(closed[0]);
                area.draw(&PathElement::new(closed, WHITE.stroke_width(rule(s))))
            } else {
                let mut closed = pts;
                closed.push(closed[0]);
                closed.push(closed[1]);
                area.draw(&PathElement::new(closed, outline))
            }
        }
    }
}

/// Draws a chart on any plotters backend. `bitmap` selects the ab_glyph text baseline fix.
fn render<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    spec: &Spec,
    lay: &Layout,
    bitmap: bool,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let s = lay.scale;
    // plotters' ab_glyph text sits ~0.2 em above the centre of its layout box on bitmaps.
    let vfix = |px: f64| if bitmap { (0.2 * px).round() as i32 } else { 0 };
    root.fill(&WHITE)?;
    let mut builder = ChartBuilder::on(root);
    builder
        .margin_top(lay.margin.0)
        .margin_right(lay.margin.1)
        .margin_bottom(lay.margin.2)
        .margin_left(lay.margin.3)
        .x_label_area_size(lay.x_area)
        .y_label_area_size(lay.y_area);
    if !spec.title.is_empty() {
        builder.caption(&spec.title, FontDesc::new(FontFamily::Name(FAMILY), lay.title_px, FontStyle::Normal));
    }
    let mut chart = builder.build_cartesian_2d(lay.x_axis.clone(), lay.y_axis.clone())?;
    let tick_font = FontDesc::new(FontFamily::Name(FAMILY), lay.tick_px, FontStyle::Normal);
    let desc_font = FontDesc::new(FontFamily::Name(FAMILY), lay.desc_px, FontStyle::Normal);
    chart
        .configure_mesh()
        .x_desc(spec.x_label.as_str())
        .y_desc(spec.y_label.as_str())
        .x_labels(10_000)
        .y_labels(10_000)
        .max_light_lines(10_000)
        .label_style(tick_font.color(&BLACK))
        .axis_desc_style(desc_font.color(&BLACK))
        .bold_line_style(RGBColor(220, 220, 220).stroke_width(rule(s)))
        .light_line_style(RGBColor(240, 240, 240).stroke_width(rule(s)))
        .axis_style(BLACK.stroke_width(rule(s)))
        .set_all_tick_mark_size(tick_len(s))
        .y_label_offset(vfix(lay.tick_px))
        .draw()?;

    let (x0, yb) = chart.backend_coord(&(lay.x_axis.lo, lay.y_axis.lo));
    let (x1, yt) = chart.backend_coord(&(lay.x_axis.hi, lay.y_axis.hi));
    let rect = PixRect { l: f64::from(x0), r: f64::from(x1), t: f64::from(yt), b: f64::from(yb) };
    let to_px = |p: &Pt| -> Pt {
        (rect.l + lay.x_axis.frac(p.0) * (rect.r - rect.l), rect.b + lay.y_axis.frac(p.1) * (rect.t - rect.b))
    };

    // Data, clipped to the plotting rectangle; collect pixel samples for legend placement.
    let mut samples: Vec<Pt> = Vec::new();
    for item in &spec.items {
        match item {
            Item::Line { pts, style } => {
                let px: Vec<Pt> = pts.iter().map(to_px).collect();
                for piece in clip_polyline(&px, &rect) {
                    for w in piece.windows(2) {
                        let n = ((w[1].0 - w[0].0).hypot(w[1].1 - w[0].1) / 4.0).ceil() as usize;
                        for k in 0..=n.min(2000) {
                            let t = k as f64 / n.max(1) as f64;
                            samples.push((w[0].0 + t * (w[1].0 - w[0].0), w[0].1 + t * (w[1].1 - w[0].1)));
                        }
                    }
                    draw_line(root, &piece, style, s)?;
                }
            }
            Item::Markers { pts, style } => {
                for p in pts.iter().map(to_px) {
                    if rect.contains(p, 0.5) {
                        samples.push(p);
                        draw_marker(root, p, style, s)?;
                    }
                }
            }
        }
    }

    // Frame.
    root.draw(&Rectangle::new([(x0, yt), (x1, yb)], BLACK.stroke_width(rule(s))))?;

    // Legend.
    if spec.legend.is_empty() || spec.legend_pos == LegendPosition::Hidden {
        return Ok(());
    }
    let font = FontDesc::new(FontFamily::Name(FAMILY), lay.legend_px, FontStyle::Normal);
    let pad = 9.0 * s;
    let glyph_w = 44.0 * s;
    let row_h = (lay.legend_px * 1.5).round();
    let text_w = spec.legend.iter().map(|e| text_size(&e.text, lay.legend_px).0).fold(0.0, f64::max);
    let w = pad + glyph_w + 8.0 * s + text_w + pad;
    let h = 2.0 * pad + row_h * spec.legend.len() as f64 - 0.2 * row_h;
    let inset = 12.0 * s;
    let corner = |pos: LegendPosition| -> Pt {
        match pos {
            LegendPosition::UpperLeft => (rect.l + inset, rect.t + inset),
            LegendPosition::LowerLeft => (rect.l + inset, rect.b - inset - h),
            LegendPosition::LowerRight => (rect.r - inset - w, rect.b - inset - h),
            _ => (rect.r - inset - w, rect.t + inset),
        }
    };
    let pos = match spec.legend_pos {
        LegendPosition::Auto => {
            let tol = 8.0 * s;
            let covered = |p: LegendPosition| {
                let (lx, ly) = corner(p);
                samples
                    .iter()
                    .filter(|q| q.0 >= lx - tol && q.0 <= lx + w + tol && q.1 >= ly - tol && q.1 <= ly + h + tol)
                    .count()
            };
            [
                LegendPosition::UpperRight,
                LegendPosition::UpperLeft,
                LegendPosition::LowerRight,
                LegendPosition::LowerLeft,
            ]
            .into_iter()
            .min_by_key(|&p| covered(p))
            .unwrap_or(LegendPosition::UpperRight)
        }
        p => p,
    };
    let (lx, ly) = corner(pos);
    let (lxi, lyi) = ipt((lx, ly));
    let (rxi, ryi) = ipt((lx + w, ly + h));
    root.draw(&Rectangle::new([(lxi, lyi), (rxi, ryi)], WHITE.filled()))?;
    root.draw(&Rectangle::new([(lxi, lyi), (rxi, ryi)], RGBColor(120, 120, 120).stroke_width(rule(s))))?;
    let style = TextStyle::from(font).color(&BLACK).pos(Pos::new(HPos::Left, VPos::Center));
    for (i, e) in spec.legend.iter().enumerate() {
        let cy = ly + pad + row_h * (i as f64 + 0.4);
        let gx = lx + pad;
        if let Some(l) = &e.line {
            draw_line(root, &[(gx, cy), (gx + glyph_w, cy)], l, s)?;
        }
        if let Some(m) = &e.marker {
            draw_marker(root, (gx + 0.5 * glyph_w, cy), m, s)?;
        }
        let (tx, ty) = ipt((gx + glyph_w + 8.0 * s, cy));
        root.draw_text(&e.text, &style, (tx, ty + vfix(lay.legend_px)))?;
    }
    Ok(())
}

fn check_name(name: &str) -> Result<()> {
    if name.is_empty() || name.contains(['/', '\\']) || name == "." || name == ".." || name.contains('\0') {
        return Err(AnalysisError::InvalidArgument(format!(
            "plot name {name:?} must be a non-empty file stem without path separators"
        )));
    }
    Ok(())
}

/// Supersampling factor of the PNG output.
const SUPERSAMPLE: u32 = 2;

/// Box-filters an RGB image of `(w·f) × (h·f)` pixels down to `w × h`.
fn downsample(src: &[u8], w: u32, h: u32, f: u32) -> Vec<u8> {
    let (w, h, f) = (w as usize, h as usize, f as usize);
    let sw = w * f;
    let mut out = vec![0u8; w * h * 3];
    for y in 0..h {
        for x in 0..w {
            for c in 0..3 {
                let mut acc = 0u32;
                for dy in 0..f {
                    let row = (y * f + dy) * sw;
                    for dx in 0..f {
                        acc += u32::from(src[(row + x * f + dx) * 3 + c]);
                    }
                }
                let n = (f * f) as u32;
                out[(y * w + x) * 3 + c] = ((acc + n / 2) / n) as u8;
            }
        }
    }
    out
}

fn write_chart(dir: &Path, name: &str, spec: &Spec) -> Result<PlotFiles> {
    check_name(name)?;
    ensure_font()?;
    let lay = layout(spec);
    let (w, h) = spec.size;

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        render(&root, spec, &lay, false).map_err(|e| AnalysisError::Plot(format!("SVG: {e}")))?;
        root.present().map_err(|e| AnalysisError::Plot(format!("SVG: {e}")))?;
    }

    std::fs::create_dir_all(dir).map_err(|e| AnalysisError::io(dir, e))?;
    let files = PlotFiles { png: dir.join(format!("{name}.png")), svg: dir.join(format!("{name}.svg")) };
    // The PNG is rendered at SUPERSAMPLE times the size and box-filtered down: this
    // anti-aliases lines and markers (plotters' bitmap backend does not) and hides the
    // whole-pixel glyph placement of its text renderer.
    let f = SUPERSAMPLE;
    let big = Spec { size: (w * f, h * f), ..spec.clone() };
    let big_lay = layout(&big);
    let mut hi = vec![0u8; (w * f) as usize * (h * f) as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut hi, (w * f, h * f)).into_drawing_area();
        render(&root, &big, &big_lay, true).map_err(|e| AnalysisError::Plot(format!("PNG: {e}")))?;
        root.present().map_err(|e| AnalysisError::Plot(format!("PNG: {e}")))?;
    }
    let lo = downsample(&hi, w, h, f);
    let png_err = |e: &dyn std::fmt::Display| AnalysisError::Plot(format!("PNG `{}`: {e}", files.png.display()));
    {
        let mut backend = BitMapBackend::new(&files.png, (w, h));
        backend.blit_bitmap((0, 0), (w, h), &lo).map_err(|e| png_err(&e))?;
        backend.present().map_err(|e| png_err(&e))?;
    }
    std::fs::write(&files.svg, svg).map_err(|e| AnalysisError::io(&files.svg, e))?;
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(tag: &str) -> PathBuf {
        static COUNTER: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        std::env::temp_dir().join(format!("exisph-analysis-plot-{}-{tag}-{n}", std::process::id()))
    }

    /// Removes a test output directory unless `EXISPH_ANALYSIS_KEEP_PLOTS` is set (to look at
    /// the rendered charts).
    fn cleanup(dir: &Path) {
        if std::env::var_os("EXISPH_ANALYSIS_KEEP_PLOTS").is_some() {
            eprintln!("plots kept in {}", dir.display());
        } else {
            let _ = std::fs::remove_dir_all(dir);
        }
    }

    fn assert_files(f: &PlotFiles) {
        let png = std::fs::read(&f.png).unwrap();
        assert!(png.len() > 1000, "PNG too small: {} bytes", png.len());
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        let svg = std::fs::read_to_string(&f.svg).unwrap();
        assert!(svg.len() > 1000 && svg.contains("<svg"), "bad SVG");
    }

    fn sample_series() -> Vec<ConvergenceSeries> {
        let dx = [0.04, 0.02, 0.01, 0.005, 0.0025];
        let noise = [1.05, 0.96, 1.02, 0.98, 1.01];
        let e2: Vec<f64> = dx.iter().zip(noise).map(|(h, z)| 3.0 * h * h * z).collect();
        let e1: Vec<f64> = dx.iter().zip(noise).map(|(h, z)| 0.2 * h / z).collect();
        let e15: Vec<f64> = dx.iter().map(|h: &f64| 0.5 * h.powf(1.5)).collect();
        vec![
            ConvergenceSeries::new("interp, regular", dx, e2),
            ConvergenceSeries::new("interp, perturbed", dx, e1),
            ConvergenceSeries::new("gradient (2 pts)", &dx[..2], &e15[..2]),
            ConvergenceSeries::new("no fit", &dx[1..], &e15[1..]).without_fit(),
        ]
    }

    #[test]
    fn convergence_plot_writes_png_and_svg() {
        let dir = temp_dir("conv");
        let opts = ConvergencePlotOptions::new("Interpolation error, Taylor–Green vortex")
            .labels("particle spacing Δx", "L2 error")
            .reference_slopes(&[1.0, 2.0]);
        let f = loglog_convergence(&dir, "convergence", &sample_series(), &opts).unwrap();
        assert_eq!(f.png, dir.join("convergence.png"));
        assert_files(&f);
        let svg = std::fs::read_to_string(&f.svg).unwrap();
        assert!(svg.contains("interp, regular: p = "), "legend text missing");
        assert!(svg.contains("slope 2"));
        cleanup(&dir);
    }

    #[test]
    fn line_plot_writes_png_and_svg() {
        let dir = temp_dir("line");
        let y: Vec<f64> = (0..=100).map(|i| i as f64 / 100.0).collect();
        let u: Vec<f64> = y.iter().map(|y| (std::f64::consts::PI * y).sin() * y - 0.2).collect();
        let u2: Vec<f64> = u.iter().map(|u| u * 0.95).collect();
        let ghia = XySeries::from_points(
            "Ghia et al. (1982)",
            &[(0.0, -0.2), (0.25, 0.3), (0.5, 0.3), (0.75, 0.3), (1.0, -0.2)],
        );
        let opts = LinePlotOptions::new("Lid-driven cavity, Re = 100", "y", "u");
        let f = line_plot(
            &dir,
            "profile",
            &[XySeries::new("EISPH, N = 100", y.clone(), u), XySeries::new("EISPH, N = 50", y.clone(), u2)],
            &[ghia],
            &opts,
        )
        .unwrap();
        assert_files(&f);
        // log y
        let t: Vec<f64> = (0..50).map(|i| i as f64 * 0.1).collect();
        let e: Vec<f64> = t.iter().map(|t| 1e-2 * (-t).exp()).collect();
        let f = line_plot(
            &dir,
            "decay",
            &[XySeries::new("kinetic energy", t, e)],
            &[],
            &LinePlotOptions::new("Decay", "t", "E").log_y(true),
        )
        .unwrap();
        assert_files(&f);
        cleanup(&dir);
    }

    #[test]
    fn a_line_of_few_points_marks_them_and_a_long_one_does_not() {
        let markers = |spec: &Spec| {
            spec.items
                .iter()
                .filter_map(|it| match it {
                    Item::Markers { pts, style } => Some((pts.len(), style.filled)),
                    Item::Line { .. } => None,
                })
                .collect::<Vec<_>>()
        };
        let sweep = XySeries::new("sweep", vec![0.0, 0.3, 3.0], vec![0.02, 0.08, 0.2]);
        let long = XySeries::new("series", (0..100).map(f64::from).collect::<Vec<_>>(), vec![1.0; 100]);
        let opts = LinePlotOptions::new("t", "x", "y");
        let spec = line_spec(&[sweep.clone(), long], &[], &opts).unwrap();
        assert_eq!(markers(&spec), [(3, true)]);
        assert!(spec.legend[0].marker.is_some() && spec.legend[1].marker.is_none());
        let bare = line_spec(&[sweep], &[], &opts.marker_limit(0)).unwrap();
        assert!(markers(&bare).is_empty());
    }

    #[test]
    fn scatter_plot_writes_png_and_svg_and_skips_empty_groups() {
        let dir = temp_dir("scatter");
        let ring: Vec<(f64, f64)> = (0..200)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 200.0;
                (2.0 * a.cos(), 0.5 * a.sin())
            })
            .collect();
        let inside = XySeries::from_points("interior", &[(0.0, 0.0), (0.5, 0.1), (-0.5, -0.1)]);
        let opts = ScatterPlotOptions::new("Particles by flag", "x", "y")
            .equal_aspect(true)
            .colors(&[[200, 200, 200], [31, 119, 180]]);
        let f = scatter_plot(
            &dir,
            "particles",
            &[inside, XySeries::from_points("surface", &ring), XySeries::new("missed", vec![], vec![])],
            &opts,
        )
        .unwrap();
        assert_files(&f);
        let svg = std::fs::read_to_string(&f.svg).unwrap();
        assert!(svg.contains("surface (200)") && !svg.contains("missed"));
        // Equal aspect: the short axis was widened so a unit has the same pixel length.
        let spec = scatter_spec(&[XySeries::from_points("surface", &ring)], &opts).unwrap();
        let (w, h) = layout(&spec).plot_size;
        let x_scale = w / (spec.x_range.1 - spec.x_range.0);
        let y_scale = h / (spec.y_range.1 - spec.y_range.0);
        assert!((x_scale / y_scale - 1.0).abs() < 0.02, "{x_scale} px/unit on x, {y_scale} on y");
        let empty = XySeries::new("e", vec![], vec![]);
        assert!(matches!(scatter_plot(&dir, "x", &[empty], &opts), Err(AnalysisError::Empty(_))));
        cleanup(&dir);
    }

    #[test]
    fn awkward_data_still_render() {
        let dir = temp_dir("awkward");
        // Pressure in Pa around 1e5, small image, fixed x range cutting the data.
        let t: Vec<f64> = (0..400).map(|i| i as f64 * 0.01).collect();
        let p: Vec<f64> = t.iter().map(|t| 1.0e5 + 2.0e4 * (3.0 * t).sin()).collect();
        let exp = XySeries::new("experiment", vec![0.5, 1.0, 1.5, 2.0], vec![1.2e5; 4]);
        let f = line_plot(
            &dir,
            "pressure",
            &[XySeries::new("probe P1", t.clone(), p)],
            &[exp],
            &LinePlotOptions::new("Dam break, probe P1", "t (s)", "p (Pa)").x_range(0.0, 3.0).size(640, 420),
        )
        .unwrap();
        assert_files(&f);
        // Tiny values, many series (palette cycles, dashed after nine).
        let lines: Vec<XySeries> = (0..12)
            .map(|k| {
                let y: Vec<f64> = t.iter().map(|t| 1e-6 * (t + k as f64 * 0.3).cos()).collect();
                XySeries::new(format!("series {k}"), t.clone(), y)
            })
            .collect();
        let f = line_plot(&dir, "many", &lines, &[], &LinePlotOptions::new("", "t", "").legend(LegendPosition::Hidden))
            .unwrap();
        assert_files(&f);
        // Log y over less than a factor 2.
        let f = line_plot(
            &dir,
            "narrowlog",
            &[XySeries::new("mass", vec![0.0, 1.0, 2.0], vec![1.0, 1.3, 1.6])],
            &[],
            &LinePlotOptions::new("Narrow log axis", "t", "m").log_y(true),
        )
        .unwrap();
        assert_files(&f);
        // Convergence: resolutions 1/N, a given fit, wide range, three reference slopes.
        let n = [20.0, 40.0, 80.0, 160.0, 320.0, 640.0, 1280.0];
        let dx: Vec<f64> = n.iter().map(|n| 1.0 / n).collect();
        let e: Vec<f64> = dx.iter().map(|h: &f64| 0.1 * h.powi(3) + 1e-12).collect();
        let fit = fit_order(&dx[..4], &e[..4]).unwrap();
        let f = loglog_convergence(
            &dir,
            "wide",
            &[
                ConvergenceSeries::new("pressure, asymptotic fit", dx.clone(), e).with_fit(fit),
                ConvergenceSeries::new("", dx.clone(), dx.iter().map(|h| 0.3 * h).collect::<Vec<_>>()),
            ],
            &ConvergencePlotOptions::new("Wide range")
                .reference_slopes(&[1.0, 2.0, 3.0])
                .legend(LegendPosition::UpperLeft),
        )
        .unwrap();
        assert_files(&f);
        cleanup(&dir);
    }

    #[test]
    fn bad_plot_input_is_an_error() {
        use AnalysisError as E;
        let dir = temp_dir("bad");
        let copts = ConvergencePlotOptions::default();
        let lopts = LinePlotOptions::default();
        assert!(matches!(loglog_convergence(&dir, "x", &[], &copts), Err(E::Empty(_))));
        let empty = ConvergenceSeries::new("e", Vec::new(), Vec::new());
        assert!(matches!(loglog_convergence(&dir, "x", &[empty], &copts), Err(E::Empty(_))));
        let zero = ConvergenceSeries::new("z", [0.1, 0.05], [1e-3, 0.0]);
        assert!(matches!(loglog_convergence(&dir, "x", &[zero], &copts), Err(E::NonPositive { .. })));
        let neg_dx = ConvergenceSeries::new("n", [0.1, -0.05], [1e-3, 1e-4]);
        assert!(matches!(loglog_convergence(&dir, "x", &[neg_dx], &copts), Err(E::NonPositive { .. })));
        let mismatch = ConvergenceSeries::new("m", [0.1, 0.05], [1e-3]);
        assert!(matches!(loglog_convergence(&dir, "x", &[mismatch], &copts), Err(E::LengthMismatch { .. })));
        let ok = ConvergenceSeries::new("ok", [0.1, 0.05], [1e-3, 3e-4]);
        assert!(matches!(
            loglog_convergence(&dir, "a/b", std::slice::from_ref(&ok), &copts),
            Err(E::InvalidArgument(_))
        ));
        assert!(matches!(
            loglog_convergence(&dir, "x", &[ok], &copts.clone().reference_slopes(&[f64::NAN])),
            Err(E::NonFinite { .. })
        ));
        assert!(matches!(line_plot(&dir, "x", &[], &[], &lopts), Err(E::Empty(_))));
        assert!(matches!(line_plot(&dir, "x", &[XySeries::new("e", vec![], vec![])], &[], &lopts), Err(E::Empty(_))));
        let s = XySeries::new("s", [0.0, 1.0], [1.0, -1.0]);
        assert!(matches!(
            line_plot(&dir, "x", std::slice::from_ref(&s), &[], &lopts.clone().log_y(true)),
            Err(E::NonPositive { .. })
        ));
        assert!(matches!(
            line_plot(&dir, "x", &[], std::slice::from_ref(&s), &lopts.clone().log_y(true)),
            Err(E::NonPositive { .. })
        ));
        // x = 0 cannot go on a log x axis; positive x can.
        assert!(matches!(
            line_plot(&dir, "x", std::slice::from_ref(&s), &[], &lopts.clone().log_x(true)),
            Err(E::NonPositive { .. })
        ));
        let positive_x = XySeries::new("p", [0.05, 30.0], [1.0, -1.0]);
        let log_x_dir = temp_dir("log_x");
        assert!(line_plot(&log_x_dir, "log_x", &[positive_x], &[], &lopts.clone().log_x(true)).is_ok());
        assert!(log_x_dir.join("log_x.png").exists());
        cleanup(&log_x_dir);
        let nan = XySeries::new("n", [0.0, 1.0], [1.0, f64::NAN]);
        assert!(matches!(line_plot(&dir, "x", &[nan], &[], &lopts), Err(E::NonFinite { .. })));
        assert!(matches!(
            line_plot(&dir, "x", std::slice::from_ref(&s), &[], &lopts.clone().x_range(1.0, 1.0)),
            Err(E::InvalidArgument(_))
        ));
        assert!(matches!(line_plot(&dir, "x", &[s], &[], &lopts.clone().size(10, 10)), Err(E::InvalidArgument(_))));
        // Nothing was written.
        assert!(!dir.exists());
    }

    #[test]
    fn log_ticks_are_readable() {
        let t = log_ticks(1e-7, 1e-2, &[1], 1);
        assert_eq!(t.labels.first().unwrap(), "10⁻⁷");
        assert_eq!(t.labels.last().unwrap(), "10⁻²");
        assert_eq!(t.major.len(), 6);
        assert_eq!(t.minor.len(), 5 * 8);
        let t = log_ticks(0.002, 0.05, &[1, 2, 5], 1);
        assert_eq!(t.labels, ["0.002", "0.005", "0.01", "0.02", "0.05"]);
        let t = linear_ticks(-0.43, 1.02, 8);
        assert_eq!(t.labels, ["−0.4", "−0.2", "0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
        let t = linear_ticks(0.0, 2.5e-5, 5);
        assert_eq!(t.labels[1], "5×10⁻⁶");
        assert_eq!(t.labels[0], "0");
        let t = linear_ticks(-1.0, 0.0, 2);
        assert_eq!(t.labels[0], "−1.0");
        assert_eq!(superscript(-12), "⁻¹²");
        assert_eq!(value_label(0.0025, 4, true), "0.0025");
        assert_eq!(value_label(1.0 / 60.0, 4, true), "0.01667");
        assert_eq!(value_label(20.0, 4, true), "20");
        assert_eq!(value_label(2.5e-5, 4, false), "2.5×10⁻⁵");
        assert_eq!(value_label(1e-5, 4, false), "10⁻⁵");
    }

    #[test]
    fn clipping() {
        let r = PixRect { l: 0.0, r: 10.0, t: 0.0, b: 10.0 };
        let (a, b) = clip((-5.0, 5.0), (15.0, 5.0), &r).unwrap();
        assert_eq!((a, b), ((0.0, 5.0), (10.0, 5.0)));
        assert!(clip((-5.0, -5.0), (-1.0, 20.0), &r).is_none());
        let pieces = clip_polyline(&[(1.0, 1.0), (5.0, 5.0), (20.0, 5.0), (5.0, 8.0)], &r);
        assert_eq!(pieces.len(), 2);
        assert_eq!(pieces[0], vec![(1.0, 1.0), (5.0, 5.0), (10.0, 5.0)]);
    }
}
