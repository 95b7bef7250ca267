//! The weightings against values published in ISO 8041-1 (not our formula), and the digital
//! filters against the analog formula at every rate, in the frequency domain
//! (`digital_response`) and on steady sines through `process`.

use super::design::{least_squares_2, numerator_from_u, poly_mag2_u};
use super::*;

/// ISO 8041-1:2017 Annex B, Tables B.1 (Wb), B.2 (Wc), B.3 (Wd), B.4 (We), B.5 (Wf) and
/// B.8 (Wk): the design-goal weighting factor at the exact one-third-octave centre
/// `10^(n/10)` Hz, to four significant figures, as `(n, factor)`.
///
/// Source: the transcription of those tables in the public repository
/// `github.com/jmrplens/phonometry`, file `tests/reference_data/vibration.py`
/// (`ISO8041_1_ANNEX_B_FACTORS`, commit 2bcd6ea6accf88bc5a0addaf5c68f44d4f44e60a), which its
/// author cross-checked against the tables' own dB column. Nothing here is computed from this
/// crate's formula.
const ANNEX_B: [(Weighting, &[(i32, f64)]); 6] = [
    (
        Weighting::Wb,
        &[
            (-10, 0.02494),
            (-9, 0.03941),
            (-8, 0.06198),
            (-7, 0.09645),
            (-6, 0.1464),
            (-5, 0.2113),
            (-4, 0.28),
            (-3, 0.3347),
            (-2, 0.3666),
            (-1, 0.3808),
            (0, 0.3853),
            (1, 0.3864),
            (2, 0.3916),
            (3, 0.4168),
            (4, 0.496),
            (5, 0.6653),
            (6, 0.885),
            (7, 1.026),
            (8, 1.054),
            (9, 1.026),
            (10, 0.9745),
            (11, 0.9042),
            (12, 0.8144),
            (13, 0.7088),
            (14, 0.5973),
            (15, 0.4906),
            (16, 0.395),
            (17, 0.3118),
            (18, 0.2389),
            (19, 0.1734),
            (20, 0.1154),
            (21, 0.06929),
            (22, 0.03818),
            (23, 0.01999),
            (24, 0.0102),
            (25, 0.005154),
            (26, 0.002591),
        ],
    ),
    (
        Weighting::Wc,
        &[
            (-10, 0.06238),
            (-9, 0.09858),
            (-8, 0.1551),
            (-7, 0.2415),
            (-6, 0.3669),
            (-5, 0.5302),
            (-4, 0.7042),
            (-3, 0.8442),
            (-2, 0.9292),
            (-1, 0.9716),
            (0, 0.991),
            (1, 1.0),
            (2, 1.006),
            (3, 1.012),
            (4, 1.017),
            (5, 1.023),
            (6, 1.024),
            (7, 1.013),
            (8, 0.9739),
            (9, 0.8941),
            (10, 0.7762),
            (11, 0.6425),
            (12, 0.5166),
            (13, 0.4098),
            (14, 0.3236),
            (15, 0.2549),
            (16, 0.2002),
            (17, 0.1557),
            (18, 0.1182),
            (19, 0.08538),
            (20, 0.05665),
            (21, 0.03394),
            (22, 0.01868),
            (23, 0.009772),
            (24, 0.004987),
            (25, 0.002518),
            (26, 0.001266),
        ],
    ),
    (
        Weighting::Wd,
        &[
            (-10, 0.06242),
            (-9, 0.09867),
            (-8, 0.1553),
            (-7, 0.242),
            (-6, 0.3682),
            (-5, 0.533),
            (-4, 0.7097),
            (-3, 0.854),
            (-2, 0.9443),
            (-1, 0.9914),
            (0, 1.011),
            (1, 1.007),
            (2, 0.9707),
            (3, 0.8913),
            (4, 0.7733),
            (5, 0.6398),
            (6, 0.5143),
            (7, 0.4081),
            (8, 0.3226),
            (9, 0.255),
            (10, 0.2017),
            (11, 0.1597),
            (12, 0.1266),
            (13, 0.1004),
            (14, 0.07958),
            (15, 0.06299),
            (16, 0.04965),
            (17, 0.03872),
            (18, 0.02946),
            (19, 0.0213),
            (20, 0.01414),
            (21, 0.008478),
            (22, 0.004668),
            (23, 0.002442),
            (24, 0.001246),
            (25, 0.0006293),
            (26, 0.0003164),
        ],
    ),
    (
        Weighting::We,
        &[
            (-10, 0.06252),
            (-9, 0.09893),
            (-8, 0.156),
            (-7, 0.2435),
            (-6, 0.3715),
            (-5, 0.5394),
            (-4, 0.7198),
            (-3, 0.8635),
            (-2, 0.9389),
            (-1, 0.9423),
            (0, 0.8798),
            (1, 0.7683),
            (2, 0.6372),
            (3, 0.5127),
            (4, 0.407),
            (5, 0.3218),
            (6, 0.2543),
            (7, 0.2012),
            (8, 0.1594),
            (9, 0.1263),
            (10, 0.1002),
            (11, 0.07954),
            (12, 0.06314),
            (13, 0.05011),
            (14, 0.03975),
            (15, 0.03147),
            (16, 0.02481),
            (17, 0.01935),
            (18, 0.01473),
            (19, 0.01065),
            (20, 0.007071),
            (21, 0.004239),
            (22, 0.002334),
            (23, 0.001221),
            (24, 0.0006232),
            (25, 0.0003147),
            (26, 0.0001582),
        ],
    ),
    (
        Weighting::Wf,
        &[
            (-17, 0.02407),
            (-16, 0.03803),
            (-15, 0.06021),
            (-14, 0.09619),
            (-13, 0.1575),
            (-12, 0.2675),
            (-11, 0.4537),
            (-10, 0.6951),
            (-9, 0.9),
            (-8, 1.004),
            (-7, 0.9928),
            (-6, 0.8501),
            (-5, 0.6149),
            (-4, 0.3884),
            (-3, 0.2225),
            (-2, 0.1157),
            (-1, 0.05434),
            (0, 0.02352),
            (1, 0.009705),
            (2, 0.003916),
            (3, 0.001566),
        ],
    ),
    (
        Weighting::Wk,
        &[
            (-10, 0.03121),
            (-9, 0.04931),
            (-8, 0.07756),
            (-7, 0.1207),
            (-6, 0.1832),
            (-5, 0.2644),
            (-4, 0.3504),
            (-3, 0.4188),
            (-2, 0.4588),
            (-1, 0.4767),
            (0, 0.4825),
            (1, 0.4846),
            (2, 0.4935),
            (3, 0.5308),
            (4, 0.6335),
            (5, 0.8071),
            (6, 0.9648),
            (7, 1.039),
            (8, 1.054),
            (9, 1.037),
            (10, 0.9884),
            (11, 0.8989),
            (12, 0.7743),
            (13, 0.6373),
            (14, 0.5103),
            (15, 0.4031),
            (16, 0.316),
            (17, 0.2451),
            (18, 0.1857),
            (19, 0.1339),
            (20, 0.08873),
            (21, 0.05311),
            (22, 0.02922),
            (23, 0.01528),
            (24, 0.007795),
            (25, 0.003935),
            (26, 0.001978),
        ],
    ),
];

