//! Solver tests: the checks listed in docs/model.md, plus errors and initial states.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::needless_range_loop)]

use nalgebra::{DMatrix, DVector};
use wheelvib_model::{Model, Params, RoadWeights};

use super::*;
use crate::solver::Isa;

const DT: f64 = 1e-3;

fn times(n: usize, dt: f64) -> Vec<f64> {
    (0..n).map(|i| i as f64 * dt).collect()
}

/// A deterministic rough road: two sines plus LCG noise (fixed seed).
fn rough_road(t: &[f64], seed: u64) -> Vec<f64> {
    let mut s = seed;
    t.iter()
        .map(|t| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let noise = ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5;
            0.004 * (2.0 * std::f64::consts::PI * 1.7 * t).sin()
                + 0.002 * (2.0 * std::f64::consts::PI * 8.3 * t).sin()
                + 0.001 * noise
        })
        .collect()
}

/// Every column of `lens`-long windows over the whole input ([`run_all`]'s columns).
fn run_windows(
    solver: &mut Solver,
    t: &[f64],
    f: &[f64],
    r: &[f64],
    lens: &[usize],
) -> Vec<Vec<f64>> {
    run_all(solver, t, f, r, lens).0
}

/// The builds this CPU runs (modal and dense) and the portable one (what CPUs without
/// AVX2/FMA run).
fn builds() -> [(SolverMode, Isa); 3] {
    [
        (SolverMode::Modal, Isa::detected()),
        (SolverMode::Dense, Isa::detected()),
        (SolverMode::Modal, Isa::Portable),
    ]
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

#[test]
fn modal_form_is_used_for_the_paper_model() {
    let s = Solver::new(&Model::paper(), DT, InitialState::AtRest).unwrap();
    assert_eq!(s.mode(), SolverMode::Modal, "{:?}", s.modal_fallback());
}

#[test]
fn zero_input_gives_exactly_zero() {
    let m = Model::paper();
    for mode in [SolverMode::Modal, SolverMode::Dense] {
        for init in [InitialState::AtRest, InitialState::StaticEquilibrium] {
            let mut s = Solver::with_mode(&m, DT, init, mode).unwrap();
            let t = times(2000, DT);
            let z = vec![0.0; t.len()];
            let (chunk, sum) = s.process(&t, &z, &z).unwrap();
            for c in 1..chunk.columns.len() {
                assert!(
                    chunk.columns[c].iter().all(|v| *v == 0.0),
                    "column {}",
                    chunk.schema.columns[c]
                );
            }
            assert!(sum.link_peak_rel_m.iter().all(|v| *v == 0.0));
            assert_eq!(sum.abdomen_pelvis_peak_strain, 0.0);
        }
    }
}

#[test]
fn constant_offset_settles_at_the_offset() {
    let m = Model::paper();
    let off = 0.01;
    for mode in [SolverMode::Modal, SolverMode::Dense] {
        // From rest at zero, a step to the offset: after 10 s every mass sits at it.
        let mut s = Solver::with_mode(&m, DT, InitialState::AtRest, mode).unwrap();
        let t = times(10_001, DT);
        let road = vec![off; t.len()];
        let (chunk, _) = s.process(&t, &road, &road).unwrap();
        for i in 0..m.n() {
            let y = chunk.column(chunk.schema.col_disp(i));
            assert!(
                (y[y.len() - 1] - off).abs() < 1e-9,
                "{mode:?} mass {i}: {}",
                y[y.len() - 1]
            );
        }
        // From static equilibrium it is there from the start.
        let mut s = Solver::with_mode(&m, DT, InitialState::StaticEquilibrium, mode).unwrap();
        let (chunk, _) = s.process(&t[..500], &road[..500], &road[..500]).unwrap();
        for i in 0..m.n() {
            for v in chunk.column(chunk.schema.col_disp(i)) {
                assert!((v - off).abs() < 1e-12, "{mode:?} mass {i}: {v}");
            }
            assert!(max_abs(chunk.column(chunk.schema.col_acc(i))) < 1e-8);
        }
    }
}

/// After transients, amplitude and phase per mass equal the frequency response.
///
/// The road is sampled and linearly interpolated (first-order hold), whose fundamental is
/// the sine scaled by sinc²(ω dt / 2) (no phase shift); that factor is applied. dt = 0.2 ms
/// keeps the alias images (which fold onto the fundamental at the samples) below 1e-7.
/// Amplitude and phase come from a least-squares projection over the last whole periods.
#[test]
fn sine_steady_state_matches_frequency_response() {
    let m = Model::paper();
    let dt = 2e-4;
    // (frequency, whole periods that span an integer number of samples)
    for (f, periods) in [(2.0, 10.0), (6.5, 13.0)] {
        let w = 2.0 * std::f64::consts::PI * f;
        let t = times(75_001, dt);
        let road: Vec<f64> = t.iter().map(|t| 0.005 * (w * t).sin()).collect();
        let mut s = Solver::new(&m, dt, InitialState::AtRest).unwrap();
        let (chunk, _) = s.process(&t, &road, &road).unwrap();
        let fr = m.frequency_response(&[f], RoadWeights::SameRoad).unwrap();
        let x = w * dt / 2.0;
        let hold = (x.sin() / x).powi(2);
        let n_tail = (periods / f / dt).round() as usize;
        let start = t.len() - n_tail;
        for i in 0..m.n() {
            let y = chunk.column(chunk.schema.col_disp(i));
            let (mut a, mut b) = (0.0, 0.0);
            for k in start..t.len() {
                a += y[k] * (w * t[k]).sin();
                b += y[k] * (w * t[k]).cos();
            }
            let (a, b) = (2.0 * a / n_tail as f64, 2.0 * b / n_tail as f64);
            let sim = nalgebra::Complex::new(a, b);
            let want = fr.h[i][0] * 0.005 * hold;
            let rel = (sim - want).norm() / want.norm();
            assert!(rel < 1e-6, "{f} Hz mass {i}: rel error {rel:e}");
            let dphase = (sim.arg() - want.arg()).abs();
            assert!(dphase < 1e-6, "{f} Hz mass {i}: phase error {dphase:e}");
        }
    }
}

#[test]
fn window_splitting_is_bit_identical() {
    let m = Model::paper();
    let t = times(10_000, DT);
    let f = rough_road(&t, 7);
    let r = rough_road(&t, 11);
    for (mode, isa) in builds() {
        let mut one = Solver::with_mode(&m, DT, InitialState::StaticEquilibrium, mode).unwrap();
        assert!(one.set_isa(isa));
        let long = run_windows(&mut one, &t, &f, &r, &[t.len()]);
        for lens in [
            &[137usize][..],
            &[1, 2, 3, 7, 129, 250, 1, 64, 127, 128, 129, 1000][..],
        ] {
            let mut s = Solver::with_mode(&m, DT, InitialState::StaticEquilibrium, mode).unwrap();
            assert!(s.set_isa(isa));
            let split = run_windows(&mut s, &t, &f, &r, lens);
            for (c, (x, y)) in long.iter().zip(&split).enumerate() {
                assert!(x == y, "{mode:?} {isa:?} {lens:?}: column {c} differs");
            }
            // The stated requirement, 1e-12 m, holds trivially when bit-identical.
            for i in 0..m.n() {
                let col = one.schema().col_disp(i);
                for (a, b) in long[col].iter().zip(&split[col]) {
                    assert!((a - b).abs() <= 1e-12);
                }
            }
            assert_eq!(s.state(), one.state());
        }
    }
}

/// `process_into` overwrites every row of every column of a reused chunk: a chunk left
/// longer, shorter or equal by earlier windows (and scribbled over) gives exactly what a
/// fresh chunk gives, summary included, in every build.
#[test]
fn reused_chunks_are_overwritten_whole() {
    let m = Model::paper();
    let t = times(3_000, DT);
    let f = rough_road(&t, 3);
    let r = rough_road(&t, 5);
    for (mode, isa) in builds() {
        let mut fresh = Solver::with_mode(&m, DT, InitialState::StaticEquilibrium, mode).unwrap();
        let mut reuse = fresh.clone();
        assert!(fresh.set_isa(isa) && reuse.set_isa(isa));
        let mut out = ResponseChunk::with_capacity(reuse.schema(), 0);
        let mut start = 0;
        for len in [1000usize, 137, 137, 1, 900, 825] {
            let w = start..start + len;
            let (want, want_sum) = fresh
                .process(&t[w.clone()], &f[w.clone()], &r[w.clone()])
                .unwrap();
            let got_sum = reuse
                .process_into(&t[w.clone()], &f[w.clone()], &r[w], &mut out)
                .unwrap();
            assert_eq!(out.len(), len);
            for (c, (a, b)) in want.columns.iter().zip(&out.columns).enumerate() {
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(
                    bits(a),
                    bits(b),
                    "{mode:?} {isa:?} window of {len}: column {c}"
                );
            }
            assert_eq!(format!("{want_sum:?}"), format!("{got_sum:?}"));
            // Scribble over the chunk before the next window.
            for c in &mut out.columns {
                c.iter_mut().for_each(|x| *x = f64::NAN);
            }
            start += len;
        }
    }
}

/// Whether this CPU can run a build, read from the CPU's feature flags here rather than
/// from [`Isa::detected`], so that a detection that leaves a supported build out fails.
fn cpu_runs(isa: Isa) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        let avx2 = std::is_x86_feature_detected!("avx2");
        let fma = std::is_x86_feature_detected!("fma");
        let avx512 = std::is_x86_feature_detected!("avx512f");
        match isa {
            Isa::Portable => true,
            Isa::Avx2 => avx2,
            Isa::Avx2Fma => avx2 && fma,
            Isa::Avx512 => avx2 && fma && avx512,
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        isa == Isa::Portable
    }
}

