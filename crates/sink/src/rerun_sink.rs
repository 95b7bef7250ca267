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
//! | `/<trial>/<chair>/windows/peak_rel_m`, `/windows/peak_strain` | `Scalars` | per window, at its end time |
//! | `/<trial>/<chair>/exposure/<quantity>` | `Scalars`, a series per location | one row per window: `running_rms_m_s2`, `vdv_m_s1_75`, `a8_projected_m_s2`, `aw_m_s2`, `mtvv_m_s2`, `crest_factor`, `a8_m_s2` |
//! | `/<trial>/<chair>/alarms` | `TextLog` | level `WARN` (warning) or `ERROR` (critical) |
//! | `/<trial>/<chair>/side_view/{masses,links,road}` | `Boxes2D`, `LineStrips2D` | the animated side view (see [`side_view`]) |
//! | `/<trial>/<chair>/side_view/{labels,leaders,legend,legend_labels}` | static | names of the masses and the colour scale |
//!
//! Every recording carries a blueprint (the default layout; see [`dashboard`]), activated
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
mod file;
mod side_view;
mod viewer;

pub use viewer::{ViewerWait, viewer_waits};

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use rerun::components::MarkerShape;
use rerun::{
    Boxes2D, Color, LineStrips2D, MediaType, Points2D, RecordingStream, RecordingStreamBuilder,
    Scalars, SeriesLines, SeriesPoints, TextDocument, TextLog, TextLogLevel, TimeColumn,
};
use wheelvib_exposure::AlarmConfig;
use wheelvib_exposure::alarm::{Alarm, AlarmLevel, ExposureRow, RunningExposure};
use wheelvib_solver::response::{ResponseChunk, ResponseSchema, WindowSummary};
use wheelvib_wire::stream::StreamId;

use crate::guard::Guard;
use crate::{Sink, SinkError, SinkReport, StreamInfo};
use dashboard::{Paths, critical_color, warning_color};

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
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        fs::create_dir_all(&dir).map_err(|e| SinkError::io(SINK, "create folder", &dir, e))?;
        let name = path.file_name().map_or_else(
            || "recording.rrd".into(),
            |n| n.to_string_lossy().into_owned(),
        );
        let tmp = dir.join(format!(".{name}.inprogress"));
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

/// How a series group is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Style {
    /// Lines of this width (ui points).
    Line(f32),
    /// Points (measured channels).
    Points,
}

/// One plotted entity holding several series (one Rerun `Scalars` instance per series,
/// named by `SeriesLines` / `SeriesPoints`), logged together: one chunk per batch.
struct SeriesGroup {
    path: String,
    names: Vec<String>,
    colors: Vec<Color>,
    style: Style,
    /// Response columns plotted (empty for the series queued explicitly).
    cols: Vec<usize>,
    t_s: Vec<f64>,
    /// Row-major: `names.len()` values per time.
    values: Vec<f64>,
}

impl SeriesGroup {
    fn new(path: String, names: Vec<String>, colors: Vec<Color>, style: Style) -> Self {
        Self {
            path,
            names,
            colors,
            style,
            cols: Vec::new(),
            t_s: Vec::new(),
            values: Vec::new(),
        }
    }
    fn with_cols(mut self, cols: Vec<usize>) -> Self {
        self.cols = cols;
        self
    }
    /// Queues one row (ignored unless it has a value per series).
    fn push(&mut self, t_s: f64, v: &[f64]) {
        if v.len() == self.names.len() {
            self.t_s.push(t_s);
            self.values.extend_from_slice(v);
        }
    }
    fn log_style(&self, rec: &RecordingStream) -> Result<(), rerun::RecordingStreamError> {
        match self.style {
            Style::Line(w) => rec.log_static(
                self.path.as_str(),
                &SeriesLines::new()
                    .with_names(self.names.iter().cloned())
                    .with_colors(self.colors.iter().copied())
                    .with_widths(std::iter::repeat_n(w, self.names.len())),
            ),
            Style::Points => rec.log_static(
                self.path.as_str(),
                &SeriesPoints::new()
                    .with_names(self.names.iter().cloned())
                    .with_colors(self.colors.iter().copied())
                    .with_markers(std::iter::repeat_n(MarkerShape::Circle, self.names.len()))
                    .with_marker_sizes(std::iter::repeat_n(1.5f32, self.names.len())),
            ),
        }
    }
    fn send(&mut self, rec: &RecordingStream) -> Result<(), rerun::RecordingStreamError> {
        if self.t_s.is_empty() {
            return Ok(());
        }
        let time = TimeColumn::new_duration_secs(TIMELINE, self.t_s.drain(..));
        let width = self.names.len();
        let rows = self.values.len() / width.max(1);
        rec.send_columns(
            self.path.as_str(),
            [time],
            Scalars::new(self.values.drain(..)).columns(std::iter::repeat_n(width, rows))?,
        )
    }
}

