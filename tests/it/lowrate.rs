//! Field recordings below 250 Hz through the real binary: a 1 kHz seat-pad record, decimated
//! to 200 Hz and 100 Hz with an anti-alias filter, drives the model at the seat at all three
//! rates. The low-rate responses follow the 1 kHz one in the band each rate carries; their
//! exposure rows carry the lowered band limit (the 1 kHz run's table is as before, with no
//! such column); a 10 Hz record is refused with exit 2, naming the rate and the reason.

use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::Path;

use crate::common::*;

const FS_HI_HZ: f64 = 1000.0;
/// The record's length (s): every tone has a whole number of periods in it, so the record
/// mean (the offset the stage removes) is gravity at every rate.
const DURATION_S: f64 = 40.0;
/// Tones of the multi-sine (Hz, multiples of 1/40 Hz), 0.5–30 Hz.
const TONES_HZ: [f64; 15] = [
    0.5, 0.8, 1.25, 2.0, 3.15, 4.0, 5.0, 6.3, 8.0, 10.0, 12.5, 16.0, 20.0, 25.0, 30.0,
];
/// Half-length of the anti-alias FIR (taps 2·M + 1 at 1 kHz).
const FIR_HALF: usize = 400;
const G_M_S2: f64 = 9.80665;

/// The seat acceleration (m/s², gravity in) at `t_s`: 15 tones of 0.3 m/s² with phases
/// from a fixed generator.
fn seat_acc_m_s2(t_s: f64, phases: &[f64]) -> f64 {
    G_M_S2
        + TONES_HZ
            .iter()
            .zip(phases)
            .map(|(f, p)| 0.3 * (2.0 * PI * f * t_s + p).sin())
            .sum::<f64>()
}

fn phases() -> Vec<f64> {
    let mut lcg: u64 = 0x9E37_79B9_7F4A_7C15;
    TONES_HZ
        .iter()
        .map(|_| {
            lcg = lcg
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            2.0 * PI * ((lcg >> 11) as f64 / (1u64 << 53) as f64)
        })
        .collect()
}

/// Windowed-sinc low-pass (Blackman window, unit DC gain), `2·half + 1` taps, cutoff
/// `fc_hz` at `fs_hz`.
fn lowpass_fir(fc_hz: f64, fs_hz: f64, half: usize) -> Vec<f64> {
    let n = 2 * half + 1;
    let wc = 2.0 * fc_hz / fs_hz;
    let mut h: Vec<f64> = (0..n)
        .map(|i| {
            let k = i as f64 - half as f64;
            let sinc = if k == 0.0 {
                wc
            } else {
                (PI * wc * k).sin() / (PI * k)
            };
            let x = i as f64 / (n - 1) as f64;
            let blackman = 0.42 - 0.5 * (2.0 * PI * x).cos() + 0.08 * (4.0 * PI * x).cos();
            sinc * blackman
        })
        .collect();
    let sum: f64 = h.iter().sum();
    h.iter_mut().for_each(|v| *v /= sum);
    h
}

/// `x` filtered by the symmetric FIR `h` (zero phase: output `i` centred on input `i`),
/// at the indices `from..to` (which must leave `h.len() / 2` samples either side).
fn fir_centred(x: &[f64], h: &[f64], from: usize, to: usize) -> Vec<f64> {
    let half = h.len() / 2;
    (from..to)
        .map(|i| h.iter().enumerate().map(|(k, c)| c * x[i + k - half]).sum())
        .collect()
}

fn write_csv(path: &Path, t_s: &[f64], acc: &[f64]) {
    let mut s = String::from("t_s,seat_acc_m_s2\n");
    for (t, a) in t_s.iter().zip(acc) {
        writeln!(s, "{t:.6},{a:.12}").unwrap();
    }
    std::fs::write(path, s).unwrap();
}

/// Writes the 1 kHz record over `[0, DURATION_S)` and its decimations to 200 and 100 Hz:
/// the 1 kHz series (generated with `FIR_HALF` samples more either side) low-passed at
/// 0.4 × the new rate (80 and 40 Hz, below the new Nyquist frequency with the filter's
/// transition band) and every 5th / 10th sample kept.
fn write_records(dir: &Path) -> [std::path::PathBuf; 3] {
    let ph = phases();
    let n = (DURATION_S * FS_HI_HZ) as usize;
    let ext: Vec<f64> = (0..n + 2 * FIR_HALF)
        .map(|i| seat_acc_m_s2((i as f64 - FIR_HALF as f64) / FS_HI_HZ, &ph))
        .collect();
    let t_hi: Vec<f64> = (0..n).map(|i| i as f64 / FS_HI_HZ).collect();
    let hi = dir.join("rec_1000hz.csv");
    write_csv(&hi, &t_hi, &ext[FIR_HALF..FIR_HALF + n]);
    let mut out = vec![hi];
    for (fs, step) in [(200.0, 5usize), (100.0, 10usize)] {
        let h = lowpass_fir(0.4 * fs, FS_HI_HZ, FIR_HALF);
        let filtered = fir_centred(&ext, &h, FIR_HALF, FIR_HALF + n);
        let (t, a): (Vec<f64>, Vec<f64>) =
            (0..n).step_by(step).map(|i| (t_hi[i], filtered[i])).unzip();
        let p = dir.join(format!("rec_{fs}hz.csv"));
        write_csv(&p, &t, &a);
        out.push(p);
    }
    [out[0].clone(), out[1].clone(), out[2].clone()]
}