/// Says on the terminal (past the test harness's capture) that a build was not tested.
fn report_skipped(test: &str, isa: Isa) {
    use std::io::Write as _;
    let _ = writeln!(
        std::io::stderr(),
        "SKIPPED {test}: the {isa:?} build of the solver kernel (this CPU lacks its features)"
    );
}

/// The build the solver picks is the best one this CPU runs: no supported build is left out.
#[test]
fn detected_build_is_the_best_this_cpu_runs() {
    let best = [Isa::Avx512, Isa::Avx2Fma, Isa::Avx2, Isa::Portable]
        .into_iter()
        .find(|&isa| cpu_runs(isa))
        .unwrap();
    assert_eq!(Isa::detected(), best);
}

/// Builds of the kernel compared on this CPU. A level the CPU lacks is reported by name
/// (SKIPPED on stderr); a level it has must run.
///
/// - Builds with the same arithmetic are bit-identical: AVX2 = portable (separate multiply
///   and add), AVX-512 = AVX2+FMA (fused multiply-add); vector width only changes which
///   samples share an instruction, never a sample's operation order.
/// - Fused and separate multiply-add differ in the last bits (one rounding instead of two
///   per term), so the FMA builds are compared with the portable one to 1e-12 of each
///   column's largest magnitude (plus 1e-300 for all-zero columns): the state update is
///   stable, so rounding differences do not grow (the differences observed are in
///   docs/performance.md, well inside this bound). Deterministic inputs, so the margin
///   does not flake.
#[test]
fn simd_paths_agree() {
    let m = Model::paper();
    let t = times(3_000, DT);
    let f = rough_road(&t, 21);
    let r = rough_road(&t, 22);
    for mode in [SolverMode::Modal, SolverMode::Dense] {
        let run = |isa: Isa| {
            let mut s = Solver::with_mode(&m, DT, InitialState::StaticEquilibrium, mode).unwrap();
            let runs = s.set_isa(isa);
            assert_eq!(runs, cpu_runs(isa), "{mode:?}: {isa:?} build available");
            if !runs {
                report_skipped("simd_paths_agree", isa);
            }
            runs.then(|| s.process(&t, &f, &r).unwrap())
        };
        let portable = run(Isa::Portable).unwrap();
        if let Some(avx2) = run(Isa::Avx2) {
            assert_eq!(avx2, portable, "{mode:?}: AVX2 vs portable");
        }
        let Some(fma) = run(Isa::Avx2Fma) else {
            continue;
        };
        if let Some(avx512) = run(Isa::Avx512) {
            assert_eq!(avx512, fma, "{mode:?}: AVX-512 vs AVX2+FMA");
        }
        let ((cf, sf), (cp, sp)) = (&fma, &portable);
        for c in 0..cp.columns.len() {
            let scale = max_abs(&cp.columns[c]) + 1e-300;
            let err = cf.columns[c]
                .iter()
                .zip(&cp.columns[c])
                .fold(0.0f64, |e, (x, y)| e.max((x - y).abs()));
            assert!(
                err <= 1e-12 * scale,
                "{mode:?} column {}: {err:e} vs {scale:e}",
                cp.schema.columns[c]
            );
        }
        for (x, y) in sf.link_peak_rel_m.iter().zip(&sp.link_peak_rel_m) {
            assert!(
                (x - y).abs() <= 1e-12 * y.abs(),
                "{mode:?}: peak {x} vs {y}"
            );
        }
        for (x, y) in sf
            .link_dominant_freq_hz
            .iter()
            .zip(&sp.link_dominant_freq_hz)
        {
            assert!((x - y).abs() <= 1e-9 * y.abs(), "{mode:?}: freq {x} vs {y}");
        }
    }
}

