//! Streaming Welch power spectral density: Hann window, 50 % overlap, each segment's mean
//! removed, with a small radix-2 FFT of its own.
//!
//! Memory is `O(nfft)` whatever the record length: one segment buffer and one accumulator
//! per frequency bin.

use std::f64::consts::PI;

/// Largest FFT length [`default_nfft`] returns.
pub const MAX_DEFAULT_NFFT: usize = 65_536;

/// Smallest FFT length [`Welch::new`] accepts (and [`default_nfft`] returns).
pub const MIN_NFFT: usize = 16;

/// Why a [`Welch`] estimator could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpectrumError {
    /// The sampling rate is not a finite positive number.
    #[error("sampling rate {0} Hz is not a finite positive number")]
    BadRate(f64),
    /// The FFT length is not a power of two of at least [`MIN_NFFT`].
    #[error("FFT length {0} is not a power of two of at least {MIN_NFFT}")]
    BadNfft(usize),
}

/// FFT length for a resolution of at most 0.25 Hz: the next power of two ≥ `4·fs_hz`,
/// at least [`MIN_NFFT`] and at most [`MAX_DEFAULT_NFFT`] (so rates above 16 384 Hz get a
/// coarser resolution). A non-finite or non-positive rate gives [`MIN_NFFT`].
pub fn default_nfft(fs_hz: f64) -> usize {
    if !(fs_hz.is_finite() && fs_hz > 0.0) {
        return MIN_NFFT;
    }
    let want = (4.0 * fs_hz).ceil().min(MAX_DEFAULT_NFFT as f64) as usize;
    want.next_power_of_two().clamp(MIN_NFFT, MAX_DEFAULT_NFFT)
}

/// Streaming Welch PSD estimator.
///
/// Samples are pushed one at a time (or a slice at a time). Every `nfft` samples with a
/// hop of `nfft/2` form a segment: its mean is removed (so gravity or any offset does not
/// leak into the low bins), it is multiplied by a periodic Hann window, transformed, and
/// its squared magnitudes are added up. A trailing partial segment is not used. A segment
/// holding a non-finite sample is skipped and counted ([`Welch::discarded_segments`]).
#[derive(Debug, Clone)]
pub struct Welch {
    fs_hz: f64,
    nfft: usize,
    window: Vec<f64>,
    /// Σ w².
    window_power: f64,
    buf: Vec<f64>,
    fill: usize,
    /// Σ over segments of |X_k|², k = 0..=nfft/2.
    power_sum: Vec<f64>,
    segments: usize,
    discarded: usize,
    fft: RealFft,
    work: Vec<f64>,
    spec: Vec<Complex>,
}

impl Welch {
    /// An estimator for samples at `fs_hz` with segments of `nfft` samples (a power of two
    /// of at least [`MIN_NFFT`]; see [`default_nfft`]).
    pub fn new(fs_hz: f64, nfft: usize) -> Result<Self, SpectrumError> {
        if !(fs_hz.is_finite() && fs_hz > 0.0) {
            return Err(SpectrumError::BadRate(fs_hz));
        }
        if nfft < MIN_NFFT || !nfft.is_power_of_two() {
            return Err(SpectrumError::BadNfft(nfft));
        }
        let window: Vec<f64> = (0..nfft)
            .map(|i| 0.5 - 0.5 * (2.0 * PI * i as f64 / nfft as f64).cos())
            .collect();
        let window_power = window.iter().map(|w| w * w).sum();
        Ok(Self {
            fs_hz,
            nfft,
            window,
            window_power,
            buf: vec![0.0; nfft],
            fill: 0,
            power_sum: vec![0.0; nfft / 2 + 1],
            segments: 0,
            discarded: 0,
            fft: RealFft::new(nfft),
            work: vec![0.0; nfft],
            spec: vec![Complex::ZERO; nfft / 2 + 1],
        })
    }

    /// Adds one sample.
    pub fn push(&mut self, x: f64) {
        self.buf[self.fill] = x;
        self.fill += 1;
        if self.fill == self.nfft {
            self.process_segment();
            let hop = self.nfft / 2;
            self.buf.copy_within(hop.., 0);
            self.fill = self.nfft - hop;
        }
    }

    /// Adds samples in order; the same as pushing them one by one.
    pub fn push_slice(&mut self, xs: &[f64]) {
        for &x in xs {
            self.push(x);
        }
    }

    /// Segments averaged so far.
    pub fn segments(&self) -> usize {
        self.segments
    }

