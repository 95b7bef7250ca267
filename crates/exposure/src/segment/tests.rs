//! Segment metrics against independent computations over the weighted samples of one
//! filter run over the whole record.

use super::*;
use crate::{ExposureMeter, Weighting};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const TAU_F: f64 = std::f64::consts::TAU;

pub(crate) fn rel(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        (a - b).abs() / a.abs().max(b.abs())
    }
}

/// Broadband noise, a sine and a few shocks (m/s², unweighted).
fn raw_record(rng: &mut StdRng, n: usize, fs_hz: f64, f_hz: f64) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let shock = if i % 2311 == 17 { 20.0 } else { 0.0 };
            rng.random_range(-1.0..1.0) + 0.7 * (TAU_F * f_hz * i as f64 / fs_hz).sin() + shock
        })
        .collect()
}

/// One meter over the whole record, sample by sample: its weighted samples and the meter.
pub(crate) fn weigh(loc: &str, w: Weighting, fs_hz: f64, x: &[f64]) -> (Vec<f64>, ExposureMeter) {
    let mut m = ExposureMeter::new(loc, w, fs_hz).unwrap();
    let y = x.iter().map(|&v| m.push_one(v)).collect();
    (y, m)
}

/// The metrics of a weighted slice, computed directly from their definitions:
/// `(a_w, MTVV, VDV, peak, energy)`, MTVV by summing every window anew.
pub(crate) fn direct(y: &[f64], fs_hz: f64) -> (f64, f64, f64, f64, f64) {
    let n = y.len();
    let n_win = (fs_hz.round() as usize).max(1);
    let s2: f64 = y.iter().map(|v| v * v).sum();
    let aw = if n == 0 { 0.0 } else { (s2 / n as f64).sqrt() };
    let mut mtvv: f64 = 0.0;
    for i in 0..n {
        let lo = (i + 1).saturating_sub(n_win);
        let w: f64 = y[lo..=i].iter().map(|v| v * v).sum();
        mtvv = mtvv.max((w / n_win as f64).sqrt());
    }
    let vdv = (y.iter().map(|v| v.powi(4)).sum::<f64>() / fs_hz).powf(0.25);
    let peak = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    (aw, mtvv, vdv, peak, s2 / fs_hz)
}

/// Checks a row against the direct metrics of its slice, to 1e-9 (energy 1e-12).
pub(crate) fn check_row(row: &SegmentRow, y: &[f64], fs_hz: f64) {
    let (aw, mtvv, vdv, peak, energy) = direct(y, fs_hz);
    let what = format!("{} {}", row.label, row.location);
    assert_eq!(row.sample_count, y.len() as u64, "{what}");
    assert!(
        rel(row.duration_s, y.len() as f64 / fs_hz) < 1e-15,
        "{what}"
    );
    for (name, got, want, tol) in [
        ("aw", row.aw_m_s2, aw, 1e-9),
        ("mtvv", row.mtvv_m_s2, mtvv, 1e-9),
        ("vdv", row.vdv_m_s1_75, vdv, 1e-9),
        ("crest", row.crest_factor, peak / aw, 1e-9),
        ("energy", row.energy_m2_s3, energy, 1e-12),
    ] {
        assert!(rel(got, want) < tol, "{what} {name}: {got} vs {want}");
    }
    assert_eq!(row.peak_m_s2, peak, "{what}");
}

const LOCS: [&str; 3] = ["seat", "pelvis", "head"];

/// A 12.345 s record at 1 kHz of three locations (Wk, Wk, Wd): the weighted samples and
/// the whole-record meters.
fn three_locations(seed: u64) -> (f64, Vec<Vec<f64>>, Vec<ExposureMeter>) {
    let fs_hz = 1000.0;
    let n = 12_345;
    let mut rng = StdRng::seed_from_u64(seed);
    let mut ys = Vec::new();
    let mut meters = Vec::new();
    for (loc, w, f_hz) in [
        ("seat", Weighting::Wk, 4.2),
        ("pelvis", Weighting::Wk, 6.1),
        ("head", Weighting::Wd, 1.3),
    ] {
        let (y, m) = weigh(loc, w, fs_hz, &raw_record(&mut rng, n, fs_hz, f_hz));
        ys.push(y);
        meters.push(m);
    }
    (fs_hz, ys, meters)
}