/// ISO 8041-1:2017 Table 1: the weighting factor at the reference frequency 100 rad/s
/// (15.915 Hz) of the whole-body weightings. Sources: Wc and Wd as transcribed in the file
/// cited for [`ANNEX_B`] (`ISO8041_1_WC_REF_FACTOR`, `ISO8041_1_WD_REF_FACTOR`); Wb, Wc, Wd
/// and We as printed by ZETLAB, <https://zetlab.com/en/shop/virtual-devices/frequency-weighting-functions>.
const TABLE_1_AT_100_RAD_S: [(Weighting, f64); 4] = [
    (Weighting::Wb, 0.8126),
    (Weighting::Wc, 0.5145),
    (Weighting::Wd, 0.1261),
    (Weighting::We, 0.06287),
];

/// ISO 8041-1:2017 Tables 4 and 5 (same source as [`ANNEX_B`]): the tolerance of a
/// weighting's magnitude, `(upper, lower)` as fractions, at `f_hz`. Transition frequencies
/// `ft1..ft4` are 10^-0.6, 10^-0.2, 10^1.8, 10^2.2 Hz for the whole-body weightings and
/// 10^-1.3, 10^-0.9, 10^-0.4, 1 Hz for Wf.
fn iso_8041_tolerance(w: Weighting, f_hz: f64) -> (f64, f64) {
    let t: [f64; 4] = if w == Weighting::Wf {
        [-1.3, -0.9, -0.4, 0.0]
    } else {
        [-0.6, -0.2, 1.8, 2.2]
    };
    let lg = f_hz.log10();
    if lg <= t[0] || lg >= t[3] {
        (0.26, 1.0)
    } else if lg < t[1] || lg > t[2] {
        (0.26, 0.21)
    } else {
        (0.12, 0.11)
    }
}

/// Half a unit in the fourth significant figure of `v` (the print rounding of Annex B).
fn half_unit_4_sig(v: f64) -> f64 {
    0.5 * 10f64.powi(v.abs().log10().floor() as i32 - 3)
}

fn db(ratio: f64) -> f64 {
    20.0 * ratio.log10()
}

/// Sampling rates every weighting is swept at: the grid plus odd rates in between
/// and the crate's upper limit.
const RATES_HZ: [f64; 14] = [
    250.0, 317.3, 500.0, 1000.0, 2000.0, 2345.6, 5000.0, 10000.0, 20000.0, 44100.0, 48000.0,
    100_000.0, 250_000.0, MAX_FS_HZ,
];

/// The rates a weighting is tested at: its minimum, then every rate of [`RATES_HZ`] above it.
fn rates_for(w: Weighting) -> Vec<f64> {
    std::iter::once(w.min_fs_hz())
        .chain(RATES_HZ.into_iter().filter(|&fs| fs > w.min_fs_hz()))
        .collect()
}

