//! The `.rrd` footer's manifest (Rerun's RRD manifest: a row per chunk with its entity, byte
//! span, and time range and row count per timeline and component; and the recording's
//! schema), built from each chunk's Arrow batch as written.
//!
//! Rerun's `RrdManifestBuilder` (0.36.3) parses every batch back into a `ChunkBatch` (its
//! column descriptors from the fields' metadata) and that into a `Chunk`, then reads a few
//! numbers off it; its `SchemaBuilder` takes the parsed batch again. The parsing is most of
//! that work and depends only on the batch's fields and entity: a recording of 16 chairs has
//! over two thousand entities, most of them logged in one or two chunks, and each chair's
//! entities have the same sets of fields as every other chair's. Here a batch is parsed
//! only when its fields are new ([`Layouts`]: its [`Shape`]); a new entity of a known shape
//! gets the shape's descriptors with its path ([`Entity`]), and every chunk's numbers are
//! read from its arrays directly. The schema is built as Rerun's `SchemaBuilder` builds it.
//!
//! The result is Rerun's manifest exactly: the same rows, columns and schema
//! (`tests::the_footer_equals_the_one_rerun_builds_itself` in `file.rs` compares it with the
//! footer Rerun's own encoder writes, on chunks with sparse and empty components, unsorted
//! times, static data, a `Clear`, several timelines and entities sharing fields). On a Rerun
//! upgrade, compare [`Manifest`] with `RrdManifestBuilder` and `SchemaBuilder`, and
//! [`Shape`] with `ChunkBatch`'s parse, again.

use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;

use re_protos::common::v1alpha1::{DataframePart, Schema as ProtoSchema};
use re_protos::log_msg::v1alpha1 as proto;
use re_sorbet::{ChunkBatch, ColumnDescriptor, SorbetError};
use re_span::Span;
use rerun::ComponentBatch as _;
use rerun::ComponentDescriptor;
use rerun::external::arrow::array::{
    Array, ArrayRef, AsArray, BooleanArray, ListArray, RecordBatch, RecordBatchOptions,
    StringArray, UInt64Array,
};
use rerun::external::arrow::datatypes::{Field, Fields, Schema};
use rerun::external::arrow::error::ArrowError;
use rerun::external::re_log_encoding::{CodecError, RawRrdManifest};
use rerun::external::re_log_types::{
    AbsoluteTimeRange, EntityPath, StoreId, TimeInt, TimeType, Timeline, TimelineName,
};
use rerun::log::{ChunkId, TimeColumn};

/// How the batches with one set of fields map onto the manifest, whatever their entity.
pub(super) struct Shape {
    /// The batch's fields, names, types and metadata: the key.
    fields: Fields,
    /// No index column: the chunk is static.
    pub(super) is_static: bool,
    /// Index columns: the batch's column, its timeline, and whether its metadata says the
    /// times are sorted (which Rerun trusts).
    times: Vec<(usize, Timeline, bool)>,
    /// Component columns: the batch's column and its descriptor.
    components: Vec<(usize, ComponentDescriptor)>,
    /// Every column's descriptor as Rerun parses it, for the first chunk's entity.
    template: Vec<ColumnDescriptor>,
}

/// What a chunk's entity adds to its shape: the entity path and every column's descriptor
/// and name in the recording's schema.
pub(super) struct Entity {
    entity_path: EntityPath,
    columns: Vec<(String, ColumnDescriptor)>,
}

impl Shape {
    fn of(parsed: &ChunkBatch) -> Self {
        let mut times = Vec::new();
        let mut components = Vec::new();
        let mut template = Vec::new();
        for (i, (descr, _)) in parsed.all_columns().enumerate() {
            match descr {
                ColumnDescriptor::RowId(_) => {}
                ColumnDescriptor::Time(t) => times.push((i, t.timeline(), t.is_sorted())),
                ColumnDescriptor::Component(c) => components.push((i, c.component_descriptor())),
            }
            template.push(descr.clone());
        }
        Self {
            fields: parsed.fields().clone(),
            is_static: parsed.is_static(),
            times,
            components,
            template,
        }
    }

