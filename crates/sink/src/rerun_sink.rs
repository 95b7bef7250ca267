//! Rerun output: a `.rrd` file, a live viewer, or memory.
//!
//! Entity tree, per stream (all temporal data on the `t_s` timeline, a duration in seconds;
//! no wall-clock timeline, so the same input gives the same recording):
//!
//! | path | archetype | content |
//! |---|---|---|
//! | `/<trial>/<chair>/model` | `TextDocument` (static) | the model parameters (TOML) and the stream's source |
//! | `/<trial>/<chair>/road` | `Scalars` ×2 | road height under the tyres: `front_m`, `rear_m` |
//! | `/<trial>/<chair>/body/disp_m`, `/body/vel_m_s`, `/body/acc_m_s2` | `Scalars` ×11 | one series per mass, named `<mass>_disp_m` … (model order) |
//! | `/<trial>/<chair>/links/rel_m` | `Scalars` ×13 | one series per link (`<link>_rel_m`: first-named mass minus second) |
//! | `/<trial>/<chair>/strain` | `Scalars` | abdomen–pelvis strain |
//! | `/<trial>/<chair>/windows/peak_rel_m` (×13), `/windows/peak_strain` | `Scalars` | per window, at its end time |
//! | `/<trial>/<chair>/exposure/<location>/<quantity>` | `Scalars` | `aw_m_s2`, `mtvv_m_s2`, `vdv_m_s1_75`, `crest_factor`, `a8_m_s2`, at the stream's last time |
//! | `/<trial>/<chair>/alarms` | `TextLog` | level `WARN` (warning) or `ERROR` (critical) |
//! | `/<trial>/<chair>/side_view/masses` | `Boxes2D` | one box per mass at (x, base + scale·disp) |
//! | `/<trial>/<chair>/side_view/links` | `LineStrips2D` | one segment per link, coloured by load |
//!
//! Each quantity is one entity holding a series per mass or link (one plot per quantity,
//! each series named and toggled in the legend), so a chair has 8 plotted entities rather
//! than 50: fewer, larger chunks to write and a viewer that stays responsive with hundreds
//! of chairs.
//!
//! Scalars are decimated to `decimate_to_hz` and the side view to `side_view_hz` (by keeping
//! every n-th sample, counted over the whole stream); Parquet keeps the full rate. Both are
//! gathered per stream and go out together, one `send_columns` call per entity, every
//! 2000 decimated rows (20 s of data at 100 Hz) and at the end of the stream into a file —
//! few large chunks keep the `.rrd` small and cheap to write (each chunk costs its own Arrow
//! schema and index entry) — and every window to a live viewer, which then trails by one
//! window.

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::path::{Path, PathBuf};

use rerun::{
    Boxes2D, Color, LineStrips2D, MediaType, RecordingStream, RecordingStreamBuilder, Scalars,
    SeriesLines, TextDocument, TextLog, TextLogLevel, TimeColumn,
};
use wheelvib_exposure::alarm::{Alarm, AlarmLevel, ExposureRow};
use wheelvib_solver::response::{ResponseChunk, ResponseSchema, WindowSummary};
use wheelvib_wire::stream::StreamId;

use crate::{Sink, SinkError, SinkReport, StreamInfo};

const SINK: &str = "rerun";
/// The timeline every temporal datum is logged on.
pub const TIMELINE: &str = "t_s";

/// Dashboard settings.
#[derive(Debug, Clone, PartialEq)]
pub struct RerunOptions {
    /// Rate of the scalar plots (Hz); 0 or less, or not finite, logs every sample.
    pub decimate_to_hz: f64,
    /// Draw the animated side view of the bodies.
    pub side_view: bool,
    /// Rate of the side view (Hz); same rules as `decimate_to_hz`.
    pub side_view_hz: f64,
    /// Side view: metres drawn per metre of displacement (so millimetres show).
    pub disp_scale: f64,
    /// Side view: strain drawn fully red (the links' colour scale for `abdomen_pelvis`).
    pub strain_critical: f64,
}

impl Default for RerunOptions {
    fn default() -> Self {
        Self {
            decimate_to_hz: 100.0,
            side_view: true,
            side_view_hz: 30.0,
            disp_scale: 20.0,
            strain_critical: 0.42,
        }
    }
}

