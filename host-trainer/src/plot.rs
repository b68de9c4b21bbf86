//! Line and grouped-bar charts as SVG and PNG, for the experiments and any other table worth a picture.
//!
//! A [`Chart`] is plain data (title, axis labels with units, named [`Series`] of points, optional ± bands and
//! reference lines); [`render_svg`] and [`render_png`] draw it with `plotters`. Text is set in DejaVu Sans, which is
//! compiled into the binary (`assets/fonts/`, with its licence beside it), so PNGs render the same on a machine
//! without any system font.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::fmt;
use std::sync::Once;

/// The font every chart uses, registered with plotters under the family name [`FONT_FAMILY`].
static DEJAVU_SANS: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
/// Family name the embedded font is registered under.
const FONT_FAMILY: &str = "sans-serif";
/// Default picture size in pixels (width, height).
pub const DEFAULT_SIZE: (u32, u32) = (960, 600);

/// Series colours (Tableau 10: distinguishable, and readable on white).
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// How the series are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ChartKind {
    /// Each series a polyline with point markers (and a shaded ± band when it has one).
    Line,
    /// Grouped bars: x of each point is a category index into [`Chart::categories`], one bar per series (with a
    /// ± whisker when the series has a band).
    Bar,
}

/// Where the legend goes, inside the plot area.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LegendAt {
    /// Lower right corner (the default: rising curves leave it free).
    LowerRight,
    /// Upper right corner.
    UpperRight,
    /// Upper left corner.
    UpperLeft,
    /// Right edge, halfway up.
    MiddleRight,
}

/// One named series of (x, y) points.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend entry.
    pub name: String,
    /// The points, in drawing order.
    pub points: Vec<(f64, f64)>,
    /// Half-width of a band around each point's y (e.g. the standard deviation over folds), same length as `points`.
    pub band: Option<Vec<f64>>,
}

impl Series {
    /// A series without a band.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series { name: name.into(), points, band: None }
    }

    /// A series with a ± band of `band[i]` around point `i`.
    pub fn with_band(name: impl Into<String>, points: Vec<(f64, f64)>, band: Vec<f64>) -> Self {
        Series { name: name.into(), points, band: Some(band) }
    }
}

/// A chart: what to draw, independent of the output format.
#[derive(Clone, Debug, PartialEq)]
pub struct Chart {
    /// File stem of the outputs (`<name>.svg`, `<name>.png`).
    pub name: String,
    /// Caption above the plot.
    pub title: String,
    /// X axis label, with its unit.
    pub x_label: String,
    /// Y axis label, with its unit.
    pub y_label: String,
    /// Lines or bars.
    pub kind: ChartKind,
    /// The series.
    pub series: Vec<Series>,
    /// Category names of a bar chart (x = 0, 1, ...); unused for lines.
    pub categories: Vec<String>,
    /// X range; `None` fits the data.
    pub x_range: Option<(f64, f64)>,
    /// Y range; `None` fits the data (and the bands and reference lines) with a margin.
    pub y_range: Option<(f64, f64)>,
    /// Horizontal reference lines (label, y), drawn dashed in grey (e.g. chance level).
    pub reference_lines: Vec<(String, f64)>,
    /// Logarithmic x axis (positive x only).
    pub log_x: bool,
    /// Legend position.
    pub legend: LegendAt,
}

impl Chart {
    /// A line chart with the given labels and series, ranges fitted to the data.
    pub fn line(
        name: impl Into<String>,
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
        series: Vec<Series>,
    ) -> Self {
        Chart {
            name: name.into(),
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            kind: ChartKind::Line,
            series,
            categories: Vec::new(),
            x_range: None,
            y_range: None,
            reference_lines: Vec::new(),
            log_x: false,
            legend: LegendAt::LowerRight,
        }
    }

    /// A grouped bar chart over `categories` (each series' point x is the category index), legend upper right.
    pub fn bars(
        name: impl Into<String>,
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
        categories: Vec<String>,
        series: Vec<Series>,
    ) -> Self {
        Chart {
            kind: ChartKind::Bar,
            categories,
            legend: LegendAt::UpperRight,
            ..Chart::line(name, title, x_label, y_label, series)
        }
    }

    /// The same chart with a fixed y range.
    pub fn with_y_range(mut self, lo: f64, hi: f64) -> Self {
        self.y_range = Some((lo, hi));
        self
    }

    /// The same chart with its legend at `at`.
    pub fn with_legend(mut self, at: LegendAt) -> Self {
        self.legend = at;
        self
    }

    /// The same chart with a horizontal reference line.
    pub fn with_reference(mut self, label: impl Into<String>, y: f64) -> Self {
        self.reference_lines.push((label.into(), y));
        self
    }

