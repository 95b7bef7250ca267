//! Response chunks as Arrow IPC.

use std::sync::Arc;

use arrow_array::Array;

use wheelvib_solver::response::{ResponseChunk, ResponseSchema};

use crate::WireError;
use crate::ipc;
use crate::stream::{GPS_LAT_COLUMN, GPS_LON_COLUMN, GPS_SPEED_COLUMN};

/// Encodes a response chunk: one Float64 column per schema column, in table order. A
/// column the run does not solve ([`ResponseSchema::is_solved`], an acceleration-driven
/// run) is a nullable all-null column.
pub fn encode_response(chunk: &ResponseChunk) -> Result<Vec<u8>, WireError> {
    if chunk.columns.len() != chunk.schema.columns.len() {
        return Err(WireError::ResponseLayout(format!(
            "chunk has {} columns, its schema names {}",
            chunk.columns.len(),
            chunk.schema.columns.len()
        )));
    }
    let schema = &chunk.schema;
    let cols: Vec<(&str, Option<&[f64]>)> = schema
        .columns
        .iter()
        .zip(&chunk.columns)
        .enumerate()
        .map(|(i, (n, c))| (n.as_str(), schema.is_solved(i).then_some(c.as_slice())))
        .collect();
    ipc::encode_nullable_f64_columns(&cols, chunk.len())
}

/// The end-of-stream marker of a response stream: a zero-row batch with the schema's columns
/// (unsolved ones nullable, as in [`encode_response`]).
pub fn end_of_stream_response(schema: &ResponseSchema) -> Vec<u8> {
    let empty: Vec<(&str, Option<&[f64]>)> = schema
        .columns
        .iter()
        .enumerate()
        .map(|(i, n)| (n.as_str(), schema.is_solved(i).then_some(&[][..])))
        .collect();
    // Writing a zero-row batch into memory cannot fail (no I/O, equal lengths, far below the
    // size limit), so an empty Vec here is unreachable in practice.
    ipc::encode_nullable_f64_columns(&empty, 0).unwrap_or_default()
}

/// Parses mass and link names out of response column names and checks the layout; `solved`
/// says, per column, whether it holds values (all `true` for a road-driven run). The drive
/// mass of an acceleration-driven run is the one whose acceleration is solved but whose
/// displacement is not.
fn schema_from_names(names: &[String], solved: &[bool]) -> Result<ResponseSchema, WireError> {
    let bad = |msg: String| WireError::ResponseLayout(msg);
    let head = ["t_s", "front_road_m", "rear_road_m"];
    for (i, h) in head.iter().enumerate() {
        if names.get(i).map(String::as_str) != Some(*h) {
            return Err(bad(format!("column {i} must be `{h}`")));
        }
    }
    let mut i = 3;
    let mut masses = Vec::new();
    while let Some(m) = names.get(i).and_then(|n| n.strip_suffix("_disp_m")) {
        masses.push(m.to_string());
        i += 3;
    }
    let mut links = Vec::new();
    while let Some(l) = names.get(i).and_then(|n| n.strip_suffix("_rel_m")) {
        links.push(l.to_string());
        i += 1;
    }
    let mut measured = Vec::new();
    for n in names.iter().skip(i + 1) {
        match n
            .strip_prefix("measured_")
            .and_then(|m| m.strip_suffix("_acc_m_s2"))
        {
            Some(m) => measured.push(m.to_string()),
            None => break,
        }
    }
    let gps: Vec<String> = names
        .iter()
        .skip(i + 1 + measured.len())
        .take_while(|n| [GPS_LAT_COLUMN, GPS_LON_COLUMN, GPS_SPEED_COLUMN].contains(&n.as_str()))
        .cloned()
        .collect();
    let plain = ResponseSchema::new(masses.clone(), links.clone());
    let is = |c: usize| solved.get(c).copied().unwrap_or(true);
    let drive = (0..masses.len()).find(|&m| is(plain.col_acc(m)) && !is(plain.col_disp(m)));
    let schema = match drive {
        None => plain.with_measured(measured).with_gps(gps),
        Some(d) => {
            let solved_masses: Vec<bool> =
                (0..masses.len()).map(|m| is(plain.col_disp(m))).collect();
            let solved_links: Vec<bool> = (0..links.len()).map(|j| is(plain.col_link(j))).collect();
            let strain = is(plain.col_strain());
            ResponseSchema::driven(
                masses.clone(),
                links,
                &masses[d],
                &solved_masses,
                &solved_links,
                strain,
                measured,
            )
            .with_gps(gps)
        }
    };
    let observed: Vec<bool> = (0..names.len()).map(is).collect();
    if schema.columns == names && schema.solved != observed {
        return Err(bad(
            "the null columns do not match a road- or acceleration-driven layout".into(),
        ));
    }
    if schema.columns != names {
        let first = schema
            .columns
            .iter()
            .zip(names)
            .position(|(a, b)| a != b)
            .unwrap_or(schema.columns.len().min(names.len()));
        return Err(bad(format!(
            "at column {first}: expected `{}`, found `{}`",
            schema.columns.get(first).map_or("(end)", String::as_str),
            names.get(first).map_or("(end)", String::as_str)
        )));
    }
    Ok(schema)
}