fn log_grid(f_lo: f64, f_hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| f_lo * (f_hi / f_lo).powf(i as f64 / (n - 1) as f64))
        .collect()
}

/// Worst `|dB error|` of the digital against the analog response where the weighting is
/// above −40 dB and `f < fs/4`, and where it is.
fn worst_db_error(filter: &WeightingFilter) -> (f64, f64) {
    let w = filter.weighting();
    let (lo, hi) = w.range_above_hz(0.01);
    // Just below fs/4: the requirement is for f < fs/4.
    let hi = hi.min(0.249_999 * filter.fs_hz());
    log_grid(lo, hi, 600)
        .into_iter()
        .map(|f| {
            let e = db(filter.digital_response(f) / w.analog_magnitude(f));
            (
                if e.is_finite() {
                    e.abs()
                } else {
                    f64::INFINITY
                },
                f,
            )
        })
        .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a })
}

#[test]
fn analog_formula_matches_iso_8041_annex_b_for_every_weighting() {
    for (w, table) in ANNEX_B {
        for &(n, factor) in table {
            let f = 10f64.powf(f64::from(n) / 10.0);
            let a = w.analog_magnitude(f);
            let tol = 1.02 * half_unit_4_sig(factor);
            assert!(
                (a - factor).abs() <= tol,
                "{w} band {n} ({f:.4} Hz): formula {a:.6} vs ISO 8041-1 Annex B {factor}"
            );
        }
    }
    for (w, factor) in TABLE_1_AT_100_RAD_S {
        let a = w.analog_magnitude(100.0 / TAU);
        assert!(
            (a - factor).abs() <= 1.02 * half_unit_4_sig(factor),
            "{w} at 100 rad/s: {a:.6} vs ISO 8041-1 Table 1 {factor}"
        );
    }
}

#[test]
fn digital_filters_meet_iso_8041_tolerances_at_annex_b_bands_at_every_rate() {
    for (w, table) in ANNEX_B {
        for fs in rates_for(w) {
            let filt = WeightingFilter::new(w, fs).unwrap();
            for &(n, factor) in table {
                let f = 10f64.powf(f64::from(n) / 10.0);
                if f >= 0.25 * fs {
                    continue;
                }
                let d = filt.digital_response(f);
                let (up, down) = iso_8041_tolerance(w, f);
                assert!(
                    d <= factor * (1.0 + up) && d >= factor * (1.0 - down),
                    "{w} fs {fs} band {n}: {d} outside ISO 8041-1 tolerance of {factor}"
                );
                // Where the weighting is above −40 dB, within 0.1 dB of the table (plus
                // the table's own rounding).
                if factor >= 0.01 {
                    let tol_db = 0.1 + db(1.0 + half_unit_4_sig(factor) / factor);
                    assert!(
                        db(d / factor).abs() <= tol_db,
                        "{w} fs {fs} band {n}: {d} vs {factor} ({:+.4} dB)",
                        db(d / factor)
                    );
                }
            }
        }
    }
}

#[test]
fn digital_response_within_0_1_db_of_analog_at_every_rate() {
    for w in Weighting::ALL {
        for fs in rates_for(w) {
            let (err, at) = worst_db_error(&WeightingFilter::new(w, fs).unwrap());
            assert!(err <= 0.1, "{w} fs {fs}: {err:.4} dB at {at:.4} Hz");
        }
    }
}

#[test]
fn matched_design_error_is_under_a_hundredth_of_a_db() {
    // What the module docs claim, ten times inside the requirement.
    for w in Weighting::ALL {
        for fs in rates_for(w) {
            let (err, at) = worst_db_error(&WeightingFilter::new(w, fs).unwrap());
            assert!(err <= 0.01, "{w} fs {fs}: {err:.5} dB at {at:.4} Hz");
        }
    }
}

/// Slowest decay time constant of the weighting's poles (s).
fn slowest_time_constant_s(w: Weighting) -> f64 {
    w.sections()
        .iter()
        .map(|s| {
            let [a0, a1, a2] = s.a;
            let disc = a1 * a1 - 4.0 * a2 * a0;
            let slowest_re = if disc < 0.0 {
                -a1 / (2.0 * a2)
            } else {
                (-a1 + disc.sqrt()) / (2.0 * a2)
            };
            -1.0 / slowest_re
        })
        .fold(0.0, f64::max)
}

