//! Exit-code policy: a [`BadInput`] anywhere in the error chain exits 2, anything else 1
//! ([`Differs`]: exit 1 without the word "error", for a comparison that found differences;
//! [`Interrupted`]: exit 130, work stopped by a signal).

use std::fmt;
use std::process::ExitCode;

/// Marks an error as the user's input being wrong (bad file, bad value): exit code 2.
#[derive(Debug)]
pub struct BadInput(pub String);

impl fmt::Display for BadInput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

/// Not a failure: a comparison (`diff`, `replay-test`) found differences. Exit 1, the
/// message printed as `wheelvib: <message>`.
#[derive(Debug)]
pub struct Differs(pub String);

impl fmt::Display for Differs {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Differs {}

/// Stopped by Ctrl-C / SIGTERM before the work was done (what was finished is complete):
/// exit 130, the message printed as `wheelvib: <message>`.
#[derive(Debug)]
pub struct Interrupted(pub String);

impl fmt::Display for Interrupted {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Interrupted {}

/// Wraps any error as bad input, keeping its message (with its causes on one line).
pub fn bad_input(e: impl fmt::Display) -> anyhow::Error {
    anyhow::Error::new(BadInput(e.to_string()))
}

/// A library error that knows whether the user's input or settings caused it (each library
/// crate's `is_bad_input`).
pub trait Classified: std::error::Error + Send + Sync + 'static {
    /// True when the input or a setting is at fault: exit 2.
    fn is_bad_input(&self) -> bool;
}

impl Classified for wheelvib_pipeline::PipelineError {
    fn is_bad_input(&self) -> bool {
        wheelvib_pipeline::PipelineError::is_bad_input(self)
    }
}

impl Classified for wheelvib_ingest::IngestError {
    fn is_bad_input(&self) -> bool {
        wheelvib_ingest::IngestError::is_bad_input(self)
    }
}

impl Classified for wheelvib_net::NetError {
    fn is_bad_input(&self) -> bool {
        wheelvib_net::NetError::is_bad_input(self)
    }
}

impl Classified for wheelvib_analytics::AnalyticsError {
    fn is_bad_input(&self) -> bool {
        wheelvib_analytics::AnalyticsError::is_bad_input(self)
    }
}

impl Classified for wheelvib_analytics::diff::DiffError {
    fn is_bad_input(&self) -> bool {
        wheelvib_analytics::diff::DiffError::is_bad_input(self)
    }
}

/// The one error classification of the CLI: the user's input or settings → exit 2
/// ([`BadInput`], the message kept), anything else → exit 1.
pub fn classify<E: Classified>(e: E) -> anyhow::Error {
    if e.is_bad_input() {
        bad_input(e)
    } else {
        anyhow::Error::new(e)
    }
}

/// The error and its causes on one line, each cause once: a cause whose text is already on
/// the line (an error type that repeats its source in its own message) is not repeated.
pub fn one_line(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string().replace('\n', " ");
        if text.is_empty() || line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

/// Prints the one-line cause and maps the result to an exit code.
pub fn report(result: anyhow::Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.is::<Differs>() => {
            eprintln!("wheelvib: {e}");
            ExitCode::from(1)
        }
        Err(e) if e.is::<Interrupted>() => {
            eprintln!("wheelvib: {e}");
            ExitCode::from(130)
        }
        Err(e) => {
            eprintln!("wheelvib: error: {}", one_line(&e));
            if e.chain().any(|c| c.is::<BadInput>()) {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `classify` follows each library's `is_bad_input`: a missing file is the user's
    /// (exit 2, message kept), a read failure of an existing one is not (exit 1).
    #[test]
    fn classify_follows_the_library() {
        let io = |kind| wheelvib_ingest::IngestError::Io {
            path: "rec.csv".into(),
            source: std::io::Error::new(kind, "boom"),
        };
        let missing = classify(io(std::io::ErrorKind::NotFound));
        assert!(missing.is::<BadInput>());
        assert!(missing.to_string().contains("rec.csv"), "{missing}");
        let failed = classify(io(std::io::ErrorKind::Other));
        assert!(!failed.chain().any(|c| c.is::<BadInput>()));
        assert!(failed.is::<wheelvib_ingest::IngestError>());
        let wrapped = classify(wheelvib_pipeline::PipelineError::from(io(
            std::io::ErrorKind::NotFound,
        )));
        assert!(wrapped.is::<BadInput>());
    }

    /// Repeats its source in its own message, as some error types do.
    #[derive(Debug)]
    struct Repeats {
        path: &'static str,
        source: std::io::Error,
    }

    impl fmt::Display for Repeats {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "cannot read {}: {}", self.path, self.source)
        }
    }

    impl std::error::Error for Repeats {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            Some(&self.source)
        }
    }

    #[test]
    fn each_cause_is_printed_once() {
        // An error that repeats its source, wrapped with context: the cause shows once.
        let e = anyhow::Error::new(Repeats {
            path: "/x.csv",
            source: std::io::Error::other("permission denied"),
        })
        .context("loading the pipeline");
        assert_eq!(
            one_line(&e),
            "loading the pipeline: cannot read /x.csv: permission denied"
        );
    }
}