    /// Segments skipped because they held a non-finite sample.
    pub fn discarded_segments(&self) -> usize {
        self.discarded
    }

    /// Sampling rate, Hz.
    pub fn fs_hz(&self) -> f64 {
        self.fs_hz
    }

    /// Segment (FFT) length, samples.
    pub fn nfft(&self) -> usize {
        self.nfft
    }

    /// Number of frequency bins of [`Welch::density`]: `nfft/2 + 1` (0 Hz to Nyquist).
    pub fn bins(&self) -> usize {
        self.nfft / 2 + 1
    }

    /// Bin spacing `fs/nfft`, Hz.
    pub fn df_hz(&self) -> f64 {
        self.fs_hz / self.nfft as f64
    }

    /// Frequency of bin `k`, Hz: `k·fs/nfft`.
    pub fn freq_hz(&self, k: usize) -> f64 {
        k as f64 * self.df_hz()
    }

    /// One-sided PSD, (input unit)²/Hz, bins 0..=nfft/2; all zeros before the first
    /// segment.
    ///
    /// Normalised so that `Σ density·df` equals the mean over segments of
    /// `Σ (x−x̄)²w² / Σ w²`, i.e. the variance for a stationary signal: bins strictly
    /// between 0 and Nyquist are doubled, and each is divided by `fs·Σ w²`. A sine of
    /// amplitude `A` contributes `A²/2`, spread over about `1.5` bins (the Hann window's
    /// equivalent noise bandwidth).
    pub fn density(&self) -> Vec<f64> {
        if self.segments == 0 {
            return vec![0.0; self.bins()];
        }
        let scale = 1.0 / (self.fs_hz * self.window_power * self.segments as f64);
        let last = self.nfft / 2;
        self.power_sum
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let one_sided = if k == 0 || k == last { 1.0 } else { 2.0 };
                p * scale * one_sided
            })
            .collect()
    }

    fn process_segment(&mut self) {
        if self.buf.iter().any(|x| !x.is_finite()) {
            self.discarded += 1;
            return;
        }
        let mean = self.buf.iter().sum::<f64>() / self.nfft as f64;
        for ((w, x), win) in self.work.iter_mut().zip(&self.buf).zip(&self.window) {
            *w = (x - mean) * win;
        }
        self.fft.forward(&self.work, &mut self.spec);
        for (acc, c) in self.power_sum.iter_mut().zip(&self.spec) {
            *acc += c.norm_sqr();
        }
        self.segments += 1;
    }
}

/// A complex number, just what the FFT needs.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Complex {
    re: f64,
    im: f64,
}

impl Complex {
    const ZERO: Self = Self { re: 0.0, im: 0.0 };

    fn new(re: f64, im: f64) -> Self {
        Self { re, im }
    }

    /// e^{−iθ}.
    fn expi_neg(theta: f64) -> Self {
        let (s, c) = theta.sin_cos();
        Self::new(c, -s)
    }

    fn add(self, o: Self) -> Self {
        Self::new(self.re + o.re, self.im + o.im)
    }

    fn sub(self, o: Self) -> Self {
        Self::new(self.re - o.re, self.im - o.im)
    }

    fn mul(self, o: Self) -> Self {
        Self::new(
            self.re * o.re - self.im * o.im,
            self.re * o.im + self.im * o.re,
        )
    }

    fn conj(self) -> Self {
        Self::new(self.re, -self.im)
    }

    fn scale(self, k: f64) -> Self {
        Self::new(self.re * k, self.im * k)
    }

    fn norm_sqr(self) -> f64 {
        self.re * self.re + self.im * self.im
    }
}

/// In-place iterative radix-2 complex FFT, `X_k = Σ x_j e^{−2πi jk/n}`.
#[derive(Debug, Clone)]
struct ComplexFft {
    n: usize,
    /// e^{−2πi j/n}, j < n/2.
    twiddles: Vec<Complex>,
}

impl ComplexFft {
    /// `n` must be a power of two (≥ 1).
    fn new(n: usize) -> Self {
        let twiddles = (0..n / 2)
            .map(|j| Complex::expi_neg(2.0 * PI * j as f64 / n as f64))
            .collect();
        Self { n, twiddles }
    }

