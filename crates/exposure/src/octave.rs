//! Streaming one-third-octave filter bank (IEC 61260-1, base-10 bands) giving
//! band r.m.s. per window and per whole record, with octave decimation.
//!
//! # Structure (multirate)
//!
//! Band `i` runs at its own rate `r = fs_hz·2^(−k)`, the one rate of that
//! form with `centre/r` in `(0.1, 0.2]` ([`MAX_CENTRE_PER_BAND_RATE`]), so
//! every band filter sees at least 5× oversampling and works in the range
//! where the bilinear design meets class 1 (see *Accuracy*). Bands sharing a
//! rate (three, occasionally four, per octave) are filtered together.
//!
//! * `k ≥ 1` (the usual case): the input passes through a chain of `k`
//!   identical decimate-by-2 stages. Each is a 7th-order elliptic half-band
//!   low-pass in the two-path polyphase all-pass form
//!   `H(z) = ½[A0(z²) + z⁻¹A1(z²)]` (Valenzuela–Constantinides; three
//!   first-order all-pass sections `(a + z⁻¹)/(1 + a z⁻¹)` at the output
//!   rate, i.e. 3 multiplies per output sample). Its pass-band edge is
//!   `0.1122·r_in` — the upper band edge of the highest band that runs at the
//!   output rate — and its stop-band, from `0.3878·r_in`, is attenuated by
//!   96.8 dB (pass-band deviation 1e-9 dB). Everything that can fold onto a
//!   band's pass-band at a decimation lies in that stop-band.
//! * `k = 0`: the band runs on the input.
//! * `k = −1`: bands with `centre > 0.2·fs_hz` (only the top one to three
//!   bands permitted by the `fs/2.5` rule, e.g. 50–80 Hz at 250 Hz) run at
//!   `2·fs_hz` behind a 2× polyphase interpolator built from a second
//!   elliptic half-band (pass-band edge `0.4·fs_hz` = the band-rule limit,
//!   image stop-band from `0.6·fs_hz`, ≥ 53 dB). This removes the class-1
//!   shortfall that those bands had when run at the input rate.
//!
//! With 0.5–80 Hz at 1 kHz no band runs at the input rate: 50–80 Hz run at
//! 500 Hz, 25–40 Hz at 250 Hz, … , 0.5–0.63 Hz at 3.9 Hz. Since the rates
//! halve from octave to octave, the work per input sample is that of about
//! one octave's bands (3–4 bands, 9–12 sections) at the highest band rate,
//! against 69 sections at the input rate before; it falls as `fs_hz` rises
//! above 5× the top band (only the half-band chain runs at the higher rates,
//! at 3 multiplies per decimated sample).
//!
//! The band-selection rule is unchanged: the bank keeps the bands of
//! [`third_octave_bands`]`(lo_hz, hi_hz)` whose upper band edge
//! `centre·10^(1/20)` is at most `fs_hz / 2.5` (relative tolerance 1e-9). At
//! 100 Hz the top band is 31.5 Hz; at 250 Hz and above 0.5–80 Hz is
//! complete; at 20 Hz the bank stops at 6.3 Hz. The rule is kept because the
//! interpolated top octave now meets class 1 up to it. Bands that would need
//! more than 2^30-fold decimation (`centre ≤ 0.1·fs·2^−30`) run at
//! `fs·2^−30`.
//!
//! # Band filters
//!
//! Every band is a 6th-order Butterworth band-pass: the order-3 Butterworth
//! low-pass prototype `1/((p+1)(p²+p+1))` mapped to a band-pass with the
//! IEC 61260-1 base-10 band edges `f1 = fm·10^(-1/20)`, `f2 = fm·10^(+1/20)`,
//! then discretised at the band's rate `r` with the bilinear transform,
//! pre-warping both edges so that the band-pass alone is exactly −3.01 dB at
//! `f1` and `f2`. The six poles are factored into three second-order
//! sections `B·s / (s² + k·g·s + g²)` (`s = (z−1)/(z+1)`), each run as a
//! trapezoidal-integrator state-variable filter (Simper's "TPT" SVF,
//! `g = tan(π f/r)`, `k = 1/Q`, 8 flops per section). With `centre/r` in
//! `(0.1, 0.2]` the sections are well conditioned in any form; the SVF
//! keeps its states at signal scale.
//!
//! [`ThirdOctaveBank::band_response`] is the magnitude of the whole chain for
//! band `i`: the product of every half-band stage (or of the interpolator)
//! and of the band-pass, each evaluated at the input frequency on its own
//! rate's unit circle. Aliasing is ignored in the sense that this is the
//! response of the equivalent linear filter: since those responses are
//! periodic it is also the exact steady gain for a *single* sine whose
//! decimated copy is folded (a sine aliases to one sine), but it does not add
//! up power that different input frequencies fold onto the same band
//! frequency, and for the interpolated bands it leaves out the image: a sine
//! at `f` also reaches such a band at `fs − f`, with gain
//! `band_response(i, fs − f)`.
//!
//! # Accuracy (measured by the unit tests below)
//!
//! * A steady centre-frequency sine reads `A/√2` within 0.1 dB in every band
//!   at 250 Hz, 1 kHz and 5 kHz (observed ≤ 1.2e-4 dB, the residual of the
//!   finite measuring window), as does the 0.5 Hz band at 10 kHz riding on a
//!   9.81 m/s² offset (4e-5 dB; 11 half-band stages).
//! * Band filters settle from rest to 0.1 dB after ~13 and to 0.01 dB after
//!   ~19 periods of their centre frequency (38 s for the 0.5 Hz band), so
//!   callers usually discard the first window.
//! * Designed response of the whole chain: ≤ 1.3e-5 dB from 0 dB at the
//!   centre and from −3.01 dB at both band edges (the interpolator's
//!   pass-band ripple; the decimators deviate by < 1e-9 dB); it equals the
//!   independently evaluated product of the Butterworth band-pass formula (at
//!   `Ω = tan(π f/r)`) and the polyphase half-band transfer functions to
//!   1e-10 relative; the half-bands' stop-bands equal the elliptic (Jacobi
//!   nome) theory, 96.8 dB (decimator) and 53.1 dB (interpolator); the
//!   time-domain filters reproduce `band_response` off-centre to 2e-3 dB.
//! * IEC 61260-1 class 1: met by every band at every tested rate (20, 100,
//!   250 Hz, 1, 5, 10 kHz), both sides, at the break-points and on a dense
//!   grid up to the input Nyquist frequency, aliasing through the decimators
//!   and the interpolator's image included, with the minimum attenuation
//!   interpolated between break-points (linear in dB against log frequency,
//!   at least as strict as holding each break-point's limit beyond it). The
//!   band edges sit 1.0 dB inside their 2–5 dB limits; the least stop-band
//!   margin (from `G¹` outwards) is 1.3 dB from 250 Hz to 10 kHz and
//!   0.23 dB at 20 and 100 Hz, where a band has `centre/r = 0.2` exactly,
//!   both at the lower-side `G³` point (61 dB): the residual bilinear
//!   widening, not aliasing. At least 46 dB one octave from the centre.
//! * Sines in the upper octaves at 1 kHz (40, 52.5, 115 and 490 Hz, the last
//!   two folding exactly onto band centres at a decimation) read ≥ 99 dB
//!   down in every band two or more octaves below them, ≥ 29 dB inside the
//!   class-1 limits (61–70 dB); the measured levels match `band_response`.
//! * White noise of variance σ² gives `σ²·(2/fs)·∫|H|² df` per band within
//!   1.3 % (the integral of `band_response²` to `fs/2`, or to `fs` for the
//!   interpolated bands, whose images add power), i.e. ≈ 1.05 × the ideal
//!   `σ²·2(f2−f1)/fs` (the Butterworth noise band-width is `π/3` times the
//!   −3 dB width for this order).
//!
//! # Streaming and windows
//!
//! [`ThirdOctaveBank::process`] filters the input in chunks, stage by stage;
//! every filter is a fixed sample-by-sample recursion and every band's sum of
//! squares is accumulated in time order, so any split of the input into
//! blocks (including empty ones) gives bit-identical results. The `m`-th
//! sample of a band at `fs·2^−k` (`k ≥ 0`) is produced by input sample
//! `(m+1)·2^k − 1`; a band at `2·fs` produces two samples per input sample.
//! A window's mean square of a band covers the band-rate samples produced by
//! that window's input samples, so window edges resolve to one sample of the
//! band's rate (`2^k` input samples) and a window with none of them reads
//! NaN in that band ([`ThirdOctaveBank::band_window_samples`] gives the
//! counts; the record value is the count-weighted mean of the windows). The
//! record value ([`ThirdOctaveBank::record_rms`]) reads NaN for a band that
//! has produced no sample yet. Filters start from rest. A non-finite input
//! sample makes every later value NaN, so gap-fill before calling. Filter
//! states smaller than 1e-200 are flushed to zero every 1024 input samples
//! (counted from the start of the record, so still block-invariant) to keep
//! long silent stretches free of slow subnormal arithmetic.
//!
//! # Cost
//!
//! About one band-group step (three bands × three sections) and one
//! half-band output per input sample at 1 kHz, four group steps at 250 Hz
//! (the interpolated group runs twice per input sample). The group loop is
//! compiled twice, for the SSE2 baseline and for AVX, and picks AVX at run
//! time when the CPU has it (same bits, see the unit test). Measured with
//! the ignored test `timing_ns_per_sample` (release, full 0.5–80 Hz bank,
//! best of 7 × 20 passes over 65 536 samples, best of 3 runs, on a shared
//! and loaded 2-core AMD EPYC with AVX):
//! 25 ns per input sample at 250 Hz, 7.8 ns at 1 kHz, 3.7 ns at 10 kHz (the
//! SSE2-only loop: 40, 11.5, 4.2 ns), against 80–120 ns for the previous
//! bank that ran every band at the input rate.

use std::f64::consts::PI;
use std::fmt;

// ---------------------------------------------------------------------------
pub use crate::weighting::{ThirdOctaveBand, third_octave_bands};
// ---------------------------------------------------------------------------

