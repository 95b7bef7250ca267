//! The labelled segments of a trial's route as GeoJSON (RFC 7946).
//!
//! [`segments_geojson`] writes one `FeatureCollection`; each [`RouteSegment`] is one
//! `Feature`:
//!
//! - **geometry**: a `LineString` of the segment's positions when it has two or more; a
//!   `Point` when it has one (a segment the chair did not move during, or one GPS fix
//!   long); `null` when it has none (RFC 7946 §3.2: an unlocated feature). No segment is
//!   dropped, so the features are the segments, one for one and in order.
//! - **positions**: `[longitude, latitude]` (longitude first, RFC 7946 §3.1.1), degrees
//!   WGS 84, rounded to 7 decimals (about 1 cm). No altitude, no `crs` member (§4).
//! - **bbox**: `[west, south, east, north]` of the rounded positions, on the collection
//!   and on each located feature (§5). A segment crossing the antimeridian is not split
//!   (§3.1.9) and its bbox is not wrapped: wheelchair trials do not cross it.
//! - **properties**: `label`, `trial`, `chair`, `location`, `start_s`, `end_s`, `aw_m_s2`,
//!   `vdv_m_s1_75`, `peak_strain` (`null` when not known) and `tags`, an object of the
//!   segment's tags in their order.
//!
//! A position outside |latitude| ≤ 90°, |longitude| ≤ 180° or not finite, a non-finite
//! number, a segment ending before it starts and a tag key given twice in one segment are
//! refused as bad input naming the segment (and the position).

use serde::ser::{SerializeMap, Serializer};
use serde::{Deserialize, Serialize};

use crate::model::{RecordingReview, SegmentRow};
use crate::{HtmlError, check_finite, check_position, check_span};

/// One labelled segment of a route with its metrics: one GeoJSON `Feature`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RouteSegment {
    /// The segment's label.
    pub label: String,
    /// The trial's name.
    pub trial: String,
    /// The chair's name.
    pub chair: String,
    /// The location the metrics are of.
    pub location: String,
    /// Start, s from the recording's start.
    pub start_s: f64,
    /// End, s from the recording's start (≥ `start_s`).
    pub end_s: f64,
    /// a_w over the segment, m/s².
    pub aw_m_s2: f64,
    /// VDV over the segment, m/s^1.75.
    pub vdv_m_s1_75: f64,
    /// Largest abdomen–pelvis strain in the segment, where known.
    pub peak_strain: Option<f64>,
    /// The user's tags as `(key, value)`, keys distinct.
    pub tags: Vec<(String, String)>,
    /// The route through the segment as `(latitude, longitude)` in degrees, in time order
    /// (note the order: the GeoJSON positions are written longitude first).
    pub lat_lon_deg: Vec<(f64, f64)>,
}

impl RouteSegment {
    /// The feature of `segment` of `recording`: its metrics, and the recording's route
    /// fixes with `start_s ≤ t_s ≤ end_s`, in the route's order.
    pub fn of(recording: &RecordingReview, segment: &SegmentRow) -> RouteSegment {
        RouteSegment {
            label: segment.label.clone(),
            trial: recording.trial.clone(),
            chair: recording.chair.clone(),
            location: segment.location.clone(),
            start_s: segment.start_s,
            end_s: segment.end_s,
            aw_m_s2: segment.aw_m_s2,
            vdv_m_s1_75: segment.vdv_m_s1_75,
            peak_strain: segment.peak_strain,
            tags: segment.tags.clone(),
            lat_lon_deg: recording
                .route
                .iter()
                .filter(|p| p.t_s >= segment.start_s && p.t_s <= segment.end_s)
                .map(|p| (p.lat_deg, p.lon_deg))
                .collect(),
        }
    }
}

impl RecordingReview {
    /// The features of this recording's segments at `location` (e.g.
    /// [`SEAT_LOCATION`](crate::SEAT_LOCATION)), in the segments' order (see
    /// [`RouteSegment::of`]).
    pub fn route_segments(&self, location: &str) -> Vec<RouteSegment> {
        self.segments
            .iter()
            .filter(|s| s.location == location)
            .map(|s| RouteSegment::of(self, s))
            .collect()
    }
}

/// Decimal places of the written positions.
const DECIMALS: i32 = 7;

fn round7(x: f64) -> f64 {
    let k = 10f64.powi(DECIMALS);
    let r = (x * k).round() / k;
    // -0.0 reads oddly and means 0.
    if r == 0.0 { 0.0 } else { r }
}

