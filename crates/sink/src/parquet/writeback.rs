//! Streaming writeback of a part as it grows ([`WritebackFile`]).

use std::fs::File;
use std::io::{BufWriter, Write};

/// Streaming-write hygiene for a file written once, front to back (Linux): starts the
/// writeback of the range `[from, to)` just written, then waits for the writeback of the
/// range before it (`[prev, from)`) and drops those pages from the page cache. The file
/// reaches the disk as it grows instead of all at the fsync, the writer is held to the
/// disk's pace (back-pressure, not a growing pile of dirty pages), and the machine's page
/// cache is not flooded with output nobody reads back; recycled pages are also much
/// cheaper to write into than fresh ones. Errors only mean less of this; the fsync before
/// the rename still guarantees the file. Elsewhere a no-op.
#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
fn stream_out(f: &File, prev: u64, from: u64, to: u64) {
    use std::os::fd::AsRawFd;
    let fd = f.as_raw_fd();
    let off = |x: u64| libc::off64_t::try_from(x).unwrap_or(libc::off64_t::MAX);
    // SAFETY: both calls only read their integer arguments; the descriptor is owned by
    // `f`, which outlives them. Failures are ignored on purpose (see above).
    unsafe {
        let _ = libc::sync_file_range(fd, off(from), off(to - from), libc::SYNC_FILE_RANGE_WRITE);
        if from > prev {
            let _ = libc::sync_file_range(
                fd,
                off(prev),
                off(from - prev),
                libc::SYNC_FILE_RANGE_WAIT_BEFORE
                    | libc::SYNC_FILE_RANGE_WRITE
                    | libc::SYNC_FILE_RANGE_WAIT_AFTER,
            );
            let _ = libc::posix_fadvise(fd, off(prev), off(from - prev), libc::POSIX_FADV_DONTNEED);
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn stream_out(_f: &File, _prev: u64, _from: u64, _to: u64) {}

/// A buffered file that streams its data out every [`WRITEBACK_BYTES`] ([`stream_out`])
/// instead of leaving it all to the fsync at the end of the part, which would stall the
/// run when many streams end together (docs/performance.md).
pub(super) struct WritebackFile {
    pub(super) inner: BufWriter<File>,
    /// Bytes written so far, and where the last two writeback ranges started.
    pub(super) written: u64,
    range_start: u64,
    prev_start: u64,
}

/// Bytes written between writeback starts.
const WRITEBACK_BYTES: u64 = 8 << 20;

impl WritebackFile {
    pub(super) fn new(f: File) -> Self {
        Self {
            // Smaller than a column page (16 384 rows x 8 B), so pages go straight to the
            // file without a copy through the buffer; the footer and small writes are buffered.
            inner: BufWriter::with_capacity(64 << 10, f),
            written: 0,
            range_start: 0,
            prev_start: 0,
        }
    }
}

impl Write for WritebackFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.written += n as u64;
        if self.written - self.range_start >= WRITEBACK_BYTES {
            self.inner.flush()?;
            stream_out(
                self.inner.get_ref(),
                self.prev_start,
                self.range_start,
                self.written,
            );
            self.prev_start = self.range_start;
            self.range_start = self.written;
        }
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}