/// Tiling `a`, `b`, `c`; overlapping `kerb` (tagged); `mid` inside a block with a border
/// between samples; `blip` shorter than τ; `all`.
fn review_segments() -> Vec<Segment> {
    vec![
        Segment::new("a", 0.0, 3.3),
        Segment::new("b", 3.3, 7.1),
        Segment::new("c", 7.1, 12.345),
        Segment::new("kerb", 2.5, 4.0).with_tag("obstacle", "kerb 6 cm"),
        Segment::new("mid", 5.2003, 5.9),
        Segment::new("blip", 6.0, 6.3),
        Segment::new("all", 0.0, 12.345),
    ]
}

fn feed(meters: &mut SegmentMeters, ys: &[Vec<f64>], chunks: &[usize], peak: Option<&[f64]>) {
    let mut at = 0;
    for &c in chunks {
        let block: Vec<&[f64]> = ys.iter().map(|y| &y[at..at + c]).collect();
        meters.push(at as u64, &block).unwrap();
        if let Some(p) = peak {
            meters.push_peak(at as u64, &p[at..at + c]).unwrap();
        }
        at += c;
    }
}

fn blocks_of(n: usize, size: usize) -> Vec<usize> {
    let mut v = vec![size; n / size];
    v.push(n % size);
    v
}

#[test]
fn segment_metrics_equal_the_whole_record_filter_restricted_to_the_segment() {
    let (fs_hz, ys, whole) = three_locations(1);
    let n = ys[0].len();
    let segs = review_segments();
    let mut meters = SegmentMeters::new(segs.clone(), fs_hz, &LOCS).unwrap();
    feed(&mut meters, &ys, &blocks_of(n, 1024), None);
    let rows = meters.finish();

    // Segment order: by first sample, ties as given; then location order.
    let order: Vec<&str> = rows.chunks(3).map(|c| c[0].label.as_str()).collect();
    assert_eq!(order, ["a", "all", "kerb", "b", "mid", "blip", "c"]);
    for c in rows.chunks(3) {
        let locs: Vec<&str> = c.iter().map(|r| r.location.as_str()).collect();
        assert_eq!(locs, LOCS);
    }
    for row in &rows {
        let seg = segs.iter().find(|s| s.label == row.label).unwrap();
        let r = seg.sample_range(fs_hz);
        let k = LOCS.iter().position(|l| *l == row.location).unwrap();
        check_row(row, &ys[k][r.start as usize..r.end as usize], fs_hz);
        assert_eq!((row.start_s, row.end_s), (seg.start_s, seg.end_s));
        assert_eq!(row.tags, seg.tags);
        assert!(!row.cut_at_end);
        assert_eq!(row.peak_strain, None);
    }
    let range = |label: &str| {
        let r = segs
            .iter()
            .find(|s| s.label == label)
            .unwrap()
            .sample_range(fs_hz);
        (r.start, r.end)
    };
    assert_eq!(range("mid"), (5201, 5900));
    assert_eq!(range("c"), (7100, n as u64));

    for (k, m) in whole.iter().enumerate() {
        let of = |label: &str| {
            rows.iter()
                .find(|r| r.label == label && r.location == LOCS[k])
                .unwrap()
        };
        // Energies of the tiling segments add up to the record's a_w² T.
        let sum: f64 = ["a", "b", "c"].iter().map(|l| of(l).energy_m2_s3).sum();
        let record = m.aw_m_s2().powi(2) * m.duration_s();
        assert!(rel(sum, record) < 1e-12, "{}: {sum} vs {record}", LOCS[k]);
        // The segment covering the record is the meter, bit for bit.
        let all = of("all");
        assert_eq!(all.sample_count, m.sample_count());
        assert_eq!(all.aw_m_s2.to_bits(), m.aw_m_s2().to_bits());
        assert_eq!(all.mtvv_m_s2.to_bits(), m.mtvv_m_s2().to_bits());
        assert_eq!(all.vdv_m_s1_75.to_bits(), m.vdv_m_s1_75().to_bits());
        assert_eq!(all.peak_m_s2.to_bits(), m.peak_m_s2().to_bits());
        assert_eq!(all.crest_factor.to_bits(), m.crest_factor().to_bits());
        assert_eq!(all.energy_m2_s3.to_bits(), m.energy_m2_s3().to_bits());
        assert_eq!(all.duration_s, m.duration_s());
    }
}

