//! Excitation chunks as Arrow IPC.

use crate::WireError;
use crate::ipc::{self, Decoded, FloatCol};
use crate::stream::{
    AccelChannel, AccelUnit, ExcitationChunk, GPS_LAT_COLUMN, GPS_LON_COLUMN, GPS_SPEED_COLUMN,
    Gps, ROAD_COLUMNS, Road, parse_acc_column,
};

/// Encodes an excitation chunk as an Arrow IPC stream with one record batch of Float64
/// columns: `t_s` then `front_m`, `rear_m` or `road_m` [, `speed_m_s`], or one
/// `<mass>_acc_m_s2` per acceleration channel. A chunk with zero rows encodes the
/// end-of-stream marker. A chunk with GPS adds `lat_deg`, `lon_deg` [, `gps_speed_m_s`]
/// (NaN: no fix).
pub fn encode_excitation(chunk: &ExcitationChunk) -> Result<Vec<u8>, WireError> {
    encode_excitation_with_metadata(chunk, &[])
}

/// Schema metadata key of a stream's events ([`encode_excitation_with_metadata`]): a
/// replayed recording's events (JSON, a list of segments `{label, start_s, end_s, tags}`,
/// seconds from the stream's first sample) ride on its first chunk, so that the node
/// solving it gets them before its first sample, in order, and again if the chunk is
/// recovered.
pub const EVENTS_METADATA_KEY: &str = "wheelvib.events";

/// [`encode_excitation`] with `metadata` as the Arrow schema's custom metadata (text
/// key–value pairs; readers that do not know a key ignore it).
pub fn encode_excitation_with_metadata(
    chunk: &ExcitationChunk,
    metadata: &[(&str, &str)],
) -> Result<Vec<u8>, WireError> {
    if let Road::Acceleration { channels } = &chunk.road {
        if channels.is_empty() {
            return Err(WireError::NoChannels);
        }
        for (i, c) in channels.iter().enumerate() {
            if let Some(first) = channels[..i].iter().find(|p| p.mass == c.mass) {
                return Err(WireError::DuplicateChannel {
                    mass: c.mass.clone(),
                    first: first.column(),
                    second: c.column(),
                });
            }
        }
    }
    let data = chunk.road.columns();
    let mut cols: Vec<(&str, &[f64])> = Vec::with_capacity(1 + data.len());
    cols.push(("t_s", chunk.t_s.as_slice()));
    cols.extend(data.iter().map(|(n, v)| (n.as_ref(), *v)));
    if let Some(gps) = &chunk.gps {
        let names = [GPS_LAT_COLUMN, GPS_LON_COLUMN, GPS_SPEED_COLUMN];
        cols.extend(names.into_iter().zip(gps.columns()));
    }
    let rows = chunk.t_s.len();
    let cols: Vec<(&str, Option<&[f64]>)> = cols.iter().map(|(n, v)| (*n, Some(*v))).collect();
    ipc::encode_columns_with_metadata(&cols, rows, metadata)
}

/// [`decode_excitation`], with the payload's schema metadata (empty when it has none).
///
/// # Errors
/// As [`decode_excitation`].
pub fn decode_excitation_with_metadata(
    bytes: &[u8],
) -> Result<(ExcitationChunk, Vec<(String, String)>), WireError> {
    let decoded = ipc::decode_payload(bytes)?;
    Ok((excitation_from_batch(&decoded)?, decoded.metadata()))
}

/// The payload `bytes` (an excitation chunk) encoded again with `metadata` added to its
/// schema: a replay's first chunk, taken from its spool, gets the stream's events.
///
/// # Errors
/// As [`decode_excitation`] and [`encode_excitation`].
pub fn with_metadata(bytes: &[u8], metadata: &[(&str, &str)]) -> Result<Vec<u8>, WireError> {
    let (chunk, mut old) = decode_excitation_with_metadata(bytes)?;
    old.retain(|(k, _)| !metadata.iter().any(|(m, _)| m == k));
    let mut all: Vec<(&str, &str)> = old.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
    all.extend_from_slice(metadata);
    encode_excitation_with_metadata(&chunk, &all)
}

