//! The modal recurrence with the modes across the lanes of AVX-512 vectors.
//!
//! The portable kernel ([`crate::kernel::recur_pairs`]) advances each 2 × 2 modal pair with
//! scalar arithmetic, reading a forcing row and writing a state row per mode. Here the
//! modes sit side by side in vectors of eight lanes: four pairs per pair vector (their `a`
//! states in the low half, their `b` states in the high half; up to four vectors, 16
//! pairs) and eight real modes per real vector (up to three, 24 real modes). One sample of
//! all modes is then a handful of vector fused multiply-adds, the forcing is computed in
//! the same loop from the four road values (no forcing rows), and the state and
//! coefficients stay in registers for the whole block ([`advance`], which leaves each
//! sample's vectors in a staging buffer). [`unstage`] then transposes 8 × 8 tiles in
//! registers to give the output map up to 16 samples of every modal row at a time, in a
//! buffer small enough to stay in the L1 cache.
//!
//! Per lane, the operations and their order equal the scalar fused kernel (forcing
//! `h3 rr + (h2 rf + (h1 pr + h0 pf))`, then `a' = l01 b + (l00 a + f_a)` and
//! `b' = l10 a + (l11 b + f_b)`, each step one fused multiply-add; the pair vector gets the
//! other state of each pair by swapping its halves), so the result is bit for bit that of
//! the AVX2+FMA build. Real modes (`v' = d v + f`) have vectors of their own.

// The lane loops index several parallel arrays by the same lane or vector number.
#![allow(clippy::needless_range_loop)]

use std::arch::x86_64::{
    __m512d, _mm256_loadu_pd, _mm512_castpd256_pd512, _mm512_fmadd_pd, _mm512_insertf64x4,
    _mm512_loadu_pd, _mm512_mask_storeu_pd, _mm512_mul_pd, _mm512_permutex2var_pd,
    _mm512_set_epi64, _mm512_set1_pd, _mm512_shuffle_f64x2, _mm512_storeu_pd, _mm512_unpackhi_pd,
    _mm512_unpacklo_pd,
};

use crate::kernel::BLK;

/// Lanes per vector.
const V: usize = 8;
/// Pairs per pair vector: its low half holds their `a` states, its high half their `b`.
const H: usize = V / 2;
/// Most pairs and real modes the lane form holds (four pair vectors, three real vectors).
const MAX_PAIRS: usize = 4 * H;
const MAX_REALS: usize = 3 * V;

/// The modal update rearranged by lane: pair `j` in lanes `j mod 4` (its `a` state) and
/// `4 + j mod 4` (its `b` state) of pair vector `j / 4`, real mode `r` in lane `r mod 8` of
/// real vector `r / 8`. Pair vectors are stored lane by lane, vector `g` at `8 g`.
#[derive(Clone, Debug)]
pub(crate) struct LaneForm {
    n_pairs: usize,
    n_reals: usize,
    /// Update coefficients by lane: `[l00 | l11]` (times the lane's own state) and
    /// `[l01 | l10]` (times the other state of its pair, from the swapped halves).
    p: [[f64; 2 * MAX_PAIRS]; 2],
    /// Forcing coefficients `h0f, h0r, h1f, h1r` of each pair lane's state.
    hp: [[f64; 2 * MAX_PAIRS]; 4],
    /// Diagonal entry and forcing coefficients per real mode.
    d: [f64; MAX_REALS],
    hr: [[f64; MAX_REALS]; 4],
    /// State row of each lane of each vector (`NO_ROW`: the lane holds no mode).
    rows: [[usize; V]; MAX_VECS],
    /// Vectors in use: pair vectors, then real vectors.
    gp: usize,
    nq: usize,
}

