use super::*;

fn male_example() -> Occupant {
    Occupant {
        sex: Sex::Male,
        age_start_years: 20.0,
        years: 20,
        days_per_year: 120.0,
    }
}

use crate::reference::test_rng::Lcg;

/// 60 s at `fs_hz` of curb drops: half-sine pulses of 30–60 m/s², 50–100 ms, every 2 s,
/// on a ±0.3 m/s² noise floor.
fn curb_drops(fs_hz: f64, seconds: f64) -> Vec<f64> {
    let n = (seconds * fs_hz) as usize;
    let mut rng = Lcg(12345);
    let mut x: Vec<f64> = (0..n).map(|_| 0.3 * rng.next()).collect();
    let mut k = 0usize;
    let mut t0_s = 1.0;
    while t0_s + 0.1 < seconds - 1.0 {
        let amp = 30.0 + 30.0 * ((k * 7) % 11) as f64 / 10.0;
        let dur_s = 0.05 + 0.05 * ((k * 3) % 5) as f64 / 4.0;
        let i0 = (t0_s * fs_hz) as usize;
        let len = (dur_s * fs_hz) as usize;
        for j in 0..=len {
            x[i0 + j] += amp * (PI * j as f64 / len as f64).sin();
        }
        k += 1;
        t0_s += 2.0;
    }
    x
}

#[test]
fn annex_c_worked_example() {
    // The example gives five spinal peaks of 40 m/s²; with td = tm, Dzd = Dz.
    let dz = dz_from_peaks_m_s2(&[40.0; 5]);
    assert!((dz - 55.97).abs() < 0.005, "Dz {dz}");
    let dzd = dzd_m_s2(dz, 10.0, 10.0).unwrap();
    assert_eq!(dzd, dz);
    let sd = sd_mpa(dzd, Sex::Male);
    assert!((sd - 1.62).abs() < 0.005, "Sd {sd}");
    let r = r_factor(sd, &male_example()).unwrap();
    assert!((r - 1.22).abs() < 0.005, "R {r}");
    // The 2004 strength line (slope 0.066) does not reproduce it, with or without c.
    let r_2004 = |c: f64| {
        (1..=20)
            .map(|i| (sd * 120f64.powf(1.0 / 6.0) / (6.75 - 0.066 * (20.0 + i as f64) - c)).powi(6))
            .sum::<f64>()
            .powf(1.0 / 6.0)
    };
    assert!((r_2004(0.25) - 1.22).abs() > 0.1 && (r_2004(0.0) - 1.22).abs() > 0.05);
    // Formula C.5 with Table C.1's male curve: P = 0.37.
    let p = InjuryCurve::table_c1(Sex::Male).probability(r);
    assert!((p - 0.37).abs() < 0.005, "P {p}");
}

/// Table C.1's curves give Table C.2's risk factors at 10 %, 50 % and 90 % probability
/// of injury, for both sexes, to the table's two decimals (a check independent of the
/// worked example, which is male only).
#[test]
fn table_c1_curves_reproduce_table_c2() {
    for (sex, r_at) in [
        (Sex::Male, [0.72, 1.42, 2.17]),
        (Sex::Female, [0.52, 0.87, 1.20]),
    ] {
        let c = InjuryCurve::table_c1(sex);
        for (p_want, r) in [0.10f64, 0.50, 0.90].into_iter().zip(r_at) {
            // The R the curve gives for p_want, against the printed one.
            let r_got = c.alpha * (-(1.0 - p_want).ln()).powf(1.0 / c.beta);
            assert!(
                (r_got - r).abs() <= 0.005 + 1e-12,
                "{sex:?}: R at P = {p_want}: {r_got} vs printed {r}"
            );
            assert!((c.probability(r_got) - p_want).abs() < 1e-12);
        }
    }
}

#[test]
fn dz_formula_scaling() {
    // Dz of one peak is 1.07 × the peak; Dzd scales as (td/tm)^(1/6).
    assert!((dz_from_peaks_m_s2(&[10.0]) - 10.7).abs() < 1e-12);
    let d = dzd_m_s2(10.0, 64.0, 1.0).unwrap();
    assert!((d - 20.0).abs() < 1e-12);
    assert!((sd_mpa(10.0, Sex::Female) - 0.25).abs() < 1e-15);
}

