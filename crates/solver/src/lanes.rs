//! The modal recurrence with the modes across the lanes of AVX-512 vectors.
//!
//! The portable kernel ([`crate::kernel::recur_pairs`]) advances each 2 × 2 modal pair with
//! scalar arithmetic, reading a forcing row and writing a state row per mode. Here the
//! modes sit side by side in vectors of eight lanes (up to 16 pairs, each split over an `a`
//! and a `b` vector, and up to 24 real modes), so one sample of all modes is a handful of vector
//! fused multiply-adds, and the forcing is computed in the same loop from the four road
//! values (no forcing rows). Every eight samples the vectors are transposed in registers
//! and written to the state-major rows the output map reads.
//!
//! Per lane, the operations and their order equal the scalar fused kernel (forcing
//! `h3 rr + (h2 rf + (h1 pr + h0 pf))`, then `a' = l00 a + (l01 b + f_a)` and
//! `b' = l10 a + (l11 b + f_b)`, each step one fused multiply-add), so the result is bit for
//! bit that of the AVX2+FMA build. Real modes (`v' = d v + f`) have vectors of their own.

#![allow(unsafe_code)]
// The lane loops index several parallel arrays by the same lane or vector number.
#![allow(clippy::needless_range_loop)]

use std::arch::x86_64::{
    __m512d, _mm512_fmadd_pd, _mm512_loadu_pd, _mm512_mask_storeu_pd, _mm512_mul_pd,
    _mm512_permutex2var_pd, _mm512_set_epi64, _mm512_set1_pd, _mm512_shuffle_f64x2,
    _mm512_storeu_pd, _mm512_unpackhi_pd, _mm512_unpacklo_pd,
};

use crate::kernel::BLK;

/// Lanes per vector.
const V: usize = 8;
/// Most pairs and real modes the lane form holds (two and three vectors).
const MAX_PAIRS: usize = 2 * V;
const MAX_REALS: usize = 3 * V;

/// The modal update rearranged by lane: pair `j` in lane `j` of the pair vectors (its two
/// states in the `a` and `b` vectors), real mode `r` in lane `r` of the real vectors.
#[derive(Clone, Debug)]
pub(crate) struct LaneForm {
    n_pairs: usize,
    n_reals: usize,
    /// Update coefficients `l00, l01, l10, l11` per pair.
    p: [[f64; MAX_PAIRS]; 4],
    /// Forcing coefficients `h0f, h0r, h1f, h1r` of each pair's `a` and `b` state.
    ha: [[f64; MAX_PAIRS]; 4],
    hb: [[f64; MAX_PAIRS]; 4],
    /// Diagonal entry and forcing coefficients per real mode.
    d: [f64; MAX_REALS],
    hr: [[f64; MAX_REALS]; 4],
}

impl LaneForm {
    /// The lane form of the pairs (states `2p`, `2p + 1`) followed by the real modes, or
    /// `None` when there are more than 16 pairs or 24 real modes.
    pub(crate) fn new(
        pair_blocks: &[[f64; 4]],
        real_diag: &[f64],
        input: &[[f64; 4]],
    ) -> Option<Self> {
        let (np, nr) = (pair_blocks.len(), real_diag.len());
        if np > MAX_PAIRS || nr > MAX_REALS || input.len() != 2 * np + nr {
            return None;
        }
        let mut f = LaneForm {
            n_pairs: np,
            n_reals: nr,
            p: [[0.0; MAX_PAIRS]; 4],
            ha: [[0.0; MAX_PAIRS]; 4],
            hb: [[0.0; MAX_PAIRS]; 4],
            d: [0.0; MAX_REALS],
            hr: [[0.0; MAX_REALS]; 4],
        };
        for (j, bl) in pair_blocks.iter().enumerate() {
            for q in 0..4 {
                f.p[q][j] = bl[q];
                f.ha[q][j] = input[2 * j][q];
                f.hb[q][j] = input[2 * j + 1][q];
            }
        }
        for (r, &d) in real_diag.iter().enumerate() {
            f.d[r] = d;
            for q in 0..4 {
                f.hr[q][r] = input[2 * np + r][q];
            }
        }
        Some(f)
    }