/// Marks a lane that holds no mode in [`LaneForm`]'s row table.
const NO_ROW: usize = usize::MAX;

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
            p: [[0.0; 2 * MAX_PAIRS]; 2],
            hp: [[0.0; 2 * MAX_PAIRS]; 4],
            d: [0.0; MAX_REALS],
            hr: [[0.0; MAX_REALS]; 4],
            rows: [[NO_ROW; V]; MAX_VECS],
            gp: np.div_ceil(H),
            nq: np.div_ceil(H) + nr.div_ceil(V),
        };
        for (j, bl) in pair_blocks.iter().enumerate() {
            let (la, lb) = (V * (j / H) + j % H, V * (j / H) + H + j % H);
            // a' = l01 b + (l00 a + f_a), b' = l10 a + (l11 b + f_b).
            f.p[0][la] = bl[0];
            f.p[1][la] = bl[1];
            f.p[0][lb] = bl[3];
            f.p[1][lb] = bl[2];
            for q in 0..4 {
                f.hp[q][la] = input[2 * j][q];
                f.hp[q][lb] = input[2 * j + 1][q];
            }
        }
        for (r, &d) in real_diag.iter().enumerate() {
            f.d[r] = d;
            for q in 0..4 {
                f.hr[q][r] = input[2 * np + r][q];
            }
        }
        for q in 0..f.nq {
            for l in 0..V {
                f.rows[q][l] = f.row(q, l).unwrap_or(NO_ROW);
            }
        }
        Some(f)
    }

    /// Modal states: two per pair, one per real mode.
    fn n_states(&self) -> usize {
        2 * self.n_pairs + self.n_reals
    }

    /// State row of lane `l` of vector `q` (the pair vectors, then the real vectors), if
    /// that lane holds a mode.
    fn row(&self, q: usize, l: usize) -> Option<usize> {
        let (np, nr, gp) = (self.n_pairs, self.n_reals, self.gp);
        if q < gp {
            let j = H * q + l % H;
            (j < np).then_some(2 * j + l / H)
        } else {
            let r = V * (q - gp) + l;
            (r < nr).then_some(2 * np + r)
        }
    }
}

/// Advances the modes over samples `s0..len` of one block, computing their forcing from
/// `road` (previous front, previous rear, current front and current rear road samples),
/// and leaves every sample's modal state in `stage` by lane (read it with [`unstage`];
/// samples before `s0` hold the state as it was on entry). The operations per mode are
/// those of [`crate::kernel::forcing`] followed by [`crate::kernel::recur_pairs`] or
/// [`crate::kernel::recur_reals`]. Returns false (and changes nothing) if a buffer is too
/// short.
///
/// # Safety
/// The CPU must support AVX-512F.
#[allow(unsafe_code)]
#[target_feature(enable = "avx512f")]
pub(crate) unsafe fn advance(
    lf: &LaneForm,
    state: &mut [f64],
    road: [&[f64]; 4],
    stage: &mut [f64],
    s0: usize,
    len: usize,
) -> bool {
    let ns = lf.n_states();
    if len > BLK
        || s0 > 1
        || road.iter().any(|r| r.len() < len)
        || state.len() < ns
        || stage.len() < STAGE_LEN
    {
        return false;
    }
    let (gp, gr) = (lf.gp, lf.nq - lf.gp);
    macro_rules! arms {
        ($(($p:literal, $r:literal)),*) => {
            match (gp, gr) {
                // SAFETY (every arm): AVX-512F is available (the caller's contract); the
                // lengths were just checked.
                $(($p, $r) => unsafe { advance_g::<$p, $r>(lf, state, road, stage, s0, len) },)*
                _ => {}
            }
        };
    }
    arms!(
        (0, 1),
        (0, 2),
        (0, 3),
        (1, 0),
        (1, 1),
        (1, 2),
        (1, 3),
        (2, 0),
        (2, 1),
        (2, 2),
        (2, 3),
        (3, 0),
        (3, 1),
        (3, 2),
        (3, 3),
        (4, 0),
        (4, 1),
        (4, 2),
        (4, 3)
    );
    true
}

/// Most vectors per sample: four pair vectors, three real vectors.
const MAX_VECS: usize = 4 + 3;

/// Length of the staging buffer [`advance`] needs: every vector of `BLK + 16` samples.
pub(crate) const STAGE_LEN: usize = (BLK + 2 * V) * MAX_VECS * V;

