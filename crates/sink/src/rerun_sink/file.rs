//! The recording's sink for a `.rrd` file.
//!
//! Rerun's own file sink stops its writer thread at the first write error (a full disk, a
//! file-size limit) while a flush already queued behind it keeps waiting for an answer that
//! never comes: the run hangs. [`FileLink`] writes with Rerun's encoder on a thread of its
//! own that keeps the first error, goes on draining its queue and answers every flush with
//! that error, so the sink fails with the file's path and cause and removes the file.
//!
//! The file's footer (Rerun's RRD manifest: a row per chunk, with its entity, time ranges
//! and byte span) is built on a second thread, [`FooterBuilder`], from the same messages,
//! spans and sizes, in the same order, as Rerun's encoder builds it on its own thread. Rerun
//! parses every chunk back from its Arrow batch twice for it (about a sixth of the live
//! pipeline's time when done in line with the writing, docs/performance.md); here a batch
//! is parsed only when its set of fields is new (`manifest.rs`).
//!
//! The end of the file, the footer's Protobuf message and Rerun's stream footer, is written
//! here as Rerun's encoder writes it (`FooterBuilder::finish`, [`finish_file`]), without the
//! encoder's re-check of the manifest it has just built, which was half of the time the
//! file's end took (every stream's pipeline waits for it). The file goes to the disk as it
//! grows ([`WritebackFile`]: direct I/O on local disks), so its fsync has little left to do.

use std::collections::HashMap;
use std::io::Write;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crossbeam_channel::{Receiver, Sender, bounded};
use re_protos::common::v1alpha1::Compression as ProtoCompression;
use re_protos::log_msg::v1alpha1 as proto;
use re_sorbet::SorbetError;
use re_span::Span;
use rerun::external::arrow::ipc::writer::StreamWriter;
use rerun::external::re_log_encoding::external::lz4_flex;
use rerun::external::re_log_encoding::{
    CodecError, Encodable, EncodeError, Encoder, EncodingOptions, MessageHeader, MessageKind,
    RrdFooter, StreamFooter, ToTransport,
};
use rerun::external::re_log_types::{ArrowMsg, LogMsg, StoreId};
use rerun::log::ChunkBatcherConfig;
use rerun::sink::{LogSink, SinkFlushError};

use super::manifest::{Laid, Layouts, Manifest};
use crate::writeback::WritebackFile;

/// Messages queued in front of the writer (Rerun's file sink queues as many).
const QUEUE: usize = 1024;

/// How the file is encoded: Protobuf frames, Arrow payloads compressed with LZ4.
const OPTIONS: EncodingOptions = EncodingOptions::PROTOBUF_COMPRESSED;

/// A message in its transport form (Protobuf, the Arrow payload compressed).
type Transport = <LogMsg as ToTransport>::Output;

/// A message and its encoding, made by the caller of [`FileLink::send`] ([`encode`]).
struct Encoded {
    msg: LogMsg,
    transport: Transport,
    /// An Arrow message's chunk shape and entity (its batch parsed only when the shape is
    /// new), for the frame's `is_static` and for the footer.
    laid: Option<Result<Laid, SorbetError>>,
}

enum Job {
    Msg(Box<Encoded>),
    /// A message that could not be encoded: the file fails with this.
    Unencodable(String),
    Flush(Sender<Result<(), String>>),
}

/// The first write error of a [`FileLink`], shared with the sink.
#[derive(Default)]
pub(crate) struct FileState {
    failure: Mutex<Option<String>>,
}

impl FileState {
    /// The first failure, if any.
    pub fn failure(&self) -> Option<String> {
        self.failure.lock().ok().and_then(|f| f.clone())
    }
    fn fail(&self, why: String) {
        if let Ok(mut f) = self.failure.lock() {
            f.get_or_insert(why);
        }
    }
}

/// Writes a recording to a file; see the module.
pub(crate) struct FileLink {
    tx: Option<Sender<Job>>,
    writer: Option<std::thread::JoinHandle<()>>,
    /// The chunk shapes and entities seen so far (`send` runs on Rerun's recording-stream
    /// thread).
    layouts: Mutex<Layouts>,
}

