//! Arrow IPC framing shared by the excitation and response codecs.
//!
//! Decoding runs in three steps: a size check, a structural pre-check of the stream
//! framing (every flatbuffer verified, every buffer inside its message body, no
//! compression, no dictionaries, one record batch), then either the values read straight
//! from the body (every column a Float64 without nulls) or Arrow's own [`StreamDecoder`]
//! with full data validation ([`decode_payload`]). The pre-check exists because Arrow's
//! decoder assumes well-formed buffer offsets; the decode itself also runs under
//! `catch_unwind` so that a payload no check anticipated is still only an error.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;

use arrow_array::{Array, ArrayRef, Float32Array, Float64Array, RecordBatch};
use arrow_ipc::reader::StreamDecoder;
use arrow_ipc::writer::StreamWriter;
use arrow_schema::{DataType, Field, Schema};

use crate::{MAX_PAYLOAD_BYTES, MAX_ROWS, WireError};

const CONTINUATION: [u8; 4] = [0xff; 4];

/// Writes named Float64 columns as an Arrow IPC stream with one record batch.
#[cfg(test)]
pub(crate) fn encode_f64_columns(cols: &[(&str, &[f64])]) -> Result<Vec<u8>, WireError> {
    let cols: Vec<(&str, Option<&[f64]>)> = cols.iter().map(|(n, v)| (*n, Some(*v))).collect();
    let rows = cols.first().and_then(|c| c.1).map_or(0, <[f64]>::len);
    encode_nullable_f64_columns(&cols, rows)
}

/// Like [`encode_f64_columns`], with `None` for a column that is all null (nullable field,
/// `rows` nulls): a column the producer does not compute.
pub(crate) fn encode_nullable_f64_columns(
    cols: &[(&str, Option<&[f64]>)],
    rows: usize,
) -> Result<Vec<u8>, WireError> {
    encode_columns_with_metadata(cols, rows, &[])
}

/// Like [`encode_nullable_f64_columns`], with `metadata` as the schema's custom metadata
/// (key–value text pairs that every Arrow reader keeps and may ignore).
pub(crate) fn encode_columns_with_metadata(
    cols: &[(&str, Option<&[f64]>)],
    rows: usize,
    metadata: &[(&str, &str)],
) -> Result<Vec<u8>, WireError> {
    let expected = rows;
    let mut fields = Vec::with_capacity(cols.len());
    let mut arrays: Vec<ArrayRef> = Vec::with_capacity(cols.len());
    for (name, values) in cols {
        match values {
            Some(values) => {
                if values.len() != expected {
                    return Err(WireError::LengthMismatch {
                        column: (*name).to_string(),
                        len: values.len(),
                        expected,
                    });
                }
                fields.push(Field::new(*name, DataType::Float64, false));
                arrays.push(Arc::new(Float64Array::from(values.to_vec())));
            }
            None => {
                fields.push(Field::new(*name, DataType::Float64, true));
                arrays.push(Arc::new(Float64Array::new_null(expected)));
            }
        }
    }
    let schema = Schema::new(fields);
    let schema = Arc::new(if metadata.is_empty() {
        schema
    } else {
        schema.with_metadata(
            metadata
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
        )
    });
    let batch = RecordBatch::try_new(schema.clone(), arrays)?;
    let bytes_estimate = 512 + cols.len() * (expected * 8 + 64);
    let mut writer = StreamWriter::try_new(Vec::with_capacity(bytes_estimate), &schema)?;
    writer.write(&batch)?;
    writer.finish()?;
    let bytes = writer.into_inner()?;
    if bytes.len() > MAX_PAYLOAD_BYTES {
        return Err(WireError::TooLarge {
            bytes: bytes.len(),
            limit: MAX_PAYLOAD_BYTES,
        });
    }
    Ok(bytes)
}

