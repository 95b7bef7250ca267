//! Where solver results go: Parquet files, a Rerun recording, Zenoh, or memory.
//!
//! The pipeline pushes every stream's results into a [`Sink`]: first
//! [`Sink::begin_stream`] with a [`StreamInfo`], then any number of
//! [`Sink::response`], [`Sink::window`], [`Sink::alarm`] and [`Sink::exposure`] calls,
//! then [`Sink::end_stream`]. [`Sink::finish`] flushes and closes whatever is still open
//! (the shutdown path). The solver never learns which sinks exist.
//!
//! - [`ParquetSink`]: the four hive-partitioned tables of `docs/outputs.md`, complete or absent.
//! - [`RerunSink`]: a `.rrd` file, a live viewer, or memory; columns sent in batches.
//! - [`ZenohSink`]: response chunks as Arrow IPC and alarms as JSON on the stream's keys.
//! - [`MemorySink`]: records everything, for tests.
//! - [`FanOut`]: one run feeding several sinks, each with its own failure policy.
//!
//! ```
//! use std::sync::Arc;
//! use wheelvib_sink::{FanOut, MemorySink, OnError, Sink, StreamInfo};
//! use wheelvib_solver::response::{ResponseChunk, ResponseSchema};
//! use wheelvib_wire::stream::StreamId;
//!
//! let schema = Arc::new(ResponseSchema::new(vec!["seat".into()], vec!["seat_road".into()]));
//! let id = StreamId::new("t1", "c1").unwrap();
//! let info = StreamInfo {
//!     id: id.clone(),
//!     schema: schema.clone(),
//!     dt_s: 0.01,
//!     params_toml: String::new(),
//!     source: "example".into(),
//!     metadata: Vec::new(),
//! };
//! let memory = MemorySink::new();
//! let mut fan = FanOut::new();
//! fan.add(Box::new(memory.clone()), OnError::Stop);
//! fan.begin_stream(&info).unwrap();
//! fan.response(&id, &ResponseChunk::with_capacity(schema, 0)).unwrap();
//! fan.end_stream(&id, true).unwrap();
//! fan.finish().unwrap();
//! assert_eq!(memory.recorded().streams.len(), 1);
//! ```

mod error;
mod fanout;
mod guard;
mod memory;
pub mod parquet;
pub mod rerun_sink;
pub mod shutdown;
pub mod units;
mod writeback;
pub mod zenoh_sink;

use std::sync::Arc;

use wheelvib_exposure::alarm::{Alarm, ExposureRow, RunningExposure, SpectrumRow};
use wheelvib_exposure::segment::SegmentRow;
use wheelvib_solver::response::{ResponseChunk, ResponseSchema, WindowSummary};
use wheelvib_wire::stream::StreamId;

pub use error::{SinkError, error_chain};

/// Stream metadata key of a run whose exposure weighting was band-limited (an
/// acceleration record sampled below 250 Hz): the upper band limit in Hz (e.g. `40.0`).
/// Absent at full band. The Parquet sink adds the `exposure` table's `band_limit_hz`
/// column exactly when it is present.
pub const BAND_LIMIT_KEY: &str = "wheelvib.band_limit_hz";

/// Stream metadata key of a stream that has segments (events, automatic segmentation):
/// the names of its tag columns, comma-separated (empty without tags). The Parquet sink
/// writes the `segments` table exactly for the streams that carry it.
pub const SEGMENTS_KEY: &str = "wheelvib.segment_tags";

/// Stream metadata key of the human note that goes with [`BAND_LIMIT_KEY`] (weighted
/// metrics cover 0.4–f2' Hz only: not an ISO 8041-conforming figure).
pub const BAND_LIMIT_NOTE_KEY: &str = "wheelvib.band_limit_note";

/// The note of [`BAND_LIMIT_NOTE_KEY`] for a band limit of `band_limit_hz`.
pub fn band_limit_note(band_limit_hz: f64) -> String {
    format!(
        "weighted metrics (a_w, MTVV, VDV, crest factor, A(8)) cover 0.4-{band_limit_hz} Hz \
         only, the band a record sampled at {fs} Hz carries (the full ISO 2631-1 band \
         0.4-100 Hz needs 250 Hz): not an ISO 8041-conforming figure",
        fs = 2.5 * band_limit_hz
    )
}
pub use fanout::{DroppedSink, FanOut, OnError};
pub use memory::{MemorySink, Recorded, RecordedStream};
pub use parquet::{
    Decimation, DecimationMode, ParquetCompression, ParquetOptions, ParquetSink, TableName,
    TableSet,
};
pub use rerun_sink::{RerunOptions, RerunSink, ViewerWait, viewer_waits};
pub use zenoh_sink::{ZenohOptions, ZenohSink};

/// Everything a sink needs to know about a stream before its first row.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamInfo {
    /// Which trial and chair.
    pub id: StreamId,
    /// Column layout of the stream's response chunks.
    pub schema: Arc<ResponseSchema>,
    /// Sample interval (s).
    pub dt_s: f64,
    /// The model parameters in force, as TOML text (written into file metadata).
    pub params_toml: String,
    /// Where the input came from: a file path or a Zenoh key.
    pub source: String,
    /// Further facts about the input, as `(key, value)` pairs for file metadata (e.g.
    /// `wheelvib.drive`, the offsets removed from acceleration channels).
    pub metadata: Vec<(String, String)>,
}