/// Random block lengths (0 and 1 included), rows drained while streaming: the same rows,
/// bit for bit, as one block.
#[test]
fn block_sizes_do_not_change_rows() {
    let (fs_hz, ys, _) = three_locations(2);
    let n = ys[0].len();
    let strain: Vec<f64> = (0..n)
        .map(|i| 0.05 * (TAU_F * 2.0 * i as f64 / fs_hz).sin() - if i == 6100 { 0.3 } else { 0.0 })
        .collect();
    let segs = review_segments();
    let mut one = SegmentMeters::new(segs.clone(), fs_hz, &LOCS)
        .unwrap()
        .with_peak_channel();
    feed(&mut one, &ys, &[n], Some(&strain));
    let reference = one.finish();
    assert_eq!(reference.len(), 21);
    let blip = reference.iter().find(|r| r.label == "blip").unwrap();
    assert_eq!(blip.peak_strain, Some(strain[6100].abs()));
    assert!(strain[6100].abs() > 0.25);

    let mut rng = StdRng::seed_from_u64(9);
    for _ in 0..6 {
        let mut m = SegmentMeters::new(segs.clone(), fs_hz, &LOCS)
            .unwrap()
            .with_peak_channel();
        let mut rows = Vec::new();
        let (mut at, mut peak_at) = (0, 0);
        while at < n {
            let c = match rng.random_range(0..4) {
                0 => 0,
                1 => 1,
                2 => rng.random_range(1..40),
                _ => rng.random_range(1..2500),
            }
            .min(n - at);
            let block: Vec<&[f64]> = ys.iter().map(|y| &y[at..at + c]).collect();
            m.push(at as u64, &block).unwrap();
            at += c;
            // The peak channel lags behind now and then.
            if rng.random_range(0..3) > 0 {
                m.push_peak(peak_at as u64, &strain[peak_at..at]).unwrap();
                peak_at = at;
            }
            rows.extend(m.drain_finished());
        }
        m.push_peak(peak_at as u64, &strain[peak_at..]).unwrap();
        rows.extend(m.finish());
        assert_eq!(rows, reference);
    }
}

#[test]
fn empty_segments_report_zeros_not_nan() {
    let (fs_hz, ys, _) = three_locations(3);
    let n = ys[0].len();
    let segs = vec![
        Segment::new("instant", 2.0, 2.0),
        // Both borders between samples 2000 and 2001.
        Segment::new("between", 2.0004, 2.0008),
        Segment::new("one", 2.0004, 2.0018).with_tag("k", "v"),
    ];
    assert_eq!(segs[1].sample_range(fs_hz), 2001..2001);
    assert_eq!(segs[2].sample_range(fs_hz), 2001..2002);
    let mut m = SegmentMeters::new(segs, fs_hz, &LOCS)
        .unwrap()
        .with_peak_channel();
    feed(&mut m, &ys, &blocks_of(n, 700), Some(&vec![0.2; n]));
    let rows = m.finish();
    assert_eq!(rows.len(), 9);
    for row in &rows[..6] {
        assert_eq!(row.sample_count, 0);
        let values = [
            row.duration_s,
            row.aw_m_s2,
            row.mtvv_m_s2,
            row.vdv_m_s1_75,
            row.crest_factor,
            row.peak_m_s2,
            row.energy_m2_s3,
        ];
        assert_eq!(values, [0.0; 7], "{row:?}");
        assert_eq!(row.peak_strain, None);
        assert!(!row.cut_at_end);
    }
    // One sample: a_w = |y|, crest factor 1, MTVV over the τ window with zeros.
    for (k, row) in rows[6..].iter().enumerate() {
        let y = ys[k][2001];
        assert_eq!(row.aw_m_s2, y.abs());
        assert_eq!(row.crest_factor, 1.0);
        assert!(rel(row.mtvv_m_s2, y.abs() / 1000f64.sqrt()) < 1e-15);
        assert_eq!(row.peak_strain, Some(0.2));
        assert_eq!(row.tags, vec![("k".to_string(), "v".to_string())]);
    }
}