#[derive(Serialize)]
struct Collection<'a> {
    #[serde(rename = "type")]
    kind: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    bbox: Option<[f64; 4]>,
    features: Vec<Feature<'a>>,
}

#[derive(Serialize)]
struct Feature<'a> {
    #[serde(rename = "type")]
    kind: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    bbox: Option<[f64; 4]>,
    geometry: Option<Geometry>,
    properties: Properties<'a>,
}

#[derive(Serialize)]
#[serde(tag = "type", content = "coordinates")]
enum Geometry {
    Point([f64; 2]),
    LineString(Vec<[f64; 2]>),
}

#[derive(Serialize)]
struct Properties<'a> {
    label: &'a str,
    trial: &'a str,
    chair: &'a str,
    location: &'a str,
    start_s: f64,
    end_s: f64,
    aw_m_s2: f64,
    vdv_m_s1_75: f64,
    peak_strain: Option<f64>,
    tags: Tags<'a>,
}

/// Tags as a JSON object in their order.
struct Tags<'a>(&'a [(String, String)]);

impl Serialize for Tags<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(self.0.len()))?;
        for (k, v) in self.0 {
            map.serialize_entry(k, v)?;
        }
        map.end()
    }
}

fn bbox_of(positions: &[[f64; 2]]) -> Option<[f64; 4]> {
    let first = positions.first()?;
    let mut b = [first[0], first[1], first[0], first[1]];
    for p in positions {
        b[0] = b[0].min(p[0]);
        b[1] = b[1].min(p[1]);
        b[2] = b[2].max(p[0]);
        b[3] = b[3].max(p[1]);
    }
    Some(b)
}

fn check_segment(i: usize, s: &RouteSegment) -> Result<(), HtmlError> {
    let place = || {
        format!(
            "segments[{i}] (label {:?}, trial {:?}, chair {:?})",
            s.label, s.trial, s.chair
        )
    };
    for (field, v) in [
        ("start_s", s.start_s),
        ("end_s", s.end_s),
        ("aw_m_s2", s.aw_m_s2),
        ("vdv_m_s1_75", s.vdv_m_s1_75),
        ("peak_strain", s.peak_strain.unwrap_or(0.0)),
    ] {
        check_finite(place, field, v)?;
    }
    check_span(place, s.start_s, s.end_s)?;
    for (j, &(lat, lon)) in s.lat_lon_deg.iter().enumerate() {
        check_position(place, j, lat, lon)?;
    }
    for (j, (k, _)) in s.tags.iter().enumerate() {
        if s.tags[..j].iter().any(|(k0, _)| k0 == k) {
            return Err(HtmlError::DuplicateTag {
                place: place(),
                key: k.clone(),
            });
        }
    }
    Ok(())
}

/// The segments as one RFC 7946 `FeatureCollection` (see the module docs), compact JSON.
/// Refuses bad input before writing anything.
pub fn segments_geojson(features: &[RouteSegment]) -> Result<String, HtmlError> {
    for (i, s) in features.iter().enumerate() {
        check_segment(i, s)?;
    }
    let mut all: Vec<[f64; 2]> = Vec::new();
    let features: Vec<Feature> = features
        .iter()
        .map(|s| {
            let positions: Vec<[f64; 2]> = s
                .lat_lon_deg
                .iter()
                .map(|&(lat, lon)| [round7(lon), round7(lat)])
                .collect();
            let bbox = bbox_of(&positions);
            if let Some(b) = bbox {
                all.push([b[0], b[1]]);
                all.push([b[2], b[3]]);
            }
            let geometry = match positions.len() {
                0 => None,
                1 => Some(Geometry::Point(positions[0])),
                _ => Some(Geometry::LineString(positions)),
            };
            Feature {
                kind: "Feature",
                bbox,
                geometry,
                properties: Properties {
                    label: &s.label,
                    trial: &s.trial,
                    chair: &s.chair,
                    location: &s.location,
                    start_s: s.start_s,
                    end_s: s.end_s,
                    aw_m_s2: s.aw_m_s2,
                    vdv_m_s1_75: s.vdv_m_s1_75,
                    peak_strain: s.peak_strain,
                    tags: Tags(&s.tags),
                },
            }
        })
        .collect();
    let collection = Collection {
        kind: "FeatureCollection",
        bbox: bbox_of(&all),
        features,
    };
    Ok(serde_json::to_string(&collection)?)
}

#[cfg(test)]
mod tests;