fn read_u32(bytes: &[u8], pos: usize) -> Option<u32> {
    let b = bytes.get(pos..pos.checked_add(4)?)?;
    Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

fn framing(msg: impl Into<String>) -> WireError {
    WireError::Framing(msg.into())
}

/// What the pre-check learned, for the all-Float64 fast path.
#[derive(Debug, Default)]
struct Plan {
    /// Per field: its name when it is a Float64 column (None: any other type).
    f64_names: Vec<Option<String>>,
    /// Rows of the batch, where its body starts, per field the null count, and per
    /// buffer `(offset, length)` within the body.
    rows: usize,
    body_start: usize,
    null_counts: Vec<i64>,
    node_lengths: Vec<i64>,
    buffers: Vec<(usize, usize)>,
    /// The schema's custom metadata, in order.
    metadata: Vec<(String, String)>,
}

/// Walks the stream's messages and checks what Arrow's decoder takes on trust.
fn precheck(bytes: &[u8]) -> Result<Plan, WireError> {
    let mut plan = Plan::default();
    let mut pos = 0usize;
    let mut batches = 0usize;
    let mut saw_schema = false;
    let mut kinds: Vec<ColKind> = Vec::new();
    loop {
        if pos == bytes.len() {
            break; // EOF without an end marker is allowed by the IPC spec
        }
        let mut len = read_u32(bytes, pos).ok_or_else(|| framing("truncated message length"))?;
        pos += 4;
        if len.to_le_bytes() == CONTINUATION {
            len = read_u32(bytes, pos).ok_or_else(|| framing("truncated message length"))?;
            pos += 4;
        }
        if len == 0 {
            if pos != bytes.len() {
                return Err(framing("bytes after the end-of-stream marker"));
            }
            break;
        }
        let len = len as usize;
        let end = pos.checked_add(len).filter(|e| *e <= bytes.len());
        let end = end.ok_or_else(|| framing("message header runs past the payload"))?;
        let message = arrow_ipc::root_as_message(&bytes[pos..end])
            .map_err(|e| framing(format!("invalid message header: {e}")))?;
        pos = end;
        let body_len = usize::try_from(message.bodyLength())
            .map_err(|_| framing("negative message body length"))?;
        let body_end = pos.checked_add(body_len).filter(|e| *e <= bytes.len());
        let body_end = body_end.ok_or_else(|| framing("message body runs past the payload"))?;
        match message.header_type() {
            arrow_ipc::MessageHeader::Schema => {
                if saw_schema {
                    return Err(framing("second schema message"));
                }
                let schema = message
                    .header_as_schema()
                    .ok_or_else(|| framing("schema message without a schema"))?;
                kinds = schema_kinds(&schema)?;
                plan.f64_names = f64_names(&schema);
                plan.metadata = schema
                    .custom_metadata()
                    .map(|kv| {
                        kv.iter()
                            .map(|e| {
                                let text = |v: Option<&str>| v.unwrap_or_default().to_string();
                                (text(e.key()), text(e.value()))
                            })
                            .collect()
                    })
                    .unwrap_or_default();
                saw_schema = true;
            }
            arrow_ipc::MessageHeader::RecordBatch => {
                if !saw_schema {
                    return Err(framing("record batch before the schema"));
                }
                let rb = message
                    .header_as_record_batch()
                    .ok_or_else(|| framing("record batch message without a batch"))?;
                if rb.length() < 0 || rb.length() as u64 > MAX_ROWS as u64 {
                    return Err(WireError::TooManyRows {
                        rows: rb.length(),
                        limit: MAX_ROWS,
                    });
                }
                if rb.compression().is_some() {
                    return Err(framing("compressed record batches are not supported"));
                }
                let nodes: Vec<_> = rb.nodes().map(|n| n.iter().collect()).unwrap_or_default();
                let buffers: Vec<_> = rb.buffers().map(|b| b.iter().collect()).unwrap_or_default();
                if nodes.len() != kinds.len() {
                    return Err(framing("field node count differs from the schema"));
                }
                let wanted: usize = kinds.iter().map(|k| k.buffers()).sum();
                if buffers.len() != wanted {
                    return Err(framing("buffer count differs from the schema"));
                }
                for node in &nodes {
                    if node.length() < 0
                        || node.length() > rb.length()
                        || node.null_count() < 0
                        || node.null_count() > node.length()
                    {
                        return Err(framing("invalid field node length"));
                    }
                }
                for b in &buffers {
                    let ok = u64::try_from(b.offset()).ok().and_then(|o| {
                        let l = u64::try_from(b.length()).ok()?;
                        o.checked_add(l)
                    });
                    match ok {
                        Some(e) if e <= body_len as u64 => {}
                        _ => return Err(framing("buffer outside the message body")),
                    }
                }
                // Bitmaps must cover their rows (Arrow asserts this instead of erroring).
                let mut bi = 0;
                for (kind, node) in kinds.iter().zip(&nodes) {
                    let rows_bits = node.length() as u64;
                    if kind.buffers() > 0 {
                        let validity = buffers[bi].length() as u64;
                        if node.null_count() > 0 && validity * 8 < rows_bits {
                            return Err(framing("validity bitmap shorter than its column"));
                        }
                        if *kind == ColKind::Bool
                            && (buffers[bi + 1].length() as u64) * 8 < rows_bits
                        {
                            return Err(framing("boolean bitmap shorter than its column"));
                        }
                    }
                    bi += kind.buffers();
                }
                plan.rows = rb.length() as usize;
                plan.body_start = pos;
                plan.null_counts = nodes.iter().map(|n| n.null_count()).collect();
                plan.node_lengths = nodes.iter().map(|n| n.length()).collect();
                plan.buffers = buffers
                    .iter()
                    .map(|b| (b.offset() as usize, b.length() as usize))
                    .collect();
                batches += 1;
            }
            arrow_ipc::MessageHeader::DictionaryBatch => {
                return Err(framing("dictionary-encoded columns are not supported"));
            }
            other => return Err(framing(format!("unsupported message type {other:?}"))),
        }
        pos = body_end;
    }
    if !saw_schema {
        return Err(framing("no schema message"));
    }
    if batches != 1 {
        return Err(WireError::BatchCount { found: batches });
    }
    Ok(plan)
}

/// Per field of a schema message: its name if it is a Float64 column.
fn f64_names(schema: &arrow_ipc::Schema<'_>) -> Vec<Option<String>> {
    let Some(fields) = schema.fields() else {
        return Vec::new();
    };
    if schema.endianness() != arrow_ipc::Endianness::Little {
        return Vec::new(); // Arrow's decoder decides what to do with it
    }
    fields
        .iter()
        .map(|f| {
            let double = f.type_type() == arrow_ipc::Type::FloatingPoint
                && f.type_as_floating_point()
                    .is_some_and(|t| t.precision() == arrow_ipc::Precision::DOUBLE);
            double.then(|| f.name().unwrap_or_default().to_string())
        })
        .collect()
}

/// Named Float64 columns read straight from a payload.
#[derive(Debug)]
pub(crate) struct F64Cols {
    pub cols: Vec<(String, Vec<f64>)>,
    /// The schema's custom metadata.
    pub metadata: Vec<(String, String)>,
}

impl F64Cols {
    /// The first column of that name.
    pub(crate) fn get(&self, name: &str) -> Option<&[f64]> {
        self.cols
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }
}

/// A decoded payload holding exactly one record batch.
pub(crate) enum Decoded {
    /// Every column a Float64 without nulls (what wheelvib and the documented Python
    /// publisher send): read straight from the message body, no Arrow arrays built.
    Fast(F64Cols),
    /// Anything else the pre-check accepts, through Arrow's decoder.
    Batch(RecordBatch),
}

impl Decoded {
    /// The schema's custom metadata (key–value pairs; empty when there is none).
    pub(crate) fn metadata(&self) -> Vec<(String, String)> {
        match self {
            Decoded::Fast(c) => c.metadata.clone(),
            Decoded::Batch(b) => {
                let mut m: Vec<(String, String)> = b
                    .schema()
                    .metadata()
                    .iter()
                    .map(|(k, v)| (k.clone(), v.clone()))
                    .collect();
                m.sort();
                m
            }
        }
    }

    /// Column names in payload order.
    pub(crate) fn names(&self) -> Vec<String> {
        match self {
            Decoded::Fast(c) => c.cols.iter().map(|(n, _)| n.clone()).collect(),
            Decoded::Batch(b) => b
                .schema()
                .fields()
                .iter()
                .map(|f| f.name().clone())
                .collect(),
        }
    }
    /// True when some column's name satisfies `pred` (no allocation).
    pub(crate) fn any_name(&self, pred: impl Fn(&str) -> bool) -> bool {
        match self {
            Decoded::Fast(c) => c.cols.iter().any(|(n, _)| pred(n)),
            Decoded::Batch(b) => b.schema().fields().iter().any(|f| pred(f.name())),
        }
    }
    /// True when a column of that name exists.
    pub(crate) fn has(&self, name: &str) -> bool {
        match self {
            Decoded::Fast(c) => c.get(name).is_some(),
            Decoded::Batch(b) => b.column_by_name(name).is_some(),
        }
    }
    /// The first column of that name as floats (`None` when absent); nulls and non-float
    /// types are errors.
    pub(crate) fn float_col(&self, name: &str) -> Result<Option<FloatCol<'_>>, WireError> {
        match self {
            Decoded::Fast(c) => Ok(c.get(name).map(FloatCol::F64)),
            Decoded::Batch(b) => float_col(b, name),
        }
    }
}