fn column(df: &polars::prelude::DataFrame, name: &str) -> Vec<f64> {
    df.column(name)
        .unwrap()
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect()
}

fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

/// The low-rate signal against the 1 kHz one at the low rate's sample times (every
/// `step`-th 1 kHz sample), both low-passed to `band_hz` by the same windowed-sinc FIR
/// designed at each rate, over the middle of the record (the first 5 s, where the model
/// settles from its initial state, and the FIR's edges left out): the r.m.s. of the
/// difference over the r.m.s. of the 1 kHz signal.
fn rel_rms_diff(lo: &[f64], hi: &[f64], fs_lo: f64, step: usize, band_hz: f64) -> f64 {
    let half_lo = 40usize;
    let half_hi = half_lo * step;
    let h_lo = lowpass_fir(band_hz, fs_lo, half_lo);
    let h_hi = lowpass_fir(band_hz, FS_HI_HZ, half_hi);
    let from_lo = (5.0 * fs_lo) as usize;
    let to_lo = lo.len() - half_lo;
    let a = fir_centred(lo, &h_lo, from_lo, to_lo);
    let hi_on_lo: Vec<f64> = (from_lo..to_lo)
        .map(|i| {
            let j = i * step;
            h_hi.iter()
                .enumerate()
                .map(|(k, c)| c * hi[j + k - half_hi])
                .sum()
        })
        .collect();
    let diff: Vec<f64> = a.iter().zip(&hi_on_lo).map(|(p, q)| p - q).collect();
    rms(&diff) / rms(&hi_on_lo)
}

fn band_limits(out: &Path) -> Option<Vec<f64>> {
    let e = read_table(out, "exposure", "lowrate", "c1", None);
    e.column("band_limit_hz")
        .ok()
        .map(|c| c.f64().unwrap().iter().map(|v| v.unwrap()).collect())
}