/// Decodes a response payload, rebuilding the [`ResponseSchema`] from its column names
/// (masses from `<mass>_disp_m`, links from `<link>_rel_m`, measured channels from
/// `measured_<mass>_acc_m_s2`, GPS from `lat_deg`, `lon_deg`, `gps_speed_m_s`) and its
/// all-null columns (unsolved: NaN in the chunk). Zero
/// rows is end of stream.
pub fn decode_response(bytes: &[u8]) -> Result<ResponseChunk, WireError> {
    let mut decoded = ipc::decode_payload(bytes)?;
    if let ipc::Decoded::Fast(c) = &decoded
        && c.cols.first().is_some_and(|(_, v)| v.is_empty())
    {
        // An end-of-stream marker: its fields' nullability tells the unsolved columns.
        decoded = ipc::Decoded::Batch(ipc::arrow_decode(bytes)?);
    }
    let names = decoded.names();
    let solved: Vec<bool> = match &decoded {
        ipc::Decoded::Fast(_) => vec![true; names.len()],
        ipc::Decoded::Batch(b) => b
            .schema()
            .fields()
            .iter()
            .zip(b.columns())
            .map(|(f, a)| {
                let all_null = if a.is_empty() {
                    f.is_nullable()
                } else {
                    a.null_count() == a.len()
                };
                !all_null
            })
            .collect(),
    };
    let schema = Arc::new(schema_from_names(&names, &solved)?);
    let rows = match &decoded {
        ipc::Decoded::Fast(c) => c.cols.first().map_or(0, |(_, v)| v.len()),
        ipc::Decoded::Batch(b) => b.num_rows(),
    };
    let mut columns = Vec::with_capacity(names.len());
    for (i, name) in names.iter().enumerate() {
        if !solved[i] {
            columns.push(vec![f64::NAN; rows]);
            continue;
        }
        let col = decoded
            .float_col(name)?
            .ok_or_else(|| WireError::MissingColumn {
                column: name.clone(),
            })?;
        columns.push(col.to_vec());
    }
    Ok(ResponseChunk { schema, columns })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// An acceleration-driven chunk: unsolved columns travel as nulls and come back NaN and
    /// flagged, measured channels and the drive mass are rebuilt from the names; the end
    /// marker keeps the layout.
    #[test]
    fn driven_layout_round_trips() {
        let masses: Vec<String> = ["head", "pelvis", "seat", "frame"]
            .map(String::from)
            .to_vec();
        let links: Vec<String> = ["head_pelvis", "pelvis_seat", "seat_frame", "frame_road"]
            .map(String::from)
            .to_vec();
        let schema = Arc::new(ResponseSchema::driven(
            masses,
            links,
            "seat",
            &[true, true, false, false],
            &[true, true, false, false],
            true,
            vec!["frame".into(), "pelvis".into()],
        ));
        let rows = 5;
        let columns: Vec<Vec<f64>> = (0..schema.columns.len())
            .map(|c| {
                if schema.is_solved(c) {
                    (0..rows).map(|r| (c * 10 + r) as f64 * 0.1).collect()
                } else {
                    vec![f64::NAN; rows]
                }
            })
            .collect();
        let chunk = ResponseChunk {
            schema: schema.clone(),
            columns,
        };
        let back = decode_response(&encode_response(&chunk).unwrap()).unwrap();
        assert_eq!(*back.schema, *schema);
        assert_eq!(back.schema.drive.as_deref(), Some("seat"));
        for (c, (a, b)) in chunk.columns.iter().zip(&back.columns).enumerate() {
            for (x, y) in a.iter().zip(b) {
                assert!(
                    x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()),
                    "{c}"
                );
            }
        }
        let eos = decode_response(&end_of_stream_response(&schema)).unwrap();
        assert!(eos.is_empty());
        assert_eq!(*eos.schema, *schema);
    }

    #[test]
    fn layout_is_checked() {
        let s = ResponseSchema::new(vec!["head".into(), "seat".into()], vec!["head_seat".into()]);
        let all = vec![true; s.columns.len()];
        assert_eq!(schema_from_names(&s.columns, &all).unwrap(), s);
        let mut wrong = s.columns.clone();
        wrong.swap(3, 4);
        assert!(matches!(
            schema_from_names(&wrong, &all),
            Err(WireError::ResponseLayout(_))
        ));
        let mut short = s.columns.clone();
        short.pop();
        assert!(schema_from_names(&short, &all).is_err());
        let mut extra = s.columns.clone();
        extra.push("x".into());
        assert!(schema_from_names(&extra, &all).is_err());
    }
}
