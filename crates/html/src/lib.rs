//! A trial review as one self-contained HTML page, and the trial's labelled route segments
//! as GeoJSON.
//!
//! Pure: the crate takes plain data ([`Review`], [`RouteSegment`]), filled by the caller
//! from the Parquet tables, and returns strings; it reads and writes no files. The page
//! needs no network, no external asset and no JavaScript: its CSS is inline and every plot
//! is an inline `<svg>` written by hand.
//!
//! ```
//! use wheelvib_html::{ParameterSet, Review, StrainLevels, render_html};
//! let review = Review {
//!     title: "Trial 7".into(),
//!     software_version: "0.1.0".into(),
//!     settings: vec![("window_s".into(), "1".into())],
//!     parameter_set: ParameterSet { name: "adult-50".into(), iso5982_fit: None },
//!     strain_levels: StrainLevels::default(),
//!     recordings: vec![],
//! };
//! let html = render_html(&review)?;
//! assert!(html.starts_with("<!DOCTYPE html>"));
//! # Ok::<(), wheelvib_html::HtmlError>(())
//! ```
//!
//! # The page, top to bottom
//! 1. **Header**: the title, the software version and the parameter set's name.
//! 2. **Contents**: links to the sections (hidden in print).
//! 3. **Summary**: number of recordings, total duration, segments and alarms (by level),
//!    and the worst a_w, VDV, A(8) and peak strain over every recording and location, each
//!    with where it occurred.
//! 4. **Parameter set**: its name and, where known, its ISO 5982 fit ([`Iso5982Fit`]).
//! 5. **One section per recording** (trial and chair), starting a new page in print:
//!    - the metrics table (one row per location: a_w, MTVV, VDV, crest factor, A(8), peak
//!      strain);
//!    - plots (a)–(d) below; a plot without data is replaced by a note saying why;
//!    - the per-label table behind plot (a) (seat segments: count, total duration, a_w,
//!      VDV);
//!    - the segment table (every location; at most [`MAX_SEGMENT_ROWS`] rows, then a
//!      "… N more" line);
//!    - the alarms: counts by kind and level, then the first [`MAX_ALARMS_LISTED`] in
//!      time order and a "… N more" line.
//! 6. **Settings**: the run's `(key, value)` pairs in their order.
//!
//! Values are written with 3 significant digits. A VDV at or above the EU action value
//! 9.1 m/s^1.75 (limit 21), an A(8) at or above the action value 0.5 m/s² (limit 1.15) and
//! a strain at or above the warning level (critical level) are shaded amber (red); the
//! EU values are those of Directive 2002/44/EC Art. 3.
//!
//! # The plots
//! - **(a) a_w and VDV per segment label.** Grouped bars, one group per label of the
//!   recording's segments at location [`SEAT_LOCATION`], in order of each label's first
//!   start; a_w on the left axis (m/s²), VDV on the right (m/s^1.75). A label's segments
//!   are combined by energy: a_w = √(Σ a_w,i² T_i / Σ T_i) with T_i = `end_s − start_s`,
//!   VDV = (Σ VDV_i⁴)^¼. At most 40 labels are drawn (the caption counts the rest; the
//!   per-label table lists them all); a long label is cut with `…` and shown whole on
//!   hover.
//! - **(b) Strain distribution.** Histogram of [`WindowPoint::peak_strain`] over the
//!   recording's windows, 40 equal bins from min(0, smallest) to a round value past the
//!   largest; y is the number of windows. The warning and critical levels
//!   ([`StrainLevels`], 0.10 and 0.42 by default) are dashed lines; bins are shaded by the
//!   level their centre reaches. The axis always reaches past the warning level, and past
//!   the critical level once a window reaches the warning level; otherwise the critical
//!   level is named at the right edge. The caption counts the windows at or above each
//!   level.
//! - **(c) Measured against predicted r.m.s.** One point per window with a measured value:
//!   x the model's seat r.m.s. over the window, y the measured one (m/s², same scale on
//!   both axes, from 0), with the line y = x. Decimated to one point per 2 × 2 px cell
//!   (in window order), then at most 4 000 points by an even stride; the caption gives the
//!   window count, the points drawn and the energy ratio √(Σ measured² / Σ predicted²).
//!   Replaced by a note when no window is measured.
//! - **(d) Route.** The GPS fixes as a polyline, equirectangular: x = longitude ·
//!   cos(mean latitude), y = latitude, one scale on both, so distances are true near the
//!   route; axes in degrees and a scale bar in metres. Simplified for the screen: a fix
//!   is kept once it is at least 1.5 px from the last kept one (the tolerance doubles
//!   until at most 1 500 pieces remain), and each piece is coloured by the **largest** a_w
//!   of the fixes it replaces, so a peak is never lost. Colours are viridis (perceptual,
//!   dark blue low to yellow high) in 32 steps over a round range around the route's a_w,
//!   with a legend; a grey casing keeps light colours visible. Markers: start (circle),
//!   end (square), largest a_w (ring). Replaced by a note with fewer than two fixes.
//!   Routes crossing the antimeridian are not split.
//!
//! # Bad input
//! [`render_html`] refuses, before writing anything, a non-finite number anywhere in the
//! review, a segment ending before it starts, strain levels that are not
//! 0 < warning ≤ critical, and a route fix outside the WGS 84 ranges; the error names the
//! recording, table, row and field. Every string from the user (title, settings, labels,
//! tags, messages, names) is escaped.