    /// The columns of this shape for `entity_path`: as Rerun's parse makes a component's
    /// descriptor, the chunk's entity unless the field names one of its own.
    fn entity(&self, entity_path: EntityPath) -> Entity {
        let columns = self
            .template
            .iter()
            .zip(self.fields.iter())
            .map(|(descr, field)| {
                let mut descr = descr.clone();
                if let ColumnDescriptor::Component(c) = &mut descr
                    && !field
                        .metadata()
                        .contains_key(re_sorbet::metadata::SORBET_ENTITY_PATH)
                {
                    c.entity_path = entity_path.clone();
                }
                (descr.column_name(re_sorbet::BatchType::Dataframe), descr)
            })
            .collect();
        Entity {
            entity_path,
            columns,
        }
    }
}

/// A chunk's shape and entity, and the chunk parsed when its shape is not read raw.
pub(super) struct Laid {
    pub(super) shape: Arc<Shape>,
    entity: Arc<Entity>,
    /// The parsed chunk, whose columns the shape indexes when the raw batch's do not line
    /// up with them; `None` when the raw batch is read through the shape.
    parsed: Option<ChunkBatch>,
}

/// An entity's columns under one shape.
type ShapedEntity = (Arc<Shape>, Arc<Entity>);

/// The shapes and entities seen so far.
#[derive(Default)]
pub(super) struct Layouts {
    /// Shapes by a hash of their fields' names (then compared whole).
    shapes: HashMap<u64, Vec<Arc<Shape>>>,
    /// Entities by their path as the batches' metadata spells it, then by shape.
    entities: HashMap<String, Vec<ShapedEntity>>,
}

impl Layouts {
    /// The shape and entity of `batch`. A batch of a new shape is parsed (Rerun's parsing,
    /// with its errors), and the shape kept to read the next ones raw if the parse changed
    /// nothing (a batch of this Rerun version needs no migration).
    pub(super) fn get(&mut self, batch: &RecordBatch) -> Result<Laid, SorbetError> {
        let schema = batch.schema_ref();
        let path = schema.metadata.get(re_sorbet::metadata::SORBET_ENTITY_PATH);
        // Hashed in place: this runs for every chunk, on the recording-stream thread.
        let names = {
            let mut h = std::hash::DefaultHasher::new();
            for f in schema.fields().iter() {
                std::hash::Hash::hash(f.name(), &mut h);
            }
            std::hash::Hasher::finish(&h)
        };
        // A batch without an entity is parsed, to fail or not as Rerun's parse does.
        let known = path
            .and(self.shapes.get(&names))
            .and_then(|shapes| shapes.iter().find(|s| s.fields == *schema.fields()))
            .cloned();
        let (shape, parsed) = match known {
            Some(shape) => (shape, None),
            None => {
                let parsed = ChunkBatch::try_from(batch)?;
                let exact = parsed.fields() == schema.fields()
                    && parsed.num_columns() == batch.num_columns()
                    && (0..batch.num_columns())
                        .all(|i| parsed.column(i).to_data() == batch.column(i).to_data());
                let shape = Arc::new(Shape::of(&parsed));
                if exact && path.is_some() {
                    self.shapes.entry(names).or_default().push(shape.clone());
                    (shape, None)
                } else {
                    // Not kept: every batch of it is parsed.
                    let entity = Arc::new(shape.entity(parsed.entity_path().clone()));
                    return Ok(Laid {
                        shape,
                        entity,
                        parsed: Some(parsed),
                    });
                }
            }
        };
        let path = path.map(String::as_str).unwrap_or_default();
        let seen = match self.entities.get_mut(path) {
            Some(seen) => seen,
            None => self.entities.entry(path.to_owned()).or_default(),
        };
        let entity = match seen.iter().find(|(s, _)| Arc::ptr_eq(s, &shape)) {
            Some((_, e)) => e.clone(),
            None => {
                // As Rerun's parse reads it.
                let e = Arc::new(shape.entity(EntityPath::parse_forgiving(path)));
                seen.push((shape.clone(), e.clone()));
                e
            }
        };
        Ok(Laid {
            shape,
            entity,
            parsed,
        })
    }
}

/// Rerun's `RrdManifestIndexColumn`: per chunk, the time range (inclusive; static is
/// `TimeInt::STATIC`, stored as null), whether the chunk has static data, its row count.
#[derive(Debug, Clone)]
struct IndexColumn {
    starts_inclusive: Vec<TimeInt>,
    ends_inclusive: Vec<TimeInt>,
    has_static_data: Vec<bool>,
    num_rows: Vec<u64>,
}

