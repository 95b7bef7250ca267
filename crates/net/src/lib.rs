//! The Zenoh layer every networked part of wheelvib shares (no file reading, no solving):
//!
//! - [`session`]: the `[zenoh]` settings ([`ZenohSettings`], [`ZenohMode`]), the Zenoh
//!   configuration built from them ([`zenoh_config`]) and the sessions ([`open_session`],
//!   [`open_bounded_session`]). Nothing outside this crate opens a session.
//! - [`security`]: TLS settings, the plaintext rule, access control, and the refusal log as
//!   a tracing layer ([`security::refusal_layer`]) that the program composes once.
//! - [`order`]: per-stream ordering, duplicates and gaps of timed chunks ([`StreamOrder`]),
//!   pure.
//! - [`recovery`]: lossless streams across network faults: the publisher's bounded cache
//!   ([`CacheOptions`]) and the subscriber's sequencing and recovery of numbered chunks
//!   ([`recovery::Recovery`], pure), with the wire details of zenoh-ext's protocol.
//! - [`publisher`]: the publisher of every stream, plain or with a recovery cache
//!   ([`publisher::Publisher`]).
//! - [`subscriber`]: the subscriber that hands on each publisher's samples in order and
//!   recovers the missed ones from its cache, whatever the payload ([`subscriber::subscribe`]
//!   with a [`subscriber::Receiver`]).
//! - [`tokens`]: the liveliness tokens seen under a key expression ([`tokens::TokenWatch`]):
//!   a peer's confirmation that it has a stream up to its end.
//! - [`router`]: a Zenoh router (`wheelvib router`).
//!
//! `wheelvib-ingest` builds its live excitation subscriber and replay publisher on this
//! crate; `wheelvib-sink` publishes results on a session opened here.

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

mod error;
pub mod order;
pub mod publisher;
pub mod recovery;
pub mod router;
pub mod security;
pub mod session;
pub mod settings;
pub mod subscriber;
pub mod tokens;

pub use error::NetError;
pub use order::{Arrival, OrderConfig, Ordered, StreamCounters, StreamOrder};
pub use recovery::CacheOptions;
pub use session::{
    BLOCK_WAIT_BEFORE_CLOSE_US, BOUNDED_BLOCK_WAIT_BEFORE_CLOSE_US, DEFAULT_LISTEN, ZenohMode,
    ZenohSettings, open_bounded_session, open_session, zenoh_config,
};
