//! One module per subcommand.

/// Appends a line to a `String` (writing to a `String` cannot fail).
macro_rules! outln {
    ($o:expr) => {
        $o.push('\n')
    };
    ($o:expr, $($t:tt)*) => {{
        let _ = writeln!($o, $($t)*);
    }};
}

/// Appends to a `String` without a newline.
macro_rules! outp {
    ($o:expr, $($t:tt)*) => {{
        let _ = write!($o, $($t)*);
    }};
}

pub mod bench;
pub mod common;
pub mod cushions;
pub mod diff;
pub mod exposure;
pub mod inspect;
pub mod model;
pub mod paper;
pub mod record;
pub mod replay;
pub mod replay_test;
pub mod router;
pub mod run;
pub mod simulate;
pub mod synth;
pub mod validate;
pub mod weighting;