/// What a sink reports when it finishes.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SinkReport {
    /// Sink name (`parquet`, `rerun`, `zenoh`, `memory`, `fanout`).
    pub sink: String,
    /// Streams begun.
    pub streams: usize,
    /// Response rows accepted.
    pub response_rows: u64,
    /// Files written and renamed into place (Parquet parts, the `.rrd`).
    pub files: Vec<std::path::PathBuf>,
    /// Sinks that failed and were dropped (only from a [`FanOut`]).
    pub dropped: Vec<DroppedSink>,
    /// Reports of the sinks behind a [`FanOut`].
    pub children: Vec<SinkReport>,
    /// What the user should know that is not an error (e.g. a viewer that did not take the
    /// last data while the run was stopping).
    pub notes: Vec<String>,
}

/// A destination for one run's results. Synchronous: the pipeline runs each sink on its own
/// blocking thread fed by a bounded channel.
///
/// Calls for one stream arrive in order: `begin_stream`, data, `end_stream`. Calls for
/// different streams may interleave.
///
/// Files are complete or absent: a sink dropped without a successful [`Sink::finish`] (it
/// failed, or the run stopped on another sink's error) removes the files it still has in
/// progress. No call blocks without bound: a sink waiting on something outside the
/// process (a viewer) gives up after a documented timeout.
pub trait Sink: Send {
    /// Short name for reports and errors.
    fn name(&self) -> &str;
    /// Whether the sink reads the response chunks' columns ([`Sink::response`]: the
    /// `response` table, the dashboard's time series, published results). When no sink of
    /// a run does, the solver skips the columns only a sink would read (the stage's own
    /// outputs are unchanged). Default: true.
    fn reads_response(&self) -> bool {
        true
    }
    /// A new stream starts. Sinks create folders/files here so that a run fails early.
    fn begin_stream(&mut self, info: &StreamInfo) -> Result<(), SinkError>;
    /// Consecutive response rows of a stream.
    fn response(&mut self, id: &StreamId, chunk: &ResponseChunk) -> Result<(), SinkError>;
    /// One solver window's summary.
    fn window(&mut self, id: &StreamId, w: &WindowSummary) -> Result<(), SinkError>;
    /// One raised alarm.
    fn alarm(&mut self, id: &StreamId, a: &Alarm) -> Result<(), SinkError>;
    /// Exposure rows (one per location) of a stream.
    fn exposure(&mut self, id: &StreamId, rows: &[ExposureRow]) -> Result<(), SinkError>;
    /// Every exposure location's running exposure at the end of a window (one call per
    /// window, after its alarms). Sinks without a use for it need not implement it.
    fn running_exposure(
        &mut self,
        id: &StreamId,
        rows: &[RunningExposure],
    ) -> Result<(), SinkError> {
        let _ = (id, rows);
        Ok(())
    }
    /// One-third-octave spectrum rows: each window's (one call per window, after its
    /// running exposure), then the whole record's (at the end, after the exposure rows).
    /// Sinks without a use for them need not implement it.
    fn spectrum(&mut self, id: &StreamId, rows: &[SpectrumRow]) -> Result<(), SinkError> {
        let _ = (id, rows);
        Ok(())
    }
    /// Rows of the `segments` table: each segment's rows (one per exposure location) once
    /// the stream has passed its end. Sinks without a use for them need not implement it.
    fn segments(&mut self, id: &StreamId, rows: &[SegmentRow]) -> Result<(), SinkError> {
        let _ = (id, rows);
        Ok(())
    }
    /// The stream ended; `complete` is false when it was cut short (what arrived is kept).
    fn end_stream(&mut self, id: &StreamId, complete: bool) -> Result<(), SinkError>;
    /// The stream is abandoned (its input turned out bad, or the run was interrupted, and it
    /// will be produced again): a sink that can should make nothing of it visible. The
    /// default keeps what arrived, as an incomplete stream.
    fn abort_stream(&mut self, id: &StreamId) -> Result<(), SinkError> {
        self.end_stream(id, false)
    }
    /// Flush and close everything still open (streams not ended count as incomplete).
    fn finish(&mut self) -> Result<SinkReport, SinkError>;
}

impl<S: Sink + ?Sized> Sink for Box<S> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn reads_response(&self) -> bool {
        (**self).reads_response()
    }
    fn begin_stream(&mut self, info: &StreamInfo) -> Result<(), SinkError> {
        (**self).begin_stream(info)
    }
    fn response(&mut self, id: &StreamId, chunk: &ResponseChunk) -> Result<(), SinkError> {
        (**self).response(id, chunk)
    }
    fn window(&mut self, id: &StreamId, w: &WindowSummary) -> Result<(), SinkError> {
        (**self).window(id, w)
    }
    fn alarm(&mut self, id: &StreamId, a: &Alarm) -> Result<(), SinkError> {
        (**self).alarm(id, a)
    }
    fn exposure(&mut self, id: &StreamId, rows: &[ExposureRow]) -> Result<(), SinkError> {
        (**self).exposure(id, rows)
    }
    fn running_exposure(
        &mut self,
        id: &StreamId,
        rows: &[RunningExposure],
    ) -> Result<(), SinkError> {
        (**self).running_exposure(id, rows)
    }
    fn spectrum(&mut self, id: &StreamId, rows: &[SpectrumRow]) -> Result<(), SinkError> {
        (**self).spectrum(id, rows)
    }
    fn segments(&mut self, id: &StreamId, rows: &[SegmentRow]) -> Result<(), SinkError> {
        (**self).segments(id, rows)
    }
    fn end_stream(&mut self, id: &StreamId, complete: bool) -> Result<(), SinkError> {
        (**self).end_stream(id, complete)
    }
    fn abort_stream(&mut self, id: &StreamId) -> Result<(), SinkError> {
        (**self).abort_stream(id)
    }
    fn finish(&mut self) -> Result<SinkReport, SinkError> {
        (**self).finish()
    }
}

#[cfg(test)]
pub(crate) mod testutil;