    fn forward(&self, data: &mut [Complex]) {
        let n = self.n;
        debug_assert_eq!(data.len(), n);
        if n < 2 {
            return;
        }
        let bits = n.trailing_zeros();
        for i in 0..n {
            let j = i.reverse_bits() >> (usize::BITS - bits);
            if j > i {
                data.swap(i, j);
            }
        }
        let mut len = 2;
        while len <= n {
            let half = len / 2;
            let stride = n / len;
            for start in (0..n).step_by(len) {
                for j in 0..half {
                    let w = self.twiddles[j * stride];
                    let a = data[start + j];
                    let b = data[start + j + half].mul(w);
                    data[start + j] = a.add(b);
                    data[start + j + half] = a.sub(b);
                }
            }
            len *= 2;
        }
    }
}

/// Real-input FFT of even length `n` through one complex FFT of length `n/2`.
#[derive(Debug, Clone)]
struct RealFft {
    n: usize,
    inner: ComplexFft,
    /// e^{−2πi k/n}, k ≤ n/2.
    twiddles: Vec<Complex>,
    packed: Vec<Complex>,
}

impl RealFft {
    /// `n` must be a power of two ≥ 2.
    fn new(n: usize) -> Self {
        let twiddles = (0..=n / 2)
            .map(|k| Complex::expi_neg(2.0 * PI * k as f64 / n as f64))
            .collect();
        Self {
            n,
            inner: ComplexFft::new(n / 2),
            twiddles,
            packed: vec![Complex::ZERO; n / 2],
        }
    }

