//! Figures drawn with plotters, each written twice from the same drawing
//! code: PNG (bitmap backend) and SVG.
//!
//! Text is drawn with DejaVu Sans (Debian's fonts-dejavu-core, installed
//! by ci/setup), loaded once at run time; `PODA_REPORT_FONT` names another
//! .ttf file.

use crate::ReportError;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Where the font is looked for when `PODA_REPORT_FONT` is unset.
pub const DEFAULT_FONT: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
/// Size of every figure, pixels (PNG) or user units (SVG).
pub const SIZE: (u32, u32) = (960, 540);
/// Height of one panel of a stacked figure.
pub const PANEL_H: u32 = 300;

/// Line colours, in series order.
const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 0, 0),
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(127, 127, 127),
];

static FONT: OnceLock<Result<(), String>> = OnceLock::new();

/// Registers the font for the figures' text (once per process).
pub fn init_font() -> Result<(), ReportError> {
    let path = std::env::var("PODA_REPORT_FONT").unwrap_or_else(|_| DEFAULT_FONT.to_string());
    let r = FONT.get_or_init(|| {
        let bytes = std::fs::read(&path).map_err(|e| e.to_string())?;
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| "not a TrueType/OpenType font".to_string())
    });
    r.clone().map_err(|reason| ReportError::Font { path, reason })
}

/// One line (or, with `points`, a scatter) of a panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    /// Draw as dots rather than a line.
    pub dots: bool,
    /// Sets the axes' range (false: drawn, clipped to the others' range,
    /// for a curve that runs away, like raw double integration).
    pub scales: bool,
}

impl Line {
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self { label: label.into(), points, dots: false, scales: true }
    }
    pub fn dots(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self { label: label.into(), points, dots: true, scales: true }
    }
    /// A line that does not set the axes' range (clipped to the others').
    pub fn runaway(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self { label: label.into(), points, dots: false, scales: false }
    }
}

/// One chart of a figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub lines: Vec<Line>,
    /// Same scale on both axes (maps and paths).
    pub equal_axes: bool,
}

impl Panel {
    pub fn new(title: impl Into<String>, x_label: &str, y_label: &str, lines: Vec<Line>) -> Self {
        Self { title: title.into(), x_label: x_label.into(), y_label: y_label.into(), lines, equal_axes: false }
    }
}

/// A cell of a height map: its x, y span and value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    pub x: [f64; 2],
    pub y: [f64; 2],
    pub value: f64,
}

/// A map: coloured cells, outlines (closed polygons) and marks.
#[derive(Debug, Clone, PartialEq)]
pub struct MapPanel {
    pub title: String,
    pub cells: Vec<Cell>,
    /// Value range of the colour scale, and its unit.
    pub scale: (f64, f64, String),
    pub outlines: Vec<Line>,
}

/// What a figure holds.
#[derive(Debug, Clone, PartialEq)]
pub enum Content {
    /// Charts stacked vertically.
    Charts(Vec<Panel>),
    /// Maps side by side.
    Maps(Vec<MapPanel>),
}

/// A figure: a file stem (`fig10a-landing-2min`), a caption for the
/// documents, its content.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    pub stem: String,
    pub caption: String,
    pub content: Content,
}

/// The files a figure was written to.
#[derive(Debug, Clone, PartialEq)]
pub struct Written {
    pub png: PathBuf,
    pub svg: PathBuf,
}

fn bounds(points: impl Iterator<Item = (f64, f64)>) -> Option<([f64; 2], [f64; 2])> {
    let mut b: Option<([f64; 2], [f64; 2])> = None;
    for (x, y) in points.filter(|(x, y)| x.is_finite() && y.is_finite()) {
        let v = b.get_or_insert(([x, x], [y, y]));
        v.0 = [v.0[0].min(x), v.0[1].max(x)];
        v.1 = [v.1[0].min(y), v.1[1].max(y)];
    }
    b
}

fn pad(r: [f64; 2], frac: f64) -> std::ops::Range<f64> {
    let span = (r[1] - r[0]).max(1e-6);
    (r[0] - span * frac)..(r[1] + span * frac)
}

