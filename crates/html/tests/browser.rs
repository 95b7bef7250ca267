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

mod common;

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

const CHROMIUM: &str = "/usr/bin/chromium";
const TIMEOUT: Duration = Duration::from_secs(90);

fn chromium() -> PathBuf {
    let path = std::env::var_os("WHEELVIB_CHROMIUM")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(CHROMIUM));
    assert!(
        path.exists(),
        "headless Chromium not found at {}: install it (Debian: `apt-get install -y chromium`; \
CI installs it) or set WHEELVIB_CHROMIUM to its path. This test does not pass without it.",
        path.display()
    );
    path
}

/// What one Chromium run left behind.
struct Run {
    status: ExitStatus,
    stderr: String,
    png: Vec<u8>,
    netlog: String,
    page_url: String,
}

fn file_url(path: &Path) -> String {
    format!("file://{}", path.display())
}

/// Opens `html` in headless Chromium with a fresh profile under `dir` and takes a
/// 1280 × `height` screenshot.
fn run_chromium(html: &Path, dir: &Path, height: u32) -> Run {
    let profile = dir.join("profile");
    let png = dir.join("shot.png");
    let netlog = dir.join("netlog.json");
    let page_url = file_url(html);
    let mut child = Command::new(chromium())
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            // Chromium's own background requests (account, time, search prefetch) stay
            // off the network: no host name resolves.
            "--host-resolver-rules=MAP * ~NOTFOUND",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--window-size=1280,{height}"))
        .arg(format!("--screenshot={}", png.display()))
        .args([
            "--enable-logging=stderr",
            "--v=0",
            "--vmodule=file_url_loader_factory=1",
        ])
        .arg(format!("--log-net-log={}", netlog.display()))
        .arg(&page_url)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start chromium");
    let mut stderr_pipe = child.stderr.take().expect("stderr pipe");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stderr_pipe.read_to_string(&mut s);
        s
    });
    let started = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait for chromium") {
            break status;
        }
        if started.elapsed() > TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            panic!("chromium did not finish within {TIMEOUT:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let stderr = reader.join().expect("stderr reader");
    Run {
        status,
        stderr,
        png: std::fs::read(&png).unwrap_or_default(),
        netlog: std::fs::read_to_string(&netlog).unwrap_or_default(),
        page_url,
    }
}

/// Everything the run says went wrong: console lines, resources loaded beyond the page,
/// network requests of the page. Panics when the evidence itself is missing (the page's
/// own load line, a readable net log), so a Chromium that stops logging cannot pass.
fn problems(run: &Run) -> Vec<String> {
    let mut found = Vec::new();
    let mut page_seen = false;
    for line in run.stderr.lines() {
        if line.contains(":CONSOLE") || line.contains("Uncaught") {
            found.push(format!("console: {line}"));
        }
        if let Some((_, url)) = line.split_once("FileURLLoader::Start: ") {
            let url = url.trim();
            if url == run.page_url {
                page_seen = true;
            } else {
                found.push(format!("resource load: {url}"));
            }
        }
    }
    assert!(
        page_seen,
        "no `FileURLLoader::Start: {}` line: this Chromium does not log file loads as \
expected, so missing resources could not be detected.\nstderr:\n{}",
        run.page_url, run.stderr
    );
    let log: Value = serde_json::from_str(&run.netlog)
        .unwrap_or_else(|e| panic!("the net log is not JSON ({e}); {} bytes", run.netlog.len()));
    let start_job = log["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
        .as_u64()
        .expect("URL_REQUEST_START_JOB in the net log's constants");
    for event in log["events"].as_array().expect("net log events") {
        if event["type"].as_u64() != Some(start_job) {
            continue;
        }
        let params = &event["params"];
        let nik = params["network_isolation_key"].as_str().unwrap_or("");
        if nik.contains("file://") || params["initiator"] == "null" {
            found.push(format!("network request: {}", params["url"]));
        }
    }
    found
}

/// Static checks of a page's markup: no script, no external resource. Only markup is
/// scanned (user text is escaped, so every raw `<` opens a tag).
fn static_problems(html: &str) -> Vec<String> {
    let mut found = Vec::new();
    let lower = html.to_ascii_lowercase();
    let mut rest = lower.as_str();
    while let Some(i) = rest.find('<') {
        let Some(j) = rest[i..].find('>') else { break };
        let tag = &rest[i + 1..i + j];
        rest = &rest[i + j + 1..];
        let name: String = tag
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric())
            .collect();
        if matches!(
            name.as_str(),
            "script" | "link" | "iframe" | "object" | "embed" | "base"
        ) {
            found.push(format!("<{name}> element: <{tag}>"));
        }
        for attr in [
            "src",
            "href",
            "srcset",
            "xlink:href",
            "poster",
            "data",
            "action",
        ] {
            let mut t = tag;
            let pat = format!(" {attr}=");
            while let Some(k) = t.find(&pat) {
                let v = t[k + pat.len()..].trim_start_matches(['"', '\'']);
                let local = v.starts_with('#') || v.starts_with("data:");
                let value: String = v
                    .chars()
                    .take_while(|&c| c != '"' && c != '\'' && c != ' ')
                    .collect();
                if !local {
                    found.push(format!(
                        "<{name} {attr}={value}>: not a data: URI or a #fragment"
                    ));
                }
                t = &t[k + pat.len()..];
            }
        }
        if name == "img" && !tag.contains(" src=\"data:") && !tag.contains(" src='data:") {
            found.push(format!("<img> without a data: URI: <{tag}>"));
        }
        if name == "style" {
            let end = rest.find("</style>").unwrap_or(rest.len());
            let css = &rest[..end];
            for (k, _) in css.match_indices("url(") {
                let v = css[k + 4..].trim_start_matches(['"', '\'']);
                if !v.starts_with('#') && !v.starts_with("data:") {
                    found.push(format!("CSS url({}…)", &v[..v.len().min(30)]));
                }
            }
            if css.contains("@import") {
                found.push("CSS @import".to_owned());
            }
        }
    }
    for scheme in ["http://", "https://"] {
        for (k, _) in lower.match_indices(scheme) {
            let before = &lower[k.saturating_sub(7)..k];
            if !before.ends_with("xmlns=\"") {
                found.push(format!("{scheme} reference at byte {k}"));
            }
        }
    }
    found
}

/// Width and height from a PNG's IHDR.
fn png_size(png: &[u8]) -> (u32, u32) {
    assert!(
        png.len() > 24 && png.starts_with(b"\x89PNG\r\n\x1a\n"),
        "not a PNG"
    );
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    (be(&png[16..20]), be(&png[20..24]))
}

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
