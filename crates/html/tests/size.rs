//! The size bound of a large review: 20 recordings of 1 h (3600 windows, 7200 GPS fixes,
//! 200 segment rows and 500 alarms each) render to less than 5 MB.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::time::Instant;

#[test]
fn twenty_hours_of_recordings_stay_under_five_megabytes() {
    let review = common::review(20, 3600.0);
    let r = &review.recordings[0];
    assert_eq!(
        (
            r.windows.len(),
            r.route.len(),
            r.segments.len(),
            r.alarms.len()
        ),
        (3600, 7200, 200, 500)
    );
    let started = Instant::now();
    let html = wheelvib_html::render_html(&review).unwrap();
    let elapsed = started.elapsed();
    // Reported, not asserted (CODE_STYLE: speed is measured by benchmarks, not tests).
    eprintln!(
        "20 x 1 h: {} bytes in {:.1} ms (this profile)",
        html.len(),
        elapsed.as_secs_f64() * 1e3
    );
    assert!(html.len() < 5_000_000, "{} bytes", html.len());
    assert_eq!(html.matches("<section class=\"recording\"").count(), 20);
    assert_eq!(
        html.matches("<svg").count(),
        20 * 3 + 10,
        "scatter on every other recording"
    );
    assert_eq!(html.matches("… 400 more alarms").count(), 20);
}