impl IndexColumn {
    fn new_padded(n: usize) -> Self {
        Self {
            starts_inclusive: vec![TimeInt::STATIC; n],
            ends_inclusive: vec![TimeInt::STATIC; n],
            has_static_data: vec![false; n],
            num_rows: vec![0; n],
        }
    }

    fn pad_extend(&mut self, n: usize) {
        let e = |v: &mut Vec<TimeInt>| v.extend(std::iter::repeat_n(TimeInt::STATIC, n));
        e(&mut self.starts_inclusive);
        e(&mut self.ends_inclusive);
        self.has_static_data.extend(std::iter::repeat_n(false, n));
        self.num_rows.extend(std::iter::repeat_n(0, n));
    }

    fn push_range(&mut self, range: AbsoluteTimeRange) {
        if range == AbsoluteTimeRange::EMPTY {
            self.starts_inclusive.push(TimeInt::STATIC);
            self.ends_inclusive.push(TimeInt::STATIC);
        } else {
            self.starts_inclusive.push(range.min());
            self.ends_inclusive.push(range.max());
        }
    }
}

#[derive(Debug, Clone)]
struct TemporalColumn {
    timeline: Timeline,
    index: IndexColumn,
}

/// One recording's manifest, as Rerun's `RrdManifestBuilder` holds it.
#[derive(Default)]
pub(super) struct Manifest {
    /// Rerun's `SchemaBuilder`: per column name of the recording's schema, the first
    /// descriptor seen and (static in any chunk, semantically empty in every chunk).
    schema: HashMap<String, (ColumnDescriptor, (bool, bool))>,
    rows: Rows,
}

/// The manifest's rows: a row per chunk, an index column per timeline and component.
#[derive(Default)]
struct Rows {
    chunk_ids: Vec<ChunkId>,
    chunk_is_static: Vec<bool>,
    chunk_num_rows: Vec<u64>,
    byte_offsets: Vec<u64>,
    byte_sizes: Vec<u64>,
    byte_sizes_uncompressed: Vec<u64>,
    entity_paths: Vec<EntityPath>,
    columns_static: BTreeMap<ComponentDescriptor, IndexColumn>,
    columns_temporal: BTreeMap<TimelineName, TemporalColumn>,
    columns: BTreeMap<(TimelineName, ComponentDescriptor), TemporalColumn>,
}

/// A manifest built, and its Protobuf message (Rerun's `RawRrdManifest::to_transport`
/// without its re-check of the manifest, `sanity_check_cheap`: the tests run it).
pub(super) struct Built {
    pub(super) manifest: RawRrdManifest,
    pub(super) transport: proto::RrdManifest,
}

/// The error Rerun's builder gives for a malformed chunk.
fn malformed(why: String) -> CodecError {
    CodecError::ArrowDeserialization(ArrowError::SchemaError(why))
}

