//! Numerical building blocks of the block kernel, generic over how `a * b + c` is evaluated.
//!
//! Every routine here fixes the order of operations per sample (never per block position),
//! so a sample's result does not depend on where it falls in a block or window. The two
//! arithmetic flavours give different last bits: [`Plain`] (separate multiply and add; the
//! portable build, bit-identical across SSE2 and AVX2 code generation) and [`Fused`]
//! (`f64::mul_add`, only used inside functions compiled with the `fma` target feature, where
//! it is one `vfmadd` instruction; outside them it would be a slow libm call).

// The kernels index several parallel buffers by the same loop variable on purpose.
#![allow(clippy::needless_range_loop)]

/// Samples processed per inner block (scratch buffers hold one block).
pub(crate) const BLK: usize = 64;

/// How `a * b + c` is evaluated.
pub(crate) trait Madd {
    /// `a * b + c`.
    fn madd(a: f64, b: f64, c: f64) -> f64;
    /// `a0 * x0 + a1 * x1 + c`.
    fn dot2(a0: f64, x0: f64, a1: f64, x1: f64, c: f64) -> f64;
}

/// Separate multiply and add, left to right.
pub(crate) struct Plain;

impl Madd for Plain {
    #[inline(always)]
    fn madd(a: f64, b: f64, c: f64) -> f64 {
        a * b + c
    }
    #[inline(always)]
    fn dot2(a0: f64, x0: f64, a1: f64, x1: f64, c: f64) -> f64 {
        a0 * x0 + a1 * x1 + c
    }
}

/// Fused multiply-add (one rounding); only for `fma`-enabled functions.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
pub(crate) struct Fused;

impl Madd for Fused {
    #[inline(always)]
    fn madd(a: f64, b: f64, c: f64) -> f64 {
        a.mul_add(b, c)
    }
    #[inline(always)]
    fn dot2(a0: f64, x0: f64, a1: f64, x1: f64, c: f64) -> f64 {
        a0.mul_add(x0, a1.mul_add(x1, c))
    }
}

/// Forcing of one state for one block:
/// `f[s] = h0 pf[s] + h1 pr[s] + h2 rf[s] + h3 rr[s]`.
#[inline(always)]
pub(crate) fn forcing<M: Madd>(
    h: &[f64; 4],
    pf: &[f64],
    pr: &[f64],
    rf: &[f64],
    rr: &[f64],
    f: &mut [f64],
) {
    let len = f
        .len()
        .min(pf.len())
        .min(pr.len())
        .min(rf.len())
        .min(rr.len());
    let (f, pf, pr, rf, rr) = (
        &mut f[..len],
        &pf[..len],
        &pr[..len],
        &rf[..len],
        &rr[..len],
    );
    for s in 0..len {
        let v = M::madd(h[1], pr[s], h[0] * pf[s]);
        let v = M::madd(h[2], rf[s], v);
        f[s] = M::madd(h[3], rr[s], v);
    }
}

/// Advances `G` independent 2 × 2 modal pairs over samples `s0..len` of one block, the
/// pairs interleaved so their recurrences overlap.
///
/// `state` holds the `2G` modal states (updated), `f` and `z` the `2G` forcing and output
/// rows of `BLK` samples each.
#[inline(always)]
pub(crate) fn recur_pairs<M: Madd, const G: usize>(
    blocks: &[[f64; 4]],
    state: &mut [f64],
    f: &[f64],
    z: &mut [f64],
    s0: usize,
    len: usize,
) {
    let rows = 2 * G * BLK;
    if blocks.len() < G || state.len() < 2 * G || f.len() < rows || z.len() < rows {
        return;
    }
    let (f, z) = (&f[..rows], &mut z[..rows]);
    let len = len.min(BLK);
    let bl: [[f64; 4]; G] = std::array::from_fn(|g| blocks[g]);
    let mut a: [f64; G] = std::array::from_fn(|g| state[2 * g]);
    let mut b: [f64; G] = std::array::from_fn(|g| state[2 * g + 1]);
    for s in s0..len {
        for g in 0..G {
            let (ia, ib) = (2 * g * BLK + s, (2 * g + 1) * BLK + s);
            let na = M::dot2(bl[g][1], b[g], bl[g][0], a[g], f[ia]);
            let nb = M::dot2(bl[g][2], a[g], bl[g][3], b[g], f[ib]);
            a[g] = na;
            b[g] = nb;
            z[ia] = na;
            z[ib] = nb;
        }
    }
    for g in 0..G {
        state[2 * g] = a[g];
        state[2 * g + 1] = b[g];
    }
}