impl FileLink {
    /// Creates `path` and starts its writer.
    pub fn create(path: &Path) -> std::io::Result<(Self, Arc<FileState>)> {
        let file = WritebackFile::create(path)?;
        let state = Arc::new(FileState::default());
        let (tx, rx) = bounded::<Job>(QUEUE);
        let shared = state.clone();
        let writer = std::thread::Builder::new()
            .name("wheelvib-rrd-writer".into())
            .spawn(move || write_file(file, &rx, &shared))?;
        Ok((
            Self {
                tx: Some(tx),
                writer: Some(writer),
                layouts: Mutex::new(Layouts::default()),
            },
            state,
        ))
    }
}

/// A message as written, for the footer: where its bytes are (after its header) and its
/// size uncompressed, what Rerun's encoder records for it.
struct Written {
    msg: LogMsg,
    laid: Option<Result<Laid, SorbetError>>,
    span: Span<u64>,
    size_uncompressed: u64,
}

/// The footer Rerun's encoder builds for itself (its private `FooterState` in 0.36.3): an
/// RRD manifest per store, a row per Arrow message in the order written.
#[derive(Default)]
struct FooterBuilder {
    manifests: HashMap<StoreId, Manifest>,
}

impl FooterBuilder {
    fn append(&mut self, w: Written) -> Result<(), EncodeError> {
        if let (LogMsg::ArrowMsg(store_id, msg), Some(laid)) = (&w.msg, w.laid) {
            // Rerun's `FooterState` parses the batch here; `encode` did only for a new
            // shape (`manifest.rs`).
            let laid = laid?;
            self.manifests.entry(store_id.clone()).or_default().append(
                &msg.batch,
                &laid,
                w.span,
                w.size_uncompressed,
            )?;
        }
        Ok(())
    }

    /// The footer, and its Protobuf message encoded (as Rerun's `RrdFooter::to_transport`
    /// encodes it, byte for byte: `tests::the_footer_is_encoded_as_rerun_encodes_it`).
    fn finish(self) -> Result<(RrdFooter, Vec<u8>), EncodeError> {
        let mut transport = HashMap::new();
        let mut manifests = HashMap::new();
        for (id, m) in self.manifests {
            let built = m.build(id.clone())?;
            transport.insert(id.clone(), built.transport);
            manifests.insert(id, built.manifest);
        }
        let footer = RrdFooter { manifests };
        // In the order Rerun's `to_transport` takes them: the footer's own.
        let manifests = footer
            .manifests
            .keys()
            .filter_map(|id| transport.remove(id))
            .collect();
        let mut out = Vec::new();
        proto::RrdFooter { manifests }.to_rrd_bytes(&mut out)?;
        Ok((footer, out))
    }
}

/// The footer thread: appends every written message, keeps draining after an error (the
/// writer is never blocked by it), and sends the encoded footer or the first error to
/// `done`. The footer's memory is freed after that, off the writer's way.
fn footer_thread(rx: &Receiver<Written>, done: &Sender<Result<Vec<u8>, EncodeError>>) {
    match build_footer(rx) {
        Ok((footer, bytes)) => {
            let _ = done.send(Ok(bytes));
            // Tens of thousands of schema fields and columns for a long recording.
            drop(footer);
        }
        Err(e) => {
            let _ = done.send(Err(e));
        }
    }
}

/// Appends every written message; the footer, or the first error.
fn build_footer(rx: &Receiver<Written>) -> Result<(RrdFooter, Vec<u8>), EncodeError> {
    let mut footer = FooterBuilder::default();
    let mut failed = None;
    for w in rx {
        // `w` is dropped on this thread (by `append`, or here after an error): the chunks'
        // memory is freed here too.
        if failed.is_none()
            && let Err(e) = footer.append(w)
        {
            failed = Some(e);
        }
    }
    match failed {
        Some(e) => Err(e),
        None => footer.finish(),
    }
}