/// Ratio of the upper band edge to the exact centre, `10^(1/20)`.
pub const BAND_EDGE_RATIO: f64 = 1.122_018_454_301_963_3;

/// The highest band kept has its upper edge at most `fs_hz / MIN_FS_PER_UPPER_EDGE`.
pub const MIN_FS_PER_UPPER_EDGE: f64 = 2.5;

/// Each band runs at the rate `r = fs_hz·2^(−k)` with
/// `centre / r` in `(MAX_CENTRE_PER_BAND_RATE / 2, MAX_CENTRE_PER_BAND_RATE]`
/// (at least 5× oversampling; see the module docs).
pub const MAX_CENTRE_PER_BAND_RATE: f64 = 0.2;

/// Largest decimation exponent `k` (rate `fs·2^−k`) used for a band.
const MAX_DECIMATION_LEVEL: usize = 30;

/// Number of all-pass coefficients of each half-band filter (order 7;
/// `AllpassState` spells out its two branches for this value).
const HALF_BAND_COEFS: usize = 3;

/// Pass-band edge of the decimating half-band, as a fraction of its input
/// rate: the upper edge of the highest band run at its output rate.
const DECIMATOR_PASS_EDGE: f64 = MAX_CENTRE_PER_BAND_RATE / 2.0 * BAND_EDGE_RATIO;

/// Pass-band edge of the interpolating half-band, as a fraction of its output
/// rate `2·fs`: the band-rule limit `fs / 2.5`.
const INTERPOLATOR_PASS_EDGE: f64 = 0.5 / MIN_FS_PER_UPPER_EDGE;

/// Bands filtered together (one SIMD-friendly group) at one rate; an octave
/// holds at most four bands.
const LANES: usize = 4;

/// States below this magnitude are flushed to zero (see module docs).
const FLUSH_BELOW: f64 = 1e-200;
/// Flush period in input samples, counted from the start of the record; also
/// the largest chunk filtered stage by stage.
const FLUSH_EVERY: u64 = 1024;
/// [`FLUSH_EVERY`] as a buffer length.
const CHUNK_LEN: usize = 1024;

/// Errors from building a [`ThirdOctaveBank`].
#[derive(Debug, Clone, PartialEq)]
pub enum OctaveError {
    /// The sampling rate is not a finite positive number.
    InvalidSampleRate {
        /// The rejected rate.
        fs_hz: f64,
    },
    /// No band of `[lo_hz, hi_hz]` satisfies the band rule at `fs_hz`
    /// (or the range itself is invalid).
    EmptyBandRange {
        /// Requested lowest centre frequency.
        lo_hz: f64,
        /// Requested highest centre frequency.
        hi_hz: f64,
        /// Sampling rate.
        fs_hz: f64,
    },
}

impl fmt::Display for OctaveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::InvalidSampleRate { fs_hz } => {
                write!(
                    f,
                    "invalid sampling rate {fs_hz} Hz (must be finite and > 0)"
                )
            }
            Self::EmptyBandRange {
                lo_hz,
                hi_hz,
                fs_hz,
            } => write!(
                f,
                "no one-third-octave band with centre in [{lo_hz}, {hi_hz}] Hz has its \
                 upper edge at or below fs/{MIN_FS_PER_UPPER_EDGE} at fs = {fs_hz} Hz"
            ),
        }
    }
}

impl std::error::Error for OctaveError {}

/// Minimal complex arithmetic for the pole computation.
#[derive(Debug, Clone, Copy)]
struct Cx {
    re: f64,
    im: f64,
}

impl Cx {
    fn add(self, o: Self) -> Self {
        Self {
            re: self.re + o.re,
            im: self.im + o.im,
        }
    }
    fn sub(self, o: Self) -> Self {
        Self {
            re: self.re - o.re,
            im: self.im - o.im,
        }
    }
    fn mul(self, o: Self) -> Self {
        Self {
            re: self.re * o.re - self.im * o.im,
            im: self.re * o.im + self.im * o.re,
        }
    }
    fn scale(self, s: f64) -> Self {
        Self {
            re: self.re * s,
            im: self.im * s,
        }
    }
    fn abs(self) -> f64 {
        self.re.hypot(self.im)
    }
    /// Principal square root, computed without cancellation.
    fn sqrt(self) -> Self {
        let m = self.abs();
        let t = ((m + self.re.abs()) / 2.0).sqrt();
        if t == 0.0 {
            Self { re: 0.0, im: 0.0 }
        } else if self.re >= 0.0 {
            Self {
                re: t,
                im: self.im / (2.0 * t),
            }
        } else {
            Self {
                re: self.im.abs() / (2.0 * t),
                im: t.copysign(self.im),
            }
        }
    }
}

/// One designed second-order band-pass section `B·s/(s² + k·g·s + g²)` in the
/// bilinear-normalised domain `s = (z−1)/(z+1)`.
#[derive(Debug, Clone, Copy)]
struct Section {
    /// pre-warped pole frequency `tan(π f_pole/fs)`
    g: f64,
    /// `1/Q`
    k: f64,
}

impl Section {
    /// `|g·jΩ / (g² − Ω² + j·k·g·Ω)|`: the SVF band-pass output at `Ω`.
    fn response(&self, omega: f64) -> f64 {
        let re = self.g * self.g - omega * omega;
        let im = self.k * self.g * omega;
        self.g * omega / re.hypot(im)
    }
}

/// Design of one band at rate `rate_hz`: three sections and the output gain `∏ B/g`.
fn design_band(rate_hz: f64, centre_hz: f64) -> ([Section; 3], f64) {
    let w1 = (PI * centre_hz / BAND_EDGE_RATIO / rate_hz).tan();
    let w2 = (PI * centre_hz * BAND_EDGE_RATIO / rate_hz).tan();
    let w0 = (w1 * w2).sqrt();
    let beta = (w2 - w1) / w0; // relative band-width B/ω0 (warped)
    // Prototype pole p = −1 → s² + B s + ω0².
    let mut sections = [Section { g: w0, k: beta }; 3];
    // Prototype pole p = e^{j2π/3}: normalised roots r of r² − pβ r + 1 = 0;
    // with the conjugate prototype pole each root gives one real section.
    let pb = Cx {
        re: -0.5,
        im: 0.75f64.sqrt(),
    }
    .scale(beta);
    let disc = pb.mul(pb).sub(Cx { re: 4.0, im: 0.0 }).sqrt();
    for (slot, r) in sections
        .iter_mut()
        .skip(1)
        .zip([pb.add(disc), pb.sub(disc)])
    {
        let r = r.scale(0.5);
        let mag = r.abs();
        *slot = Section {
            g: w0 * mag,
            k: -2.0 * r.re / mag,
        };
    }
    let gain = sections.iter().map(|s| (w2 - w1) / s.g).product();
    (sections, gain)
}

/// All-pass coefficients `a_i` of the elliptic half-band low-pass
/// `½[A0(z²) + z⁻¹A1(z²)]` of order `2·HALF_BAND_COEFS + 1` with pass-band edge
/// `pass_edge` (fraction of its rate, below 1/4; the stop-band starts at
/// `1/2 − pass_edge`). `A0` is the cascade of `(a_i + z⁻²)/(1 + a_i z⁻²)` over
/// even `i`, `A1` over odd `i`.
///
/// Closed form of Valenzuela and Constantinides (IEE Proc. G, 1983): with the
/// selectivity `κ = tan²(π·pass_edge)`, its nome `q` and order `N`, the pole
/// radii follow from the Jacobi theta-function series
/// `w_c = 2 q^{1/4} Σ (−1)^m q^{m(m+1)} sin((2m+1)cπ/N) / (1 + 2 Σ (−1)^m q^{m²} cos(2mcπ/N))`,
/// `x = √((1 − w²κ)(1 − w²/κ)) / (1 + w²)`, `a_c = (1 − x)/(1 + x)`. The
/// stop-band peak is `|H|² = 4q^{N/2}/(1 + 4q^{N/2})`.
fn half_band_coefs(pass_edge: f64) -> [f64; HALF_BAND_COEFS] {
    let order = (2 * HALF_BAND_COEFS + 1) as f64;
    let kappa = (PI * pass_edge).tan().powi(2);
    let q = nome(kappa);
    let mut coefs = [0.0; HALF_BAND_COEFS];
    for (c, slot) in (1u8..).zip(coefs.iter_mut()) {
        let c = f64::from(c);
        let (mut num, mut den) = (0.0, 0.0);
        let mut sign = 1.0;
        for m in 0u8..8 {
            let m = f64::from(m);
            num += sign * q.powf(m * (m + 1.0)) * ((2.0 * m + 1.0) * c * PI / order).sin();
            if m > 0.0 {
                den += sign * q.powf(m * m) * (2.0 * m * c * PI / order).cos();
            }
            sign = -sign;
        }
        let w = 2.0 * q.powf(0.25) * num / (1.0 + 2.0 * den);
        let w2 = w * w;
        let x = ((1.0 - w2 * kappa) * (1.0 - w2 / kappa)).sqrt() / (1.0 + w2);
        *slot = (1.0 - x) / (1.0 + x);
    }
    coefs
}

/// Nome `q = exp(−π K'(κ)/K(κ))` of the elliptic modulus `κ` by its rapidly
/// converging series in `ε = ½(1 − √κ')/(1 + √κ')`, `κ' = √(1 − κ²)`.
fn nome(kappa: f64) -> f64 {
    let kc_sqrt = (1.0 - kappa * kappa).sqrt().sqrt();
    let e = 0.5 * (1.0 - kc_sqrt) / (1.0 + kc_sqrt);
    let e4 = e.powi(4);
    e * (1.0 + e4 * (2.0 + e4 * (15.0 + 150.0 * e4)))
}

/// `|½[A0(z²) + z⁻¹A1(z²)]|` at `z = e^{j2π·f_norm}`. Each all-pass
/// `(a + z⁻²)/(1 + a z⁻²)` has phase `−θ + 2·atan2(a sin θ, 1 + a cos θ)`,
/// `θ = 2ω`, so the magnitude is `|cos((φ0 − φ1 + ω)/2)|`.
fn half_band_response(coefs: &[f64; HALF_BAND_COEFS], f_norm: f64) -> f64 {
    let omega = 2.0 * PI * f_norm;
    let theta = 2.0 * omega;
    let (s, c) = theta.sin_cos();
    let phase = |a: f64| -theta + 2.0 * (a * s).atan2(1.0 + a * c);
    let phi0: f64 = coefs.iter().step_by(2).map(|&a| phase(a)).sum();
    let phi1: f64 = coefs.iter().skip(1).step_by(2).map(|&a| phase(a)).sum();
    ((phi0 - phi1 + omega) / 2.0).cos().abs()
}

