//! The stage's running exposure: one snapshot per location per window, from the same
//! meters as the `exposure` table, checked against the batch definitions.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::sync::Arc;

use wheelvib_exposure::{
    AlarmConfig, Weighting, running_rms_linear_batch, vdv_batch, weighted_batch,
};
use wheelvib_pipeline::config::InitialStateConfig;
use wheelvib_pipeline::stage::StageConfig;
use wheelvib_sink::MemorySink;
use wheelvib_wire::StreamId;

#[test]
fn one_running_exposure_per_window_matching_the_batch_definitions() {
    let input = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets/curb_drop_5cm.csv");
    let model = Arc::new(wheelvib_pipeline::load_model(None).unwrap());
    let locations = vec!["seat".to_string(), "head".to_string(), "pelvis".to_string()];
    let stage = StageConfig {
        window_s: 0.7,
        initial_state: InitialStateConfig::Equilibrium,
        locations: locations.clone(),
        alarm_locations: vec!["seat".into()],
        alarms: AlarmConfig {
            daily_exposure_s: 2.0 * 3600.0,
            ..AlarmConfig::default()
        },
        drive: wheelvib_pipeline::stage::DriveConfig::Road,
        metrics: Default::default(),
        segments: Default::default(),
    };
    let id = StreamId::new("t", "0").unwrap();
    let mut mem = MemorySink::new();
    let done = wheelvib_pipeline::simulate(
        &input,
        &id,
        model,
        stage,
        Default::default(),
        &mut mem,
        |_, _| {},
    )
    .unwrap();
    let rec = mem.recorded();
    let s = rec.stream(&id).unwrap();
    assert_eq!(s.running_exposure.len() as u64, done.windows);
    assert_eq!(s.running_exposure.len(), s.windows.len());
    let fs_hz = 1.0 / s.info.dt_s;
    for loc_i in 0..locations.len() {
        let acc = s.column(&format!("{}_acc_m_s2", locations[loc_i])).unwrap();
        let t = s.column("t_s").unwrap();
        let aw = weighted_batch(Weighting::Wk, fs_hz, &acc).unwrap();
        let running = running_rms_linear_batch(&aw, fs_hz);
        let mut last_vdv = 0.0;
        for (w, snap) in s.windows.iter().zip(&s.running_exposure) {
            let names: Vec<&str> = snap.iter().map(|r| r.row.location.as_str()).collect();
            assert_eq!(names, locations, "every location, in the configured order");
            let r = &snap[loc_i];
            assert_eq!(r.t_s, w.t_end_s, "taken at the window's last sample");
            let n = t.iter().position(|&x| x == w.t_end_s).unwrap() + 1;
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1e-12);
            assert!(
                close(r.running_rms_m_s2, running[n - 1]),
                "running rms at {}",
                r.t_s
            );
            assert!(close(r.row.vdv_m_s1_75, vdv_batch(&aw[..n], fs_hz)));
            assert!(r.row.vdv_m_s1_75 >= last_vdv, "VDV never decreases");
            last_vdv = r.row.vdv_m_s1_75;
            // Projected over 2 h: a_w so far × √(2 h / 8 h).
            assert!(close(r.projected_a8_m_s2, r.row.aw_m_s2 * 0.5));
        }
    }
    // The last snapshot is the exposure table, to the bit.
    let last = s.running_exposure.last().unwrap();
    let rows: Vec<_> = last.iter().map(|r| r.row.clone()).collect();
    assert_eq!(rows, s.exposure);
}
