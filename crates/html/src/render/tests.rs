use super::*;
use crate::model::{Iso5982Fit, ParameterSet, RoutePoint, WindowPoint};

fn window(i: usize, measured: Option<f64>) -> WindowPoint {
    WindowPoint {
        t_end_s: i as f64 + 1.0,
        measured_rms_m_s2: measured,
        predicted_rms_m_s2: 0.4 + 0.01 * (i % 7) as f64,
        peak_strain: 0.02 + 0.01 * (i % 5) as f64,
    }
}

fn seg(label: &str, location: &str, tags: Vec<(String, String)>) -> SegmentRow {
    SegmentRow {
        label: label.into(),
        start_s: 1.0,
        end_s: 9.0,
        location: location.into(),
        aw_m_s2: 0.5,
        mtvv_m_s2: 0.9,
        vdv_m_s1_75: 2.5,
        crest_factor: 4.0,
        peak_strain: Some(0.03),
        dz_m_s2: Some(12.5),
        tags,
    }
}

fn rec(trial: &str) -> RecordingReview {
    RecordingReview {
        trial: trial.into(),
        chair: "c1".into(),
        duration_s: 60.0,
        metrics: vec![MetricRow {
            location: "seat".into(),
            aw_m_s2: 0.55,
            mtvv_m_s2: 1.1,
            vdv_m_s1_75: 9.5,
            crest_factor: 4.2,
            a8_m_s2: 1.2,
            peak_strain: Some(0.2),
        }],
        segments: vec![seg("ramp", "seat", vec![]), seg("ramp", "head", vec![])],
        alarms: vec![],
        windows: (0..60).map(|i| window(i, Some(0.41))).collect(),
        route: (0..50)
            .map(|i| RoutePoint {
                t_s: i as f64,
                lat_deg: 52.0 + i as f64 * 2e-5,
                lon_deg: 13.0 + (i as f64 / 5.0).sin() * 1e-4,
                aw_m_s2: 0.3 + 0.01 * i as f64,
            })
            .collect(),
    }
}

fn review(recordings: Vec<RecordingReview>) -> Review {
    Review {
        title: "Trial".into(),
        software_version: "0.1.0".into(),
        settings: vec![("window_s".into(), "1".into())],
        parameter_set: ParameterSet {
            name: "adult".into(),
            iso5982_fit: None,
        },
        strain_levels: StrainLevels::default(),
        recordings,
    }
}

/// Crude well-formedness: every element the page opens is closed as often.
fn balanced(html: &str) {
    for tag in [
        "svg", "figure", "table", "section", "tr", "text", "title", "span",
    ] {
        let open =
            html.matches(&format!("<{tag}>")).count() + html.matches(&format!("<{tag} ")).count();
        let close = html.matches(&format!("</{tag}>")).count();
        assert_eq!(open, close, "<{tag}>");
    }
}

#[test]
fn every_user_string_is_escaped() {
    let evil = "\"><script>alert(1)</script><img src=x onerror=alert(2)>&'";
    let mut r = rec(evil);
    r.chair = evil.into();
    r.metrics[0].location = evil.into();
    r.segments = vec![seg(evil, "seat", vec![(evil.into(), evil.into())])];
    r.alarms = vec![AlarmRow {
        t_s: 3.0,
        kind: evil.into(),
        level: evil.into(),
        location: evil.into(),
        value: 0.2,
        message: evil.into(),
    }];
    let mut v = review(vec![r]);
    v.title = evil.into();
    v.software_version = evil.into();
    v.settings = vec![(evil.into(), evil.into())];
    v.parameter_set.name = evil.into();
    let html = render_html(&v).unwrap();
    assert!(!html.contains("<script"), "no script element");
    assert!(!html.contains("<img"), "no img element");
    assert!(!html.contains("\"><script"), "no attribute broken out of");
    assert!(!html.contains("alert(2)>"), "no element opened");
    assert!(html.contains(
        "&lt;script&gt;alert(1)&lt;/script&gt;&lt;img src=x onerror=alert(2)&gt;&amp;&#39;"
    ));
    balanced(&html);
}

