//! The block kernel: one window of road samples through the modal (or dense) recurrence,
//! block by block ([`BLK`] samples), into the response columns, generic over how
//! `a * b + c` is evaluated ([`Madd`]) and compiled once per instruction-set level
//! ([`Isa`]). [`Solver::run_window`] picks the build for this CPU (under the process's
//! ceiling, [`crate::force_simd_level`]); it and the block itself are the only functions
//! here that need `unsafe` (calling `target_feature` functions and the lane kernels).
//!
//! Per block of the modal kernel:
//! 1. The recurrence. With AVX-512F, or AVX2 and FMA, the lane kernels (module `lanes`:
//!    eight or four modes side by side per vector) advance every mode with the forcing
//!    computed on the fly from the four road values and the state in registers, leaving
//!    each sample's vectors in a staging buffer. Otherwise (the portable and AVX2-only
//!    builds, or when `set_lane_kernel(false)` in tests) forcing rows feed the scalar
//!    recurrences of [`kernel`]. Either way each mode sees the operations of the scalar
//!    kernel in the same order, so the AVX-512, AVX2+FMA and scalar fused results agree
//!    bit for bit.
//! 2. The output map (modal → physical displacement and velocity), from the lane kernel's
//!    stage through register transposes into a 16-sample L1 tile, or from the scalar
//!    recurrences' rows; the coefficients of `T` packed per group of rows
//!    ([`kernel::MapPlan`]) and tiles of `R` rows × `L` samples per build (AVX2+FMA: 6 × 8,
//!    twelve accumulators to cover the latency of both FMA pipes within 16 registers;
//!    AVX-512: 11 × 16; portable and AVX2: 4 × 8), accumulators stored straight into the
//!    columns. Only the rows [`Solver::set_columns`] needs are mapped (every displacement,
//!    the velocities that are read or feed a wanted acceleration).
//! 3. Link relative displacements (always: the window summary needs them), link forces
//!    and accelerations (only where wanted), the strain.
//!
//! The output is the same bit for bit whatever the block, tile or row subset: every
//! sample's and row's operations and their order are fixed (pinned by fingerprints of the
//! builds before the lane kernel for AVX2 and the packed map, `tests.rs`).

// The kernels index several parallel buffers by the same loop variable on purpose.
#![allow(clippy::needless_range_loop)]

use std::sync::OnceLock;

#[cfg(target_arch = "x86_64")]
use crate::kernel::Fused;
use crate::kernel::{self, BLK, Madd, Plain, RowSink};
use crate::summary::summarize;
use crate::{ResponseChunk, WindowSummary};

use super::{End, Kernel, LINK_CHUNK, Solver};
#[cfg(target_arch = "x86_64")]
use crate::lanes::{avx2, avx512};

