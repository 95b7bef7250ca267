//! A recording read (so validated) and encoded once, into an unnamed temporary file: a road
//! recording ([`Spool::build`]) or the resampled grid of an acceleration recording
//! ([`Spool::build_accel`]).
//!
//! `wheelvib replay` must refuse a bad file before it publishes anything, so the whole file
//! is read before the first put. Reading it twice (validate, then read again to publish)
//! parses every number twice, and parsing is what replay spends its time on. Instead the
//! validating pass encodes each chunk into its wire payload and appends it to a spool
//! file; publishing then only copies payloads from the spool (from the page cache, for
//! any file that fits in memory) to Zenoh.
//!
//! The spool is an unnamed temporary file ([`tempfile::tempfile`]: it has no name in the
//! file system, so it disappears when the process ends however it ends). Memory stays
//! bounded: one chunk and the write buffer. Records are
//! `[payload bytes: u64 LE][rows: u64 LE][first t_s: f64 LE][payload]`.

use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek, SeekFrom, Write};

use wheelvib_wire::{AccelChannel, ExcitationChunk, Gps, Road, encode_excitation};

use crate::{AccelReader, AccelSummary, IngestError, RecordingReader, RecordingSummary};

/// Bytes of a record header.
const HEADER: usize = 24;

/// A validated recording, encoded in chunks, ready to publish; `S` is its summary
/// ([`RecordingSummary`] for a road recording).
#[derive(Debug)]
pub struct Spool<S = RecordingSummary> {
    file: File,
    summary: S,
    chunks: u64,
    bytes: u64,
    end_marker: Vec<u8>,
}

/// One spooled chunk.
#[derive(Debug, Clone, PartialEq)]
pub struct SpooledChunk {
    /// Time of the chunk's first row, s.
    pub t0_s: f64,
    /// Rows in the chunk.
    pub rows: u64,
    /// The chunk's wire payload (Arrow IPC, as [`encode_excitation`] makes it).
    pub payload: Vec<u8>,
}

fn spool_error(source: std::io::Error) -> IngestError {
    IngestError::Spool { source }
}

/// Collects rows into chunks of exactly `rows` rows (the last one shorter).
struct Rechunk {
    rows: usize,
    t: Vec<f64>,
    road: Option<Road>,
    gps: Option<Gps>,
}

impl Rechunk {
    fn new(rows: usize) -> Self {
        Self {
            rows,
            t: Vec::with_capacity(rows),
            road: None,
            gps: None,
        }
    }

    /// Appends `chunk`'s rows, handing every full chunk to `emit`.
    fn push(
        &mut self,
        chunk: &ExcitationChunk,
        emit: &mut impl FnMut(ExcitationChunk) -> Result<(), IngestError>,
    ) -> Result<(), IngestError> {
        let mut i = 0;
        while i < chunk.t_s.len() {
            let take = (self.rows - self.t.len()).min(chunk.t_s.len() - i);
            self.t.extend_from_slice(&chunk.t_s[i..i + take]);
            let road = self.road.get_or_insert_with(|| chunk.road.empty_like());
            // One reader gives one layout, so this always matches.
            road.extend_from(&chunk.road, i..i + take);
            if let Some(g) = &chunk.gps {
                self.gps
                    .get_or_insert_with(|| g.empty_like())
                    .extend_from(g, i..i + take);
            }
            i += take;
            if self.t.len() == self.rows {
                emit(self.take())?;
            }
        }
        Ok(())
    }

    /// The rows collected so far as one chunk (emptying the collector).
    fn take(&mut self) -> ExcitationChunk {
        let t_s = std::mem::replace(&mut self.t, Vec::with_capacity(self.rows));
        let road = match &mut self.road {
            Some(road) => {
                let empty = road.empty_like();
                std::mem::replace(road, empty)
            }
            None => Road::FrontRear {
                front_m: Vec::new(),
                rear_m: Vec::new(),
            },
        };
        let gps = self.gps.as_mut().map(|g| {
            let empty = g.empty_like();
            std::mem::replace(g, empty)
        });
        ExcitationChunk { t_s, road, gps }
    }
}