mod geojson;
mod model;
mod plots;
mod render;
mod svg;
mod text;

pub use geojson::{RouteSegment, segments_geojson};
pub use model::{
    AlarmRow, Iso5982Fit, MetricRow, ParameterSet, RecordingReview, Review, RoutePoint,
    SEAT_LOCATION, SegmentRow, StrainLevels, WindowPoint,
};
pub use render::{MAX_ALARMS_LISTED, MAX_SEGMENT_ROWS, render_html};

/// Why a review or a GeoJSON document could not be written.
#[derive(Debug, thiserror::Error)]
pub enum HtmlError {
    /// A number that cannot be shown: not finite, or outside its range.
    #[error("{place}: {field} = {value} {reason}")]
    BadValue {
        /// Where: recording (trial, chair), table and row, or segment.
        place: String,
        /// The field, as named in the tables.
        field: &'static str,
        /// The value given.
        value: f64,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A position that is not a WGS 84 latitude and longitude.
    #[error(
        "{place}, position {index}: latitude {lat_deg}, longitude {lon_deg} is not a position \
(finite, |latitude| <= 90, |longitude| <= 180 degrees)"
    )]
    BadPosition {
        /// Where: recording and route, or segment.
        place: String,
        /// Index of the position in its list (from 0).
        index: usize,
        /// The latitude given, degrees.
        lat_deg: f64,
        /// The longitude given, degrees.
        lon_deg: f64,
    },
    /// One segment with two tags of the same key (GeoJSON properties are a JSON object).
    #[error("{place}: tag {key:?} is given twice")]
    DuplicateTag {
        /// The segment.
        place: String,
        /// The repeated key.
        key: String,
    },
    /// Encoding JSON failed.
    #[error("encoding GeoJSON: {0}")]
    Json(#[from] serde_json::Error),
    /// Formatting into the page failed.
    #[error("formatting the page: {0}")]
    Format(#[from] std::fmt::Error),
}

impl HtmlError {
    /// True when the caller's data is at fault (the CLI exits 2): a bad number, position or
    /// tag; false for an encoding failure (exit 1).
    pub fn is_bad_input(&self) -> bool {
        match self {
            HtmlError::BadValue { .. }
            | HtmlError::BadPosition { .. }
            | HtmlError::DuplicateTag { .. } => true,
            HtmlError::Json(_) | HtmlError::Format(_) => false,
        }
    }
}

/// Checks a position: finite, |lat| ≤ 90, |lon| ≤ 180.
pub(crate) fn check_position(
    place: impl FnOnce() -> String,
    index: usize,
    lat_deg: f64,
    lon_deg: f64,
) -> Result<(), HtmlError> {
    let ok = lat_deg.is_finite()
        && lon_deg.is_finite()
        && lat_deg.abs() <= 90.0
        && lon_deg.abs() <= 180.0;
    if ok {
        Ok(())
    } else {
        Err(HtmlError::BadPosition {
            place: place(),
            index,
            lat_deg,
            lon_deg,
        })
    }
}

/// Checks that a span does not end before it starts.
pub(crate) fn check_span(
    place: impl FnOnce() -> String,
    start_s: f64,
    end_s: f64,
) -> Result<(), HtmlError> {
    if end_s < start_s {
        return Err(HtmlError::BadValue {
            place: place(),
            field: "end_s",
            value: end_s,
            reason: "is before start_s",
        });
    }
    Ok(())
}

/// Checks that `value` is finite.
pub(crate) fn check_finite(
    place: impl FnOnce() -> String,
    field: &'static str,
    value: f64,
) -> Result<(), HtmlError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(HtmlError::BadValue {
            place: place(),
            field,
            value,
            reason: "is not a finite number",
        })
    }
}
