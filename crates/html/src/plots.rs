//! The four plots of a recording, each written as a `<figure>` holding an inline `<svg>`
//! and a caption (their definitions are in the crate docs).

use std::fmt::{self, Write};

use crate::model::{RoutePoint, SEAT_LOCATION, SegmentRow, StrainLevels, WindowPoint};
use crate::svg::{self, Area, Lin, Side, nice_ticks, ticks_within};
use crate::text::{esc, esc_into, px, sig, tick_label, truncate_middle};

/// Axis titles (trusted markup; the VDV exponent as a raised `<tspan>`).
const AW_TITLE: &str = "a<tspan baseline-shift=\"sub\" font-size=\"9\">w</tspan> (m/s²)";
const VDV_TITLE: &str = "VDV (m/s<tspan baseline-shift=\"super\" font-size=\"9\">1.75</tspan>)";

/// Most labels the bar chart shows (the rest are counted in its caption; the per-label
/// table lists them all).
pub(crate) const MAX_BAR_LABELS: usize = 40;
/// Bins of the strain histogram.
const STRAIN_BINS: usize = 40;
/// Size of a scatter cell, px: one point is drawn per occupied cell.
const SCATTER_CELL_PX: f64 = 2.0;
/// Most points a scatter draws (after one per cell).
pub(crate) const MAX_SCATTER_POINTS: usize = 4000;
/// Most line pieces the route draws; the simplification tolerance doubles until it fits.
pub(crate) const MAX_ROUTE_PIECES: usize = 1500;
/// Colour steps of the route (consecutive pieces of one step are one polyline).
const ROUTE_LEVELS: usize = 32;
/// Metres per degree of latitude (mean Earth radius 6 371 km).
const M_PER_DEG: f64 = 6_371_000.0 * std::f64::consts::PI / 180.0;

/// One segment label of a recording, aggregated over its seat-location segments.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LabelBar {
    /// The label.
    pub label: String,
    /// Segments with this label.
    pub count: usize,
    /// Their total length, s.
    pub duration_s: f64,
    /// Energy-equivalent a_w: √(Σ a_w² T / Σ T); NaN when Σ T = 0.
    pub aw_m_s2: f64,
    /// Combined VDV: (Σ VDV⁴)^¼.
    pub vdv_m_s1_75: f64,
}

/// The labels of `segments` at [`SEAT_LOCATION`], in order of first start.
pub(crate) fn label_bars(segments: &[SegmentRow]) -> Vec<LabelBar> {
    struct Acc {
        label: String,
        first_s: f64,
        count: usize,
        t_s: f64,
        energy: f64,
        vdv4: f64,
    }
    let mut accs: Vec<Acc> = Vec::new();
    for s in segments.iter().filter(|s| s.location == SEAT_LOCATION) {
        let t = s.duration_s().max(0.0);
        let i = match accs.iter().position(|a| a.label == s.label) {
            Some(i) => i,
            None => {
                accs.push(Acc {
                    label: s.label.clone(),
                    first_s: s.start_s,
                    count: 0,
                    t_s: 0.0,
                    energy: 0.0,
                    vdv4: 0.0,
                });
                accs.len() - 1
            }
        };
        let a = &mut accs[i];
        a.first_s = a.first_s.min(s.start_s);
        a.count += 1;
        a.t_s += t;
        a.energy += s.aw_m_s2 * s.aw_m_s2 * t;
        a.vdv4 += s.vdv_m_s1_75.powi(4);
    }
    accs.sort_by(|a, b| a.first_s.total_cmp(&b.first_s));
    accs.into_iter()
        .map(|a| LabelBar {
            aw_m_s2: if a.t_s > 0.0 {
                (a.energy / a.t_s).sqrt()
            } else {
                f64::NAN
            },
            vdv_m_s1_75: a.vdv4.powf(0.25),
            label: a.label,
            count: a.count,
            duration_s: a.t_s,
        })
        .collect()
}

fn finite_max(values: impl Iterator<Item = f64>) -> f64 {
    values.filter(|v| v.is_finite()).fold(0.0, f64::max)
}

