//! How an output file (a Parquet part, a `.rrd`) reaches the disk as it grows
//! ([`WritebackFile`]): direct I/O where the file system takes it, else buffered writes
//! streamed out as they go. Either way little is left for the fsync before the rename.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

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
/// instead of leaving it all to the fsync at the end of the file, which would stall the
/// run when many streams end together (docs/performance.md).
struct Streaming {
    inner: BufWriter<File>,
    /// Bytes written so far, and where the last two writeback ranges started.
    written: u64,
    range_start: u64,
    prev_start: u64,
}

/// Bytes written between writeback starts.
const WRITEBACK_BYTES: u64 = 8 << 20;

impl Streaming {
    /// Buffered writing of `f`, which already holds `written` bytes.
    fn at(f: File, written: u64) -> Self {
        Self {
            // Smaller than a column page (16 384 rows x 8 B), so pages go straight to the
            // file without a copy through the buffer; the footer and small writes are buffered.
            inner: BufWriter::with_capacity(64 << 10, f),
            written,
            range_start: written,
            prev_start: written,
        }
    }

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
}

enum Mode {
    #[cfg(target_os = "linux")]
    Direct(DirectFile),
    Buffered(Streaming),
    /// Switching from direct to buffered writing failed: the file is lost, and says so.
    Failed,
}

/// An output file (a Parquet part, a `.rrd`), written front to back once. Where the file
/// system takes direct I/O (`O_DIRECT`, Linux), data goes from an aligned buffer straight
/// to the disk, skipping the page cache; elsewhere, or once the file system refuses a
/// direct write, buffered writes streamed out as they go ([`stream_out`]). The bytes are
/// the same either way. Data is only sure to be in the file after
/// [`WritebackFile::finish`] (a direct file keeps its buffer until it is full at its largest
/// size, 1 MiB, and its unaligned tail until the end; `flush` does not write them). A file
/// that never filled its buffer is written buffered by `finish`, for the fsync.
pub(crate) struct WritebackFile {
    mode: Mode,
}

impl WritebackFile {
    /// Creates (or truncates) `path`, as `File::create` does. Direct I/O on the local disk
    /// file systems that serve it well ([`takes_direct_io`]); buffered elsewhere.
    pub(crate) fn create(path: &Path) -> std::io::Result<Self> {
        let f = File::create(path)?;
        #[cfg(target_os = "linux")]
        if takes_direct_io(&f) && set_direct(&f, true).is_ok() {
            return Ok(Self::direct(f));
        }
        Ok(Self::buffered(f))
    }

    /// Buffered writing of a new file (the fallback, and for tests).
    pub(crate) fn buffered(f: File) -> Self {
        Self {
            mode: Mode::Buffered(Streaming::at(f, 0)),
        }
    }

    /// Direct writing of `f`, opened with `O_DIRECT`.
    #[cfg(target_os = "linux")]
    fn direct(f: File) -> Self {
        Self {
            mode: Mode::Direct(DirectFile::new(f)),
        }
    }

    /// Whether writes still go around the page cache.
    #[cfg(test)]
    pub(crate) fn is_direct(&self) -> bool {
        #[cfg(target_os = "linux")]
        if matches!(self.mode, Mode::Direct(_)) {
            return true;
        }
        false
    }

    /// Goes on buffered from where direct writing stopped.
    #[cfg(target_os = "linux")]
    fn fall_back(&mut self) -> std::io::Result<()> {
        let Mode::Direct(d) = std::mem::replace(&mut self.mode, Mode::Failed) else {
            return Ok(());
        };
        self.mode = Mode::Buffered(d.into_streaming()?);
        Ok(())
    }

    /// Writes whatever is still buffered and hands the file back (for the fsync and rename).
    pub(crate) fn finish(self) -> std::io::Result<File> {
        let s = match self.mode {
            #[cfg(target_os = "linux")]
            Mode::Direct(mut d) => {
                // The aligned part direct, the unaligned tail buffered; a file never written
                // direct (one buffer or less) all buffered, for the fsync to write, off this
                // thread, rather than waiting here for a direct write.
                if d.written > 0 {
                    let aligned = d.len - d.len % DIRECT_ALIGN;
                    match d.write_out(aligned) {
                        Ok(()) | Err(DirectError::Unsupported) => {}
                        Err(DirectError::Io(e)) => return Err(e),
                    }
                }
                d.into_streaming()?
            }
            Mode::Buffered(s) => s,
            Mode::Failed => return Err(failed()),
        };
        s.inner
            .into_inner()
            .map_err(|e| std::io::Error::other(e.to_string()))
    }
}

fn failed() -> std::io::Error {
    std::io::Error::other("an earlier write to this file failed")
}