/// [`advance`] with `GP` pair vectors and `GR` real vectors, lengths checked.
#[allow(unsafe_code)]
#[target_feature(enable = "avx512f")]
unsafe fn advance_g<const GP: usize, const GR: usize>(
    lf: &LaneForm,
    state: &mut [f64],
    road: [&[f64]; 4],
    stage: &mut [f64],
    s0: usize,
    len: usize,
) {
    // SAFETY (both): `g < GP ≤ 4` or `g < GR ≤ 3`, so `8g + 8` is within the 32- or
    // 24-element array.
    let ldp =
        |v: &[f64; 2 * MAX_PAIRS], g: usize| unsafe { _mm512_loadu_pd(v.as_ptr().add(V * g)) };
    let ldr = |v: &[f64; MAX_REALS], g: usize| unsafe { _mm512_loadu_pd(v.as_ptr().add(V * g)) };
    let p: [[__m512d; GP]; 2] = std::array::from_fn(|q| std::array::from_fn(|g| ldp(&lf.p[q], g)));
    let hp: [[__m512d; GP]; 4] =
        std::array::from_fn(|q| std::array::from_fn(|g| ldp(&lf.hp[q], g)));
    let d: [__m512d; GR] = std::array::from_fn(|g| ldr(&lf.d, g));
    let hr: [[__m512d; GR]; 4] =
        std::array::from_fn(|q| std::array::from_fn(|g| ldr(&lf.hr[q], g)));
    // The state in lane order (vector q, lane l at 8q + l).
    let nq = GP + GR;
    let mut lane_state = [0.0f64; V * MAX_VECS];
    for q in 0..nq {
        for (x, &row) in lane_state[V * q..V * q + V].iter_mut().zip(&lf.rows[q]) {
            if let Some(v) = state.get(row) {
                *x = *v;
            }
        }
    }
    // SAFETY: `q < nq ≤ 7`: `8q + 8 ≤ 56` elements.
    let ldq = |q: usize| unsafe { _mm512_loadu_pd(lane_state.as_ptr().add(V * q)) };
    let mut pv: [__m512d; GP] = std::array::from_fn(ldq);
    let mut v: [__m512d; GR] = std::array::from_fn(|g| ldq(GP + g));
    // Every sample of the block, the vectors of sample `k` at `stage[(k * nq + q) * 8]`
    // (the loop keeps its state and coefficients in registers); the entry state for the
    // samples before `s0`.
    for k in 0..s0 {
        for q in 0..nq {
            // SAFETY: `k < s0 ≤ 1`, `q < nq ≤ MAX_VECS`: within the checked stage and the
            // 56-element lane state.
            unsafe {
                let x = _mm512_loadu_pd(lane_state.as_ptr().add(V * q));
                _mm512_storeu_pd(stage.as_mut_ptr().add((k * nq + q) * V), x);
            }
        }
    }
    let [pf, pr, rf, rr] = road;
    for k in s0..len {
        let u = [pf[k], pr[k], rf[k], rr[k]].map(|x| _mm512_set1_pd(x));
        let force = |h0: __m512d, h1: __m512d, h2: __m512d, h3: __m512d| {
            let f = _mm512_fmadd_pd(h1, u[1], _mm512_mul_pd(h0, u[0]));
            let f = _mm512_fmadd_pd(h2, u[2], f);
            _mm512_fmadd_pd(h3, u[3], f)
        };
        let at = |q: usize| (k * nq + q) * V;
        for g in 0..GP {
            let f = force(hp[0][g], hp[1][g], hp[2][g], hp[3][g]);
            // The halves swapped (each lane gets the other state of its pair) while the
            // lane's own term is added: the chain from one sample to the next is two
            // multiply-adds.
            let other = _mm512_shuffle_f64x2::<0x4E>(pv[g], pv[g]);
            pv[g] = _mm512_fmadd_pd(p[1][g], other, _mm512_fmadd_pd(p[0][g], pv[g], f));
            // SAFETY: `k < len ≤ BLK`, `q < nq ≤ MAX_VECS`: within the checked stage.
            unsafe { _mm512_storeu_pd(stage.as_mut_ptr().add(at(g)), pv[g]) };
        }
        for g in 0..GR {
            let f = force(hr[0][g], hr[1][g], hr[2][g], hr[3][g]);
            v[g] = _mm512_fmadd_pd(d[g], v[g], f);
            // SAFETY: as above.
            unsafe { _mm512_storeu_pd(stage.as_mut_ptr().add(at(GP + g)), v[g]) };
        }
    }
    for g in 0..GP {
        // SAFETY: `q < nq ≤ 7`: `8q + 8 ≤ 56` elements.
        unsafe { _mm512_storeu_pd(lane_state.as_mut_ptr().add(V * g), pv[g]) };
    }
    for g in 0..GR {
        // SAFETY: as above.
        unsafe { _mm512_storeu_pd(lane_state.as_mut_ptr().add(V * (GP + g)), v[g]) };
    }
    for q in 0..nq {
        for (x, &row) in lane_state[V * q..V * q + V].iter().zip(&lf.rows[q]) {
            if let Some(v) = state.get_mut(row) {
                *v = *x;
            }
        }
    }
}