    /// The x range drawn: the given one, else the data's (categories -0.5 .. n - 0.5 for bars).
    fn x_bounds(&self) -> (f64, f64) {
        if let Some(r) = self.x_range {
            return r;
        }
        if self.kind == ChartKind::Bar {
            return (-0.5, self.categories.len().max(1) as f64 - 0.5);
        }
        let xs = self.series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
        let (lo, hi) = min_max(xs).unwrap_or((0.0, 1.0));
        if hi > lo { (lo, hi) } else { (lo - 0.5, hi + 0.5) }
    }

    /// The y range drawn: the given one, else the data with bands and reference lines plus 5 % on each side (bars
    /// always include 0).
    fn y_bounds(&self) -> (f64, f64) {
        if let Some(r) = self.y_range {
            return r;
        }
        let mut ys: Vec<f64> = Vec::new();
        for s in &self.series {
            for (i, p) in s.points.iter().enumerate() {
                let b = s.band.as_ref().and_then(|b| b.get(i)).copied().unwrap_or(0.0);
                ys.extend([p.1 - b, p.1 + b]);
            }
        }
        ys.extend(self.reference_lines.iter().map(|r| r.1));
        if self.kind == ChartKind::Bar {
            ys.push(0.0);
        }
        let (lo, hi) = min_max(ys.into_iter()).unwrap_or((0.0, 1.0));
        let pad = if hi > lo { 0.05 * (hi - lo) } else { 0.5 };
        let lo = if self.kind == ChartKind::Bar && lo >= 0.0 { 0.0 } else { lo - pad };
        (lo, hi + pad)
    }
}

/// Why a chart could not be drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotError(pub String);

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "cannot draw the chart: {}", self.0)
    }
}

impl std::error::Error for PlotError {}

fn err(e: impl fmt::Display) -> PlotError {
    PlotError(e.to_string())
}

/// The smallest and largest finite value.
fn min_max(xs: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    xs.filter(|x| x.is_finite()).fold(None, |acc, x| match acc {
        None => Some((x, x)),
        Some((lo, hi)) => Some((lo.min(x), hi.max(x))),
    })
}

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TrueType font compiled in; a failure would only leave text undrawn.
        let _ = plotters::style::register_font(FONT_FAMILY, FontStyle::Normal, DEJAVU_SANS);
    });
}

/// Draws `chart` as an SVG document of `size` pixels.
pub fn render_svg(chart: &Chart, size: (u32, u32)) -> Result<String, PlotError> {
    register_font();
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
        draw(&root, chart)?;
        root.present().map_err(err)?;
    }
    Ok(out)
}

/// Draws `chart` as a PNG image (8-bit RGB) of `size` pixels.
pub fn render_png(chart: &Chart, size: (u32, u32)) -> Result<Vec<u8>, PlotError> {
    register_font();
    let (w, h) = size;
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        draw(&root, chart)?;
        root.present().map_err(err)?;
    }
    let mut png_bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut png_bytes, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Best);
        let mut writer = enc.write_header().map_err(err)?;
        writer.write_image_data(&rgb).map_err(err)?;
    }
    Ok(png_bytes)
}

/// Writes `chart` as `dir/<name>.svg` and `dir/<name>.png` ([`DEFAULT_SIZE`]), each atomically, and returns the
/// two paths.
pub fn save(chart: &Chart, dir: &std::path::Path) -> Result<[std::path::PathBuf; 2], crate::error::AppError> {
    let usage = |e: PlotError| crate::error::AppError::Internal(format!("{}: {e}", chart.name));
    std::fs::create_dir_all(dir).map_err(|error| crate::error::AppError::Io { path: dir.to_path_buf(), error })?;
    let svg_path = dir.join(format!("{}.svg", chart.name));
    crate::data::write_atomic(&svg_path, render_svg(chart, DEFAULT_SIZE).map_err(usage)?.as_bytes())?;
    let png_path = dir.join(format!("{}.png", chart.name));
    crate::data::write_atomic(&png_path, &render_png(chart, DEFAULT_SIZE).map_err(usage)?)?;
    Ok([svg_path, png_path])
}

fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Tick label text: integers without decimals, else up to 3 significant decimals.
fn tick(v: f64) -> String {
    if (v - v.round()).abs() < 1e-9 && v.abs() < 1e9 {
        format!("{}", v.round() as i64)
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, chart: &Chart) -> Result<(), PlotError> {
    root.fill(&WHITE).map_err(err)?;
    let (x0, x1) = chart.x_bounds();
    let (y0, y1) = chart.y_bounds();
    let mut builder = ChartBuilder::on(root);
    builder.caption(&chart.title, (FONT_FAMILY, 24)).margin(16).x_label_area_size(56).y_label_area_size(76);
    if chart.log_x && x0 > 0.0 {
        let mut ctx = builder.build_cartesian_2d((x0..x1).log_scale(), y0..y1).map_err(err)?;
        ctx.configure_mesh()
            .x_desc(&chart.x_label)
            .y_desc(&chart.y_label)
            .label_style((FONT_FAMILY, 16))
            .axis_desc_style((FONT_FAMILY, 18))
            .light_line_style(WHITE)
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .draw()
            .map_err(err)?;
        draw_lines(&mut ctx, chart, (x0, x1))?;
        return legend(&mut ctx, chart);
    }
    let mut ctx = builder.build_cartesian_2d(x0..x1, y0..y1).map_err(err)?;
    let cats = &chart.categories;
    let bar_labels = |v: &f64| {
        let i = v.round();
        if (v - i).abs() < 1e-6 && i >= 0.0 { cats.get(i as usize).cloned().unwrap_or_default() } else { String::new() }
    };
    let mut mesh = ctx.configure_mesh();
    mesh.x_desc(&chart.x_label)
        .y_desc(&chart.y_label)
        .label_style((FONT_FAMILY, 16))
        .axis_desc_style((FONT_FAMILY, 18))
        .light_line_style(WHITE)
        .y_label_formatter(&|v| tick(*v));
    if chart.kind == ChartKind::Bar {
        mesh.x_labels(cats.len().max(1)).x_label_formatter(&bar_labels).disable_x_mesh();
    } else {
        mesh.x_label_formatter(&|v| tick(*v));
    }
    mesh.draw().map_err(err)?;
    match chart.kind {
        ChartKind::Line => draw_lines(&mut ctx, chart, (x0, x1))?,
        ChartKind::Bar => draw_bars(&mut ctx, chart, (x0, x1))?,
    }
    legend(&mut ctx, chart)
}

type Ctx<'a, DB, X> = ChartContext<'a, DB, Cartesian2d<X, plotters::coord::types::RangedCoordf64>>;

fn draw_reference<DB: DrawingBackend, X>(
    ctx: &mut Ctx<'_, DB, X>,
    chart: &Chart,
    xs: (f64, f64),
) -> Result<(), PlotError>
where
    X: Ranged<ValueType = f64>,
{
    let grey = RGBColor(110, 110, 110);
    for (label, y) in &chart.reference_lines {
        // Dashes: 40 segments across the x range (geometric steps on a log axis).
        let n = 40;
        let at = |k: usize| {
            let t = k as f64 / n as f64;
            if chart.log_x && xs.0 > 0.0 { xs.0 * (xs.1 / xs.0).powf(t) } else { xs.0 + (xs.1 - xs.0) * t }
        };
        let dashes =
            (0..n).step_by(2).map(|k| PathElement::new(vec![(at(k), *y), (at(k + 1), *y)], grey.stroke_width(2)));
        ctx.draw_series(dashes).map_err(err)?.label(label.as_str()).legend(move |(x, y)| {
            PathElement::new(vec![(x, y), (x + 8, y), (x + 12, y), (x + 20, y)], grey.stroke_width(2))
        });
    }
    Ok(())
}

fn draw_lines<DB: DrawingBackend, X>(ctx: &mut Ctx<'_, DB, X>, chart: &Chart, xs: (f64, f64)) -> Result<(), PlotError>
where
    X: Ranged<ValueType = f64>,
{
    for (i, s) in chart.series.iter().enumerate() {
        let c = color(i);
        if let Some(band) = &s.band {
            let upper = s.points.iter().zip(band).map(|(p, b)| (p.0, p.1 + b));
            let lower = s.points.iter().zip(band).rev().map(|(p, b)| (p.0, p.1 - b));
            let poly: Vec<(f64, f64)> = upper.chain(lower).collect();
            ctx.draw_series(std::iter::once(Polygon::new(poly, c.mix(0.18).filled()))).map_err(err)?;
        }
    }
    for (i, s) in chart.series.iter().enumerate() {
        let c = color(i);
        ctx.draw_series(LineSeries::new(s.points.iter().copied(), c.stroke_width(3)))
            .map_err(err)?
            .label(s.name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3)));
        // Markers only where points are sparse enough to tell apart.
        if s.points.len() <= 40 {
            ctx.draw_series(s.points.iter().map(|&p| Circle::new(p, 4, c.filled()))).map_err(err)?;
        }
    }
    draw_reference(ctx, chart, xs)
}

