//! The detector against known answers and against a direct (whole-record, every window
//! summed anew) implementation of its rules; the segmenter's rows against the segment
//! metrics and the whole record.

use super::*;
use crate::Weighting;
use crate::segment::SegmentMeters;
use crate::segment::tests::{check_row, rel, weigh};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const FS: f64 = 1000.0;

/// The rules of the module documentation applied to a whole record at once: segments as
/// `(label, first, end)` sample indices.
fn direct_segments(y: &[f64], s: &SegmentSettings, fs_hz: f64) -> Vec<(&'static str, u64, u64)> {
    let n = y.len();
    let n_win = (fs_hz.round() as usize).max(1);
    let pad = (s.shock_pad_s * fs_hz).round() as usize;
    let rest_min = ((s.rest_min_s * fs_hz).round() as usize).max(1);
    let mut quiet = vec![false; n];
    for e in n_win.saturating_sub(1)..n {
        let lo = e + 1 - n_win;
        let sum: f64 = y[lo..=e].iter().map(|v| v * v).sum();
        if (sum / n_win as f64).sqrt() < s.rest_rms_m_s2 {
            quiet[lo..=e].fill(true);
        }
    }
    let mut shock = vec![false; n];
    for (h, v) in y.iter().enumerate() {
        if v.abs() > s.shock_peak_m_s2 {
            shock[h.saturating_sub(pad)..(h + pad + 1).min(n)].fill(true);
        }
    }
    let mut labels = vec![AutoLabel::Ride; n];
    let mut i = 0;
    while i < n {
        if !(quiet[i] || shock[i]) {
            i += 1;
            continue;
        }
        let mut j = i;
        while j < n && (quiet[j] || shock[j]) {
            j += 1;
        }
        if j - i >= rest_min {
            labels[i..j].fill(AutoLabel::Rest);
        }
        i = j;
    }
    for (l, &s) in labels.iter_mut().zip(&shock) {
        if s {
            *l = AutoLabel::Shock;
        }
    }
    let mut out: Vec<(&'static str, u64, u64)> = Vec::new();
    for (i, l) in labels.iter().enumerate() {
        match out.last_mut() {
            Some(last) if last.0 == l.as_str() => last.2 += 1,
            _ => out.push((l.as_str(), i as u64, i as u64 + 1)),
        }
    }
    out
}

fn as_samples(segs: &[Segment], fs_hz: f64) -> Vec<(&str, u64, u64)> {
    segs.iter()
        .map(|s| {
            let r = s.sample_range(fs_hz);
            (s.label.as_str(), r.start, r.end)
        })
        .collect()
}

/// Random block lengths summing to `n` (0 and 1 included).
fn random_blocks(rng: &mut StdRng, n: usize) -> Vec<usize> {
    let mut out = Vec::new();
    let mut left = n;
    while left > 0 {
        let c = match rng.random_range(0..4) {
            0 => 0,
            1 => 1,
            2 => rng.random_range(1..100),
            _ => rng.random_range(1..5000),
        }
        .min(left);
        out.push(c);
        left -= c;
    }
    out
}

/// The detector's segments with `y` fed in `blocks`, drained while streaming.
fn detect(y: &[f64], s: &SegmentSettings, blocks: &[usize]) -> Vec<Segment> {
    let mut det = SegmentDetector::new(s, FS).unwrap();
    let mut out = Vec::new();
    let mut at = 0;
    for &c in blocks {
        det.push(&y[at..at + c]);
        at += c;
        assert!(det.sample_count() - det.decided_samples() <= det.max_delay_samples());
        out.extend(det.drain_segments());
    }
    out.extend(det.finish());
    out
}

/// A stretch of `seconds` of the detection channel: quiet (±0.01 m/s² noise) or ride
/// (`4 cos(2π 5 t)` from the stretch's start, whole periods, plus the noise).
fn stretch(rng: &mut StdRng, y: &mut Vec<f64>, seconds: f64, ride: bool) {
    let n = (seconds * FS).round() as usize;
    for i in 0..n {
        let noise = rng.random_range(-0.01..0.01);
        let v = if ride {
            4.0 * (std::f64::consts::TAU * 5.0 * i as f64 / FS).cos()
        } else {
            0.0
        };
        y.push(v + noise);
    }
}

/// Quiet 10 s / ride 20 s with a 3 ms spike at 20 s / quiet 8 s.
fn known_record() -> Vec<f64> {
    let mut rng = StdRng::seed_from_u64(1);
    let mut y = Vec::new();
    stretch(&mut rng, &mut y, 10.0, false);
    stretch(&mut rng, &mut y, 20.0, true);
    stretch(&mut rng, &mut y, 8.0, false);
    y[20_000..20_003].fill(30.0);
    y
}

#[test]
fn rest_ride_shock_ride_rest_with_borders_to_the_sample() {
    let y = known_record();
    let s = SegmentSettings::default();
    let want = [
        ("rest", 0, 10_000),
        ("ride", 10_000, 19_500),
        ("shock", 19_500, 20_503),
        ("ride", 20_503, 30_000),
        ("rest", 30_000, 38_000),
    ];
    assert_eq!(direct_segments(&y, &s, FS), want);
    let mut rng = StdRng::seed_from_u64(2);
    for blocks in [
        vec![y.len()],
        vec![1; y.len()],
        random_blocks(&mut rng, y.len()),
    ] {
        let segs = detect(&y, &s, &blocks);
        assert_eq!(as_samples(&segs, FS), want);
        assert_eq!((segs[2].start_s, segs[2].end_s), (19.5, 20.503));
        assert_eq!(segs[4].end_s, 38.0);
        assert!(segs.iter().all(|s| s.tags.is_empty()));
    }
}

#[test]
fn a_quiet_stretch_shorter_than_rest_min_stays_ride() {
    let mut rng = StdRng::seed_from_u64(3);
    let mut y = Vec::new();
    stretch(&mut rng, &mut y, 10.0, true);
    stretch(&mut rng, &mut y, 4.6, false);
    stretch(&mut rng, &mut y, 5.0, true);
    stretch(&mut rng, &mut y, 6.0, false);
    stretch(&mut rng, &mut y, 5.0, true);
    let s = SegmentSettings::default();
    let want = [
        ("ride", 0, 19_600),
        ("rest", 19_600, 25_600),
        ("ride", 25_600, 30_600),
    ];
    assert_eq!(direct_segments(&y, &s, FS), want);
    assert_eq!(as_samples(&detect(&y, &s, &[y.len()]), FS), want);
    // With rest_min_s = 4 the first quiet stretch is a rest too.
    let s4 = SegmentSettings {
        rest_min_s: 4.0,
        ..s
    };
    let segs = detect(&y, &s4, &random_blocks(&mut rng, y.len()));
    assert_eq!(as_samples(&segs, FS)[1], ("rest", 10_000, 14_600));
}

#[test]
fn a_record_starting_with_a_shock() {
    let s = SegmentSettings::default();
    let mut rng = StdRng::seed_from_u64(4);
    // Then quiet: shock then rest (the shock bridges the rest run from sample 0).
    let mut y = Vec::new();
    stretch(&mut rng, &mut y, 10.0, false);
    stretch(&mut rng, &mut y, 5.0, true);
    y[100] = 20.0;
    let want = [
        ("shock", 0, 601),
        ("rest", 601, 10_000),
        ("ride", 10_000, 15_000),
    ];
    assert_eq!(direct_segments(&y, &s, FS), want);
    assert_eq!(
        as_samples(&detect(&y, &s, &random_blocks(&mut rng, y.len())), FS),
        want
    );
    // Then ride.
    let mut y = Vec::new();
    stretch(&mut rng, &mut y, 6.0, true);
    y[0] = -9.0;
    let want = [("shock", 0, 501), ("ride", 501, 6_000)];
    assert_eq!(direct_segments(&y, &s, FS), want);
    assert_eq!(as_samples(&detect(&y, &s, &[3, 5990, 7]), FS), want);
}

#[test]
fn shocks_split_rests_and_overlapping_pads_merge() {
    let s = SegmentSettings::default();
    let mut rng = StdRng::seed_from_u64(5);
    let mut y = Vec::new();
    stretch(&mut rng, &mut y, 8.0, false);
    stretch(&mut rng, &mut y, 10.0, true);
    stretch(&mut rng, &mut y, 2.0, false);
    // A bump while standing still: the 8 s rest is split, both pieces (3.5 s) stay rest.
    y[4000] = 12.0;
    // Pads 0.8 s apart overlap: one shock. Pads 1.2 s apart: two shocks.
    y[11_000] = 7.0;
    y[11_800] = -7.0;
    y[14_000] = 7.0;
    y[15_200] = 7.0;
    // A shock at the very end: its pad is cut there.
    y[19_900] = 6.0;
    let want = [
        ("rest", 0, 3_500),
        ("shock", 3_500, 4_501),
        ("rest", 4_501, 8_000),
        ("ride", 8_000, 10_500),
        ("shock", 10_500, 12_301),
        ("ride", 12_301, 13_500),
        ("shock", 13_500, 14_501),
        ("ride", 14_501, 14_700),
        ("shock", 14_700, 15_701),
        ("ride", 15_701, 18_000),
        ("ride", 18_000, 19_400),
        ("shock", 19_400, 20_000),
    ];
    // Adjacent ride pieces are one segment.
    let mut merged: Vec<(&str, u64, u64)> = Vec::new();
    for w in want {
        match merged.last_mut() {
            Some(last) if last.0 == w.0 => last.2 = w.2,
            _ => merged.push(w),
        }
    }
    assert_eq!(direct_segments(&y, &s, FS), merged);
    for _ in 0..3 {
        let blocks = random_blocks(&mut rng, y.len());
        assert_eq!(as_samples(&detect(&y, &s, &blocks), FS), merged);
    }
}

/// Many random regimes: the streaming detector equals the direct rules in any blocks.
#[test]
fn random_records_match_the_direct_rules() {
    let mut rng = StdRng::seed_from_u64(6);
    let settings = [
        SegmentSettings::default(),
        SegmentSettings {
            rest_rms_m_s2: 0.5,
            rest_min_s: 2.0,
            shock_peak_m_s2: 4.0,
            shock_pad_s: 1.7,
        },
        SegmentSettings {
            rest_min_s: 0.3,
            shock_pad_s: 0.0004,
            ..SegmentSettings::default()
        },
    ];
    for s in settings {
        let mut y = Vec::new();
        for _ in 0..12 {
            let seconds = rng.random_range(0.2..7.0);
            let level = [0.0, 0.05, 0.3, 1.0, 2.0][rng.random_range(0..5)];
            for _ in 0..(seconds * FS) as usize {
                let spike = if rng.random_range(0..3000) == 0 {
                    8.0
                } else {
                    0.0
                };
                y.push(level * rng.random_range(-1.7..1.7) + spike);
            }
        }
        let want = direct_segments(&y, &s, FS);
        assert!(want.len() > 5, "{want:?}");
        for _ in 0..3 {
            let blocks = random_blocks(&mut rng, y.len());
            assert_eq!(as_samples(&detect(&y, &s, &blocks), FS), want, "{s:?}");
        }
    }
    // Shorter than a window: nothing is quiet.
    let s = SegmentSettings::default();
    assert_eq!(
        as_samples(&detect(&[0.0; 999], &s, &[999]), FS),
        [("ride", 0, 999)]
    );
    assert!(detect(&[], &s, &[]).is_empty());
}

/// The whole chain on a weighted record: the rows are the segment metrics of the
/// detected segments bit for bit, in any blocks; energies add up to the whole record's;
/// the delay line stays within its bound.
#[test]
fn auto_segmenter_rows_add_up_and_do_not_depend_on_blocks() {
    let fs_hz = FS;
    let mut rng = StdRng::seed_from_u64(7);
    // Unweighted: still (sensor noise), a ride, a kerb drop (3 ms half-sine), the ride, still.
    let mut raw: Vec<f64> = Vec::new();
    for (seconds, level) in [(10.0, 0.01), (20.0, 1.5), (8.0, 0.01)] {
        for _ in 0..(seconds * fs_hz) as usize {
            raw.push(level * rng.random_range(-1.7..1.7));
        }
    }
    for k in 0..3 {
        raw[20_000 + k] += 200.0 * (std::f64::consts::PI * (k as f64 + 0.5) / 3.0).sin();
    }
    let locs = ["seat", "pelvis", "head"];
    let mut ys = Vec::new();
    let mut meters = Vec::new();
    for (k, loc) in locs.iter().enumerate() {
        let x: Vec<f64> = raw.iter().map(|v| v * (1.0 - 0.2 * k as f64)).collect();
        let (y, m) = weigh(loc, Weighting::Wk, fs_hz, &x);
        ys.push(y);
        meters.push(m);
    }
    let n = raw.len();
    let s = SegmentSettings::default();
    let strain: Vec<f64> = raw.iter().map(|v| 0.01 * v).collect();

    let run = |blocks: &[usize]| {
        let mut auto = AutoSegmenter::new(&s, fs_hz, &locs, "seat")
            .unwrap()
            .with_peak_channel();
        assert_eq!(auto.max_delay_samples(), 5000 - 1 + 999);
        let mut rows = Vec::new();
        let mut at = 0;
        let mut most = 0;
        for &c in blocks {
            let block: Vec<&[f64]> = ys.iter().map(|y| &y[at..at + c]).collect();
            auto.push(at as u64, &block).unwrap();
            auto.push_peak(at as u64, &strain[at..at + c]).unwrap();
            at += c;
            most = most.max(auto.buffered_samples());
            assert!(auto.buffered_samples() <= auto.max_delay_samples());
            rows.extend(auto.drain_finished());
        }
        rows.extend(auto.finish());
        (rows, most)
    };
    let (reference, _) = run(&[n]);
    let labels: Vec<&str> = reference.chunks(3).map(|c| c[0].label.as_str()).collect();
    assert_eq!(labels, ["rest", "ride", "shock", "ride", "rest"]);

    // The segments tile the record and are the detector's, which follow the direct rules.
    let mut det = SegmentDetector::new(&s, fs_hz).unwrap();
    det.push(&ys[0]);
    let segs = det.finish();
    assert_eq!(as_samples(&segs, fs_hz), direct_segments(&ys[0], &s, fs_hz));
    let spans = as_samples(&segs, fs_hz);
    assert_eq!(spans[0].1, 0);
    assert_eq!(spans.last().unwrap().2, n as u64);
    assert!(spans.windows(2).all(|w| w[0].2 == w[1].1));
    // The rest borders are where the still parts are, to within the filter's settling.
    assert!((spans[0].2 as i64 - 10_000).abs() < 300, "{spans:?}");
    assert!((spans[4].1 as i64 - 30_000).abs() < 600, "{spans:?}");
    assert!(spans[2].1 < 20_000 && spans[2].2 > 20_003, "{spans:?}");

    // Rows: the metrics of the segments over the whole-record filter output.
    let mut sm = SegmentMeters::new(segs.clone(), fs_hz, &locs)
        .unwrap()
        .with_peak_channel();
    let block: Vec<&[f64]> = ys.iter().map(|y| &y[..]).collect();
    sm.push(0, &block).unwrap();
    sm.push_peak(0, &strain).unwrap();
    assert_eq!(sm.finish(), reference);
    for row in &reference {
        let k = locs.iter().position(|l| *l == row.location).unwrap();
        let r = Segment::new("", row.start_s, row.end_s).sample_range(fs_hz);
        let (a, b) = (r.start as usize, r.end as usize);
        check_row(row, &ys[k][a..b], fs_hz);
        let peak = strain[a..b].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert_eq!(row.peak_strain, Some(peak));
        assert!(!row.cut_at_end);
    }
    for (k, m) in meters.iter().enumerate() {
        let sum: f64 = reference
            .iter()
            .filter(|r| r.location == locs[k])
            .map(|r| r.energy_m2_s3)
            .sum();
        let whole = m.aw_m_s2().powi(2) * m.duration_s();
        assert!(rel(sum, whole) < 1e-12, "{}: {sum} vs {whole}", locs[k]);
        let count: u64 = reference
            .iter()
            .filter(|r| r.location == locs[k])
            .map(|r| r.sample_count)
            .sum();
        assert_eq!(count, n as u64);
    }

    // Any blocks: the same rows, bit for bit.
    for _ in 0..4 {
        let (rows, _) = run(&random_blocks(&mut rng, n));
        assert_eq!(rows, reference);
    }
}

#[test]
fn a_long_record_keeps_a_bounded_delay_line() {
    let fs_hz = 500.0;
    let s = SegmentSettings::default();
    let mut auto = AutoSegmenter::new(&s, fs_hz, &["seat", "head"], "head").unwrap();
    // M - 1 + max(N - 1, P) = 2499 + 499.
    assert_eq!(auto.max_delay_samples(), 2998);
    let mut rng = StdRng::seed_from_u64(8);
    let n = (600.0 * fs_hz) as usize;
    let mut level = 0.0;
    let mut at = 0;
    let mut rows = Vec::new();
    let mut most = 0;
    while at < n {
        let c = rng.random_range(1..4000).min(n - at);
        if rng.random_range(0..6) == 0 {
            level = [0.0, 0.02, 1.0][rng.random_range(0..3)];
        }
        let y: Vec<f64> = (0..c)
            .map(|_| level * rng.random_range(-1.0..1.0))
            .collect();
        auto.push(at as u64, &[&y, &y]).unwrap();
        at += c;
        most = most.max(auto.buffered_samples());
        assert!(auto.buffered_samples() <= 2998);
        rows.extend(auto.drain_finished());
    }
    // Rows came out while streaming, not only at the end.
    assert!(rows.len() > 10);
    assert!(most > 2000, "{most}");
    rows.extend(auto.finish());
    let count: u64 = rows
        .iter()
        .filter(|r| r.location == "seat")
        .map(|r| r.sample_count)
        .sum();
    assert_eq!(count, n as u64);
}

#[test]
fn settings_defaults_serde_and_checks() {
    let d = SegmentSettings::default();
    assert_eq!(
        (
            d.rest_rms_m_s2,
            d.rest_min_s,
            d.shock_peak_m_s2,
            d.shock_pad_s
        ),
        (0.1, 5.0, 5.0, 0.5)
    );
    let s: SegmentSettings = toml::from_str("rest_min_s = 3.0").unwrap();
    assert_eq!(
        s,
        SegmentSettings {
            rest_min_s: 3.0,
            ..d
        }
    );
    assert!(toml::from_str::<SegmentSettings>("rest_min = 3.0").is_err());
    assert!(d.check().is_ok());
    for key in [
        "rest_rms_m_s2",
        "rest_min_s",
        "shock_peak_m_s2",
        "shock_pad_s",
    ] {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let mut s = d;
            match key {
                "rest_rms_m_s2" => s.rest_rms_m_s2 = bad,
                "rest_min_s" => s.rest_min_s = bad,
                "shock_peak_m_s2" => s.shock_peak_m_s2 = bad,
                _ => s.shock_pad_s = bad,
            }
            let e = s.check().unwrap_err();
            assert!(e.is_bad_input());
            assert!(e.to_string().contains(key), "{e}");
            assert!(SegmentDetector::new(&s, FS).is_err());
            assert!(AutoSegmenter::new(&s, FS, &["seat"], "seat").is_err());
        }
    }
    let e = AutoSegmenter::new(&d, FS, &["seat", "head"], "pelvis").unwrap_err();
    assert!(e.is_bad_input());
    assert!(
        e.to_string().contains("pelvis") && e.to_string().contains("seat, head"),
        "{e}"
    );
    assert!(SegmentDetector::new(&d, 0.0).unwrap_err().is_bad_input());
    let mut auto = AutoSegmenter::new(&d, FS, &["seat"], "seat").unwrap();
    assert_eq!(auto.push_peak(0, &[]), Err(SegmentError::NoPeakChannel));
    assert!(matches!(
        auto.push(3, &[&[0.0]]),
        Err(SegmentError::OutOfOrder {
            expected: 0,
            got: 3,
            ..
        })
    ));
}