fn err<E: std::fmt::Display>(stem: &str) -> impl Fn(E) -> ReportError + '_ {
    move |e| ReportError::Draw { name: stem.to_string(), reason: e.to_string() }
}

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, p: &Panel, stem: &str) -> Result<(), ReportError>
where
    DB::ErrorType: 'static,
{
    let scaling = p.lines.iter().filter(|l| l.scales && !l.points.is_empty());
    let Some((mut xr, mut yr)) = bounds(scaling.flat_map(|l| l.points.iter().copied()))
        .or_else(|| bounds(p.lines.iter().flat_map(|l| l.points.iter().copied())))
    else {
        area.titled(&format!("{} (no data)", p.title), ("sans-serif", 16)).map_err(err(stem))?;
        return Ok(());
    };
    if p.equal_axes {
        let (w, h) = area.dim_in_pixel();
        let (sx, sy) = ((xr[1] - xr[0]).max(1e-6), (yr[1] - yr[0]).max(1e-6));
        let per_px = (sx / f64::from(w.max(1))).max(sy / f64::from(h.max(1)));
        let (cx, cy) = ((xr[0] + xr[1]) / 2.0, (yr[0] + yr[1]) / 2.0);
        let (hx, hy) = (per_px * f64::from(w) / 2.0, per_px * f64::from(h) / 2.0);
        xr = [cx - hx, cx + hx];
        yr = [cy - hy, cy + hy];
    }
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(pad(xr, 0.02), pad(yr, 0.06))
        .map_err(err(stem))?;
    chart
        .configure_mesh()
        .x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(err(stem))?;
    let (xs, ys) = (pad(xr, 0.02), pad(yr, 0.06));
    for (i, line) in p.lines.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        // A runaway line is drawn until it leaves the others' range.
        let inside = |(x, y): &(f64, f64)| line.scales || (xs.contains(x) && ys.contains(y));
        let pts = line.points.iter().copied().filter(|(x, y)| x.is_finite() && y.is_finite()).take_while(inside);
        if line.dots {
            chart
                .draw_series(pts.map(|xy| Circle::new(xy, 2, color.filled())))
                .map_err(err(stem))?
                .label(line.label.as_str())
                .legend(move |(x, y)| Circle::new((x + 10, y), 3, color.filled()));
        } else {
            chart
                .draw_series(LineSeries::new(pts, color.stroke_width(if i == 0 { 2 } else { 1 })))
                .map_err(err(stem))?
                .label(line.label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
    }
    draw_legend(&mut chart, stem)
}

/// The legend of a chart's lines, top right.
fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    stem: &str,
) -> Result<(), ReportError>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()
        .map_err(err(stem))?;
    Ok(())
}

/// A colour from blue (low) through green to red (high), `u` in 0..=1.
pub fn heat(u: f64) -> RGBColor {
    let u = u.clamp(0.0, 1.0);
    let stops = [
        (0.0, (48, 18, 160)),
        (0.35, (30, 150, 220)),
        (0.6, (70, 190, 80)),
        (0.8, (250, 200, 40)),
        (1.0, (200, 30, 30)),
    ];
    let i = stops.iter().rposition(|s| s.0 <= u).unwrap_or(0).min(stops.len() - 2);
    let (a, b) = (stops[i], stops[i + 1]);
    let w = (u - a.0) / (b.0 - a.0);
    let mix = |x: u8, y: u8| (f64::from(x) + w * (f64::from(y) - f64::from(x))).round() as u8;
    RGBColor(mix(a.1 .0, b.1 .0), mix(a.1 .1, b.1 .1), mix(a.1 .2, b.1 .2))
}