#[test]
fn a_segment_past_the_end_is_cut_and_marked() {
    let fs_hz = 400.0;
    let mut rng = StdRng::seed_from_u64(4);
    let (y, _) = weigh(
        "seat",
        Weighting::Wk,
        fs_hz,
        &raw_record(&mut rng, 2000, fs_hz, 5.0),
    );
    let segs = vec![
        Segment::new("whole", 0.0, 5.0),
        Segment::new("tail", 4.0, 6.0),
        Segment::new("after", 5.5, 6.0),
    ];
    let mut m = SegmentMeters::new(segs, fs_hz, &["seat"]).unwrap();
    m.push(0, &[&y]).unwrap();
    // Only the segment inside the record is finished before the end is known.
    let early = m.drain_finished();
    assert_eq!(early.len(), 1);
    assert_eq!(
        (early[0].label.as_str(), early[0].cut_at_end),
        ("whole", false)
    );
    assert_eq!(early[0].end_s, 5.0);
    let rows = m.finish();
    assert_eq!(rows.len(), 2);
    let (tail, after) = (&rows[0], &rows[1]);
    assert!(tail.cut_at_end && after.cut_at_end);
    assert_eq!((tail.start_s, tail.end_s), (4.0, 5.0));
    check_row(tail, &y[1600..], fs_hz);
    assert_eq!(
        (after.start_s, after.end_s, after.sample_count),
        (5.5, 5.5, 0)
    );
    assert_eq!(after.aw_m_s2, 0.0);
}

#[test]
fn decimal_borders_land_on_exact_samples() {
    let fs_hz = 1000.0;
    let mut summed = 0.0;
    for k in 0..=2000u64 {
        let t = k as f64 * 0.1;
        for start in [t, summed] {
            let r = Segment::new("s", start, start + 0.1).sample_range(fs_hz);
            assert_eq!(r, 100 * k..100 * k + 100, "k {k} start {start:?}");
        }
        summed += 0.1;
    }
    // 0.1 + 0.2 = 0.30000000000000004: sample 300, not 301.
    assert_eq!(
        Segment::new("s", 0.1 + 0.2, 0.7).sample_range(fs_hz),
        300..700
    );
    assert_eq!(
        Segment::new("s", 3600.1, 3600.3).sample_range(fs_hz),
        3_600_100..3_600_300
    );
    // Between samples: the next sample; within 1e-6 samples of one: that sample.
    assert_eq!(Segment::new("s", 0.0005, 0.0015).sample_range(fs_hz), 1..2);
    assert_eq!(Segment::new("s", 2e-6, 1e-10).sample_range(fs_hz), 1..1);
    assert_eq!(Segment::new("s", 1e-10, 0.001).sample_range(fs_hz), 0..1);
    // A rate that is not a round number.
    let fs = 1024.0 / 3.0;
    let r = Segment::new("s", 3.0, 6.0).sample_range(fs);
    assert_eq!(r, 1024..2048);
}