/// Window lengths around the block length (64) and the 16-sample tile, odd ones among
/// them, the state carried from window to window.
const ODD_WINDOWS: [usize; 6] = [1, 63, 64, 65, 1000, 1001];

/// Every column and summary of `lens`-long windows over the whole input, and the final
/// physical state.
pub(crate) fn run_all(
    solver: &mut Solver,
    t: &[f64],
    f: &[f64],
    r: &[f64],
    lens: &[usize],
) -> (Vec<Vec<f64>>, Vec<WindowSummary>, Vec<f64>) {
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); solver.schema().columns.len()];
    let mut sums = Vec::new();
    let (mut start, mut li) = (0, 0);
    while start < t.len() {
        let end = (start + lens[li % lens.len()]).min(t.len());
        let (chunk, sum) = solver
            .process(&t[start..end], &f[start..end], &r[start..end])
            .unwrap();
        for (c, v) in cols.iter_mut().zip(chunk.columns) {
            c.extend(v);
        }
        sums.push(sum);
        start = end;
        li += 1;
    }
    (cols, sums, solver.state())
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// The road-driven and the seat-driven paper model with their inputs (front, rear): two
/// rough roads, or a seat acceleration around 1 g and zeros.
fn both_models(t: &[f64]) -> Vec<(&'static str, Model, Vec<f64>, Vec<f64>)> {
    let full = Model::paper();
    let seat = full.driven_at("seat").unwrap();
    let acc: Vec<f64> = rough_road(t, 9)
        .iter()
        .map(|v| 9.80665 + 400.0 * v)
        .collect();
    vec![
        ("road-driven", full, rough_road(t, 31), rough_road(t, 32)),
        ("seat-driven", seat, acc, vec![0.0; t.len()]),
    ]
}

/// The initial states compared: static equilibrium, at rest, and an explicit state.
fn three_initial_states(n: usize) -> [InitialState; 3] {
    let x0: Vec<f64> = (0..2 * n)
        .map(|i| 1e-3 * ((i as f64) * 0.7).sin())
        .collect();
    [
        InitialState::StaticEquilibrium,
        InitialState::AtRest,
        InitialState::Explicit(x0),
    ]
}

/// The lane recurrences (AVX2+FMA, and AVX-512 where the CPU has it) against the scalar
/// fused recurrence of the same build, bit for bit: every column, every window summary and
/// the final state, on the road-driven and the seat-driven model, from each initial state,
/// in windows of odd lengths. The lane forms must exist for both models (else the lane run
/// would be the scalar one and the comparison empty).
#[test]
fn lane_kernels_equal_the_scalar_fused_path() {
    let t = times(2 * ODD_WINDOWS.iter().sum::<usize>() + 37, DT);
    for (name, model, f, r) in both_models(&t) {
        for init in three_initial_states(model.n()) {
            for isa in [Isa::Avx2Fma, Isa::Avx512] {
                if !cpu_runs(isa) {
                    report_skipped("lane_kernels_equal_the_scalar_fused_path", isa);
                    continue;
                }
                let run = |lanes: bool| {
                    let mut s =
                        Solver::with_mode(&model, DT, init.clone(), SolverMode::Modal).unwrap();
                    assert!(s.set_isa(isa));
                    assert_eq!(s.lane_forms(), (true, true), "{name}: lane forms");
                    s.set_lane_kernel(lanes);
                    run_all(&mut s, &t, &f, &r, &ODD_WINDOWS)
                };
                let (lane_cols, lane_sums, lane_state) = run(true);
                let (cols, sums, state) = run(false);
                let schema = Solver::schema_for(&model);
                for (c, (a, b)) in lane_cols.iter().zip(&cols).enumerate() {
                    assert!(
                        bits(a) == bits(b),
                        "{name} {init:?} {isa:?}: column {} differs",
                        schema.columns[c]
                    );
                }
                assert_eq!(
                    format!("{lane_sums:?}"),
                    format!("{sums:?}"),
                    "{name} {init:?} {isa:?}: summaries"
                );
                assert_eq!(bits(&lane_state), bits(&state), "{name} {init:?} {isa:?}");
            }
        }
    }
}