/// Decodes and validates an excitation payload.
///
/// The column names say what the payload carries: `front_m` + `rear_m`, or `road_m`
/// [+ `speed_m_s`], or acceleration columns `<mass>_acc_m_s2` / `<mass>_acc_g` (the latter
/// multiplied by [`STANDARD_GRAVITY_M_S2`](crate::stream::STANDARD_GRAVITY_M_S2)), one
/// channel each, in column order. Road and acceleration columns together are refused, as
/// are two columns for one mass.
///
/// Optional GPS columns `lat_deg` and `lon_deg` (both or neither) [+ `gps_speed_m_s`] go
/// into [`ExcitationChunk::gps`]; NaN there means no fix, a value out of range (|lat| > 90,
/// |lon| > 180, a negative speed) is refused.
///
/// Accepts Float64 or Float32 columns, ignores unknown columns, refuses nulls, NaN,
/// infinity and a `t_s` that is not strictly increasing, payloads over
/// [`crate::MAX_PAYLOAD_BYTES`] and anything but exactly one record batch. Zero rows is the
/// end-of-stream marker (an empty chunk of the layout the columns name).
pub fn decode_excitation(bytes: &[u8]) -> Result<ExcitationChunk, WireError> {
    excitation_from_batch(&ipc::decode_payload(bytes)?)
}

fn required(batch: &Decoded, name: &str) -> Result<Vec<f64>, WireError> {
    let col = batch
        .float_col(name)?
        .ok_or_else(|| WireError::MissingColumn {
            column: name.into(),
        })?;
    checked(name, &col)
}

/// Copies a column and checks that every value is finite.
fn checked(name: &str, col: &FloatCol<'_>) -> Result<Vec<f64>, WireError> {
    let values = col.to_vec();
    let all_finite = values.iter().all(|v| v.is_finite());
    if !all_finite {
        let (row, value) = values
            .iter()
            .enumerate()
            .find(|(_, v)| !v.is_finite())
            .map_or((0, f64::NAN), |(i, v)| (i, *v));
        return Err(WireError::NonFinite {
            column: name.into(),
            row,
            value,
        });
    }
    Ok(values)
}

fn excitation_from_batch(batch: &Decoded) -> Result<ExcitationChunk, WireError> {
    let mut chunk = road_from_batch(batch)?;
    chunk.gps = gps(batch)?;
    Ok(chunk)
}

/// The GPS columns of a payload, checked: NaN (no fix) is allowed, infinity and values out
/// of range are not.
fn gps(batch: &Decoded) -> Result<Option<Gps>, WireError> {
    let column = |name: &str, limit: (f64, f64), range: &'static str| {
        let Some(col) = batch.float_col(name)? else {
            return Ok(None);
        };
        let values = col.to_vec();
        if let Some((row, &value)) = values
            .iter()
            .enumerate()
            .find(|(_, v)| !v.is_nan() && !(limit.0..=limit.1).contains(*v))
        {
            return Err(WireError::GpsOutOfRange {
                column: name.into(),
                row,
                value,
                range,
            });
        }
        Ok(Some(values))
    };
    let lat = column(GPS_LAT_COLUMN, (-90.0, 90.0), "[-90, 90] degrees")?;
    let lon = column(GPS_LON_COLUMN, (-180.0, 180.0), "[-180, 180] degrees")?;
    let speed = column(GPS_SPEED_COLUMN, (0.0, f64::MAX), "[0, ∞) m/s")?;
    match (lat, lon) {
        (Some(lat_deg), Some(lon_deg)) => Ok(Some(Gps {
            lat_deg,
            lon_deg,
            speed_m_s: speed,
        })),
        (None, None) => Ok(None),
        (Some(_), None) => Err(WireError::MissingColumn {
            column: format!("{GPS_LON_COLUMN} (it goes with {GPS_LAT_COLUMN})"),
        }),
        (None, Some(_)) => Err(WireError::MissingColumn {
            column: format!("{GPS_LAT_COLUMN} (it goes with {GPS_LON_COLUMN})"),
        }),
    }
}

