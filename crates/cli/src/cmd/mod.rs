//! One module per subcommand.

/// Appends one formatted line to a `String` (formatting into a `String` cannot fail). The
/// one definition for every subcommand's report text.
macro_rules! outln {
    ($out:expr) => {
        $out.push('\n')
    };
    ($out:expr, $($arg:tt)*) => {{
        $out.push_str(&format!($($arg)*));
        $out.push('\n');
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
pub mod report;
pub mod router;
pub mod run;
pub mod simulate;
pub mod synth;
pub mod validate;
pub mod weighting;
