//! What the dashboard shows of a field record beyond the model's series: the measured
//! channels and the drive per window (r.m.s. and peak, beside the model's), the segments as
//! bands on the time axis with a per-label bar chart, and the GPS route on a map.
//!
//! | path | archetype | content |
//! |---|---|---|
//! | `windows/rms_m_s2/<mass>`, `windows/peak_m_s2/<mass>` | `Scalars` | per window at its end: a measured channel's r.m.s. and peak \|a\|, `measured` and `model` series; the drive mass's own (`drive`) |
//! | `segments/spans/<label>/<n>` | `Scalars` | the label's n-th segment as a band: the label's number (1, 2, … in order of first appearance) from its start to its end, in the label's colour |
//! | `segments/aw_m_s2/<label>`, `segments/vdv_m_s1_75/<label>` | `BarChart` | per label, the seat's segments combined: a_w = √(Σ a_w² T / Σ T), VDV = (Σ VDV⁴)^¼, at the end of the latest segment |
//! | `route/position` | `GeoPoints` | where the chair is, per window |
//! | `route/path` | `GeoLineStrings` (static) | the route, a piece per window coloured by the seat's running r.m.s. (blue low, red high): at the stream's end, and every 60 windows to a live viewer |
//! | `route/alarms` | `GeoPoints` (static) | where alarms were raised, red |

use std::collections::BTreeMap;

use rerun::{BarChart, Color, GeoLineStrings, GeoPoints, RecordingStream, Scalars, TimeColumn};
use wheelvib_exposure::segment::SegmentRow;
use wheelvib_solver::response::{ResponseChunk, ResponseSchema, WindowSummary};

use super::TIMELINE;
use super::dashboard::{self, Paths};
use super::series::{SeriesGroup, Style};

/// A measured channel compared with the model's acceleration of its mass.
struct Pair {
    measured_col: usize,
    model_col: Option<usize>,
    rms: SeriesGroup,
    peak: SeriesGroup,
}

/// One label's segments so far (seat).
#[derive(Default)]
struct LabelSums {
    energy: f64,
    duration_s: f64,
    vdv4: f64,
    index: usize,
    count: usize,
}

/// For a live viewer, route pieces are sent again (static, replacing) after this many new
/// windows; a file gets the route once, at the end (each resend would stay in the file).
const ROUTE_EVERY: usize = 60;

/// The field-record part of a stream's state (see the module docs).
pub(super) struct FieldState {
    pairs: Vec<Pair>,
    /// The drive mass's acceleration column and its per-window series.
    drive: Option<(usize, SeriesGroup, SeriesGroup)>,
    /// Per pair: peak |a| of the current window's chunk, measured and model; then the
    /// drive's peak and r.m.s.
    chunk_peaks: Vec<(f64, f64)>,
    gps: Option<(usize, usize)>,
    last_fix: Option<(f64, f64)>,
    /// (t, lat, lon, seat running r.m.s.) per window with a fix.
    route: Vec<(f64, f64, f64, f64)>,
    route_sent: usize,
    pending_positions: Vec<(f64, f64, f64)>,
    alarm_fixes: Vec<(f64, f64)>,
    labels: BTreeMap<String, LabelSums>,
    /// The location whose segment rows are drawn (seat where it is one).
    segment_location: Option<String>,
}

/// The last fix of a chunk's GPS columns (rows without a fix are NaN, or 0, 0).
fn last_fix(chunk: &ResponseChunk, (lat, lon): (usize, usize)) -> Option<(f64, f64)> {
    let (la, lo) = (chunk.column(lat), chunk.column(lon));
    la.iter()
        .zip(lo)
        .rev()
        .find(|(a, b)| a.is_finite() && b.is_finite() && !(**a == 0.0 && **b == 0.0))
        .map(|(a, b)| (*a, *b))
}

fn peak(v: &[f64]) -> f64 {
    v.iter()
        .fold(0.0f64, |m, x| if x.abs() > m { x.abs() } else { m })
}

/// Blue (low) to red (high) over `lo..hi`.
fn ramp(v: f64, lo: f64, hi: f64) -> Color {
    let t = if hi > lo {
        ((v - lo) / (hi - lo)).clamp(0.0, 1.0)
    } else {
        0.5
    };
    let lerp = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
    Color::from_rgb(lerp(40.0, 230.0), lerp(120.0, 40.0), lerp(230.0, 40.0))
}