    /// State row of lane `l` of vector `q` (pair `a` vectors, pair `b` vectors, then real
    /// vectors; `gp` pair vectors), if that lane holds a mode.
    fn row(&self, gp: usize, q: usize, l: usize) -> Option<usize> {
        let (np, nr) = (self.n_pairs, self.n_reals);
        if q < 2 * gp {
            let j = V * (q / 2) + l;
            (j < np).then_some(2 * j + q % 2)
        } else {
            let r = V * (q - 2 * gp) + l;
            (r < nr).then_some(2 * np + r)
        }
    }
}

/// Advances the modes over samples `s0..len` of one block and writes every sample's modal
/// state to `z` (row `k` at `k * BLK`), as [`crate::kernel::recur_pairs`] and
/// [`crate::kernel::recur_reals`] would from the forcing of [`crate::kernel::forcing`].
/// `road` holds the previous front, previous rear, current front and current rear road
/// samples. Returns false (and changes nothing) if a buffer is too short.
///
/// # Safety
/// The CPU must support AVX-512F.
#[target_feature(enable = "avx512f")]
pub(crate) unsafe fn recur(
    lf: &LaneForm,
    state: &mut [f64],
    road: [&[f64]; 4],
    z: &mut [f64],
    s0: usize,
    len: usize,
) -> bool {
    let ns = 2 * lf.n_pairs + lf.n_reals;
    if len > BLK || road.iter().any(|r| r.len() < len) || state.len() < ns || z.len() < ns * BLK {
        return false;
    }
    let (gp, gr) = (lf.n_pairs.div_ceil(V), lf.n_reals.div_ceil(V));
    // SAFETY (every arm): AVX-512F is available (the caller's contract); the lengths were
    // just checked.
    unsafe {
        match (gp, gr) {
            (0, 1) => recur_g::<0, 1>(lf, state, road, z, s0, len),
            (0, 2) => recur_g::<0, 2>(lf, state, road, z, s0, len),
            (0, 3) => recur_g::<0, 3>(lf, state, road, z, s0, len),
            (1, 0) => recur_g::<1, 0>(lf, state, road, z, s0, len),
            (1, 1) => recur_g::<1, 1>(lf, state, road, z, s0, len),
            (1, 2) => recur_g::<1, 2>(lf, state, road, z, s0, len),
            (1, 3) => recur_g::<1, 3>(lf, state, road, z, s0, len),
            (2, 0) => recur_g::<2, 0>(lf, state, road, z, s0, len),
            (2, 1) => recur_g::<2, 1>(lf, state, road, z, s0, len),
            (2, 2) => recur_g::<2, 2>(lf, state, road, z, s0, len),
            (2, 3) => recur_g::<2, 3>(lf, state, road, z, s0, len),
            _ => {}
        }
    }
    true
}

/// Most vectors per sample: two pair halves of two vectors, three real vectors.
const MAX_VECS: usize = 2 * 2 + 3;