/// Gain of `filter.process` on a unit sine at `f_hz`: the r.m.s. of the output over the
/// r.m.s. of the input, over whole periods (at least 20 000 samples) after `settle_tau` time
/// constants of the slowest pole. The sine comes from a phasor rotated sample by sample and set exactly
/// every 4096 samples; it goes through `process` in blocks of 4096, as a stream.
fn sine_gain(w: Weighting, fs_hz: f64, f_hz: f64, settle_tau: f64) -> f64 {
    const BLOCK: usize = 4096;
    let mut filt = WeightingFilter::new(w, fs_hz).unwrap();
    let n_settle = (settle_tau * slowest_time_constant_s(w) * fs_hz).ceil() as usize;
    let periods = (20_000.0 * f_hz / fs_hz).ceil().max(1.0);
    let n_meas = (periods * fs_hz / f_hz).round() as usize;
    let dphi = TAU * f_hz / fs_hz;
    let (c, s) = (dphi.cos(), dphi.sin());
    let (mut x, mut y) = (vec![0.0; BLOCK], vec![0.0; BLOCK]);
    let (mut sum_x2, mut sum_y2) = (0.0, 0.0);
    let total = n_settle + n_meas;
    let mut k = 0;
    while k < total {
        let len = BLOCK.min(total - k);
        let phase = dphi * k as f64;
        let (mut re, mut im) = (phase.cos(), phase.sin());
        for v in &mut x[..len] {
            *v = im;
            (re, im) = (re * c - im * s, re * s + im * c);
        }
        filt.process(&x[..len], &mut y[..len]);
        for i in n_settle.saturating_sub(k).min(len)..len {
            sum_x2 += x[i] * x[i];
            sum_y2 += y[i] * y[i];
        }
        k += len;
    }
    (sum_y2 / sum_x2).sqrt()
}

#[test]
fn sine_gain_through_process_matches_analog_at_table_frequencies() {
    // The grid: the weighting's minimum (and 250 Hz), 500 Hz, 1, 2, 5, 10, 20 kHz; at
    // every Annex B band where the weighting is above −40 dB and f < fs/4.
    for (w, table) in ANNEX_B {
        let rates = std::iter::once(w.min_fs_hz())
            .chain([250.0, 500.0, 1000.0, 2000.0, 5000.0, 10000.0, 20000.0])
            .filter(|&fs| fs >= w.min_fs_hz());
        for fs in rates {
            let filt = WeightingFilter::new(w, fs).unwrap();
            for &(n, factor) in table {
                let f = 10f64.powf(f64::from(n) / 10.0);
                if f >= 0.25 * fs || factor < 0.01 {
                    continue;
                }
                // 15 time constants: the start-up transient is then below 1e-6 of the input,
                // 1e-4 of the smallest output here.
                let g = sine_gain(w, fs, f, 15.0);
                let vs_analog = db(g / w.analog_magnitude(f));
                let vs_design = db(g / filt.digital_response(f));
                assert!(
                    vs_analog.abs() <= 0.1,
                    "{w} fs {fs} band {n}: sine gain {g} is {vs_analog:+.4} dB off analog"
                );
                // The recursion delivers the designed response: the error budget is the
                // design's, not round-off's.
                assert!(
                    vs_design.abs() <= 2e-3,
                    "{w} fs {fs} band {n}: sine gain {g} is {vs_design:+.5} dB off design"
                );
            }
        }
    }
}

#[test]
fn sine_gain_through_process_holds_at_the_highest_rates() {
    // Above 20 kHz, a few bands per weighting (the weighting there is at least 0.02, so what
    // is left of the start-up transient after 12 time constants is under 0.002 dB), fewer at
    // 1 MHz, where one Wf run is 40 million samples.
    for w in Weighting::ALL {
        let p = w.params();
        let mid = (p.f1_hz * p.f2_hz).sqrt();
        for (fs, bands) in [
            (100_000.0, vec![p.f1_hz, mid, 0.5 * p.f2_hz]),
            (MAX_FS_HZ, vec![p.f1_hz, mid]),
        ] {
            for f in bands {
                let g = sine_gain(w, fs, f, 12.0);
                let err = db(g / w.analog_magnitude(f));
                assert!(err.abs() <= 0.01, "{w} fs {fs} f {f}: {err:+.5} dB");
            }
        }
    }
}

#[test]
fn wf_is_right_where_the_earlier_design_failed() {
    // The rates and frequencies of the issue that found it: 1 kHz +7 %, 2 kHz −33 %, 5 kHz
    // ×868, 10 kHz NaN at 0.16 Hz (analog 1.006) and 0.5 Hz (analog 0.224).
    for fs in [1000.0, 2000.0, 5000.0, 10000.0] {
        let filt = WeightingFilter::new(Weighting::Wf, fs).unwrap();
        for (f, analog) in [(0.16, 1.006), (0.5, 0.224)] {
            let a = Weighting::Wf.analog_magnitude(f);
            assert!((a / analog - 1.0).abs() < 1e-3, "analog {a} at {f} Hz");
            let d = filt.digital_response(f);
            let g = sine_gain(Weighting::Wf, fs, f, 15.0);
            assert!(db(d / a).abs() < 0.01, "fs {fs} f {f}: response {d} vs {a}");
            assert!(
                db(g / a).abs() < 0.01,
                "fs {fs} f {f}: sine gain {g} vs {a}"
            );
        }
    }
}

