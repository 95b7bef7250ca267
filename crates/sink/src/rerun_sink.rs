//! Rerun output: a `.rrd` file, a live viewer, or memory, with a designed dashboard.
//!
//! Entity tree, per stream (all temporal data on the `t_s` timeline, a duration in seconds;
//! no wall-clock timeline, so the same input gives the same data):
//!
//! | path | archetype | content |
//! |---|---|---|
//! | `/<trial>/<chair>/model` | `TextDocument` (static) | the model parameters (TOML) and the stream's source |
//! | `/<trial>/<chair>/road` | `Scalars` ×2 | road height under the tires: `front`, `rear` |
//! | `/<trial>/<chair>/body/{disp_m,vel_m_s,acc_m_s2}/{occupant,trunk,chair}` | `Scalars` | one series per mass (model order within the group): occupant = head, torso, pelvis, seat; trunk = back, thorax, diaphragm, abdomen; chair = suspension, front_tire, rear_tire |
//! | `/<trial>/<chair>/body/acc_m_s2/<group>/measured` | `Scalars` (points) | measured channels (`measured_<mass>_acc_m_s2` columns), drawn as points in the mass's colour |
//! | `/<trial>/<chair>/links/rel_m/{body,chair}` | `Scalars` | one series per link (`<link>`: first-named mass minus second) |
//! | `/<trial>/<chair>/strain` | `Scalars` | abdomen–pelvis strain (peak-preserving decimation) |
//! | `/<trial>/<chair>/levels/{strain,vdv_m_s1_75,a8_m_s2,peak_strain}` | `Scalars` | the alarm levels as lines (from the pipeline's alarm settings) |
//! | `/<trial>/<chair>/levels/dz_m_s2` | `Scalars` | the seat's `Dz` at which the day reaches the ISO 2631-5 `Sd` guidance values ([`wheelvib_exposure::shock::SD_GUIDANCE_MPA`]), per window |
//! | `/<trial>/<chair>/windows/peak_rel_m`, `/windows/peak_strain` | `Scalars` | per window, at its end time |
//! | `/<trial>/<chair>/exposure/<quantity>` | `Scalars`, a series per location | one row per window: `running_rms_m_s2`, `vdv_m_s1_75`, `a8_projected_m_s2`, `aw_m_s2`, `mtvv_m_s2`, `crest_factor`, `a8_m_s2` (on the Directive's basis), `av_m_s2` (vector sum), `dz_m_s2` (ISO 2631-5, seat only) |
//! | `/<trial>/<chair>/spectra/{window,record}/<channel>` | `BarChart` | one-third-octave band r.m.s. (m/s²) of the seat and each measured channel: per window at its end, and the whole record's at the stream's end; x = log10(band centre / Hz) |
//! | `/<trial>/<chair>/alarms` | `TextLog` | level `WARN` (warning) or `ERROR` (critical) |
//! | `/<trial>/<chair>/side_view/{masses,links,road}` | `Boxes2D`, `LineStrips2D` | the animated side view (module `side_view`) |
//! | `/<trial>/<chair>/side_view/{labels,leaders,legend,legend_labels}` | static | names of the masses and the colour scale |
//!
//! Every recording carries a blueprint (the default layout; module `dashboard`), activated
//! and made the default so the viewer shows this run's layout and not one it kept.
//!
//! Scalars are decimated to `decimate_to_hz` and the side view to `side_view_hz` (by keeping
//! every n-th sample, counted over the whole stream; the strain keeps the largest |strain|
//! of each n samples, so a crossing drawn is a crossing alarmed); Parquet keeps the full
//! rate. Series whose first chunk is all NaN (masses an acceleration-driven recording does
//! not solve) are left out. Data is gathered per stream and sent together, one
//! `send_columns` call per entity, every 2000 decimated rows (20 s of data at 100 Hz) and at
//! the end of the stream into a file (few large chunks keep the `.rrd` small and cheap to
//! write), and every window to a live viewer, which then trails by one window.

mod blueprint;
mod dashboard;
mod field;
mod file;
mod manifest;
mod series;
mod side_view;
mod stream;
mod viewer;

