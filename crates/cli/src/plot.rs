//! PNG line charts (plotters, bitmap backend, an embedded DejaVu Sans Mono font).

use std::path::Path;
use std::sync::Once;

use anyhow::Context;
use plotters::prelude::*;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSansMono.ttf");
static REGISTER: Once = Once::new();

/// One curve.
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points (x, y).
    pub points: Vec<(f64, f64)>,
    /// Dashed (drawn as points every few samples) instead of a solid line.
    pub dashed: bool,
}

/// A horizontal reference line (e.g. an action or limit value).
pub struct HLine {
    /// Legend label.
    pub label: String,
    /// Height.
    pub y: f64,
}

/// A line chart.
pub struct Chart<'a> {
    /// Title.
    pub title: &'a str,
    /// X axis label with unit.
    pub x_label: &'a str,
    /// Y axis label with unit.
    pub y_label: &'a str,
    /// Curves.
    pub series: Vec<Series>,
    /// Reference lines.
    pub hlines: Vec<HLine>,
}

const COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// Draws `chart` to a PNG at `path` (1000 × 620 px), written to a temporary name and renamed.
pub fn line_chart(path: &Path, chart: &Chart<'_>) -> anyhow::Result<()> {
    line_charts(path, std::slice::from_ref(chart), 620)
}

/// A frequency band to shade behind the curves (e.g. a reference's range of validity).
pub struct Band {
    /// Legend label.
    pub label: String,
    /// Lower edge (x units).
    pub lo: f64,
    /// Upper edge (x units).
    pub hi: f64,
}

/// [`line_chart`] with `band` shaded and outlined behind the curves.
pub fn line_chart_with_band(path: &Path, chart: &Chart<'_>, band: &Band) -> anyhow::Result<()> {
    REGISTER.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
    write_png(path, |tmp| {
        let root = BitMapBackend::new(tmp, (1000, 620)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e}"))?;
        draw(&root, chart, path, Some(band))?;
        root.present().map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(())
    })
}

