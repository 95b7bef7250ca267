//! Whole-record reference implementations, for verifying the streaming meters (the tests
//! of this crate and of the binary use them) and for users who want to check a result
//! independently: a radix-2 FFT and the exact analog weighting applied in the frequency
//! domain. Not streaming, not fast: `O(n log n)` memory and time over the whole record.

use std::f64::consts::TAU;

use num_complex::Complex64 as Cx;

use crate::weighting::Weighting;

/// In-place iterative radix-2 FFT (`x.len()` a power of two); `inverse` uses e^{+j…} and
/// divides by n.
pub fn fft(x: &mut [Cx], inverse: bool) {
    let n = x.len();
    let mut j = 0;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            x.swap(i, j);
        }
    }
    let sign = if inverse { 1.0 } else { -1.0 };
    let mut len = 2;
    while len <= n {
        let w = Cx::from_polar(1.0, sign * TAU / len as f64);
        for start in (0..n).step_by(len) {
            let mut wk = Cx::ONE;
            for k in 0..len / 2 {
                let u = x[start + k];
                let v = x[start + k + len / 2] * wk;
                x[start + k] = u + v;
                x[start + k + len / 2] = u - v;
                wk *= w;
            }
        }
        len <<= 1;
    }
    if inverse {
        let s = 1.0 / n as f64;
        x.iter_mut().for_each(|v| *v *= s);
    }
}

/// `x` (sampled at `fs_hz`) weighted by the exact analog weighting `w` in the frequency
/// domain: zero-padded to at least four times its length (a power of two) so that the
/// weighting's ringing does not wrap round ([`apply_response`]).
pub fn analog_weighted(w: Weighting, fs_hz: f64, x: &[f64]) -> Vec<f64> {
    let n = (4 * x.len()).max(1).next_power_of_two();
    apply_response(x, fs_hz, n, |f| {
        let (re, im) = w.analog_complex(f.abs());
        Cx::new(re, if f < 0.0 { -im } else { im })
    })
}

/// `x` (sampled at `fs_hz`) through the response `h(f_hz)` in the frequency domain:
/// zero-padded to `n` samples (a power of two, at least `x.len()`), each bin multiplied by
/// `h` at its signed frequency (negative above Nyquist: `h` must give the conjugate there
/// for a real result), transformed back and cut to `x.len()`.
pub fn apply_response(x: &[f64], fs_hz: f64, n: usize, h: impl Fn(f64) -> Cx) -> Vec<f64> {
    let mut buf: Vec<Cx> = x.iter().map(|&v| Cx::new(v, 0.0)).collect();
    buf.resize(n, Cx::new(0.0, 0.0));
    fft(&mut buf, false);
    for (k, v) in buf.iter_mut().enumerate() {
        let f = if k <= n / 2 {
            k as f64
        } else {
            k as f64 - n as f64
        } * fs_hz
            / n as f64;
        *v *= h(f);
    }
    fft(&mut buf, true);
    buf.truncate(x.len());
    buf.into_iter().map(|v| v.re).collect()
}

/// A small deterministic generator for the crate's tests (uniform in [-1, 1)).
#[cfg(test)]
pub(crate) mod test_rng {
    /// Knuth's MMIX linear congruential generator.
    pub(crate) struct Lcg(pub(crate) u64);
    impl Lcg {
        /// The next value, uniform in [-1, 1).
        pub(crate) fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    use crate::reference::test_rng::Lcg;

    #[test]
    fn fft_round_trip() {
        let mut rng = Lcg(3);
        let x: Vec<Cx> = (0..64).map(|_| Cx::new(rng.next(), rng.next())).collect();
        let mut y = x.clone();
        fft(&mut y, false);
        // Against a plain DFT.
        for (k, yk) in y.iter().enumerate() {
            let d: Cx = x
                .iter()
                .enumerate()
                .map(|(i, xi)| xi * Cx::from_polar(1.0, -TAU * (i * k) as f64 / 64.0))
                .sum();
            assert!((d - yk).norm() < 1e-12);
        }
        fft(&mut y, true);
        for (a, b) in x.iter().zip(&y) {
            assert!((a - b).norm() < 1e-14);
        }
    }

    /// A steady sine weighted in the frequency domain has the analog gain of the
    /// weighting at its frequency (away from the record's ends).
    #[test]
    fn analog_weighting_of_a_sine() {
        let fs = 1000.0;
        let f = 8.0;
        let x: Vec<f64> = (0..8000).map(|i| (TAU * f * i as f64 / fs).sin()).collect();
        let y = analog_weighted(Weighting::Wk, fs, &x);
        let mid = &y[3000..5000];
        let rms = (mid.iter().map(|v| v * v).sum::<f64>() / mid.len() as f64).sqrt();
        let want = Weighting::Wk.analog_magnitude(f) / 2f64.sqrt();
        assert!((rms - want).abs() < 1e-3 * want, "{rms} vs {want}");
    }
}
