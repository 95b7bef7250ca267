//! Whole-body vibration exposure: ISO 2631-1 frequency weightings, exposure metrics and
//! alarms, all streaming sample by sample.
//!
//! - [`Weighting`] / [`WeightingFilter`]: the ISO 2631-1 / ISO 8041-1 weightings Wk, Wd, Wc,
//!   We, Wf, Wb, analog definition and a digital cascade of biquads (see [`weighting`] for
//!   the design and its accuracy).
//! - [`ExposureMeter`]: a_w, running r.m.s., MTVV, VDV, crest factor, A(8), MSDV and the
//!   ISO 2631-1 flags for one location; the `*_batch` functions are the batch definitions.
//! - [`AlarmConfig`] / [`AlarmEngine`]: thresholds and once-per-crossing hysteresis alarms.
//! - [`SpinalDoseMeter`]: the ISO 2631-5:2018 multiple-shock spinal dose Dz, Sd and risk
//!   factor R (see [`shock`]).
//! - [`ExposureTracker`]: one stream's meters and alarms, producing the `exposure` and
//!   `alarms` tables (described in the repository's `docs/outputs.md`).
//! - [`SegmentMeters`]: the metrics per segment of a record (surface, obstacle, rest), the
//!   filters run over the whole record and the integration restarted per segment;
//!   [`AutoSegmenter`]: `rest` / `shock` / `ride` segments found automatically, streaming
//!   (see [`segment`] and [`segment::detect`] for every definition).
//!
//! ```
//! use wheelvib_exposure::{ExposureMeter, Weighting};
//! let fs_hz = 500.0;
//! let mut seat = ExposureMeter::new("seat", Weighting::Wk, fs_hz).unwrap();
//! let acc: Vec<f64> = (0..5000)
//!     .map(|i| (std::f64::consts::TAU * 5.0 * i as f64 / fs_hz).sin())
//!     .collect();
//! seat.push(&acc);
//! let row = seat.row();
//! assert!(row.aw_m_s2 > 0.7 && row.aw_m_s2 < 0.76); // |Wk(5 Hz)| ≈ 1.04, 1/√2 ≈ 0.707
//! ```
//!
//! # Numbers and where they come from
//!
//! | quantity | value | source |
//! |---|---|---|
//! | Wk, Wd, Wc, We, Wf, Wb parameters (f1…f6, Q4…Q6, K) | see [`Weighting::params`] | ISO 2631-1:1997 Annex A, Table A.2; ISO 8041-1:2017 Table 2 (Wb: BS 6841) |
//! | band-limiting Butterworth Q | 1/√2 | ISO 2631-1 Annex A |
//! | check values of all six weightings at the one-third-octave centres | e.g. Wk 0.4825 at 1 Hz, Wf 1.004 at 0.1585 Hz (the tests hold the tables) | ISO 8041-1:2017 Annex B, Tables B.1–B.5, B.8; Table 1 |
//! | tolerance of a weighting 0.631–63.1 Hz (Wf 0.126–0.398 Hz) | +12 % / −11 % | ISO 8041-1 Tables 4, 5 |
//! | accuracy asked of the digital weightings | ±0.1 dB where the weighting is above −40 dB and f < fs/4 | project requirement; met within 0.01 dB ([`weighting`]) |
//! | lowest sampling rate | 2.5 × f2 (250 Hz for Wk, 1.575 Hz for Wf) | project decision ([`weighting`]) |
//! | band-limited weighting below 2.5 × f2 | f2 lowered to fs/2.5, down to 20 Hz (f2' ≥ 8 Hz, [`MIN_BAND_LIMIT_HZ`]); not ISO 8041-conforming, rows carry `band_limit_hz` | project decision ([`WeightingFilter::band_limited`]) |
//! | highest sampling rate | 1 MHz ([`MAX_FS_HZ`]) | project decision ([`weighting`]) |
//! | running r.m.s. time constant τ | 1 s | ISO 2631-1 §6.3.1 (eq. 1 linear, eq. 2 exponential) |
//! | crest factor flag | > 9 | ISO 2631-1 §6.2.1 |
//! | MTVV / a_w flag | > 1.5 | ISO 2631-1 §6.3.3 (eq. 4) |
//! | VDV / (a_w T^¼) flag | > 1.75 | ISO 2631-1 §6.3.3 (eq. 5) |
//! | A(8) reference duration T0 | 8 h = 28 800 s | ISO 2631-1 Annex B; EU 2002/44/EC Annex B |
//! | axis multiplying factor k (vertical) | 1 | ISO 2631-1 §7.2.3 |
//! | A(8) daily exposure action value | 0.5 m/s² | EU 2002/44/EC Art. 3(1)(b); ISO 2631-1 Annex B health guidance caution zone (lower bound ≈ 0.45–0.5 m/s² for 8 h) |
//! | A(8) daily exposure limit value | 1.15 m/s² | EU 2002/44/EC Art. 3(1)(a) |
//! | VDV action value | 9.1 m/s^1.75 | EU 2002/44/EC Art. 3(1)(b); ISO 2631-1 Annex B caution zone 8.5–17 m/s^1.75 |
//! | VDV limit value | 21 m/s^1.75 | EU 2002/44/EC Art. 3(1)(a) |
//! | strain critical | 0.42 | breaking index of abdomen–pelvis tissue, Patil & Palanichamy, via the paper |
//! | strain warning | 0.10 | project default |
//! | alarm hysteresis | clear below 0.95 × threshold | project default ([`engine`]) |
//! | projected A(8) | a_w so far × √(daily_exposure_s / 8 h), default 8 h; watched from the end of the first 1 s | project definition ([`AlarmConfig::daily_exposure_s`], [`ExposureTracker`]) |
//! | ISO 2631-5 seat-to-spine zero/poles, K with H(0) = 1 (gives 1.06 at 2 Hz, 1.54 at 5 Hz) | see [`shock::SPINE_POLES`] | ISO 2631-5:2018 Formula 1 |
//! | Dz factor; mz male / female | 1.07; 0.029 / 0.025 MPa/(m/s²) | ISO 2631-5:2018 Formulae 2, 4 |
//! | strength line Su = 6.75 − s·age, s male / female; static stress c | 0.052 / 0.039 MPa/yr; 0.25 MPa | ISO 2631-5:2018 Annex C (slope and c chosen to reproduce the worked example R = 1.22, [`shock`]) |
//! | spinal-dose sampling rates | 200 Hz – 100 kHz | project decision ([`shock`]) |
//! | automatic segments: rest below 0.1 m/s² (1 s r.m.s.) for 5 s; shock above 5 m/s², padded 0.5 s | see [`SegmentSettings`] | project defaults ([`segment::detect`]) |
//!
//! # Not-a-number
//! The metrics never see NaN silently: the ingest layer refuses non-finite input, and every
//! sample entering a meter or the strain alarms is checked with `debug_assert!` in debug
//! builds.

