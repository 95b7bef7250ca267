//! Solver throughput: samples per second of `process_into` (every response column and the
//! window summary), 1 s windows at 1 kHz, one core: road-driven modal and dense, and the
//! model driven at the seat (a seat-pad acceleration record); road-driven modal computing
//! only what `--tables windows,exposure,alarms` reads (link columns, strain, the
//! accelerations of head, torso, abdomen, pelvis and seat: [`Solver::set_columns`]);
//! the rear road input of a road profile with a speed column ([`RoadDelay`]); and the dense
//! reference ([`DenseReference`], the C baseline's loop).

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use wheelvib_model::Model;
use wheelvib_solver::reference::DenseReference;
use wheelvib_solver::{ColumnSet, InitialState, ResponseChunk, RoadDelay, Solver, SolverMode};

fn bench_process(c: &mut Criterion) {
    let full = Model::paper();
    let seat = match full.driven_at("seat") {
        Ok(m) => m,
        Err(e) => panic!("seat model: {e}"),
    };
    let dt_s = 1e-3;
    let win = 1000;
    let mut group = c.benchmark_group("solver_process_1s_window_1kHz");
    group.throughput(Throughput::Elements(win as u64));
    for (name, model, mode, subset) in [
        ("modal", &full, SolverMode::Modal, false),
        ("dense", &full, SolverMode::Dense, false),
        ("seat_driven_modal", &seat, SolverMode::Modal, false),
        (
            "modal_windows_exposure_alarms_columns",
            &full,
            SolverMode::Modal,
            true,
        ),
    ] {
        let mut solver = match Solver::with_mode(model, dt_s, InitialState::AtRest, mode) {
            Ok(s) => s,
            Err(e) => panic!("solver: {e}"),
        };
        if subset {
            let schema = solver.schema();
            let mut cols = ColumnSet::none(&schema);
            for m in ["head", "torso", "abdomen", "pelvis", "seat"] {
                assert!(cols.insert_name(&schema, &format!("{m}_acc_m_s2")), "{m}");
            }
            solver.set_columns(&cols);
        }
        let mut out = ResponseChunk::with_capacity(solver.schema(), win);
        let mut t0 = 0.0;
        let mut t = vec![0.0; win];
        // A 2 Hz sine repeats every 1 s window: computed once, outside the timed loop.
        let road: Vec<f64> = (0..win)
            .map(|i| 0.005 * (2.0 * std::f64::consts::PI * 2.0 * i as f64 * dt_s).sin())
            .collect();
        // The second input: the rear road, or zeros when driven at the seat.
        let rear = if solver.is_driven() {
            vec![0.0; win]
        } else {
            road.clone()
        };
        group.bench_function(name, |b| {
            b.iter(|| {
                for (i, ti) in t.iter_mut().enumerate() {
                    *ti = t0 + i as f64 * dt_s;
                }
                t0 += win as f64 * dt_s;
                let s = solver.process_into(&t, &road, &rear, &mut out);
                black_box((&out, s.is_ok()));
            })
        });
    }
    group.finish();
}

/// The rear road input of a road profile with a speed column (`RoadDelay`), 1 s blocks at
/// 1 kHz: what an archive of road recordings with `speed_m_s` costs before the solver.
fn bench_road_delay(c: &mut Criterion) {
    let n = 1000;
    let dt_s = 1e-3;
    let mut group = c.benchmark_group("road_delay_1s_block_1kHz");
    group.throughput(Throughput::Elements(n as u64));
    let road: Vec<f64> = (0..n)
        .map(|i| 0.005 * (2.0 * std::f64::consts::PI * 2.0 * i as f64 * dt_s).sin())
        .collect();
    // A speed that varies (1.0 to 1.4 m/s), as a recorded one does.
    let speed: Vec<f64> = (0..n)
        .map(|i| 1.2 + 0.2 * (2.0 * std::f64::consts::PI * i as f64 * dt_s).sin())
        .collect();
    for (name, with_speed) in [("speed_column", true), ("fixed_speed", false)] {
        let mut d = match RoadDelay::new(0.45, Some(1.2)) {
            Ok(d) => d,
            Err(e) => panic!("road delay: {e}"),
        };
        let mut t0 = 0.0;
        let mut t = vec![0.0; n];
        group.bench_function(name, |b| {
            b.iter(|| {
                for (i, ti) in t.iter_mut().enumerate() {
                    *ti = t0 + i as f64 * dt_s;
                }
                t0 += n as f64 * dt_s;
                let r = d.push(&t, &road, with_speed.then_some(&speed[..]));
                black_box(r.is_ok());
            })
        });
    }
    group.finish();
}

/// The dense reference (the C baseline's loop in Rust), 1000 samples per iteration.
fn bench_reference(c: &mut Criterion) {
    let mut group = c.benchmark_group("dense_reference_22x22");
    group.throughput(Throughput::Elements(1000));
    let mut r = DenseReference::new();
    group.bench_function(r.simd_level(), |b| b.iter(|| black_box(r.run(1000))));
    group.finish();
}

criterion_group!(benches, bench_process, bench_road_delay, bench_reference);
criterion_main!(benches);
