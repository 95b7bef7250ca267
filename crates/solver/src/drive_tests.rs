//! Solver tests for models driven at a mass (measured acceleration in, the occupant out).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::needless_range_loop)]

use nalgebra::DVector;
use wheelvib_model::{Model, RoadWeights};

use super::*;
use crate::solver::Isa;

fn times(n: usize, dt: f64) -> Vec<f64> {
    (0..n).map(|i| i as f64 * dt).collect()
}

/// A deterministic smooth random signal: a sum of sines with LCG phases (fixed seed),
/// amplitude about 1.
fn multisine(t: &[f64], seed: u64, f_max_hz: f64) -> Vec<f64> {
    let mut s = seed;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let comps: Vec<(f64, f64, f64)> = (0..24)
        .map(|k| {
            let f = 0.3 * (f_max_hz / 0.3f64).powf(k as f64 / 23.0);
            (f, 0.3 / (1.0 + f / 4.0), std::f64::consts::TAU * next())
        })
        .collect();
    t.iter()
        .map(|t| {
            comps
                .iter()
                .map(|(f, a, p)| a * (std::f64::consts::TAU * f * t + p).sin())
                .sum()
        })
        .collect()
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

/// Normalised r.m.s. difference `rms(a − b) / rms(b)`.
fn nrms(a: &[f64], b: &[f64]) -> f64 {
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    rms(&d) / rms(b)
}

fn solve_driven(
    model: &Model,
    dt: f64,
    t: &[f64],
    acc: &[f64],
    window: usize,
) -> (ResponseChunk, Vec<WindowSummary>) {
    let mut s = Solver::new(model, dt, InitialState::StaticEquilibrium).unwrap();
    assert!(s.is_driven());
    let zeros = vec![0.0; t.len()];
    let mut all: Option<ResponseChunk> = None;
    let mut sums = Vec::new();
    let mut start = 0;
    while start < t.len() {
        let end = (start + window).min(t.len());
        let (chunk, sum) = s
            .process(&t[start..end], &acc[start..end], &zeros[start..end])
            .unwrap();
        sums.push(sum);
        match &mut all {
            None => all = Some(chunk),
            Some(a) => {
                for (c, v) in a.columns.iter_mut().zip(chunk.columns) {
                    c.extend(v);
                }
            }
        }
        start = end;
    }
    (all.unwrap(), sums)
}

/// Fine-step Taylor integration of `M z̈ + C ż + K z = −M 1 a(t)` with `a` linear on each
/// sample interval: 16 sub-steps per sample, Taylor series of order 14 on the state ODE
/// `x' = A x + b a(t)` (derivatives by recursion, `a'' = 0`). Independent of the solver's
/// matrix exponential. Returns `[z; ż]` at every sample.
fn taylor_reference(model: &Model, dt: f64, acc: &[f64], x0: &[f64]) -> Vec<Vec<f64>> {
    let ss = model.state_space();
    let a = &ss.a;
    let ns = a.nrows();
    let b = DVector::from_fn(ns, |i, _| ss.b[(i, 0)]);
    let mut x = DVector::from_column_slice(x0);
    let mut out = vec![x.iter().copied().collect::<Vec<f64>>()];
    let sub = 16;
    let h = dt / sub as f64;
    for k in 1..acc.len() {
        let slope = (acc[k] - acc[k - 1]) / dt;
        for j in 0..sub {
            let u0 = acc[k - 1] + slope * (j as f64 * h);
            // d^m x / dt^m at the sub-step start.
            let mut d: DVector<f64> = a * &x + &b * u0;
            let mut sum = x.clone() + &d * h;
            let mut fact = h;
            for m in 2..=14 {
                let forcing = if m == 2 {
                    &b * slope
                } else {
                    DVector::zeros(ns)
                };
                d = a * &d + forcing;
                fact *= h / m as f64;
                sum += &d * fact;
            }
            x = sum;
        }
        out.push(x.iter().copied().collect());
    }
    out
}

/// A drive acceleration that is exactly linear between samples: the solver's response
/// equals an independent fine-step integration to 1e-10 of each column's scale.
#[test]
fn piecewise_linear_drive_matches_fine_step_integration() {
    let full = Model::paper();
    for drive in ["seat", "suspension", "pelvis"] {
        let model = full.driven_at(drive).unwrap();
        let dt = 1e-3;
        let t = times(1500, dt);
        let acc: Vec<f64> = multisine(&t, 7, 40.0).iter().map(|v| 3.0 * v).collect();
        let (chunk, _) = solve_driven(&model, dt, &t, &acc, 1000);
        let n = model.n();
        // The solver's first sample is static equilibrium under acc[0].
        let z0 = model.static_displacement([acc[0], 0.0]).unwrap();
        let mut x0 = z0.clone();
        x0.extend(std::iter::repeat_n(0.0, n));
        let reference = taylor_reference(&model, dt, &acc, &x0);
        let schema = &chunk.schema;
        let info = model.drive().unwrap();
        for (i, &fi) in info.mass_to_full.iter().enumerate() {
            for (col, state) in [(schema.col_disp(fi), i), (schema.col_vel(fi), n + i)] {
                let got = chunk.column(col);
                let want: Vec<f64> = reference.iter().map(|x| x[state]).collect();
                let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let err = got
                    .iter()
                    .zip(&want)
                    .fold(0.0f64, |m, (g, w)| m.max((g - w).abs()));
                assert!(
                    err <= 1e-10 * scale,
                    "{drive}: {} err {err:e} of {scale:e}",
                    schema.columns[col]
                );
            }
            // Absolute acceleration: ż' + a from the reference state.
            let ss = model.state_space();
            let acc_col = chunk.column(schema.col_acc(fi));
            let mut worst = 0.0f64;
            let mut scale = 0.0f64;
            for (k, x) in reference.iter().enumerate() {
                let xv = DVector::from_column_slice(x);
                let zdd = (ss.a.row(n + i) * &xv)[0] + ss.b[(n + i, 0)] * acc[k];
                let want = zdd + acc[k];
                worst = worst.max((acc_col[k] - want).abs());
                scale = scale.max(want.abs());
            }
            assert!(worst <= 1e-10 * scale, "{drive} acc {fi}: {worst:e}");
        }
        // The drive mass's own acceleration is the input; its displacement is not solved.
        let d = info.full_index;
        assert_eq!(chunk.column(schema.col_acc(d)), &acc[..]);
        assert!(chunk.column(schema.col_disp(d)).iter().all(|v| v.is_nan()));
        assert!(!schema.is_solved(schema.col_disp(d)));
        assert!(!schema.is_solved(ResponseSchema::COL_FRONT));
    }
}

/// A road-driven run gives the seat acceleration; driving the seat sub-model with that
/// sampled signal reproduces the body response up to the first-order-hold interpolation
/// error of the seat signal: about 2e-4 of the abdomen–pelvis motion and a few 1e-4 of the
/// head acceleration at 1 kHz, shrinking at least fourfold per doubling of the rate
/// (faster at first, while the ripple of the tyre modes near 300 Hz dominates, then
/// fourfold: second order).
#[test]
fn seat_drive_reproduces_the_road_run() {
    let full = Model::paper();
    let seat_model = full.driven_at("seat").unwrap();
    let fi = |name: &str| full.mass_index(name).unwrap();
    let mut errs = Vec::new();
    for fs in [1000.0, 2000.0, 4000.0, 8000.0] {
        let dt = 1.0 / fs;
        let t = times((8.0 * fs) as usize + 1, dt);
        // A smooth rough road starting at rest at zero (ISO class C level, a few mm).
        let road: Vec<f64> = multisine(&t, 11, 20.0)
            .iter()
            .zip(&t)
            .map(|(v, t)| 0.004 * v * (t / 0.5).min(1.0).powi(2))
            .collect();
        let mut s = Solver::new(&full, dt, InitialState::AtRest).unwrap();
        let (road_run, _) = s.process(&t, &road, &road).unwrap();
        let sch = &road_run.schema;
        let seat_acc = road_run.column(sch.col_acc(fi("seat"))).to_vec();
        let (driven, _) = solve_driven(&seat_model, dt, &t, &seat_acc, 1000);
        let dsch = &driven.schema;
        let ap = full
            .link_names()
            .iter()
            .position(|l| l == "abdomen_pelvis")
            .unwrap();
        let skip = (1.0 * fs) as usize;
        let e_ap = nrms(
            &driven.column(dsch.col_link(ap))[skip..],
            &road_run.column(sch.col_link(ap))[skip..],
        );
        let e_head = nrms(
            &driven.column(dsch.col_acc(fi("head")))[skip..],
            &road_run.column(sch.col_acc(fi("head")))[skip..],
        );
        // Relative displacement head − seat, exact in both frames.
        let head_rel_full: Vec<f64> = road_run
            .column(sch.col_disp(fi("head")))
            .iter()
            .zip(road_run.column(sch.col_disp(fi("seat"))))
            .map(|(h, s)| h - s)
            .collect();
        let e_rel = nrms(
            &driven.column(dsch.col_disp(fi("head")))[skip..],
            &head_rel_full[skip..],
        );
        if fs == 1000.0 {
            assert!(
                e_ap < 3e-4 && e_head < 1e-3 && e_rel < 1e-3,
                "{e_ap} {e_head} {e_rel}"
            );
        }
        errs.push((e_ap, e_head));
    }
    for (k, w) in errs.windows(2).enumerate() {
        for (coarse, fine) in [(w[0].0, w[1].0), (w[0].1, w[1].1)] {
            let ratio = coarse / fine;
            assert!(ratio > 3.5, "ratio {ratio} ({errs:?})");
            if k == errs.len() - 2 {
                assert!(ratio < 5.0, "last doubling: ratio {ratio} ({errs:?})");
            }
        }
    }
}

/// A sine at the drive mass: after the transients, each solved mass moves with the
/// sub-model's frequency response (amplitude and phase).
#[test]
fn sine_drive_gives_the_frequency_response() {
    let full = Model::paper();
    let model = full.driven_at("seat").unwrap();
    let dt = 1e-3;
    for f in [1.5, 4.0, 9.0] {
        let w = std::f64::consts::TAU * f;
        let t = times(12_001, dt);
        let acc: Vec<f64> = t.iter().map(|t| (w * t).sin()).collect();
        let (chunk, _) = solve_driven(&model, dt, &t, &acc, 997);
        let fr = model
            .frequency_response(&[f], RoadWeights::SameRoad)
            .unwrap();
        let info = model.drive().unwrap();
        let tail = 8000..t.len();
        for (i, &fi) in info.mass_to_full.iter().enumerate() {
            let y = chunk.column(chunk.schema.col_acc(fi));
            // Least-squares fit of y ≈ p sin + q cos over whole periods of the tail.
            let (mut ss, mut sc, mut cc, mut ys, mut yc) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for k in tail.clone() {
                let (sn, cs) = (w * t[k]).sin_cos();
                ss += sn * sn;
                sc += sn * cs;
                cc += cs * cs;
                ys += y[k] * sn;
                yc += y[k] * cs;
            }
            let det = ss * cc - sc * sc;
            let p = (ys * cc - yc * sc) / det;
            let q = (yc * ss - ys * sc) / det;
            // y = Im(H e^{jwt}) = Re(H) sin + Im(H) cos, with the sampled sine's
            // first-order-hold reconstruction: its fundamental is sinc²(f dt) of the sine's.
            let x = std::f64::consts::PI * f * dt;
            let h = fr.h[i][0] * (x.sin() / x).powi(2);
            let err = ((p - h.re).powi(2) + (q - h.im).powi(2)).sqrt();
            let tol = 1e-6 * h.norm();
            assert!(
                err < tol,
                "{f} Hz mass {fi}: ({p}, {q}) vs {h}, err {err:e}"
            );
        }
    }
}

/// Window splitting changes nothing (bit for bit), in every build, and windows see the
/// unsolved links as NaN.
#[test]
fn driven_window_splitting_is_bit_identical() {
    let full = Model::paper();
    let model = full.driven_at("seat").unwrap();
    let dt = 1e-3;
    let t = times(4321, dt);
    let acc: Vec<f64> = multisine(&t, 3, 60.0)
        .iter()
        .map(|v| 9.80665 + 2.0 * v)
        .collect();
    for (mode, isa) in [
        (SolverMode::Modal, Isa::detected()),
        (SolverMode::Dense, Isa::detected()),
        (SolverMode::Modal, Isa::Portable),
    ] {
        let run = |lens: &[usize]| {
            let mut s =
                Solver::with_mode(&model, dt, InitialState::StaticEquilibrium, mode).unwrap();
            assert!(s.set_isa(isa));
            let zeros = vec![0.0; t.len()];
            let (cols, sums, _) = crate::tests::run_all(&mut s, &t, &acc, &zeros, lens);
            (cols, sums)
        };
        let (one, sums) = run(&[t.len()]);
        for lens in [&[1000usize][..], &[1, 2, 3, 64, 65, 999], &[17]] {
            let (split, _) = run(lens);
            for (a, b) in one.iter().zip(&split) {
                let same = a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
                assert!(same, "{mode:?} {isa:?} {lens:?}");
            }
        }
        let ss = &sums[0];
        let sfs = full
            .link_names()
            .iter()
            .position(|l| l == "seat_suspension")
            .unwrap();
        assert!(ss.link_peak_rel_m[sfs].is_nan());
        assert!(ss.link_peak_rel_m[0] > 0.0);
        assert!(ss.abdomen_pelvis_peak_strain > 0.0);
    }
}

/// The seat-driven modal and dense updates agree; the drive model's modes are stable.
#[test]
fn driven_modal_matches_dense() {
    let full = Model::paper();
    let model = full.driven_at("seat").unwrap();
    let dt = 1e-3;
    let t = times(3000, dt);
    let acc = multisine(&t, 5, 30.0);
    let zeros = vec![0.0; t.len()];
    let mut m = Solver::with_mode(&model, dt, InitialState::AtRest, SolverMode::Modal).unwrap();
    assert_eq!(m.mode(), SolverMode::Modal, "{:?}", m.modal_fallback());
    let mut d = Solver::with_mode(&model, dt, InitialState::AtRest, SolverMode::Dense).unwrap();
    let (a, _) = m.process(&t, &acc, &zeros).unwrap();
    let (b, _) = d.process(&t, &acc, &zeros).unwrap();
    for c in 0..a.columns.len() {
        if !a.schema.is_solved(c) {
            continue;
        }
        let scale = b.columns[c].iter().fold(1e-30f64, |m, v| m.max(v.abs()));
        for (x, y) in a.columns[c].iter().zip(&b.columns[c]) {
            assert!((x - y).abs() <= 1e-9 * scale, "{}", a.schema.columns[c]);
        }
    }
}