impl FieldState {
    pub(super) fn new(schema: &ResponseSchema, paths: &Paths) -> Self {
        let pair_group = |rest: String, mass: &str, k: usize| {
            SeriesGroup::new(
                paths.at(&rest),
                vec![format!("{mass} measured"), format!("{mass} model")],
                vec![
                    dashboard::mass_color(mass, k),
                    Color::from_rgb(200, 200, 200),
                ],
                Style::Line(1.5),
            )
        };
        let pairs: Vec<Pair> = schema
            .measured
            .iter()
            .enumerate()
            .map(|(k, mass)| Pair {
                measured_col: schema.col_measured(k),
                model_col: schema
                    .mass_index(mass)
                    .map(|i| schema.col_acc(i))
                    .filter(|&c| schema.is_solved(c)),
                rms: pair_group(format!("windows/rms_m_s2/{mass}"), mass, k),
                peak: pair_group(format!("windows/peak_m_s2/{mass}"), mass, k),
            })
            .collect();
        let drive = paths.drive.as_ref().and_then(|d| {
            let i = schema.mass_index(d)?;
            let one = |rest: String| {
                SeriesGroup::new(
                    paths.at(&rest),
                    vec![format!("{d} (drive)")],
                    vec![dashboard::mass_color(d, i)],
                    Style::Line(2.0),
                )
            };
            Some((
                schema.col_acc(i),
                one(format!("windows/rms_m_s2/{d}")),
                one(format!("windows/peak_m_s2/{d}")),
            ))
        });
        let gps = (schema.gps.len() >= 2).then(|| (schema.col_gps(0), schema.col_gps(1)));
        Self {
            chunk_peaks: vec![(f64::NAN, f64::NAN); pairs.len() + 1],
            pairs,
            drive,
            gps,
            last_fix: None,
            route: Vec::new(),
            route_sent: 0,
            pending_positions: Vec::new(),
            alarm_fixes: Vec::new(),
            labels: BTreeMap::new(),
            segment_location: None,
        }
    }

    /// The series groups this state sends with the stream's batches.
    pub(super) fn groups(&mut self) -> impl Iterator<Item = &mut SeriesGroup> {
        self.pairs
            .iter_mut()
            .flat_map(|p| [&mut p.rms, &mut p.peak])
            .chain(self.drive.iter_mut().flat_map(|(_, a, b)| [a, b]))
    }

    /// Logs the static styles of its series.
    pub(super) fn log_styles(
        &self,
        rec: &RecordingStream,
    ) -> Result<(), rerun::RecordingStreamError> {
        for p in &self.pairs {
            p.rms.log_style(rec)?;
            p.peak.log_style(rec)?;
        }
        if let Some((_, a, b)) = &self.drive {
            a.log_style(rec)?;
            b.log_style(rec)?;
        }
        Ok(())
    }