/// The two all-pass branches of a polyphase half-band, each a cascade of
/// first-order sections `(a + z⁻¹)/(1 + a z⁻¹)` running at the low rate.
#[derive(Debug, Clone)]
struct AllpassPair {
    a: [f64; HALF_BAND_COEFS],
    /// previous input and previous output of each section
    state: AllpassState,
}

/// Previous input `x1` and output `y1` of each all-pass section.
#[derive(Debug, Clone, Copy)]
struct AllpassState {
    x1: [f64; HALF_BAND_COEFS],
    y1: [f64; HALF_BAND_COEFS],
}

impl AllpassState {
    /// One sample through section `i`: `y = (a·x + x₁) − a·y₁`, which keeps
    /// the recursion through `y₁` to one multiply and one add.
    #[inline(always)]
    fn section<const I: usize>(&mut self, a: &[f64; HALF_BAND_COEFS], x: f64) -> f64 {
        let (a, x1, y1) = (a[I], &mut self.x1[I], &mut self.y1[I]);
        let y = (a * x + *x1) - a * *y1;
        *x1 = x;
        *y1 = y;
        y
    }

    /// Branch `A0` (sections 0 and 2).
    #[inline(always)]
    fn branch0(&mut self, a: &[f64; HALF_BAND_COEFS], v: f64) -> f64 {
        let t = self.section::<0>(a, v);
        self.section::<2>(a, t)
    }

    /// Branch `A1` (section 1).
    #[inline(always)]
    fn branch1(&mut self, a: &[f64; HALF_BAND_COEFS], v: f64) -> f64 {
        self.section::<1>(a, v)
    }
}

impl AllpassPair {
    fn new(a: [f64; HALF_BAND_COEFS]) -> Self {
        Self {
            a,
            state: AllpassState {
                x1: [0.0; HALF_BAND_COEFS],
                y1: [0.0; HALF_BAND_COEFS],
            },
        }
    }

    fn flush_tiny(&mut self) {
        flush_tiny(self.state.x1.iter_mut().chain(self.state.y1.iter_mut()));
    }
}

/// Sets states smaller than [`FLUSH_BELOW`] to zero.
fn flush_tiny<'a>(states: impl Iterator<Item = &'a mut f64>) {
    for s in states {
        if s.abs() < FLUSH_BELOW {
            *s = 0.0;
        }
    }
}

/// Half-band low-pass and decimation by 2. Output `m` is
/// `½[A0(x_odd)[m] + A1(x_even)[m]]` with `x_odd[m] = x[2m+1]`,
/// `x_even[m] = x[2m]`: it is produced by input `2m+1`.
#[derive(Debug, Clone)]
struct Decimator {
    ap: AllpassPair,
    /// `A1` output of an even input whose odd partner has not arrived yet
    held: f64,
    has_held: bool,
}

impl Decimator {
    fn new(a: [f64; HALF_BAND_COEFS]) -> Self {
        Self {
            ap: AllpassPair::new(a),
            held: 0.0,
            has_held: false,
        }
    }

    /// Writes the decimated samples produced by `x` to the start of `out`
    /// (which must hold `(x.len() + 1) / 2`) and returns their number.
    fn run(&mut self, x: &[f64], out: &mut [f64]) -> usize {
        let a = self.ap.a;
        let mut st = self.ap.state;
        let mut slots = out.iter_mut();
        let mut n = 0;
        let mut rest = x;
        if self.has_held
            && let (Some((&odd, tail)), Some(slot)) = (rest.split_first(), slots.next())
        {
            let y0 = st.branch0(&a, odd);
            *slot = 0.5 * (y0 + self.held);
            n += 1;
            self.has_held = false;
            rest = tail;
        }
        let mut pairs = rest.chunks_exact(2);
        for (pair, slot) in (&mut pairs).zip(slots) {
            if let &[even, odd] = pair {
                let y1 = st.branch1(&a, even);
                let y0 = st.branch0(&a, odd);
                *slot = 0.5 * (y0 + y1);
                n += 1;
            }
        }
        if let &[even] = pairs.remainder() {
            self.held = st.branch1(&a, even);
            self.has_held = true;
        }
        self.ap.state = st;
        n
    }

    fn flush_tiny(&mut self) {
        self.ap.flush_tiny();
        flush_tiny(std::iter::once(&mut self.held));
    }
}

/// 2× interpolation by the polyphase half-band: input `n` gives the outputs
/// `A0(x)[n]` and `A1(x)[n]` (zero-stuffing followed by `2·H(z)`).
#[derive(Debug, Clone)]
struct Interpolator {
    ap: AllpassPair,
}

impl Interpolator {
    /// Writes the two output samples of every input sample to the start of
    /// `out` (which must hold `2·x.len()`) and returns their number.
    fn run(&mut self, x: &[f64], out: &mut [f64]) -> usize {
        let a = self.ap.a;
        let mut st = self.ap.state;
        let mut n = 0;
        for (&v, slot) in x.iter().zip(out.chunks_exact_mut(2)) {
            if let [s0, s1] = slot {
                *s0 = st.branch0(&a, v);
                *s1 = st.branch1(&a, v);
                n += 2;
            }
        }
        self.ap.state = st;
        n
    }
}

/// Up to [`LANES`] bands at one rate: three TPT SVF stages per band, stored
/// lane-wise so that the per-sample loop over lanes vectorises (the
/// recursion runs along time within each lane). Unused lanes have zero
/// coefficients and stay at zero.
#[derive(Debug, Clone)]
struct Group {
    /// Band index of each used lane.
    bands: Vec<usize>,
    /// `2·a1` with `a1 = 1/(1 + g(g+k))`, per stage and lane
    c1: [[f64; LANES]; 3],
    /// `g·a1`
    a2: [[f64; LANES]; 3],
    /// `2·g`, with `g = tan(π f_pole/r)`
    g2: [[f64; LANES]; 3],
    /// band-pass integrator states, pre-multiplied by `a1`
    p: [[f64; LANES]; 3],
    /// low-pass integrator states
    q: [[f64; LANES]; 3],
    /// Sum of squared (un-scaled) outputs in the current window.
    sum: [f64; LANES],
}

impl Group {
    fn new() -> Self {
        let z = [[0.0; LANES]; 3];
        Self {
            bands: Vec::with_capacity(LANES),
            c1: z,
            a2: z,
            g2: z,
            p: z,
            q: z,
            sum: [0.0; LANES],
        }
    }

    /// Adds band `band` with sections `design` to the next free lane;
    /// returns the lane, or `None` if the group is full.
    fn push(&mut self, band: usize, design: &[Section; 3]) -> Option<usize> {
        let lane = self.bands.len();
        for (s, sec) in design.iter().enumerate() {
            let a1 = 1.0 / (1.0 + sec.g * (sec.g + sec.k));
            *self.c1.get_mut(s)?.get_mut(lane)? = 2.0 * a1;
            *self.a2.get_mut(s)?.get_mut(lane)? = sec.g * a1;
            *self.g2.get_mut(s)?.get_mut(lane)? = 2.0 * sec.g;
        }
        self.bands.push(band);
        Some(lane)
    }

    /// Filters `x` through every lane and accumulates the squared outputs,
    /// with the AVX build of the loop when the CPU has AVX (about 1.5× faster
    /// than the SSE2 baseline, which runs short of registers).
    fn run(&mut self, x: &[f64]) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU supports AVX (checked just above), the only feature
            // `run_avx` enables.
            #[allow(unsafe_code)]
            unsafe {
                self.run_avx(x)
            };
            return;
        }
        self.run_portable(x);
    }

    /// [`Self::run_portable`] compiled for AVX (three-operand and 4-wide
    /// instructions, no FMA): the same IEEE operations in the same order, so
    /// the same bits as the SSE2 build (checked by a unit test).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn run_avx(&mut self, x: &[f64]) {
        self.run_portable(x);
    }

    /// The loop itself, two samples per iteration (which lets the compiler
    /// keep the states in registers without shuffling them).
    #[inline(always)]
    fn run_portable(&mut self, x: &[f64]) {
        let coefs = (&self.c1, &self.a2, &self.g2);
        let (mut p, mut q, mut sum) = (self.p, self.q, self.sum);
        let mut pairs = x.chunks_exact(2);
        for pair in &mut pairs {
            if let &[v0, v1] = pair {
                Self::tick(coefs, &mut p, &mut q, &mut sum, v0);
                Self::tick(coefs, &mut p, &mut q, &mut sum, v1);
            }
        }
        for &v in pairs.remainder() {
            Self::tick(coefs, &mut p, &mut q, &mut sum, v);
        }
        (self.p, self.q, self.sum) = (p, q, sum);
    }

    /// One input sample through the three stages of every lane. The stage
    /// update is Simper's trapezoidal SVF
    /// (`bp = a1·ic1 + a2·(v − ic2)`, `ic1 ← 2bp − ic1`, `ic2 ← ic2 + 2g·bp`)
    /// with the first state kept as `p = a1·ic1`, and `bp` evaluated as
    /// `(p + a2·v) − a2·q` so that the recursion through `q` is four
    /// operations deep instead of five: 8 flops per section.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // fixed-length lane loops vectorise
    #[allow(clippy::type_complexity)]
    fn tick(
        (c1, a2, g2): (&[[f64; LANES]; 3], &[[f64; LANES]; 3], &[[f64; LANES]; 3]),
        p: &mut [[f64; LANES]; 3],
        q: &mut [[f64; LANES]; 3],
        sum: &mut [f64; LANES],
        v: f64,
    ) {
        let mut y = [v; LANES];
        for s in 0..3 {
            for i in 0..LANES {
                let bp = (p[s][i] + a2[s][i] * y[i]) - a2[s][i] * q[s][i];
                p[s][i] = c1[s][i] * bp - p[s][i];
                q[s][i] += g2[s][i] * bp;
                y[i] = bp;
            }
        }
        for i in 0..LANES {
            sum[i] += y[i] * y[i];
        }
    }

    fn flush_tiny(&mut self) {
        flush_tiny(self.p.iter_mut().chain(self.q.iter_mut()).flatten());
    }
}