/// Encodes `chunks`, re-cut into chunks of `chunk_rows` rows, into a new spool file;
/// returns it (rewound) with the chunk count and payload bytes. `progress` gets the rows read
/// so far after each input chunk.
fn write_spool(
    chunks: impl Iterator<Item = Result<ExcitationChunk, IngestError>>,
    chunk_rows: usize,
    mut progress: impl FnMut(u64),
) -> Result<(File, u64, u64), IngestError> {
    let file = tempfile::tempfile().map_err(spool_error)?;
    let mut out = BufWriter::with_capacity(1 << 20, file);
    let mut count = 0u64;
    let mut bytes = 0u64;
    let mut rows = 0u64;
    let mut emit = |c: ExcitationChunk| -> Result<(), IngestError> {
        let payload = encode_excitation(&c)?;
        let mut head = [0u8; HEADER];
        head[..8].copy_from_slice(&(payload.len() as u64).to_le_bytes());
        head[8..16].copy_from_slice(&(c.len() as u64).to_le_bytes());
        head[16..].copy_from_slice(&c.t_s.first().copied().unwrap_or(f64::NAN).to_le_bytes());
        out.write_all(&head).map_err(spool_error)?;
        out.write_all(&payload).map_err(spool_error)?;
        count += 1;
        bytes += payload.len() as u64;
        Ok(())
    };
    let mut collect = Rechunk::new(chunk_rows.max(2));
    for chunk in chunks {
        let chunk = chunk?;
        rows += chunk.len() as u64;
        collect.push(&chunk, &mut emit)?;
        progress(rows);
    }
    if !collect.t.is_empty() {
        emit(collect.take())?;
    }
    let mut file = out.into_inner().map_err(|e| spool_error(e.into_error()))?;
    file.flush().map_err(spool_error)?;
    file.seek(SeekFrom::Start(0)).map_err(spool_error)?;
    Ok((file, count, bytes))
}

impl Spool {
    /// Reads the whole recording (every row validated as [`crate::validate`] does),
    /// encoding it in chunks of `chunk_rows` rows (at least 2; the last chunk may be
    /// shorter). `progress` gets the rows read so far after each chunk. A bad file gives
    /// its reader error; a failing spool file [`IngestError::Spool`].
    pub fn build(
        mut reader: RecordingReader,
        chunk_rows: usize,
        progress: impl FnMut(u64),
    ) -> Result<Self, IngestError> {
        let layout = reader.meta().layout;
        let (file, chunks, bytes) = write_spool(reader.by_ref(), chunk_rows, progress)?;
        let end_marker = encode_excitation(&ExcitationChunk {
            gps: None,
            t_s: Vec::new(),
            road: layout.road(Vec::new(), Vec::new()),
        })?;
        Ok(Self {
            file,
            summary: reader.summary(),
            chunks,
            bytes,
            end_marker,
        })
    }
}

impl Spool<AccelSummary> {
    /// Reads a whole acceleration recording through its reader (every row validated, the
    /// grid resampled as [`crate::validate_accel`] does), encoding the grid in chunks of
    /// `chunk_rows` rows. The summary is the reader's at the end of the file.
    pub fn build_accel(
        mut reader: AccelReader,
        chunk_rows: usize,
        progress: impl FnMut(u64),
    ) -> Result<Self, IngestError> {
        let empty = Road::Acceleration {
            channels: reader
                .channels()
                .iter()
                .map(|c| AccelChannel {
                    mass: c.mass.clone(),
                    acc_m_s2: Vec::new(),
                })
                .collect(),
        };
        let (file, chunks, bytes) = write_spool(reader.by_ref(), chunk_rows, progress)?;
        let end_marker = encode_excitation(&ExcitationChunk {
            gps: None,
            t_s: Vec::new(),
            road: empty,
        })?;
        Ok(Self {
            file,
            summary: reader.summary(),
            chunks,
            bytes,
            end_marker,
        })
    }
}

/// What a spool needs to know of the summary of the recording it holds.
pub trait SpoolSummary {
    /// Sampling interval of the spooled rows (s).
    fn dt_s(&self) -> f64;
}