pub mod alarm;
#[cfg(target_arch = "x86_64")]
mod avx;
pub mod axis;
pub mod engine;
pub mod meter;
pub mod octave;
pub mod reference;
pub mod segment;
pub mod shock;
pub mod tracker;
pub mod triaxial;
pub mod weighting;

pub use alarm::{
    Alarm, AlarmLevel, ExposureRow, ExposureSource, RunningExposure, SpectrumRow, SpinalRow,
};
pub use engine::{AlarmConfig, AlarmEngine};
pub use meter::{EnergyMeter, ExposureMeter, Flags, window_len};
pub use segment::{
    AutoLabel, AutoSegmenter, Segment, SegmentDetector, SegmentError, SegmentMeters, SegmentRow,
    SegmentSettings,
};
pub use shock::{
    InjuryCurve, Occupant, SHOCK_MAX_FS_HZ, SHOCK_MIN_FS_HZ, Sex, SpinalDose, SpinalDoseMeter,
};
pub use tracker::ExposureTracker;
pub use triaxial::{Axis, AxisFactors, AxisWeighting};
pub use weighting::{
    Design, MAX_FS_HZ, MIN_BAND_LIMIT_HZ, ThirdOctaveBand, Weighting, WeightingFilter,
    WeightingParams, third_octave_bands,
};

/// A(8) reference duration T0 = 8 h (s).
pub const A8_REFERENCE_S: f64 = 8.0 * 3600.0;

/// Running r.m.s. integration time τ (s), ISO 2631-1 §6.3.1.
pub const RUNNING_RMS_TAU_S: f64 = 1.0;