pub use viewer::{ViewerWait, viewer_waits};

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use rerun::{RecordingStream, RecordingStreamBuilder, TextLogLevel};
use wheelvib_exposure::AlarmConfig;
use wheelvib_exposure::alarm::{Alarm, AlarmLevel, ExposureRow, RunningExposure, SpectrumRow};
use wheelvib_exposure::segment::SegmentRow;
use wheelvib_solver::response::{ResponseChunk, WindowSummary};
use wheelvib_wire::stream::StreamId;

use crate::guard::Guard;
use crate::{Sink, SinkError, SinkReport, StreamInfo};
use dashboard::Paths;
use stream::StreamState;

const SINK: &str = "rerun";
const GUARD: Guard = Guard(SINK);
/// The timeline every temporal datum is logged on.
pub const TIMELINE: &str = "t_s";
/// The Rerun application id of every recording.
pub const APP_ID: &str = "wheelvib";

/// Dashboard settings.
#[derive(Debug, Clone, PartialEq)]
pub struct RerunOptions {
    /// Rate of the scalar plots (Hz); 0 or less, or not finite, logs every sample.
    pub decimate_to_hz: f64,
    /// Draw the animated side view of the bodies.
    pub side_view: bool,
    /// Rate of the side view (Hz); same rules as `decimate_to_hz`.
    pub side_view_hz: f64,
    /// Side view: drawn metres per metre of motion relative to the road (the magnification
    /// of small motion; large offsets are compressed to stay within ±0.15 m drawn).
    pub disp_scale: f64,
    /// The alarm settings of the run: its strain, VDV and A(8) levels are drawn as lines
    /// and its A(8) projection names the plot.
    pub alarms: AlarmConfig,
    /// Send the dashboard layout (a blueprint) with the recording.
    pub blueprint: bool,
    /// A live viewer: how long connecting, handing over data, flushing and closing may each
    /// wait before the viewer counts as gone (at most 1 s once shutdown is requested).
    pub viewer_timeout: Duration,
}

impl Default for RerunOptions {
    fn default() -> Self {
        Self {
            decimate_to_hz: 100.0,
            side_view: true,
            side_view_hz: 30.0,
            disp_scale: 10.0,
            alarms: AlarmConfig::default(),
            blueprint: true,
            viewer_timeout: DEFAULT_VIEWER_TIMEOUT,
        }
    }
}

/// Default [`RerunOptions::viewer_timeout`].
pub const DEFAULT_VIEWER_TIMEOUT: Duration = Duration::from_secs(5);

enum Target {
    File {
        final_path: PathBuf,
        tmp: PathBuf,
        state: std::sync::Arc<file::FileState>,
    },
    Viewer {
        url: String,
        link: viewer::ViewerLink,
        state: std::sync::Arc<viewer::LinkState>,
        connected: bool,
    },
    Memory {
        storage: rerun::sink::MemorySinkStorage,
    },
}

/// Logs every stream into one Rerun recording.
pub struct RerunSink {
    rec: Option<RecordingStream>,
    target: Target,
    opts: RerunOptions,
    streams: BTreeMap<StreamId, StreamState>,
    /// Every stream begun (the layout shows them all, ended or not, in id order).
    layout_streams: BTreeMap<StreamId, Paths>,
    layout_dirty: bool,
    layout_sent: Option<Instant>,
    streams_begun: usize,
    response_rows: u64,
    rows_since_flush: u64,
    rrd_bytes: Option<Vec<u8>>,
    files: Vec<PathBuf>,
    /// What went wrong with a live viewer after shutdown was requested (not an error then:
    /// the other outputs are complete; reported at the end).
    notes: Vec<String>,
}

/// Response rows (over all streams) after which the sink waits for Rerun's writer to catch
/// up. Rerun queues logged chunks in an unbounded channel in front of its file/gRPC writer;
/// waiting here turns a slow writer into back-pressure on the pipeline instead of growing
/// memory.
const FLUSH_EVERY_ROWS: u64 = 20_000;

/// A live viewer gets a new stream's layout at most this often (streams often begin
/// together, and a layout for 16 chairs is about a thousand small chunks).
const LAYOUT_EVERY: Duration = Duration::from_secs(5);

fn builder() -> RecordingStreamBuilder {
    RecordingStreamBuilder::new(APP_ID)
}

