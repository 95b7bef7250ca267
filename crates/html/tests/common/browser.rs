//! Opening a page in headless Chromium and collecting what went wrong: console messages,
//! files loaded besides the page, network requests (see `crates/html/tests/browser.rs` for
//! how Chromium reports each), plus a static check of the HTML for external references.
//! Shared by the crate's browser test and the workspace's integration tests (`#[path]`).

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

const CHROMIUM: &str = "/usr/bin/chromium";
const TIMEOUT: Duration = Duration::from_secs(90);

pub fn chromium() -> PathBuf {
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
pub struct Run {
    pub status: ExitStatus,
    pub stderr: String,
    pub png: Vec<u8>,
    pub netlog: String,
    pub page_url: String,
}

pub fn file_url(path: &Path) -> String {
    format!("file://{}", path.display())
}

/// Opens `html` in headless Chromium with a fresh profile under `dir` and takes a
/// 1280 × `height` screenshot.
pub fn run_chromium(html: &Path, dir: &Path, height: u32) -> Run {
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
pub fn problems(run: &Run) -> Vec<String> {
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
pub fn static_problems(html: &str) -> Vec<String> {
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
pub fn png_size(png: &[u8]) -> (u32, u32) {
    assert!(
        png.len() > 24 && png.starts_with(b"\x89PNG\r\n\x1a\n"),
        "not a PNG"
    );
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    (be(&png[16..20]), be(&png[20..24]))
}
