//! The integration tests: the real `wheelvib` binary and pipeline, as users run them. One test
//! binary (it links polars, zenoh and rerun once), one module per area, the shared helpers in
//! `common`. Run one area with `cargo test -p wheelvib --test it field::`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

mod analytics;
mod batch;
mod cli;
mod dashboard;
mod field;
mod lossless;
mod lowrate;
mod pipeline;
mod python_readers;
mod reference;
mod replay_tests;
mod review;
mod security;
mod sink_faults;
