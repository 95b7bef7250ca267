//! Complete-or-absent files: every wheelvib writer (Parquet parts, `.rrd` recordings, PNG
//! plots, synthetic recordings) writes a hidden temporary in the target's folder, then
//! makes it durable and visible in one sequence — fsync the file, rename it onto the target,
//! fsync the folder (on Unix, so the rename itself survives a power cut). A reader never sees
//! a half-written file under the final name; a process killed mid-write leaves only the
//! hidden temporary.
//!
//! Temporary names follow one convention, `.<name>.inprogress` (optionally with a suffix,
//! e.g. `.plot.png.inprogress.png` for encoders that pick the format from the extension):
//! hidden from `*.parquet` globs and directory scans, and the same on every run, so a
//! leftover of a run that died is replaced by the next run writing that target (and
//! writers that clean up stale leftovers can find them by name).
//!
//! Two levels:
//! - [`write_atomic`]: create the temporary ([`create_temp`]), let the caller fill it,
//!   [`persist`] it. For writers that produce the whole file in one call.
//! - [`commit`]: the fsync + rename + folder fsync for a temporary the caller created and
//!   wrote itself over a longer time (the Parquet sink's streaming parts, closed on
//!   background threads; the `.rrd` written by the recording's writer thread).
//!
//! This crate depends on `tempfile` only, so any crate may use it.

use std::fmt;
use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};

pub use tempfile::NamedTempFile;

/// The marker in every temporary name.
pub const INPROGRESS: &str = ".inprogress";

/// A failed step of making a temporary durable, with the path it concerns.
#[derive(Debug)]
pub struct CommitError {
    /// What failed: `"create"` ([`write_atomic`] only), `"fsync"`, `"rename"` or `"fsync folder"`.
    pub op: &'static str,
    /// The temporary (fsync, rename) or the folder (folder fsync).
    pub path: PathBuf,
    /// The cause.
    pub source: io::Error,
}

impl fmt::Display for CommitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} {}: {}", self.op, self.path.display(), self.source)
    }
}

impl std::error::Error for CommitError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.source)
    }
}

/// The folder `path` is in (`.` for a bare file name).
pub fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// The hidden temporary for `dest`: `.<name>.inprogress<suffix>` in `dest`'s folder.
pub fn temp_path(dest: &Path, suffix: &str) -> PathBuf {
    let name = dest
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    folder_of(dest).join(format!(".{name}{INPROGRESS}{suffix}"))
}

/// Creates the hidden temporary for `dest` ([`temp_path`]), replacing a leftover of a run
/// that died. It is removed when dropped unless [`persist`]ed. Permissions are those of
/// `File::create` (0o666 less the umask on Unix), not `tempfile`'s private 0o600.
pub fn create_temp(dest: &Path, suffix: &str) -> io::Result<NamedTempFile> {
    let tmp = temp_path(dest, suffix);
    match std::fs::remove_file(&tmp) {
        Err(e) if e.kind() != io::ErrorKind::NotFound => return Err(e),
        _ => {}
    }
    let name = tmp.file_name().unwrap_or_default();
    let mut b = tempfile::Builder::new();
    b.prefix(name).suffix("").rand_bytes(0);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(std::fs::Permissions::from_mode(0o666));
    }
    b.tempfile_in(folder_of(dest))
}

/// Fsyncs `dir` (Unix; elsewhere a folder cannot be opened as a file and this does nothing).
pub fn sync_dir(dir: &Path) -> io::Result<()> {
    #[cfg(unix)]
    {
        File::open(dir)?.sync_all()
    }
    #[cfg(not(unix))]
    {
        let _ = dir;
        Ok(())
    }
}

/// Makes a temporary the caller wrote durable and visible: fsync `file` (the open temporary
/// `tmp`), rename `tmp` to `dest`, fsync `dest`'s folder. If the fsync or the rename fails,
/// `tmp` is removed (complete or absent); a failed folder fsync leaves `dest` in place.
pub fn commit(file: File, tmp: &Path, dest: &Path) -> Result<(), CommitError> {
    let fail = |op, source| {
        let _ = std::fs::remove_file(tmp);
        CommitError {
            op,
            path: tmp.to_path_buf(),
            source,
        }
    };
    file.sync_all().map_err(|e| fail("fsync", e))?;
    drop(file);
    std::fs::rename(tmp, dest).map_err(|e| fail("rename", e))?;
    folder_synced(dest)
}

/// Fsyncs the folder of `dest`, as the last step of a commit.
fn folder_synced(dest: &Path) -> Result<(), CommitError> {
    let dir = folder_of(dest);
    sync_dir(&dir).map_err(|source| CommitError {
        op: "fsync folder",
        path: dir,
        source,
    })
}