/// The bands at one rate, with their sample counters.
#[derive(Debug, Clone)]
struct Level {
    groups: Vec<Group>,
    /// Samples of this rate produced since construction.
    produced: u64,
    /// Value of `produced` when the current window started.
    window_start: u64,
}

impl Level {
    fn new() -> Self {
        Self {
            groups: Vec::new(),
            produced: 0,
            window_start: 0,
        }
    }

    /// Adds a band; returns its (group, lane).
    fn push(&mut self, band: usize, design: &[Section; 3]) -> (usize, usize) {
        if let Some(lane) = self.groups.last_mut().and_then(|g| g.push(band, design)) {
            return (self.groups.len() - 1, lane);
        }
        let mut g = Group::new();
        let lane = g.push(band, design).unwrap_or(0);
        self.groups.push(g);
        (self.groups.len() - 1, lane)
    }

    fn run(&mut self, x: &[f64]) {
        for g in &mut self.groups {
            g.run(x);
        }
        self.produced += x.len() as u64;
    }
}

/// Decimation exponent `k` of the rate `fs_hz·2^(−k)` at which a band of
/// centre `centre_hz` runs: `−1` above `0.2·fs_hz`, else the largest `k`
/// (at most [`MAX_DECIMATION_LEVEL`]) with `centre ≤ 0.2·fs·2^−k`.
fn band_level(fs_hz: f64, centre_hz: f64) -> i32 {
    if centre_hz > MAX_CENTRE_PER_BAND_RATE * fs_hz {
        return -1;
    }
    let mut level = 0;
    let mut rate_hz = fs_hz;
    while level < MAX_DECIMATION_LEVEL as i32
        && centre_hz <= MAX_CENTRE_PER_BAND_RATE * rate_hz / 2.0
    {
        rate_hz /= 2.0;
        level += 1;
    }
    level
}

/// `fs_hz·2^(−level)` (exact: scaling by powers of two).
fn level_rate_hz(fs_hz: f64, level: i32) -> f64 {
    fs_hz * 2f64.powi(-level)
}

/// Where a band lives: level −1 (interpolated) or `0..`, group, lane.
#[derive(Debug, Clone, Copy)]
struct Slot {
    level: i32,
    group: usize,
    lane: usize,
}

/// Streaming multirate bank of IEC 61260-1 base-10 one-third-octave
/// band-pass filters (6th-order Butterworth, TPT state-variable sections,
/// each band at 5–10× its centre frequency behind elliptic half-band
/// decimators) accumulating the mean square of every band per window and per
/// record.
#[derive(Debug, Clone)]
pub struct ThirdOctaveBank {
    fs_hz: f64,
    bands: Vec<ThirdOctaveBand>,
    /// Designed sections per band (for `band_response`).
    designs: Vec<[Section; 3]>,
    /// Output gain per band, squared and applied when reading out.
    gain2: Vec<f64>,
    /// Where each band is filtered.
    slots: Vec<Slot>,
    /// Half-band coefficients of the decimators and of the interpolator.
    decimator_coefs: [f64; HALF_BAND_COEFS],
    interpolator_coefs: [f64; HALF_BAND_COEFS],
    /// The interpolator and the bands at `2·fs`, if any band needs them.
    upsampled: Option<(Interpolator, Level)>,
    /// Bands at `fs·2^−k`, index `k` = 0 ..= deepest level used.
    levels: Vec<Level>,
    /// `decimators[k]` takes level `k` to level `k + 1`.
    decimators: Vec<Decimator>,
    /// Work buffers for one chunk at the decimated rates and at `2·fs`.
    buf_a: Vec<f64>,
    buf_b: Vec<f64>,
    buf_up: Vec<f64>,
    /// Sum of squared outputs over all completed windows, per band.
    closed_sum: Vec<f64>,
    window_samples: u64,
    samples: u64,
}

impl ThirdOctaveBank {
    /// Builds the bank for sampling rate `fs_hz` with the bands of
    /// [`third_octave_bands`]`(lo_hz, hi_hz)` whose upper edge
    /// `centre·10^(1/20)` is at most `fs_hz / 2.5`, each band running at
    /// `fs_hz·2^(−k)` with `centre/rate` in `(0.1, 0.2]` (see the module docs).
    ///
    /// Tested from 20 Hz to 10 kHz; callers normally use 0.5–80 Hz.
    ///
    /// # Errors
    /// [`OctaveError::InvalidSampleRate`] if `fs_hz` is not finite and
    /// positive; [`OctaveError::EmptyBandRange`] if no band remains.
    pub fn new(fs_hz: f64, lo_hz: f64, hi_hz: f64) -> Result<Self, OctaveError> {
        if !(fs_hz.is_finite() && fs_hz > 0.0) {
            return Err(OctaveError::InvalidSampleRate { fs_hz });
        }
        let max_upper_hz = fs_hz / MIN_FS_PER_UPPER_EDGE * (1.0 + 1e-9);
        let bands: Vec<ThirdOctaveBand> = third_octave_bands(lo_hz, hi_hz)
            .into_iter()
            .filter(|b| b.centre_hz * BAND_EDGE_RATIO <= max_upper_hz)
            .collect();
        if bands.is_empty() {
            return Err(OctaveError::EmptyBandRange {
                lo_hz,
                hi_hz,
                fs_hz,
            });
        }
        let band_levels: Vec<i32> = bands
            .iter()
            .map(|b| band_level(fs_hz, b.centre_hz))
            .collect();
        let (designs, gain2): (Vec<[Section; 3]>, Vec<f64>) = bands
            .iter()
            .zip(&band_levels)
            .map(|(b, &k)| {
                let (d, g) = design_band(level_rate_hz(fs_hz, k), b.centre_hz);
                (d, g * g)
            })
            .unzip();
        let deepest = band_levels.iter().copied().max().unwrap_or(0).max(0);
        let mut levels: Vec<Level> = (0..=deepest).map(|_| Level::new()).collect();
        let mut up_level = Level::new();
        let mut slots = Vec::with_capacity(bands.len());
        for (i, (&k, design)) in band_levels.iter().zip(&designs).enumerate() {
            let level = match usize::try_from(k) {
                Ok(k) => levels.get_mut(k),
                Err(_) => Some(&mut up_level),
            };
            let (group, lane) = level.map_or((0, 0), |l| l.push(i, design));
            slots.push(Slot {
                level: k,
                group,
                lane,
            });
        }
        let decimator_coefs = half_band_coefs(DECIMATOR_PASS_EDGE);
        let interpolator_coefs = half_band_coefs(INTERPOLATOR_PASS_EDGE);
        let upsampled = (!up_level.groups.is_empty()).then(|| {
            (
                Interpolator {
                    ap: AllpassPair::new(interpolator_coefs),
                },
                up_level,
            )
        });
        let decimators = (0..deepest)
            .map(|_| Decimator::new(decimator_coefs))
            .collect();
        let n = bands.len();
        Ok(Self {
            fs_hz,
            bands,
            designs,
            gain2,
            slots,
            decimator_coefs,
            interpolator_coefs,
            upsampled,
            levels,
            decimators,
            buf_a: vec![0.0; CHUNK_LEN / 2 + 1],
            buf_b: vec![0.0; CHUNK_LEN / 2 + 1],
            buf_up: vec![0.0; 2 * CHUNK_LEN],
            closed_sum: vec![0.0; n],
            window_samples: 0,
            samples: 0,
        })
    }

    /// The bands of the bank, lowest first; all per-band vectors use this order.
    pub fn bands(&self) -> &[ThirdOctaveBand] {
        &self.bands
    }

    /// Sampling rate the bank was designed for.
    pub fn fs_hz(&self) -> f64 {
        self.fs_hz
    }

    /// Rate at which band `band_index` is filtered, `fs_hz·2^(−k)` with
    /// `k ≥ −1` (NaN for an index out of range).
    pub fn band_fs_hz(&self, band_index: usize) -> f64 {
        self.slots
            .get(band_index)
            .map_or(f64::NAN, |s| level_rate_hz(self.fs_hz, s.level))
    }

    /// Filters a block of samples (any length, including 0), carrying the
    /// filter states and accumulators over to the next call.
    pub fn process(&mut self, x: &[f64]) {
        let mut rest = x;
        while !rest.is_empty() {
            // Run up to the next flush point, counted from the record start.
            let to_flush = FLUSH_EVERY - self.samples % FLUSH_EVERY;
            let take = usize::try_from(to_flush).map_or(rest.len(), |t| t.min(rest.len()));
            let Some((head, tail)) = rest.split_at_checked(take) else {
                break;
            };
            self.run_chunk(head);
            self.samples += head.len() as u64;
            if self.samples.is_multiple_of(FLUSH_EVERY) {
                self.flush_tiny();
            }
            rest = tail;
        }
        self.window_samples += x.len() as u64;
    }

    /// Filters at most [`CHUNK_LEN`] input samples through every stage.
    fn run_chunk(&mut self, x: &[f64]) {
        if let Some((interp, level)) = self.upsampled.as_mut() {
            let n = interp.run(x, &mut self.buf_up);
            level.run(self.buf_up.get(..n).unwrap_or_default());
        }
        let mut src = std::mem::take(&mut self.buf_a);
        let mut dst = std::mem::take(&mut self.buf_b);
        let mut src_len = 0;
        for (k, level) in self.levels.iter_mut().enumerate() {
            let input: &[f64] = if k == 0 {
                x
            } else {
                src.get(..src_len).unwrap_or_default()
            };
            level.run(input);
            if let Some(dec) = self.decimators.get_mut(k) {
                src_len = dec.run(input, &mut dst);
                std::mem::swap(&mut src, &mut dst);
            }
        }
        self.buf_a = src;
        self.buf_b = dst;
    }

