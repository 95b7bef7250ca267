//! SVG building blocks of the plots: linear scales, "nice" ticks, axes, text and the
//! perceptual colour ramp. Written by hand into the page (no plotting crate); the styles
//! (`.ax`, `.grid`, …) are in the page's CSS.

use std::fmt::{self, Write};

use crate::text::{esc_into, px, tick_label};

/// A linear map from data values to pixels.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Lin {
    d0: f64,
    d1: f64,
    r0: f64,
    r1: f64,
}

impl Lin {
    /// Maps `[d0, d1]` onto `[r0, r1]` (a zero-width domain is widened to 1).
    pub(crate) fn new(d0: f64, d1: f64, r0: f64, r1: f64) -> Lin {
        let d1 = if d1 > d0 { d1 } else { d0 + 1.0 };
        Lin { d0, d1, r0, r1 }
    }

    /// The pixel of `v`.
    pub(crate) fn at(&self, v: f64) -> f64 {
        self.r0 + (v - self.d0) / (self.d1 - self.d0) * (self.r1 - self.r0)
    }
}

/// Tick positions of an axis: multiples of `step` (1, 2 or 5 × 10^k).
#[derive(Debug, Clone)]
pub(crate) struct Ticks {
    /// Lowest end of the axis (a multiple of `step` for [`nice_ticks`]).
    pub lo: f64,
    /// Highest end of the axis.
    pub hi: f64,
    /// Distance between ticks.
    pub step: f64,
    /// The ticks, from `lo` to `hi`.
    pub values: Vec<f64>,
}

fn nice_step(span: f64, target: usize) -> f64 {
    let raw = span / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let m = if f <= 1.0 {
        1.0
    } else if f <= 2.0 {
        2.0
    } else if f <= 5.0 {
        5.0
    } else {
        10.0
    };
    m * mag
}

fn span_of(lo: f64, hi: f64) -> f64 {
    let span = hi - lo;
    if span > 0.0 && span.is_finite() {
        span
    } else if lo != 0.0 && lo.is_finite() {
        lo.abs() * 0.1
    } else {
        1.0
    }
}

/// About `target` ticks covering `[lo, hi]`, the axis widened to the ticks at both ends.
pub(crate) fn nice_ticks(lo: f64, hi: f64, target: usize) -> Ticks {
    let span = span_of(lo, hi);
    let hi = if hi > lo { hi } else { lo + span };
    let step = nice_step(span, target);
    let first = (lo / step).floor();
    let last = (hi / step - 1e-9).ceil().max(first + 1.0);
    let values = (0..=(last - first) as usize)
        .map(|i| (first + i as f64) * step)
        .collect();
    Ticks {
        lo: first * step,
        hi: last * step,
        step,
        values,
    }
}

/// About `target` ticks inside `[lo, hi]`, the axis kept as given (maps).
pub(crate) fn ticks_within(lo: f64, hi: f64, target: usize) -> Ticks {
    let span = span_of(lo, hi);
    let step = nice_step(span, target);
    let first = (lo / step - 1e-9).ceil();
    let last = (hi / step + 1e-9).floor();
    let n = if last >= first {
        (last - first) as usize + 1
    } else {
        0
    };
    let values = (0..n).map(|i| (first + i as f64) * step).collect();
    Ticks {
        lo,
        hi,
        step,
        values,
    }
}

/// The plot area of a figure, in pixels (y grows downwards).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Area {
    /// Left edge.
    pub x0: f64,
    /// Right edge.
    pub x1: f64,
    /// Top edge.
    pub y0: f64,
    /// Bottom edge.
    pub y1: f64,
}

/// Opens an `<svg>` of `w` × `h` pixels; `label` (plain text) is its accessible name.
pub(crate) fn open(out: &mut String, w: f64, h: f64, label: &str) -> fmt::Result {
    let (w, h) = (w.ceil(), h.ceil());
    write!(
        out,
        "<svg class=\"plot\" xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 {w} {h}\" \
width=\"{w}\" height=\"{h}\" role=\"img\" aria-label=\""
    )?;
    esc_into(out, label);
    out.push_str("\">");
    Ok(())
}

/// Closes the `<svg>`.
pub(crate) fn close(out: &mut String) {
    out.push_str("</svg>");
}

/// Text anchored at `(x, y)`; `s` is user or plain text and is escaped.
pub(crate) fn text(
    out: &mut String,
    x: f64,
    y: f64,
    anchor: &str,
    class: &str,
    s: &str,
) -> fmt::Result {
    out.push_str("<text x=\"");
    px(out, x)?;
    out.push_str("\" y=\"");
    px(out, y)?;
    write!(out, "\" text-anchor=\"{anchor}\"")?;
    if !class.is_empty() {
        write!(out, " class=\"{class}\"")?;
    }
    out.push('>');
    esc_into(out, s);
    out.push_str("</text>");
    Ok(())
}

/// A straight line with a class.
pub(crate) fn line(
    out: &mut String,
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
    class: &str,
) -> fmt::Result {
    out.push_str("<line x1=\"");
    px(out, x0)?;
    out.push_str("\" y1=\"");
    px(out, y0)?;
    out.push_str("\" x2=\"");
    px(out, x1)?;
    out.push_str("\" y2=\"");
    px(out, y1)?;
    write!(out, "\" class=\"{class}\"/>")
}