impl Write for WritebackFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        loop {
            match &mut self.mode {
                Mode::Buffered(s) => return s.write(buf),
                #[cfg(target_os = "linux")]
                Mode::Direct(d) => match d.write(buf) {
                    Ok(n) => return Ok(n),
                    Err(DirectError::Io(e)) => return Err(e),
                    Err(DirectError::Unsupported) => self.fall_back()?,
                },
                Mode::Failed => return Err(failed()),
            }
        }
    }

    /// Buffered: flushes the buffer. Direct: nothing (the tail waits for `finish`).
    fn flush(&mut self) -> std::io::Result<()> {
        match &mut self.mode {
            Mode::Buffered(s) => s.inner.flush(),
            #[cfg(target_os = "linux")]
            Mode::Direct(_) => Ok(()),
            Mode::Failed => Err(failed()),
        }
    }
}

/// Alignment of direct-I/O buffers, file offsets and lengths: the page size, a multiple of
/// every common logical block size (512 B, 4 KiB).
const DIRECT_ALIGN: usize = 4096;
/// First and largest size of a direct-I/O file's buffer: a table that writes little keeps a
/// small one and is written at its end; a response table grows to 1 MiB writes.
const DIRECT_FIRST: usize = 64 << 10;
const DIRECT_MAX: usize = 1 << 20;

/// A file opened with `O_DIRECT`: data goes from an aligned buffer to the disk without the
/// page cache (no page allocation, copy or writeback work in the kernel). Full buffers are
/// written as they fill; the unaligned tail at the end, after clearing `O_DIRECT`.
#[cfg(target_os = "linux")]
struct DirectFile {
    file: File,
    /// Backing bytes; the buffer is `store[start..start + cap]`, `start` 4096-aligned.
    store: Vec<u8>,
    start: usize,
    cap: usize,
    len: usize,
    /// Bytes on the file so far (a multiple of [`DIRECT_ALIGN`]).
    written: u64,
}

/// Why a direct write did not happen.
#[cfg(target_os = "linux")]
enum DirectError {
    /// The file system refused direct I/O here (`EINVAL`), or wrote an unaligned part: go on
    /// buffered.
    Unsupported,
    Io(std::io::Error),
}

/// Whether `f` is on a local disk file system where direct I/O pays: ext4, XFS, btrfs.
/// Not on network file systems (NFS, SMB: each direct write would be a synchronous round
/// trip, where buffered writes overlap), FUSE, or tmpfs (the page cache is the storage).
#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
fn takes_direct_io(f: &File) -> bool {
    use std::os::fd::AsRawFd;
    const EXT4: i64 = 0xEF53;
    const XFS: i64 = 0x5846_5342;
    const BTRFS: i64 = 0x9123_683E;
    // SAFETY: `fstatfs` writes into the zeroed struct it is given and reads the
    // descriptor, owned by `f`, which outlives the call.
    let st = unsafe {
        let mut st: libc::statfs = std::mem::zeroed();
        if libc::fstatfs(f.as_raw_fd(), &mut st) != 0 {
            return false;
        }
        st
    };
    // `f_type` is an `i64` on 64-bit glibc, narrower elsewhere.
    #[allow(clippy::useless_conversion)]
    let kind = i64::from(st.f_type);
    matches!(kind, EXT4 | XFS | BTRFS)
}

