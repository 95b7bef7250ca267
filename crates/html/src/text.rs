//! Escaping and number formatting shared by the tables and the plots.

use std::fmt::{self, Write};

/// Writes `s` with the five HTML-significant characters escaped, so user text is text in
/// element content, attribute values (quoted either way) and SVG alike.
pub(crate) fn esc_into(out: &mut String, s: &str) {
    let mut rest = s;
    while let Some(i) = rest.find(['&', '<', '>', '"', '\'']) {
        out.push_str(&rest[..i]);
        let c = rest.as_bytes()[i];
        out.push_str(match c {
            b'&' => "&amp;",
            b'<' => "&lt;",
            b'>' => "&gt;",
            b'"' => "&quot;",
            _ => "&#39;",
        });
        rest = &rest[i + 1..];
    }
    out.push_str(rest);
}

/// `s` escaped (see [`esc_into`]).
pub(crate) fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    esc_into(&mut out, s);
    out
}

/// `s` cut to at most `max_chars` characters by an `…` in the middle, keeping its start
/// and its end (labels often differ only at the end).
pub(crate) fn truncate_middle(s: &str, max_chars: usize) -> String {
    let n = s.chars().count();
    if n <= max_chars || max_chars < 3 {
        return s.to_owned();
    }
    let keep = max_chars - 1;
    let head = keep.div_ceil(2);
    let tail = keep - head;
    let mut t: String = s.chars().take(head).collect();
    t.push('…');
    t.extend(s.chars().skip(n - tail));
    t
}

/// A value with `sig` significant digits (at most 6 decimals), `—` when not finite.
/// Tables use 3 significant digits: enough for a_w, VDV and strain, short to read.
pub(crate) fn sig(x: f64, sig: usize) -> String {
    if !x.is_finite() {
        return "—".to_owned();
    }
    if x == 0.0 {
        return "0".to_owned();
    }
    let mag = x.abs().log10().floor();
    if !(-6.0..9.0).contains(&mag) {
        return format!("{:.*e}", sig.saturating_sub(1), x);
    }
    let decimals = (sig as f64 - 1.0 - mag).clamp(0.0, 6.0) as usize;
    format!("{x:.decimals$}")
}

/// A value with 3 significant digits, `—` for `None`.
pub(crate) fn opt3(x: Option<f64>) -> String {
    x.map_or_else(|| "—".to_owned(), |v| sig(v, 3))
}

/// A time in seconds with one decimal.
pub(crate) fn secs(t_s: f64) -> String {
    format!("{t_s:.1}")
}

/// A duration as `h:mm:ss` (or `m:ss` below an hour).
pub(crate) fn hms(duration_s: f64) -> String {
    let total = duration_s.max(0.0).round() as u64;
    let (h, m, s) = (total / 3600, total / 60 % 60, total % 60);
    if h > 0 {
        format!("{h}:{m:02}:{s:02}")
    } else {
        format!("{m}:{s:02}")
    }
}

/// Writes a pixel coordinate with one decimal, without a trailing `.0`.
pub(crate) fn px(out: &mut String, v: f64) -> fmt::Result {
    let r = (v * 10.0).round() / 10.0;
    if r == r.trunc() {
        write!(out, "{}", r as i64)
    } else {
        write!(out, "{r:.1}")
    }
}

/// A tick label: as many decimals as the tick step needs.
pub(crate) fn tick_label(v: f64, step: f64) -> String {
    let decimals = if step > 0.0 && step.is_finite() {
        (-(step.log10().floor())).clamp(0.0, 8.0) as usize
    } else {
        0
    };
    let s = format!("{v:.decimals$}");
    // "-0" and "-0.00" read as zero.
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_owned()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_every_significant_character() {
        assert_eq!(
            esc(r#"<a href="x">'&'</a>"#),
            "&lt;a href=&quot;x&quot;&gt;&#39;&amp;&#39;&lt;/a&gt;"
        );
        assert_eq!(esc("plain µ ü"), "plain µ ü");
        assert_eq!(esc("</script>"), "&lt;/script&gt;");
    }

    #[test]
    fn numbers_are_short() {
        assert_eq!(sig(0.523_456, 3), "0.523");
        assert_eq!(sig(12.345, 3), "12.3");
        assert_eq!(sig(1234.6, 3), "1235");
        assert_eq!(sig(0.000_012_34, 3), "0.000012");
        assert_eq!(sig(f64::NAN, 3), "—");
        assert_eq!(sig(0.0, 3), "0");
        assert_eq!(hms(3725.0), "1:02:05");
        assert_eq!(hms(65.0), "1:05");
        assert_eq!(tick_label(0.25, 0.05), "0.25");
        assert_eq!(tick_label(-0.0, 0.1), "0.0");
        assert_eq!(tick_label(2.0, 1.0), "2");
        let mut s = String::new();
        px(&mut s, 3.04).unwrap();
        s.push(' ');
        px(&mut s, 3.06).unwrap();
        assert_eq!(s, "3 3.1");
        assert_eq!(truncate_middle("label number 12", 8), "labe… 12");
        assert_eq!(truncate_middle("short", 8), "short");
    }
}