/// [`recur`] with `GP` pair vectors per half and `GR` real vectors, lengths checked.
#[target_feature(enable = "avx512f")]
unsafe fn recur_g<const GP: usize, const GR: usize>(
    lf: &LaneForm,
    state: &mut [f64],
    road: [&[f64]; 4],
    z: &mut [f64],
    s0: usize,
    len: usize,
) {
    // SAFETY (both): `g < GP ≤ 2` or `g < GR ≤ 3`, so `8g + 8` is within the 16- or
    // 24-element array.
    let ldp = |v: &[f64; MAX_PAIRS], g: usize| unsafe { _mm512_loadu_pd(v.as_ptr().add(V * g)) };
    let ldr = |v: &[f64; MAX_REALS], g: usize| unsafe { _mm512_loadu_pd(v.as_ptr().add(V * g)) };
    let p: [[__m512d; GP]; 4] = std::array::from_fn(|q| std::array::from_fn(|g| ldp(&lf.p[q], g)));
    let ha: [[__m512d; GP]; 4] =
        std::array::from_fn(|q| std::array::from_fn(|g| ldp(&lf.ha[q], g)));
    let hb: [[__m512d; GP]; 4] =
        std::array::from_fn(|q| std::array::from_fn(|g| ldp(&lf.hb[q], g)));
    let d: [__m512d; GR] = std::array::from_fn(|g| ldr(&lf.d, g));
    let hr: [[__m512d; GR]; 4] =
        std::array::from_fn(|q| std::array::from_fn(|g| ldr(&lf.hr[q], g)));
    // The state in lane order (vector q, lane l at 8q + l).
    let nq = 2 * GP + GR;
    let mut lane_state = [0.0f64; V * MAX_VECS];
    for q in 0..nq {
        for l in 0..V {
            if let Some(row) = lf.row(GP, q, l) {
                lane_state[V * q + l] = state.get(row).copied().unwrap_or(0.0);
            }
        }
    }
    // SAFETY: `q < nq ≤ 7`: `8q + 8 ≤ 56` elements.
    let ldq = |q: usize| unsafe { _mm512_loadu_pd(lane_state.as_ptr().add(V * q)) };
    let mut a: [__m512d; GP] = std::array::from_fn(|g| ldq(2 * g));
    let mut b: [__m512d; GP] = std::array::from_fn(|g| ldq(2 * g + 1));
    let mut v: [__m512d; GR] = std::array::from_fn(|g| ldq(2 * GP + g));
    let [pf, pr, rf, rr] = road;
    // Eight samples of the vectors, sample-major: vector `q` of sample `i` at
    // `(i * nq + q) * 8`.
    let mut stage = [0.0f64; V * V * MAX_VECS];
    let mut s = s0;
    while s < len {
        let m = V.min(len - s);
        for i in 0..m {
            let k = s + i;
            let u = [pf[k], pr[k], rf[k], rr[k]].map(|x| _mm512_set1_pd(x));
            let force = |h0: __m512d, h1: __m512d, h2: __m512d, h3: __m512d| {
                let f = _mm512_fmadd_pd(h1, u[1], _mm512_mul_pd(h0, u[0]));
                let f = _mm512_fmadd_pd(h2, u[2], f);
                _mm512_fmadd_pd(h3, u[3], f)
            };
            let at = |q: usize| (i * nq + q) * V;
            for g in 0..GP {
                let fa = force(ha[0][g], ha[1][g], ha[2][g], ha[3][g]);
                let fb = force(hb[0][g], hb[1][g], hb[2][g], hb[3][g]);
                let na = _mm512_fmadd_pd(p[0][g], a[g], _mm512_fmadd_pd(p[1][g], b[g], fa));
                let nb = _mm512_fmadd_pd(p[2][g], a[g], _mm512_fmadd_pd(p[3][g], b[g], fb));
                a[g] = na;
                b[g] = nb;
                // SAFETY: `i < 8`, `q < nq`: each store ends within the 8 × 8 × 7 stage.
                unsafe {
                    _mm512_storeu_pd(stage.as_mut_ptr().add(at(2 * g)), na);
                    _mm512_storeu_pd(stage.as_mut_ptr().add(at(2 * g + 1)), nb);
                }
            }
            for g in 0..GR {
                let f = force(hr[0][g], hr[1][g], hr[2][g], hr[3][g]);
                v[g] = _mm512_fmadd_pd(d[g], v[g], f);
                // SAFETY: as above.
                unsafe { _mm512_storeu_pd(stage.as_mut_ptr().add(at(2 * GP + g)), v[g]) };
            }
        }
        let mask = if m == V { u8::MAX } else { (1u8 << m) - 1 };
        for q in 0..nq {
            // SAFETY: rows `i < 8` of vector `q < nq` lie within `stage` (see above).
            let tile: [__m512d; V] = std::array::from_fn(|i| unsafe {
                _mm512_loadu_pd(stage.as_ptr().add((i * nq + q) * V))
            });
            let cols = transpose8(tile);
            for (l, col) in cols.iter().enumerate() {
                if let Some(row) = lf.row(GP, q, l) {
                    // SAFETY: `row < ns ≤ z.len() / BLK` and `s + m ≤ len ≤ BLK`: the `m`
                    // stored elements are inside row `row`; the rest are masked off.
                    unsafe { _mm512_mask_storeu_pd(z.as_mut_ptr().add(row * BLK + s), mask, *col) };
                }
            }
        }
        s += m;
    }
    for g in 0..GP {
        // SAFETY: `q < nq ≤ 7`: `8q + 8 ≤ 56` elements.
        unsafe {
            _mm512_storeu_pd(lane_state.as_mut_ptr().add(V * 2 * g), a[g]);
            _mm512_storeu_pd(lane_state.as_mut_ptr().add(V * (2 * g + 1)), b[g]);
        }
    }
    for g in 0..GR {
        // SAFETY: as above.
        unsafe { _mm512_storeu_pd(lane_state.as_mut_ptr().add(V * (2 * GP + g)), v[g]) };
    }
    for q in 0..nq {
        for l in 0..V {
            if let Some(x) = lf.row(GP, q, l).and_then(|row| state.get_mut(row)) {
                *x = lane_state[V * q + l];
            }
        }
    }
}

