//! Response chunks as Arrow IPC.

use std::sync::Arc;

use wheelvib_solver::response::{ResponseChunk, ResponseSchema};

use crate::WireError;
use crate::ipc;

/// Encodes a response chunk: one Float64 column per schema column, in table order.
pub fn encode_response(chunk: &ResponseChunk) -> Result<Vec<u8>, WireError> {
    if chunk.columns.len() != chunk.schema.columns.len() {
        return Err(WireError::ResponseLayout(format!(
            "chunk has {} columns, its schema names {}",
            chunk.columns.len(),
            chunk.schema.columns.len()
        )));
    }
    let cols: Vec<(&str, &[f64])> = chunk
        .schema
        .columns
        .iter()
        .zip(&chunk.columns)
        .map(|(n, c)| (n.as_str(), c.as_slice()))
        .collect();
    ipc::encode_f64_columns(&cols)
}

/// The end-of-stream marker of a response stream: a zero-row batch with the schema's columns.
pub fn end_of_stream_response(schema: &ResponseSchema) -> Vec<u8> {
    let empty: Vec<(&str, &[f64])> = schema
        .columns
        .iter()
        .map(|n| (n.as_str(), &[][..]))
        .collect();
    // Writing a zero-row batch into memory cannot fail (no I/O, equal lengths, far below the
    // size limit), so an empty Vec here is unreachable in practice.
    ipc::encode_f64_columns(&empty).unwrap_or_default()
}

/// Parses mass and link names out of response column names and checks the layout.
fn schema_from_names(names: &[String]) -> Result<ResponseSchema, WireError> {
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
    let schema = ResponseSchema::new(masses, links);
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
/// (masses from `<mass>_disp_m`, links from `<link>_rel_m`). Zero rows is end of stream.
pub fn decode_response(bytes: &[u8]) -> Result<ResponseChunk, WireError> {
    let decoded = ipc::decode_payload(bytes)?;
    let names = decoded.names();
    let schema = Arc::new(schema_from_names(&names)?);
    let mut columns = Vec::with_capacity(names.len());
    for name in &names {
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
mod tests {
    use super::*;

    #[test]
    fn layout_is_checked() {
        let s = ResponseSchema::new(vec!["head".into(), "seat".into()], vec!["head_seat".into()]);
        assert_eq!(schema_from_names(&s.columns).unwrap(), s);
        let mut wrong = s.columns.clone();
        wrong.swap(3, 4);
        assert!(matches!(
            schema_from_names(&wrong),
            Err(WireError::ResponseLayout(_))
        ));
        let mut short = s.columns.clone();
        short.pop();
        assert!(schema_from_names(&short).is_err());
        let mut extra = s.columns.clone();
        extra.push("x".into());
        assert!(schema_from_names(&extra).is_err());
    }
}