fn draw_bars<DB: DrawingBackend>(
    ctx: &mut Ctx<'_, DB, plotters::coord::types::RangedCoordf64>,
    chart: &Chart,
    xs: (f64, f64),
) -> Result<(), PlotError> {
    let n = chart.series.len().max(1) as f64;
    let group = 0.8;
    let width = group / n;
    for (i, s) in chart.series.iter().enumerate() {
        let c = color(i);
        let left = |x: f64| x - group / 2.0 + width * i as f64;
        let bars = s
            .points
            .iter()
            .map(|&(x, y)| Rectangle::new([(left(x) + 0.05 * width, 0.0), (left(x) + 0.95 * width, y)], c.filled()));
        ctx.draw_series(bars)
            .map_err(err)?
            .label(s.name.as_str())
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 16, y + 6)], c.filled()));
        if let Some(band) = &s.band {
            let whiskers = s.points.iter().zip(band).map(|(&(x, y), &b)| {
                let mid = left(x) + width / 2.0;
                PathElement::new(vec![(mid, y - b), (mid, y + b)], BLACK.stroke_width(2))
            });
            ctx.draw_series(whiskers).map_err(err)?;
        }
    }
    draw_reference(ctx, chart, xs)
}

fn legend<'a, DB: DrawingBackend + 'a, X>(ctx: &mut Ctx<'a, DB, X>, chart: &Chart) -> Result<(), PlotError>
where
    X: Ranged<ValueType = f64>,
{
    if chart.series.is_empty() && chart.reference_lines.is_empty() {
        return Ok(());
    }
    ctx.configure_series_labels()
        .position(match chart.legend {
            LegendAt::LowerRight => SeriesLabelPosition::LowerRight,
            LegendAt::UpperRight => SeriesLabelPosition::UpperRight,
            LegendAt::UpperLeft => SeriesLabelPosition::UpperLeft,
            LegendAt::MiddleRight => SeriesLabelPosition::MiddleRight,
        })
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT_FAMILY, 16))
        .draw()
        .map_err(err)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(kind: ChartKind) -> Chart {
        let s = vec![
            Series::with_band("a", vec![(0.0, 0.2), (1.0, 0.5), (2.0, 0.9)], vec![0.05, 0.05, 0.02]),
            Series::new("b", vec![(0.0, 0.1), (1.0, 0.3), (2.0, 0.4)]),
        ];
        let c = Chart::line("t", "A title", "time (ms)", "accuracy", s).with_reference("chance", 1.0 / 6.0);
        Chart { kind, categories: vec!["x".into(), "y".into(), "z".into()], ..c }
    }

    /// The trimmed contents of every `<text>` element.
    fn texts(svg: &str) -> Vec<String> {
        svg.split("<text")
            .skip(1)
            .filter_map(|t| {
                let body = &t[t.find('>')? + 1..t.find("</text>")?];
                Some(body.trim().to_string())
            })
            .collect()
    }

    #[test]
    fn svg_has_the_labels_and_one_path_per_series() {
        let svg = render_svg(&sample(ChartKind::Line), DEFAULT_SIZE).unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..40]);
        let t = texts(&svg);
        for text in ["A title", "time (ms)", "accuracy", "chance", "a", "b"] {
            assert!(t.iter().any(|x| x == text), "missing {text} in {t:?}");
        }
        // One polyline per series, the band as a polygon.
        assert_eq!(svg.matches("<polygon").count(), 1);
        let bars = texts(&render_svg(&sample(ChartKind::Bar), DEFAULT_SIZE).unwrap());
        for text in ["x", "y", "z"] {
            assert!(bars.iter().any(|x| x == text), "missing category {text} in {bars:?}");
        }
    }

    #[test]
    fn png_decodes_to_the_requested_size_with_drawn_text_and_colours() {
        let bytes = render_png(&sample(ChartKind::Line), (400, 300)).unwrap();
        let dec = png::Decoder::new(bytes.as_slice());
        let mut reader = dec.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (400, 300));
        let px: Vec<[u8; 3]> = buf[..info.buffer_size()].chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        // Mostly white background, some black (axes, text) and the first series' colour.
        let white = px.iter().filter(|p| **p == [255, 255, 255]).count();
        assert!(white > px.len() / 2 && white < px.len(), "{white} of {}", px.len());
        assert!(px.iter().any(|p| p.iter().all(|&v| v < 40)));
        let c = PALETTE[0];
        assert!(px.contains(&[c.0, c.1, c.2]));
    }

    #[test]
    fn ranges_fit_data_bands_and_references() {
        let c = sample(ChartKind::Line);
        assert_eq!(c.x_bounds(), (0.0, 2.0));
        let (lo, hi) = c.y_bounds();
        // Data with bands spans 0.1 (b at x = 0) .. 0.92 (a at x = 2 plus its band); 5 % of 0.82 on each side.
        assert!((lo - (0.1 - 0.041)).abs() < 1e-12 && (hi - (0.92 + 0.041)).abs() < 1e-12, "{lo} {hi}");
        let b = sample(ChartKind::Bar);
        assert_eq!(b.x_bounds(), (-0.5, 2.5));
        assert_eq!(b.y_bounds().0, 0.0);
        assert_eq!(tick(3.0), "3");
        assert_eq!(tick(0.25), "0.25");
    }
}