#[test]
fn weibull_curve_is_analytic() {
    let c = InjuryCurve::new(1.5, 3.0).unwrap();
    assert_eq!(c.probability(0.0), 0.0);
    assert!((c.probability(1.5) - (1.0 - (-1.0f64).exp())).abs() < 1e-15);
    let r = 1.22f64;
    assert!((c.probability(r) - (1.0 - (-(r / 1.5).powi(3)).exp())).abs() < 1e-15);
}

#[test]
fn analog_normalisation_matches_the_standard() {
    assert!((spine_magnitude_analog(0.0) - 1.0).abs() < 1e-15);
    let h2 = spine_magnitude_analog(2.0);
    let h5 = spine_magnitude_analog(5.0);
    assert!((h2 - 1.06).abs() < 0.005, "|H(2)| {h2}");
    assert!((h5 - 1.54).abs() < 0.005, "|H(5)| {h5}");
    let (re, im) = spine_response_analog(5.0);
    assert!(((re * re + im * im).sqrt() - h5).abs() < 1e-14);
}

fn digital_mag(m: &SpinalDoseMeter, f_hz: f64) -> f64 {
    let (re, im) = m.spine_response_digital(f_hz);
    (re * re + im * im).sqrt()
}

#[test]
fn digital_matches_the_standard_at_1khz() {
    let m = SpinalDoseMeter::new(1000.0).unwrap();
    for (f, want) in [(2.0, 1.06), (5.0, 1.54)] {
        let d = digital_mag(&m, f);
        assert!(
            (d / spine_magnitude_analog(f) - 1.0).abs() < 1e-3,
            "{f} Hz: {d}"
        );
        assert!((d / want - 1.0).abs() < 0.01, "{f} Hz: {d}");
    }
    assert!((digital_mag(&m, 0.0) - 1.0).abs() < 1e-12);
}

/// Worst errors over a log grid 0.5–`f_hi_hz`: (relative magnitude, |Δ|H|| / peak,
/// |ΔH| / peak).
fn errors(fs_hz: f64, f_hi_hz: f64) -> (f64, f64, f64) {
    let m = SpinalDoseMeter::new(fs_hz).unwrap();
    let peak = 1.6;
    let n = 2000;
    let (mut rel, mut abs, mut cx) = (0f64, 0f64, 0f64);
    for i in 0..=n {
        let f = 0.5 * (f_hi_hz / 0.5f64).powf(i as f64 / n as f64);
        let a = spine_analog_cx(f);
        let (re, im) = m.spine_response_digital(f);
        let d = Cx::new(re, im);
        rel = rel.max((d.norm() / a.norm() - 1.0).abs());
        abs = abs.max((d.norm() - a.norm()).abs() / peak);
        cx = cx.max((d - a).norm() / peak);
    }
    (rel, abs, cx)
}

#[test]
fn digital_accuracy_against_analog() {
    // 1 kHz: as documented in the module.
    let (rel50, _, _) = errors(1000.0, 50.0);
    assert!(rel50 < 0.0035, "rel to 50 Hz {rel50}");
    let (_, abs80, cx80) = errors(1000.0, 80.0);
    assert!(abs80 < 0.001, "abs to 80 Hz {abs80}");
    assert!(cx80 < 0.01, "complex to 80 Hz {cx80}");
    // 5 kHz: error falls as fs⁻².
    let (rel40, _, _) = errors(5000.0, 40.0);
    assert!(rel40 < 2e-4, "5 kHz rel to 40 Hz {rel40}");
    let (rel80, _, _) = errors(5000.0, 80.0);
    assert!(rel80 < 0.005, "5 kHz rel to 80 Hz {rel80}");
    // 200 Hz: 1 % holds to 15 Hz.
    let (rel15, _, _) = errors(200.0, 15.0);
    assert!(rel15 < 0.01, "200 Hz rel to 15 Hz {rel15}");
    // 100 kHz: the filter stays accurate at the top rate.
    let (rel_top, _, _) = errors(100_000.0, 80.0);
    assert!(rel_top < 1e-4, "100 kHz rel {rel_top}");
}

