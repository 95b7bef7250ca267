//! The modal recurrence with the modes across the four lanes of AVX2 vectors (with FMA).
//!
//! The 256-bit counterpart of [`super::avx512`], for CPUs with AVX2 and FMA but without
//! AVX-512F (the scalar fused kernel is what they ran before). Pair vectors hold two
//! pairs each, `[a_j, b_j, a_{j+1}, b_{j+1}]`: each 128-bit half is one pair, so the other
//! state of a lane's pair is one in-lane swap away (`vpermilpd`, one cycle, no lane
//! crossing; a layout with the `a` states in the low half and the `b` states in the high
//! half would need a 128-bit lane crossing shuffle, slower on some AMD cores), up to four
//! pair vectors (8 pairs). Real modes fill vectors of four, up to six vectors (24 real
//! modes). The paper's model (3 pairs, 16 real modes) takes 2 + 4 vectors, the seat-driven
//! one fewer.
//!
//! [`advance`] steps every mode of one block with the forcing computed in the same loop
//! from the four road values (no forcing rows) and the state in registers for the whole
//! block, leaving each sample's vectors in a staging buffer; [`unstage`] transposes 4 × 4
//! tiles in registers to give the output map up to 16 samples of every modal row at a
//! time, in a buffer that stays in the L1 cache.
//!
//! Per lane the operations and their order are those of the scalar fused kernel (forcing
//! `h3 rr + (h2 rf + (h1 pr + h0 pf))`, then `a' = l01 b + (l00 a + f_a)` and
//! `b' = l10 a + (l11 b + f_b)`, real modes `v' = d v + f`, each step one fused
//! multiply-add), so the result is bit for bit that of the scalar AVX2+FMA build.

// The lane loops index several parallel arrays by the same lane or vector number.
#![allow(clippy::needless_range_loop)]

use std::arch::x86_64::{
    __m256d, _mm_loadu_pd, _mm256_castpd128_pd256, _mm256_fmadd_pd, _mm256_insertf128_pd,
    _mm256_loadu_pd, _mm256_mul_pd, _mm256_permute_pd, _mm256_set1_pd, _mm256_storeu_pd,
    _mm256_unpackhi_pd, _mm256_unpacklo_pd,
};

use crate::kernel::BLK;

/// Lanes per vector.
const V: usize = 4;
/// Pairs per pair vector (one per 128-bit half).
const H: usize = V / 2;
/// Most pair vectors and real vectors.
const MAX_PVECS: usize = 4;
const MAX_RVECS: usize = 6;
/// Most pairs and real modes the lane form holds.
const MAX_PAIRS: usize = MAX_PVECS * H;
const MAX_REALS: usize = MAX_RVECS * V;
/// Most vectors per sample.
const MAX_VECS: usize = MAX_PVECS + MAX_RVECS;

/// Marks a lane that holds no mode in [`LaneForm`]'s row table.
const NO_ROW: usize = usize::MAX;

/// The modal update rearranged by lane: pair `j` in lanes `2 (j mod 2)` (its `a` state) and
/// `2 (j mod 2) + 1` (its `b` state) of pair vector `j / 2`, real mode `r` in lane `r mod 4`
/// of real vector `r / 4`. Lanes without a mode have zero coefficients.
#[derive(Clone, Debug)]
pub(crate) struct LaneForm {
    n_pairs: usize,
    n_reals: usize,
    /// Update coefficients by lane: `[l00, l11, ..]` (times the lane's own state) and
    /// `[l01, l10, ..]` (times the other state of its pair, from the swapped lanes).
    p: [[[f64; V]; MAX_PVECS]; 2],
    /// Forcing coefficients `h0f, h0r, h1f, h1r` of each pair lane's state.
    hp: [[[f64; V]; MAX_PVECS]; 4],
    /// Diagonal entry and forcing coefficients per real mode.
    d: [[f64; V]; MAX_RVECS],
    hr: [[[f64; V]; MAX_RVECS]; 4],
    /// State row of each lane of each vector (`NO_ROW`: the lane holds no mode).
    rows: [[usize; V]; MAX_VECS],
    /// Vectors in use: pair vectors, then real vectors.
    gp: usize,
    nq: usize,
}