#[test]
fn peak_channel_streaming_rules() {
    let fs_hz = 100.0;
    let y = vec![1.0; 500];
    let strain: Vec<f64> = (0..500).map(|i| -(i as f64) / 1000.0).collect();
    let segs = vec![
        Segment::new("first", 0.0, 2.0),
        Segment::new("second", 2.0, 5.0),
    ];
    let mut m = SegmentMeters::new(segs.clone(), fs_hz, &["seat"])
        .unwrap()
        .with_peak_channel();
    m.push(0, &[&y[..300]]).unwrap();
    // The weighted samples passed "first", its peak values did not: not finished yet.
    assert!(m.drain_finished().is_empty());
    let e = m.push_peak(0, &strain[..301]).unwrap_err();
    assert_eq!(
        e,
        SegmentError::PeakAhead {
            end: 301,
            weighted: 300
        }
    );
    m.push_peak(0, &strain[..250]).unwrap();
    let first = m.drain_finished();
    assert_eq!(first.len(), 1);
    assert_eq!(first[0].peak_strain, Some(0.199));
    let e = m.push_peak(100, &strain[100..200]).unwrap_err();
    assert!(matches!(
        e,
        SegmentError::OutOfOrder {
            what: "peak",
            expected: 250,
            got: 100
        }
    ));
    assert!(!e.is_bad_input());
    m.push(300, &[&y[300..]]).unwrap();
    m.push_peak(250, &strain[250..]).unwrap();
    let second = m.finish();
    assert_eq!(second[0].peak_strain, Some(0.499));
    // Without a peak channel: refused, rows carry None.
    let mut m = SegmentMeters::new(segs, fs_hz, &["seat"]).unwrap();
    assert_eq!(m.push_peak(0, &strain), Err(SegmentError::NoPeakChannel));
    m.push(0, &[&y]).unwrap();
    assert!(m.finish().iter().all(|r| r.peak_strain.is_none()));
}

#[test]
fn bad_segments_and_misuse_are_refused() {
    let fs_hz = 100.0;
    for (seg, needle) in [
        (
            Segment::new("kerb", 3.0, 2.0),
            "end must not be before the start",
        ),
        (Segment::new("kerb", f64::NAN, 2.0), "finite"),
        (Segment::new("kerb", 1.0, f64::INFINITY), "finite"),
        (
            Segment::new("kerb", -0.5, 2.0),
            "before the record's first sample",
        ),
    ] {
        let e = SegmentMeters::new(vec![seg], fs_hz, &["seat"]).unwrap_err();
        assert!(e.is_bad_input());
        let msg = e.to_string();
        assert!(msg.contains("\"kerb\"") && msg.contains(needle), "{msg}");
    }
    for fs in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = SegmentMeters::new(vec![], fs, &["seat"]).unwrap_err();
        assert!(e.is_bad_input() && matches!(e, SegmentError::InvalidSampleRate(_)));
    }
    let e = SegmentMeters::new(vec![], fs_hz, &[]).unwrap_err();
    assert_eq!(e, SegmentError::NoLocations);
    let mut m =
        SegmentMeters::new(vec![Segment::new("a", 0.0, 1.0)], fs_hz, &["seat", "head"]).unwrap();
    let y = [0.0; 10];
    let e = m.push(0, &[&y]).unwrap_err();
    assert!(!e.is_bad_input() && matches!(e, SegmentError::LocationCount { .. }));
    let e = m.push(0, &[&y, &y[..9]]).unwrap_err();
    assert!(e.to_string().contains("head"), "{e}");
    let e = m.push(5, &[&y, &y]).unwrap_err();
    assert!(matches!(
        e,
        SegmentError::OutOfOrder {
            expected: 0,
            got: 5,
            ..
        }
    ));
    assert_eq!(m.sample_count(), 0);
    m.push(0, &[&y, &y]).unwrap();
    assert_eq!(m.sample_count(), 10);
}

#[test]
fn segments_and_rows_read_from_and_write_to_toml() {
    #[derive(Deserialize)]
    struct File {
        segments: Vec<Segment>,
    }
    let f: File = toml::from_str(
        r#"
        [[segments]]
        label = "gravel"
        start_s = 0.0
        end_s = 12.5
        tags = [["surface", "gravel"]]

        [[segments]]
        label = "rest"
        start_s = 12.5
        end_s = 20.0
        "#,
    )
    .unwrap();
    assert_eq!(
        f.segments,
        [
            Segment::new("gravel", 0.0, 12.5).with_tag("surface", "gravel"),
            Segment::new("rest", 12.5, 20.0)
        ]
    );
    let bad = toml::from_str::<File>(
        "[[segments]]\nlabel = \"a\"\nstart_s = 0.0\nend_s = 1.0\nstart = 2",
    );
    assert!(bad.is_err());
    let mut m = SegmentMeters::new(f.segments, 10.0, &["seat"])
        .unwrap()
        .with_peak_channel();
    let y: Vec<f64> = (0..150).map(|i| (i as f64).sin()).collect();
    m.push(0, &[&y]).unwrap();
    m.push_peak(0, &y).unwrap();
    for row in m.finish() {
        let text = toml::to_string(&row).unwrap();
        assert_eq!(toml::from_str::<SegmentRow>(&text).unwrap(), row, "{text}");
    }
}

