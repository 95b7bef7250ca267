//! Temporary timing harness (min over repeats).
#![allow(missing_docs)]
use wheelvib_model::Model;
use wheelvib_solver::{InitialState, ResponseChunk, Solver, SolverMode};
fn main() {
    let model = Model::paper();
    println!("n={} links={}", model.n(), model.links().len());
    let dt = 1e-3;
    let win = 1000;
    let modes = if std::env::var("DENSE").is_ok() { vec![SolverMode::Modal, SolverMode::Dense] } else { vec![SolverMode::Modal] };
    for mode in modes {
        let mut s = Solver::with_mode(&model, dt, InitialState::AtRest, mode).unwrap();
        let road: Vec<f64> = (0..win).map(|i| 0.005 * (2.0 * std::f64::consts::PI * 2.0 * i as f64 * dt).sin()).collect();
        let mut out = ResponseChunk::with_capacity(s.schema(), win);
        let mut t = vec![0.0; win];
        let mut t0 = 0.0;
        let mut best = f64::INFINITY;
        let mut times = Vec::new();
        for _ in 0..20000 {
            for (i, ti) in t.iter_mut().enumerate() { *ti = t0 + i as f64 * dt; }
            t0 += win as f64 * dt;
            let a = std::time::Instant::now();
            let r = s.process_into(&t, &road, &road, &mut out);
            let e = a.elapsed().as_secs_f64();
            std::hint::black_box((&out, r.is_ok()));
            best = best.min(e);
            times.push(e);
        }
        times.sort_by(f64::total_cmp);
        println!("{mode:?}: best {:.2} M/s  median {:.2} M/s", win as f64 / best / 1e6, win as f64 / times[times.len()/2] / 1e6);
    }
}
