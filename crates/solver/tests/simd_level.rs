//! The process-wide kernel level ([`force_simd_level`]), in a process of its own (the
//! ceiling applies to every solver of the process, so the unit tests must not see it).
#![allow(clippy::unwrap_used)]

use wheelvib_model::Model;
use wheelvib_solver::{
    InitialState, ResponseChunk, SimdLevelError, Solver, force_simd_level, simd_level,
};

fn run(solver: &mut Solver, t: &[f64], road: &[f64]) -> ResponseChunk {
    solver.process(t, road, road).unwrap().0
}

fn bits(c: &ResponseChunk) -> Vec<Vec<u64>> {
    c.columns
        .iter()
        .map(|v| v.iter().map(|x| x.to_bits()).collect())
        .collect()
}

#[test]
fn forced_levels_only_lower_and_apply_to_every_solver() {
    let detected = simd_level();
    assert!(["avx512", "avx2", "portable"].contains(&detected));
    let model = Model::paper();
    let t: Vec<f64> = (0..2000).map(|i| i as f64 * 1e-3).collect();
    let road: Vec<f64> = t
        .iter()
        .map(|t| 0.004 * (2.0 * std::f64::consts::PI * 1.7 * t).sin() + 0.001 * (40.0 * t).sin())
        .collect();
    let (t1, t2) = t.split_at(1000);
    let (r1, r2) = road.split_at(1000);
    let mut reference = Solver::new(&model, 1e-3, InitialState::StaticEquilibrium).unwrap();
    let a1 = run(&mut reference, t1, r1);
    let a2 = run(&mut reference, t2, r2);

    assert_eq!(
        force_simd_level("sse9"),
        Err(SimdLevelError::Unknown("sse9".into()))
    );
    #[cfg(target_arch = "x86_64")]
    let has_fma = std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma");
    #[cfg(not(target_arch = "x86_64"))]
    let has_fma = false;
    // A level above the CPU's is refused and changes nothing.
    let above = match detected {
        "portable" => Some("avx2"),
        "avx2" => Some("avx512"),
        _ => None,
    };
    if let Some(above) = above {
        assert!(matches!(
            force_simd_level(above),
            Err(SimdLevelError::Unsupported { .. })
        ));
        assert_eq!(simd_level(), detected);
    }

    // Portable for every solver, an existing one from its next window.
    let mut existing = Solver::new(&model, 1e-3, InitialState::StaticEquilibrium).unwrap();
    let e1 = run(&mut existing, t1, r1);
    assert_eq!(bits(&e1), bits(&a1));
    force_simd_level("portable").unwrap();
    assert_eq!(simd_level(), "portable");
    let e2 = run(&mut existing, t2, r2);
    let mut fresh = Solver::new(&model, 1e-3, InitialState::StaticEquilibrium).unwrap();
    let p1 = run(&mut fresh, t1, r1);
    for (c, (x, y)) in p1.columns.iter().zip(&a1.columns).enumerate() {
        let scale = x.iter().fold(1e-300f64, |m, v| m.max(v.abs()));
        for (p, q) in x.iter().zip(y) {
            assert!((p - q).abs() <= 1e-12 * scale, "column {c}");
        }
    }
    if has_fma {
        // Separate multiply and add: not the fused build's last bits.
        assert_ne!(bits(&p1), bits(&a1));
        assert_ne!(bits(&e2), bits(&a2));
    }

    // Back to the detected level: the fused build's bits again.
    force_simd_level(detected).unwrap();
    assert_eq!(simd_level(), detected);
    let mut again = Solver::new(&model, 1e-3, InitialState::StaticEquilibrium).unwrap();
    assert_eq!(bits(&run(&mut again, t1, r1)), bits(&a1));
    assert_eq!(bits(&run(&mut again, t2, r2)), bits(&a2));
}