    /// A window's response chunk (it precedes the window's summary).
    pub(super) fn chunk(&mut self, chunk: &ResponseChunk) {
        if chunk.is_empty() {
            return;
        }
        for (k, p) in self.pairs.iter().enumerate() {
            let model = p.model_col.map_or(f64::NAN, |c| peak(chunk.column(c)));
            self.chunk_peaks[k] = (peak(chunk.column(p.measured_col)), model);
        }
        if let Some((c, _, _)) = &self.drive {
            let n = self.pairs.len();
            let v = chunk.column(*c);
            let rms = (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
            self.chunk_peaks[n] = (peak(v), rms);
        }
        if let Some(cols) = self.gps
            && let Some(fix) = last_fix(chunk, cols)
        {
            self.last_fix = Some(fix);
        }
    }

    /// A window's summary: the measured channels' and the drive's r.m.s. and peak.
    pub(super) fn window(&mut self, w: &WindowSummary) {
        let t = w.t_end_s;
        for (k, p) in self.pairs.iter_mut().enumerate() {
            if let Some(m) = w.measured.get(k) {
                p.rms.push(t, &[m.measured_rms_m_s2, m.model_rms_m_s2]);
            }
            let (mp, pp) = self.chunk_peaks[k];
            p.peak.push(t, &[mp, pp]);
        }
        let n = self.pairs.len();
        if let Some((_, rms, pk)) = self.drive.as_mut() {
            let (p, r) = self.chunk_peaks[n];
            rms.push(t, &[r]);
            pk.push(t, &[p]);
        }
    }

    /// The seat's running r.m.s. at a window's end: a route point where there is a fix.
    pub(super) fn running(&mut self, t_s: f64, seat_rms_m_s2: f64) {
        if let Some((lat, lon)) = self.last_fix {
            self.route.push((t_s, lat, lon, seat_rms_m_s2));
            self.pending_positions.push((t_s, lat, lon));
        }
    }

    /// An alarm at the current position.
    pub(super) fn alarm(&mut self) {
        if let Some(fix) = self.last_fix {
            self.alarm_fixes.push(fix);
        }
    }

    /// Sends the queued positions, and the route at the end (`all`) or, to a live viewer
    /// (`live`), when it grew by [`ROUTE_EVERY`] windows.
    pub(super) fn send(
        &mut self,
        rec: &RecordingStream,
        paths: &Paths,
        all: bool,
        live: bool,
    ) -> Result<(), rerun::RecordingStreamError> {
        if !self.pending_positions.is_empty() {
            let p = std::mem::take(&mut self.pending_positions);
            let time = TimeColumn::new_duration_secs(TIMELINE, p.iter().map(|x| x.0));
            rec.send_columns(
                paths.at("route/position"),
                [time],
                GeoPoints::from_lat_lon(p.iter().map(|x| [x.1, x.2]))
                    .with_radii(vec![rerun::components::Radius::new_ui_points(7.0); p.len()])
                    .with_colors(vec![Color::from_rgb(255, 255, 255); p.len()])
                    .columns_of_unit_batches()?,
            )?;
        }
        let grew = live && self.route.len() >= self.route_sent + ROUTE_EVERY;
        if self.route.len() >= 2 && (grew || (all && self.route.len() > self.route_sent)) {
            self.route_sent = self.route.len();
            let (lo, hi) = self
                .route
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(a, b), r| {
                    (a.min(r.3), b.max(r.3))
                });
            let pieces: Vec<Vec<[f64; 2]>> = self
                .route
                .windows(2)
                .map(|w| vec![[w[0].1, w[0].2], [w[1].1, w[1].2]])
                .collect();
            let colors: Vec<Color> = self.route[1..].iter().map(|r| ramp(r.3, lo, hi)).collect();
            rec.log_static(
                paths.at("route/path"),
                &GeoLineStrings::from_lat_lon(pieces)
                    .with_radii([rerun::components::Radius::new_ui_points(3.0)])
                    .with_colors(colors),
            )?;
            if !self.alarm_fixes.is_empty() {
                rec.log_static(
                    paths.at("route/alarms"),
                    &GeoPoints::from_lat_lon(self.alarm_fixes.iter().map(|f| [f.0, f.1]))
                        .with_radii([rerun::components::Radius::new_ui_points(6.0)])
                        .with_colors([dashboard::critical_color()]),
                )?;
            }
        }
        Ok(())
    }

    /// Segment rows: the seat's (or the first location's) as bands and per-label bars.
    pub(super) fn segments(
        &mut self,
        rec: &RecordingStream,
        paths: &Paths,
        rows: &[SegmentRow],
    ) -> Result<(), rerun::RecordingStreamError> {
        if self.segment_location.is_none() {
            self.segment_location = rows
                .iter()
                .find(|r| r.location == "seat")
                .or(rows.first())
                .map(|r| r.location.clone());
        }
        let Some(location) = self.segment_location.clone() else {
            return Ok(());
        };
        for r in rows.iter().filter(|r| r.location == location) {
            let next = self.labels.len();
            let sums = self.labels.entry(r.label.clone()).or_default();
            if sums.count == 0 {
                sums.index = next;
            }
            sums.count += 1;
            sums.energy += r.energy_m2_s3;
            sums.duration_s += r.duration_s;
            sums.vdv4 += r.vdv_m_s1_75.powi(4);
            // One entity per segment: its band is a line of two points, never joined to
            // the label's next segment.
            let level = (sums.index + 1) as f64;
            let span = paths.at(&format!("segments/spans/{}/{}", r.label, sums.count));
            rec.log_static(
                span.clone(),
                &rerun::SeriesLines::new()
                    .with_names([r.label.clone()])
                    .with_colors([dashboard::palette(sums.index)])
                    .with_widths([8.0f32]),
            )?;
            rec.send_columns(
                span,
                [TimeColumn::new_duration_secs(
                    TIMELINE,
                    [r.start_s, r.end_s],
                )],
                Scalars::new([level, level]).columns_of_unit_batches()?,
            )?;
            let aw = if sums.duration_s > 0.0 {
                (sums.energy / sums.duration_s).sqrt()
            } else {
                0.0
            };
            let x = vec![sums.index as f64];
            let color = dashboard::palette(sums.index);
            // The label's bars as of the segment's end.
            rec.set_duration_secs(TIMELINE, r.end_s);
            rec.log(
                paths.at(&format!("segments/aw_m_s2/{}", r.label)),
                &BarChart::new(vec![aw])
                    .with_abscissa(x.clone())
                    .with_color(color),
            )?;
            rec.log(
                paths.at(&format!("segments/vdv_m_s1_75/{}", r.label)),
                &BarChart::new(vec![sums.vdv4.powf(0.25)])
                    .with_abscissa(x)
                    .with_color(color),
            )?;
        }
        Ok(())
    }
}