fn rerr(target: &str) -> impl Fn(rerun::RecordingStreamError) -> SinkError + '_ {
    move |e| SinkError::Rerun {
        target: target.to_string(),
        message: e.to_string(),
    }
}

impl RerunSink {
    /// Writes a `.rrd` file: first to a hidden temporary next to `path`, renamed to `path`
    /// when the sink finishes, so the `.rrd` is complete or absent.
    pub fn to_file(path: &Path, opts: RerunOptions) -> Result<Self, SinkError> {
        let dir = wheelvib_fsio::folder_of(path);
        fs::create_dir_all(&dir).map_err(|e| SinkError::io(SINK, "create folder", &dir, e))?;
        let named = match path.file_name() {
            Some(_) => path.to_path_buf(),
            None => dir.join("recording.rrd"),
        };
        let tmp = wheelvib_fsio::temp_path(&named, "");
        // Fails early, with the path, if the folder is not writable.
        let (link, state) =
            file::FileLink::create(&tmp).map_err(|e| SinkError::io(SINK, "create", &tmp, e))?;
        let sinks: Vec<Box<dyn rerun::sink::LogSink>> = vec![Box::new(link)];
        let rec = builder()
            .set_sinks(sinks)
            .map_err(rerr(&tmp.display().to_string()))?;
        Ok(Self::with(
            rec,
            Target::File {
                final_path: path.to_path_buf(),
                tmp,
                state,
            },
            opts,
        ))
    }

    /// Streams live to a running viewer over gRPC, e.g. `rerun+http://127.0.0.1:9876/proxy`
    /// (start it with `rerun`, version 0.36). Connecting starts here and is awaited, at most
    /// `opts.viewer_timeout`, when the first stream begins; every later wait on the viewer
    /// has the same limit.
    pub fn connect(url: &str, opts: RerunOptions) -> Result<Self, SinkError> {
        let (link, state) =
            viewer::ViewerLink::start(url, opts.viewer_timeout).map_err(rerr(url))?;
        // Built around the link directly: `set_sink` would flush it, waiting for the viewer.
        let sinks: Vec<Box<dyn rerun::sink::LogSink>> = vec![Box::new(link.clone())];
        let rec = builder().set_sinks(sinks).map_err(rerr(url))?;
        Ok(Self::with(
            rec,
            Target::Viewer {
                url: url.to_string(),
                link,
                state,
                connected: false,
            },
            opts,
        ))
    }

    /// Keeps the recording in memory; [`RerunSink::rrd_bytes`] gives it after `finish`.
    pub fn memory(opts: RerunOptions) -> Result<Self, SinkError> {
        let (rec, storage) = builder().memory().map_err(rerr("memory"))?;
        Ok(Self::with(rec, Target::Memory { storage }, opts))
    }

    fn with(rec: RecordingStream, target: Target, opts: RerunOptions) -> Self {
        rec.set_log_time_enabled(false);
        rec.set_log_tick_enabled(false);
        Self {
            rec: Some(rec),
            target,
            opts,
            streams: BTreeMap::new(),
            layout_streams: BTreeMap::new(),
            layout_dirty: false,
            layout_sent: None,
            streams_begun: 0,
            response_rows: 0,
            rows_since_flush: 0,
            rrd_bytes: None,
            files: Vec::new(),
            notes: Vec::new(),
        }
    }

    /// The encoded recording of a [`RerunSink::memory`] sink, once finished.
    pub fn rrd_bytes(&self) -> Option<&[u8]> {
        self.rrd_bytes.as_deref()
    }

    fn target_name(&self) -> String {
        match &self.target {
            Target::File { tmp, .. } => tmp.display().to_string(),
            Target::Viewer { url, .. } => url.clone(),
            Target::Memory { .. } => "memory".into(),
        }
    }

    fn parts(
        &mut self,
        id: &StreamId,
    ) -> Result<(&RecordingStream, &mut StreamState, &RerunOptions), SinkError> {
        let rec = GUARD.handle(self.rec.as_ref())?;
        let s = GUARD.open(id, self.streams.get_mut(id))?;
        Ok((rec, s, &self.opts))
    }