/// (a) a_w and VDV per segment label: grouped bars, a_w on the left axis, VDV on the right.
pub(crate) fn label_bar_chart(out: &mut String, bars: &[LabelBar]) -> fmt::Result {
    let shown = &bars[..bars.len().min(MAX_BAR_LABELS)];
    let n = shown.len().max(1);
    let (w, left, right, top) = (860.0, 64.0, 72.0, 30.0);
    let plot_w = w - left - right;
    let group_w = plot_w / n as f64;
    let labels: Vec<String> = shown
        .iter()
        .map(|b| truncate_middle(&b.label, 22))
        .collect();
    let longest = labels.iter().map(|l| l.chars().count()).max().unwrap_or(0) as f64;
    let char_px = 6.6;
    let rotate = longest * char_px > group_w - 6.0;
    let label_h = if rotate {
        longest * char_px * 0.62 + 6.0
    } else {
        16.0
    };
    let plot_h = 240.0;
    let h = top + plot_h + label_h + 44.0;
    let area = Area {
        x0: left,
        x1: left + plot_w,
        y0: top,
        y1: top + plot_h,
    };
    let aw_t = nice_ticks(0.0, finite_max(shown.iter().map(|b| b.aw_m_s2)), 5);
    let vdv_t = nice_ticks(0.0, finite_max(shown.iter().map(|b| b.vdv_m_s1_75)), 5);
    let s_aw = Lin::new(aw_t.lo, aw_t.hi, area.y1, area.y0);
    let s_vdv = Lin::new(vdv_t.lo, vdv_t.hi, area.y1, area.y0);

    svg::open(out, w, h, "a_w and VDV per segment label")?;
    svg::axis_vertical(out, area, &s_aw, &aw_t, Side::Left, AW_TITLE, "", 48.0)?;
    svg::axis_vertical(out, area, &s_vdv, &vdv_t, Side::Right, VDV_TITLE, "", 56.0)?;
    let bar_w = (group_w * 0.36).min(30.0);
    for (i, (b, label)) in shown.iter().zip(&labels).enumerate() {
        let cx = left + group_w * (i as f64 + 0.5);
        for (k, (v, s, class, unit)) in [
            (b.aw_m_s2, &s_aw, "b-aw", "m/s²"),
            (b.vdv_m_s1_75, &s_vdv, "b-vdv", "m/s^1.75"),
        ]
        .into_iter()
        .enumerate()
        {
            if !v.is_finite() {
                continue;
            }
            let x = cx - bar_w + k as f64 * bar_w;
            let y = s.at(v.max(0.0));
            out.push_str("<rect x=\"");
            px(out, x)?;
            out.push_str("\" y=\"");
            px(out, y)?;
            out.push_str("\" width=\"");
            px(out, bar_w)?;
            out.push_str("\" height=\"");
            px(out, (area.y1 - y).max(0.0))?;
            write!(out, "\" class=\"{class}\"><title>")?;
            esc_into(out, &b.label);
            write!(out, ": {} {unit}</title></rect>", sig(v, 3))?;
        }
        let ly = area.y1 + 16.0;
        if rotate {
            out.push_str("<text transform=\"translate(");
            px(out, cx + 4.0)?;
            out.push(',');
            px(out, ly - 4.0)?;
            out.push_str(") rotate(-40)\" text-anchor=\"end\">");
        } else {
            out.push_str("<text x=\"");
            px(out, cx)?;
            out.push_str("\" y=\"");
            px(out, ly)?;
            out.push_str("\" text-anchor=\"middle\">");
        }
        esc_into(out, label);
        out.push_str("<title>");
        esc_into(out, &b.label);
        out.push_str("</title></text>");
    }
    svg::line(out, area.x0, area.y1, area.x1, area.y1, "ax")?;
    svg::text(
        out,
        (area.x0 + area.x1) / 2.0,
        h - 8.0,
        "middle",
        "at",
        "segment label",
    )?;
    // Legend, above the plot area.
    out.push_str("<rect x=\"64\" y=\"8\" width=\"12\" height=\"12\" class=\"b-aw\"/>");
    out.push_str("<text x=\"82\" y=\"18\">a<tspan baseline-shift=\"sub\" font-size=\"9\">w</tspan> (left axis)</text>");
    out.push_str("<rect x=\"200\" y=\"8\" width=\"12\" height=\"12\" class=\"b-vdv\"/>");
    out.push_str("<text x=\"218\" y=\"18\">VDV (right axis)</text>");
    svg::close(out);
    Ok(())
}

/// Counts of the strain histogram and what its caption says.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct StrainSummary {
    /// Windows counted.
    pub n: usize,
    /// Windows at or above the warning level.
    pub at_warning: usize,
    /// Windows at or above the critical level.
    pub at_critical: usize,
    /// The largest per-window peak strain.
    pub max: f64,
    /// Whether the axis reaches the critical level.
    pub critical_on_axis: bool,
}