/// Decodes a payload: size check, the structural pre-check, then the all-Float64 fast
/// path or, for anything else, Arrow's decoder. Errors are the same on either path.
pub(crate) fn decode_payload(bytes: &[u8]) -> Result<Decoded, WireError> {
    if bytes.len() > MAX_PAYLOAD_BYTES {
        return Err(WireError::TooLarge {
            bytes: bytes.len(),
            limit: MAX_PAYLOAD_BYTES,
        });
    }
    let plan = precheck(bytes)?;
    match read_f64_columns(bytes, &plan) {
        Some(cols) => Ok(Decoded::Fast(cols)),
        None => arrow_decode(bytes).map(Decoded::Batch),
    }
}

/// The fast path: the Float64 columns of a pre-checked payload read from its body, or
/// `None` when any column is of another type, has nulls or a short buffer.
fn read_f64_columns(bytes: &[u8], plan: &Plan) -> Option<F64Cols> {
    let n_fields = plan.f64_names.len();
    if n_fields == 0
        || plan.null_counts.len() != n_fields
        || plan.buffers.len() != 2 * n_fields
        || plan.null_counts.iter().any(|&c| c != 0)
        || plan.node_lengths.iter().any(|&l| l as usize != plan.rows)
    {
        return None;
    }
    let mut cols = Vec::with_capacity(n_fields);
    for (j, name) in plan.f64_names.iter().enumerate() {
        let name = name.as_ref()?;
        let (off, len) = plan.buffers[2 * j + 1];
        let need = plan.rows * 8;
        let start = plan.body_start.checked_add(off)?;
        let raw = bytes.get(start..start + need.min(len))?;
        if raw.len() != need {
            return None;
        }
        let values = raw
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
            .collect();
        cols.push((name.clone(), values));
    }
    Some(F64Cols {
        cols,
        metadata: plan.metadata.clone(),
    })
}

