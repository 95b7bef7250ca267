//! Several weighting filters stepped together, one filter per vector lane.
//!
//! A stream weights the vertical acceleration of several locations (seat, head, pelvis)
//! with Wk, and the seat with Wf for the MSDV. Each lane has its own coefficients, so any
//! four (or eight) filters go through together. One filter's cascade is bound by the
//! latency of its recurrence, not by arithmetic throughput, so filtering four channels side
//! by side in the lanes of a 256-bit vector costs about what one channel costs alone, and
//! eight in two 256-bit vectors (one 512-bit vector with AVX-512) little more than four.
//! Per lane the operations and their order are those of [`WeightingFilter::step`] (plain
//! multiplies and adds, never fused), so every output equals the one-filter result bit
//! for bit, whatever the group's width; the tests below check it.

// The lane loops index the state arrays by section and lane.
#![allow(clippy::needless_range_loop)]

use super::WeightingFilter;

/// Channels of a narrow group (four `f64` fill a 256-bit vector).
const LANES: usize = 4;
/// Channels of a wide group (two 256-bit vectors, or one 512-bit vector).
const WIDE_LANES: usize = 8;
/// Sections of every filter (unused ones are identities).
const SECTIONS: usize = 4;

/// Filters `inputs[k]` with `filters[k]` into `outputs[k]` (cleared and refilled), every
/// filter's state carrying over as with [`WeightingFilter::process`]. The filters go
/// through in order in groups: eight at a time while more than four are left, then the
/// rest together (a last one left alone runs on its own); the result is the same as
/// filtering each input on its own, bit for bit.
///
/// # Panics
/// If the three slices differ in length or the inputs in length among themselves (a
/// caller's bug: the exposure tracker checks its inputs first).
pub(crate) fn process_many(
    filters: &mut [&mut WeightingFilter],
    inputs: &[&[f64]],
    outputs: &mut [Vec<f64>],
) {
    assert!(filters.len() == inputs.len() && inputs.len() == outputs.len());
    let n = inputs.first().map_or(0, |x| x.len());
    assert!(inputs.iter().all(|x| x.len() == n));
    let mut at = 0;
    while at < filters.len() {
        let left = filters.len() - at;
        let end = at + left.min(WIDE_LANES);
        let (fs, xs, ys) = (
            &mut filters[at..end],
            &inputs[at..end],
            &mut outputs[at..end],
        );
        match left {
            1 => {
                let out = &mut ys[0];
                out.clear();
                out.resize(n, 0.0);
                fs[0].process(xs[0], out);
            }
            2..=LANES => run_group::<LANES>(fs, xs, ys),
            _ => run_group::<WIDE_LANES>(fs, xs, ys),
        }
        at = end;
    }
}

/// Coefficients (`b0 b1 b2 a1 a2` of each section, one filter per lane) and the lanes'
/// states, `W` lanes. A lane without a filter is an identity (`b0 = 1`) on zeros.
struct Group<const W: usize> {
    coef: [[[f64; W]; 5]; SECTIONS],
    s1: [[f64; W]; SECTIONS],
    s2: [[f64; W]; SECTIONS],
}

impl<const W: usize> Group<W> {
    /// The filters' coefficients and states, one per lane (at most `W`).
    fn of(filters: &[&mut WeightingFilter]) -> Self {
        let mut g = Group {
            coef: [[[1.0; W], [0.0; W], [0.0; W], [0.0; W], [0.0; W]]; SECTIONS],
            s1: [[0.0; W]; SECTIONS],
            s2: [[0.0; W]; SECTIONS],
        };
        for (l, f) in filters.iter().enumerate() {
            for (k, s) in f.sections.iter().enumerate() {
                for (c, v) in g.coef[k].iter_mut().zip([s.b0, s.b1, s.b2, s.a1, s.a2]) {
                    c[l] = v;
                }
                g.s1[k][l] = s.s1;
                g.s2[k][l] = s.s2;
            }
        }
        g
    }
}

/// Samples staged at a time: a wide group's stage (`STAGE × 8 × 8` bytes, 128 KiB) stays
/// in the processor's L2 cache, and a long block costs no more memory than a short one.
const STAGE: usize = 2048;