/// The strain's peak-preserving decimation: of each `stride` samples (counted over the
/// stream) the one with the largest |strain| is kept.
#[derive(Default)]
struct PeakPick {
    block: Option<u64>,
    best: Option<(f64, f64)>,
}

impl PeakPick {
    /// Feeds sample `row` (stream index); returns a finished block's pick.
    fn push(&mut self, row: u64, stride: u64, t_s: f64, v: f64) -> Option<(f64, f64)> {
        let block = row / stride;
        let mut out = None;
        if self.block != Some(block) {
            out = self.best.take();
            self.block = Some(block);
        }
        let better = match self.best {
            None => true,
            Some((_, b)) => v.abs() > b.abs() || (b.is_nan() && !v.is_nan()),
        };
        if better {
            self.best = Some((t_s, v));
        }
        out
    }
    /// The pick of the unfinished block.
    fn take(&mut self) -> Option<(f64, f64)> {
        self.block = None;
        self.best.take()
    }
}

/// Everything one stream has logged or is about to.
struct StreamState {
    paths: Paths,
    scalar_stride: u64,
    side_stride: u64,
    next_row: u64,
    last_t_s: f64,
    /// The response-driven groups, built from the first chunk (series all NaN left out).
    response: Vec<SeriesGroup>,
    strain: SeriesGroup,
    strain_col: usize,
    /// False when the strain is not solved (all NaN): not plotted.
    strain_ok: bool,
    strain_pick: PeakPick,
    peak_rel: SeriesGroup,
    peak_strain: SeriesGroup,
    /// Level lines: ± strain, VDV, A(8), and the strain levels alone (for |strain| peaks).
    levels: [SeriesGroup; 4],
    /// Exposure groups (one per quantity, a series per location), built from the first
    /// running-exposure call.
    exposure: Vec<SeriesGroup>,
    side: Option<side_view::SideView>,
    /// Decimated response rows gathered since the last send.
    pending_rows: usize,
    /// Decimated rows gathered before a send: [`SCALAR_BATCH_ROWS`] into a file, 1 (every
    /// window) to a live viewer, which should not trail by 20 s.
    batch_rows: usize,
}

/// Decimated rows per stream gathered before one `send_columns` per entity. Every chunk adds
/// an entry to the `.rrd` footer's index, which Rerun keeps in memory until the file is
/// closed, so few large chunks keep memory flat over hours of data.
const SCALAR_BATCH_ROWS: usize = 2_000;

fn stride(dt_s: f64, hz: f64) -> u64 {
    if !(hz.is_finite() && hz > 0.0 && dt_s.is_finite() && dt_s > 0.0) {
        return 1;
    }
    let s = (1.0 / (dt_s * hz)).round();
    if s >= 1.0 { s as u64 } else { 1 }
}

/// The response column of mass `i` for one quantity (`ResponseSchema::col_disp`, ...).
type ColumnOf = fn(&ResponseSchema, usize) -> usize;

/// The measured channel of a column name (`measured_<mass>_acc_m_s2` → `<mass>`).
fn measured_mass(column: &str) -> Option<&str> {
    column
        .strip_prefix("measured_")
        .and_then(|r| r.strip_suffix("_acc_m_s2"))
}

/// Human names of masses and links on legends.
fn pretty(name: &str) -> String {
    match name {
        "suspension" => "frame (suspension)".into(),
        other => other.replace('_', " "),
    }
}