/// (b) Histogram of the per-window peak strain with the warning and critical levels.
pub(crate) fn strain_histogram(
    out: &mut String,
    windows: &[WindowPoint],
    levels: StrainLevels,
) -> Result<StrainSummary, fmt::Error> {
    let values: Vec<f64> = windows.iter().map(|w| w.peak_strain).collect();
    let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = values
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
        .min(0.0);
    // The axis always shows the warning level with room past it; the critical level too
    // once a window reaches the warning level (otherwise it is named at the right edge).
    let mut hi = max.max(levels.warning * 1.6);
    if max >= levels.warning {
        hi = hi.max(levels.critical * 1.05);
    }
    let xt = nice_ticks(min, hi, 6);
    let summary = StrainSummary {
        n: values.len(),
        at_warning: values.iter().filter(|&&v| v >= levels.warning).count(),
        at_critical: values.iter().filter(|&&v| v >= levels.critical).count(),
        max,
        critical_on_axis: levels.critical <= xt.hi,
    };
    let bin_w = (xt.hi - xt.lo) / STRAIN_BINS as f64;
    let mut counts = [0usize; STRAIN_BINS];
    for &v in &values {
        let i = ((v - xt.lo) / bin_w).floor();
        let i = if i.is_finite() && i > 0.0 {
            i as usize
        } else {
            0
        };
        counts[i.min(STRAIN_BINS - 1)] += 1;
    }
    let peak = counts.iter().copied().max().unwrap_or(0);
    let yt = nice_ticks(0.0, peak.max(1) as f64, 5);
    let (w, h) = (520.0, 320.0);
    let area = Area {
        x0: 64.0,
        x1: w - 16.0,
        y0: 30.0,
        y1: h - 50.0,
    };
    let sx = Lin::new(xt.lo, xt.hi, area.x0, area.x1);
    let sy = Lin::new(yt.lo, yt.hi, area.y1, area.y0);
    svg::open(out, w, h, "histogram of per-window peak strain")?;
    svg::axis_vertical(out, area, &sy, &yt, Side::Left, "windows", "", 50.0)?;
    for (i, &c) in counts.iter().enumerate() {
        if c == 0 {
            continue;
        }
        let b0 = xt.lo + i as f64 * bin_w;
        let mid = b0 + bin_w / 2.0;
        let class = if mid >= levels.critical {
            "h-crit"
        } else if mid >= levels.warning {
            "h-warn"
        } else {
            "h-ok"
        };
        let (x0, x1, y) = (sx.at(b0), sx.at(b0 + bin_w), sy.at(c as f64));
        // A single window still shows: at least 2 px tall.
        let y = y.min(area.y1 - 2.0);
        out.push_str("<rect x=\"");
        px(out, x0 + 0.5)?;
        out.push_str("\" y=\"");
        px(out, y)?;
        out.push_str("\" width=\"");
        px(out, (x1 - x0 - 1.0).max(0.5))?;
        out.push_str("\" height=\"");
        px(out, area.y1 - y)?;
        write!(
            out,
            "\" class=\"{class}\"><title>{}–{}: {c} windows</title></rect>",
            sig(b0, 3),
            sig(b0 + bin_w, 3)
        )?;
    }
    svg::axis_bottom(out, area, &sx, &xt, "per-window peak strain (–)", "")?;
    // The levels: dashed lines labelled above the plot area; the critical level, when
    // beyond the axis, named at the right edge where there is room (the caption says it).
    let on_axis = |v: f64| v >= xt.lo && v <= xt.hi;
    let x_warn = sx.at(levels.warning).clamp(area.x0, area.x1);
    let x_crit = sx.at(levels.critical).clamp(area.x0, area.x1);
    for (level, class, name) in [
        (levels.warning, "l-warn", "warning"),
        (levels.critical, "l-crit", "critical"),
    ] {
        let label = format!("{name} {}", sig(level, 2));
        if on_axis(level) {
            let x = sx.at(level);
            svg::line(out, x, area.y0 - 4.0, x, area.y1, class)?;
            let lx = x.clamp(area.x0 + 40.0, area.x1 - 40.0);
            svg::text(out, lx, area.y0 - 8.0, "middle", class, &label)?;
        } else if level > xt.hi && area.x1 - x_warn > 140.0 {
            svg::text(
                out,
                area.x1,
                area.y0 - 8.0,
                "end",
                class,
                &format!("{label} ▸"),
            )?;
        }
    }
    // How many windows lie past each level, inside its region (the bars there are often
    // too short to read).
    let windows = |n: usize| format!("{n} window{}", if n == 1 { "" } else { "s" });
    if on_axis(levels.warning) && x_crit - x_warn > 60.0 {
        let label = windows(summary.at_warning - summary.at_critical);
        let x = (x_warn + x_crit) / 2.0;
        svg::text(out, x, area.y0 + 16.0, "middle", "l-warn", &label)?;
    }
    if on_axis(levels.critical) && area.x1 - x_crit > 60.0 {
        let label = windows(summary.at_critical);
        let x = (x_crit + area.x1) / 2.0;
        svg::text(out, x, area.y0 + 16.0, "middle", "l-crit", &label)?;
    }
    svg::close(out);
    Ok(summary)
}

