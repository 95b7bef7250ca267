//! A sink that records everything in memory, for tests.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, MutexGuard};

use wheelvib_exposure::alarm::{Alarm, ExposureRow, RunningExposure, SpectrumRow};
use wheelvib_exposure::segment::SegmentRow;
use wheelvib_solver::response::{ResponseChunk, WindowSummary};
use wheelvib_wire::stream::StreamId;

use crate::guard::Guard;
use crate::{Sink, SinkError, SinkReport, StreamInfo};

const GUARD: Guard = Guard("memory");

/// Everything one stream delivered.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedStream {
    /// What `begin_stream` said.
    pub info: StreamInfo,
    /// Response chunks in arrival order.
    pub chunks: Vec<ResponseChunk>,
    /// Window summaries in arrival order.
    pub windows: Vec<WindowSummary>,
    /// Alarms in arrival order.
    pub alarms: Vec<Alarm>,
    /// Exposure rows in arrival order.
    pub exposure: Vec<ExposureRow>,
    /// Running exposure snapshots (one call per window), in arrival order.
    pub running_exposure: Vec<Vec<RunningExposure>>,
    /// Spectrum rows (windows, then the record), in arrival order.
    pub spectra: Vec<SpectrumRow>,
    /// Segment rows, in arrival order.
    pub segments: Vec<SegmentRow>,
    /// `Some(complete)` once the stream ended (`Some(false)` also when finished unended).
    pub ended: Option<bool>,
}

impl RecordedStream {
    /// Total response rows.
    pub fn response_rows(&self) -> usize {
        self.chunks.iter().map(ResponseChunk::len).sum()
    }
    /// One response column over all chunks, by name.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let col = self.info.schema.column_index(name)?;
        Some(
            self.chunks
                .iter()
                .flat_map(|c| c.column(col).iter().copied())
                .collect(),
        )
    }
}

/// What a [`MemorySink`] holds.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recorded {
    /// Streams by id.
    pub streams: BTreeMap<StreamId, RecordedStream>,
    /// True once `finish` was called.
    pub finished: bool,
}

impl Recorded {
    /// One stream by id.
    pub fn stream(&self, id: &StreamId) -> Option<&RecordedStream> {
        self.streams.get(id)
    }
}

/// Records every call; clones share one [`Recorded`] (keep a clone, give one to the pipeline).
#[derive(Debug, Clone, Default)]
pub struct MemorySink {
    shared: Arc<Mutex<Recorded>>,
}

impl MemorySink {
    /// An empty memory sink.
    pub fn new() -> Self {
        Self::default()
    }

    /// A snapshot of what was recorded.
    pub fn recorded(&self) -> Recorded {
        self.lock().clone()
    }

    /// The shared record itself.
    pub fn handle(&self) -> Arc<Mutex<Recorded>> {
        self.shared.clone()
    }

    fn lock(&self) -> MutexGuard<'_, Recorded> {
        // A panic while holding the lock cannot leave `Recorded` half-updated in a way that
        // matters to a test, so a poisoned lock is still read.
        self.shared
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn with_stream<R>(
        &self,
        id: &StreamId,
        f: impl FnOnce(&mut RecordedStream) -> R,
    ) -> Result<R, SinkError> {
        let mut rec = self.lock();
        let s = GUARD.open(id, rec.streams.get_mut(id).filter(|s| s.ended.is_none()))?;
        Ok(f(s))
    }
}

impl Sink for MemorySink {
    fn name(&self) -> &str {
        "memory"
    }
    fn begin_stream(&mut self, info: &StreamInfo) -> Result<(), SinkError> {
        let mut rec = self.lock();
        GUARD.begin(
            &info.id,
            rec.streams.get(&info.id).is_some_and(|s| s.ended.is_none()),
        )?;
        rec.streams.insert(
            info.id.clone(),
            RecordedStream {
                info: info.clone(),
                chunks: Vec::new(),
                windows: Vec::new(),
                alarms: Vec::new(),
                exposure: Vec::new(),
                running_exposure: Vec::new(),
                spectra: Vec::new(),
                segments: Vec::new(),
                ended: None,
            },
        );
        Ok(())
    }
    fn response(&mut self, id: &StreamId, chunk: &ResponseChunk) -> Result<(), SinkError> {
        self.with_stream(id, |s| s.chunks.push(chunk.clone()))
    }
    fn window(&mut self, id: &StreamId, w: &WindowSummary) -> Result<(), SinkError> {
        self.with_stream(id, |s| s.windows.push(w.clone()))
    }
    fn alarm(&mut self, id: &StreamId, a: &Alarm) -> Result<(), SinkError> {
        self.with_stream(id, |s| s.alarms.push(a.clone()))
    }
    fn exposure(&mut self, id: &StreamId, rows: &[ExposureRow]) -> Result<(), SinkError> {
        self.with_stream(id, |s| s.exposure.extend_from_slice(rows))
    }
    fn running_exposure(
        &mut self,
        id: &StreamId,
        rows: &[RunningExposure],
    ) -> Result<(), SinkError> {
        self.with_stream(id, |s| s.running_exposure.push(rows.to_vec()))
    }
    fn spectrum(&mut self, id: &StreamId, rows: &[SpectrumRow]) -> Result<(), SinkError> {
        self.with_stream(id, |s| s.spectra.extend_from_slice(rows))
    }
    fn segments(&mut self, id: &StreamId, rows: &[SegmentRow]) -> Result<(), SinkError> {
        self.with_stream(id, |s| s.segments.extend_from_slice(rows))
    }
    fn end_stream(&mut self, id: &StreamId, complete: bool) -> Result<(), SinkError> {
        self.with_stream(id, |s| s.ended = Some(complete))
    }
    fn finish(&mut self) -> Result<SinkReport, SinkError> {
        let mut rec = self.lock();
        for s in rec.streams.values_mut() {
            s.ended.get_or_insert(false);
        }
        rec.finished = true;
        Ok(SinkReport {
            sink: "memory".into(),
            streams: rec.streams.len(),
            response_rows: rec.streams.values().map(|s| s.response_rows() as u64).sum(),
            ..SinkReport::default()
        })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::testutil::info;

    #[test]
    fn records_and_rejects_unknown_streams() {
        let mut m = MemorySink::new();
        let (info, chunk) = info("a", "b", 5);
        assert!(matches!(
            m.response(&info.id, &chunk),
            Err(SinkError::UnknownStream { .. })
        ));
        m.begin_stream(&info).unwrap();
        assert!(matches!(
            m.begin_stream(&info),
            Err(SinkError::DuplicateStream { .. })
        ));
        m.response(&info.id, &chunk).unwrap();
        m.end_stream(&info.id, true).unwrap();
        assert!(m.response(&info.id, &chunk).is_err());
        let r = m.finish().unwrap();
        assert_eq!(r.response_rows, 5);
        assert_eq!(
            m.recorded()
                .stream(&info.id)
                .unwrap()
                .column("t_s")
                .unwrap()
                .len(),
            5
        );
    }
}