/// [`commit`] for a [`NamedTempFile`]: fsync, rename onto `dest` (`persist`), fsync the
/// folder. A temporary that fails the fsync or the rename is removed.
pub fn persist(tmp: NamedTempFile, dest: &Path) -> Result<(), CommitError> {
    let err = |op, path: &Path, source| CommitError {
        op,
        path: path.to_path_buf(),
        source,
    };
    // Dropping `tmp` (or the error that carries it back) removes the temporary.
    tmp.as_file()
        .sync_all()
        .map_err(|e| err("fsync", tmp.path(), e))?;
    let path = tmp.path().to_path_buf();
    tmp.persist(dest)
        .map_err(|e| err("rename", &path, e.error))?;
    folder_synced(dest)
}

/// Writes `dest` complete or not at all: `write` fills the hidden temporary
/// ([`create_temp`], with `suffix`), which is then [`persist`]ed. On any error the temporary
/// is removed and `dest` is untouched. `write` gets the open temporary (its `path()` for
/// writers that open the file by name themselves, e.g. an image encoder).
pub fn write_atomic<T, E>(
    dest: &Path,
    suffix: &str,
    write: impl FnOnce(&mut NamedTempFile) -> Result<T, E>,
) -> Result<T, WriteError<E>> {
    let mut tmp = create_temp(dest, suffix).map_err(|source| {
        WriteError::Commit(CommitError {
            op: "create",
            path: temp_path(dest, suffix),
            source,
        })
    })?;
    let value = write(&mut tmp).map_err(WriteError::Write)?;
    persist(tmp, dest).map_err(WriteError::Commit)?;
    Ok(value)
}

/// Why [`write_atomic`] failed.
#[derive(Debug)]
pub enum WriteError<E> {
    /// The caller's `write` failed.
    Write(E),
    /// Creating the temporary (`op` `"create"`) or making it durable failed.
    Commit(CommitError),
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use std::io::Write;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn temp_names_are_hidden_beside_the_target() {
        assert_eq!(
            temp_path(Path::new("out/x.rrd"), ""),
            Path::new("out/.x.rrd.inprogress")
        );
        assert_eq!(
            temp_path(Path::new("p.png"), ".png"),
            Path::new("./.p.png.inprogress.png")
        );
    }

    #[test]
    fn write_atomic_leaves_only_the_target() {
        let d = tempfile::tempdir().unwrap();
        let dest = d.path().join("a.csv");
        // A leftover of a run that died is replaced.
        std::fs::write(temp_path(&dest, ""), "stale").unwrap();
        write_atomic(&dest, "", |f| f.write_all(b"t_s\n0\n")).unwrap();
        assert_eq!(std::fs::read(&dest).unwrap(), b"t_s\n0\n");
        assert_eq!(names(d.path()), ["a.csv"]);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&dest).unwrap().permissions().mode();
            // Same as a file made by File::create in that folder.
            let probe = d.path().join("probe");
            File::create(&probe).unwrap();
            let probe_mode = std::fs::metadata(&probe).unwrap().permissions().mode();
            assert_eq!(mode & 0o777, probe_mode & 0o777);
        }
    }

    #[test]
    fn a_failed_write_leaves_nothing_and_keeps_the_old_file() {
        let d = tempfile::tempdir().unwrap();
        let dest = d.path().join("a.csv");
        std::fs::write(&dest, "old").unwrap();
        let r = write_atomic(&dest, "", |f| {
            f.write_all(b"half")?;
            Err::<(), _>(io::Error::other("disk full"))
        });
        assert!(matches!(r, Err(WriteError::Write(e)) if e.to_string() == "disk full"));
        assert_eq!(std::fs::read(&dest).unwrap(), b"old");
        assert_eq!(names(d.path()), ["a.csv"]);
    }

    #[test]
    fn commit_renames_and_a_failed_rename_removes_the_temporary() {
        let d = tempfile::tempdir().unwrap();
        let dest = d.path().join("part-00000.parquet");
        let tmp = temp_path(&dest, "");
        let mut f = File::create(&tmp).unwrap();
        f.write_all(b"PAR1").unwrap();
        commit(f, &tmp, &dest).unwrap();
        assert_eq!(names(d.path()), ["part-00000.parquet"]);

        // Renaming into a folder that does not exist fails at "rename".
        let f = File::create(&tmp).unwrap();
        let e = commit(f, &tmp, &d.path().join("missing/x")).unwrap_err();
        assert_eq!(e.op, "rename");
        assert_eq!(e.path, tmp);
        assert_eq!(names(d.path()), ["part-00000.parquet"]);
    }
}
