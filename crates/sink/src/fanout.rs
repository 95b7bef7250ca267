//! One run feeding several sinks, each with its own failure policy.

use wheelvib_exposure::alarm::{Alarm, ExposureRow, RunningExposure, SpectrumRow};
use wheelvib_exposure::segment::SegmentRow;
use wheelvib_solver::response::{ResponseChunk, WindowSummary};
use wheelvib_wire::stream::StreamId;

use crate::{Sink, SinkError, SinkReport, StreamInfo, error_chain};

/// What a [`FanOut`] does when one of its sinks fails.
///
/// Either way the failed sink is removed and dropped at once, which removes the files it
/// had in progress; the other sinks keep theirs and complete them at [`Sink::finish`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OnError {
    /// Return the error: the run stops.
    #[default]
    Stop,
    /// Remove the sink, count it, keep feeding the others; reported in
    /// [`FanOut::dropped`] and [`SinkReport::dropped`].
    Drop,
}

/// A sink removed from a [`FanOut`] after failing.
#[derive(Debug, Clone, PartialEq)]
pub struct DroppedSink {
    /// Its name.
    pub sink: String,
    /// The error it failed with (rendered with its causes, with path or URL).
    pub error: String,
    /// Which call failed (`begin_stream`, `response`, ...).
    pub during: &'static str,
}

struct Entry {
    sink: Box<dyn Sink>,
    on_error: OnError,
}

/// Forwards each call to every live sink, in the order they were added.
#[derive(Default)]
pub struct FanOut {
    sinks: Vec<Entry>,
    dropped: Vec<DroppedSink>,
}

impl FanOut {
    /// A fan-out with no sinks.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a sink with its failure policy.
    pub fn add(&mut self, sink: Box<dyn Sink>, on_error: OnError) -> &mut Self {
        self.sinks.push(Entry { sink, on_error });
        self
    }

    /// Number of live sinks.
    pub fn len(&self) -> usize {
        self.sinks.len()
    }

    /// True when no sink is live.
    pub fn is_empty(&self) -> bool {
        self.sinks.is_empty()
    }

    /// Sinks dropped so far (only those added with [`OnError::Drop`]).
    pub fn dropped(&self) -> &[DroppedSink] {
        &self.dropped
    }

    fn each(
        &mut self,
        during: &'static str,
        mut f: impl FnMut(&mut dyn Sink) -> Result<(), SinkError>,
    ) -> Result<(), SinkError> {
        let mut i = 0;
        while i < self.sinks.len() {
            let entry = &mut self.sinks[i];
            match f(entry.sink.as_mut()) {
                Ok(()) => i += 1,
                Err(e) => {
                    // Dropping the failed sink removes its in-progress files.
                    let entry = self.sinks.remove(i);
                    let sink = entry.sink.name().to_string();
                    drop(entry.sink);
                    match entry.on_error {
                        OnError::Stop => {
                            return Err(SinkError::Child {
                                sink,
                                source: Box::new(e),
                            });
                        }
                        OnError::Drop => self.dropped.push(DroppedSink {
                            sink,
                            error: error_chain(&e),
                            during,
                        }),
                    }
                }
            }
        }
        Ok(())
    }
}