#[test]
fn modal_matches_dense() {
    let m = Model::paper();
    let t = times(5_000, DT);
    let f = rough_road(&t, 3);
    let r = rough_road(&t, 5);
    let x0: Vec<f64> = (0..22).map(|i| 1e-3 * ((i as f64) * 0.7).sin()).collect();
    for init in [InitialState::StaticEquilibrium, InitialState::Explicit(x0)] {
        let mut a = Solver::with_mode(&m, DT, init.clone(), SolverMode::Modal).unwrap();
        let mut d = Solver::with_mode(&m, DT, init, SolverMode::Dense).unwrap();
        let (ca, sa) = a.process(&t, &f, &r).unwrap();
        let (cd, sd) = d.process(&t, &f, &r).unwrap();
        for c in 1..ca.columns.len() {
            let scale = max_abs(&cd.columns[c]).max(1e-300);
            let err = ca.columns[c]
                .iter()
                .zip(&cd.columns[c])
                .fold(0.0f64, |e, (x, y)| e.max((x - y).abs()));
            assert!(
                err <= 1e-10 * scale,
                "column {}: {err:e} vs {scale:e}",
                ca.schema.columns[c]
            );
        }
        for (x, y) in sa.link_peak_rel_m.iter().zip(&sd.link_peak_rel_m) {
            assert!((x - y).abs() <= 1e-10 * y);
        }
    }
}