#[test]
fn filters_are_stable_and_finite_at_every_accepted_rate() {
    let noise: Vec<f64> = (0..20_000u64)
        .map(|i| ((i.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 11) as f64 / (1u64 << 53) as f64) - 0.5)
        .collect();
    for w in Weighting::ALL {
        let (lo, hi) = (w.min_fs_hz(), MAX_FS_HZ);
        for fs in log_grid(lo, hi, 150) {
            let mut filt = WeightingFilter::new(w, fs).unwrap();
            for s in &filt.sections[..filt.n_sections] {
                let coeffs = [s.b0, s.b1, s.b2, s.a1, s.a2];
                assert!(
                    coeffs.iter().all(|c| c.is_finite()),
                    "{w} fs {fs}: {coeffs:?}"
                );
                // The stability triangle of 1 + a1 z⁻¹ + a2 z⁻²: both poles inside |z| < 1.
                assert!(
                    s.a2 < 1.0 && s.a1.abs() < 1.0 + s.a2,
                    "{w} fs {fs}: unstable a1 {} a2 {}",
                    s.a1,
                    s.a2
                );
            }
            let mut out = vec![0.0; noise.len()];
            filt.process(&noise, &mut out);
            assert!(out.iter().all(|y| y.is_finite()), "{w} fs {fs}");
            for f in log_grid(1e-3 * w.params().f1_hz, 0.5 * fs, 40) {
                assert!(filt.digital_response(f).is_finite(), "{w} fs {fs} f {f}");
            }
        }
    }
}

/// ISO 8041-1 Annex B, Wk magnitudes (the subset the crate's first tests used).
const WK_VECTORS: [(f64, f64); 5] = [
    (1.0, 0.4825),
    (3.981, 0.9648),
    (6.31, 1.054),
    (7.943, 1.037),
    (15.85, 0.7743),
];

fn max_rel_err(filter: &WeightingFilter, freqs: &[f64]) -> f64 {
    freqs
        .iter()
        .map(|&f| {
            let a = filter.weighting().analog_magnitude(f);
            (filter.digital_response(f) / a - 1.0).abs()
        })
        .fold(0.0, f64::max)
}

#[test]
fn digital_wk_matches_vectors_at_1khz_within_half_percent() {
    let filt = WeightingFilter::new(Weighting::Wk, 1000.0).unwrap();
    for (f, m) in WK_VECTORS {
        let d = filt.digital_response(f);
        assert!((d / m - 1.0).abs() < 5e-3, "{f} Hz: {d} vs {m}");
    }
}

#[test]
fn matched_design_beats_plain_bilinear_0_5_to_80_hz() {
    let freqs = log_grid(0.5, 80.0, 200);
    for w in [
        Weighting::Wk,
        Weighting::Wd,
        Weighting::Wc,
        Weighting::We,
        Weighting::Wb,
    ] {
        for fs in [250.0, 400.0, 800.0, 1000.0] {
            let matched = WeightingFilter::new(w, fs).unwrap();
            let plain = WeightingFilter::with_design(w, fs, Design::Bilinear).unwrap();
            let warped = WeightingFilter::with_design(w, fs, Design::PrewarpedBilinear).unwrap();
            let (em, ep, ew) = (
                max_rel_err(&matched, &freqs),
                max_rel_err(&plain, &freqs),
                max_rel_err(&warped, &freqs),
            );
            // Matched: < 2 % at 250 Hz (80 Hz is above fs/4 there), < 0.5 % from 400 Hz up.
            let tol = if fs < 400.0 { 2e-2 } else { 5e-3 };
            assert!(em < tol, "{w} fs {fs}: matched err {em}");
            assert!(ep > 2.0 * em, "{w} fs {fs}: plain {ep} vs matched {em}");
            assert!(ew > em, "{w} fs {fs}: prewarped {ew} vs matched {em}");
        }
    }
}

#[test]
fn matched_design_stays_bounded_above_the_band() {
    for w in Weighting::ALL {
        let fs = w.min_fs_hz().max(250.0);
        for fs in [w.min_fs_hz(), fs, 2.0 * fs, 4.0 * fs, 20_000.0] {
            let filt = WeightingFilter::new(w, fs).unwrap();
            let f2 = w.params().f2_hz;
            for f in log_grid(0.5 * f2, (0.499 * fs).min(4.0 * f2), 50) {
                let r = filt.digital_response(f) / w.analog_magnitude(f);
                assert!(r > 0.5 && r < 2.0, "{w} fs {fs} f {f}: ratio {r}");
            }
        }
    }
}

#[test]
fn plain_bilinear_is_far_off_near_80_hz() {
    for (fs, min_err) in [(400.0, 0.05), (800.0, 0.012)] {
        let plain = WeightingFilter::with_design(Weighting::Wk, fs, Design::Bilinear).unwrap();
        let e = (plain.digital_response(80.0) / Weighting::Wk.analog_magnitude(80.0) - 1.0).abs();
        assert!(e > min_err, "fs {fs}: {e}");
    }
}