/// Curb drops every 2 s on a noise floor (m/s²), for the shock channel.
fn shock_record(rng: &mut StdRng, n: usize, fs_hz: f64) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let t = i as f64 / fs_hz;
            let ph = t % 2.0 - 1.0;
            let pulse = if (0.0..0.06).contains(&ph) {
                40.0 * (std::f64::consts::PI * ph / 0.06).sin()
            } else {
                0.0
            };
            0.3 * rng.random_range(-1.0..1.0) + pulse
        })
        .collect()
}

/// Feeds `x` to a traced dose meter and the segment meters in `chunk`-sample blocks, the
/// trace lagging as it does in the pipeline; returns the rows and the meter.
fn shock_rows(
    segments: Vec<Segment>,
    fs_hz: f64,
    x: &[f64],
    chunk: usize,
) -> (Vec<SegmentRow>, crate::shock::SpinalDoseMeter) {
    let (y, _) = weigh("seat", Weighting::Wk, fs_hz, x);
    let mut dose = crate::shock::SpinalDoseMeter::new(fs_hz)
        .unwrap()
        .with_trace();
    let mut m = SegmentMeters::new(segments, fs_hz, &["seat"])
        .unwrap()
        .with_shock_channel("seat")
        .unwrap();
    let mut rows = Vec::new();
    let mut at = 0;
    for (c, yc) in x.chunks(chunk).zip(y.chunks(chunk)) {
        m.push(at, &[yc]).unwrap();
        dose.push(c);
        m.push_shock(&dose.take_trace()).unwrap();
        rows.extend(m.drain_finished());
        at += c.len() as u64;
    }
    m.push_shock(&dose.finish_trace()).unwrap();
    rows.extend(m.finish());
    (rows, dose)
}

/// ISO 2631-5 per segment: a whole-record segment has the record's `Dz` and `applies` to
/// the bit; segments tiling the record add up (`Σ Dz⁶ = Dz⁶` of the record, to rounding),
/// however the samples are chunked; a quiet segment has no peak above the noise and does
/// not apply; a segment ends only once the trace has passed its end.
#[test]
fn shock_channel_doses_add_up_and_match_the_record() {
    let fs = 1000.0;
    let mut rng = StdRng::seed_from_u64(5);
    let x = shock_record(&mut rng, 12_000, fs);
    let tiles = vec![
        Segment::new("a", 0.0, 1.003),
        Segment::new("b", 1.003, 1.04), // splits the first pulse
        Segment::new("c", 1.04, 6.5),
        Segment::new("d", 6.5, 12.0),
    ];
    let mut whole_row = None;
    for chunk in [1usize, 37, 1000, 12_000] {
        let mut segs = tiles.clone();
        segs.push(Segment::new("all", 0.0, 12.0));
        segs.push(Segment::new("quiet", 1.5, 2.9));
        let (rows, dose) = shock_rows(segs, fs, &x, chunk);
        let sp = |label: &str| {
            rows.iter()
                .find(|r| r.label == label)
                .and_then(|r| r.spinal)
                .unwrap()
        };
        let all = sp("all");
        assert_eq!(
            all.dz_m_s2.to_bits(),
            dose.dz_m_s2().to_bits(),
            "chunk {chunk}"
        );
        assert_eq!(all.applies, dose.applies());
        assert!(all.applies && all.dz_m_s2 > 40.0, "{all:?}");
        let sum6: f64 = ["a", "b", "c", "d"]
            .iter()
            .map(|l| sp(l).dz_m_s2.powi(6))
            .sum();
        assert!(rel(sum6, all.dz_m_s2.powi(6)) < 1e-12, "chunk {chunk}");
        let q = sp("quiet");
        assert!(!q.applies && q.dz_m_s2 < 5.0, "{q:?}");
        assert!(
            q.dzd_m_s2.is_nan() && q.sd_mpa.is_none(),
            "the caller fills Dzd"
        );
        // Rows do not depend on the chunking.
        match &whole_row {
            None => whole_row = Some(rows.clone()),
            // (Debug text: the unfilled `Dzd` is NaN.)
            Some(w) => assert_eq!(format!("{rows:?}"), format!("{w:?}"), "chunk {chunk}"),
        }
    }
}