impl StreamState {
    fn new(info: &StreamInfo, opts: &RerunOptions, ordinal: usize, viewer: bool) -> Self {
        let paths = Paths::new(&info.id.trial, &info.id.chair);
        let a = &opts.alarms;
        let line = |rest: &str, names: Vec<String>, colors: Vec<Color>| {
            SeriesGroup::new(paths.at(rest), names, colors, Style::Line(1.5))
        };
        let level = |rest: &str, names: [String; 2], colors| {
            SeriesGroup::new(paths.at(rest), names.to_vec(), colors, Style::Line(1.0))
        };
        let w = a.strain_warning;
        let c = a.strain_critical;
        let strain_levels = SeriesGroup::new(
            paths.at("levels/strain"),
            vec![
                format!("warning +{w}"),
                format!("critical +{c}"),
                format!("warning −{w}"),
                format!("critical −{c}"),
            ],
            vec![
                warning_color(),
                critical_color(),
                warning_color(),
                critical_color(),
            ],
            Style::Line(1.0),
        );
        let chair_color = dashboard::palette(ordinal);
        Self {
            strain: line(
                "strain",
                vec![format!("abdomen–pelvis strain {}", paths.label)],
                vec![Color::from_rgb(0, 210, 255)],
            ),
            strain_col: info.schema.col_strain(),
            strain_ok: true,
            strain_pick: PeakPick::default(),
            peak_rel: line(
                "windows/peak_rel_m",
                info.schema.link_names.iter().map(|l| pretty(l)).collect(),
                (0..info.schema.n_links()).map(dashboard::palette).collect(),
            ),
            peak_strain: line(
                "windows/peak_strain",
                vec![format!("{} peak strain", paths.label)],
                vec![chair_color],
            ),
            levels: [
                strain_levels,
                level(
                    "levels/vdv_m_s1_75",
                    [
                        format!("EU action {}", a.vdv_action_m_s1_75),
                        format!("EU limit {}", a.vdv_limit_m_s1_75),
                    ],
                    vec![warning_color(), critical_color()],
                ),
                level(
                    "levels/a8_m_s2",
                    [
                        format!("EU action {}", a.a8_action_m_s2),
                        format!("EU limit {}", a.a8_limit_m_s2),
                    ],
                    vec![warning_color(), critical_color()],
                ),
                level(
                    "levels/peak_strain",
                    [format!("warning {w}"), format!("critical {c}")],
                    vec![warning_color(), critical_color()],
                ),
            ],
            exposure: Vec::new(),
            response: Vec::new(),
            side: opts
                .side_view
                .then(|| side_view::SideView::new(&info.schema)),
            scalar_stride: stride(info.dt_s, opts.decimate_to_hz),
            side_stride: stride(info.dt_s, opts.side_view_hz),
            next_row: 0,
            last_t_s: 0.0,
            pending_rows: 0,
            batch_rows: if viewer { 1 } else { SCALAR_BATCH_ROWS },
            paths,
        }
    }

    /// Queues the levels at `t_s` (the lines span the stream: its first sample and every
    /// window's end).
    fn queue_levels(&mut self, opts: &RerunOptions, t_s: f64) {
        let a = &opts.alarms;
        let (w, c) = (a.strain_warning, a.strain_critical);
        self.levels[0].push(t_s, &[w, c, -w, -c]);
        self.levels[1].push(t_s, &[a.vdv_action_m_s1_75, a.vdv_limit_m_s1_75]);
        self.levels[2].push(t_s, &[a.a8_action_m_s2, a.a8_limit_m_s2]);
        self.levels[3].push(t_s, &[w, c]);
    }

    fn explicit_groups(&mut self) -> impl Iterator<Item = &mut SeriesGroup> {
        [&mut self.strain, &mut self.peak_rel, &mut self.peak_strain]
            .into_iter()
            .chain(self.levels.iter_mut())
            .chain(self.exposure.iter_mut())
    }