/// Column types the decoder accepts (others are refused before Arrow sees them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ColKind {
    /// Float16/32/64, Int8..64, UInt8..64: validity + values.
    Primitive,
    /// Boolean: validity + bit-packed values.
    Bool,
    /// Utf8/Binary (and Large): validity + offsets + values.
    Variable,
    /// Null: no buffers.
    Null,
}

impl ColKind {
    fn buffers(self) -> usize {
        match self {
            ColKind::Primitive | ColKind::Bool => 2,
            ColKind::Variable => 3,
            ColKind::Null => 0,
        }
    }
}

/// Checks every top-level field of a schema message: flat, not dictionary-encoded, of a
/// supported type with a well-formed type table (Arrow's converter unwraps these).
fn schema_kinds(schema: &arrow_ipc::Schema<'_>) -> Result<Vec<ColKind>, WireError> {
    use arrow_ipc::{Precision, Type};
    let Some(fields) = schema.fields() else {
        return Ok(Vec::new());
    };
    let mut kinds = Vec::with_capacity(fields.len());
    for field in fields.iter() {
        if field.dictionary().is_some() {
            return Err(framing("dictionary-encoded columns are not supported"));
        }
        if field.children().is_some_and(|c| !c.is_empty()) {
            return Err(framing("nested columns are not supported"));
        }
        let kind = match field.type_type() {
            Type::FloatingPoint => {
                let f = field
                    .type_as_floating_point()
                    .ok_or_else(|| framing("bad float type"))?;
                match f.precision() {
                    Precision::HALF | Precision::SINGLE | Precision::DOUBLE => ColKind::Primitive,
                    _ => return Err(framing("bad float precision")),
                }
            }
            Type::Int => {
                let i = field.type_as_int().ok_or_else(|| framing("bad int type"))?;
                if !matches!(i.bitWidth(), 8 | 16 | 32 | 64) {
                    return Err(framing("bad int width"));
                }
                ColKind::Primitive
            }
            Type::Bool => {
                field
                    .type_as_bool()
                    .ok_or_else(|| framing("bad bool type"))?;
                ColKind::Bool
            }
            Type::Utf8 => {
                field
                    .type_as_utf_8()
                    .ok_or_else(|| framing("bad utf8 type"))?;
                ColKind::Variable
            }
            Type::LargeUtf8 => {
                field
                    .type_as_large_utf_8()
                    .ok_or_else(|| framing("bad utf8 type"))?;
                ColKind::Variable
            }
            Type::Binary => {
                field
                    .type_as_binary()
                    .ok_or_else(|| framing("bad binary type"))?;
                ColKind::Variable
            }
            Type::LargeBinary => {
                field
                    .type_as_large_binary()
                    .ok_or_else(|| framing("bad binary type"))?;
                ColKind::Variable
            }
            Type::Null => {
                field
                    .type_as_null()
                    .ok_or_else(|| framing("bad null type"))?;
                ColKind::Null
            }
            other => {
                return Err(framing(format!(
                    "unsupported column type {other:?} (use Float64)"
                )));
            }
        };
        kinds.push(kind);
    }
    Ok(kinds)
}

