//! Sink errors: each names the sink and, where there is one, the path.
//!
//! A variant that wraps another error returns it from `source()` and leaves it out of its
//! own message, so a printer that walks the chain ([`error_chain`], `anyhow`'s `{:#}`) shows
//! every cause once.

use std::path::PathBuf;

use wheelvib_wire::stream::StreamId;

/// Why a sink call failed.
#[derive(Debug, thiserror::Error)]
pub enum SinkError {
    /// A file or folder operation failed.
    #[error("{sink} sink: {op} {}", path.display())]
    Io {
        /// Sink name.
        sink: &'static str,
        /// What was being done (`create folder`, `write`, `rename`...).
        op: &'static str,
        /// The file or folder.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// Polars failed to build or write a Parquet part.
    #[error("parquet sink: {}: {message}", path.display())]
    Parquet {
        /// The part file (its temporary name while being written).
        path: PathBuf,
        /// Polars' message.
        message: String,
    },
    /// Rerun failed to create, log to or flush a recording.
    #[error("rerun sink ({target}): {message}")]
    Rerun {
        /// The `.rrd` path, the viewer URL or `memory`.
        target: String,
        /// Rerun's message.
        message: String,
    },
    /// Zenoh failed to declare a publisher or to put a sample.
    #[error("zenoh sink: key {key}: {message}")]
    Zenoh {
        /// The key expression.
        key: String,
        /// Zenoh's message.
        message: String,
    },
    /// Encoding a payload for the wire failed.
    #[error("zenoh sink: key {key}: encode: {message}")]
    Encode {
        /// The key expression.
        key: String,
        /// The codec's message.
        message: String,
    },
    /// A call named a stream that was never begun (or has already ended).
    #[error("{sink} sink: unknown stream {id} (not begun, or already ended)")]
    UnknownStream {
        /// Sink name.
        sink: &'static str,
        /// The stream.
        id: StreamId,
    },
    /// `begin_stream` for a stream that is already open.
    #[error("{sink} sink: stream {id} begun twice")]
    DuplicateStream {
        /// Sink name.
        sink: &'static str,
        /// The stream.
        id: StreamId,
    },
    /// A response chunk does not match the stream's schema.
    #[error("{sink} sink: stream {id}: {message}")]
    BadChunk {
        /// Sink name.
        sink: &'static str,
        /// The stream.
        id: StreamId,
        /// What is wrong.
        message: String,
    },
    /// A sink in a [`crate::FanOut`] failed; wraps its error.
    #[error("sink {sink:?} failed")]
    Child {
        /// The failing sink's name.
        sink: String,
        /// Its error.
        #[source]
        source: Box<SinkError>,
    },
    /// The sink was already finished.
    #[error("{sink} sink: already finished")]
    Finished {
        /// Sink name.
        sink: &'static str,
    },
}

impl SinkError {
    pub(crate) fn io(
        sink: &'static str,
        op: &'static str,
        path: impl Into<PathBuf>,
        source: std::io::Error,
    ) -> Self {
        Self::Io {
            sink,
            op,
            path: path.into(),
            source,
        }
    }
}

/// `e` and its causes on one line, `outer: cause: cause`, each cause once (a cause whose
/// text the line already holds, because some error type repeats its source in its own
/// message, is skipped).
pub fn error_chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut line = e.to_string();
    let mut next = e.source();
    while let Some(cause) = next {
        let text = cause.to_string();
        if !text.is_empty() && !line.contains(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
        next = cause.source();
    }
    line
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn every_cause_is_printed_once() {
        let io = SinkError::io(
            "parquet",
            "write",
            "/out/.part-00000.parquet.inprogress",
            std::io::Error::other("No space left on device"),
        );
        let e = SinkError::Child {
            sink: "parquet".into(),
            source: Box::new(io),
        };
        let line = error_chain(&e);
        assert_eq!(
            line,
            "sink \"parquet\" failed: parquet sink: write /out/.part-00000.parquet.inprogress: No space left on device"
        );
        // The same through anyhow's alternate format, as the CLI prints it.
        let any = format!("{:#}", anyhow_like(&e));
        assert_eq!(any.matches("No space left").count(), 1, "{any}");
    }

    /// `{:#}`-style rendering of a chain without each layer deduplicated.
    fn anyhow_like(e: &(dyn std::error::Error + 'static)) -> String {
        let mut parts = vec![e.to_string()];
        let mut next = e.source();
        while let Some(c) = next {
            parts.push(c.to_string());
            next = c.source();
        }
        parts.join(": ")
    }
}