    fn send_pending(&mut self, rec: &RecordingStream) -> Result<(), rerun::RecordingStreamError> {
        for g in &mut self.response {
            g.send(rec)?;
        }
        for g in self.explicit_groups() {
            g.send(rec)?;
        }
        self.pending_rows = 0;
        let base = self.paths.base.clone();
        if let Some(side) = self.side.as_mut() {
            let f = std::mem::take(&mut side.pending);
            let frames = f.t_s.len();
            if frames > 0 {
                let nm = side.layout.rest.len();
                let nl = side.layout.ends.len();
                let time = || TimeColumn::new_duration_secs(TIMELINE, f.t_s.iter().copied());
                rec.send_columns(
                    format!("{base}/side_view/masses"),
                    [time()],
                    Boxes2D::update_fields()
                        .with_centers(f.centers)
                        .columns(std::iter::repeat_n(nm, frames))?,
                )?;
                rec.send_columns(
                    format!("{base}/side_view/links"),
                    [time()],
                    LineStrips2D::new(f.strips)
                        .with_colors(f.colors)
                        .columns(std::iter::repeat_n(nl, frames))?,
                )?;
                rec.send_columns(
                    format!("{base}/side_view/road"),
                    [time()],
                    LineStrips2D::new(f.road).columns(std::iter::repeat_n(2, frames))?,
                )?;
            }
        }
        Ok(())
    }

    /// The response groups of `schema`, leaving out series whose values in `first` are
    /// all NaN, and their static styles.
    fn build_response_groups(
        &mut self,
        first: &ResponseChunk,
        rec: &RecordingStream,
    ) -> Result<(), rerun::RecordingStreamError> {
        let s = &first.schema;
        let has_data = |c: usize| first.column(c).iter().any(|v| !v.is_nan());
        let p = &self.paths;
        let mut groups = vec![
            SeriesGroup::new(
                p.at("road"),
                vec!["front".into(), "rear".into()],
                vec![
                    Color::from_rgb(170, 170, 170),
                    Color::from_rgb(90, 170, 255),
                ],
                Style::Line(1.5),
            )
            .with_cols(vec![ResponseSchema::COL_FRONT, ResponseSchema::COL_REAR]),
        ];
        let quantities: [(&str, ColumnOf); 3] = [
            ("disp_m", ResponseSchema::col_disp),
            ("vel_m_s", ResponseSchema::col_vel),
            ("acc_m_s2", ResponseSchema::col_acc),
        ];
        for (q, col) in quantities {
            for group in dashboard::MASS_GROUPS {
                let members: Vec<usize> = (0..s.n_masses())
                    .filter(|&i| dashboard::mass_group(&s.mass_names[i]) == group)
                    .filter(|&i| has_data(col(s, i)))
                    .collect();
                if members.is_empty() {
                    continue;
                }
                groups.push(
                    SeriesGroup::new(
                        p.at(&format!("body/{q}/{group}")),
                        members.iter().map(|&i| pretty(&s.mass_names[i])).collect(),
                        members
                            .iter()
                            .map(|&i| dashboard::mass_color(&s.mass_names[i], i))
                            .collect(),
                        Style::Line(1.5),
                    )
                    .with_cols(members.iter().map(|&i| col(s, i)).collect()),
                );
            }
        }
        // Measured channels: points in their mass's colour, beside its prediction.
        for group in dashboard::MASS_GROUPS {
            let measured: Vec<(usize, usize)> = s
                .columns
                .iter()
                .enumerate()
                .filter_map(|(c, name)| {
                    let i = s.mass_index(measured_mass(name)?)?;
                    (dashboard::mass_group(&s.mass_names[i]) == group && has_data(c))
                        .then_some((c, i))
                })
                .collect();
            if measured.is_empty() {
                continue;
            }
            groups.push(
                SeriesGroup::new(
                    p.at(&format!("body/acc_m_s2/{group}/measured")),
                    measured
                        .iter()
                        .map(|&(_, i)| format!("{} measured", pretty(&s.mass_names[i])))
                        .collect(),
                    measured
                        .iter()
                        .map(|&(_, i)| dashboard::mass_color(&s.mass_names[i], i))
                        .collect(),
                    Style::Points,
                )
                .with_cols(measured.iter().map(|&(c, _)| c).collect()),
            );
        }
        for group in ["body", "chair"] {
            let members: Vec<usize> = (0..s.n_links())
                .filter(|&j| dashboard::link_group(&s.link_names[j]) == group)
                .filter(|&j| has_data(s.col_link(j)))
                .collect();
            if members.is_empty() {
                continue;
            }
            groups.push(
                SeriesGroup::new(
                    p.at(&format!("links/rel_m/{group}")),
                    members.iter().map(|&j| pretty(&s.link_names[j])).collect(),
                    members.iter().map(|&j| dashboard::palette(j)).collect(),
                    Style::Line(1.5),
                )
                .with_cols(members.iter().map(|&j| s.col_link(j)).collect()),
            );
        }
        for g in &groups {
            g.log_style(rec)?;
        }
        self.response = groups;
        self.strain_ok = has_data(self.strain_col);
        if self.strain_ok {
            self.strain.log_style(rec)?;
        }
        for g in [&self.peak_rel, &self.peak_strain]
            .into_iter()
            .chain(self.levels.iter())
        {
            g.log_style(rec)?;
        }
        Ok(())
    }