/// Samples `s..s + m` (`m ≤ 16`) of every mode from `stage` (as [`advance`] left it for the
/// block) to rows of `out`: mode row `k`, sample `s + i` at `out[k * stride + i]`; `out`
/// has one row more than there are modes, a spare that takes the lanes without a mode.
/// Returns false (and writes nothing) if a buffer is too short.
///
/// # Safety
/// The CPU must support AVX-512F.
#[allow(unsafe_code)]
#[inline]
#[target_feature(enable = "avx512f")]
pub(crate) unsafe fn unstage(
    lf: &LaneForm,
    stage: &[f64],
    s: usize,
    m: usize,
    out: &mut [f64],
    stride: usize,
) -> bool {
    let ns = lf.n_states();
    let nq = lf.nq;
    if m > 2 * V
        || s + m > BLK
        || stride < m
        || out.len() < (ns + 1) * stride
        || stage.len() < STAGE_LEN
    {
        return false;
    }
    let mut h = 0;
    while h < m {
        let mh = V.min(m - h);
        let mask = if mh == V { u8::MAX } else { (1u8 << mh) - 1 };
        for q in 0..nq {
            // Samples past `s + m` read stale (or zero) stage entries, which the mask drops.
            // SAFETY: `s + h + i < BLK + 16` samples of `nq ≤ MAX_VECS` vectors: within
            // the checked stage.
            let base = stage.as_ptr().wrapping_add(((s + h) * nq + q) * V);
            // SAFETY: row `i < 8` of the tile is the 8 elements at `base + i nq 8`, the
            // vector `q` of sample `s + h + i`, inside the stage (see above).
            let cols = unsafe { transpose8_at(base, nq * V) };
            for (&row, col) in lf.rows[q].iter().zip(&cols) {
                // Lanes without a mode go to the spare row `ns` (no branch to mispredict).
                let row = if row == NO_ROW { ns } else { row };
                // SAFETY: `row ≤ ns`, `h + mh ≤ m ≤ stride`: the `mh` stored elements are
                // inside row `row` of the checked `out`; the rest are masked off.
                unsafe {
                    _mm512_mask_storeu_pd(out.as_mut_ptr().add(row * stride + h), mask, *col)
                };
            }
        }
        h += mh;
    }
    true
}