/// Errors of the exposure crate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExposureError {
    /// The sampling rate is not a positive finite number.
    #[error("sampling rate {0} Hz is not a positive finite number")]
    InvalidSampleRate(f64),
    /// The sampling rate cannot represent the weighting's band.
    #[error(
        "weighting {weighting} needs a sampling rate of at least {min_fs_hz} Hz \
         (2.5 x its upper band limit), got {fs_hz} Hz"
    )]
    SampleRateTooLow {
        /// Weighting name.
        weighting: &'static str,
        /// Rate asked for (Hz).
        fs_hz: f64,
        /// Lowest accepted rate (Hz).
        min_fs_hz: f64,
    },
    /// The sampling rate is too low even for a band-limited weighting: the band left would
    /// end below [`MIN_BAND_LIMIT_HZ`].
    #[error(
        "sampling rate {fs_hz} Hz is below {min_fs_hz} Hz: weighting {weighting} could be \
         evaluated only up to {band_hz} Hz (2.5 x below the rate), under the \
         {min_band_limit_hz} Hz needed to cover the 4-8 Hz band where the weighting and the \
         seated body's vertical resonances peak",
        band_hz = fs_hz / 2.5
    )]
    BandLimitTooLow {
        /// Weighting name.
        weighting: &'static str,
        /// Rate asked for (Hz).
        fs_hz: f64,
        /// Lowest accepted rate (Hz).
        min_fs_hz: f64,
        /// Lowest band limit accepted (Hz).
        min_band_limit_hz: f64,
    },
    /// The sampling rate is above what the digital weightings are accurate at.
    #[error(
        "sampling rate {fs_hz} Hz is above {max_fs_hz} Hz, the highest rate the digital \
         weightings are designed for"
    )]
    SampleRateTooHigh {
        /// Rate asked for (Hz).
        fs_hz: f64,
        /// Highest accepted rate (Hz).
        max_fs_hz: f64,
    },
    /// A weighting name that is none of wk, wd, wc, we, wf, wb.
    #[error("unknown weighting {0:?} (expected wk, wd, wc, we, wf or wb)")]
    UnknownWeighting(String),
    /// An alarm-configuration field is out of range.
    #[error("alarm setting {field}: {reason}")]
    InvalidConfig {
        /// Field name as in the pipeline file.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The sampling rate is outside what the ISO 2631-5 spinal-dose chain accepts.
    #[error(
        "ISO 2631-5 spinal dose needs a sampling rate from {min_fs_hz} Hz to {max_fs_hz} Hz \
         (its 80 Hz low-pass needs more than 160 Hz), got {fs_hz} Hz"
    )]
    ShockSampleRate {
        /// Rate asked for (Hz).
        fs_hz: f64,
        /// Lowest accepted rate (Hz).
        min_fs_hz: f64,
        /// Highest accepted rate (Hz).
        max_fs_hz: f64,
    },
    /// A setting of the ISO 2631-5 evaluation (occupant, exposure, injury curve) is out of
    /// range.
    #[error("ISO 2631-5 setting {field} = {value}: {reason}")]
    InvalidShockSetting {
        /// Field name.
        field: &'static str,
        /// Value given.
        value: f64,
        /// What is wrong.
        reason: &'static str,
    },
    /// Input slices of different lengths.
    #[error("{what}: expected {expected} samples, got {got}")]
    LengthMismatch {
        /// Which input.
        what: &'static str,
        /// Expected length (that of `t_s`).
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// Wrong number of acceleration columns for the tracker's locations.
    #[error("expected acceleration for {expected} locations, got {got}")]
    LocationCount {
        /// Locations the tracker was built with.
        expected: usize,
        /// Columns given.
        got: usize,
    },
}

/// Partial daily exposure `A(8) = a_w √(T / 8 h)` (m/s², k = 1).
pub fn a8_m_s2(aw_m_s2: f64, duration_s: f64) -> f64 {
    aw_m_s2 * (duration_s / A8_REFERENCE_S).sqrt()
}

/// Daily exposure from partial exposures A_i(8): `√(Σ A_i²)` (EU 2002/44/EC Annex B).
pub fn combine_a8(partials: &[f64]) -> f64 {
    partials.iter().map(|a| a * a).sum::<f64>().sqrt()
}

/// Total VDV from partial VDVs: `(Σ VDV_i⁴)^¼` (ISO 2631-1 §6.3.2).
pub fn combine_vdv(partials: &[f64]) -> f64 {
    partials.iter().map(|v| v.powi(4)).sum::<f64>().powf(0.25)
}

/// Weights a whole record with `w` at `fs_hz` (filter starting at rest).
///
/// # Errors
/// As [`WeightingFilter::new`].
pub fn weighted_batch(
    w: Weighting,
    fs_hz: f64,
    acc_m_s2: &[f64],
) -> Result<Vec<f64>, ExposureError> {
    let mut f = WeightingFilter::new(w, fs_hz)?;
    let mut out = vec![0.0; acc_m_s2.len()];
    f.process(acc_m_s2, &mut out);
    Ok(out)
}

/// r.m.s. of an already weighted record, `√(mean a_w²)`; 0 for an empty record.
pub fn aw_batch(aw_m_s2: &[f64]) -> f64 {
    if aw_m_s2.is_empty() {
        return 0.0;
    }
    (aw_m_s2.iter().map(|a| a * a).sum::<f64>() / aw_m_s2.len() as f64).sqrt()
}