/// Transposes an 8 × 8 tile: `rows[i][l]` becomes `out[l][i]`.
#[target_feature(enable = "avx512f")]
fn transpose8(r: [__m512d; 8]) -> [__m512d; 8] {
    let t: [__m512d; 8] = std::array::from_fn(|q| {
        let (x, y) = (r[2 * (q / 2)], r[2 * (q / 2) + 1]);
        if q % 2 == 0 {
            _mm512_unpacklo_pd(x, y)
        } else {
            _mm512_unpackhi_pd(x, y)
        }
    });
    // t[0] = [r0.0 r1.0 r0.2 r1.2 r0.4 r1.4 r0.6 r1.6], t[1] the odd lanes, t[2], t[3] the
    // same for rows 2, 3, and so on.
    let lo = _mm512_set_epi64(13, 12, 5, 4, 9, 8, 1, 0);
    let hi = _mm512_set_epi64(15, 14, 7, 6, 11, 10, 3, 2);
    let quad = |x: __m512d, y: __m512d| {
        (
            _mm512_permutex2var_pd(x, lo, y),
            _mm512_permutex2var_pd(x, hi, y),
        )
    };
    // u0 = lanes 0 | 4 of rows 0..3, u2 = lanes 2 | 6, u1 = lanes 1 | 5, u3 = lanes 3 | 7.
    let (u0, u2) = quad(t[0], t[2]);
    let (u1, u3) = quad(t[1], t[3]);
    let (v0, v2) = quad(t[4], t[6]);
    let (v1, v3) = quad(t[5], t[7]);
    let first = |x, y| _mm512_shuffle_f64x2::<0x44>(x, y);
    let second = |x, y| _mm512_shuffle_f64x2::<0xEE>(x, y);
    [
        first(u0, v0),
        first(u1, v1),
        first(u2, v2),
        first(u3, v3),
        second(u0, v0),
        second(u1, v1),
        second(u2, v2),
        second(u3, v3),
    ]
}

