use super::*;
use wheelvib_exposure::Weighting;
use wheelvib_solver::InitialState;

fn road(seconds: f64, fs_hz: f64) -> RoadInput {
    let n = (seconds * fs_hz) as usize;
    let t: Vec<f64> = (0..n).map(|i| i as f64 / fs_hz).collect();
    // A 4 Hz, 5 mm sine plus a half-sine bump at 1 s (deterministic).
    let y: Vec<f64> = t
        .iter()
        .map(|&t| {
            let bump = if (1.0..1.1).contains(&t) {
                0.02 * (std::f64::consts::PI * (t - 1.0) / 0.1).sin()
            } else {
                0.0
            };
            0.005 * (std::f64::consts::TAU * 4.0 * t).sin() + bump
        })
        .collect();
    let rear: Vec<f64> = y.iter().map(|v| 0.9 * v).collect();
    RoadInput::front_rear("sine_bump", t, y, rear).unwrap()
}

#[test]
fn bundled_presets_parse_and_paper_foam_is_the_default() {
    let all = CushionPreset::bundled().unwrap();
    assert_eq!(all.len(), 6);
    for p in &all {
        assert!(!p.source.is_empty(), "{} states no source", p.name);
        assert!(
            p.name == "paper_foam" || p.source.contains("ASSUMPTION"),
            "{}: every preset but the paper's is an assumption and must say so",
            p.name
        );
    }
    let paper = CushionPreset::resolve("paper_foam").unwrap();
    assert_eq!(paper.apply(&Params::paper()).unwrap(), Params::paper());
    assert!(matches!(
        CushionPreset::resolve("nope"),
        Err(PipelineError::UnknownCushionPreset { .. })
    ));
    let e = CushionPreset::from_toml_str(
        "name='x'\ndescription=''\nsource=''\nbogus=1\n[pelvis_seat]\nk_n_m=1\nc_n_s_m=1\n",
        "t",
    )
    .unwrap_err();
    assert!(e.to_string().contains("bogus"), "{e}");
}

/// The metrics equal a by-hand run: the solver over the whole record in ONE window, then
/// the exposure crate's batch definitions on the response columns.
#[test]
fn metrics_equal_a_by_hand_stage_run() {
    let fs_hz = 500.0;
    let r = road(3.0, fs_hz);
    let preset = CushionPreset::resolve("soft_foam").unwrap();
    let model = preset.apply(&Params::paper()).unwrap().build().unwrap();
    let m = run_recording(
        &model,
        &r,
        &StageSettings {
            window_s: 0.37,
            ..StageSettings::default()
        },
    )
    .unwrap();

    let mut solver = Solver::new(&model, 1.0 / fs_hz, InitialState::StaticEquilibrium).unwrap();
    let (chunk, _) = solver.process(&r.t_s, &r.front_m, &r.rear_m).unwrap();
    let seat = model.mass_index("seat").unwrap();
    let susp = model.mass_index("suspension").unwrap();
    let ws = wheelvib_exposure::weighted_batch(Weighting::Wk, fs_hz, chunk.acc_m_s2(seat)).unwrap();
    let wf = wheelvib_exposure::weighted_batch(Weighting::Wk, fs_hz, chunk.acc_m_s2(susp)).unwrap();
    let aw = wheelvib_exposure::aw_batch(&ws);
    let vdv = wheelvib_exposure::vdv_batch(&ws, fs_hz);
    let aw_f = wheelvib_exposure::aw_batch(&wf);
    let strain = chunk.strain().iter().fold(0.0f64, |a, s| a.max(s.abs()));
    let close = |a: f64, b: f64, what: &str| {
        assert!(
            (a - b).abs() <= 1e-9 * b.abs().max(1e-12),
            "{what}: {a} vs {b}"
        )
    };
    close(m.seat_aw_m_s2, aw, "seat a_w");
    close(m.seat_vdv_m_s1_75, vdv, "seat VDV");
    close(m.suspension_aw_m_s2, aw_f, "suspension a_w");
    close(m.seat_ratio, aw / aw_f, "SEAT");
    close(m.peak_strain, strain, "peak strain");
    let pelvis = model.mass_index("pelvis").unwrap();
    let wp =
        wheelvib_exposure::weighted_batch(Weighting::Wk, fs_hz, chunk.acc_m_s2(pelvis)).unwrap();
    close(
        m.pelvis_aw_m_s2,
        wheelvib_exposure::aw_batch(&wp),
        "pelvis a_w",
    );
    close(
        m.pelvis_vdv_m_s1_75,
        wheelvib_exposure::vdv_batch(&wp, fs_hz),
        "pelvis VDV",
    );
    close(m.duration_s, 3.0, "duration");
    close(m.seat_a8_m_s2, aw * (3.0f64 / 28_800.0).sqrt(), "A(8)");
    assert!(m.seat_aw_m_s2 > 0.0 && m.peak_strain > 0.0);
}