impl SpoolSummary for RecordingSummary {
    fn dt_s(&self) -> f64 {
        self.dt_s
    }
}

impl SpoolSummary for AccelSummary {
    fn dt_s(&self) -> f64 {
        self.dt_s
    }
}

impl<S> Spool<S> {
    /// The recording's summary (for a road: rows, time base, layout, ignored columns).
    pub fn summary(&self) -> &S {
        &self.summary
    }

    /// Chunks spooled.
    pub fn chunks(&self) -> u64 {
        self.chunks
    }

    /// Payload bytes spooled (without record headers).
    pub fn payload_bytes(&self) -> u64 {
        self.bytes
    }

    /// The end-of-stream payload of this recording's layout (zero rows).
    pub fn end_marker(&self) -> &[u8] {
        &self.end_marker
    }

    /// The spooled chunks in order, read back from the spool file.
    pub fn into_chunks(self) -> SpoolChunks {
        SpoolChunks {
            reader: BufReader::with_capacity(1 << 20, self.file),
            left: self.chunks,
        }
    }
}

/// A recording made ready to replay: read, validated and spooled, or, when no spool could
/// be made (e.g. the temporary folder is full), validated and opened again for a second
/// read. Either way the whole file has passed before anything is published.
#[derive(Debug)]
pub enum Prepared {
    /// Validated and encoded once.
    Spool(Spool),
    /// Validated; `reader` reads the file again to publish it.
    Reread {
        /// The recording's summary.
        summary: RecordingSummary,
        /// A fresh reader of the file.
        reader: Box<RecordingReader>,
        /// Why no spool could be made.
        spool_error: IngestError,
    },
}

impl Prepared {
    /// Reads `reader`'s whole recording into a [`Spool`] of `chunk_rows`-row chunks
    /// ([`Spool::build`]; `progress` as there); falls back to [`Prepared::Reread`] only when
    /// the spool file fails, never when the recording is bad (its error is returned).
    pub fn prepare(
        reader: RecordingReader,
        chunk_rows: usize,
        progress: impl FnMut(u64),
    ) -> Result<Self, IngestError> {
        let path = reader.meta().path;
        match Spool::build(reader, chunk_rows, progress) {
            Ok(spool) => Ok(Prepared::Spool(spool)),
            Err(spool_error @ IngestError::Spool { .. }) => {
                let summary = crate::validate(&path)?;
                let reader = crate::open_with(
                    &path,
                    crate::ReadOptions {
                        chunk_rows,
                        allow_gaps: false,
                    },
                )?;
                Ok(Prepared::Reread {
                    summary,
                    reader: Box::new(reader),
                    spool_error,
                })
            }
            Err(e) => Err(e),
        }
    }

    /// The recording's summary (rows, time base, layout, ignored columns).
    pub fn summary(&self) -> &RecordingSummary {
        match self {
            Prepared::Spool(s) => s.summary(),
            Prepared::Reread { summary, .. } => summary,
        }
    }

    /// Why no spool could be made, when the file is read a second time instead.
    pub fn spool_error(&self) -> Option<&IngestError> {
        match self {
            Prepared::Spool(_) => None,
            Prepared::Reread { spool_error, .. } => Some(spool_error),
        }
    }
}

/// Iterator over a spool's chunks ([`Spool::into_chunks`]).
#[derive(Debug)]
pub struct SpoolChunks {
    reader: BufReader<File>,
    left: u64,
}