/// Encodes a message as the file's encoder would ([`OPTIONS`]). An Arrow message's frame
/// is built here as Rerun's `arrow_msg_app_to_transport` builds it (0.36.3), byte for byte
/// (`tests::the_footer_equals_the_one_rerun_builds_itself`), except that the chunk is not
/// parsed back from its batch for the frame's `is_static` (Rerun's
/// `re_sorbet::is_static_chunk`) and again for the footer (its `FooterState`): its shape
/// (`manifest.rs`) says both, and is parsed once per set of fields.
fn encode(msg: LogMsg, layouts: &mut Layouts) -> Result<Encoded, EncodeError> {
    let LogMsg::ArrowMsg(store_id, arrow_msg) = &msg else {
        let transport = msg.to_transport(OPTIONS.compression)?;
        return Ok(Encoded {
            msg,
            transport,
            laid: None,
        });
    };
    let laid = layouts.get(&arrow_msg.batch);
    let is_static = laid.as_ref().ok().map(|l| l.shape.is_static);
    let frame = arrow_frame(store_id, arrow_msg, is_static)?;
    Ok(Encoded {
        transport: proto::log_msg::Msg::ArrowMsg(frame),
        msg,
        laid: Some(laid),
    })
}

/// An Arrow message's Protobuf frame: the batch as an Arrow IPC stream, LZ4-compressed
/// ([`OPTIONS`]), as Rerun's `encode_arrow` writes it.
fn arrow_frame(
    store_id: &StoreId,
    msg: &ArrowMsg,
    is_static: Option<bool>,
) -> Result<proto::ArrowMsg, CodecError> {
    let mut uncompressed = Vec::new();
    let mut sw = StreamWriter::try_new(&mut uncompressed, msg.batch.schema_ref().as_ref())
        .map_err(CodecError::ArrowSerialization)?;
    sw.write(&msg.batch)
        .map_err(CodecError::ArrowSerialization)?;
    sw.finish().map_err(CodecError::ArrowSerialization)?;
    drop(sw);
    let uncompressed_size = u64::try_from(uncompressed.len())?;
    Ok(proto::ArrowMsg {
        store_id: Some(store_id.clone().into()),
        chunk_id: Some(msg.chunk_id.into()),
        compression: ProtoCompression::Lz4 as i32,
        uncompressed_size,
        encoding: proto::Encoding::ArrowIpc as i32,
        payload: lz4_flex::block::compress(&uncompressed).into(),
        is_static,
    })
}

/// Writes one encoded message, without the encoder's own footer bookkeeping (the footer
/// thread does it).
#[allow(unsafe_code)]
fn write_one<W: std::io::Write>(
    enc: &mut Encoder<W>,
    encoded: Encoded,
) -> Result<Written, EncodeError> {
    let Encoded {
        msg,
        transport,
        laid,
    } = encoded;
    // SAFETY: the contract is that the message respects the encoder's settings: `encode`
    // made it with `OPTIONS`' compression, and every encoder here is created with
    // `OPTIONS`. (The encoder stops keeping a footer of its own; `write_file` gives it the
    // one built alongside.)
    let (span, size_uncompressed) = unsafe { enc.append_transport_without_footer(&transport)? };
    Ok(Written {
        msg,
        laid,
        span,
        size_uncompressed,
    })
}

/// A writer that counts the bytes through it: where the footer starts.
struct Counted<W> {
    inner: W,
    written: u64,
}

impl<W: Write> Write for Counted<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.written += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// Ends the file with the encoded footer as Rerun's encoder ends it (its `finish_impl`,
/// 0.36.3): the end message's header, the footer, then the stream footer that points at it
/// (offset and checksum). Hands the writer back, flushed.
fn finish_file<W: Write>(enc: Encoder<Counted<W>>, footer: &[u8]) -> Result<W, EncodeError> {
    let mut w = enc.into_inner()?;
    let mut header = Vec::with_capacity(MessageHeader::ENCODED_SIZE_BYTES);
    MessageHeader {
        kind: MessageKind::End,
        len: footer.len() as u64,
    }
    .to_rrd_bytes(&mut header)?;
    w.write_all(&header)?;
    let footer_at = w.written;
    w.write_all(footer)?;
    let mut tail = Vec::new();
    StreamFooter::from_rrd_footer_bytes(footer_at, footer).to_rrd_bytes(&mut tail)?;
    w.write_all(&tail)?;
    w.flush()?;
    Ok(w.inner)
}

