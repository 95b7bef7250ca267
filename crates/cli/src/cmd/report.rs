//! `wheelvib report OUT_DIR --html FILE`: the trial review as one self-contained HTML page.

use std::path::{Path, PathBuf};

use clap::Args;

use crate::cmd::common::classify;

/// Arguments of `wheelvib report`.
#[derive(Args, Debug)]
#[command(
    after_help = "Reads the exposure (required), segments, windows and alarms tables of OUT_DIR (and the \
response table's lat_deg/lon_deg where the recordings carry GPS), as `wheelvib simulate --out` and \
`wheelvib run` write them, and writes one HTML file that opens anywhere without network access: no \
external assets, no scripts, every plot an inline SVG. Per recording: the metrics table, the segment \
table and the alarm list; plots of a_w and VDV per segment label, the strain distribution, measured \
against predicted r.m.s. per window and the route coloured by a_w; then the run's settings, the \
parameter set and its fit to ISO 5982's seat-to-head curve, and the software version. Segments come from \
`simulate --events FILE` and `--segments rest,shock,ride`. See docs/analytics.md (Reports)."
)]
pub struct ReportArgs {
    /// Results folder (as given to `wheelvib simulate --out`).
    pub dir: PathBuf,
    /// The HTML file to write (complete or not at all).
    #[arg(long, value_name = "FILE")]
    pub html: PathBuf,
    /// Only this trial's recordings.
    #[arg(long, value_name = "T")]
    pub trial: Option<String>,
    /// The page's title (default: the folder's name).
    #[arg(long)]
    pub title: Option<String>,
}

/// Runs `wheelvib report`.
pub fn run(a: ReportArgs) -> anyhow::Result<()> {
    if !a.dir.is_dir() {
        return Err(crate::exit::bad_input(format!(
            "{} is not a folder",
            a.dir.display()
        )));
    }
    let opts = wheelvib_analytics::review::ReviewOptions {
        trial: a.trial.clone(),
        title: a.title.clone(),
        software_version: env!("CARGO_PKG_VERSION").to_string(),
    };
    let review = wheelvib_analytics::review::build_review(&a.dir, &opts).map_err(classify)?;
    if let (Some(t), true) = (&a.trial, review.recordings.is_empty()) {
        return Err(crate::exit::bad_input(format!(
            "--trial {t}: no such trial in {}",
            a.dir.display()
        )));
    }
    let html = wheelvib_html::render_html(&review)
        .map_err(wheelvib_analytics::AnalyticsError::from)
        .map_err(classify)?;
    write_text(&a.html, ".html", &html)?;
    let segments: usize = review.recordings.iter().map(|r| r.segments.len()).sum();
    eprintln!(
        "wrote {}: {} recording(s), {segments} segment row(s), {} KiB",
        a.html.display(),
        review.recordings.len(),
        html.len().div_ceil(1024)
    );
    Ok(())
}

/// Writes `text` to `path`, complete or not at all.
pub fn write_text(path: &Path, suffix: &str, text: &str) -> anyhow::Result<()> {
    wheelvib_fsio::write_atomic(path, suffix, |f| {
        use std::io::Write;
        f.write_all(text.as_bytes())
    })
    .map_err(|e| match e {
        wheelvib_fsio::WriteError::Write(e) => anyhow::anyhow!("{}: {e}", path.display()),
        wheelvib_fsio::WriteError::Commit(e) => anyhow::anyhow!("{e}"),
    })
}