/// Advances `G` independent real modes (`z ← d z + f`) over samples `s0..len`.
#[inline(always)]
pub(crate) fn recur_reals<M: Madd, const G: usize>(
    diag: &[f64],
    state: &mut [f64],
    f: &[f64],
    z: &mut [f64],
    s0: usize,
    len: usize,
) {
    let rows = G * BLK;
    if diag.len() < G || state.len() < G || f.len() < rows || z.len() < rows {
        return;
    }
    let (f, z) = (&f[..rows], &mut z[..rows]);
    let len = len.min(BLK);
    let d: [f64; G] = std::array::from_fn(|g| diag[g]);
    let mut v: [f64; G] = std::array::from_fn(|g| state[g]);
    for s in s0..len {
        for g in 0..G {
            let i = g * BLK + s;
            let nv = M::madd(d[g], v[g], f[i]);
            v[g] = nv;
            z[i] = nv;
        }
    }
    state[..G].copy_from_slice(&v);
}

/// Largest interleave for the real-mode recurrence.
pub(crate) const MAX_REAL_GROUP: usize = 8;

/// Largest interleave for the pair recurrence.
pub(crate) const MAX_PAIR_GROUP: usize = 12;

/// Sizes of `count` items split into near-equal groups of at most `max`.
pub(crate) fn group_sizes(count: usize, max: usize) -> impl Iterator<Item = usize> {
    let groups = count.div_ceil(max.max(1));
    (0..groups).map(move |g| count / groups + usize::from(g < count % groups))
}

/// Where the output map's rows go: the current block's (or tile's) samples of each
/// physical state's column.
pub(crate) trait RowSink {
    /// The destinations of physical states `rows` (distinct), each at least as long as the
    /// samples mapped; `None` skips the group (a sink that does not hold one of them).
    fn rows<const R: usize>(&mut self, rows: [usize; R]) -> Option<[&mut [f64]; R]>;
}

/// Sizes of the output map's row groups for `count` rows, at most `r` rows a group: `r`
/// while they last, then 4, 2 and 1 (the register tiles [`output_map`] has).
pub(crate) fn map_groups(count: usize, r: usize) -> impl Iterator<Item = usize> {
    let r = r.max(1);
    let full = count / r;
    let mut rest = count % r;
    let four = usize::from(r > 4 && rest >= 4);
    rest -= 4 * four;
    let two = usize::from(r > 2 && rest >= 2);
    rest -= 2 * two;
    std::iter::repeat_n(r, full)
        .chain(std::iter::repeat_n(4, four))
        .chain(std::iter::repeat_n(2, two))
        .chain(std::iter::repeat_n(1, rest))
}

/// The output map's rows and coefficients, packed by row group for tiles of at most `r`
/// rows: the physical states to compute (`rows`, in order) and, per group of
/// [`map_groups`], its `ns × size` coefficients with row `j`'s coefficient of modal state
/// `k` at `k * size + j`, so that the tile reads one contiguous run per modal state.
#[derive(Clone, Debug, Default)]
pub(crate) struct MapPlan {
    /// The tile height the groups were made for (0: no plan yet).
    pub(crate) r: usize,
    ns: usize,
    rows: Vec<usize>,
    coef: Vec<f64>,
}

impl MapPlan {
    /// The plan of `rows` of `t` (row-major, `ns` columns) for tiles of `r` rows.
    pub(crate) fn new(t: &[f64], ns: usize, rows: &[usize], r: usize) -> Self {
        let mut coef = Vec::with_capacity(rows.len() * ns);
        let mut at = 0;
        for size in map_groups(rows.len(), r) {
            let group = &rows[at..at + size];
            for k in 0..ns {
                for &i in group {
                    coef.push(t.get(i * ns + k).copied().unwrap_or(f64::NAN));
                }
            }
            at += size;
        }
        Self {
            r,
            ns,
            rows: rows.to_vec(),
            coef,
        }
    }
}

/// `x[i][s] = Σ_k t[i][k] z[k][s]` for one block (row `k` of `z` at `k * Z`) and the
/// physical states `i` of `plan` (all `ns` of them, or those a consumer reads), summed
/// over k in fixed order (from 0.0, k = 0, 1, ...) for every sample, so the result does
/// not depend on where a sample falls in a block, nor on which other rows are mapped. `R`
/// rows and `L` samples at a time keep their accumulators in registers and share each
/// load of z; the tail uses narrower chunks and fewer rows with the same operation order.
/// `plan` must have been made for `R` (else nothing is mapped).
///
/// Results go from the accumulators straight to the slices `sink` gives for each group of
/// rows (sample `s` of the block at index `s`).
#[inline(always)]
pub(crate) fn output_map<M: Madd, const R: usize, const L: usize, const Z: usize>(
    plan: &MapPlan,
    z: &[f64],
    len: usize,
    sink: &mut impl RowSink,
) {
    if plan.r != R {
        return;
    }
    let ns = plan.ns;
    let (mut at, mut c) = (0, 0);
    for size in map_groups(plan.rows.len(), R) {
        let (Some(rows), Some(coef)) = (
            plan.rows.get(at..at + size),
            plan.coef.get(c..c + size * ns),
        ) else {
            return;
        };
        if size == R {
            output_rows::<M, R, L, Z>(coef, ns, rows, z, len, sink);
        } else if size == 4 {
            output_rows::<M, 4, L, Z>(coef, ns, rows, z, len, sink);
        } else if size == 2 {
            output_rows::<M, 2, L, Z>(coef, ns, rows, z, len, sink);
        } else {
            output_rows::<M, 1, L, Z>(coef, ns, rows, z, len, sink);
        }
        at += size;
        c += size * ns;
    }
}