/// Transposes the 8 × 8 tile whose row `i` is the 8 elements at `base + i * pitch`: lane
/// `i` of the result's vector `l` is element `l` of row `i`. The transpose swaps each bit of
/// the row index with the same bit of the lane index, and the three swaps are independent:
/// the 256-bit halves are exchanged as the rows are loaded (a half loaded into the upper
/// half of a register is a load, not a shuffle), the 128-bit pieces and the single lanes
/// by two rounds of shuffles (16 instead of 24 on the one shuffle port).
///
/// # Safety
/// The CPU must support AVX-512F, and the 8 rows must be readable.
#[allow(unsafe_code)]
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn transpose8_at(base: *const f64, pitch: usize) -> [__m512d; 8] {
    // x[i] = [row (i & 3) | 0, lanes 0..4 or 4..8 by bit 2 of i; then row (i & 3) | 4, the
    // same lanes]: bit 2 of the row swapped with bit 2 of the lane.
    let x: [__m512d; 8] = std::array::from_fn(|i| {
        let (lo, hi, half) = (i & 3, (i & 3) | 4, 4 * (i >> 2));
        // SAFETY: rows `lo`, `hi < 8` at `base + row * pitch + half`, 4 elements each,
        // inside the 8 readable rows (the caller's contract).
        unsafe {
            let a = _mm256_loadu_pd(base.add(lo * pitch + half));
            let b = _mm256_loadu_pd(base.add(hi * pitch + half));
            _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(a), b)
        }
    });
    // Bit 0: rows 2m and 2m + 1 exchange their odd and even lanes.
    let t: [__m512d; 8] = std::array::from_fn(|i| {
        let (x0, x1) = (x[i & !1], x[i | 1]);
        if i % 2 == 0 {
            _mm512_unpacklo_pd(x0, x1)
        } else {
            _mm512_unpackhi_pd(x0, x1)
        }
    });
    // Bit 1: rows i and i + 2 exchange 128-bit pieces.
    let lo = _mm512_set_epi64(13, 12, 5, 4, 9, 8, 1, 0);
    let hi = _mm512_set_epi64(15, 14, 7, 6, 11, 10, 3, 2);
    std::array::from_fn(|i| {
        let (y0, y2) = (t[i & !2], t[i | 2]);
        if i & 2 == 0 {
            _mm512_permutex2var_pd(y0, lo, y2)
        } else {
            _mm512_permutex2var_pd(y0, hi, y2)
        }
    })
}

/// `true` when this CPU can run the lane kernels; otherwise says on the terminal (past the
/// test harness's capture) that `test` skipped the AVX-512 build.
#[cfg(test)]
fn available(test: &str) -> bool {
    let ok = std::is_x86_feature_detected!("avx512f");
    if !ok {
        use std::io::Write as _;
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED {test}: the AVX-512 lane build (this CPU has no AVX-512F)"
        );
    }
    ok
}

#[cfg(test)]
#[allow(clippy::unwrap_used, unsafe_code)]
mod tests {
    use super::*;

    #[test]
    fn transpose_of_a_tile() {
        if !available("transpose_of_a_tile") {
            return;
        }
        // Rows 11 elements apart (a pitch other than 8, as the stage's).
        let m: Vec<f64> = (0..88).map(|x| x as f64).collect();
        let mut out = [0.0f64; 64];
        // SAFETY: AVX-512F was detected; every access is within the buffers (row 7 ends at
        // 7 * 11 + 8 = 85 < 88).
        unsafe {
            let cols = transpose8_at(m.as_ptr(), 11);
            for (l, c) in cols.iter().enumerate() {
                _mm512_storeu_pd(out.as_mut_ptr().add(8 * l), *c);
            }
        }
        for i in 0..8 {
            for l in 0..8 {
                assert_eq!(out[8 * l + i], m[11 * i + l], "row {i} lane {l}");
            }
        }
    }

    /// The lane recurrence against the scalar fused kernels, bit for bit: pair and real
    /// counts covering every vector combination, a first block starting at sample 1, and
    /// short blocks.
    #[test]
    fn lanes_equal_the_scalar_kernels() {
        use crate::kernel::{Fused, forcing, recur_pairs, recur_reals};
        if !available("lanes_equal_the_scalar_kernels") {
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
                let mut stage = vec![0.0; STAGE_LEN];
                // SAFETY: AVX-512F was detected above.
                assert!(unsafe { advance(&lf, &mut st, rd, &mut stage, s0, len) });
                // Rows from the stage in chunks of up to 16 samples, as the solver reads it.
                let mut at = s0;
                while at < len {
                    let m = (len - at).min(16);
                    let mut rows = vec![0.0; (ns + 1) * 16];
                    // SAFETY: AVX-512F was detected above.
                    assert!(unsafe { unstage(&lf, &stage, at, m, &mut rows, 16) });
                    for k in 0..ns {
                        z[k * BLK + at..k * BLK + at + m]
                            .copy_from_slice(&rows[k * 16..k * 16 + m]);
                    }
                    at += m;
                }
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