/// What the scatter drew.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ScatterSummary {
    /// Windows with a measured r.m.s.
    pub n: usize,
    /// Points drawn (one per occupied cell, at most [`MAX_SCATTER_POINTS`]).
    pub drawn: usize,
    /// √(Σ measured² / Σ predicted²) over the windows.
    pub energy_ratio: f64,
}

/// (c) Measured against predicted r.m.s. per window, with the line y = x. `None` when no
/// window has a measured value (nothing is written then).
pub(crate) fn rms_scatter(
    out: &mut String,
    windows: &[WindowPoint],
) -> Result<Option<ScatterSummary>, fmt::Error> {
    let pairs: Vec<(f64, f64)> = windows
        .iter()
        .filter_map(|w| w.measured_rms_m_s2.map(|m| (w.predicted_rms_m_s2, m)))
        .collect();
    if pairs.is_empty() {
        return Ok(None);
    }
    let top_v = finite_max(pairs.iter().flat_map(|&(p, m)| [p, m]));
    let t = nice_ticks(0.0, top_v, 5);
    let (w, h) = (420.0, 400.0);
    let side = 320.0;
    let area = Area {
        x0: 72.0,
        x1: 72.0 + side,
        y0: 20.0,
        y1: 20.0 + side,
    };
    let sx = Lin::new(t.lo, t.hi, area.x0, area.x1);
    let sy = Lin::new(t.lo, t.hi, area.y1, area.y0);
    // One point per occupied cell, in window order (first come), then at most
    // MAX_SCATTER_POINTS of those by an even stride.
    let cells = (side / SCATTER_CELL_PX).ceil() as usize + 1;
    let mut seen = vec![false; cells * cells];
    let mut points: Vec<(usize, usize)> = Vec::new();
    for &(p, m) in &pairs {
        let cx = ((sx.at(p) - area.x0) / SCATTER_CELL_PX).floor();
        let cy = ((sy.at(m) - area.y0) / SCATTER_CELL_PX).floor();
        let clamp = |c: f64| {
            if c.is_finite() {
                (c.max(0.0) as usize).min(cells - 1)
            } else {
                0
            }
        };
        let (cx, cy) = (clamp(cx), clamp(cy));
        if !seen[cy * cells + cx] {
            seen[cy * cells + cx] = true;
            points.push((cx, cy));
        }
    }
    let stride = points.len().div_ceil(MAX_SCATTER_POINTS).max(1);
    svg::open(out, w, h, "measured against predicted r.m.s. per window")?;
    svg::axis_vertical(
        out,
        area,
        &sy,
        &t,
        Side::Left,
        "measured r.m.s. (m/s²)",
        "",
        54.0,
    )?;
    svg::axis_bottom(out, area, &sx, &t, "predicted r.m.s. (m/s²)", "")?;
    svg::line(out, area.x0, area.y1, area.x1, area.y0, "diag")?;
    svg::text(out, area.x1 - 4.0, area.y0 + 14.0, "end", "", "y = x")?;
    out.push_str("<path class=\"pts\" d=\"");
    let mut drawn = 0;
    for &(cx, cy) in points.iter().step_by(stride) {
        let x = area.x0 + (cx as f64 + 0.5) * SCATTER_CELL_PX;
        let y = area.y0 + (cy as f64 + 0.5) * SCATTER_CELL_PX;
        out.push('M');
        px(out, x)?;
        out.push(' ');
        px(out, y)?;
        out.push_str("h0");
        drawn += 1;
    }
    out.push_str("\"/>");
    svg::close(out);
    let (sp, sm) = pairs
        .iter()
        .fold((0.0, 0.0), |(a, b), &(p, m)| (a + p * p, b + m * m));
    Ok(Some(ScatterSummary {
        n: pairs.len(),
        drawn,
        energy_ratio: if sp > 0.0 { (sm / sp).sqrt() } else { f64::NAN },
    }))
}