    fn flush(&mut self) -> Result<(), SinkError> {
        let Some(rec) = &self.rec else {
            return Ok(());
        };
        let result = match &self.target {
            // The link bounds its own waits (a pending send, then the flush); this outer
            // limit only backs it up.
            Target::Viewer { .. } => {
                rec.flush_with_timeout(2 * self.opts.viewer_timeout + Duration::from_secs(1))
            }
            Target::File { .. } | Target::Memory { .. } => rec.flush_blocking(),
        };
        match result {
            Ok(()) => self.viewer_check(),
            Err(e) => {
                let message = match &self.target {
                    Target::Viewer { state, .. } => {
                        state.failure().unwrap_or_else(|| format!("flush: {e}"))
                    }
                    Target::File { state, .. } => {
                        state.failure().unwrap_or_else(|| format!("flush: {e}"))
                    }
                    Target::Memory { .. } => format!("flush: {e}"),
                };
                self.viewer_failed(message)
            }
        }
    }

    /// A live viewer's failure, if its link has failed (sends fail in the background).
    fn viewer_check(&mut self) -> Result<(), SinkError> {
        let failure = match &self.target {
            Target::Viewer { state, .. } => state.failure(),
            _ => None,
        };
        match failure {
            Some(f) => self.viewer_failed(f),
            None => Ok(()),
        }
    }

    /// The error for `message`, or, once shutdown was requested and the target is a live
    /// viewer, a note (reported at the end): the run is stopping anyway and the other
    /// outputs are complete.
    fn viewer_failed(&mut self, message: String) -> Result<(), SinkError> {
        if let Target::Viewer { url, state, .. } = &self.target
            && crate::shutdown::requested()
        {
            if self.notes.is_empty() {
                let dropped = state.dropped();
                self.notes.push(format!(
                    "rerun viewer {url}: {message}; while stopping, {dropped} message(s) it did not take were dropped (the viewer has what it took)"
                ));
            }
            return Ok(());
        }
        Err(SinkError::Rerun {
            target: self.target_name(),
            message,
        })
    }

    /// Waits for a live viewer to answer (once, when the first stream begins).
    fn viewer_connect(&mut self) -> Result<(), SinkError> {
        let result = match &mut self.target {
            Target::Viewer {
                link, connected, ..
            } if !*connected => {
                let r = link.wait_connected();
                *connected = r.is_ok();
                r
            }
            _ => Ok(()),
        };
        match result {
            Ok(()) => Ok(()),
            Err(why) => self.viewer_failed(why),
        }
    }

    /// Sends the layout of every stream begun so far, if it changed since it was last sent.
    fn send_layout(&mut self) -> Result<(), SinkError> {
        if !(self.opts.blueprint && self.layout_dirty) {
            return Ok(());
        }
        let target = self.target_name();
        let Some(rec) = self.rec.as_ref() else {
            return Ok(());
        };
        let labels = dashboard::Labels {
            alarms: &self.opts.alarms,
            disp_scale: self.opts.disp_scale,
            side_view: self.opts.side_view,
        };
        let streams: Vec<Paths> = self.layout_streams.values().cloned().collect();
        let root = dashboard::layout(&streams, &labels);
        blueprint::send(rec, APP_ID, &root).map_err(rerr(&target))?;
        self.layout_dirty = false;
        self.layout_sent = Some(Instant::now());
        Ok(())
    }

    /// A live viewer gets the layout as soon as a stream begins, then at most every
    /// [`LAYOUT_EVERY`] while streams keep beginning.
    fn send_layout_live(&mut self) -> Result<(), SinkError> {
        let live = matches!(self.target, Target::Viewer { .. });
        if live && self.layout_sent.is_none_or(|t| t.elapsed() >= LAYOUT_EVERY) {
            self.send_layout()?;
        }
        Ok(())
    }

    /// A file gets its layout just before its first data (so a viewer opening it shows the
    /// layout at once, with every stream that began by then), and once more at the end if
    /// more streams began: the viewer shows the last layout it reads.
    fn send_pending(&mut self, id: &StreamId) -> Result<(), SinkError> {
        if !matches!(self.target, Target::Viewer { .. }) && self.layout_sent.is_none() {
            self.send_layout()?;
        }
        let target = self.target_name();
        let (rec, s, _) = self.parts(id)?;
        s.send_pending(rec).map_err(rerr(&target))
    }
}

