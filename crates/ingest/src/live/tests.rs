use std::collections::BTreeMap;

use super::subscribe::handle_sample;
use super::*;
use crate::order::{Arrival, OrderConfig};

#[test]
fn default_settings_build_a_config() {
    let s = ZenohSettings::default();
    assert_eq!(s.mode, "peer");
    assert!(!s.multicast_scouting);
    let c = zenoh_config(&s).unwrap();
    // Back-pressure never closes the session.
    let wait = c
        .get_json("transport/link/tx/queue/congestion_control/block/wait_before_close")
        .unwrap();
    assert_eq!(wait, BLOCK_WAIT_BEFORE_CLOSE_US.to_string());
    let bad = ZenohSettings {
        mode: "tower".into(),
        ..s.clone()
    };
    assert!(matches!(
        zenoh_config(&bad),
        Err(IngestError::Config { .. })
    ));
    let bad = ZenohSettings {
        listen: vec!["nonsense".into()],
        ..s
    };
    assert!(zenoh_config(&bad).is_err());
    let toml_err = serde_json::from_str::<ZenohSettings>(r#"{"mode":"peer","typo":1}"#);
    assert!(toml_err.is_err(), "unknown keys are refused");
}

#[test]
fn speed_parses() {
    assert_eq!("max".parse::<Speed>(), Ok(Speed::Max));
    assert_eq!("0".parse::<Speed>(), Ok(Speed::Max));
    assert_eq!("2.5".parse::<Speed>(), Ok(Speed::Realtime(2.5)));
    assert!("-1".parse::<Speed>().is_err());
    assert!("fast".parse::<Speed>().is_err());
}

#[test]
fn malformed_payload_counts_only_against_its_stream() {
    let cfg = OrderConfig::default();
    let stats = IngestStats::default();
    let mut orders = BTreeMap::new();
    let good = ExcitationChunk {
        t_s: vec![0.0, 0.001],
        road: Road::RoadSpeed {
            road_m: vec![0.0; 2],
            speed_m_s: None,
        },
    };
    let bytes = encode_excitation(&good).unwrap();
    let ev = handle_sample(
        "wheelvib/t/a/excitation",
        &bytes,
        Arrival::Live,
        &mut orders,
        &cfg,
        &stats,
    );
    assert!(matches!(&ev[..], [IngestEvent::Chunk { .. }]));
    let ev = handle_sample(
        "wheelvib/t/b/excitation",
        b"garbage",
        Arrival::Live,
        &mut orders,
        &cfg,
        &stats,
    );
    assert!(matches!(&ev[..], [IngestEvent::Malformed { .. }]));
    let ev = handle_sample(
        "not/a/key",
        &bytes,
        Arrival::Live,
        &mut orders,
        &cfg,
        &stats,
    );
    assert!(matches!(&ev[..], [IngestEvent::Malformed { .. }]));
    let a = StreamId::new("t", "a").unwrap();
    let b = StreamId::new("t", "b").unwrap();
    assert_eq!(stats.stream(&a).unwrap().malformed, 0);
    assert_eq!(stats.stream(&b).unwrap().malformed, 1);
    assert_eq!(stats.malformed_total(), 2);
}
