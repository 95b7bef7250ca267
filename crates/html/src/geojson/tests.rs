use serde_json::Value;

use super::*;
use crate::model::{RoutePoint, WindowPoint};

fn segment(label: &str, positions: Vec<(f64, f64)>) -> RouteSegment {
    RouteSegment {
        label: label.into(),
        trial: "t1".into(),
        chair: "c1".into(),
        location: "seat".into(),
        start_s: 10.0,
        end_s: 20.0,
        aw_m_s2: 0.61,
        vdv_m_s1_75: 3.2,
        peak_strain: Some(0.05),
        tags: vec![("surface".into(), "gravel".into())],
        lat_lon_deg: positions,
    }
}

fn line(n: usize, lat0: f64, lon0: f64) -> Vec<(f64, f64)> {
    (0..n)
        .map(|i| {
            let t = i as f64;
            (
                lat0 + 1e-5 * t + 3.3e-9,
                lon0 - 2e-5 * t.sin() + 1.23456789e-8,
            )
        })
        .collect()
}

fn parse(s: &str) -> Value {
    serde_json::from_str(s).unwrap()
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// The RFC 7946 rules a consumer relies on, checked on the parsed document against the
/// input segments.
fn check_rfc7946(doc: &Value, input: &[RouteSegment]) {
    let obj = doc.as_object().unwrap();
    assert_eq!(obj["type"], "FeatureCollection");
    assert!(!obj.contains_key("crs"), "RFC 7946 §4: no crs member");
    let features = obj["features"].as_array().unwrap();
    assert_eq!(features.len(), input.len(), "one feature per segment");
    let (mut w, mut s, mut e, mut n) = (180.0f64, 90.0f64, -180.0f64, -90.0f64);
    for (f, seg) in features.iter().zip(input) {
        let f = f.as_object().unwrap();
        assert_eq!(f["type"], "Feature");
        assert!(f.contains_key("properties") && f["properties"].is_object());
        let positions: Vec<Vec<f64>> = match seg.lat_lon_deg.len() {
            0 => {
                assert!(f["geometry"].is_null(), "unlocated feature");
                assert!(!f.contains_key("bbox"));
                continue;
            }
            1 => {
                assert_eq!(f["geometry"]["type"], "Point");
                vec![numbers(&f["geometry"]["coordinates"])]
            }
            _ => {
                assert_eq!(f["geometry"]["type"], "LineString");
                let c = f["geometry"]["coordinates"].as_array().unwrap();
                assert!(c.len() >= 2, "RFC 7946 §3.1.4: two or more positions");
                c.iter().map(numbers).collect()
            }
        };
        assert_eq!(positions.len(), seg.lat_lon_deg.len());
        for (p, &(lat, lon)) in positions.iter().zip(&seg.lat_lon_deg) {
            assert_eq!(p.len(), 2, "no altitude");
            // Longitude first, then latitude, rounded to 7 decimals.
            assert!((p[0] - lon).abs() <= 0.5e-7 + 1e-12, "{p:?} vs lon {lon}");
            assert!((p[1] - lat).abs() <= 0.5e-7 + 1e-12, "{p:?} vs lat {lat}");
            assert!((-180.0..=180.0).contains(&p[0]) && (-90.0..=90.0).contains(&p[1]));
            let scaled = p[0] * 1e7;
            assert!(
                (scaled - scaled.round()).abs() < 1e-3,
                "7 decimals: {}",
                p[0]
            );
        }
        let b = numbers(&f["bbox"]);
        assert_eq!(b.len(), 4);
        assert!(b[0] <= b[2] && b[1] <= b[3], "[west, south, east, north]");
        for p in &positions {
            assert!(b[0] <= p[0] && p[0] <= b[2] && b[1] <= p[1] && p[1] <= b[3]);
        }
        // Within the input's own bounds (up to the rounding).
        let lats = seg.lat_lon_deg.iter().map(|p| p.0);
        let lons = seg.lat_lon_deg.iter().map(|p| p.1);
        let (lat_min, lat_max) = (
            lats.clone().fold(90.0, f64::min),
            lats.fold(-90.0, f64::max),
        );
        let (lon_min, lon_max) = (
            lons.clone().fold(180.0, f64::min),
            lons.fold(-180.0, f64::max),
        );
        let tol = 0.5e-7 + 1e-12;
        assert!(b[0] >= lon_min - tol && b[2] <= lon_max + tol);
        assert!(b[1] >= lat_min - tol && b[3] <= lat_max + tol);
        w = w.min(b[0]);
        s = s.min(b[1]);
        e = e.max(b[2]);
        n = n.max(b[3]);
    }
    if let Some(b) = obj.get("bbox") {
        assert_eq!(numbers(b), vec![w, s, e, n]);
    }
}

#[test]
fn a_feature_collection_of_line_strings_longitude_first() {
    let input = vec![
        segment("kerb ramp", line(25, 52.52, 13.405)),
        segment("gravel", line(3, -33.8688, 151.2093)),
        segment("lift", line(2, 64.1466, -21.9426)),
    ];
    let text = segments_geojson(&input).unwrap();
    let doc = parse(&text);
    check_rfc7946(&doc, &input);
    // Longitude first: the Sydney segment's first number is ~151, not ~-33.
    let first = &doc["features"][1]["geometry"]["coordinates"][0];
    assert!((first[0].as_f64().unwrap() - 151.2093).abs() < 1e-3);
    assert!(!text.contains("crs"));
    let p = &doc["features"][0]["properties"];
    assert_eq!(p["label"], "kerb ramp");
    assert_eq!(p["aw_m_s2"], 0.61);
    assert_eq!(p["vdv_m_s1_75"], 3.2);
    assert_eq!(p["peak_strain"], 0.05);
    assert_eq!(p["start_s"], 10.0);
    assert_eq!(p["tags"]["surface"], "gravel");
}

#[test]
fn one_position_is_a_point_and_none_is_an_unlocated_feature() {
    let mut unknown = segment("no fix", vec![]);
    unknown.peak_strain = None;
    let input = vec![
        segment("stop", vec![(48.8566, 2.3522)]),
        unknown,
        segment("along", line(4, 48.85, 2.35)),
    ];
    let text = segments_geojson(&input).unwrap();
    let doc = parse(&text);
    check_rfc7946(&doc, &input);
    assert_eq!(doc["features"][0]["geometry"]["type"], "Point");
    assert_eq!(doc["features"][0]["geometry"]["coordinates"][0], 2.3522);
    assert!(doc["features"][1]["geometry"].is_null());
    assert!(doc["features"][1]["properties"]["peak_strain"].is_null());
    let empty = parse(&segments_geojson(&[]).unwrap());
    assert_eq!(empty["type"], "FeatureCollection");
    assert_eq!(empty["features"].as_array().unwrap().len(), 0);
    assert!(empty.get("bbox").is_none());
}

#[test]
fn awkward_strings_round_trip() {
    let awkward = [
        "say \"hi\"",
        "back\\slash",
        "</script><script>alert(1)</script>",
        "naïve Grüße 坂道 🚧",
        "tab\tnew\nline\u{1}",
        "",
    ];
    let input: Vec<RouteSegment> = awkward
        .iter()
        .map(|&a| {
            let mut s = segment(a, line(2, 1.0, 1.0));
            s.trial = format!("{a}-trial");
            s.chair = a.to_owned();
            s.location = a.to_owned();
            s.tags = vec![
                (a.to_owned(), a.to_owned()),
                ("k2".into(), format!("{a}{a}")),
            ];
            if a.is_empty() {
                s.tags.remove(0);
            }
            s
        })
        .collect();
    let doc = parse(&segments_geojson(&input).unwrap());
    for (f, s) in doc["features"].as_array().unwrap().iter().zip(&input) {
        let p = &f["properties"];
        assert_eq!(p["label"], s.label.as_str());
        assert_eq!(p["trial"], s.trial.as_str());
        assert_eq!(p["chair"], s.chair.as_str());
        assert_eq!(p["location"], s.location.as_str());
        let tags = p["tags"].as_object().unwrap();
        assert_eq!(tags.len(), s.tags.len());
        for (k, v) in &s.tags {
            assert_eq!(tags[k], v.as_str());
        }
    }
}

#[test]
fn positions_off_the_globe_are_refused_naming_segment_and_position() {
    for (lat, lon) in [
        (90.5, 0.0),
        (-91.0, 0.0),
        (0.0, 180.1),
        (0.0, -200.0),
        (f64::NAN, 0.0),
        (0.0, f64::INFINITY),
    ] {
        let mut pts = line(5, 10.0, 10.0);
        pts[3] = (lat, lon);
        let input = vec![segment("ok", line(2, 0.0, 0.0)), segment("cobbles", pts)];
        let e = segments_geojson(&input).unwrap_err();
        assert!(e.is_bad_input());
        let msg = e.to_string();
        assert!(
            msg.contains("segments[1]") && msg.contains("\"cobbles\""),
            "{msg}"
        );
        assert!(msg.contains("position 3"), "{msg}");
    }
    // The edges themselves are positions.
    let edges = vec![segment("edge", vec![(90.0, 180.0), (-90.0, -180.0)])];
    check_rfc7946(&parse(&segments_geojson(&edges).unwrap()), &edges);
}

#[test]
fn bad_numbers_and_repeated_tags_are_refused() {
    let mut s = segment("ramp", line(2, 0.0, 0.0));
    s.aw_m_s2 = f64::NAN;
    let e = segments_geojson(&[s]).unwrap_err();
    assert!(e.is_bad_input() && e.to_string().contains("aw_m_s2"), "{e}");
    let mut s = segment("ramp", line(2, 0.0, 0.0));
    s.end_s = 5.0;
    assert!(
        segments_geojson(&[s])
            .unwrap_err()
            .to_string()
            .contains("before start_s")
    );
    let mut s = segment("ramp", line(2, 0.0, 0.0));
    s.tags.push(("surface".into(), "asphalt".into()));
    let e = segments_geojson(&[s]).unwrap_err();
    assert!(
        e.is_bad_input() && e.to_string().contains("\"surface\""),
        "{e}"
    );
}

#[test]
fn a_recording_gives_its_segments_with_the_fixes_inside_them() {
    let route: Vec<RoutePoint> = (0..100)
        .map(|i| RoutePoint {
            t_s: i as f64,
            lat_deg: 52.0 + i as f64 * 1e-5,
            lon_deg: 13.0,
            aw_m_s2: 0.5,
        })
        .collect();
    let seg = |label: &str, start_s, end_s, location: &str| SegmentRow {
        label: label.into(),
        start_s,
        end_s,
        location: location.into(),
        aw_m_s2: 0.5,
        mtvv_m_s2: 0.9,
        vdv_m_s1_75: 2.0,
        crest_factor: 3.0,
        peak_strain: None,
        dz_m_s2: None,
        tags: vec![],
    };
    let rec = RecordingReview {
        trial: "t".into(),
        chair: "c".into(),
        duration_s: 100.0,
        metrics: vec![],
        segments: vec![
            seg("a", 10.0, 19.5, "seat"),
            seg("a", 10.0, 19.5, "head"),
            seg("b", 50.0, 50.0, "seat"),
        ],
        alarms: vec![],
        windows: Vec::<WindowPoint>::new(),
        route,
    };
    let f = rec.route_segments(crate::SEAT_LOCATION);
    assert_eq!(f.len(), 2);
    assert_eq!(f[0].lat_lon_deg.len(), 10, "t = 10 … 19");
    assert_eq!(f[1].lat_lon_deg.len(), 1);
    let doc = parse(&segments_geojson(&f).unwrap());
    check_rfc7946(&doc, &f);
    assert_eq!(doc["features"][1]["geometry"]["type"], "Point");
}
