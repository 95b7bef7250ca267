//! One module per subcommand.

pub mod bench;
pub mod common;
pub mod cushions;
pub mod exposure;
pub mod model;
pub mod paper;
pub mod record;
pub mod replay;
pub mod router;
pub mod run;
pub mod simulate;
pub mod synth;
pub mod validate;