    fn flush_tiny(&mut self) {
        let up = self.upsampled.iter_mut().flat_map(|(interp, level)| {
            interp.ap.flush_tiny();
            level.groups.iter_mut()
        });
        for g in up.chain(self.levels.iter_mut().flat_map(|l| l.groups.iter_mut())) {
            g.flush_tiny();
        }
        for d in &mut self.decimators {
            d.flush_tiny();
        }
    }

    fn level(&self, k: i32) -> Option<&Level> {
        match usize::try_from(k) {
            Ok(k) => self.levels.get(k),
            Err(_) => self.upsampled.as_ref().map(|(_, l)| l),
        }
    }

    /// (samples produced since construction, samples in the open window,
    /// open-window sum of squares) of band `i`.
    fn band_state(&self, i: usize) -> (u64, u64, f64) {
        let Some(slot) = self.slots.get(i) else {
            return (0, 0, 0.0);
        };
        let Some(level) = self.level(slot.level) else {
            return (0, 0, 0.0);
        };
        let sum = level
            .groups
            .get(slot.group)
            .and_then(|g| g.sum.get(slot.lane))
            .copied()
            .unwrap_or(0.0);
        (level.produced, level.produced - level.window_start, sum)
    }

    /// Band r.m.s. (input units, e.g. m/s²) over the samples processed since
    /// the previous call (or since construction), then starts a new window.
    /// Each band averages the samples of its own rate produced by the
    /// window's input samples ([`Self::band_window_samples`]); a band with
    /// none of them — every band of a window without input samples — reads
    /// NaN.
    pub fn take_window(&mut self) -> Vec<f64> {
        let states: Vec<(u64, u64, f64)> =
            (0..self.bands.len()).map(|i| self.band_state(i)).collect();
        let rms = states
            .iter()
            .zip(&self.gain2)
            .map(|(&(_, n, sum), &g2)| {
                if n == 0 {
                    f64::NAN
                } else {
                    (g2 * sum / n as f64).sqrt()
                }
            })
            .collect();
        for (c, &(_, _, sum)) in self.closed_sum.iter_mut().zip(&states) {
            *c += sum;
        }
        let up = self.upsampled.iter_mut().map(|(_, l)| l);
        for level in up.chain(self.levels.iter_mut()) {
            for g in &mut level.groups {
                g.sum = [0.0; LANES];
            }
            level.window_start = level.produced;
        }
        self.window_samples = 0;
        rms
    }

    /// Band r.m.s. over every band-rate sample produced so far (all windows,
    /// including the open one). NaN for a band that has produced no sample.
    pub fn record_rms(&self) -> Vec<f64> {
        (0..self.bands.len())
            .zip(&self.closed_sum)
            .zip(&self.gain2)
            .map(|((i, &closed), &g2)| {
                let (n, _, sum) = self.band_state(i);
                if n == 0 {
                    f64::NAN
                } else {
                    (g2 * (closed + sum) / n as f64).sqrt()
                }
            })
            .collect()
    }

    /// Number of input samples processed since construction.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Number of input samples in the current (open) window.
    pub fn window_samples(&self) -> u64 {
        self.window_samples
    }

    /// Per band, the number of samples of its own rate in the current (open)
    /// window: the weights of that window in [`Self::record_rms`].
    pub fn band_window_samples(&self) -> Vec<u64> {
        (0..self.bands.len())
            .map(|i| self.band_state(i).1)
            .collect()
    }

    /// Per band, the number of samples of its own rate produced since
    /// construction (`⌊samples/2^k⌋` at `fs·2^−k`, `2·samples` at `2·fs`).
    pub fn band_samples(&self) -> Vec<u64> {
        (0..self.bands.len())
            .map(|i| self.band_state(i).0)
            .collect()
    }

