//! Plotted series: groups of scalar series logged together ([`SeriesGroup`]) and the peak
//! kept per decimation bucket ([`PeakPick`]).

use std::sync::Arc;

use rerun::components::MarkerShape;
use rerun::external::arrow::array::Float64Array;
use rerun::{
    BarChart, Color, RecordingStream, Scalars, SerializedComponentBatch, SeriesLines, SeriesPoints,
    TimeColumn,
};

use super::TIMELINE;

/// How a series group is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Style {
    /// Lines of this width (ui points).
    Line(f32),
    /// Points (measured channels).
    Points,
}

/// One plotted entity holding several series (one Rerun `Scalars` instance per series,
/// named by `SeriesLines` / `SeriesPoints`), logged together: one chunk per batch.
pub(super) struct SeriesGroup {
    pub(super) path: String,
    pub(super) names: Vec<String>,
    pub(super) colors: Vec<Color>,
    pub(super) style: Style,
    /// Response columns plotted (empty for the series queued explicitly).
    pub(super) cols: Vec<usize>,
    pub(super) t_s: Vec<f64>,
    /// Row-major: `names.len()` values per time.
    pub(super) values: Vec<f64>,
}

impl SeriesGroup {
    pub(super) fn new(path: String, names: Vec<String>, colors: Vec<Color>, style: Style) -> Self {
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
    pub(super) fn with_cols(mut self, cols: Vec<usize>) -> Self {
        self.cols = cols;
        self
    }
    /// Queues one row (ignored unless it has a value per series).
    pub(super) fn push(&mut self, t_s: f64, v: &[f64]) {
        if v.len() == self.names.len() {
            self.t_s.push(t_s);
            self.values.extend_from_slice(v);
        }
    }
    pub(super) fn log_style(
        &self,
        rec: &RecordingStream,
    ) -> Result<(), rerun::RecordingStreamError> {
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
    pub(super) fn send(
        &mut self,
        rec: &RecordingStream,
    ) -> Result<(), rerun::RecordingStreamError> {
        if self.t_s.is_empty() {
            return Ok(());
        }
        let time = TimeColumn::new_duration_secs(TIMELINE, self.t_s.drain(..));
        let width = self.names.len();
        let rows = self.values.len() / width.max(1);
        // The values as they are, one Float64 array (the `Scalar` component's type), cut
        // into rows of `width`: what `Scalars::new(values).columns(..)` sends, without
        // serializing the values one by one.
        let values = Float64Array::from(std::mem::take(&mut self.values));
        let batch = SerializedComponentBatch::new(Arc::new(values), Scalars::descriptor_scalars());
        rec.send_columns(
            self.path.as_str(),
            [time],
            [batch.partitioned(std::iter::repeat_n(width, rows))?],
        )
    }
}

/// One bar-chart entity (a spectrum) whose charts are gathered and sent together: one
/// chunk per batch instead of one logged chart, each through Rerun's batcher, per window.
pub(super) struct BarSeries {
    pub(super) path: String,
    t_s: Vec<f64>,
    values: Vec<Vec<f64>>,
    abscissa: Vec<Vec<f64>>,
}

impl BarSeries {
    pub(super) fn new(path: String) -> Self {
        Self {
            path,
            t_s: Vec::new(),
            values: Vec::new(),
            abscissa: Vec::new(),
        }
    }
    /// Queues the chart of bars `values` at `abscissa`, at `t_s`.
    pub(super) fn push(&mut self, t_s: f64, abscissa: Vec<f64>, values: Vec<f64>) {
        self.t_s.push(t_s);
        self.abscissa.push(abscissa);
        self.values.push(values);
    }
    /// Sends the queued charts: values and abscissa per time, and the bars' widths (as
    /// many as the chart has bars).
    pub(super) fn send(
        &mut self,
        rec: &RecordingStream,
        width: f32,
    ) -> Result<(), rerun::RecordingStreamError> {
        if self.t_s.is_empty() {
            return Ok(());
        }
        let bars: Vec<usize> = self.values.iter().map(Vec::len).collect();
        let time = || TimeColumn::new_duration_secs(TIMELINE, self.t_s.iter().copied());
        rec.send_columns(
            self.path.as_str(),
            [time()],
            BarChart::update_fields()
                .with_many_values(self.values.drain(..))
                .with_many_abscissa(self.abscissa.drain(..))
                .columns_of_unit_batches()?,
        )?;
        rec.send_columns(
            self.path.as_str(),
            [time()],
            BarChart::update_fields()
                .with_widths(std::iter::repeat_n(width, bars.iter().sum()))
                .columns(bars)?,
        )?;
        self.t_s.clear();
        Ok(())
    }
}

/// The strain's peak-preserving decimation: of each `stride` samples (counted over the
/// stream) the one with the largest |strain| is kept.
#[derive(Default)]
pub(super) struct PeakPick {
    pub(super) block: Option<u64>,
    best: Option<(f64, f64)>,
}

impl PeakPick {
    /// Feeds sample `row` (stream index); returns a finished block's pick.
    pub(super) fn push(&mut self, row: u64, stride: u64, t_s: f64, v: f64) -> Option<(f64, f64)> {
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
    pub(super) fn take(&mut self) -> Option<(f64, f64)> {
        self.block = None;
        self.best.take()
    }
}
