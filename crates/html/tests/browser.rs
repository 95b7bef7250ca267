//! The rendered page in a real browser: headless Chromium opens it from a file, takes a
//! screenshot, and must report no console message, load no resource beyond the page
//! itself and make no network request. A second test proves each detection can fail, on
//! a page made to trip every one of them.
//!
//! How Chromium reports what the test looks for (Chromium 148, `--enable-logging=stderr
//! --v=0`):
//! - a console message (`console.error`, an uncaught exception, …) is a stderr line
//!   `[pid:tid:date/time:INFO:CONSOLE:1] "message", source: file:///… (1)` (older versions
//!   write `CONSOLE(1)`); "Uncaught" starts an exception's message;
//! - a failed image or stylesheet load is **not** a console line on stderr (DevTools shows
//!   it, the log does not), so each file the page loads is logged instead, with
//!   `--vmodule=file_url_loader_factory=1`: `FileURLLoader::Start: file:///…`. The page is
//!   self-contained, so any such line but the page's own is a failure (present or not);
//! - a network request is an event `URL_REQUEST_START_JOB` in the net log
//!   (`--log-net-log=FILE`); the page's requests carry the `file://` network isolation
//!   key, Chromium's own background requests do not. `--host-resolver-rules` keeps all of
//!   them off the network.
//!
//! The tests need Chromium (`/usr/bin/chromium`, or the path in `WHEELVIB_CHROMIUM`); they
//! fail, saying so, when it is missing. `WHEELVIB_HTML_SCREENSHOT=FILE.png` keeps a copy of
//! the review's screenshot, and the page beside it as `FILE.html`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "common/browser.rs"]
mod check;
mod common;

use std::path::PathBuf;

use check::{png_size, problems, run_chromium, static_problems};

fn representative_review() -> wheelvib_html::Review {
    let mut review = common::review(2, 1500.0);
    review.title = "Field trial 3 <review> & \"checks\"".to_owned();
    // Users' labels and tags, with characters that must stay text.
    let r = &mut review.recordings[1];
    for s in r.segments.iter_mut().filter(|s| s.label == "cobbles") {
        s.label = "cobbles <b>& \"setts\"</b>".to_owned();
        s.tags.push((
            "note".to_owned(),
            "</script><script>alert(1)</script>".to_owned(),
        ));
    }
    r.alarms[0].message = "strain 0.45 > critical 0.42 <img src=x>".to_owned();
    review
}

#[test]
fn the_review_renders_in_chromium_without_errors() {
    let review = representative_review();
    let html = wheelvib_html::render_html(&review).unwrap();
    assert_eq!(static_problems(&html), Vec::<String>::new());
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("review.html");
    std::fs::write(&page, &html).unwrap();
    let run = run_chromium(&page, dir.path(), 4000);
    assert!(
        run.status.success(),
        "chromium exited with {}:\n{}",
        run.status,
        run.stderr
    );
    assert_eq!(
        problems(&run),
        Vec::<String>::new(),
        "stderr:\n{}",
        run.stderr
    );
    assert_eq!(png_size(&run.png), (1280, 4000));
    // A blank or nearly blank 1280 × 4000 screenshot compresses to a few kB.
    assert!(
        run.png.len() > 100_000,
        "screenshot of {} bytes",
        run.png.len()
    );
    if let Some(keep) = std::env::var_os("WHEELVIB_HTML_SCREENSHOT") {
        let keep = PathBuf::from(keep);
        std::fs::write(&keep, &run.png).unwrap();
        std::fs::write(keep.with_extension("html"), &html).unwrap();
    }
}

#[test]
fn the_detection_catches_console_errors_and_missing_resources() {
    let bad = r#"<!DOCTYPE html><html><head><meta charset="utf-8"><title>bad</title>
<style>body{background:url(missing-background.png)}</style>
<link rel="stylesheet" href="http://127.0.0.1:9/remote.css">
</head><body><p>a page that trips every check</p>
<img src="missing-image.png" alt="">
<script>console.error("deliberate console error"); notDefinedAnywhere();</script>
</body></html>"#;
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("bad.html");
    std::fs::write(&page, bad).unwrap();
    let run = run_chromium(&page, dir.path(), 600);
    assert!(
        run.status.success(),
        "chromium exited with {}:\n{}",
        run.status,
        run.stderr
    );
    let found = problems(&run);
    let has = |needle: &str| found.iter().any(|p| p.contains(needle));
    assert!(
        has("console: ") && has("deliberate console error"),
        "{found:#?}"
    );
    assert!(
        has("Uncaught ReferenceError: notDefinedAnywhere"),
        "{found:#?}"
    );
    assert!(
        has("resource load: file://") && has("missing-image.png"),
        "{found:#?}"
    );
    assert!(has("missing-background.png"), "{found:#?}");
    assert!(
        has("network request: \"http://127.0.0.1:9/remote.css\""),
        "{found:#?}"
    );

    let found = static_problems(bad);
    let has = |needle: &str| found.iter().any(|p| p.contains(needle));
    assert!(has("<script> element"), "{found:#?}");
    assert!(
        has("<link> element") && has("href=http://127.0.0.1:9/remote.css"),
        "{found:#?}"
    );
    assert!(has("<img> without a data: URI"), "{found:#?}");
    assert!(has("CSS url(missing-background.png"), "{found:#?}");
    assert!(has("http:// reference"), "{found:#?}");
    // A data: image and an in-page link are fine.
    let fine =
        r##"<p><img src="data:image/png;base64,iVBORw0KGgo=" alt=""><a href="#top">top</a></p>"##;
    assert_eq!(static_problems(fine), Vec::<String>::new());
}
