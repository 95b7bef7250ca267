//! One stream's state in the Rerun sink ([`StreamState`]): its entity paths, the series
//! built from its schema, decimation, and what is queued for the next send.

use rerun::{
    Boxes2D, Color, LineStrips2D, MediaType, Points2D, RecordingStream, TextDocument, TextLog,
    TextLogLevel, TimeColumn,
};
use wheelvib_exposure::Axis;
use wheelvib_exposure::alarm::{RunningExposure, SpectrumRow};
use wheelvib_exposure::shock::{SD_GUIDANCE_MPA, Sex, dz_for_daily_sd_m_s2};
use wheelvib_solver::response::{ResponseChunk, ResponseSchema};

use super::dashboard::{Paths, critical_color, warning_color};
use super::field::FieldState;
use super::series::{BarSeries, PeakPick, SeriesGroup, Style};
use super::{RerunOptions, TIMELINE, dashboard, side_view};
use crate::StreamInfo;

/// Everything one stream has logged or is about to.
pub(super) struct StreamState {
    pub(super) paths: Paths,
    scalar_stride: u64,
    side_stride: u64,
    next_row: u64,
    pub(super) last_t_s: f64,
    /// The response-driven groups, built from the first chunk (series all NaN left out).
    pub(super) response: Vec<SeriesGroup>,
    pub(super) strain: SeriesGroup,
    pub(super) strain_col: usize,
    /// False when the strain is not solved (all NaN): not plotted.
    strain_ok: bool,
    pub(super) strain_pick: PeakPick,
    pub(super) peak_rel: SeriesGroup,
    pub(super) peak_strain: SeriesGroup,
    /// Level lines: ± strain, VDV, A(8), and the strain levels alone (for |strain| peaks).
    pub(super) levels: [SeriesGroup; 4],
    /// Level lines of the running ISO 2631-5 `Dz` at the seat: the `Dz` at which the day
    /// reaches each of [`SD_GUIDANCE_MPA`] (they move with the duration so far).
    pub(super) dz_levels: SeriesGroup,
    /// Per triaxial location: the Directive basis axis last reported.
    pub(super) basis: Vec<(String, Axis)>,
    /// Exposure groups (one per quantity, a series per location), built from the first
    /// running-exposure call.
    pub(super) exposure: Vec<SeriesGroup>,
    /// Spectra (`spectra/{window,record}/<channel>`), gathered like the series.
    pub(super) spectra: Vec<BarSeries>,
    pub(super) side: Option<side_view::SideView>,
    /// Decimated response rows gathered since the last send.
    pending_rows: usize,
    /// Decimated rows gathered before a send: [`SCALAR_BATCH_ROWS`] into a file, 1 (every
    /// window) to a live viewer, which should not trail by 20 s.
    batch_rows: usize,
    /// Measured channels per window, segments, the GPS route.
    pub(super) field: FieldState,
}

/// Decimated rows per stream gathered before one `send_columns` per entity. Every chunk adds
/// an entry to the `.rrd` footer's index, which Rerun keeps in memory until the file is
/// closed, so few large chunks keep memory flat over hours of data.
const SCALAR_BATCH_ROWS: usize = 2_000;

