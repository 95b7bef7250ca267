//! A recording read and checked before it is replayed: the one preparation of `wheelvib
//! replay` and of replay pipelines (`wheelvib run` with a `[source] file`).
//!
//! The whole file is read (so validated) and encoded once into a temporary spool that the
//! publishing pass then only copies to Zenoh. When no spool can be made (the temporary
//! folder is full), the file is validated and read again to publish; the reason is kept in
//! [`PreparedReplay::reread_because`].

use std::path::Path;
use std::sync::Arc;

use wheelvib_ingest::{
    AccelReadOptions, AccelReader, AccelSummary, IngestError, Prepared, RecordingMap,
    RecordingSummary, ReplayOptions, ReplayStats, Spool,
};
use wheelvib_wire::StreamId;

use crate::PipelineError;

/// What is published: a road recording, or an acceleration recording's resampled grid.
#[allow(clippy::large_enum_variant)] // one per replay, never moved in bulk
pub enum ReplaySource {
    /// A road recording (spooled, or validated and read again).
    Road(Prepared),
    /// An acceleration recording's resampled grid, spooled.
    Accel(Spool<AccelSummary>),
    /// An acceleration recording validated, read again to publish (no spool could be made).
    AccelReread(Box<AccelReader>),
}

impl ReplaySource {
    /// Publishes the recording on `session` as stream `id`, then its end-of-stream marker.
    pub async fn publish(
        self,
        session: &zenoh::Session,
        id: &StreamId,
        opts: ReplayOptions,
        progress: impl FnMut(u64),
    ) -> Result<ReplayStats, IngestError> {
        match self {
            ReplaySource::Road(p) => {
                wheelvib_ingest::replay_prepared(session, id, p, opts, progress).await
            }
            ReplaySource::Accel(spool) => {
                wheelvib_ingest::replay_spool(session, id, spool, opts, progress).await
            }
            ReplaySource::AccelReread(reader) => {
                wheelvib_ingest::replay_chunks(session, id, *reader, opts, progress).await
            }
        }
    }
}

/// What the read pass found.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)] // one per replay
pub enum ReplaySummary {
    /// A road recording's validation.
    Road(RecordingSummary),
    /// An acceleration recording's validation (grid, gaps, offsets, data-quality findings).
    Accel(AccelSummary),
}

/// The events of `path` resolved against a prepared recording (its duration, and its
/// absolute start for `start_utc` events), for a replay that sends them with the stream.
///
/// # Errors
/// The events file's errors (a bad row named, an event wholly outside the recording).
pub fn resolve_events(
    summary: &ReplaySummary,
    path: &std::path::Path,
) -> Result<wheelvib_ingest::ResolvedEvents, PipelineError> {
    let events = wheelvib_ingest::read_events(path)?;
    let (rows, _) = summary.rows_and_span();
    let (dt_s, start_unix_ns) = match summary {
        ReplaySummary::Road(s) => (s.dt_s, None),
        ReplaySummary::Accel(s) => (s.dt_s, s.source.start_unix_ns),
    };
    Ok(events.resolve(wheelvib_ingest::RecordSpan {
        duration_s: Some(rows as f64 * dt_s),
        start_unix_ns,
    })?)
}

impl ReplaySummary {
    /// Samples that will be published and the time they span (s).
    pub fn rows_and_span(&self) -> (u64, f64) {
        match self {
            ReplaySummary::Road(s) => (s.rows, s.t_end_s - s.t0_s),
            ReplaySummary::Accel(s) => (s.rows, s.t_end_s - s.t0_s),
        }
    }

    /// The note on columns the reader ignored, if any.
    pub fn ignored_note(&self) -> Option<String> {
        match self {
            ReplaySummary::Road(s) => s.ignored_note(),
            ReplaySummary::Accel(s) => s.ignored_note(),
        }
    }
}

/// How many samples go in one published chunk.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ChunkSize {
    /// A fixed number of rows (a pipeline file's `[source] chunk_rows`).
    Rows(usize),
    /// About this many seconds of data at the recording's rate (`replay --chunk-s`).
    Seconds(f64),
}