/// Gathers up to `W` channels sample by sample, [`STAGE`] samples at a time, filters them
/// together and scatters the results; lanes beyond the group's size carry zeros.
fn run_group<const W: usize>(
    filters: &mut [&mut WeightingFilter],
    inputs: &[&[f64]],
    outputs: &mut [Vec<f64>],
) {
    let n = inputs[0].len();
    let mut g = Group::<W>::of(filters);
    for out in outputs.iter_mut() {
        out.clear();
        out.reserve(n);
    }
    let mut staged: Vec<[f64; W]> = vec![[0.0; W]; n.min(STAGE)];
    let mut at = 0;
    while at < n {
        let stage = &mut staged[..(n - at).min(STAGE)];
        let end = at + stage.len();
        gather(inputs, at, stage);
        step_lanes(&mut g, stage);
        scatter(stage, outputs);
        at = end;
    }
    for (l, f) in filters.iter_mut().enumerate() {
        for (k, s) in f.sections.iter_mut().enumerate() {
            s.s1 = g.s1[k][l];
            s.s2 = g.s2[k][l];
        }
    }
}

/// Lane `l` of every row of `stage` from `inputs[l][at..]` (one row per sample), for the
/// lanes that have an input. The other lanes must hold zeros, and hold zeros after.
fn gather<const W: usize>(inputs: &[&[f64]], at: usize, stage: &mut [[f64; W]]) {
    #[cfg(target_arch = "x86_64")]
    if W.is_multiple_of(4) && std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the processor has AVX, the only feature `gather_avx` enables.
        #[allow(unsafe_code)]
        unsafe {
            transpose::gather_avx(inputs, at, stage)
        };
        return;
    }
    gather_portable(inputs, at, stage);
}

fn gather_portable<const W: usize>(inputs: &[&[f64]], at: usize, stage: &mut [[f64; W]]) {
    let end = at + stage.len();
    for (l, x) in inputs.iter().enumerate() {
        for (v, &xi) in stage.iter_mut().zip(&x[at..end]) {
            v[l] = xi;
        }
    }
}

/// Appends lane `l` of every row of `stage` to `outputs[l]`, for each output.
fn scatter<const W: usize>(stage: &[[f64; W]], outputs: &mut [Vec<f64>]) {
    #[cfg(target_arch = "x86_64")]
    if W.is_multiple_of(4) && std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the processor has AVX, the only feature `scatter_avx` enables.
        #[allow(unsafe_code)]
        unsafe {
            transpose::scatter_avx(stage, outputs)
        };
        return;
    }
    scatter_portable(stage, outputs);
}

fn scatter_portable<const W: usize>(stage: &[[f64; W]], outputs: &mut [Vec<f64>]) {
    for (l, out) in outputs.iter_mut().enumerate() {
        out.extend(stage.iter().map(|v| v[l]));
    }
}

/// [`gather`] and [`scatter`] four samples of four lanes at a time, through 4 × 4 register
/// transposes (the plain loops move one value at a time, with a strided load or store for
/// each). Moving values changes none of them: the results are the plain loops' bits.
#[cfg(target_arch = "x86_64")]
mod transpose {
    use std::arch::x86_64::{
        __m256d, _mm256_permute2f128_pd, _mm256_setzero_pd, _mm256_unpackhi_pd, _mm256_unpacklo_pd,
    };

    use crate::avx::{load4, store4};

    /// Rows to columns: element `k` of result `j` is element `j` of row `k`.
    #[target_feature(enable = "avx")]
    fn transpose4([r0, r1, r2, r3]: [__m256d; 4]) -> [__m256d; 4] {
        let (lo01, hi01) = (_mm256_unpacklo_pd(r0, r1), _mm256_unpackhi_pd(r0, r1));
        let (lo23, hi23) = (_mm256_unpacklo_pd(r2, r3), _mm256_unpackhi_pd(r2, r3));
        [
            _mm256_permute2f128_pd::<0x20>(lo01, lo23),
            _mm256_permute2f128_pd::<0x20>(hi01, hi23),
            _mm256_permute2f128_pd::<0x31>(lo01, lo23),
            _mm256_permute2f128_pd::<0x31>(hi01, hi23),
        ]
    }

    /// [`super::gather_portable`] (`W` a multiple of four).
    #[target_feature(enable = "avx")]
    pub(super) fn gather_avx<const W: usize>(inputs: &[&[f64]], at: usize, stage: &mut [[f64; W]]) {
        let n = stage.len();
        let whole = n - n % 4;
        for g in (0..W).step_by(4) {
            let ch: [Option<&[f64]>; 4] =
                std::array::from_fn(|k| inputs.get(g + k).map(|x| &x[at..at + n]));
            if ch[0].is_none() {
                break;
            }
            for i in (0..whole).step_by(4) {
                let rows = ch.map(|c| c.map_or(_mm256_setzero_pd(), |c| load4(&c[i..])));
                for (k, v) in transpose4(rows).into_iter().enumerate() {
                    store4(v, &mut stage[i + k][g..]);
                }
            }
            for (k, c) in ch.iter().enumerate() {
                if let Some(c) = c {
                    for i in whole..n {
                        stage[i][g + k] = c[i];
                    }
                }
            }
        }
    }