/// What the route map drew.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RouteSummary {
    /// Fixes in the route.
    pub n: usize,
    /// Line pieces drawn after simplification.
    pub pieces: usize,
    /// Simplification tolerance, px.
    pub tolerance_px: f64,
    /// Length along the route, m (haversine between consecutive fixes).
    pub length_m: f64,
}

/// A kept stretch of the route: from the previous kept fix to `to`, coloured by the
/// largest a_w of the fixes it covers.
#[derive(Debug, Clone, Copy)]
struct Piece {
    to: (f64, f64),
    aw_max: f64,
}

fn simplify(xy: &[(f64, f64)], aw: &[f64], tol_px: f64) -> Vec<Piece> {
    let mut pieces = Vec::new();
    let Some(&first) = xy.first() else {
        return pieces;
    };
    let mut last = first;
    let mut aw_max = f64::NEG_INFINITY;
    for (i, (&p, &a)) in xy.iter().zip(aw).enumerate().skip(1) {
        aw_max = aw_max.max(a);
        let far = (p.0 - last.0).hypot(p.1 - last.1) >= tol_px;
        if far || i == xy.len() - 1 {
            pieces.push(Piece { to: p, aw_max });
            last = p;
            aw_max = f64::NEG_INFINITY;
        }
    }
    pieces
}

fn haversine_m(a: &RoutePoint, b: &RoutePoint) -> f64 {
    let (la, lb) = (a.lat_deg.to_radians(), b.lat_deg.to_radians());
    let dlat = lb - la;
    let dlon = (b.lon_deg - a.lon_deg).to_radians();
    let h = (dlat / 2.0).sin().powi(2) + la.cos() * lb.cos() * (dlon / 2.0).sin().powi(2);
    2.0 * 6_371_000.0 * h.sqrt().min(1.0).asin()
}

/// Ticks inside `[lo, hi]` on an axis `len_px` long: at least `min_gap_px` apart, and at
/// least two when that allows.
fn map_ticks(lo: f64, hi: f64, len_px: f64, min_gap_px: f64) -> svg::Ticks {
    let mut target = ((len_px / min_gap_px).floor() as usize).max(2);
    let mut t = ticks_within(lo, hi, target);
    while t.values.len() < 2 && target < 16 {
        target *= 2;
        let finer = ticks_within(lo, hi, target);
        if finer.step / (hi - lo) * len_px < min_gap_px * 0.75 {
            break;
        }
        t = finer;
    }
    t
}