impl Sink for FanOut {
    fn name(&self) -> &str {
        "fanout"
    }
    fn reads_response(&self) -> bool {
        self.sinks.iter().any(|e| e.sink.reads_response())
    }
    fn begin_stream(&mut self, info: &StreamInfo) -> Result<(), SinkError> {
        self.each("begin_stream", |s| s.begin_stream(info))
    }
    fn response(&mut self, id: &StreamId, chunk: &ResponseChunk) -> Result<(), SinkError> {
        self.each("response", |s| s.response(id, chunk))
    }
    fn window(&mut self, id: &StreamId, w: &WindowSummary) -> Result<(), SinkError> {
        self.each("window", |s| s.window(id, w))
    }
    fn alarm(&mut self, id: &StreamId, a: &Alarm) -> Result<(), SinkError> {
        self.each("alarm", |s| s.alarm(id, a))
    }
    fn exposure(&mut self, id: &StreamId, rows: &[ExposureRow]) -> Result<(), SinkError> {
        self.each("exposure", |s| s.exposure(id, rows))
    }
    fn running_exposure(
        &mut self,
        id: &StreamId,
        rows: &[RunningExposure],
    ) -> Result<(), SinkError> {
        self.each("running_exposure", |s| s.running_exposure(id, rows))
    }
    fn spectrum(&mut self, id: &StreamId, rows: &[SpectrumRow]) -> Result<(), SinkError> {
        self.each("spectrum", |s| s.spectrum(id, rows))
    }
    fn segments(&mut self, id: &StreamId, rows: &[SegmentRow]) -> Result<(), SinkError> {
        self.each("segments", |s| s.segments(id, rows))
    }
    fn end_stream(&mut self, id: &StreamId, complete: bool) -> Result<(), SinkError> {
        self.each("end_stream", |s| s.end_stream(id, complete))
    }
    fn abort_stream(&mut self, id: &StreamId) -> Result<(), SinkError> {
        self.each("abort_stream", |s| s.abort_stream(id))
    }
    /// Finishes every live sink. With a `Stop` sink failing, the other sinks are still
    /// finished (so their files are complete) before the first such error is returned; a
    /// sink whose finish fails is dropped, removing what it had in progress.
    fn finish(&mut self) -> Result<SinkReport, SinkError> {
        let mut report = SinkReport {
            sink: "fanout".into(),
            ..SinkReport::default()
        };
        let mut first_err = None;
        for entry in std::mem::take(&mut self.sinks) {
            let mut sink = entry.sink;
            let result = sink.finish();
            let name = sink.name().to_string();
            drop(sink);
            match result {
                Ok(child) => {
                    report.streams = report.streams.max(child.streams);
                    report.response_rows = report.response_rows.max(child.response_rows);
                    report.files.extend(child.files.iter().cloned());
                    report.children.push(child);
                }
                Err(e) => match entry.on_error {
                    OnError::Stop => {
                        if first_err.is_none() {
                            first_err = Some(SinkError::Child {
                                sink: name,
                                source: Box::new(e),
                            });
                        }
                    }
                    OnError::Drop => self.dropped.push(DroppedSink {
                        sink: name,
                        error: error_chain(&e),
                        during: "finish",
                    }),
                },
            }
        }
        report.dropped = self.dropped.clone();
        match first_err {
            Some(e) => Err(e),
            None => Ok(report),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::MemorySink;
    use crate::testutil::{info, sid};

    /// A sink that fails on the n-th response call.
    struct Failing {
        fail_at: usize,
        calls: usize,
    }

    impl Sink for Failing {
        fn name(&self) -> &str {
            "failing"
        }
        fn begin_stream(&mut self, _: &StreamInfo) -> Result<(), SinkError> {
            Ok(())
        }
        fn response(&mut self, id: &StreamId, _: &ResponseChunk) -> Result<(), SinkError> {
            self.calls += 1;
            if self.calls >= self.fail_at {
                return Err(SinkError::io(
                    "failing",
                    "write",
                    format!("/nowhere/{}", id.trial),
                    std::io::Error::other("disk full"),
                ));
            }
            Ok(())
        }
        fn window(&mut self, _: &StreamId, _: &WindowSummary) -> Result<(), SinkError> {
            Ok(())
        }
        fn alarm(&mut self, _: &StreamId, _: &Alarm) -> Result<(), SinkError> {
            Ok(())
        }
        fn exposure(&mut self, _: &StreamId, _: &[ExposureRow]) -> Result<(), SinkError> {
            Ok(())
        }
        fn end_stream(&mut self, _: &StreamId, _: bool) -> Result<(), SinkError> {
            Ok(())
        }
        fn finish(&mut self) -> Result<SinkReport, SinkError> {
            Ok(SinkReport {
                sink: "failing".into(),
                ..Default::default()
            })
        }
    }

    #[test]
    fn stop_returns_the_error_naming_sink_and_path() {
        let mem = MemorySink::new();
        let mut fan = FanOut::new();
        fan.add(
            Box::new(Failing {
                fail_at: 2,
                calls: 0,
            }),
            OnError::Stop,
        );
        fan.add(Box::new(mem.clone()), OnError::Stop);
        let (info, chunk) = info("tr", "c", 4);
        fan.begin_stream(&info).unwrap();
        fan.response(&info.id, &chunk).unwrap();
        let err = error_chain(&fan.response(&info.id, &chunk).unwrap_err());
        assert_eq!(
            err,
            "sink \"failing\" failed: failing sink: write /nowhere/tr: disk full"
        );
        // The failed sink is gone (dropped: its in-progress files removed); the other one
        // still finishes.
        assert_eq!(fan.len(), 1);
        assert!(fan.dropped().is_empty());
        fan.end_stream(&info.id, false).unwrap();
        fan.finish().unwrap();
        assert!(mem.recorded().finished);
    }

    #[test]
    fn drop_removes_counts_and_keeps_feeding_the_others() {
        let mem = MemorySink::new();
        let mut fan = FanOut::new();
        fan.add(
            Box::new(Failing {
                fail_at: 1,
                calls: 0,
            }),
            OnError::Drop,
        );
        fan.add(Box::new(mem.clone()), OnError::Stop);
        let (info, chunk) = info("tr", "c", 4);
        fan.begin_stream(&info).unwrap();
        fan.response(&info.id, &chunk).unwrap();
        fan.response(&info.id, &chunk).unwrap();
        fan.end_stream(&info.id, true).unwrap();
        assert_eq!(fan.len(), 1);
        assert_eq!(fan.dropped().len(), 1);
        assert_eq!(fan.dropped()[0].sink, "failing");
        assert_eq!(fan.dropped()[0].during, "response");
        assert!(fan.dropped()[0].error.contains("/nowhere/tr"));
        let report = fan.finish().unwrap();
        assert_eq!(report.dropped.len(), 1);
        let rec = mem.recorded();
        assert_eq!(rec.stream(&sid("tr", "c")).unwrap().response_rows(), 8);
    }
}