pub(super) fn stride(dt_s: f64, hz: f64) -> u64 {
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
    pub(super) fn new(
        info: &StreamInfo,
        opts: &RerunOptions,
        ordinal: usize,
        viewer: bool,
    ) -> Self {
        let drive = info
            .metadata
            .iter()
            .find(|(k, _)| k == "wheelvib.drive")
            .map(|(_, v)| v.as_str());
        let mut paths = Paths::new(&info.id.trial, &info.id.chair).driven(drive);
        paths.gps = info.schema.gps.len() >= 2;
        paths.measured = !info.schema.measured.is_empty() || paths.drive.is_some();
        paths.segments = info.metadata.iter().any(|(k, _)| k == crate::SEGMENTS_KEY);
        let field = FieldState::new(&info.schema, &paths);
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
            dz_levels: level(
                "levels/dz_m_s2",
                SD_GUIDANCE_MPA.map(|sd| format!("Sd {sd} MPa a day")),
                vec![warning_color(), critical_color()],
            ),
            basis: Vec::new(),
            exposure: Vec::new(),
            spectra: Vec::new(),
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
            field,
        }
    }

    /// Queues the levels at `t_s` (the lines span the stream: its first sample and every
    /// window's end).
    pub(super) fn queue_levels(&mut self, opts: &RerunOptions, t_s: f64) {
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
            .chain(std::iter::once(&mut self.dz_levels))
            .chain(self.exposure.iter_mut())
            .chain(self.field.groups())
    }

    pub(super) fn send_pending(
        &mut self,
        rec: &RecordingStream,
    ) -> Result<(), rerun::RecordingStreamError> {
        for g in &mut self.response {
            g.send(rec)?;
        }
        for g in self.explicit_groups() {
            g.send(rec)?;
        }
        self.send_spectra(rec)?;
        self.pending_rows = 0;
        self.field
            .send(rec, &self.paths, false, self.sends_every_window())?;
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

    /// Width of a spectrum's bars (x is log10 of the band centre: a third of an octave
    /// is 0.1).
    const BAR_WIDTH: f32 = 0.08;

    /// Queues a spectrum: a bar chart per channel, at the end of the window (or of the
    /// record) it covers; sent with the next batch.
    pub(super) fn queue_spectrum(&mut self, rows: &[SpectrumRow]) {
        let mut channels: Vec<(&str, Vec<&SpectrumRow>)> = Vec::new();
        for r in rows {
            let key = r.location.as_str();
            match channels.iter_mut().find(|(l, _)| *l == key) {
                Some((_, v)) => v.push(r),
                None => channels.push((key, vec![r])),
            }
        }
        for (location, bands) in channels {
            let Some(first) = bands.first() else {
                continue;
            };
            let scope = if first.window.is_some() {
                "window"
            } else {
                "record"
            };
            let path = self.paths.at(&format!("spectra/{scope}/{location}"));
            let x: Vec<f64> = bands.iter().map(|b| b.centre_hz.log10()).collect();
            let y: Vec<f64> = bands.iter().map(|b| b.rms_m_s2).collect();
            let series = match self.spectra.iter().position(|b| b.path == path) {
                Some(k) => &mut self.spectra[k],
                None => {
                    self.spectra.push(BarSeries::new(path));
                    let last = self.spectra.len() - 1;
                    &mut self.spectra[last]
                }
            };
            series.push(first.t_end_s, x, y);
        }
    }

    /// Sends the queued spectra.
    pub(super) fn send_spectra(
        &mut self,
        rec: &RecordingStream,
    ) -> Result<(), rerun::RecordingStreamError> {
        for b in &mut self.spectra {
            b.send(rec, Self::BAR_WIDTH)?;
        }
        Ok(())
    }

    /// Whether each batch is sent at once (a live viewer).
    pub(super) fn sends_every_window(&self) -> bool {
        self.batch_rows == 1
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
        self.field.log_styles(rec)?;
        self.response = groups;
        self.strain_ok = has_data(self.strain_col);
        if self.strain_ok {
            self.strain.log_style(rec)?;
        }
        for g in [&self.peak_rel, &self.peak_strain]
            .into_iter()
            .chain(self.levels.iter())
            .chain(std::iter::once(&self.dz_levels))
        {
            g.log_style(rec)?;
        }
        Ok(())
    }

    pub(super) fn log_static(
        &self,
        rec: &RecordingStream,
        info: &StreamInfo,
        opts: &RerunOptions,
    ) -> Result<(), rerun::RecordingStreamError> {
        let a = &opts.alarms;
        // A band-limited run (an acceleration record below 250 Hz) says so (nothing at full
        // band, so that document is as it always was).
        let meta = |key: &str| {
            info.metadata
                .iter()
                .find(|(k, _)| k == key)
                .map(|(_, v)| v.as_str())
        };
        let band = match (
            meta(crate::BAND_LIMIT_KEY),
            meta(crate::BAND_LIMIT_NOTE_KEY),
        ) {
            (Some(hz), Some(note)) => {
                format!("**Band-limited exposure** (band limit {hz} Hz): {note}.\n\n")
            }
            _ => String::new(),
        };
        let doc = format!(
            "# {trial} / {chair}\n\nSource: `{src}`  \nSample interval: {dt} s  \nwheelvib {ver}\n\n\
             Alarm levels: strain warning {sw}, critical {sc}; VDV action {va}, limit {vl} m/s^1.75; \
             projected A(8) action {aa}, limit {al} m/s² (EU 2002/44/EC).  \n\
             Side view: motion relative to the road magnified ×{k}, compressed to at most \
             ±{cap} m drawn; plots decimated to {hz} Hz (Parquet keeps every sample).\n\n{band}## Model parameters\n\n```toml\n{toml}\n```\n",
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
    pub(super) fn log_chunk(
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
        self.field.chunk(chunk);
        self.last_t_s = t_all[n - 1];
        let pick = |stride: u64| -> Vec<usize> {
            let off = (stride - first % stride) % stride;
            (off as usize..n).step_by(stride as usize).collect()
        };
        let rows = pick(self.scalar_stride);
        for g in &mut self.response {
            g.t_s.extend(rows.iter().map(|&r| t_all[r]));
            // Row-major values, filled a column at a time: one strided read of the chunk
            // at a time, which the prefetcher follows, instead of every column at once.
            let k = g.cols.len();
            if k == 0 {
                continue;
            }
            let base = g.values.len();
            g.values.resize(base + rows.len() * k, 0.0);
            let out = &mut g.values[base..];
            for (j, &c) in g.cols.iter().enumerate() {
                let col = chunk.column(c);
                for (dst, &r) in out.iter_mut().skip(j).step_by(k).zip(&rows) {
                    *dst = col[r];
                }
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

    /// Queues one window of running exposure: a row per quantity, a series per location;
    /// the seat's `Dz` level lines; and a line in the alarm log where a triaxial
    /// location's Directive basis axis is first known or changes.
    pub(super) fn queue_exposure(
        &mut self,
        rec: &RecordingStream,
        opts: &RerunOptions,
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
        let per_quantity: [Vec<f64>; 9] = [
            values(|r| r.running_rms_m_s2),
            values(|r| r.row.vdv_m_s1_75),
            values(|r| r.projected_a8_m_s2),
            values(|r| r.row.aw_m_s2),
            values(|r| r.row.mtvv_m_s2),
            values(|r| r.row.crest_factor),
            values(|r| r.row.a8_m_s2),
            values(|r| r.row.av_m_s2),
            values(|r| r.row.spinal.map_or(f64::NAN, |s| s.dz_m_s2)),
        ];
        for (g, v) in self.exposure.iter_mut().zip(per_quantity) {
            g.push(t_s, &v);
        }
        let seat = rows.iter().find(|r| r.row.location == "seat");
        if let Some((r, sp)) = seat.and_then(|r| Some((r, r.row.spinal?))) {
            // The occupant's mz where the row has Sd, else a male occupant's.
            let mz = match sp.sd_mpa {
                Some(sd) if sp.dzd_m_s2 > 0.0 && sd > 0.0 => sd / sp.dzd_m_s2,
                _ => Sex::Male.mz_mpa_per_m_s2(),
            };
            let daily_s = opts.alarms.daily_exposure_s;
            let levels =
                SD_GUIDANCE_MPA.map(|sd| dz_for_daily_sd_m_s2(sd, mz, daily_s, r.row.duration_s));
            if levels.iter().all(|v| v.is_finite()) {
                self.dz_levels.push(t_s, &levels);
            }
        }
        for r in rows {
            let row = &r.row;
            if row.aw_x_m_s2.is_none() && row.aw_y_m_s2.is_none() {
                continue;
            }
            let axis = row.a8_basis_axis;
            let known = self.basis.iter_mut().find(|(l, _)| *l == row.location);
            let text = match known {
                Some((_, last)) if *last == axis => continue,
                Some((_, last)) => {
                    let was = *last;
                    *last = axis;
                    format!(
                        "{} · {t_s:.2} s · {}: the A(8) basis is now the {} axis (was {}): the highest k·a_w so far",
                        self.paths.label,
                        row.location,
                        axis.as_str(),
                        was.as_str()
                    )
                }
                None => {
                    self.basis.push((row.location.clone(), axis));
                    format!(
                        "{} · {t_s:.2} s · {}: the A(8) basis is the {} axis (the highest k·a_w so far)",
                        self.paths.label,
                        row.location,
                        axis.as_str()
                    )
                }
            };
            self.log_text(rec, t_s, text, TextLogLevel::INFO)?;
        }
        Ok(())
    }

    pub(super) fn log_text(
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