/// The writer thread: see the module.
fn write_file(file: WritebackFile, rx: &Receiver<Job>, state: &FileState) {
    // The sink's error names the file; the encoder's says what failed.
    let fail = |e: &dyn std::fmt::Display| state.fail(e.to_string());
    let mut encoder = match Encoder::new_eager(
        rerun::external::re_build_info::CrateVersion::LOCAL,
        OPTIONS,
        Counted {
            inner: file,
            written: 0,
        },
    ) {
        Ok(mut e) => {
            e.do_not_emit_footer();
            Some(e)
        }
        Err(e) => {
            fail(&e);
            None
        }
    };
    let (footer_tx, footer_rx) = bounded::<Written>(QUEUE);
    let (done_tx, done_rx) = bounded(1);
    // Not joined: the writer waits for the footer's bytes, not for its memory to be freed.
    let footer = std::thread::Builder::new()
        .name("wheelvib-rrd-footer".into())
        .spawn(move || footer_thread(&footer_rx, &done_tx));
    if let Err(e) = footer {
        fail(&format!("cannot start the footer thread: {e}"));
        encoder = None;
    }
    for job in rx {
        match job {
            Job::Unencodable(e) => {
                if encoder.take().is_some() {
                    fail(&e);
                }
            }
            Job::Msg(m) => {
                if let Some(enc) = encoder.as_mut() {
                    match write_one(enc, *m) {
                        // The footer thread only stops once this sender is gone.
                        Ok(w) => {
                            let _ = footer_tx.send(w);
                        }
                        Err(e) => {
                            fail(&e);
                            encoder = None;
                        }
                    }
                }
            }
            Job::Flush(done) => {
                if let Some(enc) = encoder.as_mut()
                    && let Err(e) = enc.flush_blocking()
                {
                    fail(&e);
                    encoder = None;
                }
                let _ = done.send(state.failure().map_or(Ok(()), Err));
            }
        }
    }
    // Every sender is gone: the recording is closed. The footer, then the data out of the
    // buffer.
    drop(footer_tx);
    if let Some(enc) = encoder {
        let result = match done_rx.recv() {
            Ok(Ok(footer)) => finish_file(enc, &footer)
                .and_then(|w| w.finish().map_err(EncodeError::Write).map(drop)),
            Ok(Err(e)) => Err(e),
            Err(_) => {
                fail(&"the .rrd footer thread stopped");
                return;
            }
        };
        if let Err(e) = result {
            fail(&e);
        }
    }
}

impl Drop for FileLink {
    /// Ends the file (footer) and waits for the writer: as long as the disk takes.
    fn drop(&mut self) {
        self.tx = None;
        if let Some(w) = self.writer.take() {
            let _ = w.join();
        }
    }
}

impl LogSink for FileLink {
    fn send(&self, msg: LogMsg) {
        if let Some(tx) = &self.tx {
            // Blocks while the writer is behind (back-pressure); the writer never stops
            // taking jobs, even after an error.
            // Encoded here, on the caller's thread (Rerun's recording-stream thread), so
            // that the writer only writes and the footer thread indexes: when a burst of
            // chunks arrives (every stream's last batch at its end) the three overlap.
            // A cache only: after a panic elsewhere its map is still whole.
            let mut layouts = self
                .layouts
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            let job = match encode(msg, &mut layouts) {
                Ok(e) => Job::Msg(Box::new(e)),
                Err(e) => Job::Unencodable(e.to_string()),
            };
            let _ = tx.send(job);
        }
    }

    fn flush_blocking(&self, _timeout: Duration) -> Result<(), SinkFlushError> {
        let Some(tx) = &self.tx else {
            return Ok(());
        };
        let (done, result) = bounded(1);
        if tx.send(Job::Flush(done)).is_err() {
            return Err(SinkFlushError::failed("the .rrd writer stopped"));
        }
        match result.recv() {
            Ok(Ok(())) => Ok(()),
            Ok(Err(e)) => Err(SinkFlushError::failed(e)),
            Err(_) => Err(SinkFlushError::failed("the .rrd writer stopped")),
        }
    }

    fn default_batcher_config(&self) -> ChunkBatcherConfig {
        ChunkBatcherConfig::DEFAULT
    }

    fn defers_finalization_to_shutdown(&self) -> bool {
        true
    }
}