impl Iterator for SpoolChunks {
    type Item = Result<SpooledChunk, IngestError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.left == 0 {
            return None;
        }
        self.left -= 1;
        let mut read = || -> std::io::Result<SpooledChunk> {
            let mut head = [0u8; HEADER];
            self.reader.read_exact(&mut head)?;
            let word = |i: usize| {
                let mut w = [0u8; 8];
                w.copy_from_slice(&head[i..i + 8]);
                w
            };
            let len = usize::try_from(u64::from_le_bytes(word(0)))
                .map_err(|_| std::io::Error::other("spool record too large"))?;
            let mut payload = vec![0u8; len];
            self.reader.read_exact(&mut payload)?;
            Ok(SpooledChunk {
                t0_s: f64::from_le_bytes(word(16)),
                rows: u64::from_le_bytes(word(8)),
                payload,
            })
        };
        Some(read().map_err(spool_error))
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let n = usize::try_from(self.left).unwrap_or(usize::MAX);
        (n, Some(n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ReadOptions, open_with};
    use wheelvib_wire::decode_excitation;

    fn write(dir: &std::path::Path, name: &str, text: &str) -> std::path::PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    /// Every row comes back, in order, in chunks of exactly the asked size (the last one
    /// shorter), for both layouts, whatever the reader's own chunk size.
    #[test]
    fn spool_round_trip_rechunks() {
        let dir = tempfile::tempdir().unwrap();
        let mut fr = String::from("t_s,front_m,rear_m\n");
        let mut rs = String::from("t_s,road_m,speed_m_s,extra\n");
        for i in 0..1003 {
            let t = i as f64 * 0.001;
            fr.push_str(&format!("{t},{},{}\n", 0.1 * t, -0.2 * t));
            rs.push_str(&format!("{t},{},1.5,x\n", 0.3 * t));
        }
        for (name, text) in [("fr.csv", fr), ("rs.csv", rs)] {
            let path = write(dir.path(), name, &text);
            for read_rows in [7usize, 100, 8192] {
                let reader = open_with(
                    &path,
                    ReadOptions {
                        chunk_rows: read_rows,
                        allow_gaps: false,
                    },
                )
                .unwrap();
                let mut seen = 0;
                let spool = Spool::build(reader, 100, |n| seen = n).unwrap();
                assert_eq!(seen, 1003);
                assert_eq!(spool.summary().rows, 1003);
                assert_eq!(spool.chunks(), 11);
                let eos = decode_excitation(spool.end_marker()).unwrap();
                assert!(eos.is_empty());
                let mut rows = 0usize;
                for (k, c) in spool.into_chunks().enumerate() {
                    let c = c.unwrap();
                    let chunk = decode_excitation(&c.payload).unwrap();
                    assert_eq!(chunk.len() as u64, c.rows);
                    assert_eq!(chunk.len(), if k < 10 { 100 } else { 3 });
                    assert_eq!(c.t0_s, chunk.t_s[0]);
                    for (j, t) in chunk.t_s.iter().enumerate() {
                        assert_eq!(*t, ((rows + j) as f64 * 0.001), "{name}");
                    }
                    match (&chunk.road, &eos.road) {
                        (Road::FrontRear { front_m, rear_m }, Road::FrontRear { .. }) => {
                            assert_eq!(front_m[1], 0.1 * chunk.t_s[1]);
                            assert_eq!(rear_m[1], -0.2 * chunk.t_s[1]);
                        }
                        (
                            Road::RoadSpeed {
                                road_m,
                                speed_m_s: Some(v),
                            },
                            Road::RoadSpeed {
                                speed_m_s: Some(_), ..
                            },
                        ) => {
                            assert_eq!(road_m[1], 0.3 * chunk.t_s[1]);
                            assert!(v.iter().all(|s| *s == 1.5));
                        }
                        other => panic!("{name}: layout {other:?}"),
                    }
                    rows += chunk.len();
                }
                assert_eq!(rows, 1003);
            }
        }
    }

    /// A bad row anywhere refuses the whole file with the reader's error.
    #[test]
    fn bad_row_refuses_the_spool() {
        let dir = tempfile::tempdir().unwrap();
        let mut text = String::from("t_s,front_m,rear_m\n");
        for i in 0..500 {
            let v = if i == 377 {
                "nan".to_string()
            } else {
                "0.0".into()
            };
            text.push_str(&format!("{},{v},0.0\n", i as f64 * 0.01));
        }
        let path = write(dir.path(), "bad.csv", &text);
        // Small reader chunks, so the bad row is met while spooling, not at open.
        let opts = ReadOptions {
            chunk_rows: 50,
            allow_gaps: false,
        };
        let reader = open_with(&path, opts).unwrap();
        let err = Spool::build(reader, 50, |_| {}).unwrap_err();
        assert!(
            matches!(err, IngestError::NonFinite { row: 378, .. }),
            "{err}"
        );
    }
}