    /// [`super::scatter_portable`] (`W` a multiple of four).
    #[target_feature(enable = "avx")]
    pub(super) fn scatter_avx<const W: usize>(stage: &[[f64; W]], outputs: &mut [Vec<f64>]) {
        let n = stage.len();
        let whole = n - n % 4;
        for (g, outs) in (0..W).step_by(4).zip(outputs.chunks_mut(4)) {
            // Each output's new samples, zeroed first (a contiguous fill, far cheaper than
            // growing the vector four values at a time).
            let count = outs.len();
            let mut ends: [&mut [f64]; 4] = Default::default();
            for (end, out) in ends.iter_mut().zip(outs.iter_mut()) {
                let old = out.len();
                out.resize(old + n, 0.0);
                *end = &mut out[old..];
            }
            let ends = &mut ends[..count];
            for i in (0..whole).step_by(4) {
                let rows = std::array::from_fn(|k| load4(&stage[i + k][g..]));
                for (end, v) in ends.iter_mut().zip(transpose4(rows)) {
                    store4(v, &mut end[i..]);
                }
            }
            for (k, end) in ends.iter_mut().enumerate() {
                for (y, v) in end[whole..].iter_mut().zip(&stage[whole..]) {
                    *y = v[g + k];
                }
            }
        }
    }
}