#[cfg(test)]
pub(super) mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use rerun::external::re_build_info::CrateVersion;

    use super::*;

    /// A recording's messages as the SDK sends them: store info, temporal and static chunks
    /// (one with several components), several chunks per entity, times that go back within
    /// a chunk, a component present in every other row only (sparse), one that is empty in
    /// its first chunks and not later (the schema's `is_semantically_empty`), and an entity
    /// on a timeline of its own, entities sharing their fields, a `Clear`.
    pub(crate) fn messages() -> Vec<LogMsg> {
        let (rec, storage) = rerun::RecordingStreamBuilder::new("wheelvib-footer-test")
            .memory()
            .unwrap();
        rec.log_static("notes", &rerun::TextDocument::new("static"))
            .unwrap();
        rec.log_static(
            "frame",
            &rerun::Points2D::new([(0.0, 0.0)])
                .with_radii([1.0])
                .with_colors([0xFF0000FF]),
        )
        .unwrap();
        for i in 0..40_i64 {
            rec.set_time_sequence("window", if i % 7 == 3 { i - 2 } else { i });
            rec.set_duration_secs("t", i as f64 * 0.01);
            rec.log("a/seat", &rerun::Scalars::single(i as f64))
                .unwrap();
            rec.log(format!("b/{}", i % 3), &rerun::Scalars::single(-1.0))
                .unwrap();
            let p = (i as f32, 0.5);
            if i % 2 == 0 {
                rec.log("p", &rerun::Points2D::new([p]).with_colors([0x00FF00FF]))
            } else {
                rec.log("p", &rerun::Points2D::update_fields().with_positions([p]))
            }
            .unwrap();
            let e = if i < 15 { Vec::new() } else { vec![1.0] };
            rec.log("e", &rerun::Scalars::new(e)).unwrap();
            if i % 5 == 0 {
                rec.reset_time();
                rec.set_time_sequence("other", i);
                rec.log("c", &rerun::Scalars::single(2.0)).unwrap();
                rec.reset_time();
                rec.set_time_sequence("window", i);
                rec.set_duration_secs("t", i as f64 * 0.01);
            }
            if i == 25 {
                // A tombstone (the schema marks `Clear`'s components).
                rec.log("b/1", &rerun::Clear::flat()).unwrap();
            }
            if i % 10 == 0 {
                // Several chunks per entity.
                rec.flush_blocking().unwrap();
            }
        }
        // Chunks made whole (the batcher splits logged rows by their components): colours
        // in every other row only, the first row without, its times sorted, then reversed.
        for (k, times) in [(0..8).collect::<Vec<i64>>(), (0..8).rev().collect()]
            .into_iter()
            .enumerate()
        {
            let mut chunk = rerun::log::Chunk::builder(format!("sparse/{k}"));
            for (row, t) in times.into_iter().enumerate() {
                let when = [(rerun::Timeline::new_sequence("window"), 100 + t)];
                let p = [(t as f32, 1.0)];
                chunk = if row % 2 == 1 {
                    let full = rerun::Points2D::new(p).with_colors([0x0000FFFF]);
                    chunk.with_archetype(rerun::log::RowId::new(), when, &full)
                } else {
                    let part = rerun::Points2D::update_fields().with_positions(p);
                    chunk.with_archetype(rerun::log::RowId::new(), when, &part)
                };
            }
            rec.send_chunk(chunk.build().unwrap());
        }
        rec.flush_blocking().unwrap();
        storage.take()
    }

    /// A manifest's columns by name (their order is not fixed).
    fn sorted_columns(
        b: &rerun::external::arrow::array::RecordBatch,
    ) -> Vec<(String, rerun::external::arrow::array::ArrayRef)> {
        let mut cols: Vec<_> = b
            .schema()
            .fields()
            .iter()
            .zip(b.columns())
            .map(|(f, c)| (f.name().clone(), c.clone()))
            .collect();
        cols.sort_by(|x, y| x.0.cmp(&y.0));
        cols
    }

    #[test]
    fn the_footer_equals_the_one_rerun_builds_itself() {
        let msgs = messages();
        let messages_copy = msgs.clone();
        let chunks = msgs
            .iter()
            .filter(|m| matches!(m, LogMsg::ArrowMsg(..)))
            .count();
        assert!(chunks >= 8, "{chunks} chunks");
        let options = OPTIONS;
        // Rerun's encoder, with its own footer.
        let mut theirs = Encoder::new_eager(CrateVersion::LOCAL, options, Vec::new()).unwrap();
        for m in &msgs {
            theirs.append(m).unwrap();
        }
        theirs.finish().unwrap();
        let theirs = theirs.into_inner().unwrap();
        // The writer's way: the footer built alongside, the end written here.
        let counted = Counted {
            inner: Vec::new(),
            written: 0,
        };
        let mut ours = Encoder::new_eager(CrateVersion::LOCAL, options, counted).unwrap();
        ours.do_not_emit_footer();
        let mut footer = FooterBuilder::default();
        let mut layouts = Layouts::default();
        for m in msgs {
            let w = write_one(&mut ours, encode(m, &mut layouts).unwrap()).unwrap();
            footer.append(w).unwrap();
        }
        let (_, footer) = footer.finish().unwrap();
        let ours = finish_file(ours, &footer).unwrap();
        // Rerun's own footer is not the same bytes from run to run (its schema's field
        // order), so the manifests are compared decoded, and the messages byte for byte.
        let manifest = |rrd: &[u8]| {
            let mut m = re_log_encoding::RawRrdManifest::from_rrd_bytes(rrd).unwrap();
            assert_eq!(m.len(), 1, "one recording, one manifest");
            m.remove(0)
        };
        let (mine, rerun) = (manifest(&ours), manifest(&theirs));
        assert_eq!(mine.store_id, rerun.store_id);
        assert_eq!(mine.sorbet_schema_sha256, rerun.sorbet_schema_sha256);
        assert_eq!(mine.data.num_rows(), chunks);
        assert_eq!(sorted_columns(&mine.data), sorted_columns(&rerun.data));
        // The messages alone: the same writing, stopped before the footer.
        let mut head = Encoder::new_eager(CrateVersion::LOCAL, options, Vec::new()).unwrap();
        head.do_not_emit_footer();
        let mut layouts = Layouts::default();
        for m in messages_copy {
            write_one(&mut head, encode(m, &mut layouts).unwrap()).unwrap();
        }
        let footer_at = head.into_inner().unwrap().len();
        assert!(footer_at > 1000 && footer_at < ours.len());
        assert_eq!(ours.len(), theirs.len());
        assert!(
            ours[..footer_at] == theirs[..footer_at],
            "the messages differ"
        );
    }

    #[test]
    fn the_footer_is_encoded_as_rerun_encodes_it() {
        let mut enc = Encoder::new_eager(CrateVersion::LOCAL, OPTIONS, Vec::new()).unwrap();
        enc.do_not_emit_footer();
        let mut builder = FooterBuilder::default();
        let mut layouts = Layouts::default();
        for m in messages() {
            builder
                .append(write_one(&mut enc, encode(m, &mut layouts).unwrap()).unwrap())
                .unwrap();
        }
        let (footer, ours) = builder.finish().unwrap();
        // The check the footer's encoding leaves out holds for what the builder made.
        for m in footer.manifests.values() {
            m.sanity_check_cheap().unwrap();
            m.sanity_check_heavy().unwrap();
        }
        let mut rerun = Vec::new();
        footer
            .to_transport(())
            .unwrap()
            .to_rrd_bytes(&mut rerun)
            .unwrap();
        assert!(ours.len() > 1000, "{} bytes", ours.len());
        assert!(ours == rerun, "the footer's bytes differ from Rerun's");
    }

    #[test]
    fn a_written_file_has_its_footer_and_every_chunk() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.rrd");
        let msgs = messages();
        let chunks = msgs
            .iter()
            .filter(|m| matches!(m, LogMsg::ArrowMsg(..)))
            .count();
        let (link, state) = FileLink::create(&path).unwrap();
        for m in msgs {
            link.send(m);
        }
        link.flush_blocking(Duration::from_secs(60)).unwrap();
        drop(link);
        assert_eq!(state.failure(), None);
        let bytes = std::fs::read(&path).unwrap();
        let manifests = re_log_encoding::RawRrdManifest::from_rrd_bytes(&bytes).unwrap();
        assert_eq!(manifests.len(), 1, "one recording, one manifest");
        manifests[0].sanity_check_heavy().unwrap();
        assert_eq!(
            manifests[0].data.num_rows(),
            chunks,
            "a manifest row per chunk"
        );
        let decoded = re_log_encoding::DecoderApp::decode_eager(std::io::BufReader::new(
            std::fs::File::open(&path).unwrap(),
        ))
        .unwrap()
        .filter(|m| matches!(m, Ok(LogMsg::ArrowMsg(..))))
        .count();
        assert_eq!(decoded, chunks);
    }
}
