//! The page: checks, then writes the document section by section (see the crate docs).

use std::fmt::{self, Write};

use crate::model::{AlarmRow, MetricRow, RecordingReview, Review, SegmentRow, StrainLevels};
use crate::plots::{self, LabelBar, MAX_BAR_LABELS};
use crate::text::{esc_into, hms, opt3, secs, sig};
use crate::{HtmlError, check_finite, check_position, check_span};

/// Most alarms listed per recording; the rest are counted in a "… N more" line (the
/// counts by kind and level cover them all).
pub const MAX_ALARMS_LISTED: usize = 100;
/// Most segment rows listed per recording; the rest are counted in a "… N more" line.
pub const MAX_SEGMENT_ROWS: usize = 1000;

/// EU 2002/44/EC Art. 3: daily exposure action and limit values.
const VDV_ACTION_M_S1_75: f64 = 9.1;
const VDV_LIMIT_M_S1_75: f64 = 21.0;
const A8_ACTION_M_S2: f64 = 0.5;
const A8_LIMIT_M_S2: f64 = 1.15;

const CSS: &str = r#"
:root{color-scheme:light}
body{font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,"DejaVu Sans",Arial,sans-serif;color:#1d1d1f;background:#fff;margin:0 auto;max-width:1200px;padding:16px 28px 40px}
h1{font-size:26px;margin:8px 0 2px}
h2{font-size:20px;border-bottom:2px solid #444;padding-bottom:2px;margin:36px 0 10px}
h3{font-size:16px;margin:22px 0 6px}
p{margin:4px 0 8px}
.meta,.note,figcaption{color:#4a4a4a}
.note{font-style:italic}
nav ol{columns:3;margin:4px 0;padding-left:22px}
a{color:#1f5fa8}
table{border-collapse:collapse;font-variant-numeric:tabular-nums;margin:4px 0 12px}
th,td{border:1px solid #c8c8c8;padding:2px 8px;text-align:left;vertical-align:top}
th{background:#eef1f5;font-weight:600}
td.n,th.n{text-align:right;white-space:nowrap}
tbody tr:nth-child(even) td{background:#f8f8f8}
tbody tr td.warn,tbody tr.warn td{background:#fff0c2}
tbody tr td.crit,tbody tr.crit td{background:#f9d2cd}
.tag{display:inline-block;border:1px solid #bbb;border-radius:3px;padding:0 4px;margin:1px 3px 1px 0;font-size:12px;background:#f4f4f4}
.plots{display:flex;flex-wrap:wrap;gap:12px 36px;align-items:flex-start}
figure{margin:6px 0 14px}
figure.missing{min-width:300px;max-width:420px;border:1px dashed #aaa;padding:8px 12px}
figcaption{font-size:12px;max-width:860px;margin-top:2px}
svg.plot{display:block;max-width:100%;height:auto;overflow:visible}
svg.plot text{font-size:12px;fill:#222}
svg.plot .at{font-size:13px;fill:#111}
svg.plot .ax{stroke:#333;stroke-width:1}
svg.plot .grid{stroke:#e2e2e2;stroke-width:1}
svg.plot .b-aw{fill:#3a6ea5}
svg.plot .b-vdv{fill:#e08a1e}
svg.plot .h-ok{fill:#8fa9c8}
svg.plot .h-warn{fill:#e9b949}
svg.plot .h-crit{fill:#c8372d}
svg.plot line.l-warn{stroke:#b8860b;stroke-width:1.5;stroke-dasharray:5 3}
svg.plot line.l-crit{stroke:#b3261e;stroke-width:1.5;stroke-dasharray:5 3}
svg.plot text.l-warn{fill:#8a6400}
svg.plot text.l-crit{fill:#b3261e}
svg.plot .diag{stroke:#888;stroke-width:1;stroke-dasharray:4 3}
svg.plot .pts{stroke:#2f5d8f;stroke-width:3.2;stroke-linecap:round;fill:none;stroke-opacity:.55}
svg.plot .map{fill:#f5f5f2;stroke:#ccc}
svg.plot .casing{fill:none;stroke:#555;stroke-width:5;stroke-linejoin:round;stroke-linecap:round}
svg.plot .route{fill:none;stroke-width:3;stroke-linejoin:round;stroke-linecap:round}
svg.plot .mk{fill:#fff;stroke:#111;stroke-width:2}
svg.plot .mkmax{fill:none;stroke:#c8372d;stroke-width:2.5}
svg.plot .sbar{fill:none;stroke:#111;stroke-width:1.5}
svg.plot .lg{stroke:#555;stroke-width:.5}
footer{margin-top:40px;color:#666;font-size:12px;border-top:1px solid #ccc;padding-top:6px}
@media print{
body{max-width:none;padding:0;font-size:11px}
nav{display:none}
section.recording{break-before:page}
figure,tr,.summary{break-inside:avoid}
h2,h3{break-after:avoid}
thead{display:table-header-group}
*{-webkit-print-color-adjust:exact;print-color-adjust:exact}
a{color:inherit;text-decoration:none}
}
"#;

fn rec_place(i: usize, r: &RecordingReview) -> String {
    format!("recordings[{i}] (trial {:?}, chair {:?})", r.trial, r.chair)
}

fn check_levels(l: StrainLevels) -> Result<(), HtmlError> {
    let place = || "strain_levels".to_owned();
    check_finite(place, "warning", l.warning)?;
    check_finite(place, "critical", l.critical)?;
    if l.warning <= 0.0 {
        return Err(HtmlError::BadValue {
            place: place(),
            field: "warning",
            value: l.warning,
            reason: "is not above 0",
        });
    }
    if l.critical < l.warning {
        return Err(HtmlError::BadValue {
            place: place(),
            field: "critical",
            value: l.critical,
            reason: "is below the warning level",
        });
    }
    Ok(())
}

/// Every number finite, segments in order, positions on the globe.
fn check(review: &Review) -> Result<(), HtmlError> {
    check_levels(review.strain_levels)?;
    if let Some(fit) = &review.parameter_set.iso5982_fit {
        let place = || "parameter_set.iso5982_fit".to_owned();
        for (field, v) in [
            ("f_min_hz", fit.f_min_hz),
            ("f_max_hz", fit.f_max_hz),
            ("fit_pct", fit.fit_pct),
            ("r_squared", fit.r_squared),
            ("rms_error_pct", fit.rms_error_pct),
            ("max_abs_error", fit.max_abs_error),
        ] {
            check_finite(place, field, v)?;
        }
    }
    for (i, r) in review.recordings.iter().enumerate() {
        let at = |table: &str, row: usize| format!("{}, {table}[{row}]", rec_place(i, r));
        check_finite(|| rec_place(i, r), "duration_s", r.duration_s)?;
        for (j, m) in r.metrics.iter().enumerate() {
            let place = || format!("{} (location {:?})", at("metrics", j), m.location);
            for (field, v) in [
                ("aw_m_s2", m.aw_m_s2),
                ("mtvv_m_s2", m.mtvv_m_s2),
                ("vdv_m_s1_75", m.vdv_m_s1_75),
                ("crest_factor", m.crest_factor),
                ("a8_m_s2", m.a8_m_s2),
                ("peak_strain", m.peak_strain.unwrap_or(0.0)),
            ] {
                check_finite(place, field, v)?;
            }
        }
        for (j, s) in r.segments.iter().enumerate() {
            let place = || format!("{} (label {:?})", at("segments", j), s.label);
            for (field, v) in [
                ("start_s", s.start_s),
                ("end_s", s.end_s),
                ("aw_m_s2", s.aw_m_s2),
                ("mtvv_m_s2", s.mtvv_m_s2),
                ("vdv_m_s1_75", s.vdv_m_s1_75),
                ("crest_factor", s.crest_factor),
                ("peak_strain", s.peak_strain.unwrap_or(0.0)),
                ("dz_m_s2", s.dz_m_s2.unwrap_or(0.0)),
            ] {
                check_finite(place, field, v)?;
            }
            check_span(place, s.start_s, s.end_s)?;
        }
        for (j, a) in r.alarms.iter().enumerate() {
            let place = || at("alarms", j);
            check_finite(place, "t_s", a.t_s)?;
        }
        for (j, w) in r.windows.iter().enumerate() {
            let place = || at("windows", j);
            check_finite(place, "t_end_s", w.t_end_s)?;
            check_finite(
                place,
                "measured_rms_m_s2",
                w.measured_rms_m_s2.unwrap_or(0.0),
            )?;
            check_finite(place, "predicted_rms_m_s2", w.predicted_rms_m_s2)?;
            check_finite(place, "peak_strain", w.peak_strain)?;
        }
        for (j, p) in r.route.iter().enumerate() {
            check_position(
                || format!("{}, route", rec_place(i, r)),
                j,
                p.lat_deg,
                p.lon_deg,
            )?;
            let place = || at("route", j);
            check_finite(place, "t_s", p.t_s)?;
            check_finite(place, "aw_m_s2", p.aw_m_s2)?;
        }
    }
    Ok(())
}

/// Renders `review` as one self-contained HTML5 page (see the crate docs for what it
/// shows). Refuses, as bad input and before writing anything, the values listed under
/// "Bad input" in the crate docs.
pub fn render_html(review: &Review) -> Result<String, HtmlError> {
    check(review)?;
    let mut out = String::with_capacity(64 * 1024 + review.recordings.len() * 160 * 1024);
    document(&mut out, review)?;
    Ok(out)
}

/// The shading class of a value against two levels (`""`, `"warn"`, `"crit"`).
fn flag(v: f64, warn: f64, crit: f64) -> &'static str {
    if v >= crit {
        "crit"
    } else if v >= warn {
        "warn"
    } else {
        ""
    }
}

/// A numeric cell, shaded by `class` when not empty.
fn num(out: &mut String, text: &str, class: &str) {
    if class.is_empty() {
        out.push_str("<td class=\"n\">");
    } else {
        out.push_str("<td class=\"n ");
        out.push_str(class);
        out.push_str("\">");
    }
    out.push_str(text);
    out.push_str("</td>");
}

/// A text cell (escaped).
fn cell(out: &mut String, text: &str) {
    out.push_str("<td>");
    esc_into(out, text);
    out.push_str("</td>");
}

const VDV_UNIT: &str = "m/s<sup>1.75</sup>";

/// The largest value of a metric over the review, and where it is.
struct Worst {
    value: f64,
    where_: String,
}

fn worst(review: &Review, value: impl Fn(&RecordingReview) -> Vec<(f64, String)>) -> Option<Worst> {
    let mut best: Option<Worst> = None;
    for r in &review.recordings {
        for (v, loc) in value(r) {
            if best.as_ref().is_none_or(|b| v > b.value) {
                best = Some(Worst {
                    value: v,
                    where_: format!("{} / {} at {loc}", r.trial, r.chair),
                });
            }
        }
    }
    best
}

fn metric_values(r: &RecordingReview, f: impl Fn(&MetricRow) -> Option<f64>) -> Vec<(f64, String)> {
    r.metrics
        .iter()
        .filter_map(|m| f(m).map(|v| (v, m.location.clone())))
        .collect()
}

fn document(out: &mut String, review: &Review) -> fmt::Result {
    out.push_str("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">");
    out.push_str("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">");
    out.push_str("<meta name=\"generator\" content=\"wheelvib-html\"><title>");
    esc_into(out, &review.title);
    out.push_str("</title><style>");
    out.push_str(CSS);
    out.push_str("</style></head><body>\n<header><h1>");
    esc_into(out, &review.title);
    out.push_str("</h1><p class=\"meta\">wheelvib ");
    esc_into(out, &review.software_version);
    out.push_str(" · parameter set ");
    esc_into(out, &review.parameter_set.name);
    out.push_str(" · ISO 2631-1 whole-body vibration review</p></header>\n");

    // Contents.
    out.push_str("<nav><ol><li><a href=\"#summary\">Summary</a></li><li><a href=\"#parameters\">Parameter set</a></li>");
    for (i, r) in review.recordings.iter().enumerate() {
        write!(out, "<li><a href=\"#rec-{}\">", i + 1)?;
        esc_into(out, &r.trial);
        out.push_str(" / ");
        esc_into(out, &r.chair);
        out.push_str("</a></li>");
    }
    out.push_str("<li><a href=\"#settings\">Settings</a></li></ol></nav>\n");

    summary(out, review)?;
    parameters(out, review);
    for (i, r) in review.recordings.iter().enumerate() {
        recording(out, review, i, r)?;
    }

    out.push_str("<section id=\"settings\"><h2>Settings</h2>");
    if review.settings.is_empty() {
        out.push_str("<p class=\"note\">No settings were given.</p>");
    } else {
        out.push_str("<table><thead><tr><th>key</th><th>value</th></tr></thead><tbody>");
        for (k, v) in &review.settings {
            out.push_str("<tr>");
            cell(out, k);
            cell(out, v);
            out.push_str("</tr>");
        }
        out.push_str("</tbody></table>");
    }
    out.push_str("</section>\n<footer>Written by wheelvib ");
    esc_into(out, &review.software_version);
    out.push_str(" (wheelvib-html). Self-contained: no scripts, no external resources.</footer>\n</body></html>\n");
    Ok(())
}

fn summary(out: &mut String, review: &Review) -> fmt::Result {
    let recs = &review.recordings;
    let total_s: f64 = recs.iter().map(|r| r.duration_s).sum();
    let segments: usize = recs.iter().map(|r| r.segments.len()).sum();
    let mut levels: Vec<(String, usize)> = Vec::new();
    for a in recs.iter().flat_map(|r| &r.alarms) {
        match levels.iter_mut().find(|(l, _)| *l == a.level) {
            Some((_, n)) => *n += 1,
            None => levels.push((a.level.clone(), 1)),
        }
    }
    levels.sort();
    let alarms: usize = levels.iter().map(|(_, n)| n).sum();
    out.push_str("<section id=\"summary\" class=\"summary\"><h2>Summary</h2><table><tbody>");
    write!(
        out,
        "<tr><th>recordings</th><td class=\"n\">{}</td><td></td></tr>",
        recs.len()
    )?;
    write!(
        out,
        "<tr><th>total duration</th><td class=\"n\">{}</td><td>{} s</td></tr>",
        hms(total_s),
        sig(total_s, 4)
    )?;
    write!(
        out,
        "<tr><th>segments</th><td class=\"n\">{segments}</td><td>rows over all locations</td></tr>"
    )?;
    write!(out, "<tr><th>alarms</th><td class=\"n\">{alarms}</td><td>")?;
    for (i, (l, n)) in levels.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        write!(out, "{n} ")?;
        esc_into(out, l);
    }
    out.push_str("</td></tr>");
    let strain = review.strain_levels;
    // (name, unit, worst, (amber level, red level)).
    type Row<'a> = (&'a str, &'a str, Option<Worst>, (f64, f64));
    let rows: [Row; 4] = [
        (
            "worst a<sub>w</sub>",
            "m/s²",
            worst(review, |r| metric_values(r, |m| Some(m.aw_m_s2))),
            (f64::INFINITY, f64::INFINITY),
        ),
        (
            "worst VDV",
            VDV_UNIT,
            worst(review, |r| metric_values(r, |m| Some(m.vdv_m_s1_75))),
            (VDV_ACTION_M_S1_75, VDV_LIMIT_M_S1_75),
        ),
        (
            "worst A(8)",
            "m/s²",
            worst(review, |r| metric_values(r, |m| Some(m.a8_m_s2))),
            (A8_ACTION_M_S2, A8_LIMIT_M_S2),
        ),
        (
            "worst peak strain",
            "(–)",
            worst(review, |r| {
                let mut v = metric_values(r, |m| m.peak_strain);
                if let Some(w) = r.windows.iter().map(|w| w.peak_strain).reduce(f64::max) {
                    v.push((w, "a window".to_owned()));
                }
                v
            }),
            (strain.warning, strain.critical),
        ),
    ];
    for (name, unit, w, (warn, crit)) in rows {
        write!(out, "<tr><th>{name}</th>")?;
        match w {
            Some(w) => {
                num(out, &sig(w.value, 3), flag(w.value, warn, crit));
                write!(out, "<td>{unit}, ")?;
                esc_into(out, &w.where_);
                out.push_str("</td>");
            }
            None => out.push_str("<td class=\"n\">—</td><td>no metrics</td>"),
        }
        out.push_str("</tr>");
    }
    out.push_str("</tbody></table>");
    write!(
        out,
        "<p class=\"note\">Shaded amber / red: VDV ≥ {VDV_ACTION_M_S1_75} / {VDV_LIMIT_M_S1_75} {VDV_UNIT} and A(8) ≥ {A8_ACTION_M_S2} / {A8_LIMIT_M_S2} m/s² (EU 2002/44/EC action / limit values), strain ≥ {} / {} (warning / critical).</p></section>",
        sig(strain.warning, 3),
        sig(strain.critical, 3)
    )?;
    out.push('\n');
    Ok(())
}

fn parameters(out: &mut String, review: &Review) {
    let p = &review.parameter_set;
    out.push_str("<section id=\"parameters\"><h2>Parameter set</h2><p>Name: <b>");
    esc_into(out, &p.name);
    out.push_str("</b></p>");
    match &p.iso5982_fit {
        None => out.push_str(
            "<p class=\"note\">Fit to ISO 5982: not known (the parameter set was not validated against the reference).</p>",
        ),
        Some(f) => {
            out.push_str("<h3>Fit to ISO 5982:2001 Annex C (seat-to-head transmissibility)</h3><table><tbody>");
            let rows = [
                (
                    "band compared",
                    format!("{}–{} Hz", sig(f.f_min_hz, 3), sig(f.f_max_hz, 3)),
                ),
                ("fit", format!("{} %", sig(f.fit_pct, 3))),
                ("R²", sig(f.r_squared, 3)),
                ("r.m.s. error", format!("{} %", sig(f.rms_error_pct, 3))),
                ("largest absolute error", sig(f.max_abs_error, 3)),
            ];
            let band = f.within_band.map(|w| {
                (
                    "within the reference's band",
                    if w { "yes" } else { "no" }.to_owned(),
                )
            });
            for (k, v) in rows.into_iter().chain(band) {
                out.push_str("<tr><th>");
                out.push_str(k);
                out.push_str("</th>");
                let class = if k.starts_with("within") && f.within_band == Some(false) {
                    "warn"
                } else {
                    ""
                };
                num(out, &v, class);
                out.push_str("</tr>");
            }
            out.push_str("</tbody></table>");
        }
    }
    out.push_str("</section>\n");
}

fn recording(out: &mut String, review: &Review, i: usize, r: &RecordingReview) -> fmt::Result {
    let levels = review.strain_levels;
    write!(
        out,
        "<section class=\"recording\" id=\"rec-{}\"><h2>Recording {}: trial ",
        i + 1,
        i + 1
    )?;
    esc_into(out, &r.trial);
    out.push_str(", chair ");
    esc_into(out, &r.chair);
    write!(
        out,
        "</h2><p>Duration {} ({} s) · {} windows · {} segment rows · {} alarms · {} GPS fixes</p>",
        hms(r.duration_s),
        sig(r.duration_s, 4),
        r.windows.len(),
        r.segments.len(),
        r.alarms.len(),
        r.route.len()
    )?;

    // Metrics.
    out.push_str("<h3>Metrics</h3>");
    if r.metrics.is_empty() {
        out.push_str("<p class=\"note\">No exposure rows.</p>");
    } else {
        write!(
            out,
            "<table><thead><tr><th>location</th><th class=\"n\">a<sub>w</sub> (m/s²)</th><th class=\"n\">MTVV (m/s²)</th><th class=\"n\">VDV ({VDV_UNIT})</th><th class=\"n\">crest factor</th><th class=\"n\">A(8) (m/s²)</th><th class=\"n\">peak strain</th></tr></thead><tbody>"
        )?;
        for m in &r.metrics {
            out.push_str("<tr>");
            cell(out, &m.location);
            num(out, &sig(m.aw_m_s2, 3), "");
            num(out, &sig(m.mtvv_m_s2, 3), "");
            num(
                out,
                &sig(m.vdv_m_s1_75, 3),
                flag(m.vdv_m_s1_75, VDV_ACTION_M_S1_75, VDV_LIMIT_M_S1_75),
            );
            num(out, &sig(m.crest_factor, 3), "");
            num(
                out,
                &sig(m.a8_m_s2, 3),
                flag(m.a8_m_s2, A8_ACTION_M_S2, A8_LIMIT_M_S2),
            );
            num(
                out,
                &opt3(m.peak_strain),
                m.peak_strain
                    .map_or("", |s| flag(s, levels.warning, levels.critical)),
            );
            out.push_str("</tr>");
        }
        out.push_str("</tbody></table>");
    }

    // Plots.
    out.push_str("<h3>Plots</h3><div class=\"plots\">");
    let bars = plots::label_bars(&r.segments);
    if bars.is_empty() {
        plots::missing(
            out,
            "(a) a_w and VDV per segment label",
            "no segments at the seat location.",
        );
    } else {
        let mut svg = String::new();
        plots::label_bar_chart(&mut svg, &bars)?;
        let mut cap = String::from(
            "(a) a<sub>w</sub> and VDV per segment label, seat segments combined by energy: a<sub>w</sub> = √(Σ a<sub>w</sub>² T / Σ T), VDV = (Σ VDV⁴)<sup>¼</sup>.",
        );
        if bars.len() > MAX_BAR_LABELS {
            write!(
                cap,
                " The first {MAX_BAR_LABELS} labels of {} are drawn; the table below lists all.",
                bars.len()
            )?;
        }
        plots::figure(out, &svg, &cap)?;
    }
    if r.windows.is_empty() {
        plots::missing(out, "(b) strain distribution", "no windows.");
    } else {
        let mut svg = String::new();
        let s = plots::strain_histogram(&mut svg, &r.windows, levels)?;
        let cap = format!(
            "(b) Per-window peak strain of {} windows (largest {}): {} at or above the warning level {}, {} at or above the critical level {}.",
            s.n,
            sig(s.max, 3),
            s.at_warning,
            sig(levels.warning, 3),
            s.at_critical,
            sig(levels.critical, 3)
        );
        let cap = if s.critical_on_axis {
            cap
        } else {
            cap + " The critical level is beyond the axis: no window reaches the warning level."
        };
        plots::figure(out, &svg, &cap)?;
    }
    let mut svg = String::new();
    match plots::rms_scatter(&mut svg, &r.windows)? {
        None => plots::missing(
            out,
            "(c) measured against predicted r.m.s.",
            "no window has a measured acceleration (the recording drives the model from a road profile or has no measured seat channel).",
        ),
        Some(s) => {
            let cap = format!(
                "(c) Seat r.m.s. per window, measured against predicted, {} windows ({} points drawn, one per 2 px cell); energy ratio √(Σ measured² / Σ predicted²) = {}.",
                s.n,
                s.drawn,
                sig(s.energy_ratio, 3)
            );
            plots::figure(out, &svg, &cap)?;
        }
    }
    let mut svg = String::new();
    match plots::route_map(&mut svg, &r.route, i + 1)? {
        None => plots::missing(
            out,
            "(d) route",
            if r.route.is_empty() {
                "no GPS route in this recording."
            } else {
                "a single GPS fix: no route to draw."
            },
        ),
        Some(s) => {
            let cap = format!(
                "(d) Route, {} GPS fixes over {} m, coloured by the seat's a<sub>w</sub> (largest over each drawn piece; {} pieces at {} px tolerance). ○ start, □ end, red ring: largest a<sub>w</sub>. Equirectangular, scaled by cos(mean latitude).",
                s.n,
                sig(s.length_m, 3),
                s.pieces,
                sig(s.tolerance_px, 2)
            );
            plots::figure(out, &svg, &cap)?;
        }
    }
    out.push_str("</div>");

    if !bars.is_empty() {
        label_table(out, &bars)?;
    }
    segment_table(out, &r.segments, levels)?;
    alarm_list(out, &r.alarms)?;
    out.push_str("</section>\n");
    Ok(())
}

fn label_table(out: &mut String, bars: &[LabelBar]) -> fmt::Result {
    write!(
        out,
        "<h3>Per label (seat)</h3><table><thead><tr><th>label</th><th class=\"n\">segments</th><th class=\"n\">duration (s)</th><th class=\"n\">a<sub>w</sub> (m/s²)</th><th class=\"n\">VDV ({VDV_UNIT})</th></tr></thead><tbody>"
    )?;
    for b in bars {
        out.push_str("<tr>");
        cell(out, &b.label);
        num(out, &b.count.to_string(), "");
        num(out, &secs(b.duration_s), "");
        num(out, &sig(b.aw_m_s2, 3), "");
        num(
            out,
            &sig(b.vdv_m_s1_75, 3),
            flag(b.vdv_m_s1_75, VDV_ACTION_M_S1_75, VDV_LIMIT_M_S1_75),
        );
        out.push_str("</tr>");
    }
    out.push_str("</tbody></table>");
    Ok(())
}

fn segment_table(out: &mut String, segments: &[SegmentRow], levels: StrainLevels) -> fmt::Result {
    out.push_str("<h3>Segments</h3>");
    if segments.is_empty() {
        out.push_str("<p class=\"note\">No segments.</p>");
        return Ok(());
    }
    write!(
        out,
        "<table><thead><tr><th>label</th><th class=\"n\">start (s)</th><th class=\"n\">end (s)</th><th>location</th><th class=\"n\">a<sub>w</sub> (m/s²)</th><th class=\"n\">MTVV (m/s²)</th><th class=\"n\">VDV ({VDV_UNIT})</th><th class=\"n\">crest factor</th><th class=\"n\">peak strain</th><th class=\"n\" title=\"ISO 2631-5 acceleration dose\">D<sub>z</sub> (m/s²)</th><th>tags</th></tr></thead><tbody>"
    )?;
    for s in segments.iter().take(MAX_SEGMENT_ROWS) {
        out.push_str("<tr>");
        cell(out, &s.label);
        num(out, &secs(s.start_s), "");
        num(out, &secs(s.end_s), "");
        cell(out, &s.location);
        num(out, &sig(s.aw_m_s2, 3), "");
        num(out, &sig(s.mtvv_m_s2, 3), "");
        num(
            out,
            &sig(s.vdv_m_s1_75, 3),
            flag(s.vdv_m_s1_75, VDV_ACTION_M_S1_75, VDV_LIMIT_M_S1_75),
        );
        num(out, &sig(s.crest_factor, 3), "");
        num(
            out,
            &opt3(s.peak_strain),
            s.peak_strain
                .map_or("", |v| flag(v, levels.warning, levels.critical)),
        );
        num(out, &opt3(s.dz_m_s2), "");
        out.push_str("<td>");
        for (k, v) in &s.tags {
            out.push_str("<span class=\"tag\">");
            esc_into(out, k);
            out.push('=');
            esc_into(out, v);
            out.push_str("</span>");
        }
        out.push_str("</td></tr>");
    }
    if segments.len() > MAX_SEGMENT_ROWS {
        write!(
            out,
            "<tr><td colspan=\"10\" class=\"note\">… {} more segment rows (not listed)</td></tr>",
            segments.len() - MAX_SEGMENT_ROWS
        )?;
    }
    out.push_str("</tbody></table>");
    Ok(())
}

fn level_class(level: &str) -> &'static str {
    match level.to_ascii_lowercase().as_str() {
        "critical" | "error" => "crit",
        "warning" | "warn" => "warn",
        _ => "",
    }
}

fn alarm_list(out: &mut String, alarms: &[AlarmRow]) -> fmt::Result {
    out.push_str("<h3>Alarms</h3>");
    if alarms.is_empty() {
        out.push_str("<p class=\"note\">No alarms.</p>");
        return Ok(());
    }
    let mut counts: Vec<((&str, &str), usize)> = Vec::new();
    for a in alarms {
        let key = (a.kind.as_str(), a.level.as_str());
        match counts.iter_mut().find(|(k, _)| *k == key) {
            Some((_, n)) => *n += 1,
            None => counts.push((key, 1)),
        }
    }
    counts.sort();
    out.push_str("<table><thead><tr><th>kind</th><th>level</th><th class=\"n\">count</th></tr></thead><tbody>");
    for ((kind, level), n) in &counts {
        write!(out, "<tr class=\"{}\">", level_class(level))?;
        cell(out, kind);
        cell(out, level);
        num(out, &n.to_string(), "");
        out.push_str("</tr>");
    }
    out.push_str("</tbody></table>");
    out.push_str("<table><thead><tr><th class=\"n\">t (s)</th><th>kind</th><th>level</th><th>location</th><th class=\"n\">value</th><th>message</th></tr></thead><tbody>");
    for a in alarms.iter().take(MAX_ALARMS_LISTED) {
        write!(out, "<tr class=\"{}\">", level_class(&a.level))?;
        num(out, &secs(a.t_s), "");
        cell(out, &a.kind);
        cell(out, &a.level);
        cell(out, &a.location);
        if a.value.is_finite() {
            num(out, &sig(a.value, 3), "");
        } else {
            num(out, "—", "");
        }
        cell(out, &a.message);
        out.push_str("</tr>");
    }
    if alarms.len() > MAX_ALARMS_LISTED {
        write!(
            out,
            "<tr><td colspan=\"6\" class=\"note\">… {} more alarms (not listed; counted above)</td></tr>",
            alarms.len() - MAX_ALARMS_LISTED
        )?;
    }
    out.push_str("</tbody></table>");
    Ok(())
}

#[cfg(test)]
mod tests;