impl Sink for RerunSink {
    fn name(&self) -> &str {
        SINK
    }

    fn begin_stream(&mut self, info: &StreamInfo) -> Result<(), SinkError> {
        GUARD.live(self.rec.is_none())?;
        self.viewer_connect()?;
        let target = self.target_name();
        let rec = GUARD.handle(self.rec.as_ref())?;
        GUARD.begin(&info.id, self.streams.contains_key(&info.id))?;
        let viewer = matches!(self.target, Target::Viewer { .. });
        let state = StreamState::new(info, &self.opts, self.streams_begun, viewer);
        state
            .log_static(rec, info, &self.opts)
            .map_err(rerr(&target))?;
        if !self.layout_streams.contains_key(&info.id) {
            self.layout_streams
                .insert(info.id.clone(), state.paths.clone());
            self.layout_dirty = true;
        }
        self.streams.insert(info.id.clone(), state);
        self.streams_begun += 1;
        self.send_layout_live()?;
        self.viewer_check()
    }

    fn response(&mut self, id: &StreamId, chunk: &ResponseChunk) -> Result<(), SinkError> {
        let target = self.target_name();
        let (rec, s, opts) = self.parts(id)?;
        if chunk.columns.len() != chunk.schema.columns.len()
            || chunk.columns.iter().any(|c| c.len() != chunk.len())
            || chunk.schema.col_strain() != s.strain_col
        {
            return Err(SinkError::BadChunk {
                sink: SINK,
                id: id.clone(),
                message: "chunk does not match the stream's schema".into(),
            });
        }
        if s.log_chunk(rec, chunk, opts).map_err(rerr(&target))? {
            self.send_pending(id)?;
        }
        self.response_rows += chunk.len() as u64;
        self.rows_since_flush += chunk.len() as u64;
        if self.rows_since_flush >= FLUSH_EVERY_ROWS {
            self.rows_since_flush = 0;
            self.flush()?;
        }
        self.viewer_check()
    }

    fn window(&mut self, id: &StreamId, w: &WindowSummary) -> Result<(), SinkError> {
        let (_, s, opts) = self.parts(id)?;
        s.field.window(w);
        s.peak_rel.push(w.t_end_s, &w.link_peak_rel_m);
        s.peak_strain
            .push(w.t_end_s, &[w.abdomen_pelvis_peak_strain]);
        s.queue_levels(opts, w.t_end_s);
        self.send_layout_live()?;
        self.viewer_check()
    }

    fn alarm(&mut self, id: &StreamId, a: &Alarm) -> Result<(), SinkError> {
        let target = self.target_name();
        let (rec, s, _) = self.parts(id)?;
        let level = match a.level {
            AlarmLevel::Warning => TextLogLevel::WARN,
            AlarmLevel::Critical => TextLogLevel::ERROR,
        };
        s.field.alarm();
        // Stream and time lead the line: the log's entity and time columns are narrow.
        let text = format!("{} · {:.2} s · {}", s.paths.label, a.t_s, a.message);
        s.log_text(rec, a.t_s, text, level).map_err(rerr(&target))?;
        self.viewer_check()
    }

    /// The `exposure` table's rows are not logged: the last running-exposure row of each
    /// quantity holds the same values, at the same time.
    fn exposure(&mut self, id: &StreamId, _rows: &[ExposureRow]) -> Result<(), SinkError> {
        self.parts(id).map(|_| ())
    }

    fn running_exposure(
        &mut self,
        id: &StreamId,
        rows: &[RunningExposure],
    ) -> Result<(), SinkError> {
        let target = self.target_name();
        let (rec, s, opts) = self.parts(id)?;
        s.queue_exposure(rec, opts, rows).map_err(rerr(&target))?;
        if let Some(seat) = rows
            .iter()
            .find(|r| r.row.location == "seat")
            .or(rows.first())
        {
            s.field.running(seat.t_s, seat.running_rms_m_s2);
        }
        self.viewer_check()
    }