/// The `R` rows `rows` (exactly `R`, else nothing happens) with their packed coefficients.
#[inline(always)]
fn output_rows<M: Madd, const R: usize, const L: usize, const Z: usize>(
    coef: &[f64],
    ns: usize,
    rows: &[usize],
    z: &[f64],
    len: usize,
    sink: &mut impl RowSink,
) {
    let Ok(idx) = <[usize; R]>::try_from(rows) else {
        return;
    };
    let (Some(z), Some(coef)) = (z.get(..ns * Z), coef.get(..ns * R)) else {
        return;
    };
    let len = len.min(Z);
    let Some(mut dst) = sink.rows(idx) else {
        return;
    };
    if dst.iter().any(|d| d.len() < len) {
        return;
    }
    let mut s = chunks::<M, R, L, Z>(coef, z, 0, len, &mut dst);
    if L > 8 {
        s = chunks::<M, R, 8, Z>(coef, z, s, len, &mut dst);
    }
    if L > 4 {
        s = chunks::<M, R, 4, Z>(coef, z, s, len, &mut dst);
    }
    chunks::<M, R, 1, Z>(coef, z, s, len, &mut dst);
}

/// Chunks of `L` samples from `s` while they fit before `len` (≤ `Z`); returns where it
/// stopped. `coef` holds `R` coefficients per modal state, `z` a row of `Z` per state.
#[inline(always)]
fn chunks<M: Madd, const R: usize, const L: usize, const Z: usize>(
    coef: &[f64],
    z: &[f64],
    mut s: usize,
    len: usize,
    dst: &mut [&mut [f64]; R],
) -> usize {
    let len = len.min(Z);
    while s + L <= len {
        let mut acc = [[0.0f64; L]; R];
        for (zk, ck) in z.chunks_exact(Z).zip(coef.chunks_exact(R)) {
            let (Ok(zk), Ok(ck)) = (
                <&[f64; L]>::try_from(&zk[s..s + L]),
                <&[f64; R]>::try_from(ck),
            ) else {
                continue;
            };
            for r in 0..R {
                let c = ck[r];
                for l in 0..L {
                    acc[r][l] = M::madd(c, zk[l], acc[r][l]);
                }
            }
        }
        for (d, a) in dst.iter_mut().zip(&acc) {
            if let Some(d) = d.get_mut(s..s + L) {
                d.copy_from_slice(a);
            }
        }
        s += L;
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn group_sizes_cover_and_balance() {
        for count in 0..40 {
            for max in 1..9 {
                let g: Vec<usize> = group_sizes(count, max).collect();
                assert_eq!(g.iter().sum::<usize>(), count, "{count} {max}");
                assert!(
                    g.iter().all(|&x| x >= 1 && x <= max),
                    "{count} {max}: {g:?}"
                );
                let (lo, hi) = (g.iter().min(), g.iter().max());
                assert!(hi.zip(lo).is_none_or(|(h, l)| h - l <= 1), "{g:?}");
            }
        }
        assert_eq!(group_sizes(11, 6).collect::<Vec<_>>(), vec![6, 5]);
    }

    #[test]
    fn map_groups_cover_with_the_tiles() {
        for count in 0..40 {
            for r in [1, 2, 4, 6, 11] {
                let g: Vec<usize> = map_groups(count, r).collect();
                assert_eq!(g.iter().sum::<usize>(), count, "{count} {r}");
                assert!(g.iter().all(|&x| x == r || x == 4 || x == 2 || x == 1));
            }
        }
        assert_eq!(map_groups(22, 6).collect::<Vec<_>>(), vec![6, 6, 6, 4]);
        assert_eq!(map_groups(21, 6).collect::<Vec<_>>(), vec![6, 6, 6, 2, 1]);
        assert_eq!(map_groups(22, 11).collect::<Vec<_>>(), vec![11, 11]);
        assert_eq!(
            map_groups(22, 4).collect::<Vec<_>>(),
            vec![4, 4, 4, 4, 4, 2]
        );
    }
}