/// With a shock channel, the automatic segments tile the record, so their doses add up:
/// `Σ Dz⁶` over the seat rows is the record's `Dz⁶`, and each segment's dose equals the
/// event meters' over the same borders, to the bit.
#[test]
fn automatic_segments_carry_the_shock_dose() {
    let fs_hz = 1000.0;
    let mut rng = StdRng::seed_from_u64(3);
    // Quiet, curb drops, quiet, riding: rests, shocks and rides.
    let n = 40_000;
    let raw: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 / fs_hz;
            let ph = t % 2.0 - 1.0;
            let drop = if (10.0..20.0).contains(&t) && (0.0..0.05).contains(&ph) {
                35.0 * (std::f64::consts::PI * ph / 0.05).sin()
            } else {
                0.0
            };
            let ride = if t >= 28.0 { 1.0 } else { 0.01 };
            ride * rng.random_range(-1.0..1.0) + drop
        })
        .collect();
    let (y, _) = weigh("seat", Weighting::Wk, fs_hz, &raw);
    let mut dose = crate::shock::SpinalDoseMeter::new(fs_hz)
        .unwrap()
        .with_trace();
    let mut auto = AutoSegmenter::new(&SegmentSettings::default(), fs_hz, &["seat"], "seat")
        .unwrap()
        .with_shock_channel("seat")
        .unwrap();
    let mut rows = Vec::new();
    for (k, c) in raw.chunks(777).enumerate() {
        let at = k * 777;
        auto.push(at as u64, &[&y[at..at + c.len()]]).unwrap();
        dose.push(c);
        auto.push_shock(&dose.take_trace()).unwrap();
        rows.extend(auto.drain_finished());
    }
    auto.push_shock(&dose.finish_trace()).unwrap();
    rows.extend(auto.finish());
    let labels: Vec<&str> = rows.iter().map(|r| r.label.as_str()).collect();
    assert!(
        labels.contains(&"shock") && labels.contains(&"rest"),
        "{labels:?}"
    );
    let sum6: f64 = rows.iter().map(|r| r.spinal.unwrap().dz_m_s2.powi(6)).sum();
    assert!(rel(sum6, dose.dz_m_s2().powi(6)) < 1e-12);
    assert!(
        rows.iter()
            .any(|r| r.label == "shock" && r.spinal.unwrap().applies)
    );
    // The same borders as events: the same doses.
    let segs: Vec<Segment> = rows
        .iter()
        .map(|r| Segment::new(r.label.clone(), r.start_s, r.end_s))
        .collect();
    let mut dose2 = crate::shock::SpinalDoseMeter::new(fs_hz)
        .unwrap()
        .with_trace();
    let mut ev = SegmentMeters::new(segs, fs_hz, &["seat"])
        .unwrap()
        .with_shock_channel("seat")
        .unwrap();
    ev.push(0, &[&y]).unwrap();
    dose2.push(&raw);
    ev.push_shock(&dose2.take_trace()).unwrap();
    ev.push_shock(&dose2.finish_trace()).unwrap();
    for (a, b) in rows.iter().zip(ev.finish()) {
        assert_eq!(
            a.spinal.unwrap().dz_m_s2.to_bits(),
            b.spinal.unwrap().dz_m_s2.to_bits(),
            "{} at {}",
            a.label,
            a.start_s
        );
    }
}