fn draw_map<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, m: &MapPanel, stem: &str) -> Result<(), ReportError>
where
    DB::ErrorType: 'static,
{
    let corners = m.cells.iter().flat_map(|c| [(c.x[0], c.y[0]), (c.x[1], c.y[1])]);
    let Some((xr, yr)) = bounds(corners.chain(m.outlines.iter().flat_map(|l| l.points.iter().copied()))) else {
        area.titled(&format!("{} (no data)", m.title), ("sans-serif", 16)).map_err(err(stem))?;
        return Ok(());
    };
    let (map_area, bar) = area.split_horizontally(area.dim_in_pixel().0.saturating_sub(100));
    let mut chart = ChartBuilder::on(&map_area)
        .caption(&m.title, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(pad(xr, 0.03), pad(yr, 0.03))
        .map_err(err(stem))?;
    chart.configure_mesh().x_desc("x (m)").y_desc("y (m)").label_style(("sans-serif", 12)).draw().map_err(err(stem))?;
    let (lo, hi, unit) = (&m.scale.0, &m.scale.1, &m.scale.2);
    let span = (hi - lo).max(1e-9);
    chart
        .draw_series(
            m.cells
                .iter()
                .map(|c| Rectangle::new([(c.x[0], c.y[0]), (c.x[1], c.y[1])], heat((c.value - lo) / span).filled())),
        )
        .map_err(err(stem))?;
    for (i, line) in m.outlines.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        if line.dots {
            chart
                .draw_series(line.points.iter().map(|&xy| Cross::new(xy, 5, color.stroke_width(2))))
                .map_err(err(stem))?
                .label(line.label.as_str())
                .legend(move |(x, y)| Cross::new((x + 10, y), 4, color.stroke_width(2)));
        } else {
            chart
                .draw_series(LineSeries::new(line.points.iter().copied(), color.stroke_width(2)))
                .map_err(err(stem))?
                .label(line.label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
    }
    if !m.outlines.is_empty() {
        draw_legend(&mut chart, stem)?;
    }
    // The colour bar.
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(40)
        .margin_bottom(44)
        .margin_right(4)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..1.0, *lo..*hi)
        .map_err(err(stem))?;
    cb.configure_mesh()
        .disable_x_mesh()
        .disable_x_axis()
        .y_desc(unit.as_str())
        .label_style(("sans-serif", 11))
        .draw()
        .map_err(err(stem))?;
    let n = 64;
    cb.draw_series((0..n).map(|i| {
        let (a, b) = (lo + span * i as f64 / n as f64, lo + span * (i + 1) as f64 / n as f64);
        Rectangle::new([(0.0, a), (1.0, b)], heat((i as f64 + 0.5) / n as f64).filled())
    }))
    .map_err(err(stem))?;
    Ok(())
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, fig: &Figure) -> Result<(), ReportError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err(&fig.stem))?;
    match &fig.content {
        Content::Charts(panels) => {
            let areas = root.split_evenly((panels.len().max(1), 1));
            for (a, p) in areas.iter().zip(panels) {
                draw_panel(a, p, &fig.stem)?;
            }
        }
        Content::Maps(maps) => {
            let areas = root.split_evenly((1, maps.len().max(1)));
            for (a, m) in areas.iter().zip(maps) {
                draw_map(a, m, &fig.stem)?;
            }
        }
    }
    root.present().map_err(err(&fig.stem))?;
    Ok(())
}

/// The pixel size of a figure.
pub fn size_of(fig: &Figure) -> (u32, u32) {
    match &fig.content {
        Content::Charts(p) if p.len() > 1 => (SIZE.0, PANEL_H * p.len() as u32),
        Content::Maps(m) => (560 * m.len().max(1) as u32, 520),
        Content::Charts(_) => SIZE,
    }
}

/// Writes `fig` as `<dir>/<stem>.png` and `<dir>/<stem>.svg`.
pub fn write(fig: &Figure, dir: &Path) -> Result<Written, ReportError> {
    init_font()?;
    let size = size_of(fig);
    let png = dir.join(format!("{}.png", fig.stem));
    let svg = dir.join(format!("{}.svg", fig.stem));
    draw(BitMapBackend::new(&png, size).into_drawing_area(), fig)?;
    draw(SVGBackend::new(&svg, size).into_drawing_area(), fig)?;
    Ok(Written { png, svg })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heat_scale_ends() {
        assert_eq!(heat(0.0), RGBColor(48, 18, 160));
        assert_eq!(heat(1.0), RGBColor(200, 30, 30));
        assert_eq!(heat(-3.0), heat(0.0));
        assert_eq!(heat(7.0), heat(1.0));
    }

    #[test]
    fn writes_png_and_svg() {
        let dir = std::env::temp_dir().join(format!("poda-report-fig-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let fig = Figure {
            stem: "t".into(),
            caption: "test".into(),
            content: Content::Charts(vec![
                Panel::new(
                    "sine",
                    "t (s)",
                    "y",
                    vec![Line::new(
                        "sin",
                        (0..100).map(|i| (f64::from(i) * 0.1, (f64::from(i) * 0.1).sin())).collect(),
                    )],
                ),
                Panel::new("empty", "t (s)", "y", vec![]),
            ]),
        };
        let w = write(&fig, &dir).expect("written");
        let png = std::fs::read(&w.png).expect("png");
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        let svg = std::fs::read_to_string(&w.svg).expect("svg");
        assert!(svg.contains("<svg") && svg.contains("sin"), "{}", &svg[..200.min(svg.len())]);
        let map = Figure {
            stem: "m".into(),
            caption: "map".into(),
            content: Content::Maps(vec![MapPanel {
                title: "grid".into(),
                cells: vec![Cell { x: [0.0, 0.1], y: [0.0, 0.1], value: 0.4 }],
                scale: (0.0, 0.5, "m".into()),
                outlines: vec![Line::new("edge", vec![(0.0, 0.0), (0.1, 0.1)])],
            }]),
        };
        let w = write(&map, &dir).expect("written");
        assert!(std::fs::read(&w.png).expect("png").starts_with(b"\x89PNG"));
        std::fs::remove_dir_all(&dir).ok();
    }
}