/// Arrow's decoder on a payload that passed [`precheck`] (it must hold exactly one
/// record batch), under `catch_unwind`.
pub(crate) fn arrow_decode(bytes: &[u8]) -> Result<RecordBatch, WireError> {
    let result = catch_unwind(AssertUnwindSafe(|| -> Result<RecordBatch, WireError> {
        let mut decoder = StreamDecoder::new();
        let mut buffer = arrow_buffer_from(bytes);
        let mut batch = None;
        while !buffer.is_empty() {
            if let Some(b) = decoder.decode(&mut buffer)? {
                if batch.is_some() {
                    return Err(WireError::BatchCount { found: 2 });
                }
                batch = Some(b);
            }
        }
        decoder.finish()?;
        batch.ok_or(WireError::BatchCount { found: 0 })
    }));
    match result {
        Ok(r) => r,
        Err(panic) => {
            let msg = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| (*s).to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            Err(WireError::DecoderPanic(msg))
        }
    }
}

fn arrow_buffer_from(bytes: &[u8]) -> arrow_buffer::Buffer {
    arrow_buffer::Buffer::from(bytes.to_vec())
}

/// A float column read as `f64`, refusing nulls and other types.
pub(crate) enum FloatCol<'a> {
    /// Float64 values, borrowed.
    F64(&'a [f64]),
    /// Float32 values, widened on use.
    F32(&'a [f32]),
}

impl FloatCol<'_> {
    /// Copies the values into a `Vec<f64>`.
    pub(crate) fn to_vec(&self) -> Vec<f64> {
        match self {
            FloatCol::F64(v) => v.to_vec(),
            FloatCol::F32(v) => v.iter().map(|x| f64::from(*x)).collect(),
        }
    }
}

/// Looks up a float column by name; `None` when absent.
pub(crate) fn float_col<'a>(
    batch: &'a RecordBatch,
    name: &str,
) -> Result<Option<FloatCol<'a>>, WireError> {
    let Some(array) = batch.column_by_name(name) else {
        return Ok(None);
    };
    if array.null_count() > 0 {
        let row = (0..array.len()).find(|i| array.is_null(*i)).unwrap_or(0);
        return Err(WireError::Null {
            column: name.into(),
            row,
        });
    }
    if let Some(a) = array.as_any().downcast_ref::<Float64Array>() {
        return Ok(Some(FloatCol::F64(a.values())));
    }
    if let Some(a) = array.as_any().downcast_ref::<Float32Array>() {
        return Ok(Some(FloatCol::F32(a.values())));
    }
    Err(WireError::WrongType {
        column: name.into(),
        data_type: array.data_type().to_string(),
    })
}