/// (d) The route as a polyline coloured by a_w. `None` with fewer than two fixes.
/// `id` makes the gradient's id unique in the page.
pub(crate) fn route_map(
    out: &mut String,
    route: &[RoutePoint],
    id: usize,
) -> Result<Option<RouteSummary>, fmt::Error> {
    if route.len() < 2 {
        return Ok(None);
    }
    let lat_mean = route.iter().map(|p| p.lat_deg).sum::<f64>() / route.len() as f64;
    let k = lat_mean.to_radians().cos().max(1e-6);
    let (mut lat0, mut lat1, mut lon0, mut lon1) = (90.0f64, -90.0f64, 180.0f64, -180.0f64);
    for p in route {
        lat0 = lat0.min(p.lat_deg);
        lat1 = lat1.max(p.lat_deg);
        lon0 = lon0.min(p.lon_deg);
        lon1 = lon1.max(p.lon_deg);
    }
    // At least ~20 m across, and 5 % of margin.
    let min_span = 2e-4;
    let pad = |a: &mut f64, b: &mut f64, min: f64| {
        let span = (*b - *a).max(min);
        let mid = (*a + *b) / 2.0;
        *a = mid - span * 0.55;
        *b = mid + span * 0.55;
    };
    pad(&mut lat0, &mut lat1, min_span);
    pad(&mut lon0, &mut lon1, min_span / k);
    let (ex, ey) = ((lon1 - lon0) * k, lat1 - lat0);
    let (max_w, max_h) = (640.0, 460.0);
    let scale = (max_w / ex).min(max_h / ey);
    let (pw, ph) = (ex * scale, ey * scale);
    let (left, top) = (78.0, 16.0);
    let area = Area {
        x0: left,
        x1: left + pw,
        y0: top,
        y1: top + ph,
    };
    let legend_x = area.x1 + 28.0;
    let w = legend_x + 110.0;
    let h = area.y1 + 52.0;
    let sx = Lin::new(lon0, lon1, area.x0, area.x1);
    let sy = Lin::new(lat0, lat1, area.y1, area.y0);

    let xy: Vec<(f64, f64)> = route
        .iter()
        .map(|p| (sx.at(p.lon_deg), sy.at(p.lat_deg)))
        .collect();
    let aw: Vec<f64> = route.iter().map(|p| p.aw_m_s2).collect();
    let mut tol = 1.5;
    let mut pieces = simplify(&xy, &aw, tol);
    while pieces.len() > MAX_ROUTE_PIECES {
        tol *= 2.0;
        pieces = simplify(&xy, &aw, tol);
    }
    let aw_lo = aw.iter().copied().fold(f64::INFINITY, f64::min);
    let aw_hi = aw.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let ct = nice_ticks(aw_lo, aw_hi, 5);
    let level_of = |v: f64| {
        let f = (v - ct.lo) / (ct.hi - ct.lo);
        ((f * ROUTE_LEVELS as f64).floor().max(0.0) as usize).min(ROUTE_LEVELS - 1)
    };

    svg::open(out, w, h, "route coloured by a_w")?;
    write!(
        out,
        "<defs><linearGradient id=\"ramp{id}\" x1=\"0\" y1=\"1\" x2=\"0\" y2=\"0\">"
    )?;
    for (i, _) in svg::RAMP.iter().enumerate() {
        let f = i as f64 / (svg::RAMP.len() - 1) as f64;
        write!(
            out,
            "<stop offset=\"{f:.3}\" stop-color=\"{}\"/>",
            svg::ramp(f)
        )?;
    }
    out.push_str("</linearGradient></defs>");
    out.push_str("<rect class=\"map\" x=\"");
    px(out, area.x0)?;
    out.push_str("\" y=\"");
    px(out, area.y0)?;
    out.push_str("\" width=\"");
    px(out, pw)?;
    out.push_str("\" height=\"");
    px(out, ph)?;
    out.push_str("\"/>");
    let lon_t = map_ticks(lon0, lon1, pw, 90.0);
    let lat_t = map_ticks(lat0, lat1, ph, 60.0);
    svg::axis_bottom(out, area, &sx, &lon_t, "longitude (°E)", "°")?;
    let lat_chars = lat_t
        .values
        .iter()
        .map(|&v| tick_label(v, lat_t.step).chars().count() + 1)
        .max()
        .unwrap_or(4);
    let gap = 8.0 + lat_chars as f64 * 7.0 + 12.0;
    svg::axis_vertical(
        out,
        area,
        &sy,
        &lat_t,
        Side::Left,
        "latitude (°N)",
        "°",
        gap,
    )?;

    // Casing under the coloured line so light colours show on the light map.
    out.push_str("<polyline class=\"casing\" points=\"");
    px(out, xy[0].0)?;
    out.push(',');
    px(out, xy[0].1)?;
    for p in &pieces {
        out.push(' ');
        px(out, p.to.0)?;
        out.push(',');
        px(out, p.to.1)?;
    }
    out.push_str("\"/>");
    // Runs of pieces of one colour step as one polyline each.
    let mut from = xy[0];
    let mut i = 0;
    while i < pieces.len() {
        let level = level_of(pieces[i].aw_max);
        let f = (level as f64 + 0.5) / ROUTE_LEVELS as f64;
        write!(
            out,
            "<polyline class=\"route\" stroke=\"{}\" points=\"",
            svg::ramp(f)
        )?;
        px(out, from.0)?;
        out.push(',');
        px(out, from.1)?;
        while i < pieces.len() && level_of(pieces[i].aw_max) == level {
            out.push(' ');
            px(out, pieces[i].to.0)?;
            out.push(',');
            px(out, pieces[i].to.1)?;
            from = pieces[i].to;
            i += 1;
        }
        out.push_str("\"/>");
    }
    // Start, end and the largest a_w.
    let (sx0, sy0) = xy[0];
    let (ex0, ey0) = xy[xy.len() - 1];
    out.push_str("<circle class=\"mk\" r=\"5\" cx=\"");
    px(out, sx0)?;
    out.push_str("\" cy=\"");
    px(out, sy0)?;
    out.push_str(
        "\"><title>start</title></circle><rect class=\"mk\" width=\"9\" height=\"9\" x=\"",
    );
    px(out, ex0 - 4.5)?;
    out.push_str("\" y=\"");
    px(out, ey0 - 4.5)?;
    out.push_str("\"><title>end</title></rect>");
    if let Some(imax) = (0..route.len()).max_by(|&a, &b| aw[a].total_cmp(&aw[b])) {
        let (x, y) = xy[imax];
        out.push_str("<circle class=\"mkmax\" r=\"8\" cx=\"");
        px(out, x)?;
        out.push_str("\" cy=\"");
        px(out, y)?;
        write!(
            out,
            "\"><title>largest a_w {} m/s² at {} s</title></circle>",
            sig(aw[imax], 3),
            sig(route[imax].t_s, 4)
        )?;
    }
    // Scale bar, bottom left inside the map.
    let m_per_px = M_PER_DEG / scale;
    let target_m = m_per_px * pw / 4.0;
    let mag = 10f64.powf(target_m.log10().floor());
    let bar_m = [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * mag)
        .find(|&m| m <= target_m)
        .unwrap_or(mag);
    let bar_px = bar_m / m_per_px;
    let (bx, by) = (area.x0 + 10.0, area.y1 - 12.0);
    out.push_str("<path class=\"sbar\" d=\"M");
    px(out, bx)?;
    out.push(' ');
    px(out, by - 4.0)?;
    out.push_str("v4h");
    px(out, bar_px)?;
    out.push_str("v-4\"/>");
    let bar_label = if bar_m >= 1000.0 {
        format!("{} km", tick_label(bar_m / 1000.0, bar_m / 1000.0))
    } else {
        format!("{} m", tick_label(bar_m, bar_m))
    };
    svg::text(out, bx + bar_px / 2.0, by - 7.0, "middle", "", &bar_label)?;
    // Colour legend.
    let (ly0, ly1) = (
        area.y0 + 30.0,
        area.y0 + 30.0 + (ph - 50.0).clamp(60.0, 240.0),
    );
    write!(
        out,
        "<rect x=\"{legend_x}\" width=\"14\" y=\"{ly0}\" height=\"{}\" fill=\"url(#ramp{id})\" class=\"lg\"/>",
        ly1 - ly0
    )?;
    let sl = Lin::new(ct.lo, ct.hi, ly1, ly0);
    for &v in &ct.values {
        let y = sl.at(v);
        svg::line(out, legend_x + 14.0, y, legend_x + 18.0, y, "ax")?;
        svg::text(
            out,
            legend_x + 21.0,
            y + 4.0,
            "start",
            "",
            &tick_label(v, ct.step),
        )?;
    }
    write!(
        out,
        "<text x=\"{legend_x}\" y=\"{}\" class=\"at\">{AW_TITLE}</text>",
        ly0 - 14.0
    )?;
    svg::close(out);
    let length_m = route.windows(2).map(|p| haversine_m(&p[0], &p[1])).sum();
    Ok(Some(RouteSummary {
        n: route.len(),
        pieces: pieces.len(),
        tolerance_px: tol,
        length_m,
    }))
}