impl LaneForm {
    /// The lane form of the pairs (states `2p`, `2p + 1`) followed by the real modes, or
    /// `None` when there are more than 8 pairs or 24 real modes.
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
            p: [[[0.0; V]; MAX_PVECS]; 2],
            hp: [[[0.0; V]; MAX_PVECS]; 4],
            d: [[0.0; V]; MAX_RVECS],
            hr: [[[0.0; V]; MAX_RVECS]; 4],
            rows: [[NO_ROW; V]; MAX_VECS],
            gp: np.div_ceil(H),
            nq: np.div_ceil(H) + nr.div_ceil(V),
        };
        for (j, bl) in pair_blocks.iter().enumerate() {
            let (g, la) = (j / H, 2 * (j % H));
            let lb = la + 1;
            // a' = l01 b + (l00 a + f_a), b' = l10 a + (l11 b + f_b).
            f.p[0][g][la] = bl[0];
            f.p[1][g][la] = bl[1];
            f.p[0][g][lb] = bl[3];
            f.p[1][g][lb] = bl[2];
            for q in 0..4 {
                f.hp[q][g][la] = input[2 * j][q];
                f.hp[q][g][lb] = input[2 * j + 1][q];
            }
        }
        for (r, &d) in real_diag.iter().enumerate() {
            let (g, l) = (r / V, r % V);
            f.d[g][l] = d;
            for q in 0..4 {
                f.hr[q][g][l] = input[2 * np + r][q];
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
            let j = H * q + l / 2;
            (j < np).then_some(2 * j + l % 2)
        } else {
            let r = V * (q - gp) + l;
            (r < nr).then_some(2 * np + r)
        }
    }
}

/// Length of the staging buffer [`advance`] needs: every vector of `BLK + 4` samples (the
/// transposes of a last partial group of four read up to three samples past the block).
pub(crate) const STAGE_LEN: usize = (BLK + V) * MAX_VECS * V;

/// Advances the modes over samples `s0..len` of one block, computing their forcing from
/// `road` (previous front, previous rear, current front and current rear road samples),
/// and leaves every sample's modal state in `stage` by lane (read it with [`unstage`];
/// samples before `s0` hold the state as it was on entry). The operations per mode are
/// those of [`crate::kernel::forcing`] followed by [`crate::kernel::recur_pairs`] or
/// [`crate::kernel::recur_reals`] with [`crate::kernel::Fused`]. Returns false (and
/// changes nothing) if a buffer is too short.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[allow(unsafe_code)]
#[target_feature(enable = "avx2,fma")]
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
                // SAFETY (every arm): AVX2 and FMA are available (the caller's contract);
                // the lengths were just checked.
                $(($p, $r) => unsafe { advance_g::<$p, $r>(lf, state, road, stage, s0, len) },)*
                _ => return false,
            }
        };
    }
    arms!(
        (0, 1),
        (0, 2),
        (0, 3),
        (0, 4),
        (0, 5),
        (0, 6),
        (1, 0),
        (1, 1),
        (1, 2),
        (1, 3),
        (1, 4),
        (1, 5),
        (1, 6),
        (2, 0),
        (2, 1),
        (2, 2),
        (2, 3),
        (2, 4),
        (2, 5),
        (2, 6),
        (3, 0),
        (3, 1),
        (3, 2),
        (3, 3),
        (3, 4),
        (3, 5),
        (3, 6),
        (4, 0),
        (4, 1),
        (4, 2),
        (4, 3),
        (4, 4),
        (4, 5),
        (4, 6)
    );
    true
}

/// One vector of four coefficients.
#[allow(unsafe_code)]
#[inline]
#[target_feature(enable = "avx2,fma")]
fn load4(v: &[f64; V]) -> __m256d {
    // SAFETY: `v` holds exactly the four elements read.
    unsafe { _mm256_loadu_pd(v.as_ptr()) }
}