    fn log_static(
        &self,
        rec: &RecordingStream,
        info: &StreamInfo,
        opts: &RerunOptions,
    ) -> Result<(), rerun::RecordingStreamError> {
        let a = &opts.alarms;
        let doc = format!(
            "# {trial} / {chair}\n\nSource: `{src}`  \nSample interval: {dt} s  \nwheelvib {ver}\n\n\
             Alarm levels: strain warning {sw}, critical {sc}; VDV action {va}, limit {vl} m/s^1.75; \
             projected A(8) action {aa}, limit {al} m/s² (EU 2002/44/EC).  \n\
             Side view: motion relative to the road magnified ×{k}, compressed to at most \
             ±{cap} m drawn; plots decimated to {hz} Hz (Parquet keeps every sample).\n\n## Model parameters\n\n```toml\n{toml}\n```\n",
            trial = info.id.trial,
            chair = info.id.chair,
            src = info.source,
            dt = info.dt_s,
            ver = env!("CARGO_PKG_VERSION"),
            sw = a.strain_warning,
            sc = a.strain_critical,
            va = a.vdv_action_m_s1_75,
            vl = a.vdv_limit_m_s1_75,
            aa = a.a8_action_m_s2,
            al = a.a8_limit_m_s2,
            k = opts.disp_scale,
            cap = side_view::OFFSET_CAP_M,
            hz = opts.decimate_to_hz,
            toml = info.params_toml,
        );
        let base = &self.paths.base;
        rec.log_static(
            format!("{base}/model"),
            &TextDocument::new(doc).with_media_type(MediaType::markdown()),
        )?;
        if let Some(side) = &self.side {
            let lay = &side.layout;
            rec.log_static(
                format!("{base}/side_view/masses"),
                &Boxes2D::update_fields()
                    .with_half_sizes(lay.half.iter().copied())
                    .with_colors([Color::from_rgb(110, 130, 160)]),
            )?;
            rec.log_static(
                format!("{base}/side_view/links"),
                &LineStrips2D::update_fields().with_radii([0.007f32]),
            )?;
            rec.log_static(
                format!("{base}/side_view/road"),
                &LineStrips2D::update_fields()
                    .with_colors([Color::from_rgb(200, 200, 200)])
                    .with_radii([0.006f32]),
            )?;
            rec.log_static(format!("{base}/side_view/labels"), &lay.labels())?;
            rec.log_static(
                format!("{base}/side_view/leaders"),
                &LineStrips2D::new(lay.leaders())
                    .with_colors([Color::from_rgb(80, 80, 80)])
                    .with_radii([0.0015f32]),
            )?;
            let legend = side_view::legend(a.strain_warning, a.strain_critical);
            rec.log_static(
                format!("{base}/side_view/legend"),
                &LineStrips2D::new(legend.swatches)
                    .with_colors(legend.colors)
                    .with_radii([legend.radius]),
            )?;
            let (at, text): (Vec<_>, Vec<_>) = legend.labels.into_iter().unzip();
            rec.log_static(
                format!("{base}/side_view/legend_labels"),
                &Points2D::new(at)
                    .with_labels(text)
                    .with_radii([0.002f32])
                    .with_colors([Color::from_rgb(220, 220, 220)])
                    .with_show_labels(true),
            )?;
        }
        Ok(())
    }