#[test]
fn out_of_range_sample_rates_are_refused() {
    let err = WeightingFilter::new(Weighting::Wk, 200.0).unwrap_err();
    assert!(matches!(err, ExposureError::SampleRateTooLow { .. }));
    assert!(err.to_string().contains("250"), "{err}");
    assert!(WeightingFilter::new(Weighting::Wk, f64::NAN).is_err());
    assert!(WeightingFilter::new(Weighting::Wk, -1.0).is_err());
    assert!(WeightingFilter::new(Weighting::Wk, 250.0).is_ok());
    assert!(WeightingFilter::new(Weighting::Wf, 1.575).is_ok());
    assert!(WeightingFilter::new(Weighting::Wf, 1.5).is_err());
    assert!(WeightingFilter::new(Weighting::Wf, MAX_FS_HZ).is_ok());
    let err = WeightingFilter::new(Weighting::Wf, 1.01 * MAX_FS_HZ).unwrap_err();
    assert!(
        matches!(err, ExposureError::SampleRateTooHigh { .. }),
        "{err}"
    );
    assert!(err.to_string().contains("1000000"), "{err}");
}

#[test]
fn names_round_trip() {
    for w in Weighting::ALL {
        assert_eq!(w.as_str().parse::<Weighting>().unwrap(), w);
    }
    assert_eq!("Wk".parse::<Weighting>().unwrap(), Weighting::Wk);
    assert!("wz".parse::<Weighting>().is_err());
}

#[test]
fn streaming_process_equals_one_call_and_reset_restarts() {
    let x: Vec<f64> = (0..30_000)
        .map(|i| ((i * 7919) % 113) as f64 - 56.0)
        .collect();
    for w in Weighting::ALL {
        for fs in [w.min_fs_hz().max(250.0), 20_000.0] {
            let mut f = WeightingFilter::new(w, fs).unwrap();
            let mut whole = vec![0.0; x.len()];
            f.process(&x, &mut whole);
            f.reset();
            let mut parts = vec![0.0; x.len()];
            let mut at = 0;
            for len in [333, 1, 0, 4096, 7, 20_000] {
                let end = (at + len).min(x.len());
                f.process(&x[at..end], &mut parts[at..end]);
                at = end;
            }
            f.process(&x[at..], &mut parts[at..]);
            assert_eq!(whole, parts, "{w} fs {fs}");
        }
    }
}

#[test]
fn range_above_is_where_the_weighting_crosses_the_floor() {
    for w in Weighting::ALL {
        let (lo, hi) = w.range_above_hz(0.01);
        for f in [lo, hi] {
            let a = w.analog_magnitude(f);
            assert!((a / 0.01 - 1.0).abs() < 1e-9, "{w} {f} Hz: {a}");
        }
        assert!(w.analog_magnitude(0.99 * lo) < 0.01 && w.analog_magnitude(1.01 * hi) < 0.01);
        assert!(
            lo < w.params().f1_hz && hi > w.params().f4_hz,
            "{w}: {lo} {hi}"
        );
    }
}

#[test]
fn third_octave_bands_are_the_iec_61260_base_ten_series() {
    let bands = third_octave_bands(0.1, 400.0);
    assert_eq!(bands.len(), 37);
    assert_eq!((bands[0].n, bands[0].nominal_hz), (-10, 0.1));
    let last = bands[36];
    assert_eq!((last.n, last.nominal_hz), (26, 400.0));
    assert!((last.centre_hz - 398.107).abs() < 1e-3);
    let nominal: Vec<f64> = bands[..10].iter().map(|b| b.nominal_hz).collect();
    assert_eq!(
        nominal,
        [0.1, 0.125, 0.16, 0.2, 0.25, 0.315, 0.4, 0.5, 0.63, 0.8]
    );
    for b in &bands {
        assert!((b.centre_hz / b.nominal_hz - 1.0).abs() < 0.03, "{b:?}");
    }
    // An exact centre as the bound is included; an empty or invalid range gives nothing.
    assert_eq!(third_octave_bands(1.0, 1.0).len(), 1);
    assert!(third_octave_bands(2.1, 2.2).is_empty());
    assert!(third_octave_bands(0.0, 1.0).is_empty());
    assert!(third_octave_bands(f64::NAN, 1.0).is_empty());
}

#[test]
fn u_form_magnitude_equals_direct_evaluation() {
    let mut state = 0x1234_5678_9ABC_DEF1u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..2000 {
        let c = [4.0 * next() - 2.0, 4.0 * next() - 2.0, 4.0 * next() - 2.0];
        let omega = PI * next();
        let z1 = Cx::cis(-omega);
        let direct = (Cx::new(c[0], 0.0) + z1.scale(c[1]) + (z1 * z1).scale(c[2])).norm_sqr();
        let u = (0.5 * omega).sin().powi(2);
        let scale = c.iter().map(|v| v * v).sum::<f64>();
        assert!(
            (poly_mag2_u(c, u) - direct).abs() <= 1e-13 * scale,
            "{c:?} at {omega}: {} vs {direct}",
            poly_mag2_u(c, u)
        );
    }
}