enum Target {
    File {
        final_path: PathBuf,
        tmp: PathBuf,
    },
    Viewer {
        url: String,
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
    streams_begun: usize,
    response_rows: u64,
    rows_since_flush: u64,
    rrd_bytes: Option<Vec<u8>>,
    files: Vec<PathBuf>,
}

/// Response rows (over all streams) after which the sink waits for Rerun's writer to catch
/// up. Rerun queues logged chunks in an unbounded channel in front of its file/gRPC writer;
/// waiting here turns a slow writer into back-pressure on the pipeline instead of growing
/// memory.
const FLUSH_EVERY_ROWS: u64 = 20_000;

fn builder() -> RecordingStreamBuilder {
    RecordingStreamBuilder::new("wheelvib")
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
        // Fail early, with the path, if the folder is not writable.
        File::create(&tmp).map_err(|e| SinkError::io(SINK, "create", &tmp, e))?;
        let target = tmp.display().to_string();
        let rec = builder().save(&tmp).map_err(rerr(&target))?;
        Ok(Self::with(
            rec,
            Target::File {
                final_path: path.to_path_buf(),
                tmp,
            },
            opts,
        ))
    }

    /// Streams live to a running viewer over gRPC, e.g. `rerun+http://127.0.0.1:9876/proxy`
    /// (start it with `rerun`, version 0.36).
    pub fn connect(url: &str, opts: RerunOptions) -> Result<Self, SinkError> {
        let rec = builder().connect_grpc_opts(url).map_err(rerr(url))?;
        Ok(Self::with(
            rec,
            Target::Viewer {
                url: url.to_string(),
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
            streams_begun: 0,
            response_rows: 0,
            rows_since_flush: 0,
            rrd_bytes: None,
            files: Vec::new(),
        }
    }

    /// The encoded recording of a [`RerunSink::memory`] sink, once finished.
    pub fn rrd_bytes(&self) -> Option<&[u8]> {
        self.rrd_bytes.as_deref()
    }

    fn target_name(&self) -> String {
        match &self.target {
            Target::File { tmp, .. } => tmp.display().to_string(),
            Target::Viewer { url } => url.clone(),
            Target::Memory { .. } => "memory".into(),
        }
    }

    fn parts(
        &mut self,
        id: &StreamId,
    ) -> Result<(&RecordingStream, &mut StreamState, &RerunOptions), SinkError> {
        let Some(rec) = self.rec.as_ref() else {
            return Err(SinkError::Finished { sink: SINK });
        };
        let s = self
            .streams
            .get_mut(id)
            .ok_or_else(|| SinkError::UnknownStream {
                sink: SINK,
                id: id.clone(),
            })?;
        Ok((rec, s, &self.opts))
    }

    fn flush(&self) -> Result<(), SinkError> {
        if let Some(rec) = &self.rec {
            rec.flush_blocking().map_err(|e| SinkError::Rerun {
                target: self.target_name(),
                message: format!("flush: {e}"),
            })?;
        }
        Ok(())
    }
}

struct StreamState {
    base: String,
    schema: std::sync::Arc<ResponseSchema>,
    scalar_stride: u64,
    side_stride: u64,
    next_row: u64,
    last_t_s: f64,
    layout: Layout,
    /// Running peak |rel| per link, for the side view's colours.
    link_peak_m: Vec<f64>,
    /// The plotted entities, each with the scalars waiting to be sent: the response
    /// groups first, then [`WIN_PEAK`] and [`WIN_STRAIN`] positions from the end.
    series: Vec<SeriesGroup>,
    /// Decimated response rows in `pending`.
    pending_rows: usize,
    /// Side-view frames waiting to be sent with the scalars.
    pending_side: SideFrames,
    /// Decimated rows gathered before a send: [`SCALAR_BATCH_ROWS`] into a file, 1 (every
    /// window) to a live viewer, which should not trail by 20 s.
    batch_rows: usize,
}

/// One plotted entity holding several series (one Rerun `Scalars` instance per series,
/// named by `SeriesLines`), logged together: one chunk per batch for all of them.
struct SeriesGroup {
    path: String,
    names: Vec<String>,
    /// Response columns plotted (empty for the window series, queued explicitly).
    cols: Vec<usize>,
    t_s: Vec<f64>,
    /// Row-major: `names.len()` values per time.
    values: Vec<f64>,
}

impl SeriesGroup {
    fn new(path: String, names: Vec<String>, cols: Vec<usize>) -> Self {
        Self {
            path,
            names,
            cols,
            t_s: Vec::new(),
            values: Vec::new(),
        }
    }
}

/// Position from the end of `StreamState::series`: per-window peak |rel| of every link.
const WIN_PEAK: usize = 2;
/// Position from the end of `StreamState::series`: per-window peak strain.
const WIN_STRAIN: usize = 1;

/// Side-view frames gathered for one `send_columns` per entity (each frame is one time
/// point: `nm` boxes and `nl` line strips).
#[derive(Default)]
struct SideFrames {
    t_s: Vec<f64>,
    centers: Vec<[f32; 2]>,
    strips: Vec<Vec<[f32; 2]>>,
    colors: Vec<Color>,
}

/// Decimated rows per stream gathered before one `send_columns` per entity. Every chunk adds
/// an entry to the `.rrd` footer's index, which Rerun keeps in memory until the file is
/// closed, so few large chunks keep memory flat over hours of data.
const SCALAR_BATCH_ROWS: usize = 2_000;

impl StreamState {
    /// Queues one row of a window series (`from_end`: [`WIN_PEAK`] or [`WIN_STRAIN`]).
    fn queue_window(&mut self, from_end: usize, t_s: f64, v: &[f64]) {
        let n = self.series.len();
        if let Some(g) = n.checked_sub(from_end).and_then(|i| self.series.get_mut(i))
            && v.len() == g.names.len()
        {
            g.t_s.push(t_s);
            g.values.extend_from_slice(v);
        }
    }

    fn send_pending(&mut self, rec: &RecordingStream) -> Result<(), rerun::RecordingStreamError> {
        for g in &mut self.series {
            if g.t_s.is_empty() {
                continue;
            }
            let time = TimeColumn::new_duration_secs(TIMELINE, g.t_s.drain(..));
            let width = g.names.len();
            let rows = g.values.len() / width.max(1);
            rec.send_columns(
                g.path.as_str(),
                [time],
                Scalars::new(g.values.drain(..)).columns(std::iter::repeat_n(width, rows))?,
            )?;
        }
        self.pending_rows = 0;
        let side = std::mem::take(&mut self.pending_side);
        let frames = side.t_s.len();
        if frames > 0 {
            let (nm, nl) = (self.schema.n_masses(), self.schema.n_links());
            let time = || TimeColumn::new_duration_secs(TIMELINE, side.t_s.iter().copied());
            rec.send_columns(
                format!("{}/side_view/masses", self.base),
                [time()],
                Boxes2D::update_fields()
                    .with_centers(side.centers)
                    .columns(std::iter::repeat_n(nm, frames))?,
            )?;
            rec.send_columns(
                format!("{}/side_view/links", self.base),
                [time()],
                LineStrips2D::new(side.strips)
                    .with_colors(side.colors)
                    .columns(std::iter::repeat_n(nl, frames))?,
            )?;
        }
        Ok(())
    }
}

fn stride(dt_s: f64, hz: f64) -> u64 {
    if !(hz.is_finite() && hz > 0.0 && dt_s.is_finite() && dt_s > 0.0) {
        return 1;
    }
    let s = (1.0 / (dt_s * hz)).round();
    if s >= 1.0 { s as u64 } else { 1 }
}

/// Side-view layout: where each mass sits at rest, and what each link joins.
struct Layout {
    /// Rest position (x, y) of each mass (m, drawing units).
    rest: Vec<[f32; 2]>,
    half: Vec<[f32; 2]>,
    /// Link endpoints: mass index, or `None` for the road under that tyre.
    ends: Vec<(Option<usize>, Option<usize>)>,
    /// For road ends: which mass touches it, and whether it is the front road.
    road_x: Vec<f32>,
    front: Vec<bool>,
}

fn rest_position(name: &str, i: usize) -> [f32; 2] {
    match name {
        "head" => [0.02, 1.30],
        "back" => [-0.16, 0.98],
        "torso" => [0.00, 1.02],
        "thorax" => [0.10, 0.92],
        "diaphragm" => [0.10, 0.82],
        "abdomen" => [0.10, 0.72],
        "pelvis" => [0.00, 0.60],
        "seat" => [0.00, 0.48],
        "suspension" => [0.00, 0.34],
        "front_tire" => [0.38, 0.10],
        "rear_tire" => [-0.26, 0.16],
        _ => [0.6 + 0.12 * i as f32, 0.5],
    }
}

impl Layout {
    fn new(schema: &ResponseSchema) -> Self {
        let masses = &schema.mass_names;
        let rest: Vec<[f32; 2]> = masses
            .iter()
            .enumerate()
            .map(|(i, m)| rest_position(m, i))
            .collect();
        let half = masses
            .iter()
            .map(|m| match m.as_str() {
                "torso" | "pelvis" => [0.08, 0.05],
                "suspension" => [0.22, 0.03],
                "front_tire" | "rear_tire" => [0.05, 0.05],
                _ => [0.05, 0.03],
            })
            .collect();
        let mut ends = Vec::new();
        let mut road_x = Vec::new();
        let mut front = Vec::new();
        for link in &schema.link_names {
            let (a, b) = split_link(link, masses);
            let touching = a.or(b);
            road_x.push(touching.map_or(0.0, |i| rest[i][0]));
            front.push(touching.is_some_and(|i| masses[i].starts_with("front")));
            ends.push((a, b));
        }
        Self {
            rest,
            half,
            ends,
            road_x,
            front,
        }
    }
}

/// Splits `<massA>_<massB>` (or `<mass>_road`) using the known mass names.
fn split_link(link: &str, masses: &[String]) -> (Option<usize>, Option<usize>) {
    for (i, a) in masses.iter().enumerate() {
        if let Some(rest) = link
            .strip_prefix(a.as_str())
            .and_then(|r| r.strip_prefix('_'))
        {
            if let Some(j) = masses.iter().position(|m| m == rest) {
                return (Some(i), Some(j));
            }
            if rest == "road" {
                return (Some(i), None);
            }
        }
    }
    (None, None)
}

/// Green → yellow → red for load 0 → 1 (clamped).
fn load_color(x: f64) -> Color {
    let x = if x.is_finite() {
        x.clamp(0.0, 1.0)
    } else {
        1.0
    };
    let (r, g) = if x < 0.5 {
        ((510.0 * x) as u8, 200)
    } else {
        (255, (200.0 * (2.0 - 2.0 * x)) as u8)
    };
    Color::from_rgb(r, g, 40)
}

fn series_color(k: usize) -> Color {
    const P: [(u8, u8, u8); 8] = [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (23, 190, 207),
    ];
    let (r, g, b) = P[k % P.len()];
    Color::from_rgb(r, g, b)
}

fn send_scalars(
    rec: &RecordingStream,
    path: &str,
    t: &[f64],
    v: &[f64],
) -> Result<(), rerun::RecordingStreamError> {
    if t.is_empty() {
        return Ok(());
    }
    let time = TimeColumn::new_duration_secs(TIMELINE, t.iter().copied());
    rec.send_columns(
        path,
        [time],
        Scalars::new(v.iter().copied()).columns_of_unit_batches()?,
    )
}

impl StreamState {
    /// The plotted entities of a stream's schema (see the module's entity tree).
    fn series_groups(base: &str, s: &ResponseSchema) -> Vec<SeriesGroup> {
        let masses = |suffix: &str| {
            s.mass_names
                .iter()
                .map(|m| format!("{m}_{suffix}"))
                .collect()
        };
        let nm = s.n_masses();
        let nl = s.n_links();
        vec![
            SeriesGroup::new(
                format!("{base}/road"),
                vec!["front_m".into(), "rear_m".into()],
                vec![ResponseSchema::COL_FRONT, ResponseSchema::COL_REAR],
            ),
            SeriesGroup::new(
                format!("{base}/body/disp_m"),
                masses("disp_m"),
                (0..nm).map(|i| s.col_disp(i)).collect(),
            ),
            SeriesGroup::new(
                format!("{base}/body/vel_m_s"),
                masses("vel_m_s"),
                (0..nm).map(|i| s.col_vel(i)).collect(),
            ),
            SeriesGroup::new(
                format!("{base}/body/acc_m_s2"),
                masses("acc_m_s2"),
                (0..nm).map(|i| s.col_acc(i)).collect(),
            ),
            SeriesGroup::new(
                format!("{base}/links/rel_m"),
                s.link_names.iter().map(|l| format!("{l}_rel_m")).collect(),
                (0..nl).map(|j| s.col_link(j)).collect(),
            ),
            SeriesGroup::new(
                format!("{base}/strain"),
                vec!["abdomen_pelvis_strain".into()],
                vec![s.col_strain()],
            ),
            SeriesGroup::new(
                format!("{base}/windows/peak_rel_m"),
                s.link_names
                    .iter()
                    .map(|l| format!("{l}_peak_rel_m"))
                    .collect(),
                Vec::new(),
            ),
            SeriesGroup::new(
                format!("{base}/windows/peak_strain"),
                vec!["abdomen_pelvis_peak_strain".into()],
                Vec::new(),
            ),
        ]
    }

    fn log_static(
        &self,
        rec: &RecordingStream,
        info: &StreamInfo,
        opts: &RerunOptions,
    ) -> Result<(), rerun::RecordingStreamError> {
        let doc = format!(
            "# {trial} / {chair}\n\nSource: `{src}`  \nSample interval: {dt} s  \nwheelvib {ver}\n\n## Model parameters\n\n```toml\n{toml}\n```\n",
            trial = info.id.trial,
            chair = info.id.chair,
            src = info.source,
            dt = info.dt_s,
            ver = env!("CARGO_PKG_VERSION"),
            toml = info.params_toml,
        );
        rec.log_static(
            format!("{}/model", self.base),
            &TextDocument::new(doc).with_media_type(MediaType::markdown()),
        )?;
        for g in &self.series {
            rec.log_static(
                g.path.as_str(),
                &SeriesLines::new()
                    .with_names(g.names.iter().cloned())
                    .with_colors((0..g.names.len()).map(series_color)),
            )?;
        }
        if opts.side_view {
            let labels: Vec<String> = self.schema.mass_names.clone();
            let colors: Vec<Color> = (0..labels.len())
                .map(|_| Color::from_rgb(120, 140, 170))
                .collect();
            rec.log_static(
                format!("{}/side_view/masses", self.base),
                &Boxes2D::update_fields()
                    .with_half_sizes(self.layout.half.iter().copied())
                    .with_labels(labels)
                    .with_colors(colors),
            )?;
        }
        Ok(())
    }

    fn log_chunk(
        &mut self,
        rec: &RecordingStream,
        chunk: &ResponseChunk,
        opts: &RerunOptions,
    ) -> Result<(), rerun::RecordingStreamError> {
        let n = chunk.len();
        let first = self.next_row;
        self.next_row += n as u64;
        if n == 0 {
            return Ok(());
        }
        let t_all = chunk.t_s();
        self.last_t_s = t_all[n - 1];
        let pick = |stride: u64| -> Vec<usize> {
            let off = (stride - first % stride) % stride;
            (off as usize..n).step_by(stride as usize).collect()
        };
        let rows = pick(self.scalar_stride);
        for g in self.series.iter_mut().filter(|g| !g.cols.is_empty()) {
            g.t_s.extend(rows.iter().map(|&r| t_all[r]));
            for &r in &rows {
                g.values.extend(g.cols.iter().map(|&c| chunk.column(c)[r]));
            }
        }
        self.pending_rows += rows.len();
        if opts.side_view {
            self.queue_side_view(chunk, &pick(self.side_stride), opts);
        }
        if self.pending_rows >= self.batch_rows {
            self.send_pending(rec)?;
        }
        Ok(())
    }

    /// Adds the side-view frames of `rows` to the pending batch (sent with the scalars).
    fn queue_side_view(&mut self, chunk: &ResponseChunk, rows: &[usize], opts: &RerunOptions) {
        if rows.is_empty() {
            return;
        }
        let s = self.schema.clone();
        let scale = opts.disp_scale;
        let nm = s.n_masses();
        let nl = s.n_links();
        // Running peaks over everything seen (all rows, not only the drawn ones).
        for j in 0..nl {
            let peak = chunk
                .column(s.col_link(j))
                .iter()
                .fold(0.0_f64, |a, v| a.max(v.abs()));
            self.link_peak_m[j] = self.link_peak_m[j].max(peak);
        }
        let side = &mut self.pending_side;
        let (centers, strips, colors) = (&mut side.centers, &mut side.strips, &mut side.colors);
        let strain_col = s.col_strain();
        for &r in rows {
            let pos: Vec<[f32; 2]> = (0..nm)
                .map(|i| {
                    let [x, y] = self.layout.rest[i];
                    [x, y + (scale * chunk.column(s.col_disp(i))[r]) as f32]
                })
                .collect();
            centers.extend_from_slice(&pos);
            for j in 0..nl {
                let road = |front: bool| {
                    let c = if front {
                        ResponseSchema::COL_FRONT
                    } else {
                        ResponseSchema::COL_REAR
                    };
                    [self.layout.road_x[j], (scale * chunk.column(c)[r]) as f32]
                };
                let (a, b) = self.layout.ends[j];
                let pa = a.map_or_else(|| road(self.layout.front[j]), |i| pos[i]);
                let pb = b.map_or_else(|| road(self.layout.front[j]), |i| pos[i]);
                strips.push(vec![pa, pb]);
                let load = if s.link_names[j] == "abdomen_pelvis" && opts.strain_critical > 0.0 {
                    chunk.column(strain_col)[r].abs() / opts.strain_critical
                } else if self.link_peak_m[j] > 0.0 {
                    chunk.column(s.col_link(j))[r].abs() / self.link_peak_m[j]
                } else {
                    0.0
                };
                colors.push(load_color(load));
            }
        }
        side.t_s.extend(rows.iter().map(|&r| chunk.t_s()[r]));
    }
}

impl Sink for RerunSink {
    fn name(&self) -> &str {
        SINK
    }

    fn begin_stream(&mut self, info: &StreamInfo) -> Result<(), SinkError> {
        let target = self.target_name();
        let Some(rec) = self.rec.as_ref() else {
            return Err(SinkError::Finished { sink: SINK });
        };
        if self.streams.contains_key(&info.id) {
            return Err(SinkError::DuplicateStream {
                sink: SINK,
                id: info.id.clone(),
            });
        }
        let base = format!("/{}/{}", info.id.trial, info.id.chair);
        let state = StreamState {
            series: StreamState::series_groups(&base, &info.schema),
            base,
            schema: info.schema.clone(),
            scalar_stride: stride(info.dt_s, self.opts.decimate_to_hz),
            side_stride: stride(info.dt_s, self.opts.side_view_hz),
            next_row: 0,
            last_t_s: 0.0,
            layout: Layout::new(&info.schema),
            link_peak_m: vec![0.0; info.schema.n_links()],
            pending_rows: 0,
            pending_side: SideFrames::default(),
            batch_rows: match self.target {
                Target::Viewer { .. } => 1,
                Target::File { .. } | Target::Memory { .. } => SCALAR_BATCH_ROWS,
            },
        };
        state
            .log_static(rec, info, &self.opts)
            .map_err(rerr(&target))?;
        self.streams.insert(info.id.clone(), state);
        self.streams_begun += 1;
        Ok(())
    }

    fn response(&mut self, id: &StreamId, chunk: &ResponseChunk) -> Result<(), SinkError> {
        let target = self.target_name();
        let (rec, s, opts) = self.parts(id)?;
        if chunk.columns.len() != s.schema.columns.len()
            || chunk.columns.iter().any(|c| c.len() != chunk.len())
        {
            return Err(SinkError::BadChunk {
                sink: SINK,
                id: id.clone(),
                message: "chunk does not match the stream's schema".into(),
            });
        }
        s.log_chunk(rec, chunk, opts).map_err(rerr(&target))?;
        self.response_rows += chunk.len() as u64;
        self.rows_since_flush += chunk.len() as u64;
        if self.rows_since_flush >= FLUSH_EVERY_ROWS {
            self.rows_since_flush = 0;
            self.flush()?;
        }
        Ok(())
    }

    fn window(&mut self, id: &StreamId, w: &WindowSummary) -> Result<(), SinkError> {
        let target = self.target_name();
        let (rec, s, _) = self.parts(id)?;
        let _ = (rec, &target);
        s.queue_window(WIN_PEAK, w.t_end_s, &w.link_peak_rel_m);
        s.queue_window(WIN_STRAIN, w.t_end_s, &[w.abdomen_pelvis_peak_strain]);
        Ok(())
    }

    fn alarm(&mut self, id: &StreamId, a: &Alarm) -> Result<(), SinkError> {
        let target = self.target_name();
        let (rec, s, _) = self.parts(id)?;
        let level = match a.level {
            AlarmLevel::Warning => TextLogLevel::WARN,
            AlarmLevel::Critical => TextLogLevel::ERROR,
        };
        let text = format!(
            "[{}] {}: {} (value {}, threshold {})",
            a.level.as_str(),
            a.kind,
            a.message,
            a.value,
            a.threshold
        );
        let time = TimeColumn::new_duration_secs(TIMELINE, [a.t_s]);
        let cols = TextLog::new(text)
            .with_level(level)
            .columns_of_unit_batches()
            .map_err(|e| SinkError::Rerun {
                target: target.clone(),
                message: e.to_string(),
            })?;
        rec.send_columns(format!("{}/alarms", s.base), [time], cols)
            .map_err(rerr(&target))
    }

    fn exposure(&mut self, id: &StreamId, rows: &[ExposureRow]) -> Result<(), SinkError> {
        let target = self.target_name();
        let (rec, s, _) = self.parts(id)?;
        let t = [s.last_t_s];
        let go = || -> Result<(), rerun::RecordingStreamError> {
            for r in rows {
                let base = format!("{}/exposure/{}", s.base, r.location);
                for (q, v) in [
                    ("aw_m_s2", r.aw_m_s2),
                    ("mtvv_m_s2", r.mtvv_m_s2),
                    ("vdv_m_s1_75", r.vdv_m_s1_75),
                    ("crest_factor", r.crest_factor),
                    ("a8_m_s2", r.a8_m_s2),
                ] {
                    send_scalars(rec, &format!("{base}/{q}"), &t, &[v])?;
                }
            }
            Ok(())
        };
        go().map_err(rerr(&target))
    }

    fn end_stream(&mut self, id: &StreamId, complete: bool) -> Result<(), SinkError> {
        let target = self.target_name();
        let (rec, s, _) = self.parts(id)?;
        s.send_pending(rec).map_err(rerr(&target))?;
        if !complete {
            let time = TimeColumn::new_duration_secs(TIMELINE, [s.last_t_s]);
            let cols = TextLog::new("stream ended incomplete: what arrived is kept")
                .with_level(TextLogLevel::ERROR)
                .columns_of_unit_batches()
                .map_err(|e| SinkError::Rerun {
                    target: target.clone(),
                    message: e.to_string(),
                })?;
            rec.send_columns(format!("{}/alarms", s.base), [time], cols)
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
            self.flush()?;
            // Dropping the last handle closes the sink (the file writer thread joins).
            if let Some(rec) = self.rec.take() {
                drop(rec);
            }
            match &self.target {
                Target::File { final_path, tmp } => {
                    let f = File::open(tmp).map_err(|e| SinkError::io(SINK, "open", tmp, e))?;
                    f.sync_all()
                        .map_err(|e| SinkError::io(SINK, "fsync", tmp, e))?;
                    fs::rename(tmp, final_path)
                        .map_err(|e| SinkError::io(SINK, "rename", tmp, e))?;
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
                Target::Viewer { .. } => {}
            }
        }
        Ok(SinkReport {
            sink: SINK.into(),
            streams: self.streams_begun,
            response_rows: self.response_rows,
            files: self.files.clone(),
            ..SinkReport::default()
        })
    }
}

#[cfg(test)]
mod tests;
