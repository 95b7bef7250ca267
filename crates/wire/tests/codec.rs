//! Round trips, randomised inputs and fuzz-style corruption of the wire codec.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use wheelvib_exposure::alarm::{Alarm, AlarmLevel};
use wheelvib_solver::response::{ResponseChunk, ResponseSchema};
use wheelvib_wire::*;

fn random_chunk(rng: &mut StdRng) -> ExcitationChunk {
    let n = rng.random_range(0..300);
    let t0: f64 = rng.random_range(-10.0..10.0);
    let dt: f64 = rng.random_range(1e-4..1e-1);
    let t_s: Vec<f64> = (0..n).map(|i| t0 + i as f64 * dt).collect();
    let v = |rng: &mut StdRng| {
        (0..n)
            .map(|_| rng.random_range(-0.1..0.1))
            .collect::<Vec<f64>>()
    };
    let road = match rng.random_range(0..4) {
        3 => {
            let masses = ["seat", "pelvis", "head", "suspension"];
            let k = rng.random_range(1..=masses.len());
            Road::Acceleration {
                channels: masses[..k]
                    .iter()
                    .map(|m| AccelChannel {
                        mass: (*m).into(),
                        acc_m_s2: v(rng).iter().map(|a| a * 100.0 + 9.81).collect(),
                    })
                    .collect(),
            }
        }
        0 => Road::FrontRear {
            front_m: v(rng),
            rear_m: v(rng),
        },
        1 => Road::RoadSpeed {
            road_m: v(rng),
            speed_m_s: None,
        },
        _ => Road::RoadSpeed {
            road_m: v(rng),
            speed_m_s: Some(v(rng)),
        },
    };
    ExcitationChunk {
        t_s,
        road,
        gps: None,
    }
}

fn schema() -> Arc<ResponseSchema> {
    Arc::new(ResponseSchema::new(
        vec!["head".into(), "back".into(), "seat".into()],
        vec!["head_back".into(), "back_seat".into()],
    ))
}