#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
fn set_direct(f: &File, on: bool) -> std::io::Result<()> {
    use std::os::fd::AsRawFd;
    let fd = f.as_raw_fd();
    // SAFETY: fcntl with F_GETFL/F_SETFL only reads and sets the descriptor's status flags;
    // the descriptor is owned by `f`, which outlives the calls.
    unsafe {
        let flags = libc::fcntl(fd, libc::F_GETFL);
        if flags < 0 {
            return Err(std::io::Error::last_os_error());
        }
        let want = if on {
            flags | libc::O_DIRECT
        } else {
            flags & !libc::O_DIRECT
        };
        if libc::fcntl(fd, libc::F_SETFL, want) < 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

#[cfg(target_os = "linux")]
impl DirectFile {
    fn new(file: File) -> Self {
        let mut d = Self {
            file,
            store: Vec::new(),
            start: 0,
            cap: 0,
            len: 0,
            written: 0,
        };
        d.grow(DIRECT_FIRST);
        d
    }

    fn grow(&mut self, cap: usize) {
        let mut store = vec![0u8; cap + DIRECT_ALIGN];
        let start = store.as_ptr().align_offset(DIRECT_ALIGN);
        store[start..start + self.len]
            .copy_from_slice(&self.store[self.start..self.start + self.len]);
        self.store = store;
        self.start = start;
        self.cap = cap;
    }

    /// Buffered writing from where direct writing stopped, starting with what is still in
    /// the buffer.
    fn into_streaming(self) -> std::io::Result<Streaming> {
        set_direct(&self.file, false)?;
        let Self {
            file,
            store,
            start,
            len,
            written,
            ..
        } = self;
        let mut s = Streaming::at(file, written);
        s.inner.write_all(&store[start..start + len])?;
        s.written += len as u64;
        Ok(s)
    }

    /// Writes the first `n` pending bytes (`n` aligned) and moves the rest to the front.
    fn write_out(&mut self, n: usize) -> Result<(), DirectError> {
        let mut done = 0;
        while done < n {
            let from = self.start + done;
            match self.file.write(&self.store[from..self.start + n]) {
                Ok(0) => return Err(DirectError::Io(std::io::ErrorKind::WriteZero.into())),
                Ok(k) => {
                    done += k;
                    self.written += k as u64;
                    if k % DIRECT_ALIGN != 0 {
                        self.consume(done);
                        return Err(DirectError::Unsupported);
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) if e.raw_os_error() == Some(libc::EINVAL) => {
                    self.consume(done);
                    return Err(DirectError::Unsupported);
                }
                Err(e) => {
                    self.consume(done);
                    return Err(DirectError::Io(e));
                }
            }
        }
        self.consume(done);
        Ok(())
    }

    fn consume(&mut self, n: usize) {
        self.store
            .copy_within(self.start + n..self.start + self.len, self.start);
        self.len -= n;
    }

    fn write(&mut self, buf: &[u8]) -> Result<usize, DirectError> {
        // The buffer grows to its largest size before its first write: a file smaller than
        // that never waits on a direct write (its bytes go out at `finish`, buffered, and
        // the disk takes them at the fsync, off the writing thread).
        if self.len == self.cap {
            if self.cap < DIRECT_MAX {
                self.grow((self.cap * 2).min(DIRECT_MAX));
            } else {
                self.write_out(self.len)?;
            }
        }
        let n = buf.len().min(self.cap - self.len);
        let at = self.start + self.len;
        self.store[at..at + n].copy_from_slice(&buf[..n]);
        self.len += n;
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bytes that differ from position to position (a shifted or dropped block shows).
    fn pattern(n: usize) -> Vec<u8> {
        (0..n)
            .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
            .collect()
    }

    /// Writes `data` in uneven pieces (as polars does: headers, pages, a footer).
    fn write_pieces(f: &mut WritebackFile, data: &[u8]) {
        let sizes = [7usize, 4096, 131_072, 1, 65_536, 300_001, 12];
        let mut at = 0;
        for k in 0.. {
            if at == data.len() {
                break;
            }
            let n = sizes[k % sizes.len()].min(data.len() - at);
            f.write_all(&data[at..at + n]).unwrap();
            at += n;
        }
    }

    const SIZES: [usize; 10] = [
        0,
        1,
        4095,
        4096,
        4097,
        DIRECT_FIRST - 1,
        DIRECT_FIRST + 1,
        3 * DIRECT_FIRST,
        DIRECT_MAX + 12_345,
        3 * DIRECT_MAX + 7,
    ];

    #[test]
    fn every_size_reaches_the_file_whole_direct_or_buffered() {
        let dir = tempfile::tempdir().unwrap();
        for (k, &n) in SIZES.iter().enumerate() {
            let data = pattern(n);
            for buffered in [false, true] {
                let path = dir.path().join(format!("f{k}-{buffered}"));
                let mut f = if buffered {
                    WritebackFile::buffered(File::create(&path).unwrap())
                } else {
                    WritebackFile::create(&path).unwrap()
                };
                write_pieces(&mut f, &data);
                // `flush` mid-way must not break a direct file's alignment.
                f.flush().unwrap();
                f.write_all(b"end").unwrap();
                let file = f.finish().unwrap();
                drop(file);
                let back = std::fs::read(&path).unwrap();
                assert_eq!(back.len(), n + 3, "size {n}, buffered {buffered}");
                assert!(back[..n] == data[..] && &back[n..] == b"end", "size {n}");
            }
        }
    }

    /// A write the file system refuses (`EINVAL`; here an unaligned length, which every
    /// direct-I/O file system refuses): what was refused is written buffered, from the
    /// same offset, and the file goes on buffered, every byte in place.
    #[cfg(target_os = "linux")]
    #[test]
    fn a_refused_direct_write_is_written_again_buffered() {
        let dir = tempfile::tempdir().unwrap();
        let data = pattern(3 * DIRECT_MAX);
        for head in [0, DIRECT_FIRST, 2 * DIRECT_FIRST + DIRECT_MAX / 2] {
            let path = dir.path().join(format!("refused{head}"));
            let mut f = WritebackFile::create(&path).unwrap();
            let Mode::Direct(_) = f.mode else {
                // Nothing to refuse on this file system.
                return;
            };
            // Direct writes that succeed, then a write of unaligned length.
            write_pieces(&mut f, &data[..head]);
            let Mode::Direct(d) = &mut f.mode else {
                unreachable!()
            };
            let mut n = 5_000;
            let mut at = head;
            while n > 0 {
                let k = d.write(&data[at..at + n]).ok().unwrap();
                at += k;
                n -= k;
            }
            if d.len % DIRECT_ALIGN == 0 {
                assert_eq!(d.write(&data[at..=at]).ok(), Some(1));
                at += 1;
            }
            let refused = d.write_out(d.len);
            assert!(
                matches!(refused, Err(DirectError::Unsupported)),
                "head {head}"
            );
            f.fall_back().unwrap();
            write_pieces(&mut f, &data[at..]);
            drop(f.finish().unwrap());
            assert!(std::fs::read(&path).unwrap() == data, "head {head}");
        }
    }

    /// Where the folder is on a local disk that takes `O_DIRECT` (the machines this runs
    /// on), a new part is written around the page cache; on tmpfs it is not.
    #[cfg(target_os = "linux")]
    #[test]
    fn a_part_is_written_direct_where_the_file_system_allows_it() {
        use std::os::unix::fs::OpenOptionsExt;
        let dir = tempfile::tempdir().unwrap();
        let probe = std::fs::OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .custom_flags(libc::O_DIRECT)
            .open(dir.path().join("probe"));
        let f = WritebackFile::create(&dir.path().join("part")).unwrap();
        let local = takes_direct_io(&File::open(dir.path().join("part")).unwrap());
        assert_eq!(
            f.is_direct(),
            probe.is_ok() && local,
            "{probe:?}, local disk {local}"
        );
        // tmpfs (where there is one): buffered, the page cache being its storage.
        let shm = Path::new("/dev/shm");
        if shm.is_dir() {
            let dir = tempfile::tempdir_in(shm).unwrap();
            let f = WritebackFile::create(&dir.path().join("part")).unwrap();
            assert!(!f.is_direct(), "tmpfs");
        }
    }

    /// Up to the largest buffer, nothing is written before `finish` (a small table's file
    /// never waits on the disk while it is written, and `finish` writes it buffered); the
    /// byte after it writes the buffer out whole, and the file still holds every byte.
    #[cfg(target_os = "linux")]
    #[test]
    fn a_file_up_to_the_largest_buffer_is_written_at_its_end() {
        let dir = tempfile::tempdir().unwrap();
        let data = pattern(DIRECT_MAX + 1);
        let path = dir.path().join("small");
        let mut f = WritebackFile::create(&path).unwrap();
        if !f.is_direct() {
            // Buffered writing on this file system.
            return;
        }
        write_pieces(&mut f, &data[..DIRECT_MAX]);
        let Mode::Direct(d) = &f.mode else {
            unreachable!()
        };
        assert_eq!((d.written, d.len, d.cap), (0, DIRECT_MAX, DIRECT_MAX));
        assert_eq!(std::fs::metadata(&path).unwrap().len(), 0);
        write_pieces(&mut f, &data[DIRECT_MAX..]);
        let Mode::Direct(d) = &f.mode else {
            unreachable!()
        };
        assert_eq!((d.written, d.len), (DIRECT_MAX as u64, 1));
        drop(f.finish().unwrap());
        assert!(std::fs::read(&path).unwrap() == data);
    }

    /// A file system that refuses a direct write part-way: the rest goes on buffered, from
    /// the same offset, with what was still in the buffer.
    #[cfg(target_os = "linux")]
    #[test]
    fn falling_back_mid_file_keeps_every_byte() {
        let dir = tempfile::tempdir().unwrap();
        let data = pattern(2 * DIRECT_MAX + 5_000);
        for cut in [0, 1, 4096, DIRECT_FIRST + 3, DIRECT_MAX + 1] {
            let path = dir.path().join(format!("cut{cut}"));
            let mut f = WritebackFile::create(&path).unwrap();
            if !f.is_direct() {
                // Nothing to fall back from on this file system.
                return;
            }
            write_pieces(&mut f, &data[..cut]);
            f.fall_back().unwrap();
            assert!(!f.is_direct());
            write_pieces(&mut f, &data[cut..]);
            drop(f.finish().unwrap());
            assert!(std::fs::read(&path).unwrap() == data, "cut at {cut}");
        }
    }
}