#[test]
fn the_sections_and_plots_are_there() {
    let mut v = review(vec![rec("t1"), rec("t2")]);
    v.parameter_set.iso5982_fit = Some(Iso5982Fit {
        f_min_hz: 0.5,
        f_max_hz: 20.0,
        fit_pct: 80.0,
        r_squared: 0.95,
        rms_error_pct: 7.0,
        max_abs_error: 0.1,
        within_band: Some(false),
    });
    let html = render_html(&v).unwrap();
    for needle in [
        "<!DOCTYPE html>",
        "id=\"summary\"",
        "id=\"parameters\"",
        "id=\"settings\"",
        "id=\"rec-1\"",
        "id=\"rec-2\"",
        "ISO 5982",
        "within the reference",
        "aria-label=\"a_w and VDV per segment label\"",
        "aria-label=\"histogram of per-window peak strain\"",
        "aria-label=\"measured against predicted r.m.s. per window\"",
        "aria-label=\"route coloured by a_w\"",
        "id=\"ramp1\"",
        "id=\"ramp2\"",
        "critical 0.42",
        "warning 0.10",
    ] {
        assert!(html.contains(needle), "{needle}");
    }
    // Shading: VDV 9.5 ≥ 9.1 is amber, A(8) 1.2 ≥ 1.15 red, strain 0.2 amber.
    assert!(html.contains("<td class=\"n warn\">9.50</td>"));
    assert!(html.contains("<td class=\"n crit\">1.20</td>"));
    assert!(html.contains("<td class=\"n warn\">0.200</td>"));
    assert!(!html.contains("NaN") && !html.contains("inf"));
    balanced(&html);
}

#[test]
fn plots_without_data_become_notes() {
    let mut r = rec("t1");
    r.route.clear();
    r.segments.retain(|s| s.location != "seat");
    for w in &mut r.windows {
        w.measured_rms_m_s2 = None;
    }
    let mut one_fix = rec("t2");
    one_fix.route.truncate(1);
    one_fix.windows.clear();
    let html = render_html(&review(vec![r, one_fix])).unwrap();
    assert!(html.contains("no GPS route in this recording."));
    assert!(html.contains("a single GPS fix"));
    assert!(html.contains("no window has a measured acceleration"));
    assert!(html.contains("no segments at the seat location."));
    assert!(html.contains("(b) strain distribution</b>: no windows."));
    let empty = render_html(&review(vec![])).unwrap();
    assert!(empty.contains("<td class=\"n\">0</td>"));
    balanced(&empty);
}

#[test]
fn long_alarm_and_segment_lists_are_capped_and_counted() {
    let mut r = rec("t1");
    r.alarms = (0..MAX_ALARMS_LISTED + 37)
        .map(|i| AlarmRow {
            t_s: i as f64,
            kind: "strain".into(),
            level: if i % 2 == 0 { "warning" } else { "critical" }.into(),
            location: "seat".into(),
            value: 0.2,
            message: format!("alarm number {i}"),
        })
        .collect();
    r.segments = (0..MAX_SEGMENT_ROWS + 5)
        .map(|_| seg("x", "head", vec![]))
        .collect();
    let html = render_html(&review(vec![r])).unwrap();
    assert!(html.contains("… 37 more alarms"));
    assert!(html.contains("alarm number 99<"));
    assert!(!html.contains("alarm number 100<"));
    assert!(html.contains("… 5 more segment rows"));
    let n = MAX_ALARMS_LISTED + 37;
    assert!(html.contains(&format!(
        "<th>alarms</th><td class=\"n\">{n}</td><td>68 critical, 69 warning</td>"
    )));
}

#[test]
fn bad_numbers_and_positions_are_refused_naming_the_place() {
    let mut r = rec("t9");
    r.windows[3].peak_strain = f64::NAN;
    let e = render_html(&review(vec![rec("t1"), r])).unwrap_err();
    assert!(e.is_bad_input());
    let msg = e.to_string();
    assert!(
        msg.contains("recordings[1] (trial \"t9\", chair \"c1\"), windows[3]: peak_strain = NaN"),
        "{msg}"
    );

    let mut r = rec("t1");
    r.route[7].lat_deg = 95.0;
    let msg = render_html(&review(vec![r])).unwrap_err().to_string();
    assert!(msg.contains("route, position 7: latitude 95"), "{msg}");

    let mut r = rec("t1");
    r.segments[1].end_s = 0.5;
    let msg = render_html(&review(vec![r])).unwrap_err().to_string();
    assert!(
        msg.contains("segments[1] (label \"ramp\"): end_s = 0.5 is before start_s"),
        "{msg}"
    );

    let mut v = review(vec![]);
    v.strain_levels.critical = 0.05;
    assert!(render_html(&v).unwrap_err().is_bad_input());
}
