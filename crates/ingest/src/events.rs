//! Events files: labelled spans of a recording (`--events FILE.csv`), the segments of a
//! field-trial review (the surface, the obstacle, the rests between runs).
//!
//! A CSV file with a header. Its times are either
//! - `start_s,end_s,label`: seconds from the recording's first sample, whatever the
//!   recording's own time column holds (time of day, epoch, ...), or
//! - `start_utc,end_utc,label`: absolute RFC 3339 UTC times (`2026-05-14T10:03:12.5Z`), for
//!   a recording whose time is absolute (an epoch or date-time column, or a time of day
//!   with the map's `[time] start_utc`).
//!
//! Every other column is a *tag* (`surface`, `speed`, ...), kept as text on the segment's
//! rows. Events may overlap and come in any order. A row is refused, naming the file, the
//! row and the column, when a time is not a number (or not a UTC time), not finite, when
//! its end is not after its start, or when its label is empty. Against the recording
//! ([`EventsFile::resolve`]): an event that runs past either end is cut there, with a
//! note; one that lies wholly outside the recording is refused.

use std::path::{Path, PathBuf};

use wheelvib_exposure::Segment;
use wheelvib_exposure::segment::SEGMENT_COLUMNS;

use crate::IngestError;

/// Besides the segments table's own columns ([`SEGMENT_COLUMNS`]), the names a tag may not
/// take: the stream's partition columns, the events file's time columns and the distance
/// segments' tags.
const RESERVED: [&str; 6] = ["trial", "chair", "start_utc", "end_utc", "from_m", "to_m"];

/// How an events file gives its times.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventClock {
    /// `start_s`, `end_s`: seconds from the recording's first sample.
    Relative,
    /// `start_utc`, `end_utc`: RFC 3339 UTC.
    Utc,
}

/// One row of an events file, as written.
#[derive(Debug, Clone, PartialEq)]
struct EventRow {
    /// 1-based data row.
    row: u64,
    /// Start: seconds (relative) or nanoseconds since the Unix epoch (UTC).
    start: f64,
    /// End, as `start`.
    end: f64,
    label: String,
    tags: Vec<(String, String)>,
}

/// An events file, read and checked row by row ([`read_events`]); its times are tied to a
/// recording by [`EventsFile::resolve`].
#[derive(Debug, Clone, PartialEq)]
pub struct EventsFile {
    /// The file.
    pub path: PathBuf,
    /// How it gives its times.
    pub clock: EventClock,
    /// The tag columns, in file order.
    pub tag_names: Vec<String>,
    rows: Vec<EventRow>,
}

/// What is known of a recording when its events are resolved.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RecordSpan {
    /// Seconds the recording covers from its first sample (its sample count times its
    /// period), when known: `None` for a live stream, whose end is not known yet (an event
    /// past its end is then cut when the stream ends).
    pub duration_s: Option<f64>,
    /// The first sample's absolute time (ns since the Unix epoch), when the recording's
    /// time is absolute.
    pub start_unix_ns: Option<i64>,
}

/// Events tied to a recording.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ResolvedEvents {
    /// The segments, in file order, seconds from the first sample.
    pub segments: Vec<Segment>,
    /// What was cut, one line each.
    pub notes: Vec<String>,
}