impl ChunkSize {
    fn rows(self, dt_s: f64) -> usize {
        match self {
            ChunkSize::Rows(n) => n,
            ChunkSize::Seconds(s) => ((s / dt_s).round() as usize).clamp(2, 1 << 20),
        }
    }
}

/// What to prepare.
#[derive(Debug, Clone)]
pub enum ReplayInput {
    /// A road recording.
    Road,
    /// An acceleration recording, read with these options (masses, drive, map, resampling;
    /// the chunk size is set here from [`ChunkSize`]).
    Accel(AccelReadOptions),
}

/// A recording read, checked and ready to publish.
pub struct PreparedReplay {
    /// What to publish.
    pub source: ReplaySource,
    /// What the read pass found.
    pub summary: ReplaySummary,
    /// Rows per published chunk.
    pub chunk_rows: usize,
    /// Why the file is read a second time to publish (no spool could be made), if it is.
    pub reread_because: Option<String>,
}

/// Reads and checks `file` for replay (module docs); `progress(samples)` is called as it is
/// read.
pub fn prepare_replay(
    file: &Path,
    input: ReplayInput,
    chunk: ChunkSize,
    mut progress: impl FnMut(u64),
) -> Result<PreparedReplay, PipelineError> {
    match input {
        ReplayInput::Road => {
            let reader = wheelvib_ingest::open_with(
                file,
                wheelvib_ingest::ReadOptions {
                    chunk_rows: wheelvib_ingest::READ_CHUNK_ROWS,
                    allow_gaps: false,
                },
            )?;
            let chunk_rows = chunk.rows(reader.meta().dt_s);
            let prepared = Prepared::prepare(reader, chunk_rows, &mut progress)?;
            let reread_because = prepared.spool_error().map(|e| e.to_string());
            let summary = ReplaySummary::Road(prepared.summary().clone());
            Ok(PreparedReplay {
                source: ReplaySource::Road(prepared),
                summary,
                chunk_rows,
                reread_because,
            })
        }
        ReplayInput::Accel(mut opts) => {
            let timing = wheelvib_ingest::scan_timing(file, &opts)?;
            let dt_s = opts
                .resample_hz
                .map_or(timing.median_period_s, |hz| 1.0 / hz);
            let chunk_rows = chunk.rows(dt_s);
            // The reader's chunks hold at least two samples (one sampling interval).
            opts.chunk_rows = chunk_rows.max(2);
            let reader = wheelvib_ingest::open_accel_timed(file, &opts, &timing)?;
            match Spool::build_accel(reader, chunk_rows, &mut progress) {
                Ok(spool) => Ok(PreparedReplay {
                    summary: ReplaySummary::Accel(spool.summary().clone()),
                    source: ReplaySource::Accel(spool),
                    chunk_rows,
                    reread_because: None,
                }),
                Err(e @ IngestError::Spool { .. }) => {
                    let summary = wheelvib_ingest::validate_accel(file, &opts)?;
                    let reader = wheelvib_ingest::open_accel_timed(file, &opts, &summary.source)?;
                    Ok(PreparedReplay {
                        source: ReplaySource::AccelReread(Box::new(reader)),
                        summary: ReplaySummary::Accel(summary),
                        chunk_rows,
                        reread_because: Some(e.to_string()),
                    })
                }
                Err(e) => Err(e.into()),
            }
        }
    }
}

/// The read options of an acceleration recording published as recorded: every channel of
/// the model's masses, in m/s² with gravity, with the data-quality findings of the read
/// pass (`wheelvib replay`).
pub fn replay_accel_options(
    masses: Vec<String>,
    resample_hz: Option<f64>,
    map: Option<Arc<RecordingMap>>,
) -> AccelReadOptions {
    AccelReadOptions {
        masses,
        resample_hz,
        map,
        quality: true,
        ..AccelReadOptions::default()
    }
}