/// Which lane kernel advanced a block's modal state (`Off`: the scalar recurrences).
#[derive(Clone, Copy)]
enum Lanes<'a> {
    Off,
    /// AVX-512F, eight lanes.
    #[cfg(target_arch = "x86_64")]
    Eight(&'a avx512::LaneForm),
    /// AVX2 with FMA, four lanes.
    #[cfg(target_arch = "x86_64")]
    Four(&'a avx2::LaneForm),
    /// Never built: holds the lifetime where there are no lane kernels.
    #[cfg(not(target_arch = "x86_64"))]
    #[allow(dead_code)]
    Unused(std::marker::PhantomData<&'a ()>),
}

impl Solver {
    /// Every block of one window, then its summary, in the build chosen for this CPU.
    #[allow(unsafe_code)]
    pub(super) fn run_window(
        &mut self,
        rf: &[f64],
        rr: &[f64],
        out: &mut ResponseChunk,
    ) -> WindowSummary {
        // The process's ceiling ([`crate::force_simd_level`]) applies from this window on.
        self.isa = self.isa_cap.min(Isa::ceiling());
        match self.isa {
            // SAFETY (all three arms): `self.isa` is `Isa::detected()` or a level below it
            // (`set_isa` and the ceiling only lower it), and `Isa::detected()` returns a
            // level only when `is_x86_feature_detected!` confirmed every target feature
            // that level's function enables.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { self.window_avx512(rf, rr, out) },
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2Fma => unsafe { self.window_avx2_fma(rf, rr, out) },
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { self.window_avx2(rf, rr, out) },
            _ => self.window_generic::<Plain, 4, 8>(rf, rr, out),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2,fma")]
    fn window_avx512(&mut self, rf: &[f64], rr: &[f64], out: &mut ResponseChunk) -> WindowSummary {
        self.window_generic::<Fused, 11, 16>(rf, rr, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn window_avx2_fma(
        &mut self,
        rf: &[f64],
        rr: &[f64],
        out: &mut ResponseChunk,
    ) -> WindowSummary {
        // Tiles of 6 rows × 8 samples: 12 accumulators, enough to cover the latency of the
        // two FMA pipes, plus two z vectors and a coefficient in the 16 registers.
        self.window_generic::<Fused, 6, 8>(rf, rr, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn window_avx2(&mut self, rf: &[f64], rr: &[f64], out: &mut ResponseChunk) -> WindowSummary {
        self.window_generic::<Plain, 4, 8>(rf, rr, out)
    }

    /// Runs a lower instruction-set level than detected (for the tests comparing builds).
    /// Returns false (and changes nothing) when `isa` is above the detected level.
    #[cfg(test)]
    pub(crate) fn set_isa(&mut self, isa: Isa) -> bool {
        if isa <= Isa::detected() {
            self.isa = isa;
            self.isa_cap = isa;
            true
        } else {
            false
        }
    }

    /// Turns the lane recurrences off (or back on), so that tests can compare them with
    /// the scalar recurrences of the same build.
    #[cfg(test)]
    pub(crate) fn set_lane_kernel(&mut self, on: bool) {
        self.lane_kernel = on;
    }

    /// Whether the modal kernel has its lane forms (eight lanes, four lanes).
    #[cfg(test)]
    pub(crate) fn lane_forms(&self) -> (bool, bool) {
        match &self.kernel {
            #[cfg(target_arch = "x86_64")]
            Kernel::Modal(m) => (m.lanes8.is_some(), m.lanes4.is_some()),
            _ => (false, false),
        }
    }

    #[inline(always)]
    fn window_generic<M: Madd, const R: usize, const L: usize>(
        &mut self,
        rf: &[f64],
        rr: &[f64],
        out: &mut ResponseChunk,
    ) -> WindowSummary {
        // The output map's coefficients packed for this build's tiles of `R` rows.
        if let (true, Kernel::Modal(m)) = (self.map.r != R, &self.kernel) {
            self.map = kernel::MapPlan::new(&m.t, 2 * self.n, &self.map_rows, R);
        }
        let mut start = 0;
        while start < rf.len() {
            let end = (start + BLK).min(rf.len());
            self.block_generic::<M, R, L>(&rf[start..end], &rr[start..end], out, start);
            start = end;
        }
        summarize::<M>(out, self.window)
    }

    #[inline(always)]
    #[allow(unsafe_code)]
    fn block_generic<M: Madd, const R: usize, const L: usize>(
        &mut self,
        rf: &[f64],
        rr: &[f64],
        out: &mut ResponseChunk,
        off: usize,
    ) {
        // Rows `off..off + len` of every column ([`Solver::process_into`] gave each the
        // window's length).
        let len = rf.len().min(rr.len()).min(BLK);
        if len == 0 {
            return;
        }
        let (rf, rr) = (&rf[..len], &rr[..len]);
        let n = self.n;
        let ns = 2 * n;
        // First sample of the stream: the initial state, no step.
        let first = !self.started;
        if first {
            let r0 = [rf[0], rr[0]];
            self.state = self.initial_state(r0);
            self.prev_road = r0;
            self.started = true;
        }
        let s0 = usize::from(first);
        let sc = &mut self.scratch;
        let state = &mut self.state[..ns];
        let forcing = &mut sc.forcing[..ns * BLK];
        let zbuf = &mut sc.z[..ns * BLK];
        let xbuf = &mut sc.x[..ns * BLK];
        // Previous road samples and road rates.
        let inv_dt = 1.0 / self.dt_s;
        let (prev_f, prev_r) = (&mut sc.prev_f[..len], &mut sc.prev_r[..len]);
        let (rate_f, rate_r) = (&mut sc.rate_f[..len], &mut sc.rate_r[..len]);
        prev_f[0] = self.prev_road[0];
        prev_r[0] = self.prev_road[1];
        prev_f[1..].copy_from_slice(&rf[..len - 1]);
        prev_r[1..].copy_from_slice(&rr[..len - 1]);
        for s in 0..len {
            rate_f[s] = (rf[s] - prev_f[s]) * inv_dt;
            rate_r[s] = (rr[s] - prev_r[s]) * inv_dt;
        }
        if first {
            rate_f[0] = 0.0;
            rate_r[0] = 0.0;
        }
        // Modal kernel: the stream's first sample is its initial modal state.
        if first && matches!(self.kernel, Kernel::Modal(_)) {
            for k in 0..ns {
                zbuf[k * BLK] = state[k];
            }
        }
        // With AVX-512, or AVX2 and FMA, the lane recurrence advances the modal state,
        // computing its forcing as it goes; otherwise (or if it refuses the buffers) the
        // forcing rows feed the scalar recurrences below.
        #[cfg(target_arch = "x86_64")]
        let lanes = match &self.kernel {
            Kernel::Modal(m) if self.lane_kernel && self.isa == Isa::Avx512 => {
                match m.lanes8.as_deref() {
                    // SAFETY: this arm runs only when `self.isa` is `Isa::Avx512`, which
                    // `Isa::detected()` returns only after
                    // `is_x86_feature_detected!("avx512f")` (and `set_isa` and the
                    // process ceiling only lower the level). `advance` checks every length.
                    Some(lf)
                        if unsafe {
                            avx512::advance(
                                lf,
                                state,
                                [prev_f, prev_r, rf, rr],
                                &mut sc.stage,
                                s0,
                                len,
                            )
                        } =>
                    {
                        Lanes::Eight(lf)
                    }
                    _ => Lanes::Off,
                }
            }
            Kernel::Modal(m) if self.lane_kernel && self.isa == Isa::Avx2Fma => {
                match m.lanes4.as_deref() {
                    // SAFETY: this arm runs only when `self.isa` is `Isa::Avx2Fma`, which
                    // `Isa::detected()` returns only after `is_x86_feature_detected!` for
                    // "avx2" and "fma" (and the level is only ever lowered from there).
                    // `advance` checks every length.
                    Some(lf)
                        if unsafe {
                            avx2::advance(
                                lf,
                                state,
                                [prev_f, prev_r, rf, rr],
                                &mut sc.stage,
                                s0,
                                len,
                            )
                        } =>
                    {
                        Lanes::Four(lf)
                    }
                    _ => Lanes::Off,
                }
            }
            _ => Lanes::Off,
        };
        #[cfg(not(target_arch = "x86_64"))]
        let lanes = Lanes::Off;
        let laned = !matches!(lanes, Lanes::Off);
        if !laned {
            let input = match &self.kernel {
                Kernel::Modal(m) => &m.input,
                Kernel::Dense(d) => &d.input,
            };
            for (h, f) in input.iter().zip(forcing.chunks_exact_mut(BLK)) {
                kernel::forcing::<M>(h, prev_f, prev_r, rf, rr, &mut f[..len]);
            }
        }
        // Displacement and velocity rows of the physical state go straight to their columns.
        let schema = &*self.schema;
        let (disp_col, vel_col) = (&self.disp_col, &self.vel_col);
        let map_rows = &self.map_rows[..];
        let plan = &self.map;
        let mut sink = StateColumns {
            columns: &mut out.columns,
            disp_col,
            vel_col,
            at: off,
            len,
        };
        match &self.kernel {
            Kernel::Modal(m) => {
                // The lane recurrence has done the pairs and the real modes.
                let np = if laned {
                    0
                } else {
                    m.n_pairs.min(m.pair_blocks.len())
                };
                let nr = if laned { 0 } else { m.real_diag.len() };
                let mut p = 0;
                for g in kernel::group_sizes(np, kernel::MAX_PAIR_GROUP) {
                    let (bl, st) = (&m.pair_blocks[p..], &mut state[2 * p..]);
                    let (f, z) = (&forcing[2 * p * BLK..], &mut zbuf[2 * p * BLK..]);
                    match g {
                        1 => kernel::recur_pairs::<M, 1>(bl, st, f, z, s0, len),
                        2 => kernel::recur_pairs::<M, 2>(bl, st, f, z, s0, len),
                        3 => kernel::recur_pairs::<M, 3>(bl, st, f, z, s0, len),
                        4 => kernel::recur_pairs::<M, 4>(bl, st, f, z, s0, len),
                        5 => kernel::recur_pairs::<M, 5>(bl, st, f, z, s0, len),
                        6 => kernel::recur_pairs::<M, 6>(bl, st, f, z, s0, len),
                        7 => kernel::recur_pairs::<M, 7>(bl, st, f, z, s0, len),
                        8 => kernel::recur_pairs::<M, 8>(bl, st, f, z, s0, len),
                        9 => kernel::recur_pairs::<M, 9>(bl, st, f, z, s0, len),
                        10 => kernel::recur_pairs::<M, 10>(bl, st, f, z, s0, len),
                        11 => kernel::recur_pairs::<M, 11>(bl, st, f, z, s0, len),
                        _ => kernel::recur_pairs::<M, 12>(bl, st, f, z, s0, len),
                    }
                    p += g;
                }
                let mut r = 0;
                for g in kernel::group_sizes(nr, kernel::MAX_REAL_GROUP) {
                    let k = 2 * np + r;
                    let (d, st) = (&m.real_diag[r..], &mut state[k..]);
                    let (f, z) = (&forcing[k * BLK..], &mut zbuf[k * BLK..]);
                    match g {
                        1 => kernel::recur_reals::<M, 1>(d, st, f, z, s0, len),
                        2 => kernel::recur_reals::<M, 2>(d, st, f, z, s0, len),
                        3 => kernel::recur_reals::<M, 3>(d, st, f, z, s0, len),
                        4 => kernel::recur_reals::<M, 4>(d, st, f, z, s0, len),
                        5 => kernel::recur_reals::<M, 5>(d, st, f, z, s0, len),
                        6 => kernel::recur_reals::<M, 6>(d, st, f, z, s0, len),
                        7 => kernel::recur_reals::<M, 7>(d, st, f, z, s0, len),
                        _ => kernel::recur_reals::<M, 8>(d, st, f, z, s0, len),
                    }
                    r += g;
                }
                if laned {
                    // The modal rows 16 samples at a time from the lane recurrence's stage
                    // (a small buffer that stays in the L1 cache), each chunk mapped at once.
                    const ZT: usize = 16;
                    // `ns` modal rows and the spare row `unstage` needs.
                    let zt = &mut zbuf[..(ns + 1) * ZT];
                    let mut s = 0;
                    while s < len {
                        let samples = ZT.min(len - s);
                        let ok = match lanes {
                            // SAFETY: `Lanes::Eight` comes only from the arm above that runs
                            // when `self.isa` is `Isa::Avx512` (AVX-512F available);
                            // `unstage` checks lengths.
                            #[cfg(target_arch = "x86_64")]
                            Lanes::Eight(lf) => unsafe {
                                avx512::unstage(lf, &sc.stage, s, samples, zt, ZT)
                            },
                            // SAFETY: `Lanes::Four` comes only from the arm above that runs
                            // when `self.isa` is `Isa::Avx2Fma` (AVX2 available); `unstage`
                            // checks lengths.
                            #[cfg(target_arch = "x86_64")]
                            Lanes::Four(lf) => unsafe {
                                avx2::unstage(lf, &sc.stage, s, samples, zt, ZT)
                            },
                            Lanes::Off => false,
                            #[cfg(not(target_arch = "x86_64"))]
                            Lanes::Unused(_) => false,
                        };
                        // `advance` accepted these lengths, and `zt` holds `ns + 1` rows
                        // of `ZT`, so `unstage` cannot refuse; if it ever did, the rows
                        // would be NaN (never missing).
                        debug_assert!(ok, "unstage refused a block advance accepted");
                        if !ok {
                            zt.fill(f64::NAN);
                        }
                        sink.at = off + s;
                        sink.len = samples;
                        kernel::output_map::<M, R, L, ZT>(plan, zt, samples, &mut sink);
                        s += samples;
                    }
                } else {
                    kernel::output_map::<M, R, L, BLK>(plan, zbuf, len, &mut sink);
                }
            }
            Kernel::Dense(d) => {
                if first {
                    for k in 0..ns {
                        xbuf[k * BLK] = state[k];
                    }
                }
                let next = &mut sc.next[..ns];
                let ad = &d.ad[..ns * ns];
                for s in s0..len {
                    for (i, nx) in next.iter_mut().enumerate() {
                        let row = &ad[i * ns..(i + 1) * ns];
                        let mut acc = 0.0;
                        for (a, x) in row.iter().zip(state.iter()) {
                            acc = M::madd(*a, *x, acc);
                        }
                        *nx = acc + forcing[i * BLK + s];
                    }
                    state.copy_from_slice(next);
                    for k in 0..ns {
                        xbuf[k * BLK + s] = state[k];
                    }
                }
                for &i in map_rows {
                    if let (Some(row), Some([dst])) =
                        (xbuf.get(i * BLK..i * BLK + len), sink.rows([i]))
                    {
                        dst.copy_from_slice(row);
                    }
                }
            }
        }
        self.prev_road = [rf[len - 1], rr[len - 1]];

        // Link relative displacements and forces, then accelerations and strain, from this
        // block's rows of the displacement and velocity columns.
        let nl = self.links.len();
        let force = &mut sc.force[..nl * BLK];
        let split = schema.col_link(0).min(out.columns.len());
        let (mass_cols, rest) = out.columns.split_at_mut(split);
        let tail =
            |c: usize| -> &[f64] { mass_cols.get(c).map_or(&[][..], |v| &v[off..off + len]) };
        let zeros = &sc.zeros[..len];
        let ends = |e: End| -> (&[f64], &[f64]) {
            match e {
                End::Mass(i) => (tail(disp_col[i]), tail(vel_col[i])),
                End::Road(0) => (rf, &rate_f[..]),
                End::Road(_) => (rr, &rate_r[..]),
                End::Base => (zeros, zeros),
            }
        };
        for (j, (op, &at)) in self.links.iter().zip(&self.link_rel).enumerate() {
            let Some(rel_col) = rest.get_mut(at) else {
                continue;
            };
            let ((ya, va), (yb, vb)) = (ends(op.a), ends(op.b));
            if !self.force_on.get(j).copied().unwrap_or(true) {
                // No acceleration needs this link's force: its relative displacement only.
                for (d, (a, b)) in rel_col[off..off + len]
                    .iter_mut()
                    .zip(ya[..len].iter().zip(&yb[..len]))
                {
                    *d = a - b;
                }
                continue;
            }
            let (ya, va, yb, vb) = (&ya[..len], &va[..len], &yb[..len], &vb[..len]);
            let (k, c) = (op.k, op.c);
            for ((d, f), ((a, b), (va, vb))) in rel_col[off..off + len]
                .iter_mut()
                .zip(&mut force[j * BLK..j * BLK + len])
                .zip(ya.iter().zip(yb).zip(va.iter().zip(vb)))
            {
                let r = a - b;
                *d = r;
                *f = M::madd(k, r, c * (va - vb));
            }
        }
        if let Some(strain_col) = rest.get_mut(schema.col_strain() - split) {
            match self.strain_pair {
                Some((ab, pe)) => {
                    let (ya, yp) = (ends(ab).0, ends(pe).0);
                    let l_m = self.strain_len_m;
                    for (e, (a, p)) in strain_col[off..off + len].iter_mut().zip(ya.iter().zip(yp))
                    {
                        *e = (a - p) / l_m;
                    }
                }
                None => strain_col[off..off + len].fill(f64::NAN),
            }
        }
        // Each mass's acceleration, `LINK_CHUNK` samples at a time in registers, then 8 at a
        // time, then the rest one by one.
        let force = &*force;
        for (i, &im) in self.inv_mass.iter().enumerate() {
            if !self.acc_on.get(i).copied().unwrap_or(true) {
                continue;
            }
            let terms = &self.mass_terms[self.mass_term_at[i]..self.mass_term_at[i + 1]];
            if let Some(col) = mass_cols.get_mut(self.acc_col[i]) {
                let col = &mut col[off..off + len];
                let s = acc_chunks::<LINK_CHUNK>(force, terms, im, col, 0);
                let s = acc_chunks::<8>(force, terms, im, col, s);
                acc_chunks::<1>(force, terms, im, col, s);
            }
        }
    }
}

/// The columns of the physical state (displacements, then velocities) as the output map's
/// destination: rows `at..at + len` of each.
struct StateColumns<'a> {
    columns: &'a mut [Vec<f64>],
    disp_col: &'a [usize],
    vel_col: &'a [usize],
    at: usize,
    len: usize,
}

impl RowSink for StateColumns<'_> {
    #[inline(always)]
    fn rows<const R: usize>(&mut self, rows: [usize; R]) -> Option<[&mut [f64]; R]> {
        let n = self.disp_col.len();
        let mut cols = [0; R];
        for (c, &i) in cols.iter_mut().zip(&rows) {
            *c = *if i < n {
                self.disp_col.get(i)
            } else {
                self.vel_col.get(i - n)
            }?;
        }
        let range = self.at..self.at + self.len;
        let picked = self.columns.get_disjoint_mut(cols).ok()?;
        if picked.iter().any(|c| c.len() < range.end) {
            return None;
        }
        Some(picked.map(|c| &mut c[range.clone()]))
    }
}

/// One mass's acceleration for samples `s..` of a block, `W` at a time while they fit in
/// `col` (the block's rows of the column), written to `col`; returns where it stopped. Per
/// sample: the sum from 0 of the mass's link forces (`force`, `BLK` per link) in link
/// order, subtracted where the mass is end a (`terms`), times `inv_mass`; the order does
/// not depend on `W`.
#[inline(always)]
fn acc_chunks<const W: usize>(
    force: &[f64],
    terms: &[(usize, bool)],
    inv_mass: f64,
    col: &mut [f64],
    mut s: usize,
) -> usize {
    while s + W <= col.len() {
        let mut acc = [0.0f64; W];
        for &(j, adds) in terms {
            let Some(f) = force
                .get(j * BLK + s..j * BLK + s + W)
                .and_then(|f| <&[f64; W]>::try_from(f).ok())
            else {
                continue;
            };
            if adds {
                for l in 0..W {
                    acc[l] += f[l];
                }
            } else {
                for l in 0..W {
                    acc[l] -= f[l];
                }
            }
        }
        for (c, a) in col[s..s + W].iter_mut().zip(acc) {
            *c = a * inv_mass;
        }
        s += W;
    }
    s
}

/// Instruction-set level of the block kernel, ordered from least to most capable.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Isa {
    /// Baseline code generation, separate multiply and add.
    Portable,
    /// AVX2 code generation, separate multiply and add (bit-identical to `Portable`).
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    Avx2,
    /// AVX2 with fused multiply-add.
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    Avx2Fma,
    /// AVX-512F with fused multiply-add (bit-identical to `Avx2Fma`).
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    Avx512,
}

impl Isa {
    /// The best level this CPU supports, detected once per process.
    pub(crate) fn detected() -> Isa {
        static LEVEL: OnceLock<Isa> = OnceLock::new();
        *LEVEL.get_or_init(|| {
            #[cfg(target_arch = "x86_64")]
            {
                let avx2 = std::is_x86_feature_detected!("avx2");
                let fma = std::is_x86_feature_detected!("fma");
                let avx512 = std::is_x86_feature_detected!("avx512f");
                match (avx2, fma, avx512) {
                    (true, true, true) => Isa::Avx512,
                    (true, true, false) => Isa::Avx2Fma,
                    (true, false, _) => Isa::Avx2,
                    _ => Isa::Portable,
                }
            }
            #[cfg(not(target_arch = "x86_64"))]
            {
                Isa::Portable
            }
        })
    }
}