#[test]
fn ranking_is_reproducible_and_ordered_by_seat_then_by_any_criterion() {
    let roads = [road(2.0, 400.0)];
    let presets = CushionPreset::bundled().unwrap();
    let a = compare_cushions(
        &Params::paper(),
        &presets,
        &roads,
        &StageSettings::default(),
        RankBy::PelvisVdv,
    )
    .unwrap();
    let mut reversed = presets.clone();
    reversed.reverse();
    let b = compare_cushions(
        &Params::paper(),
        &reversed,
        &roads,
        &StageSettings::default(),
        RankBy::PelvisVdv,
    )
    .unwrap();
    let names = |c: &CushionComparison| {
        c.results
            .iter()
            .map(|r| r.preset.name.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(
        names(&a),
        names(&b),
        "ranking must not depend on the input order"
    );
    assert_eq!(a, b);
    for w in a.results.windows(2) {
        assert!(w[0].combined.pelvis_vdv_m_s1_75 <= w[1].combined.pelvis_vdv_m_s1_75);
    }
    assert_eq!(
        a.results.iter().map(|r| r.rank).collect::<Vec<_>>(),
        (1..=6).collect::<Vec<_>>()
    );
    let by_strain = compare_cushions(
        &Params::paper(),
        &presets,
        &roads,
        &StageSettings::default(),
        RankBy::PeakStrain,
    )
    .unwrap();
    for w in by_strain.results.windows(2) {
        assert!(w[0].combined.peak_strain <= w[1].combined.peak_strain);
    }
    // The default is SEAT (ISO 10326-1), lowest first.
    assert_eq!(RankBy::default(), RankBy::Seat);
    let by_seat = compare_cushions(
        &Params::paper(),
        &presets,
        &roads,
        &StageSettings::default(),
        RankBy::default(),
    )
    .unwrap();
    for w in by_seat.results.windows(2) {
        assert!(w[0].combined.seat_ratio <= w[1].combined.seat_ratio);
    }
    assert_eq!(RankBy::parse("pelvis_vdv"), Some(RankBy::PelvisVdv));
    assert_eq!(RankBy::parse("x"), None);
    // One recording: the combined values are that recording's.
    let r0 = &a.results[0];
    assert_eq!(
        r0.combined.seat_vdv_m_s1_75,
        r0.recordings[0].seat_vdv_m_s1_75
    );
    assert!((r0.combined.seat_aw_m_s2 - r0.recordings[0].seat_aw_m_s2).abs() < 1e-15);
}

#[test]
fn ratio_peak_is_refined_and_above_every_grid_point() {
    let model = Model::paper();
    let c = ratio_curve(&model, "pelvis", "seat", 0.5, 20.0, 196).unwrap();
    assert!(c.ratio.iter().all(|&r| r <= c.peak_ratio + 1e-12));
    let fine = ratio_curve(&model, "pelvis", "seat", 0.5, 20.0, 19_501).unwrap();
    assert!(
        (c.peak_hz - fine.peak_hz).abs() < 1e-4,
        "{} vs {}",
        c.peak_hz,
        fine.peak_hz
    );
    assert!(c.peak_hz > 0.5 && c.peak_hz < 20.0 && c.peak_ratio > 1.0);
}

#[test]
fn combining_two_recordings() {
    let model = Model::paper();
    let (a, b) = (road(1.0, 400.0), road(2.0, 400.0));
    let s = StageSettings::default();
    let ma = run_recording(&model, &a, &s).unwrap();
    let mb = run_recording(&model, &b, &s).unwrap();
    let c = combine(&[ma.clone(), mb.clone()]);
    let vdv = (ma.seat_vdv_m_s1_75.powi(4) + mb.seat_vdv_m_s1_75.powi(4)).powf(0.25);
    assert!((c.seat_vdv_m_s1_75 - vdv).abs() < 1e-12);
    let aw = ((ma.seat_aw_m_s2.powi(2) * 1.0 + mb.seat_aw_m_s2.powi(2) * 2.0) / 3.0).sqrt();
    assert!((c.seat_aw_m_s2 - aw).abs() < 1e-12);
    assert_eq!(c.peak_strain, ma.peak_strain.max(mb.peak_strain));
}