/// [`advance`] with `GP` pair vectors and `GR` real vectors, lengths checked.
#[allow(unsafe_code)]
#[target_feature(enable = "avx2,fma")]
unsafe fn advance_g<const GP: usize, const GR: usize>(
    lf: &LaneForm,
    state: &mut [f64],
    road: [&[f64]; 4],
    stage: &mut [f64],
    s0: usize,
    len: usize,
) {
    let p: [[__m256d; GP]; 2] =
        std::array::from_fn(|q| std::array::from_fn(|g| load4(&lf.p[q][g])));
    let hp: [[__m256d; GP]; 4] =
        std::array::from_fn(|q| std::array::from_fn(|g| load4(&lf.hp[q][g])));
    let d: [__m256d; GR] = std::array::from_fn(|g| load4(&lf.d[g]));
    let hr: [[__m256d; GR]; 4] =
        std::array::from_fn(|q| std::array::from_fn(|g| load4(&lf.hr[q][g])));
    // The state in lane order (vector q, lane l).
    let nq = GP + GR;
    let mut lane_state = [[0.0f64; V]; MAX_VECS];
    for q in 0..nq {
        for (x, &row) in lane_state[q].iter_mut().zip(&lf.rows[q]) {
            if let Some(v) = state.get(row) {
                *x = *v;
            }
        }
    }
    let mut pv: [__m256d; GP] = std::array::from_fn(|g| load4(&lane_state[g]));
    let mut v: [__m256d; GR] = std::array::from_fn(|g| load4(&lane_state[GP + g]));
    // Every sample of the block, the vectors of sample `k` at `stage[(k * nq + q) * 4]`
    // (the loop keeps its state in registers); the entry state for the samples before
    // `s0`.
    for k in 0..s0 {
        for q in 0..nq {
            // SAFETY: `k < s0 ≤ 1`, `q < nq ≤ MAX_VECS`: within the checked stage.
            unsafe {
                _mm256_storeu_pd(
                    stage.as_mut_ptr().add((k * nq + q) * V),
                    load4(&lane_state[q]),
                )
            };
        }
    }
    let (pf, pr, rf, rr) = (
        &road[0][..len],
        &road[1][..len],
        &road[2][..len],
        &road[3][..len],
    );
    let out = stage.as_mut_ptr();
    for k in s0..len {
        let u = [pf[k], pr[k], rf[k], rr[k]].map(|x| _mm256_set1_pd(x));
        let force = |h0: __m256d, h1: __m256d, h2: __m256d, h3: __m256d| {
            let f = _mm256_fmadd_pd(h1, u[1], _mm256_mul_pd(h0, u[0]));
            let f = _mm256_fmadd_pd(h2, u[2], f);
            _mm256_fmadd_pd(h3, u[3], f)
        };
        let at = |q: usize| (k * nq + q) * V;
        for g in 0..GP {
            let f = force(hp[0][g], hp[1][g], hp[2][g], hp[3][g]);
            // Each lane gets the other state of its pair (the two lanes of each 128-bit
            // half swapped) while its own term is added.
            let other = _mm256_permute_pd::<0b0101>(pv[g]);
            pv[g] = _mm256_fmadd_pd(p[1][g], other, _mm256_fmadd_pd(p[0][g], pv[g], f));
            // SAFETY: `k < len ≤ BLK`, `q < nq ≤ MAX_VECS`: within the checked stage.
            unsafe { _mm256_storeu_pd(out.add(at(g)), pv[g]) };
        }
        for g in 0..GR {
            let f = force(hr[0][g], hr[1][g], hr[2][g], hr[3][g]);
            v[g] = _mm256_fmadd_pd(d[g], v[g], f);
            // SAFETY: as above.
            unsafe { _mm256_storeu_pd(out.add(at(GP + g)), v[g]) };
        }
    }
    for g in 0..GP {
        // SAFETY: `lane_state[g]` holds the four elements written.
        unsafe { _mm256_storeu_pd(lane_state[g].as_mut_ptr(), pv[g]) };
    }
    for g in 0..GR {
        // SAFETY: as above.
        unsafe { _mm256_storeu_pd(lane_state[GP + g].as_mut_ptr(), v[g]) };
    }
    for q in 0..nq {
        for (x, &row) in lane_state[q].iter().zip(&lf.rows[q]) {
            if let Some(v) = state.get_mut(row) {
                *v = *x;
            }
        }
    }
}

/// Samples `s..s + m` of every mode from `stage` (as [`advance`] left it for the block) to
/// rows of `out`: mode row `k`, sample `s + i` at `out[k * stride + i]`; `out` has one row
/// more than there are modes, a spare that takes the lanes without a mode. Samples go in
/// groups of four, so up to three elements past `m` of each row are written too (within
/// its `stride`, which must be a multiple of four). Returns false (and writes nothing) if
/// a buffer is too short.
///
/// # Safety
/// The CPU must support AVX2.
#[allow(unsafe_code)]
#[inline]
#[target_feature(enable = "avx2")]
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
    if s + m > BLK
        || stride < m
        || !stride.is_multiple_of(V)
        || out.len() < (ns + 1) * stride
        || stage.len() < STAGE_LEN
    {
        return false;
    }
    let mut h = 0;
    while h < m {
        for q in 0..nq {
            // Samples past `s + m` read stale (or zero) stage entries, which land past `m`
            // in the rows.
            let base = stage.as_ptr().wrapping_add(((s + h) * nq + q) * V);
            // SAFETY: row `i < 4` of the tile is the 4 elements at `base + i nq 4`, the
            // vector `q` of sample `s + h + i < BLK + 4`, inside the checked stage.
            let cols = unsafe { transpose4_at(base, nq * V) };
            for (&row, col) in lf.rows[q].iter().zip(&cols) {
                // Lanes without a mode go to the spare row `ns` (no branch to mispredict).
                let row = if row == NO_ROW { ns } else { row };
                // SAFETY: `row ≤ ns` and `h + 4 ≤ stride` (`h < m ≤ stride`, both
                // multiples of four): the four elements are inside row `row` of the
                // checked `out`.
                unsafe { _mm256_storeu_pd(out.as_mut_ptr().add(row * stride + h), *col) };
            }
        }
        h += V;
    }
    true
}