    /// Designed magnitude of the complete chain of band `band_index` at the
    /// input frequency `f_hz`: the half-band decimators (or the
    /// interpolator) and the band-pass, each evaluated on its own rate's unit
    /// circle (≈ 1 at the centre, 1/√2 at the band edges). Aliasing and
    /// imaging are ignored: this is the equivalent linear filter, also the
    /// exact steady gain of a single sine in a decimated band; an interpolated
    /// band (`band_fs_hz = 2·fs_hz`) also receives the image at `fs − f_hz`,
    /// with gain `band_response(i, fs − f_hz)`. NaN for an index out of range
    /// or a non-finite frequency.
    pub fn band_response(&self, band_index: usize, f_hz: f64) -> f64 {
        let (Some(d), Some(g2), Some(slot)) = (
            self.designs.get(band_index),
            self.gain2.get(band_index),
            self.slots.get(band_index),
        ) else {
            return f64::NAN;
        };
        if !f_hz.is_finite() {
            return f64::NAN;
        }
        let rate_hz = level_rate_hz(self.fs_hz, slot.level);
        let omega = (PI * f_hz / rate_hz).tan().abs();
        let band = g2.sqrt() * d.iter().map(|s| s.response(omega)).product::<f64>();
        let chain: f64 = if slot.level < 0 {
            half_band_response(&self.interpolator_coefs, f_hz / rate_hz)
        } else {
            (0..slot.level)
                .map(|j| {
                    half_band_response(&self.decimator_coefs, f_hz / level_rate_hz(self.fs_hz, j))
                })
                .product()
        };
        band * chain
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    /// xorshift64* generator for reproducible noise.
    struct Rng(u64);
    impl Rng {
        fn next_u64(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
        }
        /// Uniform in [0, 1).
        fn uniform(&mut self) -> f64 {
            (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
        }
        /// Zero-mean uniform noise with standard deviation `sigma`.
        fn noise(&mut self, sigma: f64) -> f64 {
            (2.0 * self.uniform() - 1.0) * 3f64.sqrt() * sigma
        }
        fn below(&mut self, n: u64) -> u64 {
            self.next_u64() % n
        }
    }

    fn db(x: f64) -> f64 {
        20.0 * x.log10()
    }

    fn sine(a: f64, f_hz: f64, fs_hz: f64, n: usize, offset: f64) -> Vec<f64> {
        (0..n)
            .map(|i| offset + a * (2.0 * PI * f_hz * i as f64 / fs_hz).sin())
            .collect()
    }

    /// Decimation exponent `k` of band `i` (`band_fs = fs·2^−k`), checking
    /// that the rate is exactly of that form.
    fn level_of(bank: &ThirdOctaveBank, i: usize) -> i32 {
        let ratio = bank.fs_hz() / bank.band_fs_hz(i);
        let k = ratio.log2().round() as i32;
        assert_eq!(bank.band_fs_hz(i), bank.fs_hz() * 2f64.powi(-k));
        k
    }

    /// Steady power gain of a sine at `f_hz` into band `i`: the designed
    /// response, plus the image at `fs − f` for a band run at `2·fs`.
    fn power_gain(bank: &ThirdOctaveBank, i: usize, f_hz: f64) -> f64 {
        let h = bank.band_response(i, f_hz);
        if level_of(bank, i) < 0 {
            h * h + bank.band_response(i, bank.fs_hz() - f_hz).powi(2)
        } else {
            h * h
        }
    }

    /// Settles for ~40 periods, then returns the r.m.s. over 20–80 periods.
    /// Band 0 runs at `fs/step`; the measurement spans `M·step` input
    /// samples, i.e. `M` band-rate samples (`2M·step` at `2·fs`), with `M`
    /// chosen for the smallest `|sin(M·θ)|`, `θ = 2π f·step/fs`: the residual
    /// of the mean of sin² over `M` samples is `sin(Mθ)/(M·sin θ)·cos(…)`.
    fn steady_rms(bank: &mut ThirdOctaveBank, a: f64, f_hz: f64, offset: f64) -> Vec<f64> {
        let fs = bank.fs_hz();
        let step = (fs / bank.band_fs_hz(0)).max(1.0).round() as usize;
        let per = fs / f_hz / step as f64; // period in band-rate samples
        let settle = (40.0 * per).round() as usize * step;
        let theta = 2.0 * PI / per;
        let lo = (20.0 * per).ceil() as usize;
        let m = (lo..=4 * lo)
            .min_by(|&a, &b| {
                (a as f64 * theta)
                    .sin()
                    .abs()
                    .total_cmp(&(b as f64 * theta).sin().abs())
            })
            .unwrap_or(lo);
        let x = sine(a, f_hz, fs, settle + m * step, offset);
        bank.process(&x[..settle]);
        bank.take_window();
        bank.process(&x[settle..]);
        bank.take_window()
    }

    #[test]
    fn centre_sine_reads_a_over_root2() {
        let a = 1.7;
        let mut worst: f64 = 0.0;
        for fs in [250.0, 1000.0, 5000.0] {
            let full = ThirdOctaveBank::new(fs, 0.5, 80.0).unwrap();
            assert_eq!(full.bands().len(), 23);
            for band in full.bands() {
                let mut one = ThirdOctaveBank::new(fs, band.centre_hz, band.centre_hz).unwrap();
                assert_eq!(one.bands(), &[*band]);
                let err = db(steady_rms(&mut one, a, band.centre_hz, 0.0)[0] / (a / 2f64.sqrt()));
                assert!(
                    err.abs() < 0.1,
                    "fs {fs} band {} err {err} dB",
                    band.nominal_hz
                );
                worst = worst.max(err.abs());
            }
        }
        eprintln!("centre sine: worst error {worst:.2e} dB");
    }

    #[test]
    fn extreme_low_fc_over_fs_with_gravity_offset() {
        // 0.5 Hz at 10 kHz (fc/fs = 5e-5; 11 half-band stages) plus a
        // 9.81 m/s² offset.
        let fs = 10_000.0;
        let c = 10f64.powf(-0.3); // exact centre of the nominal 0.5 Hz band
        let mut bank = ThirdOctaveBank::new(fs, c, c).unwrap();
        assert_eq!(level_of(&bank, 0), 11);
        let a = 0.01;
        let fc = bank.bands()[0].centre_hz;
        let rms = steady_rms(&mut bank, a, fc, 9.81)[0];
        let err = db(rms / (a / 2f64.sqrt()));
        eprintln!("0.5 Hz @ 10 kHz with 9.81 offset: error {err:.2e} dB");
        assert!(err.abs() < 0.1, "err {err} dB");
        let c = 10f64.powf(1.9);
        let mut top = ThirdOctaveBank::new(fs, c, c).unwrap();
        let fc = top.bands()[0].centre_hz;
        let err = db(steady_rms(&mut top, a, fc, 9.81)[0] / (a / 2f64.sqrt()));
        assert!(err.abs() < 0.1, "err {err} dB");
    }

    #[test]
    fn settling_from_rest() {
        // 1 Hz band at 128 Hz runs at 8 Hz: a 128-sample window holds exactly
        // one period (8 band-rate samples), so its r.m.s. is exact once the
        // transient has gone.
        let mut bank = ThirdOctaveBank::new(128.0, 1.0, 1.0).unwrap();
        assert_eq!(bank.band_fs_hz(0), 8.0);
        let (mut last_01, mut last_001, mut final_db) = (0, 0, f64::NAN);
        for p in 0..70 {
            let x = sine(1.0, 1.0, 128.0, 128 * (p + 1), 0.0);
            bank.process(&x[128 * p..]);
            assert_eq!(bank.band_window_samples(), [8]);
            final_db = db(bank.take_window()[0] * 2f64.sqrt()).abs();
            if final_db > 0.1 {
                last_01 = p + 1;
            }
            if final_db > 0.01 {
                last_001 = p + 1;
            }
        }
        eprintln!(
            "settling: 0.1 dB after {last_01} periods, 0.01 dB after {last_001}, final {final_db:.1e} dB"
        );
        assert!((10..=15).contains(&last_01), "{last_01}");
        assert!((15..=21).contains(&last_001), "{last_001}");
        assert!(final_db < 1e-6, "{final_db}");
    }

    /// Complex product `(a + jb)(c + jd)` on pairs.
    fn cmul(x: (f64, f64), y: (f64, f64)) -> (f64, f64) {
        (x.0 * y.0 - x.1 * y.1, x.0 * y.1 + x.1 * y.0)
    }

    /// `|½[A0(z²) + z⁻¹A1(z²)]|` by direct complex evaluation of the
    /// polyphase transfer function (independent of `half_band_response`).
    fn half_band_direct(coefs: &[f64; HALF_BAND_COEFS], f_norm: f64) -> f64 {
        let w = 2.0 * PI * f_norm;
        let zi1 = ((-w).cos(), (-w).sin());
        let zi2 = cmul(zi1, zi1);
        let mut branch = [(1.0, 0.0), zi1];
        for (i, &a) in coefs.iter().enumerate() {
            let num = (a + zi2.0, zi2.1);
            let den = (1.0 + a * zi2.0, a * zi2.1);
            let d2 = den.0 * den.0 + den.1 * den.1;
            let ratio = cmul(num, (den.0 / d2, -den.1 / d2));
            branch[i % 2] = cmul(branch[i % 2], ratio);
        }
        0.5 * (branch[0].0 + branch[1].0).hypot(branch[0].1 + branch[1].1)
    }

    fn agm(mut a: f64, mut b: f64) -> f64 {
        for _ in 0..40 {
            (a, b) = ((a + b) / 2.0, (a * b).sqrt());
        }
        a
    }

    #[test]
    fn half_band_design_matches_elliptic_theory() {
        let order = (2 * HALF_BAND_COEFS + 1) as f64;
        let mut atts = Vec::new();
        for (edge, min_att) in [(DECIMATOR_PASS_EDGE, 90.0), (INTERPOLATOR_PASS_EDGE, 50.0)] {
            let coefs = half_band_coefs(edge);
            // Exact nome from complete elliptic integrals (AGM):
            // q = exp(−π K'/K), K(κ) = π/(2·agm(1, κ')), K'(κ) = π/(2·agm(1, κ)).
            let kappa = (PI * edge).tan().powi(2);
            let kc = (1.0 - kappa * kappa).sqrt();
            let q = (-PI * agm(1.0, kc) / agm(1.0, kappa)).exp();
            assert!(
                (nome(kappa) / q - 1.0).abs() < 1e-12,
                "{} vs {q}",
                nome(kappa)
            );
            let t = 4.0 * q.powf(order / 2.0);
            let stop_theory = t / (1.0 + t);
            let n = 200_000;
            let (mut stop_max, mut pass_min, mut compl): (f64, f64, f64) = (0.0, 1.0, 0.0);
            for j in 0..=n {
                let f = 0.5 * f64::from(j) / f64::from(n);
                let h = half_band_direct(&coefs, f);
                let mine = half_band_response(&coefs, f);
                assert!((h - mine).abs() < 1e-12, "f {f}: {h} vs {mine}");
                if f >= 0.5 - edge {
                    stop_max = stop_max.max(h * h);
                }
                if f <= edge {
                    pass_min = pass_min.min(h * h);
                }
                // Power complementarity of the all-pass half-band.
                let hc = half_band_direct(&coefs, 0.5 - f);
                compl = compl.max((h * h + hc * hc - 1.0).abs());
            }
            let att = -10.0 * stop_max.log10();
            let theory = -10.0 * stop_theory.log10();
            assert!((att - theory).abs() < 0.05, "{att} vs theory {theory} dB");
            assert!(att > min_att, "{att} dB");
            assert!(pass_min >= 1.0 - stop_theory * 1.001, "{pass_min}");
            assert!(compl < 1e-12, "{compl}");
            assert!((half_band_direct(&coefs, 0.0) - 1.0).abs() < 1e-15);
            atts.push(format!(
                "pass edge {edge:.4}: stop-band {att:.2} dB, pass-band deviation {:.1e} dB",
                -10.0 * pass_min.log10()
            ));
        }
        eprintln!("half-bands: {atts:?}");
    }

    /// IEC 61260-1 normalised frequency for a one-third-octave filter that
    /// corresponds to the octave-band break-point `G^x` (x > 0).
    fn breakpoint(x: f64) -> f64 {
        let g = 10f64.powf(0.3);
        1.0 + (g.powf(1.0 / 6.0) - 1.0) / (g.sqrt() - 1.0) * (g.powf(x) - 1.0)
    }

    /// IEC 61260-1:2014 class 1 acceptance limits, mapped to one-third-octave
    /// bands: (octave exponent x of G^x, max attenuation dB, min attenuation dB).
    const MASK: [(f64, f64, f64); 8] = [
        (0.125, 0.4, -0.3),
        (0.25, 0.6, -0.3),
        (0.375, 1.3, -0.3),
        (0.5, 5.0, 2.0),
        (1.0, f64::INFINITY, 17.5),
        (2.0, f64::INFINITY, 42.0),
        (3.0, f64::INFINITY, 61.0),
        (4.0, f64::INFINITY, 70.0),
    ];

    /// Class 1 minimum attenuation at `ratio = max(f/fm, fm/f)` beyond the
    /// band edge, interpolated linearly in dB against log frequency between
    /// the break-points from `G^0.5` on (70 dB beyond `G^4`); −∞ inside the
    /// band. At least as strict as holding each break-point's limit beyond it.
    fn min_attenuation(ratio: f64) -> f64 {
        let pts = &MASK[3..];
        let mut prev: Option<(f64, f64)> = None;
        for &(x, _, min_att) in pts {
            let r = breakpoint(x);
            if ratio < r {
                return prev.map_or(f64::NEG_INFINITY, |(r0, a0)| {
                    a0 + (min_att - a0) * (ratio / r0).ln() / (r / r0).ln()
                });
            }
            prev = Some((r, min_att));
        }
        70.0
    }

    #[test]
    fn designed_response_edges_butterworth_and_iec_mask() {
        let mut worst_edge: f64 = 0.0;
        let mut worst_formula: f64 = 0.0;
        let mut min_octave_att = f64::INFINITY;
        let mut worst_centre: f64 = 0.0;
        let mut margins = Vec::new();
        for fs in [20.0, 100.0, 250.0, 1000.0, 5000.0, 10_000.0] {
            let bank = ThirdOctaveBank::new(fs, 0.5, 80.0).unwrap();
            let mut fs_margin = (f64::INFINITY, 0.0);
            for (i, band) in bank.bands().iter().enumerate() {
                let fm = band.centre_hz;
                let k = level_of(&bank, i);
                let r = bank.band_fs_hz(i);
                assert!(fm / r > 0.1 && fm / r <= 0.2, "fs {fs} band {fm}: rate {r}");
                let centre_db = 10.0 * power_gain(&bank, i, fm).log10();
                assert!(
                    centre_db.abs() < 0.01,
                    "fs {fs} band {fm}: {centre_db} dB at centre"
                );
                worst_centre = worst_centre.max(centre_db.abs());
                let (f1, f2) = (fm * 10f64.powf(-0.05), fm * 10f64.powf(0.05));
                for fe in [f1, f2] {
                    let e = db(bank.band_response(i, fe)) + 10.0 * 2f64.log10();
                    assert!(e.abs() < 0.1, "edge {fe} Hz: {e} dB from -3.01");
                    worst_edge = worst_edge.max(e.abs());
                }
                // Independent product: analog Butterworth band-pass at the
                // warped frequency of the band's rate, times the half-band
                // stages evaluated directly at their rates.
                let warp = |f: f64| (PI * f / r).tan().abs();
                let (w1, w2) = (warp(f1), warp(f2));
                let dec = half_band_coefs(DECIMATOR_PASS_EDGE);
                let up = half_band_coefs(INTERPOLATOR_PASS_EDGE);
                for j in 1..400 {
                    let f = fs / 2.0 * f64::from(j) / 400.0;
                    let w = warp(f);
                    let x = (w * w - w1 * w2) / ((w2 - w1) * w);
                    let mut h = 1.0 / (1.0 + x.powi(6)).sqrt();
                    if k < 0 {
                        h *= half_band_direct(&up, f / r);
                    }
                    for s in 0..k {
                        h *= half_band_direct(&dec, f / (fs * 2f64.powi(-s)));
                    }
                    // Relative to 1e-9 down to −100 dB; below that, sums of
                    // unit-modulus all-pass outputs that nearly cancel carry
                    // ~1e-15 absolute rounding in either evaluation.
                    let got = bank.band_response(i, f);
                    let rel = (got - h).abs() / h.max(1e-5);
                    assert!(rel < 1e-9, "fs {fs} band {fm} f {f}: {got} vs {h}");
                    worst_formula = worst_formula.max(rel);
                }
                // IEC 61260-1 class 1 mask at the break-points, both sides,
                // below Nyquist (images included for bands at 2·fs).
                let mut margin = f64::INFINITY;
                for &(x, max_att, min_att) in &MASK {
                    let ratio = breakpoint(x);
                    for f in [fm * ratio, fm / ratio] {
                        if f >= fs / 2.0 {
                            continue;
                        }
                        let att = -10.0 * power_gain(&bank, i, f).log10();
                        assert!(att <= max_att, "fs {fs} band {fm} Ω {ratio}: {att} dB");
                        assert!(att >= min_att, "fs {fs} band {fm} Ω {ratio}: {att} dB");
                        if x >= 1.0 {
                            margin = margin.min(att - min_att);
                        }
                    }
                }
                // Dense grid up to the input Nyquist frequency: fine
                // log-spaced points from fm/100 to 4·r (where the band and
                // the last half-band stages shape the response) and coarser
                // ones beyond, where only the ≥ 90 dB stop-bands of the
                // earlier stages remain. Aliasing through the decimators is
                // included (the responses are periodic); images too.
                let top = fs / 2.0 * (1.0 - 1e-9);
                let mid = (4.0 * r).min(top);
                let grid = (0..6000)
                    .map(|j| fm / 100.0 * (mid / (fm / 100.0)).powf(f64::from(j) / 5999.0))
                    .chain((1..1500).map(|j| mid * (top / mid).powf(f64::from(j) / 1499.0)));
                for f in grid {
                    let ratio = (f / fm).max(fm / f);
                    let need = min_attenuation(ratio);
                    if need.is_finite() {
                        let att = -10.0 * power_gain(&bank, i, f).log10();
                        assert!(att >= need, "fs {fs} band {fm} f {f}: {att} < {need} dB");
                        if ratio >= breakpoint(1.0) {
                            margin = margin.min(att - need);
                        }
                    }
                }
                if margin < fs_margin.0 {
                    fs_margin = (margin, band.nominal_hz);
                }
                // One octave from the centre: analog Butterworth gives
                // 10·log10(1 + (Qr·1.5)^6) ≈ 48.8 dB, above the ≥ 42 dB that
                // applies beyond the G^2 point.
                let qr = 1.0 / (10f64.powf(0.05) - 10f64.powf(-0.05));
                let analog = 10.0 * (1.0 + (qr * 1.5).powi(6)).log10();
                for f in [2.0 * fm, fm / 2.0] {
                    if f >= fs / 2.0 {
                        continue;
                    }
                    let att = -10.0 * power_gain(&bank, i, f).log10();
                    assert!(att >= 42.0, "fs {fs} band {fm} f {f}: {att} dB");
                    min_octave_att = min_octave_att.min(att);
                    assert!(att > analog - 3.0, "{att} vs analog {analog}");
                }
            }
            margins.push(format!(
                "{fs} Hz: {} bands pass, least stop-band margin {:.2} dB ({} Hz band)",
                bank.bands().len(),
                fs_margin.0,
                fs_margin.1
            ));
        }
        eprintln!(
            "centre |H| worst {worst_centre:.1e} dB; edges: worst |err| {worst_edge:.1e} dB; \
             formula rel err {worst_formula:.1e}; min attenuation at fm·2^±1 {min_octave_att:.1} dB; \
             class-1 margins: {margins:?}"
        );
    }

    #[test]
    fn time_domain_matches_band_response_off_centre() {
        let mut worst: f64 = 0.0;
        for (fs, step) in [(1000.0, 4), (250.0, 2)] {
            let bank = ThirdOctaveBank::new(fs, 0.5, 80.0).unwrap();
            let n = bank.bands().len();
            let picks = (0..n).step_by(step).chain(n - 3..n);
            for i in picks {
                let band = bank.bands()[i];
                for r in [BAND_EDGE_RATIO, breakpoint(1.0)] {
                    for f in [band.centre_hz * r, band.centre_hz / r] {
                        if f >= fs / 2.0 {
                            continue;
                        }
                        let mut one =
                            ThirdOctaveBank::new(fs, band.centre_hz, band.centre_hz).unwrap();
                        let got = steady_rms(&mut one, 1.0, f, 0.0)[0] * 2f64.sqrt();
                        let want = power_gain(&bank, i, f).sqrt();
                        let e = db(got / want);
                        assert!(
                            e.abs() < 0.05,
                            "fs {fs} band {} f {f}: {e} dB",
                            band.nominal_hz
                        );
                        worst = worst.max(e.abs());
                    }
                }
            }
        }
        eprintln!("time domain vs band_response: worst {worst:.1e} dB");
    }

    /// `σ²·(2/fs)·∫ |H|² df` by Simpson's rule, to `fs/2` (to `fs` for a
    /// band at `2·fs`, whose images add power).
    fn noise_ms(bank: &ThirdOctaveBank, i: usize, var: f64) -> f64 {
        let n = 1 << 15;
        let top = if level_of(bank, i) < 0 { 1.0 } else { 0.5 };
        let h = bank.fs_hz() * top / f64::from(n);
        let mut s = 0.0;
        for j in 0..=n {
            let w = if j == 0 || j == n {
                1.0
            } else if j % 2 == 1 {
                4.0
            } else {
                2.0
            };
            s += w * bank.band_response(i, h * f64::from(j)).powi(2);
        }
        var * 2.0 / bank.fs_hz() * s * h / 3.0
    }

    #[test]
    fn white_noise_band_power() {
        let sigma = 0.7;
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        let (mut worst_ideal, mut worst_exact): (f64, f64) = (0.0, 0.0);
        for (fs, lo, hi) in [(20.0, 0.5, 6.3), (250.0, 8.0, 80.0), (1000.0, 20.0, 80.0)] {
            let mut bank = ThirdOctaveBank::new(fs, lo, hi).unwrap();
            let x: Vec<f64> = (0..1 << 20).map(|_| rng.noise(sigma)).collect();
            bank.process(&x[..4096]);
            bank.take_window();
            bank.process(&x[4096..]);
            let ms: Vec<f64> = bank.take_window().iter().map(|r| r * r).collect();
            for (i, band) in bank.bands().iter().enumerate() {
                let (f1, f2) = (
                    band.centre_hz / BAND_EDGE_RATIO,
                    band.centre_hz * BAND_EDGE_RATIO,
                );
                let ideal = sigma * sigma * 2.0 * (f2 - f1) / fs;
                let exact = noise_ms(&bank, i, sigma * sigma);
                let (ei, ee) = (ms[i] / ideal - 1.0, ms[i] / exact - 1.0);
                assert!(
                    ei.abs() < 0.10,
                    "fs {fs} band {}: {ei} vs ideal",
                    band.nominal_hz
                );
                assert!(
                    ee.abs() < 0.04,
                    "fs {fs} band {}: {ee} vs exact",
                    band.nominal_hz
                );
                worst_ideal = worst_ideal.max(ei.abs());
                worst_exact = worst_exact.max(ee.abs());
            }
        }
        eprintln!("noise: worst vs ideal {worst_ideal:.3}, vs exact ∫|H|² {worst_exact:.3}");
    }

    #[test]
    fn upper_octave_sine_does_not_alias_into_low_bands() {
        // Sines in the upper octaves at 1 kHz, read in the time domain in
        // every band at least two octaves below: 40 Hz; 52.5 Hz, which folds
        // onto the 10 Hz band centre at the 125 → 62.5 Hz decimation; 115 Hz;
        // 490 Hz, which folds onto 10 Hz at the first decimation.
        let fs = 1000.0;
        let (a, ramp, settle, meas) = (1.0, 4000, 60_000, 65_536);
        let mut worst_margin = f64::INFINITY;
        let mut report = Vec::new();
        for f_sine in [40.0, 52.5, 115.0, 490.0] {
            let mut bank = ThirdOctaveBank::new(fs, 0.5, 80.0).unwrap();
            let x: Vec<f64> = (0..ramp + settle + meas)
                .map(|n| {
                    let w = if n < ramp {
                        0.5 - 0.5 * (PI * n as f64 / ramp as f64).cos()
                    } else {
                        1.0
                    };
                    a * w * (2.0 * PI * f_sine * n as f64 / fs).sin()
                })
                .collect();
            bank.process(&x[..ramp + settle]);
            bank.take_window();
            bank.process(&x[ramp + settle..]);
            let rms = bank.take_window();
            let mut min_att = f64::INFINITY;
            for (i, band) in bank.bands().iter().enumerate() {
                let fm = band.centre_hz;
                if fm > f_sine / 4.0 {
                    continue;
                }
                let att = -db(rms[i] / (a / 2f64.sqrt()));
                let need = min_attenuation(f_sine / fm);
                assert!(
                    att >= need,
                    "{f_sine} Hz into band {}: {att} < {need} dB",
                    band.nominal_hz
                );
                worst_margin = worst_margin.min(att - need);
                min_att = min_att.min(att);
                // Where the predicted level is far above the numerical floor,
                // the time domain reproduces the designed (aliased) response.
                let predicted = -db(bank.band_response(i, f_sine));
                if predicted < 140.0 {
                    assert!(
                        (att - predicted).abs() < 1.0,
                        "{f_sine} Hz band {}: {att} vs predicted {predicted} dB",
                        band.nominal_hz
                    );
                }
            }
            report.push((f_sine, min_att));
        }
        eprintln!(
            "alias: least attenuation (sine Hz, dB) in bands ≥ 2 octaves below: {report:.1?}; \
             worst class-1 margin {worst_margin:.1} dB"
        );
    }

    #[test]
    fn avx_and_portable_loops_agree_bit_for_bit() {
        let mut rng = Rng(99);
        let x: Vec<f64> = (0..5001).map(|_| rng.noise(1.0) + 9.81).collect();
        let mut g = Group::new();
        for (lane, fm) in [63.1, 79.4, 100.0].into_iter().enumerate() {
            g.push(lane, &design_band(500.0, fm).0);
        }
        let mut portable = g.clone();
        portable.run_portable(&x);
        let mut dispatched = g.clone();
        dispatched.run(&x); // AVX where available
        let state = |g: &Group| {
            let mut v = bits(g.p.as_flattened());
            v.extend(bits(g.q.as_flattened()));
            v.extend(bits(&g.sum));
            v
        };
        assert_eq!(state(&portable), state(&dispatched));
        assert!(portable.sum.iter().take(3).all(|&s| s > 0.0));
        assert_eq!(portable.sum[3], 0.0); // unused lane
        #[cfg(target_arch = "x86_64")]
        eprintln!("AVX available: {}", std::is_x86_feature_detected!("avx"));
    }

    fn test_signal(n: usize, fs: f64) -> Vec<f64> {
        let mut rng = Rng(12345);
        (0..n)
            .map(|i| {
                let t = i as f64 / fs;
                if (20_000..40_000).contains(&i) {
                    0.0
                } else {
                    rng.noise(0.3) + 9.81 + 0.5 * (2.0 * PI * 3.0 * t).sin()
                }
            })
            .collect()
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn block_invariance_is_bit_exact() {
        let mut rng = Rng(777);
        for fs in [1000.0, 250.0, 10_000.0] {
            let x = test_signal(60_000, fs);
            // One call vs random blocks (including empty ones).
            let mut one = ThirdOctaveBank::new(fs, 0.5, 80.0).unwrap();
            one.process(&x);
            let mut split_fresh = ThirdOctaveBank::new(fs, 0.5, 80.0).unwrap();
            let mut pos = 0;
            while pos < x.len() {
                let len = (rng.below(3000) as usize).min(x.len() - pos);
                split_fresh.process(&x[pos..pos + len]);
                pos += len;
            }
            assert_eq!(split_fresh.samples(), one.samples());
            assert_eq!(split_fresh.band_samples(), one.band_samples());
            assert_eq!(bits(&split_fresh.record_rms()), bits(&one.record_rms()));
            assert_eq!(bits(&split_fresh.take_window()), bits(&one.take_window()));
            // Windows at fixed boundaries: one call per window vs random
            // sub-blocks, some of a single sample.
            let mut a = ThirdOctaveBank::new(fs, 0.5, 80.0).unwrap();
            let mut b = ThirdOctaveBank::new(fs, 0.5, 80.0).unwrap();
            for w in x.chunks(7919) {
                a.process(w);
                let mut p = 0;
                while p < w.len() {
                    let len = if rng.below(4) == 0 {
                        1
                    } else {
                        rng.below(500) as usize
                    }
                    .min(w.len() - p);
                    b.process(&w[p..p + len]);
                    p += len;
                }
                assert_eq!(a.band_window_samples(), b.band_window_samples());
                assert_eq!(bits(&a.take_window()), bits(&b.take_window()));
            }
            assert_eq!(bits(&a.record_rms()), bits(&b.record_rms()));
        }
    }

    #[test]
    fn record_is_count_weighted_mean_of_windows() {
        for fs in [1000.0, 250.0] {
            let x = test_signal(150_000, fs);
            let mut rng = Rng(4242);
            let mut bank = ThirdOctaveBank::new(fs, 0.5, 80.0).unwrap();
            assert!(bank.record_rms().iter().all(|r| r.is_nan()));
            assert!(bank.take_window().iter().all(|r| r.is_nan()));
            let nb = bank.bands().len();
            let levels: Vec<i32> = (0..nb).map(|i| level_of(&bank, i)).collect();
            // Band-rate samples produced by the first `n` input samples.
            let produced =
                |k: i32, n: usize| -> u64 { if k < 0 { 2 * n as u64 } else { (n >> k) as u64 } };
            let mut weighted = vec![0.0; nb];
            let mut counts = vec![0u64; nb];
            let (mut pos, mut nan_seen) = (0, 0);
            while pos < x.len() {
                let len = match rng.below(8) {
                    0 => 0,
                    1 => rng.below(40) as usize,
                    _ => rng.below(9000) as usize,
                }
                .min(x.len() - pos);
                // Split each window into two calls to exercise the counters.
                bank.process(&x[pos..pos + len / 2]);
                bank.process(&x[pos + len / 2..pos + len]);
                assert_eq!(bank.window_samples(), len as u64);
                let per_band = bank.band_window_samples();
                let w = bank.take_window();
                assert_eq!(bank.window_samples(), 0);
                assert!(bank.band_window_samples().iter().all(|&c| c == 0));
                for i in 0..nb {
                    let n = produced(levels[i], pos + len) - produced(levels[i], pos);
                    assert_eq!(per_band[i], n, "band {i} window at {pos}+{len}");
                    if n == 0 {
                        assert!(w[i].is_nan());
                        nan_seen += 1;
                    } else {
                        weighted[i] += n as f64 * w[i] * w[i];
                        counts[i] += n;
                    }
                }
                pos += len;
            }
            assert!(nan_seen > 0);
            assert_eq!(bank.samples(), x.len() as u64);
            let rec = bank.record_rms();
            let mut worst: f64 = 0.0;
            for i in 0..nb {
                assert_eq!(bank.band_samples()[i], counts[i]);
                assert_eq!(counts[i], produced(levels[i], x.len()));
                let want = weighted[i] / counts[i] as f64;
                let rel = (rec[i] * rec[i] - want).abs() / want;
                assert!(rel < 1e-12, "{} vs {want}: {rel}", rec[i] * rec[i]);
                worst = worst.max(rel);
            }
            eprintln!("fs {fs}: record vs count-weighted windows: worst rel {worst:.1e}");
        }
    }

    #[test]
    fn rates_and_errors() {
        // 20 Hz: upper edges must be ≤ 8 Hz → 0.5 … 6.3 Hz.
        let b = ThirdOctaveBank::new(20.0, 0.5, 80.0).unwrap();
        let nominal: Vec<f64> = b.bands().iter().map(|x| x.nominal_hz).collect();
        assert_eq!(
            nominal,
            [
                0.5, 0.63, 0.8, 1.0, 1.25, 1.6, 2.0, 2.5, 3.15, 4.0, 5.0, 6.3
            ]
        );
        for band in b.bands() {
            assert!(band.centre_hz * 10f64.powf(0.05) <= 8.0);
        }
        assert!(10f64.powf(0.9) * 10f64.powf(0.05) > 8.0); // the 8 Hz band is out
        assert!(b.band_response(b.bands().len(), 1.0).is_nan());
        assert!(b.band_response(0, f64::NAN).is_nan());
        assert!(b.band_fs_hz(b.bands().len()).is_nan());
        let top = |fs: f64| {
            ThirdOctaveBank::new(fs, 0.5, 80.0)
                .unwrap()
                .bands()
                .last()
                .unwrap()
                .nominal_hz
        };
        assert_eq!(top(100.0), 31.5);
        assert_eq!(top(250.0), 80.0);
        for fs in [1000.0, 10_000.0] {
            assert_eq!(
                ThirdOctaveBank::new(fs, 0.5, 80.0).unwrap().bands(),
                &third_octave_bands(0.5, 80.0)[..]
            );
        }
        // Every band runs at fs·2^−k with centre/rate in (0.1, 0.2].
        for fs in [20.0, 100.0, 128.0, 250.0, 1000.0, 1024.0, 5000.0, 10_000.0] {
            let bank = ThirdOctaveBank::new(fs, 0.5, 80.0).unwrap();
            for (i, band) in bank.bands().iter().enumerate() {
                let k = level_of(&bank, i);
                assert!(k >= -1);
                let ratio = band.centre_hz / bank.band_fs_hz(i);
                assert!(
                    ratio > 0.1 && ratio <= 0.2,
                    "fs {fs} band {}: {ratio}",
                    band.nominal_hz
                );
            }
        }
        let at_1k = ThirdOctaveBank::new(1000.0, 0.5, 80.0).unwrap();
        let rates: Vec<f64> = (0..23).map(|i| at_1k.band_fs_hz(i)).collect();
        assert_eq!(rates[22], 500.0); // 80 Hz
        assert_eq!(rates[20], 500.0); // 50 Hz
        assert_eq!(rates[19], 250.0); // 40 Hz
        assert_eq!(rates[0], 1000.0 / 256.0); // 0.5 Hz
        let at_250 = ThirdOctaveBank::new(250.0, 0.5, 80.0).unwrap();
        assert_eq!(at_250.band_fs_hz(22), 500.0); // interpolated
        assert_eq!(at_250.band_fs_hz(19), 250.0);
        for fs in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = ThirdOctaveBank::new(fs, 0.5, 80.0).unwrap_err();
            assert!(matches!(e, OctaveError::InvalidSampleRate { .. }), "{fs}");
            assert!(!e.to_string().is_empty());
        }
        for (fs, lo, hi) in [
            (1.0, 0.5, 80.0),
            (1000.0, 80.0, 0.5),
            (1000.0, f64::NAN, 80.0),
            (1000.0, 0.51, 0.6),
        ] {
            let e = ThirdOctaveBank::new(fs, lo, hi).unwrap_err();
            assert!(
                matches!(e, OctaveError::EmptyBandRange { .. }),
                "{fs} {lo} {hi}"
            );
            assert!(e.to_string().contains("band"));
        }
    }

    #[test]
    #[ignore = "timing; run with --release -- --ignored --nocapture"]
    fn timing_ns_per_sample() {
        let mut rng = Rng(1);
        let x: Vec<f64> = (0..1 << 16).map(|_| rng.noise(1.0)).collect();
        for fs in [250.0, 1000.0, 10_000.0] {
            let mut bank = ThirdOctaveBank::new(fs, 0.5, 80.0).unwrap();
            let mut ns = f64::INFINITY;
            for _ in 0..7 {
                let t = std::time::Instant::now();
                for _ in 0..20 {
                    bank.process(&x);
                }
                ns = ns.min(t.elapsed().as_nanos() as f64 / (20 * x.len()) as f64);
            }
            eprintln!(
                "fs {fs} Hz, {} bands: {ns:.1} ns/sample (best of 7; checksum {:.3})",
                bank.bands().len(),
                bank.record_rms().iter().sum::<f64>()
            );
        }
    }
}