#[test]
fn shock_channel_streaming_rules() {
    let fs = 1000.0;
    let seg = || vec![Segment::new("s", 0.0, 0.1)];
    let mut m = SegmentMeters::new(seg(), fs, &["seat", "head"]).unwrap();
    let t = ShockTrace {
        first: 0,
        peak_m_s2: vec![0.0; 10],
        seat_abs_m_s2: vec![0.0; 10],
    };
    assert_eq!(m.push_shock(&t), Err(SegmentError::NoShockChannel));
    assert!(matches!(
        SegmentMeters::new(seg(), fs, &["seat"])
            .unwrap()
            .with_shock_channel("pelvis"),
        Err(SegmentError::UnknownLocation { .. })
    ));
    let mut m = m.with_shock_channel("seat").unwrap();
    // Ahead of the weighted samples.
    assert_eq!(
        m.push_shock(&t),
        Err(SegmentError::PeakAhead {
            end: 10,
            weighted: 0
        })
    );
    let y = vec![1.0; 200];
    m.push(0, &[&y, &y]).unwrap();
    // The segment is past, but waits for its shock values.
    assert!(m.drain_finished().is_empty());
    let bad = ShockTrace {
        seat_abs_m_s2: vec![0.0; 9],
        ..t.clone()
    };
    assert_eq!(
        m.push_shock(&bad),
        Err(SegmentError::ShockLengths { peaks: 10, seat: 9 })
    );
    m.push_shock(&t).unwrap();
    assert_eq!(
        m.push_shock(&t),
        Err(SegmentError::OutOfOrder {
            what: "shock",
            expected: 10,
            got: 0
        })
    );
    let rest = ShockTrace {
        first: 10,
        peak_m_s2: vec![2.0; 100],
        seat_abs_m_s2: vec![10.0; 100],
    };
    m.push_shock(&rest).unwrap();
    let rows = m.drain_finished();
    assert_eq!(rows.len(), 2);
    // 90 peaks of 2 inside the segment (samples 10..100), the seat row only.
    let sp = rows[0].spinal.unwrap();
    assert!(rel(sp.dz_m_s2, DZ_FACTOR * (90.0 * 64.0f64).powf(1.0 / 6.0)) < 1e-15);
    assert!(sp.applies);
    assert_eq!(rows[1].spinal, None);
}

/// `end_at` ends an open segment where the caller decides, without cutting it, and it
/// finishes once its lagging shock values are in.
#[test]
fn end_at_finishes_when_the_trace_catches_up() {
    let fs = 100.0;
    let mut m = SegmentMeters::new(vec![Segment::new("d", 0.0, 1e12)], fs, &["seat"])
        .unwrap()
        .with_shock_channel("seat")
        .unwrap();
    let y = vec![1.0; 30];
    m.push(0, &[&y]).unwrap();
    m.end_at(30);
    // Samples after the end are nobody's.
    m.push(30, &[&y[..20]]).unwrap();
    assert!(m.drain_finished().is_empty(), "shock values still missing");
    let t = ShockTrace {
        first: 0,
        peak_m_s2: vec![0.0; 50],
        seat_abs_m_s2: vec![0.0; 50],
    };
    m.push_shock(&t).unwrap();
    let rows = m.drain_finished();
    assert_eq!(rows.len(), 1);
    assert_eq!((rows[0].sample_count, rows[0].end_s), (30, 0.3));
    assert!(!rows[0].cut_at_end);
}