fn road_from_batch(batch: &Decoded) -> Result<ExcitationChunk, WireError> {
    let t_s = required(batch, "t_s")?;
    if let Some(row) = t_s.windows(2).position(|w| w[1] <= w[0]) {
        return Err(WireError::NonMonotonicTime {
            row: row + 1,
            prev_t_s: t_s[row],
            t_s: t_s[row + 1],
        });
    }
    if batch.any_name(|n| parse_acc_column(n).is_some()) {
        let names = batch.names();
        let acc: Vec<(&str, &str, AccelUnit)> = names
            .iter()
            .filter_map(|n| parse_acc_column(n).map(|(mass, unit)| (n.as_str(), mass, unit)))
            .collect();
        let acc_column = acc.first().map_or("", |a| a.0);
        if let Some(road_column) = ROAD_COLUMNS[..3].iter().find(|c| batch.has(c)) {
            return Err(WireError::MixedExcitation {
                road_column: (*road_column).into(),
                acc_column: acc_column.into(),
            });
        }
        return acceleration(batch, t_s, &acc);
    }
    let has = |n: &str| batch.has(n);
    let (front, rear, road) = (has("front_m"), has("rear_m"), has("road_m"));
    let road = match (front, rear, road) {
        (true, true, false) => Road::FrontRear {
            front_m: required(batch, "front_m")?,
            rear_m: required(batch, "rear_m")?,
        },
        (false, false, true) => {
            let speed_m_s = match batch.float_col("speed_m_s")? {
                Some(col) => Some(checked("speed_m_s", &col)?),
                None => None,
            };
            Road::RoadSpeed {
                road_m: required(batch, "road_m")?,
                speed_m_s,
            }
        }
        (_, _, true) => return Err(WireError::AmbiguousRoad),
        (true, false, false) => {
            return Err(WireError::MissingColumn {
                column: "rear_m".into(),
            });
        }
        (false, true, false) => {
            return Err(WireError::MissingColumn {
                column: "front_m".into(),
            });
        }
        (false, false, false) => {
            return Err(WireError::MissingColumn {
                column: "road_m (or front_m and rear_m, or <mass>_acc_m_s2 / <mass>_acc_g)".into(),
            });
        }
    };
    Ok(ExcitationChunk {
        t_s,
        road,
        gps: None,
    })
}

