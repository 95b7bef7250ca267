//! The speed target's reference point in Rust: [`DenseReference`], a port of
//! `benches/c_baseline/dense.c` (a straightforward dense 22 × 22 state update), so that
//! `wheelvib bench` can time it in the same process as the solver. Nothing here is timed;
//! the caller times [`DenseReference::run`].

use crate::kernel::{Madd, Plain};

/// States of the reference update (the paper model's 2 × 11).
pub const STATES: usize = 22;

/// Samples of the road signal and of the output ring buffer (as in the C program).
const RING: usize = 1000;

/// The dense reference update `x[n+1] = Ad x[n] + G0 u[n] + G1 u[n+1]` of the C baseline,
/// with the same recipe: `Ad = 0.9 I` plus uniform noise of ±0.5e-3 from glibc's `rand()`
/// seeded with 1 (ported, so the matrix is the C program's), `G0 = G1 = 1e-3`, both
/// inputs the same road `0.005 sin(0.0125663706 s)` repeating every 1000 samples, and
/// every state written to a 1000-sample output ring buffer.
///
/// The loop is compiled for AVX2 with FMA when the CPU has them, as `gcc -O3
/// -march=native` compiles the C program (gcc 12 contracts the input terms into fused
/// multiply-adds and vectorises the products of the matrix row, adding them in order),
/// else for the baseline target with separate multiply and add. It only updates the
/// state (no links, accelerations or strain): a generous baseline.
///
/// ```
/// use wheelvib_solver::reference::DenseReference;
/// let mut r = DenseReference::new();
/// let checksum = r.run(10_000);
/// assert!(checksum.is_finite());
/// assert_eq!(r.samples_done(), 10_000);
/// ```
#[derive(Clone, Debug)]
pub struct DenseReference {
    ad: [[f64; STATES]; STATES],
    g0: [[f64; 2]; STATES],
    g1: [[f64; 2]; STATES],
    x: [f64; STATES],
    u0: f64,
    s: u64,
    road: Vec<f64>,
    out: Vec<f64>,
    fused: bool,
}

impl Default for DenseReference {
    fn default() -> Self {
        Self::new()
    }
}

/// glibc's `rand()` after `srand(seed)` (the additive feedback generator `TYPE_3`: degree
/// 31, separation 3, seeded by the Park–Miller generator, 310 outputs discarded),
/// returning values in `0..=RAND_MAX` (2^31 − 1).
struct GlibcRand {
    r: Vec<u32>,
}

impl GlibcRand {
    const RAND_MAX: f64 = 2_147_483_647.0;

    fn new(seed: u32) -> Self {
        let mut r = Vec::with_capacity(344 + 1024);
        let seed = if seed == 0 { 1 } else { seed };
        r.push(seed);
        for i in 1..31 {
            // 16807 r mod (2^31 − 1) without overflow (Schrage), as glibc computes it.
            let prev = i64::from(r[i - 1] as i32);
            let (hi, lo) = (prev / 127_773, prev % 127_773);
            let mut word = 16_807 * lo - 2_836 * hi;
            if word < 0 {
                word += 2_147_483_647;
            }
            r.push(word as u32);
        }
        for i in 31..34 {
            r.push(r[i - 31]);
        }
        for i in 34..344 {
            r.push(r[i - 31].wrapping_add(r[i - 3]));
        }
        Self { r }
    }

    fn next(&mut self) -> u32 {
        let i = self.r.len();
        let v = self.r[i - 31].wrapping_add(self.r[i - 3]);
        self.r.push(v);
        v >> 1
    }
}