impl Manifest {
    /// Appends a chunk (its batch as written, laid out by `laid`), and therefore a row, as
    /// Rerun's `RrdManifestBuilder::append` does.
    pub(super) fn append(
        &mut self,
        batch: &RecordBatch,
        laid: &Laid,
        span: Span<u64>,
        size_uncompressed: u64,
    ) -> Result<(), CodecError> {
        let (shape, entity) = (&*laid.shape, &*laid.entity);
        let batch: &RecordBatch = laid.parsed.as_ref().map_or(batch, |p| p);
        // Everything read and checked first: a malformed chunk adds nothing.
        let chunk_id = match batch
            .schema_ref()
            .metadata
            .get(re_sorbet::metadata::RERUN_CHUNK_ID)
            .map(|s| s.parse::<ChunkId>())
        {
            Some(Ok(id)) => id,
            _ => return Err(malformed("a chunk without a valid chunk id".to_owned())),
        };
        let lists = shape
            .components
            .iter()
            .map(|(i, desc)| {
                batch
                    .column(*i)
                    .as_list_opt::<i32>()
                    .map(|l| (l, desc))
                    .ok_or_else(|| {
                        malformed(format!(
                            "component column {} of {} is not a list",
                            desc.component, entity.entity_path
                        ))
                    })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let times = shape
            .times
            .iter()
            .map(|&(i, timeline, is_sorted)| {
                let times = TimeColumn::read_array(batch.column(i).as_ref())
                    .map_err(|e| malformed(format!("bad time column {}: {e}", timeline.name())))?;
                Ok(TimeColumn::new(is_sorted.then_some(true), timeline, times))
            })
            .collect::<Result<Vec<_>, CodecError>>()?;
        self.merge_schema(batch, shape, entity);
        self.rows.chunk_ids.push(chunk_id);
        self.rows.chunk_is_static.push(shape.is_static);
        self.rows.chunk_num_rows.push(batch.num_rows() as u64);
        self.rows.byte_offsets.push(span.start);
        self.rows.byte_sizes.push(span.len);
        self.rows.byte_sizes_uncompressed.push(size_uncompressed);
        self.rows.entity_paths.push(entity.entity_path.clone());
        let n = self.rows.chunk_ids.len().saturating_sub(1);
        if shape.is_static {
            for (_, desc) in &lists {
                let column = self
                    .rows
                    .columns_static
                    .entry((*desc).clone())
                    .or_insert_with(|| IndexColumn::new_padded(n));
                column.starts_inclusive.push(TimeInt::STATIC);
                column.ends_inclusive.push(TimeInt::STATIC);
                column.has_static_data.push(true);
            }
            self.rows.pad_index_columns();
            return Ok(());
        }
        for time_column in &times {
            let timeline = *time_column.timeline();
            let column = self
                .rows
                .columns_temporal
                .entry(*timeline.name())
                .or_insert_with(|| TemporalColumn {
                    timeline,
                    index: IndexColumn::new_padded(n),
                });
            column.index.push_range(time_column.time_range());
            column.index.has_static_data.push(false);
            for (list, desc) in &lists {
                let Some(range) = component_time_range(time_column, list) else {
                    continue;
                };
                let column = self
                    .rows
                    .columns
                    .entry((*timeline.name(), (*desc).clone()))
                    .or_insert_with(|| TemporalColumn {
                        timeline,
                        index: IndexColumn::new_padded(n),
                    });
                column.index.push_range(range);
                column
                    .index
                    .num_rows
                    .push(list.len().saturating_sub(list.null_count()) as u64);
                column.index.has_static_data.push(true);
            }
        }
        self.rows.pad_index_columns();
        Ok(())
    }

    /// Rerun's `SchemaBuilder::add_chunk`: each column's first descriptor is kept; a
    /// component's is static if any chunk is, and semantically empty (no values in any row)
    /// if every chunk's is; index and row-id columns are neither.
    fn merge_schema(&mut self, batch: &RecordBatch, shape: &Shape, entity: &Entity) {
        for ((name, descr), array) in entity.columns.iter().zip(batch.columns()) {
            let this = match descr {
                ColumnDescriptor::RowId(_) | ColumnDescriptor::Time(_) => (false, false),
                ColumnDescriptor::Component(_) => (
                    shape.is_static,
                    array
                        .as_list_opt::<i32>()
                        .is_some_and(|l: &ListArray| l.values().is_empty()),
                ),
            };
            match self.schema.get_mut(name) {
                Some((_, merged)) => {
                    merged.0 |= this.0;
                    merged.1 &= this.1;
                }
                None => {
                    self.schema.insert(name.clone(), (descr.clone(), this));
                }
            }
        }
    }

    /// Rerun's `SchemaBuilder::build`: the recording's schema, each component column with
    /// its merged metadata and whether it is a `Clear` tombstone, the chunk-level sorting
    /// flag dropped.
    fn schema_fields(schema: HashMap<String, (ColumnDescriptor, (bool, bool))>) -> Vec<Field> {
        let clear = <rerun::archetypes::Clear as rerun::Archetype>::all_components();
        schema
            .into_values()
            .map(|(mut descr, (is_static, is_empty))| {
                if let ColumnDescriptor::Component(c) = &mut descr {
                    let component = c.component_descriptor();
                    c.is_static = is_static;
                    c.is_semantically_empty = is_empty;
                    c.is_tombstone = clear.iter().any(|d| d == &component);
                }
                let mut field = descr.to_arrow_field(re_sorbet::BatchType::Dataframe);
                field.metadata_mut().remove("rerun:is_sorted");
                field
            })
            .collect()
    }

    /// The manifest, as Rerun's `RrdManifestBuilder::build` makes it, and its Protobuf
    /// message. The file's end waits for this, with the cores otherwise idle: the data's
    /// columns and their IPC on one thread, the schema's fields and IPC on this one, and the
    /// schema's hash (sorted fields, IPC, SHA-256) on a third.
    pub(super) fn build(self, store_id: StoreId) -> Result<Built, CodecError> {
        let Self { schema, rows } = self;
        let panicked = |what: &str| malformed(format!("the footer's {what} thread panicked"));
        std::thread::scope(|scope| {
            let data = scope.spawn(move || {
                rows.into_record_batch().map(|batch| {
                    let part: DataframePart = batch.clone().into();
                    (batch, part)
                })
            });
            let sorbet_schema = Arc::new(Schema::new_with_metadata(
                Self::schema_fields(schema),
                HashMap::new(),
            ));
            let for_hash = sorbet_schema.clone();
            let hash = scope.spawn(move || RawRrdManifest::compute_sorbet_schema_sha256(&for_hash));
            let schema_proto = ProtoSchema::try_from(sorbet_schema.as_ref())
                .map_err(CodecError::ArrowSerialization)?;
            let sorbet_schema_sha256 = hash
                .join()
                .map_err(|_| panicked("schema hash"))?
                .map_err(CodecError::ArrowSerialization)?;
            // The hash thread has ended: the schema has one owner again.
            let sorbet_schema = Arc::unwrap_or_clone(sorbet_schema);
            let (data, part) = data.join().map_err(|_| panicked("manifest data"))??;
            Ok(Built {
                transport: proto::RrdManifest {
                    store_id: Some(store_id.clone().into()),
                    sorbet_schema_sha256: Some(sorbet_schema_sha256.to_vec().into()),
                    sorbet_schema: Some(schema_proto),
                    data: Some(part),
                },
                manifest: RawRrdManifest {
                    store_id,
                    sorbet_schema,
                    sorbet_schema_sha256,
                    data,
                },
            })
        })
    }
}

impl Rows {
    /// Rerun's `pad_index_columns`: every index column as long as the chunk list.
    fn pad_index_columns(&mut self) {
        for (_, desc) in self.columns.keys() {
            self.columns_static
                .entry(desc.clone())
                .or_insert_with(|| IndexColumn::new_padded(0));
        }
        let rows = self.chunk_ids.len();
        for column in self
            .columns_static
            .values_mut()
            .chain(self.columns_temporal.values_mut().map(|c| &mut c.index))
            .chain(self.columns.values_mut().map(|c| &mut c.index))
        {
            column.pad_extend(rows.saturating_sub(column.has_static_data.len()));
        }
    }

    /// Rerun's `fields`: the manifest's columns, in order.
    fn fields(&self) -> Vec<Field> {
        let mut fields = vec![
            RawRrdManifest::field_chunk_entity_path(),
            RawRrdManifest::field_chunk_id(),
            RawRrdManifest::field_chunk_is_static(),
            RawRrdManifest::field_chunk_num_rows(),
            RawRrdManifest::field_chunk_byte_offset(),
            RawRrdManifest::field_chunk_byte_size(),
            RawRrdManifest::field_chunk_byte_size_uncompressed(),
        ];
        fields.extend(
            self.columns_static
                .keys()
                .map(RawRrdManifest::field_has_static_data),
        );
        for c in self.columns_temporal.values() {
            fields.push(RawRrdManifest::field_index_start(&c.timeline, None));
            fields.push(RawRrdManifest::field_index_end(&c.timeline, None));
        }
        for ((_, desc), c) in &self.columns {
            fields.push(RawRrdManifest::field_index_start(&c.timeline, Some(desc)));
            fields.push(RawRrdManifest::field_index_end(&c.timeline, Some(desc)));
            fields.push(RawRrdManifest::field_index_num_rows(
                &c.timeline,
                Some(desc),
            ));
        }
        fields
    }

    /// Rerun's `into_record_batch` (its `into_columns` under its `schema`).
    fn into_record_batch(mut self) -> Result<RecordBatch, CodecError> {
        self.pad_index_columns();
        let schema = Arc::new(Schema::new_with_metadata(self.fields(), HashMap::new()));
        let num_rows = self.chunk_ids.len();
        let bound = |t: TimeType, times: &[TimeInt]| -> ArrayRef {
            t.make_arrow_array_from_time_ints(times.iter().copied())
        };
        let u64s = |v: Vec<u64>| -> ArrayRef { Arc::new(UInt64Array::from(v)) };
        let mut columns: Vec<ArrayRef> = vec![
            Arc::new(StringArray::from_iter_values(
                self.entity_paths.iter().map(ToString::to_string),
            )),
            self.chunk_ids
                .to_arrow()
                .map_err(|e| malformed(format!("chunk ids: {e}")))?,
            Arc::new(BooleanArray::from(self.chunk_is_static)),
            u64s(self.chunk_num_rows),
            u64s(self.byte_offsets),
            u64s(self.byte_sizes),
            u64s(self.byte_sizes_uncompressed),
        ];
        columns.extend(
            self.columns_static
                .into_values()
                .map(|c| Arc::new(BooleanArray::from(c.has_static_data)) as ArrayRef),
        );
        for c in self.columns_temporal.values() {
            columns.push(bound(c.timeline.typ(), &c.index.starts_inclusive));
            columns.push(bound(c.timeline.typ(), &c.index.ends_inclusive));
        }
        for c in self.columns.into_values() {
            columns.push(bound(c.timeline.typ(), &c.index.starts_inclusive));
            columns.push(bound(c.timeline.typ(), &c.index.ends_inclusive));
            columns.push(u64s(c.index.num_rows));
        }
        RecordBatch::try_new_with_options(
            schema,
            columns,
            &RecordBatchOptions::new().with_row_count(Some(num_rows)),
        )
        .map_err(CodecError::ArrowSerialization)
    }
}

/// One component's time range in a chunk, as Rerun's `TimeColumn::time_range_per_component`
/// gives it: the chunk's range when the component is dense, the range of its non-null rows
/// when sparse, nothing when its validity is empty.
fn component_time_range(times: &TimeColumn, list: &ListArray) -> Option<AbsoluteTimeRange> {
    let Some(validity) = list.nulls() else {
        return Some(times.time_range());
    };
    if validity.is_empty() {
        return None;
    }
    if validity.null_count() == 0 {
        return Some(times.time_range());
    }
    let raw = times.times_raw();
    let valid = || {
        raw.iter()
            .enumerate()
            .filter(|(i, _)| validity.is_valid(*i))
    };
    let (min, max) = if times.is_sorted() {
        (valid().next(), valid().next_back())
    } else {
        (
            valid().min_by_key(|(_, t)| **t),
            valid().max_by_key(|(_, t)| **t),
        )
    };
    Some(AbsoluteTimeRange::new(
        min.map_or(TimeInt::MAX, |(_, t)| TimeInt::new_temporal(*t)),
        max.map_or(TimeInt::MIN, |(_, t)| TimeInt::new_temporal(*t)),
    ))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use rerun::external::re_log_types::LogMsg;

    use super::*;

    /// A batch is parsed only when its fields are new; a new entity of a known shape gets
    /// the descriptors and column names a parse of its own batch would give.
    #[test]
    fn a_batch_is_parsed_only_for_new_fields() {
        let mut layouts = Layouts::default();
        let (mut chunks, mut parsed) = (0, 0);
        let mut seen: Vec<Fields> = Vec::new();
        for m in super::super::file::tests::messages() {
            let LogMsg::ArrowMsg(_, msg) = m else {
                continue;
            };
            chunks += 1;
            let laid = layouts.get(&msg.batch).unwrap();
            let fields = msg.batch.schema_ref().fields().clone();
            let new = !seen.contains(&fields);
            // Parsed to make the shape, then kept (the batch needed no migration).
            assert!(laid.parsed.is_none());
            parsed += usize::from(new);
            if new {
                seen.push(fields);
            }
            let own = ChunkBatch::try_from(&msg.batch).unwrap();
            assert_eq!(laid.shape.is_static, own.is_static());
            assert_eq!(&laid.entity.entity_path, own.entity_path());
            let theirs: Vec<_> = own
                .all_columns()
                .map(|(d, _)| (d.column_name(re_sorbet::BatchType::Dataframe), d.clone()))
                .collect();
            assert_eq!(laid.entity.columns, theirs, "{}", own.entity_path());
        }
        assert!(chunks > 20 && parsed < chunks / 3, "{parsed} of {chunks}");
    }
}