/// An axis title; `markup` is trusted markup of this crate (it may hold a `<tspan>` for a
/// unit's exponent), never user text.
fn title_markup(out: &mut String, x: f64, y: f64, rotate: bool, markup: &str) -> fmt::Result {
    if rotate {
        out.push_str("<text transform=\"translate(");
        px(out, x)?;
        out.push(',');
        px(out, y)?;
        out.push_str(") rotate(-90)\"");
    } else {
        out.push_str("<text x=\"");
        px(out, x)?;
        out.push_str("\" y=\"");
        px(out, y)?;
        out.push('"');
    }
    write!(out, " text-anchor=\"middle\" class=\"at\">{markup}</text>")
}

/// The bottom axis: line, ticks, tick labels and the title `markup` below.
pub(crate) fn axis_bottom(
    out: &mut String,
    area: Area,
    sx: &Lin,
    ticks: &Ticks,
    markup: &str,
    suffix: &str,
) -> fmt::Result {
    line(out, area.x0, area.y1, area.x1, area.y1, "ax")?;
    for &v in &ticks.values {
        let x = sx.at(v);
        line(out, x, area.y1, x, area.y1 + 5.0, "ax")?;
        let label = tick_label(v, ticks.step) + suffix;
        text(out, x, area.y1 + 18.0, "middle", "", &label)?;
    }
    title_markup(
        out,
        (area.x0 + area.x1) / 2.0,
        area.y1 + 36.0,
        false,
        markup,
    )
}

/// Which side a vertical axis is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Side {
    /// Left of the plot area, with grid lines across it.
    Left,
    /// Right of the plot area, without grid lines.
    Right,
}

/// A vertical axis: line, ticks, tick labels, grid lines (left axis) and the title
/// `markup`, rotated, `title_gap` pixels from the axis.
#[allow(clippy::too_many_arguments)]
pub(crate) fn axis_vertical(
    out: &mut String,
    area: Area,
    sy: &Lin,
    ticks: &Ticks,
    side: Side,
    markup: &str,
    suffix: &str,
    title_gap: f64,
) -> fmt::Result {
    let (x, dir, anchor) = match side {
        Side::Left => (area.x0, -1.0, "end"),
        Side::Right => (area.x1, 1.0, "start"),
    };
    for &v in &ticks.values {
        let y = sy.at(v);
        if side == Side::Left {
            line(out, area.x0, y, area.x1, y, "grid")?;
        }
        line(out, x, y, x + 5.0 * dir, y, "ax")?;
        let label = tick_label(v, ticks.step) + suffix;
        text(out, x + 8.0 * dir, y + 4.0, anchor, "", &label)?;
    }
    line(out, x, area.y0, x, area.y1, "ax")?;
    title_markup(
        out,
        x + title_gap * dir,
        (area.y0 + area.y1) / 2.0,
        true,
        markup,
    )
}

/// The perceptual ramp (viridis, dark blue to yellow): nine samples of matplotlib's
/// viridis, interpolated linearly between them.
pub(crate) const RAMP: [(u8, u8, u8); 9] = [
    (0x44, 0x01, 0x54),
    (0x47, 0x2d, 0x7b),
    (0x3b, 0x52, 0x8b),
    (0x2c, 0x72, 0x8e),
    (0x21, 0x91, 0x8c),
    (0x28, 0xae, 0x80),
    (0x5e, 0xc9, 0x62),
    (0xad, 0xdc, 0x30),
    (0xfd, 0xe7, 0x25),
];

/// The ramp's colour at `f` in `[0, 1]` (clamped) as `#rrggbb`.
pub(crate) fn ramp(f: f64) -> String {
    let f = if f.is_finite() {
        f.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let pos = f * (RAMP.len() - 1) as f64;
    let i = (pos.floor() as usize).min(RAMP.len() - 2);
    let t = pos - i as f64;
    let (a, b) = (RAMP[i], RAMP[i + 1]);
    let mix = |p: u8, q: u8| (p as f64 + (q as f64 - p as f64) * t).round() as u8;
    format!(
        "#{:02x}{:02x}{:02x}",
        mix(a.0, b.0),
        mix(a.1, b.1),
        mix(a.2, b.2)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_ticks_cover_the_range_with_round_steps() {
        let t = nice_ticks(0.0, 0.87, 5);
        assert_eq!(t.step, 0.2);
        assert_eq!(t.lo, 0.0);
        assert!((t.hi - 1.0).abs() < 1e-12);
        assert_eq!(t.values.len(), 6);
        let t = nice_ticks(3.0, 3.0, 5);
        assert!(t.hi > t.lo && t.values.len() >= 2);
        let t = nice_ticks(0.0, 0.0, 5);
        assert!(t.hi > 0.0);
        let t = ticks_within(13.4012, 13.4187, 5);
        assert!(t.values.iter().all(|&v| (13.4012..=13.4187).contains(&v)));
        assert!(t.values.len() >= 3, "{t:?}");
    }

    #[test]
    fn ramp_ends_are_viridis_ends() {
        assert_eq!(ramp(0.0), "#440154");
        assert_eq!(ramp(1.0), "#fde725");
        assert_eq!(ramp(f64::NAN), "#440154");
        assert_eq!(ramp(0.5), "#21918c");
    }
}