#[test]
fn steady_sine_through_the_meter() {
    // Amplitude-1 sine at 5 Hz: every steady peak of Az is |H(5 Hz)| (conditioning ≈ 1).
    let fs = 1000.0;
    let mut m = SpinalDoseMeter::new(fs).unwrap();
    let x: Vec<f64> = (0..20_000)
        .map(|i| (TAU * 5.0 * i as f64 / fs).sin())
        .collect();
    m.push(&x[..10_000]);
    let mut settled = m.clone();
    settled.tally.sum6_m6_s12 = 0.0;
    settled.tally.max_peak_m_s2 = 0.0;
    settled.tally.peak_count = 0;
    settled.push(&x[10_000..]);
    let want = spine_magnitude_analog(5.0);
    assert!((settled.max_peak_m_s2() / want - 1.0).abs() < 0.01);
    let count = settled.peak_count();
    assert!((49..=50).contains(&count), "{count}");
    let dz_want = 1.07 * want * (count as f64).powf(1.0 / 6.0);
    assert!((settled.dz_m_s2() / dz_want - 1.0).abs() < 0.01);
    assert!(!m.applies());
}

#[test]
fn chunking_is_bit_identical() {
    let fs = 1000.0;
    let x = curb_drops(fs, 20.0);
    let mut whole = SpinalDoseMeter::new(fs).unwrap();
    whole.push(&x);
    for chunk in [1usize, 7, 333, 1000, 4096] {
        let mut m = SpinalDoseMeter::new(fs).unwrap();
        for c in x.chunks(chunk) {
            m.push(c);
        }
        assert_eq!(
            m.dz_m_s2().to_bits(),
            whole.dz_m_s2().to_bits(),
            "chunk {chunk}"
        );
        assert_eq!(m.peak_count(), whole.peak_count());
        assert_eq!(m.max_peak_m_s2().to_bits(), whole.max_peak_m_s2().to_bits());
        assert_eq!(m, whole);
    }
    // Irregular chunks.
    let mut m = SpinalDoseMeter::new(fs).unwrap();
    let mut rng = Lcg(7);
    let mut i = 0;
    while i < x.len() {
        let len = (((rng.next() + 1.0) * 500.0) as usize).clamp(0, x.len() - i);
        m.push(&x[i..i + len]);
        i += len;
    }
    assert_eq!(m.dz_m_s2().to_bits(), whole.dz_m_s2().to_bits());
}

#[test]
fn batch_peaks_match_streaming_peaks() {
    let az = [0.0, 1.0, 3.0, 2.0, -1.0, -2.0, 0.5, 0.0, 4.0, 5.0];
    // Half-cycles: [1, 3, 2] closes at -1; [0.5] closes at 0.0; [4, 5] stays open.
    assert_eq!(positive_half_cycle_peaks(&az), vec![3.0, 0.5]);
}

use crate::reference::apply_response;

#[test]
fn streaming_matches_fft_of_formula_1() {
    let fs = 1000.0;
    let x = curb_drops(fs, 60.0);
    let mut m = SpinalDoseMeter::new(fs).unwrap();
    m.push(&x);
    assert!(m.applies());
    assert!(m.max_seat_abs_m_s2() > 30.0);

    // Batch: the same conditioning, then H(jω) of Formula 1 applied to the spectrum.
    let mut cond = Conditioner::new(fs);
    let seat: Vec<f64> = x.iter().map(|&v| cond.step(v)).collect();
    let n = 1 << 16; // 65.5 s: 5.5 s of zeros after the record against wrap-around
    let az = apply_response(&seat, fs, n, spine_analog_cx);
    let peaks = positive_half_cycle_peaks(&az);
    let dz_batch = dz_from_peaks_m_s2(&peaks);
    let max_batch = peaks.iter().copied().fold(0.0, f64::max);
    let rel = m.dz_m_s2() / dz_batch - 1.0;
    assert!(
        rel.abs() < 0.01,
        "streaming {} batch {dz_batch}",
        m.dz_m_s2()
    );
    // Reached: 5.5e-5; kept as a regression bound.
    assert!(rel.abs() < 1e-3, "{rel}");
    assert!((m.max_peak_m_s2() / max_batch - 1.0).abs() < 0.01);
    assert!(dz_batch > 60.0, "{dz_batch}");
    eprintln!(
        "Dz streaming {} batch {} (rel {rel:.2e}), peaks {} / {}",
        m.dz_m_s2(),
        dz_batch,
        m.peak_count(),
        peaks.len()
    );
}