impl DenseReference {
    /// The C program's matrices, state zero, no samples run.
    pub fn new() -> Self {
        let mut rng = GlibcRand::new(1);
        let mut ad = [[0.0; STATES]; STATES];
        for (i, row) in ad.iter_mut().enumerate() {
            for (j, a) in row.iter_mut().enumerate() {
                let diag = if i == j { 0.9 } else { 0.0 };
                *a = diag + 1e-3 * (f64::from(rng.next()) / GlibcRand::RAND_MAX - 0.5);
            }
        }
        let road = (0..RING)
            .map(|s| 0.005 * (0.0125663706 * s as f64).sin())
            .collect();
        Self {
            ad,
            g0: [[1e-3; 2]; STATES],
            g1: [[1e-3; 2]; STATES],
            x: [0.0; STATES],
            u0: 0.0,
            s: 0,
            road,
            out: vec![0.0; STATES * RING],
            fused: Self::fma_available(),
        }
    }

    #[cfg(target_arch = "x86_64")]
    fn fma_available() -> bool {
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
    }

    #[cfg(not(target_arch = "x86_64"))]
    fn fma_available() -> bool {
        false
    }

    /// The build of the loop: "avx2" (AVX2 with FMA) or "portable".
    pub fn simd_level(&self) -> &'static str {
        if self.fused { "avx2" } else { "portable" }
    }

    /// Runs `samples` more samples; returns the checksum the C program prints (element 123
    /// of the output ring buffer).
    #[allow(unsafe_code)]
    pub fn run(&mut self, samples: u64) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if self.fused {
            // SAFETY: `fused` is true only when `is_x86_feature_detected!` confirmed AVX2
            // and FMA, the features `run_fma` enables.
            unsafe { self.run_fma(samples) };
            return self.checksum();
        }
        self.run_generic::<Plain>(samples);
        self.checksum()
    }

    /// Samples run so far.
    pub fn samples_done(&self) -> u64 {
        self.s
    }

    /// The state after the last sample.
    pub fn state(&self) -> &[f64; STATES] {
        &self.x
    }

    fn checksum(&self) -> f64 {
        self.out.get(123).copied().unwrap_or(f64::NAN)
    }

    /// The C loop as gcc 12 compiles it with `-O3 -march=native`: the state in registers
    /// for the sample, each row's products of `Ad` and the state four at a time in vectors,
    /// added to the (fused) input terms one by one in order. Bit for bit what
    /// [`DenseReference::run_generic`] gives with fused input terms.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[allow(unsafe_code)]
    fn run_fma(&mut self, samples: u64) {
        use std::arch::x86_64::{
            __m128d, __m256d, _mm_cvtsd_f64, _mm_loadu_pd, _mm_mul_pd, _mm_unpackhi_pd,
            _mm256_castpd256_pd128, _mm256_extractf128_pd, _mm256_loadu_pd, _mm256_mul_pd,
        };
        // The 22 states: five vectors of four, then two.
        const QUADS: usize = STATES / 4;
        let add2 = |acc: f64, p: __m128d| {
            let acc = acc + _mm_cvtsd_f64(p);
            acc + _mm_cvtsd_f64(_mm_unpackhi_pd(p, p))
        };
        let (ad, g0, g1) = (&self.ad, &self.g0, &self.g1);
        let road = &self.road[..RING];
        let out = &mut self.out[..STATES * RING];
        let mut x = self.x;
        let mut nx = [0.0; STATES];
        let mut u0 = self.u0;
        let end = self.s + samples;
        let mut s = self.s;
        while s < end {
            let at = (s % RING as u64) as usize;
            let u1 = road[at];
            // SAFETY: `4q + 4 ≤ 20` and `20 + 2 = 22` elements of the 22-element state.
            let xq: [__m256d; QUADS] =
                std::array::from_fn(|q| unsafe { _mm256_loadu_pd(x.as_ptr().add(4 * q)) });
            // SAFETY: as above.
            let xt = unsafe { _mm_loadu_pd(x.as_ptr().add(4 * QUADS)) };
            for i in 0..STATES {
                let acc = g0[i][1].mul_add(u0, g0[i][0] * u0);
                let acc = g1[i][0].mul_add(u1, acc);
                let mut acc = g1[i][1].mul_add(u1, acc);
                let row = &ad[i];
                for (q, xv) in xq.iter().enumerate() {
                    // SAFETY: elements `4q..4q + 4` of the 22-element row.
                    let p = _mm256_mul_pd(unsafe { _mm256_loadu_pd(row.as_ptr().add(4 * q)) }, *xv);
                    acc = add2(acc, _mm256_castpd256_pd128(p));
                    acc = add2(acc, _mm256_extractf128_pd::<1>(p));
                }
                // SAFETY: elements 20 and 21 of the row.
                let p = _mm_mul_pd(unsafe { _mm_loadu_pd(row.as_ptr().add(4 * QUADS)) }, xt);
                nx[i] = add2(acc, p);
            }
            x = nx;
            out[at * STATES..(at + 1) * STATES].copy_from_slice(&nx);
            u0 = u1;
            s += 1;
        }
        self.x = x;
        self.u0 = u0;
        self.s = s;
    }

    /// The C loop (the portable build; with `crate::kernel::Fused` the reference for
    /// [`DenseReference::run_fma`]): per sample and state, the input terms left to right (multiply-adds,
    /// fused or not as `M`: gcc contracts them), then the row of `Ad` times the state added
    /// term by term, each product rounded on its own (gcc vectorises those products and
    /// keeps the additions in order, so it does not fuse them).
    #[inline(always)]
    fn run_generic<M: Madd>(&mut self, samples: u64) {
        let (ad, g0, g1) = (&self.ad, &self.g0, &self.g1);
        let road = &self.road[..RING];
        let out = &mut self.out[..STATES * RING];
        let mut x = self.x;
        let mut nx = [0.0; STATES];
        let mut u0 = self.u0;
        let end = self.s + samples;
        let mut s = self.s;
        while s < end {
            let at = (s % RING as u64) as usize;
            let u1 = road[at];
            for i in 0..STATES {
                let acc = M::madd(g0[i][1], u0, g0[i][0] * u0);
                let acc = M::madd(g1[i][0], u1, acc);
                let mut acc = M::madd(g1[i][1], u1, acc);
                for j in 0..STATES {
                    acc = Plain::madd(ad[i][j], x[j], acc);
                }
                nx[i] = acc;
            }
            x = nx;
            out[at * STATES..(at + 1) * STATES].copy_from_slice(&nx);
            u0 = u1;
            s += 1;
        }
        self.x = x;
        self.u0 = u0;
        self.s = s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// glibc's first outputs after `srand(1)` (the well-known 1804289383, 846930886, ...).
    #[test]
    fn rand_matches_glibc() {
        let mut r = GlibcRand::new(1);
        let got: Vec<u32> = (0..5).map(|_| r.next()).collect();
        assert_eq!(
            got,
            vec![1804289383, 846930886, 1681692777, 1714636915, 1957747793]
        );
    }

    /// The C program's printed checksum after its 20 M samples is -1.22049e-05 (`%g`); the
    /// state is bounded and a run split in two equals one run.
    #[test]
    fn reference_runs_like_the_c_program() {
        let mut a = DenseReference::new();
        let mut b = DenseReference::new();
        let ca = a.run(30_000);
        b.run(12_345);
        let cb = b.run(30_000 - 12_345);
        assert_eq!(ca.to_bits(), cb.to_bits());
        assert_eq!(a.state(), b.state());
        assert!(a.state().iter().all(|x| x.is_finite() && x.abs() < 1.0));
        assert!(["avx2", "portable"].contains(&a.simd_level()));
    }

    /// The vector loop equals the scalar one with fused input terms, bit for bit.
    #[test]
    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    fn vector_loop_equals_the_scalar_loop() {
        let mut v = DenseReference::new();
        if !v.fused {
            return;
        }
        let mut r = v.clone();
        // SAFETY: `fused` is true only when AVX2 and FMA were detected.
        unsafe { v.run_fma(5_000) };
        r.run_generic::<crate::kernel::Fused>(5_000);
        assert_eq!(v.state(), r.state());
        assert!(v.out == r.out);
    }
}