    /// Segments as bands on the time axis and per-label bars (module `field`).
    fn segments(&mut self, id: &StreamId, rows: &[SegmentRow]) -> Result<(), SinkError> {
        let target = self.target_name();
        let (rec, s, _) = self.parts(id)?;
        let paths = s.paths.clone();
        s.field.segments(rec, &paths, rows).map_err(rerr(&target))?;
        self.viewer_check()
    }

    /// Each channel's spectrum as a bar chart, at `spectra/window/<channel>` at the
    /// window's end (the viewer shows the window at the time cursor) and the whole record's
    /// at `spectra/record/<channel>`. Bars sit at log10 of the band centre, a tenth of a
    /// decade (one third of an octave) wide.
    fn spectrum(&mut self, id: &StreamId, rows: &[SpectrumRow]) -> Result<(), SinkError> {
        let target = self.target_name();
        let (rec, s, _) = self.parts(id)?;
        s.queue_spectrum(rows);
        if s.sends_every_window() {
            s.send_spectra(rec).map_err(rerr(&target))?;
        }
        self.viewer_check()
    }

    fn end_stream(&mut self, id: &StreamId, complete: bool) -> Result<(), SinkError> {
        let target = self.target_name();
        let (_, s, _) = self.parts(id)?;
        if let Some((t, v)) = s.strain_pick.take() {
            s.strain.push(t, &[v]);
        }
        self.send_pending(id)?;
        let (rec, s, _) = self.parts(id)?;
        let paths = s.paths.clone();
        s.field
            .send(rec, &paths, true, false)
            .map_err(rerr(&target))?;
        if !complete {
            s.log_text(
                rec,
                s.last_t_s,
                "stream ended incomplete: what arrived is kept".into(),
                TextLogLevel::ERROR,
            )
            .map_err(rerr(&target))?;
        }
        self.streams.remove(id);
        // Surface write errors (disk full...) now rather than at shutdown.
        self.flush()
    }

    fn finish(&mut self) -> Result<SinkReport, SinkError> {
        if self.rec.is_some() {
            let ids: Vec<StreamId> = self.streams.keys().cloned().collect();
            for id in ids {
                self.end_stream(&id, false)?;
            }
            self.send_layout()?;
            self.flush()?;
            // Dropping the last handle closes the sink (the file writer thread joins).
            if let Some(rec) = self.rec.take() {
                drop(rec);
            }
            match &self.target {
                Target::File {
                    final_path,
                    tmp,
                    state,
                } => {
                    // The recording is closed (footer written); a file that could not be
                    // completed is removed.
                    let fail = |e: SinkError| {
                        let _ = fs::remove_file(tmp);
                        e
                    };
                    if let Some(why) = state.failure() {
                        return Err(fail(SinkError::Rerun {
                            target: tmp.display().to_string(),
                            message: why,
                        }));
                    }
                    let f =
                        File::open(tmp).map_err(|e| fail(SinkError::io(SINK, "open", tmp, e)))?;
                    wheelvib_fsio::commit(f, tmp, final_path)
                        .map_err(|e| SinkError::io(SINK, e.op, e.path, e.source))?;
                    self.files.push(final_path.clone());
                }
                Target::Memory { storage } => {
                    let bytes =
                        rerun::sink::MemorySinkStorage::concat_memory_sinks_as_bytes(&[storage])
                            .map_err(|e| SinkError::Rerun {
                                target: "memory".into(),
                                message: e.to_string(),
                            })?;
                    self.rrd_bytes = Some(bytes);
                }
                Target::Viewer { .. } => self.viewer_check()?,
            }
        }
        Ok(SinkReport {
            sink: SINK.into(),
            streams: self.streams_begun,
            response_rows: self.response_rows,
            files: self.files.clone(),
            notes: self.notes.clone(),
            ..SinkReport::default()
        })
    }
}

impl Drop for RerunSink {
    /// Unfinished (it failed, or the run stopped on another sink's error): a file target's
    /// recording is closed and its temporary removed, so the `.rrd` is complete or absent.
    fn drop(&mut self) {
        if let Some(rec) = self.rec.take() {
            drop(rec);
            if let Target::File { tmp, .. } = &self.target {
                let _ = fs::remove_file(tmp);
            }
        }
    }
}

#[cfg(test)]
mod tests;