#[test]
fn report_combines_the_formulas() {
    let fs = 1000.0;
    let x = curb_drops(fs, 60.0);
    let mut m = SpinalDoseMeter::new(fs).unwrap();
    m.push(&x);
    let occ = male_example();
    let curve = InjuryCurve::new(1.5, 3.0).unwrap();
    let d = m.report(&occ, 4.0 * 3600.0, Some(&curve)).unwrap();
    assert_eq!(d.dz_m_s2, m.dz_m_s2());
    let dzd = m.dz_m_s2() * (4.0 * 3600.0 / 60.0f64).powf(1.0 / 6.0);
    assert!((d.dzd_m_s2 / dzd - 1.0).abs() < 1e-14);
    assert!((d.sd_mpa - 0.029 * dzd).abs() < 1e-12);
    assert_eq!(d.r_factor, r_factor(d.sd_mpa, &occ).unwrap());
    assert_eq!(d.p_injury, Some(curve.probability(d.r_factor)));
    assert!(d.applies);
    assert_eq!(m.report(&occ, 3600.0, None).unwrap().p_injury, None);
}

fn shock_err(e: ExposureError) -> (&'static str, f64) {
    match e {
        ExposureError::InvalidShockSetting { field, value, .. } => (field, value),
        other => panic!("unexpected {other:?}"),
    }
}

#[test]
fn bad_settings_name_field_and_value() {
    for fs in [150.0, 199.9, 200_001.0] {
        let e = SpinalDoseMeter::new(fs).unwrap_err();
        assert!(matches!(e, ExposureError::ShockSampleRate { fs_hz, .. } if fs_hz == fs));
        assert!(e.to_string().contains(&fs.to_string()), "{e}");
    }
    assert!(matches!(
        SpinalDoseMeter::new(f64::NAN),
        Err(ExposureError::InvalidSampleRate(_))
    ));
    assert!(SpinalDoseMeter::new(200.0).is_ok() && SpinalDoseMeter::new(100_000.0).is_ok());

    let ok = male_example();
    let cases = [
        (
            Occupant {
                age_start_years: -1.0,
                ..ok
            },
            "age_start_years",
            -1.0,
        ),
        (Occupant { years: 0, ..ok }, "years", 0.0),
        (
            Occupant {
                days_per_year: 0.0,
                ..ok
            },
            "days_per_year",
            0.0,
        ),
        (
            Occupant {
                days_per_year: 400.0,
                ..ok
            },
            "days_per_year",
            400.0,
        ),
        (
            Occupant {
                age_start_years: 100.0,
                years: 30,
                ..ok
            },
            "age_start_years + years",
            130.0,
        ),
    ];
    for (occ, field, value) in cases {
        let e = occ.validate().unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains(field) && msg.contains(&value.to_string()),
            "{msg}"
        );
        assert_eq!(shock_err(e), (field, value));
        assert_eq!(shock_err(r_factor(1.0, &occ).unwrap_err()), (field, value));
    }

    let m = SpinalDoseMeter::new(1000.0).unwrap();
    // No samples pushed: tm = 0.
    assert_eq!(
        shock_err(m.report(&ok, 3600.0, None).unwrap_err()),
        ("measured_s", 0.0)
    );
    let mut m = m;
    m.push(&[0.0; 10]);
    assert_eq!(
        shock_err(m.report(&ok, -5.0, None).unwrap_err()),
        ("daily_exposure_s", -5.0)
    );
    assert_eq!(
        shock_err(InjuryCurve::new(0.0, 1.0).unwrap_err()),
        ("alpha", 0.0)
    );
    assert_eq!(
        shock_err(InjuryCurve::new(1.0, -2.0).unwrap_err()),
        ("beta", -2.0)
    );
}