    /// Queues a chunk's decimated rows; true when a batch is due to be sent.
    fn log_chunk(
        &mut self,
        rec: &RecordingStream,
        chunk: &ResponseChunk,
        opts: &RerunOptions,
    ) -> Result<bool, rerun::RecordingStreamError> {
        let n = chunk.len();
        let first = self.next_row;
        self.next_row += n as u64;
        if n == 0 {
            return Ok(false);
        }
        let t_all = chunk.t_s();
        if first == 0 {
            self.build_response_groups(chunk, rec)?;
            self.queue_levels(opts, t_all[0]);
        }
        self.last_t_s = t_all[n - 1];
        let pick = |stride: u64| -> Vec<usize> {
            let off = (stride - first % stride) % stride;
            (off as usize..n).step_by(stride as usize).collect()
        };
        let rows = pick(self.scalar_stride);
        for g in &mut self.response {
            g.t_s.extend(rows.iter().map(|&r| t_all[r]));
            for &r in &rows {
                g.values.extend(g.cols.iter().map(|&c| chunk.column(c)[r]));
            }
        }
        let strain = chunk.column(self.strain_col);
        let strain_ok = self.strain_ok;
        for (k, (&t, &v)) in t_all.iter().zip(strain).enumerate().filter(|_| strain_ok) {
            if let Some((t, v)) = self
                .strain_pick
                .push(first + k as u64, self.scalar_stride, t, v)
            {
                self.strain.push(t, &[v]);
            }
        }
        self.pending_rows += rows.len();
        if let Some(side) = self.side.as_mut() {
            let rows = pick(self.side_stride);
            side.queue(chunk, &rows, opts.disp_scale, opts.alarms.strain_critical);
        }
        Ok(self.pending_rows >= self.batch_rows)
    }

    /// Queues one window of running exposure: a row per quantity, a series per location.
    fn queue_exposure(
        &mut self,
        rec: &RecordingStream,
        rows: &[RunningExposure],
    ) -> Result<(), rerun::RecordingStreamError> {
        let Some(t_s) = rows.first().map(|r| r.t_s) else {
            return Ok(());
        };
        let locations: Vec<String> = rows.iter().map(|r| r.row.location.clone()).collect();
        if self.exposure.is_empty() {
            let colors: Vec<Color> = locations
                .iter()
                .enumerate()
                .map(|(i, l)| dashboard::mass_color(l, i))
                .collect();
            for q in dashboard::EXPOSURE {
                let g = SeriesGroup::new(
                    self.paths.at(&format!("exposure/{q}")),
                    locations.clone(),
                    colors.clone(),
                    Style::Line(2.0),
                );
                g.log_style(rec)?;
                self.exposure.push(g);
            }
        }
        let values = |f: fn(&RunningExposure) -> f64| -> Vec<f64> { rows.iter().map(f).collect() };
        let per_quantity: [Vec<f64>; 7] = [
            values(|r| r.running_rms_m_s2),
            values(|r| r.row.vdv_m_s1_75),
            values(|r| r.projected_a8_m_s2),
            values(|r| r.row.aw_m_s2),
            values(|r| r.row.mtvv_m_s2),
            values(|r| r.row.crest_factor),
            values(|r| r.row.a8_m_s2),
        ];
        for (g, v) in self.exposure.iter_mut().zip(per_quantity) {
            g.push(t_s, &v);
        }
        Ok(())
    }

    fn log_text(
        &self,
        rec: &RecordingStream,
        t_s: f64,
        text: String,
        level: &str,
    ) -> Result<(), rerun::RecordingStreamError> {
        let time = TimeColumn::new_duration_secs(TIMELINE, [t_s]);
        let cols = TextLog::new(text)
            .with_level(level)
            .columns_of_unit_batches()?;
        rec.send_columns(self.paths.at("alarms"), [time], cols)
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
        let (rec, s, _) = self.parts(id)?;
        s.queue_exposure(rec, rows).map_err(rerr(&target))?;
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
                    f.sync_all()
                        .map_err(|e| fail(SinkError::io(SINK, "fsync", tmp, e)))?;
                    fs::rename(tmp, final_path)
                        .map_err(|e| fail(SinkError::io(SINK, "rename", tmp, e)))?;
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