impl EventsFile {
    /// Events in the file.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// True when the file has no events.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The events as segments of the recording `span` describes: UTC times made relative to
    /// its first sample, events past either end cut there (with a note), events wholly
    /// outside it refused.
    ///
    /// # Errors
    /// [`IngestError::Events`] naming the row: UTC events for a recording without an
    /// absolute time, or an event wholly outside the recording.
    pub fn resolve(&self, span: RecordSpan) -> Result<ResolvedEvents, IngestError> {
        let mut out = ResolvedEvents::default();
        for r in &self.rows {
            let (mut start_s, mut end_s) = match self.clock {
                EventClock::Relative => (r.start, r.end),
                EventClock::Utc => {
                    let Some(t0) = span.start_unix_ns else {
                        return Err(self.error(
                            Some(r.row),
                            Some("start_utc"),
                            "UTC event times need a recording whose time is absolute (an \
                             epoch or date-time column, or a time of day with [time] \
                             start_utc in its map); give start_s,end_s (seconds from the \
                             first sample) instead"
                                .into(),
                        ));
                    };
                    ((r.start - t0 as f64) * 1e-9, (r.end - t0 as f64) * 1e-9)
                }
            };
            let (start_col, end_col) = match self.clock {
                EventClock::Relative => ("start_s", "end_s"),
                EventClock::Utc => ("start_utc", "end_utc"),
            };
            let outside = |what: String| {
                self.error(
                    Some(r.row),
                    Some(start_col),
                    format!(
                        "event {:?} lies wholly outside the recording: {what}",
                        r.label
                    ),
                )
            };
            if end_s <= 0.0 {
                return Err(outside(format!(
                    "it ends {:.3} s before the recording's first sample",
                    -end_s
                )));
            }
            if let Some(d) = span.duration_s
                && start_s >= d
            {
                return Err(outside(format!(
                    "it starts at {start_s:.3} s, the recording ends at {d:.3} s"
                )));
            }
            if start_s < 0.0 {
                out.notes.push(format!(
                    "{}: row {}: event {:?} starts {:.3} s before the recording's first sample: cut at 0 s",
                    self.path.display(),
                    r.row,
                    r.label,
                    -start_s
                ));
                start_s = 0.0;
            }
            if let Some(d) = span.duration_s
                && end_s > d
            {
                out.notes.push(format!(
                    "{}: row {}, column `{end_col}`: event {:?} runs {:.3} s past the recording's end: cut at {d:.3} s",
                    self.path.display(),
                    r.row,
                    r.label,
                    end_s - d
                ));
                end_s = d;
            }
            let mut seg = Segment::new(r.label.clone(), start_s, end_s);
            seg.tags = r.tags.clone();
            out.segments.push(seg);
        }
        Ok(out)
    }

    fn error(&self, row: Option<u64>, column: Option<&str>, message: String) -> IngestError {
        events_error(&self.path, row, column, message)
    }
}

fn events_error(
    path: &Path,
    row: Option<u64>,
    column: Option<&str>,
    message: String,
) -> IngestError {
    IngestError::Events {
        path: path.to_path_buf(),
        row,
        column: column.map(str::to_string),
        message,
    }
}