/// The skewed cascade gives, for every sample, the bits the nine sections give one after
/// the other (with its lags of 2 and 8 steps), whatever the blocks; and a meter asked in
/// the middle of a stream (settling the samples still inside the cascade) is unchanged by
/// being asked.
#[test]
fn the_skewed_cascade_equals_the_sections_in_turn() {
    let fs = 1000.0;
    let x = curb_drops(fs, 10.0);
    let cond = Conditioner::new(fs);
    let spine = SpineFilter::new(fs);
    let (mut c, mut sp) = (cond.clone(), spine.clone());
    let mut want_seat = Vec::new();
    let mut want_az = Vec::new();
    for &v in &x {
        let seat = c.sections.iter_mut().fold(v, |v, b| b.step(v));
        want_seat.push(seat);
        want_az.push(sp.sections.iter_mut().fold(seat, |v, b| b.step(v)));
    }
    let padded: Vec<f64> = x.iter().copied().chain([0.0; Cascade::LAG]).collect();
    let bits = |a: &[f64]| a.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    let n = x.len();
    // The build this processor runs (AVX2 where it has it), then the portable loop.
    let mut ends = Vec::new();
    for portable in [false, true] {
        let mut cascade = Cascade::new(&cond, &spine);
        let (mut seat, mut az) = (vec![0.0; padded.len()], vec![0.0; padded.len()]);
        let mut at = 0;
        for block in [1, 7, 300, 2, padded.len() - 310] {
            let r = at..at + block;
            let (x, s, a) = (&padded[r.clone()], &mut seat[r.clone()], &mut az[r]);
            if portable {
                cascade.run_portable(x, s, a);
            } else {
                cascade.run(x, s, a);
            }
            at += block;
        }
        assert_eq!(at, padded.len());
        assert!(seat[..Cascade::SEAT_LAG].iter().all(|&v| v == 0.0));
        assert!(az[..Cascade::LAG].iter().all(|&v| v == 0.0));
        assert_eq!(
            bits(&seat[Cascade::SEAT_LAG..Cascade::SEAT_LAG + n]),
            bits(&want_seat)
        );
        assert_eq!(bits(&az[Cascade::LAG..Cascade::LAG + n]), bits(&want_az));
        ends.push(cascade);
    }
    // The state after the stream, every lane of it, is equal in both builds.
    assert_eq!(ends[0], ends[1]);

    let mut m = SpinalDoseMeter::new(fs).unwrap();
    m.push(&x[..4321]);
    let asked = m.clone();
    let _ = (m.dz_m_s2(), m.peak_count(), m.applies());
    assert_eq!(m, asked);
    m.push(&x[4321..]);
    let mut whole = SpinalDoseMeter::new(fs).unwrap();
    whole.push(&x);
    assert_eq!(m, whole);
    // The plain cascade's peaks, closed half-cycles only, as the meter counts them.
    let peaks = positive_half_cycle_peaks(&want_az);
    assert!(peaks.len() > 5);
    assert_eq!(m.peak_count(), peaks.len() as u64);
    assert_eq!(m.dz_m_s2().to_bits(), dz_from_peaks_m_s2(&peaks).to_bits());
}

/// The block maximum of the conditioned seat acceleration equals the one taken value by
/// value, bit for bit, for every length around the eight lanes, wherever the largest value
/// lies, with signed zeros and a starting maximum above the block's.
#[test]
fn the_seat_maximum_of_a_block_equals_one_value_at_a_time() {
    let values: Vec<f64> = (0..40)
        .map(|i| match i % 7 {
            0 => -0.0,
            1 => 0.0,
            _ => ((i * 37 % 11) as f64 - 5.0) * 1.25e-3 * (i as f64),
        })
        .collect();
    for start in [0.0, 0.02, 1.0e3] {
        for len in 0..values.len() {
            for peak_at in [None, Some(0), Some(len / 2), Some(len.saturating_sub(1))] {
                let mut vs = values[..len].to_vec();
                if let Some(k) = peak_at.filter(|&k| k < len) {
                    vs[k] = -7.5;
                }
                let mut one = Tally {
                    max_seat_abs_m_s2: start,
                    ..Tally::default()
                };
                let mut block = one;
                for &v in &vs {
                    one.seat(v);
                }
                block.seat_block(&vs);
                assert_eq!(
                    block.max_seat_abs_m_s2.to_bits(),
                    one.max_seat_abs_m_s2.to_bits(),
                    "start {start}, length {len}, peak at {peak_at:?}"
                );
            }
        }
    }
}

