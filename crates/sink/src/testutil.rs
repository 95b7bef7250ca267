//! Test fixtures: a full 11-mass schema and deterministic chunks.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;

use wheelvib_exposure::alarm::{Alarm, AlarmLevel, ExposureRow};
use wheelvib_solver::response::{ResponseChunk, ResponseSchema, WindowSummary};
use wheelvib_wire::stream::StreamId;

use crate::StreamInfo;

pub const MASSES: [&str; 11] = wheelvib_model::MASS_NAMES;
pub const LINKS: [&str; 13] = wheelvib_model::LINK_NAMES;

pub fn sid(trial: &str, chair: &str) -> StreamId {
    StreamId::new(trial, chair).unwrap()
}

pub fn schema() -> Arc<ResponseSchema> {
    Arc::new(ResponseSchema::new(
        MASSES.iter().map(|s| s.to_string()).collect(),
        LINKS.iter().map(|s| s.to_string()).collect(),
    ))
}

pub fn stream_info(trial: &str, chair: &str) -> StreamInfo {
    StreamInfo {
        id: sid(trial, chair),
        schema: schema(),
        dt_s: 0.001,
        params_toml: "[masses]\nhead = 5.5\n".into(),
        source: "test.csv".into(),
        metadata: Vec::new(),
    }
}

/// Rows `start..start+n`; values are awkward doubles (not round in binary) so that a lossy
/// round trip would show; includes -0.0, subnormal and extreme magnitudes.
pub fn chunk(schema: &Arc<ResponseSchema>, start: usize, n: usize, seed: u64) -> ResponseChunk {
    let mut c = ResponseChunk::with_capacity(schema.clone(), n);
    for (j, col) in c.columns.iter_mut().enumerate() {
        for i in start..start + n {
            let v = if j == 0 {
                i as f64 * 0.001
            } else {
                let x = (i as f64 + 1.0) * (j as f64 + 0.1) * 1e-3 + seed as f64;
                match (i + j) % 97 {
                    0 => -0.0,
                    1 => f64::MIN_POSITIVE / 3.0,
                    2 => 1.0e300,
                    _ => x.sin() * 1e-3 / 7.0,
                }
            };
            col.push(v);
        }
    }
    c
}

pub fn info(trial: &str, chair: &str, n: usize) -> (StreamInfo, ResponseChunk) {
    let i = stream_info(trial, chair);
    let c = chunk(&i.schema, 0, n, 0);
    (i, c)
}

pub fn window(k: u64) -> WindowSummary {
    let n = LINKS.len();
    WindowSummary {
        window: k,
        t_start_s: k as f64,
        t_end_s: k as f64 + 0.999,
        link_peak_rel_m: (0..n).map(|j| (j as f64 + 1.0) * 1e-4 / 3.0).collect(),
        link_peak_t_s: (0..n).map(|j| k as f64 + j as f64 * 0.01).collect(),
        link_dominant_freq_hz: (0..n).map(|j| 1.0 + j as f64 / 3.0).collect(),
        abdomen_pelvis_peak_strain: 0.123_456_789,
        measured: Vec::new(),
    }
}

pub fn alarm(t_s: f64, level: AlarmLevel) -> Alarm {
    Alarm {
        t_s,
        kind: "strain".into(),
        level,
        value: 0.2,
        threshold: 0.1,
        message: format!("strain 0.2 > 0.1 at {t_s} s — ünïcode ok"),
    }
}

pub fn exposure_rows() -> Vec<ExposureRow> {
    ["seat", "head"]
        .iter()
        .map(|loc| ExposureRow {
            location: loc.to_string(),
            duration_s: 12.5,
            aw_m_s2: 0.71 / 3.0,
            mtvv_m_s2: 1.1,
            vdv_m_s1_75: 2.3,
            crest_factor: 4.2,
            a8_m_s2: 0.01,
            source: wheelvib_exposure::alarm::ExposureSource::Model,
            band_limit_hz: None,
            av_m_s2: 0.71 / 3.0,
            vdv_total_m_s1_75: 2.3,
            ..ExposureRow::default()
        })
        .collect()
}