/// Draws `charts` one above the other (1000 px wide, `height` px each) to a PNG at `path`,
/// written to a temporary name and renamed.
pub fn line_charts(path: &Path, charts: &[Chart<'_>], height: u32) -> anyhow::Result<()> {
    REGISTER.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
    write_png(path, |tmp| {
        let rows = charts.len().max(1);
        let root = BitMapBackend::new(tmp, (1000, height * rows as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e}"))?;
        for (area, chart) in root.split_evenly((rows, 1)).iter().zip(charts) {
            draw(area, chart, path, None)?;
        }
        root.present().map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(())
    })
}

/// Writes a PNG complete or absent: `draw` renders into the hidden temporary it is given
/// (named `.<name>.inprogress.png`, as the encoder picks the format from the extension),
/// which is then fsynced and renamed onto `path`.
fn write_png(path: &Path, draw: impl FnOnce(&Path) -> anyhow::Result<()>) -> anyhow::Result<()> {
    wheelvib_fsio::write_atomic(path, ".png", |tmp| draw(tmp.path())).map_err(|e| match e {
        wheelvib_fsio::WriteError::Write(e) => e,
        wheelvib_fsio::WriteError::Commit(e) => {
            anyhow::Error::new(e.source).context(format!("cannot write {}", path.display()))
        }
    })
}

/// Draws one chart into `area`.
fn draw(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    chart: &Chart<'_>,
    path: &Path,
    band: Option<&Band>,
) -> anyhow::Result<()> {
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for s in &chart.series {
        for &(x, y) in &s.points {
            if x.is_finite() && y.is_finite() {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
        }
    }
    for h in &chart.hlines {
        y0 = y0.min(h.y);
        y1 = y1.max(h.y);
    }
    if !(x0.is_finite() && x1.is_finite()) {
        anyhow::bail!("nothing to plot for {}", path.display());
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    let pad = ((y1 - y0) * 0.08).max(1e-12);
    let (y0, y1) = (y0.min(0.0).min(y0 - pad), y1 + pad);
    let mut c = ChartBuilder::on(area)
        .caption(chart.title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    c.configure_mesh()
        .x_desc(chart.x_label)
        .y_desc(chart.y_label)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    if let Some(b) = band {
        let fill = RGBColor(120, 120, 120);
        c.draw_series(std::iter::once(Rectangle::new(
            [(b.lo.max(x0), y0), (b.hi.min(x1), y1)],
            fill.mix(0.08).filled(),
        )))
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .label(b.label.clone())
        .legend(move |(x, y)| {
            Rectangle::new([(x, y - 5), (x + 20, y + 5)], fill.mix(0.3).filled())
        });
        for edge in [b.lo, b.hi] {
            c.draw_series(LineSeries::new(
                vec![(edge, y0), (edge, y1)],
                fill.stroke_width(1),
            ))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        }
    }
    for (i, s) in chart.series.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        if s.dashed {
            let step = (pts.len() / 60).max(1);
            c.draw_series(
                pts.iter()
                    .step_by(step)
                    .map(|&p| Circle::new(p, 3, color.filled())),
            )
            .map_err(|e| anyhow::anyhow!("{e}"))?
            .label(s.label.clone())
            .legend(move |(x, y)| Circle::new((x + 10, y), 3, color.filled()));
        } else {
            c.draw_series(LineSeries::new(pts, color.stroke_width(2)))
                .map_err(|e| anyhow::anyhow!("{e}"))?
                .label(s.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
    }
    for (i, h) in chart.hlines.iter().enumerate() {
        let color = if i % 2 == 0 {
            RGBColor(230, 150, 0)
        } else {
            RGBColor(200, 0, 0)
        };
        c.draw_series(LineSeries::new(
            vec![(x0, h.y), (x1, h.y)],
            color.stroke_width(1),
        ))
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .label(h.label.clone())
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(1)));
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}

/// `(min, max)` of the finite values `f` picks from the points of `series` (and of `extra`).
fn finite_range(
    series: &[Series],
    extra: impl Iterator<Item = f64>,
    f: impl Fn(&(f64, f64)) -> f64,
) -> (f64, f64) {
    series
        .iter()
        .flat_map(|s| s.points.iter().map(&f))
        .chain(extra)
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        })
}

/// Draws one chart with a logarithmic x axis from `x0` to `x1` into `area`, its legend at
/// `legend`.
fn draw_log_x(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    chart: &Chart<'_>,
    (x0, x1): (f64, f64),
    legend: SeriesLabelPosition,
) -> anyhow::Result<()> {
    let (mut y0, mut y1) = finite_range(&chart.series, chart.hlines.iter().map(|h| h.y), |p| p.1);
    if !(y0.is_finite() && y1.is_finite()) {
        (y0, y1) = (-1.0, 1.0);
    }
    let pad = ((y1 - y0) * 0.08).max(1e-3);
    let mut c = ChartBuilder::on(area)
        .caption(chart.title, ("sans-serif", 20))
        .margin(14)
        .x_label_area_size(44)
        .y_label_area_size(70)
        .build_cartesian_2d((x0..x1).log_scale(), (y0 - pad)..(y1 + pad))
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    c.configure_mesh()
        .x_desc(chart.x_label)
        .y_desc(chart.y_label)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    for (i, s) in chart.series.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|p| p.0 > 0.0 && p.0.is_finite() && p.1.is_finite())
            .collect();
        if s.dashed {
            c.draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
                .map_err(|e| anyhow::anyhow!("{e}"))?
                .label(s.label.clone())
                .legend(move |(x, y)| Circle::new((x + 10, y), 3, color.filled()));
        } else {
            c.draw_series(LineSeries::new(pts, color.stroke_width(2)))
                .map_err(|e| anyhow::anyhow!("{e}"))?
                .label(s.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
    }
    for h in &chart.hlines {
        let color = RGBColor(200, 0, 0);
        c.draw_series(LineSeries::new(
            vec![(x0, h.y), (x1, h.y)],
            color.stroke_width(1),
        ))
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .label(h.label.clone())
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(1)));
    }
    c.configure_series_labels()
        .position(legend)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}

/// Two charts stacked in one PNG at `path` (1000 × 900 px) on a shared logarithmic x axis
/// (positive x only), e.g. a frequency response above (legend at the bottom middle) and its
/// error below (legend at the top left). Written to a temporary name and renamed.
pub fn stacked_log_x_charts(
    path: &Path,
    top: &Chart<'_>,
    bottom: &Chart<'_>,
) -> anyhow::Result<()> {
    REGISTER.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
    let positive = |p: &(f64, f64)| if p.0 > 0.0 { p.0 } else { f64::NAN };
    let (a0, a1) = finite_range(&top.series, std::iter::empty(), positive);
    let (b0, b1) = finite_range(&bottom.series, std::iter::empty(), positive);
    let (x0, mut x1) = (a0.min(b0), a1.max(b1));
    if !(x0.is_finite() && x1.is_finite()) {
        anyhow::bail!("nothing to plot for {}", path.display());
    }
    if x1 <= x0 {
        x1 = 10.0 * x0;
    }
    // A PNG is complete or absent: nothing half-drawn stays behind.
    write_png(path, |tmp| {
        let drawn = (|| {
            let root = BitMapBackend::new(tmp, (1000, 900)).into_drawing_area();
            root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e}"))?;
            let (upper, lower) = root.split_vertically(540);
            draw_log_x(&upper, top, (x0, x1), SeriesLabelPosition::LowerMiddle)?;
            draw_log_x(&lower, bottom, (x0, x1), SeriesLabelPosition::UpperLeft)?;
            root.present().map_err(|e| anyhow::anyhow!("{e}"))
        })();
        drawn.with_context(|| format!("cannot draw {}", path.display()))
    })
}