    /// Bins `0..=n/2` of the DFT of the real `input` (length `n`) into `out`.
    fn forward(&mut self, input: &[f64], out: &mut [Complex]) {
        let h = self.n / 2;
        debug_assert_eq!(input.len(), self.n);
        debug_assert_eq!(out.len(), h + 1);
        for (p, pair) in self.packed.iter_mut().zip(input.chunks_exact(2)) {
            *p = Complex::new(pair[0], pair[1]);
        }
        self.inner.forward(&mut self.packed);
        for (k, o) in out.iter_mut().enumerate() {
            let zk = self.packed[k % h];
            let zc = self.packed[(h - k) % h].conj();
            let even = zk.add(zc).scale(0.5);
            // (zk − zc)/(2i) = −i(zk − zc)/2
            let d = zk.sub(zc);
            let odd = Complex::new(d.im, -d.re).scale(0.5);
            *o = even.add(self.twiddles[k].mul(odd));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::quality::test_rng::Rng;

    fn naive_dft(x: &[f64]) -> Vec<Complex> {
        let n = x.len();
        (0..=n / 2)
            .map(|k| {
                x.iter().enumerate().fold(Complex::ZERO, |acc, (j, &v)| {
                    let w = Complex::expi_neg(2.0 * PI * ((j * k) % n) as f64 / n as f64);
                    acc.add(w.scale(v))
                })
            })
            .collect()
    }

    #[test]
    fn real_fft_matches_naive_dft() {
        let mut rng = Rng(7);
        for n in [2, 4, 8, 16, 64, 256] {
            let x: Vec<f64> = (0..n).map(|_| rng.uniform()).collect();
            let mut fft = RealFft::new(n);
            let mut out = vec![Complex::ZERO; n / 2 + 1];
            fft.forward(&x, &mut out);
            for (a, b) in out.iter().zip(naive_dft(&x)) {
                assert!(a.sub(b).norm_sqr().sqrt() < 1e-12 * n as f64, "n={n}");
            }
        }
    }

    #[test]
    fn complex_fft_of_impulse_and_tone() {
        let n = 32;
        let fft = ComplexFft::new(n);
        let mut d = vec![Complex::ZERO; n];
        d[0] = Complex::new(1.0, 0.0);
        fft.forward(&mut d);
        assert!(
            d.iter()
                .all(|c| c.sub(Complex::new(1.0, 0.0)).norm_sqr() < 1e-28)
        );
        let mut d: Vec<Complex> = (0..n)
            .map(|j| Complex::expi_neg(-2.0 * PI * 3.0 * j as f64 / n as f64))
            .collect();
        fft.forward(&mut d);
        for (k, c) in d.iter().enumerate() {
            let want = if k == 3 { n as f64 } else { 0.0 };
            assert!((c.norm_sqr().sqrt() - want).abs() < 1e-12, "k={k}");
        }
    }

    #[test]
    fn default_nfft_gives_quarter_hertz() {
        for fs in [50.0, 100.0, 128.0, 200.0, 250.0, 300.0, 1000.0] {
            let n = default_nfft(fs);
            assert!(n.is_power_of_two() && n as f64 >= 4.0 * fs);
            assert!(fs / n as f64 <= 0.25);
        }
        assert_eq!(default_nfft(100.0), 512);
        assert_eq!(default_nfft(128.0), 512);
        assert_eq!(default_nfft(1e6), MAX_DEFAULT_NFFT);
        assert_eq!(default_nfft(f64::NAN), MIN_NFFT);
        assert_eq!(default_nfft(1.0), MIN_NFFT);
    }

    #[test]
    fn rejects_bad_parameters() {
        assert_eq!(
            Welch::new(0.0, 256).unwrap_err(),
            SpectrumError::BadRate(0.0)
        );
        assert_eq!(
            Welch::new(100.0, 300).unwrap_err(),
            SpectrumError::BadNfft(300)
        );
        assert_eq!(Welch::new(100.0, 8).unwrap_err(), SpectrumError::BadNfft(8));
    }

    #[test]
    fn counts_segments_with_half_overlap() {
        let mut w = Welch::new(100.0, 64).unwrap();
        w.push_slice(&vec![0.0; 63]);
        assert_eq!(w.segments(), 0);
        assert!(w.density().iter().all(|&d| d == 0.0));
        w.push(0.0);
        assert_eq!(w.segments(), 1);
        w.push_slice(&vec![0.0; 32 * 5 + 31]);
        assert_eq!(w.segments(), 6);
        assert_eq!(w.bins(), 33);
        assert_eq!(w.freq_hz(32), 50.0);
    }

    #[test]
    fn white_noise_density_integrates_to_variance() {
        let fs = 200.0;
        let mut w = Welch::new(fs, 512).unwrap();
        let mut rng = Rng(11);
        // Uniform on [-a, a): variance a²/3. Offset (gravity) must not matter.
        let a = 0.9;
        let n = 200_000;
        for _ in 0..n {
            w.push(9.80665 + a * rng.uniform());
        }
        let d = w.density();
        let total: f64 = d.iter().sum::<f64>() * w.df_hz();
        let var = a * a / 3.0;
        assert!((total / var - 1.0).abs() < 0.02, "{total} vs {var}");
        // Flat at var/(fs/2) away from DC.
        let level = var / (fs / 2.0);
        let mid: f64 = d[20..240].iter().sum::<f64>() / 220.0;
        assert!((mid / level - 1.0).abs() < 0.03, "{mid} vs {level}");
        // Mean removal: no offset left at DC.
        assert!(d[0] < 2.0 * level);
    }

    #[test]
    fn sine_power_and_peak() {
        let fs = 100.0;
        let nfft = 512;
        for (f0, on_bin) in [(100.0 * 20.0 / 512.0, true), (7.3, false)] {
            let mut w = Welch::new(fs, nfft).unwrap();
            let amp = 2.5;
            let xs: Vec<f64> = (0..60_000)
                .map(|i| 9.81 + amp * (2.0 * PI * f0 * i as f64 / fs + 0.4).sin())
                .collect();
            w.push_slice(&xs);
            let d = w.density();
            let total: f64 = d.iter().sum::<f64>() * w.df_hz();
            let want = amp * amp / 2.0;
            assert!(
                (total / want - 1.0).abs() < 0.01,
                "f0={f0}: {total} vs {want}"
            );
            let (kmax, _) = d
                .iter()
                .enumerate()
                .fold((0, f64::MIN), |b, (k, &v)| if v > b.1 { (k, v) } else { b });
            assert!((w.freq_hz(kmax) - f0).abs() <= w.df_hz() / 2.0 + 1e-12);
            if on_bin {
                // Peak = A²/2 / (ENBW·df), ENBW of Hann = 1.5 bins.
                let peak = want / (1.5 * w.df_hz());
                assert!((d[kmax] / peak - 1.0).abs() < 1e-9, "{} vs {peak}", d[kmax]);
            }
        }
    }

    #[test]
    fn skips_segments_with_non_finite_samples() {
        let mut w = Welch::new(100.0, 16).unwrap();
        w.push_slice(&[1.0; 16]);
        w.push(f64::NAN);
        w.push_slice(&[1.0; 40]);
        // Segments end at 16, 24, 32, 40, 48, 56: the NaN (sample 17) is in 24 and 32.
        assert_eq!(w.segments() + w.discarded_segments(), 6);
        assert_eq!(w.discarded_segments(), 2);
        assert!(w.density().iter().all(|d| d.is_finite()));
    }
}