fn random_response(rng: &mut StdRng) -> ResponseChunk {
    let s = schema();
    let n = rng.random_range(0..200);
    let columns = (0..s.columns.len())
        .map(|_| (0..n).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect();
    ResponseChunk { schema: s, columns }
}

#[test]
fn excitation_round_trip_randomised() {
    let mut rng = StdRng::seed_from_u64(42);
    for _ in 0..300 {
        let c = random_chunk(&mut rng);
        let bytes = encode_excitation(&c).unwrap();
        assert_eq!(decode_excitation(&bytes).unwrap(), c);
    }
}

#[test]
fn response_round_trip_randomised() {
    let mut rng = StdRng::seed_from_u64(7);
    for _ in 0..100 {
        let c = random_response(&mut rng);
        let bytes = encode_response(&c).unwrap();
        assert_eq!(decode_response(&bytes).unwrap(), c);
    }
    let eos = decode_response(&end_of_stream_response(&schema())).unwrap();
    assert!(eos.is_empty());
    assert_eq!(*eos.schema, *schema());
}

#[test]
fn end_of_stream_is_zero_rows() {
    let c = ExcitationChunk {
        gps: None,
        t_s: vec![],
        road: Road::FrontRear {
            front_m: vec![],
            rear_m: vec![],
        },
    };
    let d = decode_excitation(&encode_excitation(&c).unwrap()).unwrap();
    assert!(d.is_empty());
}

/// An IPC payload of the named Float64 columns (as a Python bridge would build it).
fn payload(cols: &[(&str, Vec<f64>)]) -> Vec<u8> {
    use arrow_array::{ArrayRef, Float64Array, RecordBatch};
    let arrays: Vec<(&str, ArrayRef)> = cols
        .iter()
        .map(|(n, v)| (*n, Arc::new(Float64Array::from(v.clone())) as ArrayRef))
        .collect();
    let batch = RecordBatch::try_from_iter(arrays).unwrap();
    ipc_of(&batch, 1)
}

/// `<mass>_acc_g` columns arrive in m/s² (× 9.80665 exactly), in column order, beside
/// `<mass>_acc_m_s2` ones; unknown columns are still ignored.
#[test]
fn acceleration_columns_in_g_and_m_s2() {
    assert_eq!(STANDARD_GRAVITY_M_S2, 9.80665);
    let bytes = payload(&[
        ("t_s", vec![0.0, 0.01, 0.02]),
        ("seat_acc_g", vec![1.0, -0.5, 0.25]),
        ("note", vec![7.0, 7.0, 7.0]),
        ("pelvis_acc_m_s2", vec![9.0, 9.5, 10.0]),
    ]);
    let c = decode_excitation(&bytes).unwrap();
    let Road::Acceleration { channels } = &c.road else {
        panic!("{:?}", c.road)
    };
    assert_eq!(channels.len(), 2);
    assert_eq!(channels[0].mass, "seat");
    assert_eq!(
        channels[0].acc_m_s2,
        vec![9.80665, -0.5 * 9.80665, 0.25 * 9.80665]
    );
    assert_eq!(channels[1].mass, "pelvis");
    assert_eq!(channels[1].acc_m_s2, vec![9.0, 9.5, 10.0]);
    // Re-encoded, every channel is in m/s²: the same values come back.
    let again = decode_excitation(&encode_excitation(&c).unwrap()).unwrap();
    assert_eq!(again, c);
    assert_eq!(channels[0].column(), "seat_acc_m_s2");
    assert_eq!(
        parse_acc_column("front_tire_acc_g"),
        Some(("front_tire", AccelUnit::StandardGravity))
    );
    assert_eq!(parse_acc_column("_acc_g"), None);
    assert_eq!(parse_acc_column("seat_acc"), None);
}

/// Road and acceleration columns together, or one mass twice, are refused, naming the
/// columns; an acceleration chunk without channels cannot be encoded.
#[test]
fn mixed_and_duplicate_acceleration_columns_are_refused() {
    let t = vec![0.0, 0.01];
    let e = decode_excitation(&payload(&[
        ("t_s", t.clone()),
        ("road_m", vec![0.0, 0.0]),
        ("seat_acc_g", vec![1.0, 1.0]),
    ]))
    .unwrap_err();
    assert!(matches!(e, WireError::MixedExcitation { .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("road_m") && msg.contains("seat_acc_g"),
        "{msg}"
    );
    let e = decode_excitation(&payload(&[
        ("t_s", t.clone()),
        ("seat_acc_g", vec![1.0, 1.0]),
        ("seat_acc_m_s2", vec![9.8, 9.8]),
    ]))
    .unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(e, WireError::DuplicateChannel { .. })
            && msg.contains("seat_acc_g")
            && msg.contains("seat_acc_m_s2"),
        "{msg}"
    );
    let e = decode_excitation(&payload(&[
        ("t_s", t.clone()),
        ("seat_acc_g", vec![1.0, f64::NAN]),
    ]))
    .unwrap_err();
    assert!(
        matches!(&e, WireError::NonFinite { column, row: 1, .. } if column == "seat_acc_g"),
        "{e}"
    );
    let none = ExcitationChunk {
        gps: None,
        t_s: t.clone(),
        road: Road::Acceleration { channels: vec![] },
    };
    assert!(matches!(
        encode_excitation(&none),
        Err(WireError::NoChannels)
    ));
    let twice = ExcitationChunk {
        gps: None,
        t_s: t.clone(),
        road: Road::Acceleration {
            channels: vec![
                AccelChannel {
                    mass: "seat".into(),
                    acc_m_s2: vec![0.0, 0.0],
                },
                AccelChannel {
                    mass: "seat".into(),
                    acc_m_s2: vec![0.0, 0.0],
                },
            ],
        },
    };
    assert!(matches!(
        encode_excitation(&twice),
        Err(WireError::DuplicateChannel { .. })
    ));
}

/// The end-of-stream marker of an acceleration stream is zero rows with its columns.
#[test]
fn acceleration_end_of_stream() {
    let c = ExcitationChunk {
        gps: None,
        t_s: vec![0.0, 0.001],
        road: Road::Acceleration {
            channels: vec![AccelChannel {
                mass: "seat".into(),
                acc_m_s2: vec![9.8, 9.9],
            }],
        },
    };
    let eos = ExcitationChunk {
        gps: None,
        t_s: vec![],
        road: c.road.empty_like(),
    };
    let d = decode_excitation(&encode_excitation(&eos).unwrap()).unwrap();
    assert!(d.is_empty());
    assert_eq!(d, eos);
    assert!(d.road.is_acceleration());
    assert_eq!(
        c.road.slice(1..2),
        Road::Acceleration {
            channels: vec![AccelChannel {
                mass: "seat".into(),
                acc_m_s2: vec![9.9],
            }],
        }
    );
}

#[test]
fn alarm_round_trip() {
    let id = StreamId::new("trial-1", "c_2").unwrap();
    let a = Alarm {
        t_s: 12.5,
        kind: "input_gap".into(),
        level: AlarmLevel::Warning,
        value: 0.25,
        threshold: 0.0015,
        message: "gap of 0.25 s \"quoted\"".into(),
    };
    let bytes = encode_alarm(&id, &a);
    let text = std::str::from_utf8(&bytes).unwrap();
    for field in [
        "\"trial\":\"trial-1\"",
        "\"chair\":\"c_2\"",
        "\"level\":\"warning\"",
        "\"kind\":\"input_gap\"",
    ] {
        assert!(text.contains(field), "{text}");
    }
    assert_eq!(decode_alarm(&bytes).unwrap(), (id.clone(), a.clone()));
    // Non-finite values travel as null and come back as NaN.
    let nan = Alarm {
        value: f64::INFINITY,
        ..a
    };
    let (_, back) = decode_alarm(&encode_alarm(&id, &nan)).unwrap();
    assert!(back.value.is_nan());
    assert!(decode_alarm(br#"{"trial":"a/b","chair":"c","t_s":0,"kind":"x","level":"warning","value":0,"threshold":0,"message":""}"#).is_err());
    assert!(decode_alarm(b"{not json").is_err());
}

#[test]
fn float32_and_unknown_columns_are_accepted() {
    use arrow_array::{ArrayRef, Float32Array, Float64Array, RecordBatch, StringArray};
    let t: ArrayRef = Arc::new(Float64Array::from(vec![0.0, 0.5]));
    let road: ArrayRef = Arc::new(Float32Array::from(vec![0.25f32, 0.5]));
    let extra: ArrayRef = Arc::new(StringArray::from(vec!["a", "b"]));
    let batch =
        RecordBatch::try_from_iter([("t_s", t), ("note", extra), ("road_m", road)]).unwrap();
    let mut w = arrow_ipc::writer::StreamWriter::try_new(Vec::new(), &batch.schema()).unwrap();
    w.write(&batch).unwrap();
    w.finish().unwrap();
    let c = decode_excitation(&w.into_inner().unwrap()).unwrap();
    assert_eq!(
        c.road,
        Road::RoadSpeed {
            road_m: vec![0.25, 0.5],
            speed_m_s: None
        }
    );
}

fn ipc_of(batch: &arrow_array::RecordBatch, batches: usize) -> Vec<u8> {
    let mut w = arrow_ipc::writer::StreamWriter::try_new(Vec::new(), &batch.schema()).unwrap();
    for _ in 0..batches {
        w.write(batch).unwrap();
    }
    w.finish().unwrap();
    w.into_inner().unwrap()
}

#[test]
fn invalid_contents_are_errors() {
    use arrow_array::{ArrayRef, Float64Array, Int32Array, RecordBatch};
    let f = |v: Vec<Option<f64>>| -> ArrayRef { Arc::new(Float64Array::from(v)) };
    let ok_t = || f(vec![Some(0.0), Some(1.0)]);
    let cases: Vec<(RecordBatch, &str)> = vec![
        (
            RecordBatch::try_from_iter([("t_s", ok_t()), ("road_m", f(vec![Some(0.0), None]))])
                .unwrap(),
            "null",
        ),
        (
            RecordBatch::try_from_iter([
                ("t_s", ok_t()),
                ("road_m", f(vec![Some(0.0), Some(f64::NAN)])),
            ])
            .unwrap(),
            "non-finite",
        ),
        (
            RecordBatch::try_from_iter([
                ("t_s", f(vec![Some(1.0), Some(1.0)])),
                ("road_m", ok_t()),
            ])
            .unwrap(),
            "not strictly",
        ),
        (
            RecordBatch::try_from_iter([("t_s", ok_t()), ("front_m", ok_t())]).unwrap(),
            "rear_m",
        ),
        (
            RecordBatch::try_from_iter([("t_s", ok_t())]).unwrap(),
            "missing column",
        ),
        (
            RecordBatch::try_from_iter([("road_m", ok_t())]).unwrap(),
            "`t_s`",
        ),
        (
            RecordBatch::try_from_iter([
                ("t_s", ok_t()),
                ("road_m", ok_t()),
                ("front_m", ok_t()),
                ("rear_m", ok_t()),
            ])
            .unwrap(),
            "ambiguous",
        ),
        (
            RecordBatch::try_from_iter([
                ("t_s", ok_t()),
                ("road_m", Arc::new(Int32Array::from(vec![1, 2])) as ArrayRef),
            ])
            .unwrap(),
            "Float64",
        ),
    ];
    for (batch, needle) in cases {
        let err = decode_excitation(&ipc_of(&batch, 1))
            .unwrap_err()
            .to_string();
        assert!(err.contains(needle), "{err:?} should mention {needle:?}");
    }
    let two = RecordBatch::try_from_iter([("t_s", ok_t()), ("road_m", ok_t())]).unwrap();
    assert!(matches!(
        decode_excitation(&ipc_of(&two, 2)),
        Err(WireError::BatchCount { found: 2 })
    ));
    assert!(matches!(
        decode_excitation(&ipc_of(&two, 0)),
        Err(WireError::BatchCount { found: 0 })
    ));
    let huge = vec![0u8; MAX_PAYLOAD_BYTES + 1];
    assert!(matches!(
        decode_excitation(&huge),
        Err(WireError::TooLarge { .. })
    ));
    assert!(decode_excitation(&[]).is_err());
}

#[test]
fn fuzz_random_bytes_truncations_and_bit_flips_never_panic() {
    let mut rng = StdRng::seed_from_u64(2024);
    let mut valid = Vec::new();
    for _ in 0..20 {
        valid.push(encode_excitation(&random_chunk(&mut rng)).unwrap());
        valid.push(encode_response(&random_response(&mut rng)).unwrap());
    }
    let mut errors = 0usize;
    let mut check = |b: &[u8]| {
        // Must return (Ok or Err), never panic; count the errors so the test can fail.
        let r = decode_excitation(b);
        // The structural pre-check must catch what Arrow would panic on (the catch_unwind
        // behind it is only a last resort).
        assert!(!matches!(r, Err(WireError::DecoderPanic(_))), "{r:?}");
        if r.is_err() {
            errors += 1;
        }
        let r = decode_response(b);
        assert!(!matches!(r, Err(WireError::DecoderPanic(_))), "{r:?}");
        let _ = decode_alarm(b);
    };
    for _ in 0..2000 {
        let n = rng.random_range(0..2048);
        let b: Vec<u8> = (0..n).map(|_| rng.random()).collect();
        check(&b);
    }
    for v in &valid {
        for cut in (0..v.len()).step_by(7) {
            check(&v[..cut]);
        }
        for _ in 0..500 {
            let mut b = v.clone();
            for _ in 0..rng.random_range(1..4) {
                let i = rng.random_range(0..b.len());
                b[i] ^= 1 << rng.random_range(0..8);
            }
            check(&b);
        }
        // Mutate the header region hard: that is where lengths and offsets live.
        for _ in 0..500 {
            let mut b = v.clone();
            let i = rng.random_range(0..b.len().min(400));
            b[i] = rng.random();
            check(&b);
        }
    }
    assert!(
        errors > 2000,
        "random bytes must be rejected, got {errors} errors"
    );
}