#[test]
fn numerator_is_rebuilt_from_its_u_form() {
    // b = k (1, −2 r cos θ, r²): zeros r e^{±jθ} inside the unit circle, N(1), N(−1) > 0,
    // including zeros very close to z = 1 (what a sub-hertz section at a high rate has).
    for (k, r, theta) in [
        (1.0, 0.5, 1.0),
        (0.3, 0.9, 0.1),
        (2.0, 0.999_99, 1e-5),
        (0.7, 1.0 - 1e-7, 3e-7),
        (1.0, 0.2, 2.5),
    ] {
        let b = [k, -2.0 * k * r * f64::cos(theta), k * r * r];
        let s0 = b[0] + b[1] + b[2];
        let (m, s1) = (b[0] + b[2], b[0] - b[2]);
        let c1 = 4.0 * (s1 * s1 - s0 * m);
        let c2 = 16.0 * b[0] * b[2];
        let rebuilt = numerator_from_u(s0, c1, c2);
        for (x, y) in rebuilt.iter().zip(&b) {
            assert!((x - y).abs() <= 1e-9 * k, "{b:?} -> {rebuilt:?}");
        }
    }
}

#[test]
fn least_squares_is_exact_on_badly_scaled_columns() {
    // Columns 1e-9 and 1e-18 in size, as u and u² are for Wf at 20 kHz.
    let u: Vec<f64> = log_grid(1e-12, 1e-6, 50);
    let x1: Vec<f64> = u.clone();
    let x2: Vec<f64> = u.iter().map(|v| v * v).collect();
    let y: Vec<f64> = u.iter().map(|v| 3.0 * v - 5.0 * v * v).collect();
    let (c1, c2) = least_squares_2(&x1, &x2, &y);
    assert!(
        (c1 - 3.0).abs() < 1e-10 && (c2 + 5.0).abs() < 1e-6,
        "{c1} {c2}"
    );
}

// ---- Band-limited design (`WeightingFilter::band_limited`) ----

/// Rates below 2.5 × f2 that the band-limited design is checked at (Hz): its floor, the
/// logger rates 100 and 200 Hz, odd rates between and just under the full-band minimum.
const LOW_RATES_HZ: [f64; 9] = [20.0, 25.0, 50.0, 64.0, 100.0, 128.0, 200.0, 240.0, 249.9];

/// Worst `|dB error|` of the digital against its own target (the weighting with f2 lowered
/// to the filter's band limit) where the target is above −40 dB and `f < fs/4`.
fn worst_db_error_to_target(filter: &WeightingFilter) -> (f64, f64) {
    let w = filter.weighting();
    let f2 = filter.band_limit_hz().unwrap_or(w.params().f2_hz);
    let (lo, hi) = w.range_above_hz_with_f2(0.01, f2);
    let hi = hi.min(0.249_999 * filter.fs_hz());
    log_grid(lo, hi, 600)
        .into_iter()
        .map(|f| {
            let e = db(filter.digital_response(f) / filter.target_magnitude(f));
            (
                if e.is_finite() {
                    e.abs()
                } else {
                    f64::INFINITY
                },
                f,
            )
        })
        .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a })
}

#[test]
fn band_limited_is_the_iso_filter_bit_for_bit_at_full_band_rates() {
    for w in Weighting::ALL {
        for fs in rates_for(w) {
            let full = WeightingFilter::new(w, fs).unwrap();
            let limited = WeightingFilter::band_limited(w, fs).unwrap();
            assert_eq!(limited.band_limit_hz(), None, "{w} fs {fs}");
            assert_eq!(limited, full, "{w} fs {fs}");
            // Also its output, sample for sample.
            let x = crate::bench_signal(2000, fs);
            let (mut a, mut b) = (vec![0.0; x.len()], vec![0.0; x.len()]);
            full.clone().process(&x, &mut a);
            limited.clone().process(&x, &mut b);
            assert!(a.iter().zip(&b).all(|(p, q)| p.to_bits() == q.to_bits()));
        }
    }
}

#[test]
fn band_limit_is_rate_over_2_5_below_the_full_band_minimum() {
    for fs in LOW_RATES_HZ {
        for w in [
            Weighting::Wk,
            Weighting::Wd,
            Weighting::Wc,
            Weighting::We,
            Weighting::Wb,
        ] {
            let f = WeightingFilter::band_limited(w, fs).unwrap();
            assert_eq!(f.band_limit_hz(), Some(fs / 2.5), "{w} fs {fs}");
            assert_eq!(w.band_limit_hz(fs), Some(fs / 2.5));
            // And the plain constructor still refuses the rate.
            assert!(matches!(
                WeightingFilter::new(w, fs),
                Err(ExposureError::SampleRateTooLow { .. })
            ));
        }
    }
    let f = WeightingFilter::band_limited(Weighting::Wk, 100.0).unwrap();
    assert_eq!(f.band_limit_hz(), Some(40.0));
    let f = WeightingFilter::band_limited(Weighting::Wk, 200.0).unwrap();
    assert_eq!(f.band_limit_hz(), Some(80.0));
}