/// Transposes the 4 × 4 tile whose row `i` is the 4 elements at `base + i * pitch`: lane `i`
/// of the result's vector `l` is element `l` of row `i`. The 128-bit halves are exchanged
/// as the rows are loaded (the upper half inserted from memory), the single lanes by one
/// round of unpacks: 4 shuffles instead of 8.
///
/// # Safety
/// The CPU must support AVX2, and the 4 rows must be readable.
#[allow(unsafe_code)]
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn transpose4_at(base: *const f64, pitch: usize) -> [__m256d; 4] {
    // x[i] = [row (i & 1), lanes 2 (i >> 1) and the next | row (i & 1) + 2, the same lanes].
    let x: [__m256d; 4] = std::array::from_fn(|i| {
        let (lo, hi, half) = (i & 1, (i & 1) | 2, 2 * (i >> 1));
        // SAFETY: rows `lo`, `hi < 4` at `base + row * pitch + half`, 2 elements each,
        // inside the 4 readable rows (the caller's contract).
        unsafe {
            let a = _mm_loadu_pd(base.add(lo * pitch + half));
            let b = _mm_loadu_pd(base.add(hi * pitch + half));
            _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(a), b)
        }
    });
    [
        _mm256_unpacklo_pd(x[0], x[1]),
        _mm256_unpackhi_pd(x[0], x[1]),
        _mm256_unpacklo_pd(x[2], x[3]),
        _mm256_unpackhi_pd(x[2], x[3]),
    ]
}

/// `true` when this CPU can run the AVX2 lane kernel; otherwise says on the terminal (past
/// the test harness's capture) that `test` skipped it.
#[cfg(test)]
fn available(test: &str) -> bool {
    let ok = std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma");
    if !ok {
        use std::io::Write as _;
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED {test}: the AVX2 lane build (this CPU has no AVX2 and FMA)"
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
        if !available("avx2::transpose_of_a_tile") {
            return;
        }
        // Rows 7 elements apart (a pitch other than 4, as the stage's).
        let m: Vec<f64> = (0..28).map(|x| x as f64).collect();
        let mut out = [0.0f64; 16];
        // SAFETY: AVX2 was detected; every access is within the buffers (row 3 ends at
        // 3 * 7 + 4 = 25 < 28).
        unsafe {
            let cols = transpose4_at(m.as_ptr(), 7);
            for (l, c) in cols.iter().enumerate() {
                _mm256_storeu_pd(out.as_mut_ptr().add(4 * l), *c);
            }
        }
        for i in 0..4 {
            for l in 0..4 {
                assert_eq!(out[4 * l + i], m[7 * i + l], "row {i} lane {l}");
            }
        }
    }

    /// The lane recurrence against the scalar fused kernels, bit for bit: pair and real
    /// counts covering every vector combination's edges, a first block starting at sample
    /// 1, and short blocks (lengths not a multiple of four).
    #[test]
    fn lanes_equal_the_scalar_kernels() {
        use crate::kernel::{Fused, forcing, recur_pairs, recur_reals};
        if !available("avx2::lanes_equal_the_scalar_kernels") {
            return;
        }
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for (np, nr) in [
            (0, 5),
            (3, 16),
            (3, 8),
            (8, 0),
            (7, 3),
            (4, 4),
            (8, 24),
            (1, 1),
            (2, 13),
        ] {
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
            for (s0, len) in [(1, BLK), (0, BLK), (0, 13), (0, 1), (1, 9), (1, 2), (0, 63)] {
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
                // SAFETY: AVX2 and FMA were detected above.
                assert!(unsafe { advance(&lf, &mut st, rd, &mut stage, s0, len) });
                // Rows from the stage in chunks of up to 16 samples, as the solver reads it.
                let mut at = s0;
                while at < len {
                    let m = (len - at).min(16);
                    let mut rows = vec![0.0; (ns + 1) * 16];
                    // SAFETY: AVX2 was detected above.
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
        // Too many modes: no lane form; a stride that is not a multiple of four: refused.
        assert!(LaneForm::new(&[[0.0; 4]; 9], &[], &[[0.0; 4]; 18]).is_none());
        assert!(LaneForm::new(&[], &[0.0; 25], &[[0.0; 4]; 25]).is_none());
        let lf = LaneForm::new(&[], &[0.5], &[[1.0; 4]]).unwrap();
        let stage = vec![0.0; STAGE_LEN];
        let mut rows = vec![0.0; 2 * 6];
        // SAFETY: AVX2 was detected above.
        assert!(!unsafe { unstage(&lf, &stage, 0, 5, &mut rows, 6) });
    }
}
