//! Ingest adapters of wheelvib: recorded files in, live Zenoh excitation in, replay out.
//!
//! - [`reader`]: streaming, validating CSV/Parquet readers of road recordings ([`open`],
//!   [`validate`]); [`detect`] tells a road from an acceleration recording by its columns.
//! - [`map`]: recording maps (`--map FILE`): a logger's own layout (dialect, time, sensors
//!   in their own frame) read as an acceleration recording; [`logger`]: dialects, time
//!   formats and column roles of loggers' files; [`quality`]: orientation from gravity and
//!   the data-quality findings (aliasing, repeated rows, clipping, missing gravity).
//! - [`accel`]: acceleration recordings (accelerometers at masses), resampled onto a
//!   uniform grid by [`resample`] ([`open_accel`], [`validate_accel`]); [`offset`]: the one
//!   definition of a channel's mean.
//! - [`live`]: the live excitation subscriber ([`subscribe_excitation`]) and [`replay`],
//!   built on `wheelvib-net` (sessions, TLS, ordering and recovery).
//! - [`events`]: events files (`--events`), labelled spans of a recording as segments.
//! - [`spool`]: a recording validated and encoded once, for [`replay`] ([`Spool`]).
//! - [`writer`]: writes recordings (the synthetic ones of `wheelvib-synth`, fixtures).
//! - [`layouts`]: loggers' own layouts written from a known signal (the recording-map
//!   fixtures, `wheelvib synth logger`): the inverse of the dialect readers.
//!
//! Commands that write output call [`validate`] on a file before anything else, so a bad
//! file is refused (exit 2) before any output exists; then they [`open`] it again to read.

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod accel;
mod error;
pub mod events;
pub mod inspect;
pub mod layouts;
#[cfg(feature = "live")]
pub mod live;
pub mod logger;
pub mod map;
pub mod offset;
pub mod quality;
pub mod reader;
pub mod resample;
pub mod spool;
pub mod writer;

pub use accel::{
    AccelReadOptions, AccelReader, AccelSummary, ChannelInfo, ChannelSummary, MinRate, Resampling,
    SourceTiming, open_accel, open_accel_timed, scan_timing, validate_accel,
};
pub use error::IngestError;
pub use events::{EventClock, EventsFile, RecordSpan, ResolvedEvents, read_events};
#[cfg(feature = "live")]
pub use live::{
    Confirmations, IngestEvent, IngestStats, ReplayOptions, ReplayStats, Speed, SubscriptionHandle,
    replay, replay_chunks, replay_prepared, replay_spool, subscribe_excitation,
};
pub use map::{MapSensor, MapTime, MapUnit, Orientation, RecordingMap};
pub use offset::{MeanAccumulator, record_mean};
pub use reader::{
    GapInfo, Layout, READ_CHUNK_ROWS, ReadOptions, RecordingKind, RecordingMeta, RecordingReader,
    RecordingSummary, detect, detect_with, open, open_with, validate, validate_with,
};
pub use spool::{Prepared, Spool, SpoolChunks, SpoolSummary, SpooledChunk};
pub use writer::{write_columns, write_recording};

/// Alias kept for the design's naming: a recording is read through a [`RecordingReader`].
pub type Recording = RecordingReader;
