//! One module per subcommand.

pub mod bench;
pub mod model;
pub mod paper;
pub mod replay;
pub mod run;
pub mod simulate;
pub mod synth;