/// The Dz level inverts Formulas 3 and 4: a record with that Dz reaches the target Sd a day.
#[test]
fn dz_level_reaches_the_target_daily_dose() {
    for (sex, td, tm) in [(Sex::Male, 3600.0, 60.0), (Sex::Female, 28_800.0, 1234.5)] {
        for sd in SD_GUIDANCE_MPA {
            let dz = dz_for_daily_sd_m_s2(sd, sex.mz_mpa_per_m_s2(), td, tm);
            let back = sd_mpa(dzd_m_s2(dz, td, tm).unwrap(), sex);
            assert!((back / sd - 1.0).abs() < 1e-14, "{sex:?} {sd}: {back}");
        }
    }
    // Male, 1 h a day, 1 min measured: 0.5 / (0.029 * 60^(1/6)) = 8.714 m/s².
    let dz = dz_for_daily_sd_m_s2(0.5, 0.029, 3600.0, 60.0);
    assert!((dz - 0.5 / (0.029 * 60f64.powf(1.0 / 6.0))).abs() < 1e-12);
    assert!((dz - 8.714).abs() < 0.001, "{dz}");
    assert!(dz_for_daily_sd_m_s2(0.5, 0.029, 3600.0, 0.0).is_nan());
    assert!(dz_for_daily_sd_m_s2(0.5, 0.0, 3600.0, 10.0).is_nan());
}

/// The trace, in any chunking, covers every sample once and carries the meter's dose: its
/// peaks' `Σ p⁶` in sample order is the meter's sum to the bit, their count the meter's,
/// and its seat values decide `applies` as the meter does. A peak sits where the conditioned
/// `Az` half-cycle has its maximum (an independent batch check on `Az` itself: a pulse at
/// second 1 puts its largest peak within the pulse, 8 filter samples late at most).
#[test]
fn the_trace_carries_the_dose_sample_by_sample() {
    let fs = 1000.0;
    let x = curb_drops(fs, 20.0);
    let mut whole = SpinalDoseMeter::new(fs).unwrap();
    whole.push(&x);
    for chunk in [1usize, 7, 333, 1000, 4096] {
        let mut m = SpinalDoseMeter::new(fs).unwrap().with_trace();
        let mut traces = Vec::new();
        for c in x.chunks(chunk) {
            m.push(c);
            traces.push(m.take_trace());
        }
        traces.push(m.finish_trace());
        let mut next = 0u64;
        let (mut peaks, mut seat): (Vec<f64>, Vec<f64>) = (Vec::new(), Vec::new());
        for t in &traces {
            assert_eq!(t.first, next, "chunk {chunk}: traces follow each other");
            assert_eq!(t.peak_m_s2.len(), t.seat_abs_m_s2.len());
            next += t.peak_m_s2.len() as u64;
            peaks.extend(&t.peak_m_s2);
            seat.extend(&t.seat_abs_m_s2);
        }
        assert_eq!(next, x.len() as u64, "chunk {chunk}: the whole record");
        let sum6: f64 = peaks
            .iter()
            .filter(|p| **p > 0.0)
            .fold(0.0, |s, p| s + p.powi(6));
        assert_eq!(
            (DZ_FACTOR * sum6.powf(1.0 / 6.0)).to_bits(),
            whole.dz_m_s2().to_bits(),
            "chunk {chunk}"
        );
        let count = peaks.iter().filter(|p| **p > 0.0).count() as u64;
        assert_eq!(count, whole.peak_count(), "chunk {chunk}");
        let seat_max = seat.iter().fold(0.0f64, |m, v| m.max(*v));
        assert_eq!(seat_max.to_bits(), whole.max_seat_abs_m_s2().to_bits());
        assert_eq!(
            m.dz_m_s2().to_bits(),
            whole.dz_m_s2().to_bits(),
            "dose unchanged"
        );
        // The first pulse (1.0 s to 1.05–1.1 s): its largest peak lies inside it.
        let (at, _) = peaks[..1300]
            .iter()
            .enumerate()
            .fold(
                (0, 0.0),
                |(ai, am), (i, p)| if *p > am { (i, *p) } else { (ai, am) },
            );
        assert!(
            (1000..1110).contains(&at),
            "largest early peak at sample {at}"
        );
    }
    // Without a trace, nothing is traced.
    let mut m = SpinalDoseMeter::new(fs).unwrap();
    m.push(&x[..100]);
    assert_eq!(m.take_trace(), ShockTrace::default());
}
