//! Zenoh on loopback: replay at max speed delivers every sample in order; a malformed
//! payload on one stream does not disturb another.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Duration;

use wheelvib_ingest::*;
use wheelvib_net::{OrderConfig, ZenohSettings, open_session};
use wheelvib_synth::{SynthKind, SynthParams, synthesize};
use wheelvib_wire::{ExcitationChunk, Road, StreamId};

fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

async fn two_sessions() -> (zenoh::Session, zenoh::Session) {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let sub = ZenohSettings {
        listen: vec![endpoint.clone()],
        ..ZenohSettings::default()
    };
    let publ = ZenohSettings {
        listen: vec![],
        connect: vec![endpoint],
        ..ZenohSettings::default()
    };
    let s = open_session(&sub).await.unwrap();
    let p = open_session(&publ).await.unwrap();
    (s, p)
}

fn road_of(c: &ExcitationChunk) -> &[f64] {
    match &c.road {
        Road::FrontRear { front_m, .. } => front_m,
        Road::RoadSpeed { road_m, .. } => road_m,
        Road::Acceleration { .. } => panic!("these tests replay roads"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn replay_max_delivers_every_sample_in_order() {
    let d = tempfile::tempdir().unwrap();
    let path = d.path().join("sine60.csv");
    let orig = synthesize(
        SynthKind::Sine,
        &SynthParams {
            duration_s: Some(60.0),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(orig.len(), 60_001);
    write_recording(&path, &orig).unwrap();
    validate(&path).unwrap();

    let (sub_session, pub_session) = two_sessions().await;
    // A small channel so that the subscriber is slower than the publisher: backpressure.
    let (tx, mut rx) = tokio::sync::mpsc::channel(4);
    let handle = subscribe_excitation(
        &sub_session,
        "wheelvib/*/*/excitation",
        tx,
        OrderConfig::default(),
    )
    .await
    .unwrap();
    let id = StreamId::new("loop", "c1").unwrap();
    let reader = open(&path).unwrap();
    let opts = ReplayOptions {
        speed: Speed::Max,
        chunk_rows: 100,
        wait_for_subscriber: Some(Duration::from_secs(10)),
        wait_for_ack: None,
        cache: None,
        events: Vec::new(),
    };
    let publisher = tokio::spawn(async move {
        let mut last = 0;
        let stats = replay(&pub_session, &id, reader, opts, |n| last = n)
            .await
            .unwrap();
        assert_eq!(last, 60_001);
        (stats, pub_session)
    });
    let mut t_s = Vec::new();
    let mut road = Vec::new();
    loop {
        match tokio::time::timeout(Duration::from_secs(60), rx.recv())
            .await
            .unwrap()
            .unwrap()
        {
            IngestEvent::Chunk { id, chunk } => {
                assert_eq!(id.to_string(), "loop/c1");
                road.extend_from_slice(road_of(&chunk));
                t_s.extend(chunk.t_s);
                // A slow consumer now and then.
                if t_s.len() % 10_000 == 0 {
                    tokio::task::yield_now().await;
                }
            }
            IngestEvent::End { .. } => break,
            other => panic!("unexpected {other:?}"),
        }
    }
    let (stats, _pub_session) = publisher.await.unwrap();
    assert_eq!(stats.samples, 60_001);
    assert_eq!(t_s, orig.t_s, "every sample, in order");
    assert_eq!(road, road_of(&orig));
    let c = handle
        .stats()
        .stream(&StreamId::new("loop", "c1").unwrap())
        .unwrap();
    assert_eq!(
        (c.duplicates, c.refused, c.gaps, c.malformed, c.ends),
        (0, 0, 0, 0, 1)
    );
    eprintln!(
        "replay --speed max: {} samples in {:.3} s = {:.2} M samples/s (debug build)",
        stats.samples,
        stats.elapsed_s,
        stats.samples as f64 / stats.elapsed_s / 1e6
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_payload_on_one_stream_does_not_disturb_another() {
    let (sub_session, pub_session) = two_sessions().await;
    let (tx, mut rx) = tokio::sync::mpsc::channel(64);
    let handle = subscribe_excitation(
        &sub_session,
        "wheelvib/*/*/excitation",
        tx,
        OrderConfig::default(),
    )
    .await
    .unwrap();
    let good = StreamId::new("t", "good").unwrap();
    let bad = StreamId::new("t", "bad").unwrap();
    let pg = pub_session
        .declare_publisher(good.excitation_key())
        .await
        .unwrap();
    let pb = pub_session
        .declare_publisher(bad.excitation_key())
        .await
        .unwrap();
    // Wait deterministically until the subscriber is known to the publisher side.
    let listener = pg.matching_listener().await.unwrap();
    if !pg.matching_status().await.unwrap().matching() {
        while !listener.recv_async().await.unwrap().matching() {}
    }
    let chunk = |k: usize| {
        let t_s: Vec<f64> = (k * 10..k * 10 + 10).map(|i| i as f64 * 1e-3).collect();
        ExcitationChunk {
            gps: None,
            road: Road::FrontRear {
                front_m: t_s.clone(),
                rear_m: t_s.clone(),
            },
            t_s,
        }
    };
    let valid = wheelvib_wire::encode_excitation(&chunk(0)).unwrap();
    let mut truncated = valid.clone();
    truncated.truncate(valid.len() / 2);
    for k in 0..3 {
        pg.put(wheelvib_wire::encode_excitation(&chunk(k)).unwrap())
            .await
            .unwrap();
        pb.put(b"not arrow at all".to_vec()).await.unwrap();
        pb.put(truncated.clone()).await.unwrap();
    }
    pg.put(
        wheelvib_wire::encode_excitation(&ExcitationChunk {
            gps: None,
            t_s: vec![],
            road: Road::FrontRear {
                front_m: vec![],
                rear_m: vec![],
            },
        })
        .unwrap(),
    )
    .await
    .unwrap();
    let mut good_t = Vec::new();
    let mut malformed = 0;
    loop {
        match tokio::time::timeout(Duration::from_secs(30), rx.recv())
            .await
            .unwrap()
            .unwrap()
        {
            IngestEvent::Chunk { id, chunk } => {
                assert_eq!(id, good);
                good_t.extend(chunk.t_s);
            }
            IngestEvent::Malformed { key, .. } => {
                assert_eq!(key, bad.excitation_key());
                malformed += 1;
            }
            IngestEvent::End { id } => {
                assert_eq!(id, good);
                break;
            }
            other => panic!("unexpected {other:?}"),
        }
    }
    // Publication order per publisher is kept, and both publishers share one session, so
    // every bad sample was sent before the good stream's end marker.
    assert_eq!(malformed, 6);
    assert_eq!(good_t.len(), 30);
    let g = handle.stats().stream(&good).unwrap();
    assert_eq!(
        (g.malformed, g.samples, g.gaps, g.duplicates),
        (0, 30, 0, 0)
    );
    assert_eq!(handle.stats().stream(&bad).unwrap().malformed, 6);
}

/// Throughput figure with large chunks (printed; every sample still checked).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn replay_max_large_chunks_delivers_everything() {
    let d = tempfile::tempdir().unwrap();
    let path = d.path().join("long.parquet");
    let orig = synthesize(
        SynthKind::Sine,
        &SynthParams {
            duration_s: Some(600.0),
            ..Default::default()
        },
    )
    .unwrap();
    write_recording(&path, &orig).unwrap();
    let (sub_session, pub_session) = two_sessions().await;
    let (tx, mut rx) = tokio::sync::mpsc::channel(16);
    let _handle = subscribe_excitation(
        &sub_session,
        "wheelvib/*/*/excitation",
        tx,
        OrderConfig::default(),
    )
    .await
    .unwrap();
    let id = StreamId::new("big", "0").unwrap();
    let reader = open_with(
        &path,
        ReadOptions {
            chunk_rows: 10_000,
            ..ReadOptions::default()
        },
    )
    .unwrap();
    let opts = ReplayOptions {
        speed: Speed::Max,
        chunk_rows: 10_000,
        wait_for_subscriber: Some(Duration::from_secs(10)),
        wait_for_ack: None,
        cache: None,
        events: Vec::new(),
    };
    let publisher = tokio::spawn(async move {
        replay(&pub_session, &id, reader, opts, |_| {})
            .await
            .unwrap()
    });
    let mut n = 0usize;
    let mut last = f64::NEG_INFINITY;
    loop {
        match tokio::time::timeout(Duration::from_secs(120), rx.recv())
            .await
            .unwrap()
            .unwrap()
        {
            IngestEvent::Chunk { chunk, .. } => {
                assert!(chunk.t_s[0] > last);
                last = *chunk.t_s.last().unwrap();
                n += chunk.len();
            }
            IngestEvent::End { .. } => break,
            other => panic!("unexpected {other:?}"),
        }
    }
    let stats = publisher.await.unwrap();
    assert_eq!(n, orig.len());
    eprintln!(
        "replay --speed max, 10k-row chunks: {} samples in {:.3} s = {:.2} M samples/s (read + encode + Zenoh + decode, debug build)",
        stats.samples,
        stats.elapsed_s,
        stats.samples as f64 / stats.elapsed_s / 1e6
    );
}