/// The acceleration channels of a payload, in column order, converted to m/s².
fn acceleration(
    batch: &Decoded,
    t_s: Vec<f64>,
    acc: &[(&str, &str, AccelUnit)],
) -> Result<ExcitationChunk, WireError> {
    let mut channels: Vec<AccelChannel> = Vec::with_capacity(acc.len());
    for (i, &(column, mass, unit)) in acc.iter().enumerate() {
        if let Some(&(first, ..)) = acc[..i].iter().find(|p| p.1 == mass) {
            return Err(WireError::DuplicateChannel {
                mass: mass.into(),
                first: first.into(),
                second: column.into(),
            });
        }
        let mut values = required(batch, column)?;
        if unit != AccelUnit::MetrePerSecond2 {
            let g = unit.to_m_s2();
            values.iter_mut().for_each(|v| *v *= g);
        }
        channels.push(AccelChannel {
            mass: mass.into(),
            acc_m_s2: values,
        });
    }
    Ok(ExcitationChunk {
        gps: None,
        t_s,
        road: Road::Acceleration { channels },
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    /// The all-Float64 fast path and Arrow's decoder give the same chunk, bit for bit.
    #[test]
    fn fast_path_equals_arrow_decoder() {
        for rows in [0usize, 1, 7, 100, 1000] {
            let t_s: Vec<f64> = (0..rows).map(|i| i as f64 * 1e-3).collect();
            let y: Vec<f64> = t_s.iter().map(|t| (t * 7.3).sin() * 1e-3 - 0.0).collect();
            for road in [
                Road::FrontRear {
                    front_m: y.clone(),
                    rear_m: y.iter().map(|v| -v).collect(),
                },
                Road::RoadSpeed {
                    road_m: y.clone(),
                    speed_m_s: Some(vec![1.25; rows]),
                },
                Road::RoadSpeed {
                    road_m: y.clone(),
                    speed_m_s: None,
                },
                Road::Acceleration {
                    channels: vec![
                        AccelChannel {
                            mass: "seat".into(),
                            acc_m_s2: y.iter().map(|v| v + 9.81).collect(),
                        },
                        AccelChannel {
                            mass: "pelvis".into(),
                            acc_m_s2: y.clone(),
                        },
                    ],
                },
            ] {
                let chunk = ExcitationChunk {
                    gps: None,
                    t_s: t_s.clone(),
                    road,
                };
                let bytes = encode_excitation(&chunk).unwrap();
                let fast = ipc::decode_payload(&bytes).unwrap();
                assert!(matches!(fast, Decoded::Fast(_)), "fast path");
                let a = excitation_from_batch(&fast).unwrap();
                let batch = Decoded::Batch(ipc::arrow_decode(&bytes).unwrap());
                let b = excitation_from_batch(&batch).unwrap();
                assert_eq!(format!("{a:?}"), format!("{b:?}"));
                assert_eq!(a, chunk);
            }
        }
    }

    fn gps_chunk(lat_deg: Vec<f64>, speed: bool) -> ExcitationChunk {
        let n = lat_deg.len();
        ExcitationChunk {
            t_s: (0..n).map(|i| i as f64 * 1e-2).collect(),
            road: Road::Acceleration {
                channels: vec![AccelChannel {
                    mass: "seat".into(),
                    acc_m_s2: vec![9.81; n],
                }],
            },
            gps: Some(Gps {
                lat_deg,
                lon_deg: (0..n).map(|i| 8.5 + i as f64 * 1e-5).collect(),
                speed_m_s: speed.then(|| vec![1.2; n]),
            }),
        }
    }

    /// GPS travels with the chunk, NaN (no fix) included; a latitude out of range, or a
    /// latitude without its longitude, is refused naming the column.
    #[test]
    fn gps_columns_round_trip_and_are_checked() {
        for speed in [false, true] {
            let chunk = gps_chunk(vec![f64::NAN, 47.0, 47.1, f64::NAN], speed);
            let back = decode_excitation(&encode_excitation(&chunk).unwrap()).unwrap();
            let (a, b) = (chunk.gps.unwrap(), back.gps.unwrap());
            assert_eq!(a.speed_m_s, b.speed_m_s);
            for (x, y) in a
                .lat_deg
                .iter()
                .zip(&b.lat_deg)
                .chain(a.lon_deg.iter().zip(&b.lon_deg))
            {
                assert_eq!(x.to_bits(), y.to_bits());
            }
        }
        let bad = encode_excitation(&gps_chunk(vec![47.0, 91.0], false)).unwrap();
        let e = decode_excitation(&bad).unwrap_err();
        assert!(
            matches!(&e, WireError::GpsOutOfRange { column, row: 1, .. } if column == "lat_deg"),
            "{e}"
        );
        let bytes = ipc::encode_f64_columns(&[
            ("t_s", &[0.0, 0.01][..]),
            ("seat_acc_m_s2", &[9.8, 9.8][..]),
            ("lat_deg", &[47.0, 47.0][..]),
        ])
        .unwrap();
        let e = decode_excitation(&bytes).unwrap_err();
        assert!(e.to_string().contains("lon_deg"), "{e}");
    }

    /// Schema metadata rides with a chunk: written, read back on the fast path, added to an
    /// encoded payload without touching its values, and absent from a plain payload (which
    /// encodes as before).
    #[test]
    fn metadata_rides_with_a_chunk() {
        let chunk = ExcitationChunk {
            t_s: vec![0.0, 0.001, 0.002],
            road: Road::FrontRear {
                front_m: vec![0.0, 1e-3, 2e-3],
                rear_m: vec![0.0, 0.5e-3, 1e-3],
            },
            gps: None,
        };
        let plain = encode_excitation(&chunk).unwrap();
        assert_eq!(
            plain,
            encode_excitation_with_metadata(&chunk, &[]).unwrap(),
            "no metadata, the same bytes"
        );
        let (c, m) = decode_excitation_with_metadata(&plain).unwrap();
        assert_eq!((c, m), (chunk.clone(), vec![]));
        let events = r#"[{"label":"kerb","start_s":0.001,"end_s":0.002}]"#;
        let with = with_metadata(&plain, &[(EVENTS_METADATA_KEY, events)]).unwrap();
        let (c, m) = decode_excitation_with_metadata(&with).unwrap();
        assert_eq!(c, chunk);
        assert_eq!(
            m,
            vec![(EVENTS_METADATA_KEY.to_string(), events.to_string())]
        );
        // A reader that knows nothing of it decodes the same chunk.
        assert_eq!(decode_excitation(&with).unwrap(), chunk);
        // Added again, a key replaces its old value.
        let again = with_metadata(&with, &[(EVENTS_METADATA_KEY, "[]")]).unwrap();
        let (_, m) = decode_excitation_with_metadata(&again).unwrap();
        assert_eq!(m, vec![(EVENTS_METADATA_KEY.to_string(), "[]".to_string())]);
    }
}