/// Reads and checks an events file (see the module docs).
///
/// # Errors
/// [`IngestError::Events`] naming the file, row and column of the first bad value, or the
/// header's problem; [`IngestError::Io`] when it cannot be read.
pub fn read_events(path: &Path) -> Result<EventsFile, IngestError> {
    let text = std::fs::read(path).map_err(|source| IngestError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_events(path, &text)
}

/// [`read_events`] of a file's bytes.
///
/// # Errors
/// As [`read_events`].
pub fn parse_events(path: &Path, bytes: &[u8]) -> Result<EventsFile, IngestError> {
    let err = |row: Option<u64>, column: Option<&str>, message: String| {
        events_error(path, row, column, message)
    };
    let bytes = bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(bytes);
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(bytes);
    let header: Vec<String> = rdr
        .headers()
        .map_err(|e| err(None, None, format!("not a CSV file: {e}")))?
        .iter()
        .map(str::to_string)
        .collect();
    let find = |name: &str| header.iter().position(|h| h == name);
    let (clock, start_i, end_i) = match (
        find("start_s"),
        find("end_s"),
        find("start_utc"),
        find("end_utc"),
    ) {
        (Some(a), Some(b), None, None) => (EventClock::Relative, a, b),
        (None, None, Some(a), Some(b)) => (EventClock::Utc, a, b),
        (Some(_), Some(_), Some(_), Some(_)) => {
            return Err(err(
                None,
                None,
                "both start_s/end_s and start_utc/end_utc: give one pair".into(),
            ));
        }
        _ => {
            return Err(err(
                None,
                None,
                format!(
                    "an events file needs the columns start_s,end_s,label (seconds from the \
                     recording's first sample) or start_utc,end_utc,label (RFC 3339 UTC); \
                     found: {}",
                    header.join(", ")
                ),
            ));
        }
    };
    let label_i = find("label").ok_or_else(|| {
        err(
            None,
            Some("label"),
            format!("missing column `label` (found: {})", header.join(", ")),
        )
    })?;
    let mut tag_cols = Vec::new();
    for (i, h) in header.iter().enumerate() {
        if i == start_i || i == end_i || i == label_i {
            continue;
        }
        if h.is_empty() {
            return Err(err(None, None, format!("column {} has no name", i + 1)));
        }
        if RESERVED.contains(&h.as_str()) || SEGMENT_COLUMNS.contains(&h.as_str()) {
            return Err(err(
                None,
                Some(h),
                format!(
                    "a tag column may not be named `{h}`: the segments table has a column of that name"
                ),
            ));
        }
        if header[..i].contains(h) {
            return Err(err(
                None,
                Some(h),
                "the column appears twice in the header".into(),
            ));
        }
        tag_cols.push((i, h.clone()));
    }
    let mut rows = Vec::new();
    for (k, rec) in rdr.records().enumerate() {
        let row = k as u64 + 1;
        let rec = rec.map_err(|e| err(Some(row), None, format!("not a CSV row: {e}")))?;
        if rec.len() != header.len() {
            return Err(err(
                Some(row),
                None,
                format!("{} field(s), the header has {}", rec.len(), header.len()),
            ));
        }
        let time = |i: usize| -> Result<f64, IngestError> {
            let col = header[i].as_str();
            let v = rec.get(i).unwrap_or_default();
            if v.is_empty() {
                return Err(err(Some(row), Some(col), "missing value".into()));
            }
            match clock {
                EventClock::Relative => {
                    let x: f64 = v.parse().map_err(|_| {
                        err(
                            Some(row),
                            Some(col),
                            format!("not a number of seconds: {v:?}"),
                        )
                    })?;
                    if !x.is_finite() {
                        return Err(err(Some(row), Some(col), format!("non-finite value {v}")));
                    }
                    Ok(x)
                }
                EventClock::Utc => crate::map::parse_start_utc_ns(v)
                    .map(|ns| ns as f64)
                    .map_err(|m| err(Some(row), Some(col), m)),
            }
        };
        let start = time(start_i)?;
        let end = time(end_i)?;
        if end <= start {
            return Err(err(
                Some(row),
                Some(&header[end_i]),
                format!(
                    "the event ends ({}) before or when it starts ({})",
                    rec.get(end_i).unwrap_or_default(),
                    rec.get(start_i).unwrap_or_default()
                ),
            ));
        }
        let label = rec.get(label_i).unwrap_or_default().to_string();
        if label.is_empty() {
            return Err(err(Some(row), Some("label"), "missing value".into()));
        }
        let tags = tag_cols
            .iter()
            .map(|(i, name)| (name.clone(), rec.get(*i).unwrap_or_default().to_string()))
            .collect();
        rows.push(EventRow {
            row,
            start,
            end,
            label,
            tags,
        });
    }
    Ok(EventsFile {
        path: path.to_path_buf(),
        clock,
        tag_names: tag_cols.into_iter().map(|(_, n)| n).collect(),
        rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<EventsFile, IngestError> {
        parse_events(Path::new("ev.csv"), text.as_bytes())
    }

    fn span(d: f64) -> RecordSpan {
        RecordSpan {
            duration_s: Some(d),
            start_unix_ns: None,
        }
    }

    #[test]
    fn relative_events_with_tags_overlap_and_are_cut_at_the_end() {
        let f = parse(
            "start_s,end_s,label,surface,speed\n0,10,ride,asphalt,slow\n5,12.5,door,,\n50,70,grass,grass,fast\n",
        )
        .unwrap();
        assert_eq!(f.clock, EventClock::Relative);
        assert_eq!(f.tag_names, ["surface", "speed"]);
        assert_eq!(f.len(), 3);
        let r = f.resolve(span(60.0)).unwrap();
        assert_eq!(r.segments.len(), 3);
        assert_eq!(r.segments[1].start_s, 5.0);
        assert_eq!(r.segments[1].end_s, 12.5);
        assert_eq!(
            r.segments[0].tags,
            [
                ("surface".into(), "asphalt".into()),
                ("speed".into(), "slow".into())
            ]
        );
        assert_eq!(r.segments[2].end_s, 60.0);
        assert_eq!(r.notes.len(), 1);
        assert!(
            r.notes[0].contains("row 3") && r.notes[0].contains("cut at 60.000 s"),
            "{:?}",
            r.notes
        );
        // Live: no known end, nothing cut yet.
        let live = f.resolve(RecordSpan::default()).unwrap();
        assert_eq!(live.segments[2].end_s, 70.0);
        assert!(live.notes.is_empty());
    }

    #[test]
    fn an_event_wholly_outside_is_refused_naming_its_row() {
        let f = parse("start_s,end_s,label\n1,2,a\n61,62,b\n").unwrap();
        let e = f.resolve(span(60.0)).unwrap_err().to_string();
        assert!(
            e.contains("ev.csv") && e.contains("row 2") && e.contains("wholly outside"),
            "{e}"
        );
        assert!(
            parse("start_s,end_s,label\n-5,-1,a\n")
                .unwrap()
                .resolve(span(60.0))
                .is_err()
        );
        // Partly before the first sample: cut at 0.
        let r = parse("start_s,end_s,label\n-5,1,a\n")
            .unwrap()
            .resolve(span(60.0))
            .unwrap();
        assert_eq!(r.segments[0].start_s, 0.0);
        assert_eq!(r.notes.len(), 1);
    }

    #[test]
    fn utc_events_are_made_relative_to_the_first_sample() {
        let f =
            parse("label,start_utc,end_utc\ncurb,2026-05-14T10:00:05Z,2026-05-14T10:00:07.5Z\n")
                .unwrap();
        assert_eq!(f.clock, EventClock::Utc);
        let t0 = crate::map::parse_start_utc_ns("2026-05-14T10:00:00Z").unwrap();
        let r = f
            .resolve(RecordSpan {
                duration_s: Some(60.0),
                start_unix_ns: Some(t0),
            })
            .unwrap();
        assert!((r.segments[0].start_s - 5.0).abs() < 1e-9);
        assert!((r.segments[0].end_s - 7.5).abs() < 1e-9);
        let e = f.resolve(span(60.0)).unwrap_err().to_string();
        assert!(e.contains("absolute"), "{e}");
    }

    #[test]
    fn bad_rows_name_the_file_row_and_column() {
        let cases = [
            (
                "start_s,end_s,label\n0,1,a\nx,2,b\n",
                "row 2, column `start_s`",
            ),
            (
                "start_s,end_s,label\n0,1,a\n3,2,b\n",
                "row 2, column `end_s`",
            ),
            ("start_s,end_s,label\n0,inf,a\n", "row 1, column `end_s`"),
            ("start_s,end_s,label\n0,1,\n", "row 1, column `label`"),
            ("start_s,end_s,label\n0,,a\n", "row 1, column `end_s`"),
            ("start_s,end_s,label\n0,1\n", "row 1"),
            (
                "start_utc,end_utc,label\n2026-05-14 10:00,2026-05-14T10:00:01Z,a\n",
                "row 1, column `start_utc`",
            ),
            ("start,end,label\n0,1,a\n", "header"),
            (
                "start_s,end_s,label,peak_strain\n0,1,a,3\n",
                "column `peak_strain`",
            ),
            ("start_s,end_s\n0,1\n", "column `label`"),
        ];
        for (text, want) in cases {
            let e = parse(text).unwrap_err();
            assert!(e.is_bad_input());
            let msg = e.to_string();
            assert!(
                msg.starts_with("ev.csv") && msg.contains(want),
                "{text:?}: {msg}"
            );
        }
    }
}