/// RK4 with 1e-6 s steps over one sample of the continuous system with linearly
/// interpolated road: an evaluation independent of the matrix exponential.
fn rk4_one_sample(
    m: &Model,
    x: &DVector<f64>,
    r0: [f64; 2],
    r1: [f64; 2],
    dt: f64,
) -> DVector<f64> {
    let ss = m.state_space();
    let steps = (dt / 1e-6).round() as usize;
    let h = dt / steps as f64;
    let rate = [(r1[0] - r0[0]) / dt, (r1[1] - r0[1]) / dt];
    let u = |tau: f64| {
        DVector::from_vec(vec![
            r0[0] + rate[0] * tau,
            r0[1] + rate[1] * tau,
            rate[0],
            rate[1],
        ])
    };
    let f = |tau: f64, x: &DVector<f64>| &ss.a * x + &ss.b * u(tau);
    let mut x = x.clone();
    for k in 0..steps {
        let tau = k as f64 * h;
        let k1 = f(tau, &x);
        let k2 = f(tau + h / 2.0, &(&x + &k1 * (h / 2.0)));
        let k3 = f(tau + h / 2.0, &(&x + &k2 * (h / 2.0)));
        let k4 = f(tau + h, &(&x + &k3 * h));
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    x
}

#[test]
fn discrete_update_matches_rk4() {
    let m = Model::paper();
    let disc = Discretization::new(&m, DT).unwrap();
    let n = m.n();
    let x: Vec<f64> = (0..2 * n)
        .map(|i| {
            if i < n {
                2e-3 * (i as f64).cos()
            } else {
                5e-2 * (i as f64).sin()
            }
        })
        .collect();
    let (r0, r1) = ([0.003, -0.001], [0.0045, 0.002]);
    let got = disc.step(&x, r0, r1);
    let want = rk4_one_sample(&m, &DVector::from_vec(x), r0, r1, DT);
    for (part, range) in [("displacement", 0..n), ("velocity", n..2 * n)] {
        let scale = want.rows(range.start, n).amax();
        let err = range
            .clone()
            .map(|i| (got[i] - want[i]).abs())
            .fold(0.0, f64::max);
        assert!(err <= 1e-10 * scale, "{part}: {err:e} vs {scale:e}");
    }
}

/// Taylor series of the augmented exponential (scaled by 2^-s to norm < 1/2, 30 terms,
/// squared back): a second independent evaluation of Ad, G0, G1.
#[test]
fn discrete_matrices_match_taylor_series() {
    let m = Model::paper();
    for dt in [DT, 1e-4, 0.01] {
        let disc = Discretization::new(&m, dt).unwrap();
        let ss = m.state_space();
        let ns = ss.a.nrows();
        let mut f = DMatrix::zeros(ns + 4, ns + 4);
        f.view_mut((0, 0), (ns, ns)).copy_from(&ss.a);
        f.view_mut((0, ns), (ns, 4)).copy_from(&ss.b);
        f[(ns, ns + 2)] = 1.0;
        f[(ns + 1, ns + 3)] = 1.0;
        let fdt = f * dt;
        let norm = fdt.abs().row_sum().max();
        let s = (norm / 0.5).log2().ceil().max(0.0) as i32;
        let scaled = &fdt / 2f64.powi(s);
        let mut term = DMatrix::<f64>::identity(ns + 4, ns + 4);
        let mut sum = term.clone();
        for k in 1..=30 {
            term = &term * &scaled / k as f64;
            sum += &term;
        }
        for _ in 0..s {
            sum = &sum * &sum;
        }
        let ad = sum.view((0, 0), (ns, ns)).into_owned();
        let g1 = sum.view((0, ns + 2), (ns, 2)).into_owned() / dt;
        let g0 = sum.view((0, ns), (ns, 2)).into_owned() - &g1;
        for (name, x, y) in [
            ("ad", &disc.ad, &ad),
            ("g0", &disc.g0, &g0),
            ("g1", &disc.g1, &g1),
        ] {
            // Column by column, relative to the column's largest entry.
            for j in 0..x.ncols() {
                let scale = y.column(j).amax();
                let err = (x.column(j) - y.column(j)).amax();
                assert!(
                    err <= 1e-10 * scale,
                    "dt {dt} {name} column {j}: {err:e} / {scale:e}"
                );
            }
        }
    }
}

#[test]
fn modal_blocks_are_stable() {
    let m = Model::paper();
    let disc = Discretization::new(&m, DT).unwrap();
    let f = modal::ModalForm::new(&m.state_space().a, &disc).unwrap();
    assert_eq!(2 * f.n_pairs + f.real_diag.len(), 22);
    for b in &f.pair_blocks {
        let det = b[0] * b[3] - b[1] * b[2];
        assert!(det > 0.0 && det < 1.0, "|λd|² = {det}");
    }
    for d in &f.real_diag {
        assert!(*d > 0.0 && *d < 1.0);
    }
}

/// Accelerations from the link list equal the state-space output rows C x + D u.
#[test]
fn accelerations_match_state_space() {
    let m = Model::paper();
    let ss = m.state_space();
    let n = m.n();
    let t = times(2000, DT);
    let f = rough_road(&t, 1);
    let r = rough_road(&t, 2);
    let mut s = Solver::new(&m, DT, InitialState::StaticEquilibrium).unwrap();
    let (chunk, _) = s.process(&t, &f, &r).unwrap();
    let sc = &chunk.schema;
    for k in [0usize, 1, 17, 999, 1999] {
        let mut x = DVector::zeros(2 * n);
        for i in 0..n {
            x[i] = chunk.column(sc.col_disp(i))[k];
            x[n + i] = chunk.column(sc.col_vel(i))[k];
        }
        let rate = |c: &[f64]| if k == 0 { 0.0 } else { (c[k] - c[k - 1]) / DT };
        let u = DVector::from_vec(vec![f[k], r[k], rate(&f), rate(&r)]);
        let y = &ss.c * &x + &ss.d * &u;
        for i in 0..n {
            let want = y[2 * n + i];
            let got = chunk.acc_m_s2(i)[k];
            assert!(
                (got - want).abs() <= 1e-9 * want.abs().max(1e-3),
                "sample {k} mass {i}: {got} vs {want}"
            );
        }
    }
    // Strain and link columns.
    let (ab, pe) = (m.abdomen_index().unwrap(), m.pelvis_index().unwrap());
    for k in 0..t.len() {
        let d = chunk.column(sc.col_disp(ab))[k] - chunk.column(sc.col_disp(pe))[k];
        assert_eq!(chunk.strain()[k], d / 0.10);
        assert_eq!(
            chunk.column(sc.col_link(6))[k],
            d,
            "abdomen_pelvis link is abdomen minus pelvis"
        );
        let tire_road = chunk.column(sc.col_disp(9))[k] - f[k];
        assert_eq!(chunk.column(sc.col_link(11))[k], tire_road);
    }
}

#[test]
fn summary_matches_columns() {
    let m = Model::paper();
    let t = times(3000, DT);
    let f = rough_road(&t, 9);
    let mut s = Solver::new(&m, DT, InitialState::StaticEquilibrium).unwrap();
    let (_, s0) = s.process(&t[..1500], &f[..1500], &f[..1500]).unwrap();
    let (chunk, s1) = s.process(&t[1500..], &f[1500..], &f[1500..]).unwrap();
    assert_eq!((s0.window, s1.window), (0, 1));
    assert_eq!((s1.t_start_s, s1.t_end_s), (t[1500], t[2999]));
    for j in 0..m.link_names().len() {
        let col = chunk.column(chunk.schema.col_link(j));
        let k = col
            .iter()
            .enumerate()
            .fold(0, |b, (i, v)| if v.abs() > col[b].abs() { i } else { b });
        assert_eq!(s1.link_peak_rel_m[j], col[k].abs());
        assert_eq!(s1.link_peak_t_s[j], chunk.t_s()[k]);
        assert!(s1.link_dominant_freq_hz[j] >= 0.0);
    }
    assert_eq!(s1.abdomen_pelvis_peak_strain, max_abs(chunk.strain()));
    assert_eq!(s.windows_done(), 2);
}

#[test]
fn initial_states() {
    let m = Model::paper();
    let n = m.n();
    let t = times(10, DT);
    let road = vec![0.02; 10];
    // Static equilibrium with a raised first sample: no false drop.
    let mut s = Solver::new(&m, DT, InitialState::StaticEquilibrium).unwrap();
    let (c, _) = s.process(&t, &road, &road).unwrap();
    assert!((c.column(c.schema.col_disp(0))[0] - 0.02).abs() < 1e-14);
    // At rest on a raised road: the first row is zero, then the masses move up.
    let mut s = Solver::new(&m, DT, InitialState::AtRest).unwrap();
    let (c, _) = s.process(&t, &road, &road).unwrap();
    assert_eq!(c.column(c.schema.col_disp(9))[0], 0.0);
    assert!(c.column(c.schema.col_disp(9))[9] > 0.0);
    // Explicit: the first row is x0, and free decay matches the dense reference.
    let x0: Vec<f64> = (0..2 * n)
        .map(|i| if i == 2 { 0.01 } else { 0.0 })
        .collect();
    let mut s = Solver::new(&m, DT, InitialState::Explicit(x0.clone())).unwrap();
    for (a, b) in s.state().iter().zip(&x0) {
        assert!((a - b).abs() < 1e-15);
    }
    let z = vec![0.0; 10];
    let (c, _) = s.process(&t, &z, &z).unwrap();
    assert!((c.column(c.schema.col_disp(2))[0] - 0.01).abs() < 1e-15);
    assert!(c.column(c.schema.col_disp(2))[9] < 0.01);
    // When the first road sample is zero, static equilibrium and at rest coincide.
    let mut a = Solver::new(&m, DT, InitialState::StaticEquilibrium).unwrap();
    let mut b = Solver::new(&m, DT, InitialState::AtRest).unwrap();
    let rr = rough_road(&t, 4);
    let mut rr0 = rr.clone();
    rr0[0] = 0.0;
    assert_eq!(
        a.process(&t, &rr0, &rr0).unwrap().0,
        b.process(&t, &rr0, &rr0).unwrap().0
    );
    assert!(matches!(
        Solver::new(&m, DT, InitialState::Explicit(vec![0.0; 3])),
        Err(SolverError::BadInitialState {
            len: 3,
            expected: 22
        })
    ));
    let mut bad = vec![0.0; 22];
    bad[4] = f64::NAN;
    assert!(matches!(
        Solver::new(&m, DT, InitialState::Explicit(bad)),
        Err(SolverError::NonFiniteInitialState { index: 4 })
    ));
}

#[test]
fn input_errors_leave_state_untouched() {
    let m = Model::paper();
    let mut s = Solver::new(&m, DT, InitialState::default()).unwrap();
    assert!(matches!(
        Solver::new(&m, 0.0, InitialState::default()),
        Err(SolverError::BadDt { .. })
    ));
    let t = times(100, DT);
    let f = rough_road(&t, 1);
    assert!(matches!(
        s.process(&t, &f, &f[..99]),
        Err(SolverError::LengthMismatch { .. })
    ));
    assert!(matches!(
        s.process(&[], &[], &[]),
        Err(SolverError::EmptyWindow)
    ));
    let mut nan = f.clone();
    nan[42] = f64::NAN;
    assert!(matches!(
        s.process(&t, &f, &nan),
        Err(SolverError::NonFinite {
            column: "rear_m",
            index: 42,
            ..
        })
    ));
    let mut tj = t.clone();
    tj[50] += 1e-4;
    assert!(matches!(
        s.process(&tj, &f, &f),
        Err(SolverError::DtMismatch { index: 50, .. })
    ));
    assert_eq!(s.windows_done(), 0);
    s.process(&t[..50], &f[..50], &f[..50]).unwrap();
    // A gap between windows.
    assert!(matches!(
        s.process(&t[51..], &f[51..], &f[51..]),
        Err(SolverError::DtMismatch { index: 0, .. })
    ));
    let (c, _) = s.process(&t[50..], &f[50..], &f[50..]).unwrap();
    let mut fresh = Solver::new(&m, DT, InitialState::default()).unwrap();
    let (whole, _) = fresh.process(&t, &f, &f).unwrap();
    assert_eq!(c.column(3), &whole.column(3)[50..]);
}

#[test]
fn rear_delay_reaches_the_solver() {
    // One road plus speed through RoadDelay: with a very long wheelbase delay the rear tyre
    // starts moving later than the front.
    let params = Params::paper();
    let m = params.build().unwrap();
    let t = times(400, DT);
    let road: Vec<f64> = t
        .iter()
        .map(|t| if *t >= 0.01 { 0.01 } else { 0.0 })
        .collect();
    let mut d = RoadDelay::new(0.45, Some(1.5)).unwrap();
    let (front, rear) = d.push(&t, &road, None).unwrap();
    let k_delay = (0.3 / DT).round() as usize + 10;
    assert!(rear[k_delay - 1].abs() < 1e-12);
    assert!(rear[k_delay + 1] > 0.0);
    let mut s = Solver::new(&m, DT, InitialState::AtRest).unwrap();
    let (c, _) = s.process(&t, &front, &rear).unwrap();
    assert!(c.column(c.schema.col_disp(9))[100] > 1e-4);
    assert!(c.column(c.schema.col_disp(10))[100].abs() < c.column(c.schema.col_disp(9))[100]);
}

#[test]
fn paper_analyses() {
    let m = Model::paper();
    let rows = analysis::table3(&m).unwrap();
    assert_eq!(rows.len(), 7);
    for r in &rows {
        assert!(r.rel_amplitude_mm.is_finite() && r.rel_amplitude_mm > 0.0);
        assert!(r.time_s >= 0.0 && r.time_s <= analysis::TABLE3_DURATION_S);
        assert!(r.freq_hz > 0.25 && r.freq_hz < 30.0);
        // The run's maximum is at least the steady-state relative amplitude (minus the
        // sampling of the peak).
        assert!(
            r.rel_amplitude_mm >= 0.99 * r.steady_rel_amplitude_mm,
            "{r:?}"
        );
    }
    for (r, p) in rows.iter().zip(&analysis::PAPER_TABLE3) {
        assert_eq!(r.paper, *p);
    }
    let st = analysis::strain_check(&m).unwrap();
    assert!(st.peak_strain > 0.0 && st.below_critical);
    assert_eq!(
        (st.critical_strain, st.paper_strain),
        (analysis::CRITICAL_STRAIN, analysis::PAPER_STRAIN)
    );
    let c = analysis::acceleration_ratio_curve(&m, "pelvis", "seat", 0.5, 11.0, 106).unwrap();
    assert_eq!(c.freqs_hz.len(), 106);
    assert!((c.freqs_hz[105] - 11.0).abs() < 1e-12);
    assert!(
        (c.ratio[0] - 1.0).abs() < 0.05,
        "at 0.5 Hz the body moves with the seat: {}",
        c.ratio[0]
    );
    let sine = analysis::sine_response(&m, 0.005, 2.0, 3.0, 1e-3).unwrap();
    for ms in &sine.masses {
        let rel =
            (ms.last_period_amplitude_m - ms.steady_amplitude_m).abs() / ms.steady_amplitude_m;
        assert!(rel < 0.01, "{}: {rel}", ms.name);
    }
}

/// The rows of the Markdown table in `doc` whose header line starts with `header`: cells
/// trimmed, backticks dropped, the separator row skipped.
fn doc_table(doc: &str, header: &str) -> Vec<Vec<String>> {
    let mut lines = doc.lines().skip_while(|l| !l.starts_with(header));
    assert!(
        lines.next().is_some(),
        "no table `{header}` in docs/model.md"
    );
    lines
        .skip(1)
        .take_while(|l| l.starts_with('|'))
        .map(|l| {
            l.trim_matches('|')
                .split('|')
                .map(|c| c.trim().replace('`', ""))
                .collect()
        })
        .collect()
}

/// `"5.7 %"` → 0.057, `"5.0 mm"` → 0.005, `"0.0368"` → 0.0368.
fn doc_value(cell: &str) -> f64 {
    let (v, scale) = match cell.split_once(' ') {
        Some((v, "%")) => (v, 0.01),
        Some((v, "mm")) => (v, 1e-3),
        None => (cell, 1.0),
        Some(_) => panic!("docs/model.md: unexpected unit in `{cell}`"),
    };
    let v: f64 = v
        .parse()
        .unwrap_or_else(|e| panic!("docs/model.md: `{cell}` is not a number: {e}"));
    v * scale
}

/// The equation, section and table numbers a piece of text refers to: `(12)`, `Section
/// 3.1`, `Table 2`, in order (`Eqs. (12)-(13)` and `Eqs. (12) and (13)` give the same).
fn references(text: &str) -> Vec<String> {
    let words: Vec<&str> = text
        .split(|c: char| c.is_whitespace() || c == '-' || c == ',' || c == ':')
        .filter(|w| !w.is_empty())
        .collect();
    let mut refs = Vec::new();
    for (i, w) in words.iter().enumerate() {
        let w = w.trim_end_matches('.');
        if w.starts_with('(') && w.ends_with(')') && w[1..w.len() - 1].parse::<u32>().is_ok() {
            refs.push(w.to_string());
        } else if (w == "Section" || w == "Table") && i + 1 < words.len() {
            refs.push(format!("{w} {}", words[i + 1].trim_end_matches('.')));
        }
    }
    refs
}

/// The paper's numbers that `wheelvib paper` prints beside the model's, against their
/// transcription in docs/model.md; and the errata it lists against that page's list (same
/// count, same order, each naming the same equations, section or table).
#[test]
fn paper_numbers_match_docs_model_md() {
    let doc = include_str!("../../../docs/model.md");
    let table3 = doc_table(doc, "| mass | pair | relative amplitude [mm] |");
    assert_eq!(table3.len(), analysis::PAPER_TABLE3.len());
    for (row, p) in table3.iter().zip(&analysis::PAPER_TABLE3) {
        let got = (p.mass, p.pair, p.rel_amplitude_mm, p.freq_hz, p.time_s);
        let want = (
            row[0].as_str(),
            row[1].as_str(),
            doc_value(&row[2]),
            doc_value(&row[3]),
            doc_value(&row[4]),
        );
        assert_eq!(got, want);
        // The pair's masses are the ones its name gives.
        assert_eq!(format!("{}-{}", p.a, p.b), p.pair.to_lowercase());
    }
    let printed: std::collections::HashMap<String, f64> = doc_table(doc, "| quantity | paper |")
        .into_iter()
        .map(|r| (r[0].clone(), doc_value(&r[1])))
        .collect();
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
    assert!(close(
        printed["input amplitude Y0"],
        analysis::PAPER_AMPLITUDE_M
    ));
    assert!(close(
        printed["abdomen–pelvis strain"],
        analysis::PAPER_STRAIN
    ));
    assert!(close(
        printed["critical strain (Patil and Palanichamy)"],
        analysis::CRITICAL_STRAIN
    ));
    assert!(close(
        printed["goodness of fit, Fig. 2"],
        analysis::PAPER_GOODNESS_OF_FIT
    ));

    let errata: Vec<&str> = doc
        .lines()
        .skip_while(|l| *l != "## Errata")
        .take_while(|l| !l.starts_with("Further inconsistencies"))
        .filter_map(|l| l.split_once(". **").map(|(_, rest)| rest))
        .filter_map(|rest| rest.split_once("**").map(|(label, _)| label))
        .collect();
    assert_eq!(errata.len(), analysis::ERRATA.len(), "{errata:?}");
    for (label, e) in errata.iter().zip(analysis::ERRATA) {
        let head = e.split_once(';').map_or(*e, |(h, _)| h);
        assert!(!references(label).is_empty(), "{label}");
        assert_eq!(references(label), references(head), "`{label}` vs `{e}`");
    }
}

#[test]
fn throughput_helper_runs() {
    let v = throughput_samples_per_s(&Model::paper(), 1.0, SolverMode::Modal).unwrap();
    assert!(v > 0.0 && v.is_finite());
    let t = crate::throughput(&Model::paper(), 3.0, SolverMode::Modal).unwrap();
    assert!(t.best_samples_per_s >= t.median_samples_per_s && t.median_samples_per_s > 0.0);
    let seat = Model::paper().driven_at("seat").unwrap();
    let t = crate::throughput(&seat, 2.0, SolverMode::Modal).unwrap();
    assert!(t.best_samples_per_s >= t.median_samples_per_s && t.median_samples_per_s > 0.0);
}

/// FNV-1a over the bits of every column and every summary value of `lens`-long windows.
fn fingerprint(solver: &mut Solver, t: &[f64], f: &[f64], r: &[f64], lens: &[usize]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut eat = |x: f64| {
        for b in x.to_bits().to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    let (mut start, mut li) = (0, 0);
    while start < t.len() {
        let end = (start + lens[li % lens.len()]).min(t.len());
        let (chunk, sum) = solver
            .process(&t[start..end], &f[start..end], &r[start..end])
            .unwrap();
        for c in &chunk.columns {
            c.iter().for_each(|&x| eat(x));
        }
        let s = &sum;
        for v in [
            &s.link_peak_rel_m,
            &s.link_peak_t_s,
            &s.link_dominant_freq_hz,
        ] {
            v.iter().for_each(|&x| eat(x));
        }
        eat(s.abdomen_pelvis_peak_strain);
        start = end;
        li += 1;
    }
    h
}

/// Every column and summary bit for bit as the builds gave them before the AVX2 lane kernel
/// and the packed output map (fingerprints recorded from that version of the solver, fused
/// and separate multiply-add): the road-driven and the seat-driven model from static
/// equilibrium and from rest, in windows of odd lengths.
#[test]
fn output_is_bit_identical_to_the_recorded_builds() {
    let t = times(2 * ODD_WINDOWS.iter().sum::<usize>() + 37, DT);
    let mut got = Vec::new();
    for (name, model, f, r) in both_models(&t) {
        for init in [InitialState::StaticEquilibrium, InitialState::AtRest] {
            for isa in [Isa::Portable, Isa::Avx2Fma] {
                if !cpu_runs(isa) {
                    report_skipped("output_is_bit_identical_to_the_recorded_builds", isa);
                    continue;
                }
                let mut s = Solver::with_mode(&model, DT, init.clone(), SolverMode::Modal).unwrap();
                assert!(s.set_isa(isa));
                let h = fingerprint(&mut s, &t, &f, &r, &ODD_WINDOWS);
                got.push(format!("{name} {init:?} {isa:?} {h:#018x}"));
            }
        }
    }
    // Recorded with the solver of commit c71755a (scalar recurrences; AVX2+FMA here).
    let want = [
        "road-driven StaticEquilibrium Portable 0x8bbc2abc0c5eb134",
        "road-driven StaticEquilibrium Avx2Fma 0xafff1fa15278a663",
        "road-driven AtRest Portable 0x52cecb01fdc027c1",
        "road-driven AtRest Avx2Fma 0x0afab313460378ed",
        "seat-driven StaticEquilibrium Portable 0xe578cf250713ca86",
        "seat-driven StaticEquilibrium Avx2Fma 0x6db84474d05bcc62",
        "seat-driven AtRest Portable 0x123afaa7467606ad",
        "seat-driven AtRest Avx2Fma 0x7bb2a7b3bc6fe1e4",
    ];
    for g in &got {
        assert!(want.contains(&g.as_str()), "{g} (recorded: {want:#?})");
    }
}

/// Column subsets ([`Solver::set_columns`]): for random subsets and a few fixed ones, every
/// computed column is bit for bit the full run's, every other solved column is NaN, and
/// the summaries are the full run's, in every build this CPU runs, modal and dense, on the
/// road-driven and the seat-driven model, across windows of odd lengths. The closure holds
/// what was asked for and what accelerations need, and leaves something out when little
/// is asked for (so the comparison is not of two full runs).
#[test]
fn column_subsets_equal_the_full_run() {
    let t = times(ODD_WINDOWS.iter().sum::<usize>() + 100, DT);
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut coin = move |p: f64| {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        ((seed >> 11) as f64 / (1u64 << 53) as f64) < p
    };
    for (name, model, f, r) in both_models(&t) {
        let schema = Solver::schema_for(&model);
        let strain = schema.col_strain();
        let solved: Vec<usize> = (0..=strain).filter(|&c| schema.is_solved(c)).collect();
        let mut subsets = vec![ColumnSet::none(&schema), ColumnSet::all(&schema)];
        // What `--tables windows,exposure,alarms` reads.
        let mut typical = ColumnSet::none(&schema);
        for m in ["head", "torso", "abdomen", "pelvis", "seat"] {
            typical.insert_name(&schema, &format!("{m}_acc_m_s2"));
        }
        subsets.push(typical);
        let mut one_vel = ColumnSet::none(&schema);
        one_vel.insert_name(&schema, "head_vel_m_s");
        subsets.push(one_vel);
        for p in [0.1, 0.3, 0.6] {
            let mut s = ColumnSet::none(&schema);
            for &c in &solved {
                if coin(p) {
                    s.insert(c);
                }
            }
            subsets.push(s);
        }
        for mode in [SolverMode::Modal, SolverMode::Dense] {
            for isa in [Isa::Portable, Isa::Avx2, Isa::Avx2Fma, Isa::Avx512] {
                if !cpu_runs(isa) {
                    report_skipped("column_subsets_equal_the_full_run", isa);
                    continue;
                }
                let solver = || {
                    let mut s =
                        Solver::with_mode(&model, DT, InitialState::StaticEquilibrium, mode)
                            .unwrap();
                    assert!(s.set_isa(isa));
                    s
                };
                let mut full = solver();
                assert_eq!(full.computed_columns().iter().collect::<Vec<_>>(), solved);
                let (want, want_sums, _) = run_all(&mut full, &t, &f, &r, &ODD_WINDOWS);
                for (k, wanted) in subsets.iter().enumerate() {
                    let what = format!("{name} {mode:?} {isa:?} subset {k}");
                    let mut s = solver();
                    s.set_columns(wanted);
                    let on = s.computed_columns();
                    for c in wanted.iter().filter(|c| solved.contains(c)) {
                        assert!(on.contains(c), "{what}: {} asked for", schema.columns[c]);
                    }
                    // An acceleration's links need the velocities of their ends.
                    let full_of = |i: usize| model.drive().map_or(i, |d| d.mass_to_full[i]);
                    for i in 0..model.n() {
                        let acc = schema.col_acc(full_of(i));
                        if on.contains(acc) {
                            for l in model.links() {
                                let ends = [l.a, l.b];
                                if ends.contains(&wheelvib_model::LinkEnd::Mass(i)) {
                                    for e in ends {
                                        if let wheelvib_model::LinkEnd::Mass(m) = e {
                                            assert!(
                                                on.contains(schema.col_vel(full_of(m))),
                                                "{what}"
                                            );
                                        }
                                    }
                                }
                            }
                        }
                    }
                    if k == 0 {
                        // Nothing asked for: no velocity and no acceleration.
                        for i in 0..model.n() {
                            let j = full_of(i);
                            assert!(!on.contains(schema.col_vel(j)), "{what}");
                            assert!(!on.contains(schema.col_acc(j)), "{what}");
                        }
                    }
                    let (got, sums, _) = run_all(&mut s, &t, &f, &r, &ODD_WINDOWS);
                    for &c in &solved {
                        if on.contains(c) {
                            assert!(
                                bits(&got[c]) == bits(&want[c]),
                                "{what}: {} differs",
                                schema.columns[c]
                            );
                        } else {
                            assert!(
                                got[c].iter().all(|x| x.is_nan()),
                                "{what}: {} not NaN",
                                schema.columns[c]
                            );
                        }
                    }
                    assert_eq!(format!("{sums:?}"), format!("{want_sums:?}"), "{what}");
                }
            }
        }
    }
}

/// Back to every column after a subset, mid-stream: the rest of the stream is the full
/// run's, bit for bit.
#[test]
fn all_columns_again_after_a_subset() {
    let m = Model::paper();
    let t = times(3_000, DT);
    let f = rough_road(&t, 41);
    let r = rough_road(&t, 42);
    let mut full = Solver::new(&m, DT, InitialState::StaticEquilibrium).unwrap();
    let mut s = full.clone();
    let schema = s.schema();
    s.set_columns(&ColumnSet::none(&schema));
    let (_, _) = full.process(&t[..1000], &f[..1000], &r[..1000]).unwrap();
    let (_, _) = s.process(&t[..1000], &f[..1000], &r[..1000]).unwrap();
    s.set_columns(&ColumnSet::all(&schema));
    let (a, sa) = full.process(&t[1000..], &f[1000..], &r[1000..]).unwrap();
    let (b, sb) = s.process(&t[1000..], &f[1000..], &r[1000..]).unwrap();
    for c in 0..a.columns.len() {
        assert!(bits(&a.columns[c]) == bits(&b.columns[c]), "column {c}");
    }
    assert_eq!(format!("{sa:?}"), format!("{sb:?}"));
}