/// VDV `(Σ a_w⁴ Δt)^¼` of a weighted record (m/s^1.75).
pub fn vdv_batch(aw_m_s2: &[f64], fs_hz: f64) -> f64 {
    (aw_m_s2.iter().map(|a| (a * a) * (a * a)).sum::<f64>() / fs_hz).powf(0.25)
}

/// MSDV `(Σ a_w² Δt)^½` of a Wf-weighted record (m/s^1.5).
pub fn msdv_batch(aw_m_s2: &[f64], fs_hz: f64) -> f64 {
    (aw_m_s2.iter().map(|a| a * a).sum::<f64>() / fs_hz).sqrt()
}

/// Peak |a_w| of a weighted record.
pub fn peak_batch(aw_m_s2: &[f64]) -> f64 {
    aw_m_s2.iter().fold(0.0, |m, a| m.max(a.abs()))
}

/// Crest factor peak / r.m.s. of a weighted record; 0 when the r.m.s. is 0.
pub fn crest_factor_batch(aw_m_s2: &[f64]) -> f64 {
    let aw = aw_batch(aw_m_s2);
    if aw > 0.0 {
        peak_batch(aw_m_s2) / aw
    } else {
        0.0
    }
}

/// Linear running r.m.s. (τ = 1 s, window `round(τ fs)` samples, zeros before the start)
/// at every sample of a weighted record.
pub fn running_rms_linear_batch(aw_m_s2: &[f64], fs_hz: f64) -> Vec<f64> {
    let n_win = window_len(fs_hz);
    let mut sum = 0.0;
    let mut out = Vec::with_capacity(aw_m_s2.len());
    for (i, a) in aw_m_s2.iter().enumerate() {
        let old = if i >= n_win {
            aw_m_s2[i - n_win] * aw_m_s2[i - n_win]
        } else {
            0.0
        };
        sum += a * a - old;
        // Exact resummation once per window length (as the meter does).
        if (i + 1) % n_win == 0 {
            let lo = (i + 1).saturating_sub(n_win);
            sum = aw_m_s2[lo..=i].iter().map(|a| a * a).sum();
        }
        out.push((sum.max(0.0) / n_win as f64).sqrt());
    }
    out
}

/// Exponential running r.m.s. (τ = 1 s, ISO 2631-1 eq. 2 discretised exactly) at every
/// sample of a weighted record.
pub fn running_rms_exp_batch(aw_m_s2: &[f64], fs_hz: f64) -> Vec<f64> {
    let alpha = (-1.0 / (fs_hz * RUNNING_RMS_TAU_S)).exp();
    let mut m = 0.0;
    aw_m_s2
        .iter()
        .map(|a| {
            m = alpha * m + (1.0 - alpha) * a * a;
            m.sqrt()
        })
        .collect()
}

/// MTVV: maximum of [`running_rms_linear_batch`].
pub fn mtvv_batch(aw_m_s2: &[f64], fs_hz: f64) -> f64 {
    running_rms_linear_batch(aw_m_s2, fs_hz)
        .into_iter()
        .fold(0.0, f64::max)
}

/// The ISO 2631-1 flags of a weighted record.
pub fn flags_batch(aw_m_s2: &[f64], fs_hz: f64) -> Flags {
    meter::flags(
        aw_batch(aw_m_s2),
        peak_batch(aw_m_s2),
        mtvv_batch(aw_m_s2, fs_hz),
        vdv_batch(aw_m_s2, fs_hz),
        aw_m_s2.len() as f64 / fs_hz,
    )
}

/// A deterministic broadband test signal (m/s², about 1 m/s² r.m.s.) for benchmarks.
pub fn bench_signal(n_samples: usize, fs_hz: f64) -> Vec<f64> {
    let mut state: u64 = 0x2545_F491_4F6C_DD1D;
    (0..n_samples)
        .map(|i| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let noise = (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            let t = i as f64 / fs_hz;
            (std::f64::consts::TAU * 4.0 * t).sin() + 1.5 * noise
        })
        .collect()
}

/// Times Wk weighting plus all metrics on `n_samples` of [`bench_signal`] at `fs_hz` with
/// one [`ExposureMeter`]; returns nanoseconds per sample (for `wheelvib bench`).
///
/// # Errors
/// As [`ExposureMeter::new`].
pub fn bench_ns_per_sample(n_samples: usize, fs_hz: f64) -> Result<f64, ExposureError> {
    let x = bench_signal(n_samples, fs_hz);
    let mut m = ExposureMeter::new("seat", Weighting::Wk, fs_hz)?;
    let t0 = std::time::Instant::now();
    m.push(&x);
    let elapsed = t0.elapsed();
    std::hint::black_box(m.row());
    Ok(elapsed.as_secs_f64() * 1e9 / n_samples.max(1) as f64)
}