#[test]
fn low_rate_records_are_solved_and_their_exposure_is_marked_band_limited() {
    let dir = tmp();
    let [r1000, r200, r100] = write_records(dir.path());
    let outs: Vec<_> = ["o1000", "o200", "o100"]
        .iter()
        .map(|n| dir.path().join(n))
        .collect();
    let mut notes = Vec::new();
    for (rec, out) in [&r1000, &r200, &r100].into_iter().zip(&outs) {
        let o = simulate_stream(rec, out, "lowrate", "c1", &["--drive", "seat"]);
        notes.push(stderr(&o));
    }
    // The run summaries: a note for the low rates only.
    assert!(!notes[0].contains("note:"), "{}", notes[0]);
    for (text, band) in [(&notes[1], "0.4-80 Hz"), (&notes[2], "0.4-40 Hz")] {
        assert!(
            text.contains("note:")
                && text.contains(band)
                && text.contains("not an ISO 8041-conforming figure"),
            "{text}"
        );
    }

    // Exposure rows: band limit 80 and 40 Hz on every row; no such column at 1 kHz (the
    // table as a full-band run has always written it).
    assert_eq!(band_limits(&outs[0]), None);
    for (out, band) in [(&outs[1], 80.0), (&outs[2], 40.0)] {
        let b = band_limits(out).expect("band_limit_hz column");
        assert!(!b.is_empty() && b.iter().all(|&v| v == band), "{b:?}");
        for table in ["exposure", "response"] {
            let dir = out.join(format!("{table}/trial=lowrate/chair=c1"));
            let part = files_below(&dir)
                .into_iter()
                .find(|p| p.extension().is_some_and(|e| e == "parquet"));
            let bytes = std::fs::read(part.unwrap()).unwrap();
            let text = String::from_utf8_lossy(&bytes);
            assert!(
                text.contains("wheelvib.band_limit_hz")
                    && text.contains("not an ISO 8041-conforming figure"),
                "{table} metadata"
            );
        }
    }
    let hi_part = files_below(&outs[0].join("exposure"))
        .into_iter()
        .find(|p| p.extension().is_some_and(|e| e == "parquet"))
        .unwrap();
    let hi_text = String::from_utf8_lossy(&std::fs::read(hi_part).unwrap()).into_owned();
    assert!(!hi_text.contains("band_limit"));

    // Responses: the strain and the head acceleration of the low-rate runs against the
    // 1 kHz run at the same times.
    let resp: Vec<_> = outs
        .iter()
        .map(|o| read_table(o, "response", "lowrate", "c1", Some("t_s")))
        .collect();
    let n_hi = resp[0].height();
    assert_eq!(n_hi, (DURATION_S * FS_HI_HZ) as usize);
    // Tolerances on the relative r.m.s. difference (strain, head acceleration); measured
    // 0.0003 / 0.0012 at 200 Hz and 0.0012 / 0.0047 at 100 Hz: the low-rate runs differ
    // from the 1 kHz run through the linear interpolation of their input between samples,
    // which grows as (f / fs)².
    for (k, (fs, step, tol_strain, tol_head)) in
        [(200.0, 5usize, 0.001, 0.003), (100.0, 10usize, 0.003, 0.01)]
            .into_iter()
            .enumerate()
    {
        let r = &resp[k + 1];
        assert_eq!(r.height(), n_hi / step);
        let t_lo = column(r, "t_s");
        let t_hi = column(&resp[0], "t_s");
        assert!(t_lo.iter().enumerate().all(|(i, t)| *t == t_hi[i * step]));
        for (col, band_hz, tol) in [
            // The body's band (0.5–20 Hz), and the whole band the rate carries.
            ("abdomen_pelvis_strain", 20.0, tol_strain),
            ("head_acc_m_s2", 20.0, tol_head),
            ("abdomen_pelvis_strain", fs / 2.5, tol_strain),
            ("head_acc_m_s2", fs / 2.5, tol_head),
        ] {
            let e = rel_rms_diff(&column(r, col), &column(&resp[0], col), fs, step, band_hz);
            assert!(e < tol, "{fs} Hz {col} (to {band_hz} Hz): {e:.5} >= {tol}");
        }
    }

    // Exposure values: every location's a_w follows the 1 kHz one (the tones up to 30 Hz
    // lie inside both lowered bands; the lowered corner takes a little of the highest:
    // measured 0.08 % at 200 Hz, 0.7 % at 100 Hz).
    let aw = |out: &Path| {
        let e = read_table(out, "exposure", "lowrate", "c1", None);
        column(&e, "aw_m_s2")
    };
    let aw_hi = aw(&outs[0]);
    for (out, tol) in [(&outs[1], 0.003), (&outs[2], 0.015)] {
        for (a, b) in aw(out).iter().zip(&aw_hi) {
            assert!((a - b).abs() / b < tol, "a_w {a} vs {b} at 1 kHz");
        }
    }
}

#[test]
fn a_record_below_20_hz_is_refused_naming_rate_and_reason() {
    let dir = tmp();
    let ph = phases();
    let t: Vec<f64> = (0..400).map(|i| i as f64 / 10.0).collect();
    let a: Vec<f64> = t.iter().map(|&t| seat_acc_m_s2(t, &ph)).collect();
    let rec = dir.path().join("rec_10hz.csv");
    write_csv(&rec, &t, &a);
    let out = dir.path().join("out");
    let o = simulate(
        &[
            rec.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--trial",
            "lowrate",
            "--chair",
            "c1",
            "--drive",
            "seat",
        ],
        dir.path(),
    );
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("10.000000 Hz") && err.contains("20.000000 Hz"),
        "{err}"
    );
    assert!(err.contains("8 Hz") && err.contains("4-8 Hz"), "{err}");
    assert!(!err.contains("--resample-hz"), "{err}");
    assert!(!out.join("exposure").exists());
}

/// One results folder holding a full-band run (no `band_limit_hz` column) and a
/// band-limited one (with it): `wheelvib exposure` reads both.
#[test]
fn exposure_analytics_read_full_band_and_band_limited_runs_together() {
    let dir = tmp();
    let [r1000, _, r100] = write_records(dir.path());
    let out = dir.path().join("out");
    for (rec, trial) in [(&r1000, "2026-03-01_hi"), (&r100, "2026-03-02_lo")] {
        simulate_ok(
            &[
                rec.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--trial",
                trial,
                "--chair",
                "c1",
                "--drive",
                "seat",
            ],
            dir.path(),
        );
    }
    let o = run(&["exposure", out.to_str().unwrap(), "--json"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let text = v.to_string();
    assert!(
        text.contains("2026-03-01") && text.contains("2026-03-02"),
        "{text}"
    );
}