/// Steps the group over `xs` in place with the widest vectors the processor has: AVX-512
/// for a wide group where the processor has it, else AVX2, else the portable loop (the
/// operations per lane are the same on every build).
fn step_lanes<const W: usize>(g: &mut Group<W>, xs: &mut [[f64; W]]) {
    #[cfg(target_arch = "x86_64")]
    {
        if W > LANES && std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the processor has AVX-512F, the only feature `step_avx512` enables.
            #[allow(unsafe_code)]
            unsafe {
                step_avx512(g, xs)
            };
            return;
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2, the only feature `step_avx2` enables.
            #[allow(unsafe_code)]
            unsafe {
                step_avx2(g, xs)
            };
            return;
        }
    }
    step_portable(g, xs);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn step_avx2<const W: usize>(g: &mut Group<W>, xs: &mut [[f64; W]]) {
    step_portable(g, xs);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn step_avx512<const W: usize>(g: &mut Group<W>, xs: &mut [[f64; W]]) {
    step_portable(g, xs);
}

/// One sample of every lane through the four sections, as [`super::Biquad::step`] does:
/// `y = b0 x + s1`, `s1 = (b1 x − a1 y) + s2`, `s2 = b2 x − a2 y`.
#[inline(always)]
fn step_portable<const W: usize>(g: &mut Group<W>, xs: &mut [[f64; W]]) {
    let coef = g.coef;
    let (mut s1, mut s2) = (g.s1, g.s2);
    for x in xs {
        let mut v = *x;
        for k in 0..SECTIONS {
            let [b0, b1, b2, a1, a2] = coef[k];
            for l in 0..W {
                let y = b0[l] * v[l] + s1[k][l];
                s1[k][l] = b1[l] * v[l] - a1[l] * y + s2[k][l];
                s2[k][l] = b2[l] * v[l] - a2[l] * y;
                v[l] = y;
            }
        }
        *x = v;
    }
    g.s1 = s1;
    g.s2 = s2;
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::{Design, Weighting};

    fn signal(n: usize, seed: f64) -> Vec<f64> {
        (0..n)
            .map(|i| {
                let t = i as f64 * 1e-3;
                (seed * 7.0 * t).sin() * 3.0 + (seed * 53.0 * t).cos() + (i % 17) as f64 * 0.01
            })
            .collect()
    }

    /// One to thirteen channels (narrow groups, wide ones, a wide group then a narrow one or
    /// a last filter alone), mixed weightings and designs in one group (Wf with Wk, the
    /// three-section Wd), fed in uneven blocks: every output and every final state equals
    /// its filter run alone, bit for bit.
    #[test]
    fn lanes_equal_one_filter_at_a_time() {
        let n = 8000;
        for channels in 1..=13 {
            let designs: Vec<WeightingFilter> = (0..channels)
                .map(|k| {
                    let (w, d) = match k % 7 {
                        1 => (Weighting::Wf, Design::Matched),
                        3 => (Weighting::Wd, Design::Matched),
                        5 => (Weighting::Wk, Design::Bilinear),
                        6 => (Weighting::Wf, Design::Bilinear),
                        _ => (Weighting::Wk, Design::Matched),
                    };
                    WeightingFilter::with_design(w, 1000.0, d).unwrap()
                })
                .collect();
            let inputs: Vec<Vec<f64>> = (0..channels).map(|k| signal(n, 1.0 + k as f64)).collect();
            let mut alone = designs.clone();
            let want: Vec<Vec<f64>> = alone
                .iter_mut()
                .zip(&inputs)
                .map(|(f, x)| {
                    let mut y = vec![0.0; n];
                    f.process(x, &mut y);
                    y
                })
                .collect();
            let mut together = designs.clone();
            let mut got: Vec<Vec<f64>> = vec![Vec::new(); channels];
            let mut at = 0;
            for block in [1, 999, 7, 4500, 2493] {
                let x: Vec<&[f64]> = inputs.iter().map(|x| &x[at..at + block]).collect();
                let mut out = vec![Vec::new(); channels];
                let mut fs: Vec<&mut WeightingFilter> = together.iter_mut().collect();
                process_many(&mut fs, &x, &mut out);
                for (g, o) in got.iter_mut().zip(out) {
                    assert_eq!(o.len(), block);
                    g.extend(o);
                }
                at += block;
            }
            assert_eq!(at, n);
            for k in 0..channels {
                let same = want[k]
                    .iter()
                    .zip(&got[k])
                    .all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(same, "{channels} channels: channel {k} differs");
                assert_eq!(together[k], alone[k], "{channels} channels: state {k}");
            }
        }
    }

    /// The transposing gather and scatter (where the processor has AVX) move the values
    /// the plain loops move, for every count of channels of both widths, blocks of every
    /// length around the four-sample tiles, an offset into the inputs, and outputs that
    /// already hold values.
    #[test]
    fn the_gather_and_scatter_equal_the_plain_loops() {
        fn check<const W: usize>() {
            let inputs: Vec<Vec<f64>> = (0..W).map(|k| signal(40, 1.0 + k as f64)).collect();
            for channels in 1..=W {
                let xs: Vec<&[f64]> = inputs[..channels].iter().map(Vec::as_slice).collect();
                for (at, len) in (0..13).map(|len| (len % 3, len)) {
                    let mut fast = vec![[0.0; W]; len];
                    let mut plain = fast.clone();
                    gather(&xs, at, &mut fast);
                    gather_portable(&xs, at, &mut plain);
                    let bits = |st: &[[f64; W]]| -> Vec<u64> {
                        st.iter().flatten().map(|v| v.to_bits()).collect()
                    };
                    assert_eq!(bits(&fast), bits(&plain), "gather {channels} of {W}, {len}");
                    let mut fast_out: Vec<Vec<f64>> =
                        (0..channels).map(|k| vec![k as f64; k % 2]).collect();
                    let mut plain_out = fast_out.clone();
                    scatter(&plain, &mut fast_out);
                    scatter_portable(&plain, &mut plain_out);
                    let bits = |o: &[Vec<f64>]| -> Vec<Vec<u64>> {
                        o.iter()
                            .map(|v| v.iter().map(|x| x.to_bits()).collect())
                            .collect()
                    };
                    assert_eq!(
                        bits(&fast_out),
                        bits(&plain_out),
                        "scatter {channels} of {W}"
                    );
                }
            }
        }
        check::<LANES>();
        check::<WIDE_LANES>();
    }

    /// Each width's vector builds (AVX2; AVX-512 for eight lanes, where the processor has
    /// them) equal the portable loop bit for bit.
    #[test]
    fn the_portable_lanes_equal_the_vector_builds() {
        let filters: Vec<WeightingFilter> = [Weighting::Wk, Weighting::Wf, Weighting::Wd]
            .into_iter()
            .cycle()
            .take(WIDE_LANES)
            .map(|w| WeightingFilter::new(w, 1000.0).unwrap())
            .collect();
        let x = signal(3000, 2.0);
        fn run<const W: usize>(fs: &[WeightingFilter], x: &[f64], vector: bool) -> Vec<u64> {
            let mut fs = fs[..W].to_vec();
            let refs: Vec<&mut WeightingFilter> = fs.iter_mut().collect();
            let mut g = Group::<W>::of(&refs);
            let mut xs: Vec<[f64; W]> = x
                .iter()
                .map(|&v| std::array::from_fn(|l| v * (l as f64 - 1.5)))
                .collect();
            if vector {
                step_lanes(&mut g, &mut xs);
            } else {
                step_portable(&mut g, &mut xs);
            }
            let state = g.s1.iter().chain(&g.s2).flatten().copied();
            xs.iter()
                .flatten()
                .copied()
                .chain(state)
                .map(f64::to_bits)
                .collect()
        }
        assert_eq!(
            run::<LANES>(&filters, &x, true),
            run::<LANES>(&filters, &x, false)
        );
        assert_eq!(
            run::<WIDE_LANES>(&filters, &x, true),
            run::<WIDE_LANES>(&filters, &x, false)
        );
    }
}
