//! Reading field-trial accelerometer logger CSV files as the loggers write them:
//! dialect detection ([`dialect`]), time columns ([`timefmt`]) and column roles
//! ([`roles`]).

pub mod dialect;
pub mod roles;
pub mod timefmt;

#[cfg(test)]
mod tests;

pub use dialect::{
    Detected, Dialect, DialectError, DialectOverrides, Encoding, FieldError, HEAD_BYTES, LoggerCsv,
    RecordRef, detect, parse_number,
};
pub use roles::{AccelUnitGuess, Axis, ColumnStats, Guess, Role, guess_roles, parse_accel_unit};
pub use timefmt::{
    TimeConverter, TimeError, TimeFormat, TimeUnit, detect_format, guess_numeric_unit,
};
