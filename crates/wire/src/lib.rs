//! Wire formats of wheelvib's Zenoh streams (pure: no I/O).
//!
//! - Excitation (`wheelvib/<trial>/<chair>/excitation`) and response
//!   (`wheelvib/<trial>/<chair>/response`) payloads are Arrow IPC streams holding exactly
//!   one record batch of Float64 columns; a batch with zero rows ends the stream. An
//!   excitation payload's column names say what it carries: a road (`front_m`/`rear_m` or
//!   `road_m`) or accelerations measured at masses (`<mass>_acc_m_s2`, `<mass>_acc_g`).
//! - Alarm payloads (`wheelvib/<trial>/<chair>/alarm`) are UTF-8 JSON objects.
//!
//! Decoders never panic: a malformed payload is a [`WireError`] the caller counts and logs.
//! See `docs/wire-format.md` for the full description and a Python publisher.
//!
//! ```
//! use wheelvib_wire::{ExcitationChunk, Road, decode_excitation, encode_excitation};
//! let chunk = ExcitationChunk {
//!     t_s: vec![0.0, 0.001],
//!     road: Road::FrontRear { front_m: vec![0.0, 1e-3], rear_m: vec![0.0, 0.0] },
//!     gps: None,
//! };
//! let bytes = encode_excitation(&chunk).unwrap();
//! assert_eq!(decode_excitation(&bytes).unwrap(), chunk);
//! ```

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

mod alarm;
mod error;
mod excitation;
mod ipc;
mod response;
pub mod stream;

pub use alarm::{decode_alarm, encode_alarm};
pub use error::WireError;
pub use excitation::{
    EVENTS_METADATA_KEY, decode_excitation, decode_excitation_with_metadata, encode_excitation,
    encode_excitation_with_metadata, with_metadata,
};
pub use response::{decode_response, encode_response, end_of_stream_response};
pub use stream::{
    ACC_G_SUFFIX, ACC_M_S2_SUFFIX, AccelChannel, AccelUnit, ExcitationChunk, GPS_LAT_COLUMN,
    GPS_LON_COLUMN, GPS_SPEED_COLUMN, Gps, InvalidName, ROAD_COLUMNS, Road, STANDARD_GRAVITY_M_S2,
    StreamId, parse_acc_column,
};

/// Largest accepted Arrow payload (64 MiB).
pub const MAX_PAYLOAD_BYTES: usize = 64 * 1024 * 1024;
/// Largest accepted row count of one record batch.
pub const MAX_ROWS: usize = 4 * 1024 * 1024;
/// Largest accepted alarm JSON payload (64 KiB).
pub const MAX_ALARM_BYTES: usize = 64 * 1024;