/// `true` when this CPU can run [`recur`].
#[cfg(test)]
fn available() -> bool {
    std::is_x86_feature_detected!("avx512f")
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn transpose_of_a_tile() {
        if !available() {
            return;
        }
        let m: Vec<f64> = (0..64).map(|x| x as f64).collect();
        let mut out = [0.0f64; 64];
        // SAFETY: AVX-512F was detected; every access is within the 64-element buffers.
        unsafe {
            let rows: [__m512d; 8] =
                std::array::from_fn(|i| _mm512_loadu_pd(m.as_ptr().add(8 * i)));
            let cols = transpose8(rows);
            for (l, c) in cols.iter().enumerate() {
                _mm512_storeu_pd(out.as_mut_ptr().add(8 * l), *c);
            }
        }
        for i in 0..8 {
            for l in 0..8 {
                assert_eq!(out[8 * l + i], m[8 * i + l], "row {i} lane {l}");
            }
        }
    }

    /// The lane recurrence against the scalar fused kernels, bit for bit: pair and real
    /// counts covering every vector combination, a first block starting at sample 1, and
    /// short blocks.
    #[test]
    fn lanes_equal_the_scalar_kernels() {
        use crate::kernel::{Fused, forcing, recur_pairs, recur_reals};
        if !available() {
            return;
        }
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for (np, nr) in [(0, 5), (3, 16), (11, 0), (9, 3), (8, 8), (16, 24), (1, 1)] {
            let ns = 2 * np + nr;
            let blocks: Vec<[f64; 4]> = (0..np)
                .map(|_| {
                    [
                        0.9 + 0.05 * rnd(),
                        0.1 * rnd(),
                        0.1 * rnd(),
                        0.9 + 0.05 * rnd(),
                    ]
                })
                .collect();
            let diag: Vec<f64> = (0..nr).map(|_| 0.5 + 0.4 * rnd()).collect();
            let input: Vec<[f64; 4]> = (0..ns).map(|_| [rnd(), rnd(), rnd(), rnd()]).collect();
            let lf = LaneForm::new(&blocks, &diag, &input).unwrap();
            for (s0, len) in [(1, BLK), (0, BLK), (0, 13), (0, 1), (1, 9)] {
                let road: Vec<Vec<f64>> =
                    (0..4).map(|_| (0..BLK).map(|_| rnd()).collect()).collect();
                let init: Vec<f64> = (0..ns).map(|_| rnd()).collect();
                // Reference: forcing rows, then the scalar recurrences.
                let mut f = vec![0.0; ns * BLK];
                for (h, fr) in input.iter().zip(f.chunks_exact_mut(BLK)) {
                    forcing::<Fused>(h, &road[0], &road[1], &road[2], &road[3], &mut fr[..len]);
                }
                let mut z_ref = vec![7.0; ns * BLK];
                let mut st_ref = init.clone();
                for p in 0..np {
                    let (f, z) = (&f[2 * p * BLK..], &mut z_ref[2 * p * BLK..]);
                    recur_pairs::<Fused, 1>(&blocks[p..], &mut st_ref[2 * p..], f, z, s0, len);
                }
                for r in 0..nr {
                    let k = 2 * np + r;
                    let (f, z) = (&f[k * BLK..], &mut z_ref[k * BLK..]);
                    recur_reals::<Fused, 1>(&diag[r..], &mut st_ref[k..], f, z, s0, len);
                }
                let mut z = vec![7.0; ns * BLK];
                let mut st = init.clone();
                let rd = [&road[0][..], &road[1][..], &road[2][..], &road[3][..]];
                // SAFETY: AVX-512F was detected above.
                assert!(unsafe { recur(&lf, &mut st, rd, &mut z, s0, len) });
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(
                    bits(&st),
                    bits(&st_ref),
                    "state, {np} pairs {nr} reals {s0}..{len}"
                );
                assert_eq!(
                    bits(&z),
                    bits(&z_ref),
                    "rows, {np} pairs {nr} reals {s0}..{len}"
                );
            }
        }
        // Too many modes: no lane form.
        assert!(LaneForm::new(&[[0.0; 4]; 17], &[], &[[0.0; 4]; 34]).is_none());
        assert!(LaneForm::new(&[], &[0.0; 25], &[[0.0; 4]; 25]).is_none());
    }
}