#[test]
fn band_limited_design_is_within_a_hundredth_of_a_db_of_its_target() {
    // The same requirement as at full band, against the analog weighting with f2 lowered
    // to fs/2.5: within 0.1 dB where it is above −40 dB and f < fs/4. The design holds it
    // ten times over.
    let mut worst: f64 = 0.0;
    for w in [
        Weighting::Wk,
        Weighting::Wd,
        Weighting::Wc,
        Weighting::We,
        Weighting::Wb,
    ] {
        for fs in LOW_RATES_HZ {
            let (err, at) =
                worst_db_error_to_target(&WeightingFilter::band_limited(w, fs).unwrap());
            assert!(err <= 0.01, "{w} fs {fs}: {err:.5} dB at {at:.4} Hz");
            worst = worst.max(err);
        }
    }
    // The figure docs/weightings.md states (Wc at 50 Hz, 0.0067 dB; Wk at most 0.0053 dB).
    assert!(worst <= 0.007, "worst {worst:.5} dB");
}

#[test]
fn band_limited_wk_follows_the_iso_weighting_up_to_0_39_of_its_band_limit() {
    // Against the unmodified ISO Wk: the lowered second-order Butterworth corner takes
    // 10 lg(1 + (f/f2')⁴) dB off (less the little the ISO f2 takes), under 0.1 dB up to
    // 0.39 f2' (15.6 Hz at 100 Hz, 31 Hz at 200 Hz) and 3 dB at f2'.
    for fs in [100.0, 200.0] {
        let filt = WeightingFilter::band_limited(Weighting::Wk, fs).unwrap();
        let f2 = fs / 2.5;
        for f in log_grid(0.5, 0.39 * f2, 200) {
            let e = db(filt.digital_response(f) / Weighting::Wk.analog_magnitude(f));
            assert!(e.abs() <= 0.1, "fs {fs} at {f:.3} Hz: {e:+.4} dB");
        }
        // At f2' the band-limiting corner is 3 dB down (against the ISO Wk there, whose
        // own corner is far above).
        let at_f2 = db(filt.target_magnitude(f2) / Weighting::Wk.analog_magnitude(f2));
        let iso_lp = -10.0 * (1.0 + (f2 / 100.0).powi(4)).log10();
        assert!(
            (at_f2 - (-10.0 * 2f64.log10() - iso_lp)).abs() < 1e-9,
            "{at_f2}"
        );
    }
}

#[test]
fn band_limited_sine_gain_through_process_matches_the_target() {
    for fs in [20.0, 100.0, 200.0] {
        for f in [0.5, 1.0, 2.0, 4.0, 0.2 * fs, 0.24 * fs] {
            let mut filt = WeightingFilter::band_limited(Weighting::Wk, fs).unwrap();
            let n_settle = (30.0 * slowest_time_constant_s(Weighting::Wk) * fs) as usize;
            let n_meas = ((40.0 * fs / f).round() as usize).max(4000);
            let x: Vec<f64> = (0..n_settle + n_meas)
                .map(|i| (TAU * f * i as f64 / fs).sin())
                .collect();
            let mut y = vec![0.0; x.len()];
            filt.process(&x, &mut y);
            let rms = |v: &[f64]| (v.iter().map(|a| a * a).sum::<f64>() / v.len() as f64).sqrt();
            let gain = rms(&y[n_settle..]) / rms(&x[n_settle..]);
            let e = db(gain / filt.digital_response(f));
            assert!(e.abs() < 0.01, "fs {fs} f {f}: {e:+.5} dB");
        }
    }
}

#[test]
fn band_limited_refuses_below_its_floor_and_never_lowers_wf() {
    for w in [
        Weighting::Wk,
        Weighting::Wd,
        Weighting::Wc,
        Weighting::We,
        Weighting::Wb,
    ] {
        assert_eq!(w.min_band_limited_fs_hz(), 20.0);
        for fs in [19.99, 10.0, 1.0] {
            let e = WeightingFilter::band_limited(w, fs).unwrap_err();
            assert!(
                matches!(e, ExposureError::BandLimitTooLow { min_fs_hz, .. } if min_fs_hz == 20.0),
                "{w} {fs}: {e}"
            );
            let msg = e.to_string();
            assert!(
                msg.contains(&format!("{fs} Hz")) && msg.contains("8 Hz"),
                "{msg}"
            );
        }
    }
    // Wf's band (0.08–0.63 Hz) is carried by any rate from 1.575 Hz: never lowered.
    assert_eq!(
        Weighting::Wf.min_band_limited_fs_hz(),
        Weighting::Wf.min_fs_hz()
    );
    assert!(WeightingFilter::band_limited(Weighting::Wf, 1.0).is_err());
    assert_eq!(
        WeightingFilter::band_limited(Weighting::Wf, 1.575).unwrap(),
        WeightingFilter::new(Weighting::Wf, 1.575).unwrap()
    );
    assert!(matches!(
        WeightingFilter::band_limited(Weighting::Wk, f64::NAN),
        Err(ExposureError::InvalidSampleRate(_))
    ));
    assert!(matches!(
        WeightingFilter::band_limited(Weighting::Wk, 2.0 * MAX_FS_HZ),
        Err(ExposureError::SampleRateTooHigh { .. })
    ));
}