/// A `<figure>` around `svg` with a caption (`caption` is trusted markup), as wide as the
/// plot so the caption wraps under it.
pub(crate) fn figure(out: &mut String, svg: &str, caption: &str) -> fmt::Result {
    let width = svg
        .split_once("width=\"")
        .and_then(|(_, rest)| rest.split_once('"'))
        .and_then(|(w, _)| w.parse::<f64>().ok())
        .unwrap_or(860.0);
    out.push_str("<figure style=\"max-width:");
    px(out, width)?;
    out.push_str("px\">");
    out.push_str(svg);
    out.push_str("<figcaption>");
    out.push_str(caption);
    out.push_str("</figcaption></figure>");
    Ok(())
}

/// A note in place of a plot (`text` is plain text, escaped).
pub(crate) fn missing(out: &mut String, what: &str, text: &str) {
    out.push_str("<figure class=\"missing\"><p class=\"note\"><b>");
    out.push_str(&esc(what));
    out.push_str("</b>: ");
    out.push_str(&esc(text));
    out.push_str("</p></figure>");
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seg(label: &str, start_s: f64, end_s: f64, location: &str, aw: f64, vdv: f64) -> SegmentRow {
        SegmentRow {
            label: label.into(),
            start_s,
            end_s,
            location: location.into(),
            aw_m_s2: aw,
            mtvv_m_s2: aw * 1.5,
            vdv_m_s1_75: vdv,
            crest_factor: 3.0,
            peak_strain: None,
            dz_m_s2: None,
            tags: vec![],
        }
    }

    #[test]
    fn labels_aggregate_by_energy_over_seat_segments_only() {
        let segs = [
            seg("ramp", 100.0, 110.0, "seat", 1.0, 2.0),
            seg("gravel", 0.0, 30.0, "seat", 0.5, 3.0),
            seg("ramp", 200.0, 230.0, "seat", 2.0, 4.0),
            seg("ramp", 200.0, 230.0, "head", 9.0, 9.0),
        ];
        let bars = label_bars(&segs);
        assert_eq!(bars.len(), 2);
        assert_eq!(bars[0].label, "gravel", "ordered by first start");
        let ramp = &bars[1];
        assert_eq!(ramp.count, 2);
        assert_eq!(ramp.duration_s, 40.0);
        let aw = ((1.0 * 10.0 + 4.0 * 30.0) / 40.0f64).sqrt();
        assert!((ramp.aw_m_s2 - aw).abs() < 1e-12);
        let vdv = (2.0f64.powi(4) + 4.0f64.powi(4)).powf(0.25);
        assert!((ramp.vdv_m_s1_75 - vdv).abs() < 1e-12);
    }

    #[test]
    fn simplification_keeps_the_largest_aw_of_what_it_merges() {
        let xy: Vec<(f64, f64)> = (0..10).map(|i| (i as f64 * 0.5, 0.0)).collect();
        let mut aw = vec![0.1; 10];
        aw[3] = 5.0;
        let pieces = simplify(&xy, &aw, 1.5);
        assert!(pieces.len() < 9);
        assert!(pieces.iter().any(|p| p.aw_max == 5.0));
        assert_eq!(pieces.last().map(|p| p.to), Some((4.5, 0.0)));
    }

    #[test]
    fn a_scatter_of_many_windows_is_bounded() {
        let windows: Vec<WindowPoint> = (0..100_000)
            .map(|i| {
                let p = (i % 997) as f64 / 997.0;
                WindowPoint {
                    t_end_s: i as f64,
                    measured_rms_m_s2: Some(p * (1.0 + ((i % 13) as f64 - 6.0) / 20.0)),
                    predicted_rms_m_s2: p,
                    peak_strain: 0.0,
                }
            })
            .collect();
        let mut out = String::new();
        let s = rms_scatter(&mut out, &windows).unwrap().unwrap();
        assert_eq!(s.n, 100_000);
        assert!(s.drawn <= MAX_SCATTER_POINTS, "{}", s.drawn);
        assert!(out.len() < 80_000, "{}", out.len());
        let none: Vec<WindowPoint> = windows
            .iter()
            .map(|w| WindowPoint {
                measured_rms_m_s2: None,
                ..*w
            })
            .collect();
        assert!(rms_scatter(&mut String::new(), &none).unwrap().is_none());
    }

    #[test]
    fn histogram_counts_windows_past_the_levels() {
        let windows: Vec<WindowPoint> = [0.01, 0.05, 0.12, 0.5]
            .iter()
            .map(|&s| WindowPoint {
                t_end_s: 0.0,
                measured_rms_m_s2: None,
                predicted_rms_m_s2: 0.0,
                peak_strain: s,
            })
            .collect();
        let mut out = String::new();
        let s = strain_histogram(&mut out, &windows, StrainLevels::default()).unwrap();
        assert_eq!((s.n, s.at_warning, s.at_critical), (4, 2, 1));
        assert!(out.contains("critical 0.42"));
        assert!(s.critical_on_axis);
        let low: Vec<WindowPoint> = windows
            .iter()
            .map(|w| WindowPoint {
                peak_strain: w.peak_strain / 10.0,
                ..*w
            })
            .collect();
        let mut out = String::new();
        let s = strain_histogram(&mut out, &low, StrainLevels::default()).unwrap();
        assert!(!s.critical_on_axis);
        assert!(out.contains("warning 0.10<") && out.contains("critical 0.42 ▸"));
        assert_eq!(out.matches("<rect").count(), 4);
    }
}
