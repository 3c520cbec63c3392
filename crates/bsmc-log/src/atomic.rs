//! Files that appear whole or not at all: written to a temporary file beside
//! the destination and renamed into place when complete.

use std::fmt;
use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The temporary file an [`AtomicFile`] for `dest` writes: `.NAME.partial`
/// in `dest`'s directory. Deterministic, so that a second writer to the same
/// path finds it and fails, and so that the data of a killed writer is easy
/// to find (`bsmc recover DIR/.NAME.partial DIR/NAME` for an MCAP log).
pub fn partial_path(dest: &Path) -> PathBuf {
    let name = dest
        .file_name()
        .map_or_else(|| "output".into(), |n| n.to_string_lossy().into_owned());
    dest.with_file_name(format!(".{name}.partial"))
}

/// The command that makes the MCAP log a killed or failed writer left in
/// `partial` a complete file at `dest`: `` `bsmc recover PARTIAL DEST` ``.
pub fn recover_hint(partial: &Path, dest: &Path) -> String {
    format!("`bsmc recover {} {}`", partial.display(), dest.display())
}

/// Reads a whole input file of at most `limit` bytes: refused (an
/// `InvalidInput` error saying why) when it is not a regular file (a
/// device such as `/dev/zero`, a FIFO, a directory: reading one may never
/// end or never return) or when it is larger than `limit`, so that a wrong
/// path costs an error, not the machine's memory. The readers of bsmc's
/// inputs (scenarios, reference trajectories, recordings, logs) use it.
pub fn read_bounded(path: &Path, limit: u64) -> io::Result<Vec<u8>> {
    use std::io::Read as _;
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "not a regular file (a device, FIFO or directory): refused as an input",
        ));
    }
    let too_big = |n: u64| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("{n} bytes or more, over this input's limit of {limit} bytes"),
        )
    };
    if meta.len() > limit {
        return Err(too_big(meta.len()));
    }
    let mut bytes = Vec::new();
    // bounded even if the file grows while it is read
    File::open(path)?
        .take(limit.saturating_add(1))
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(too_big(bytes.len() as u64));
    }
    Ok(bytes)
}

/// A file written to [`partial_path`] and renamed onto its destination by
/// [`AtomicFile::commit`]: readers of the destination see the old file or the
/// complete new one, never a part.
///
/// - The temporary is created with `create_new`: while one writer has it, a
///   second writer to the same destination fails (`AlreadyExists`, with a
///   message naming the temporary and what to do if it is stale).
/// - Dropped without `commit` (an error, a panic), it removes its
///   temporary: the destination is left as it was. [`AtomicFile::keep_temporary`]
///   leaves the temporary instead (a log keeps what it wrote before a write failed).
/// - A destination that exists and is not a regular file (a device such as
///   `/dev/full` or `/dev/null`, a FIFO) is written in place: there is
///   nothing to rename over, and every write error still surfaces.
pub struct AtomicFile {
    file: Option<BufWriter<File>>,
    dest: PathBuf,
    /// `None`: written in place.
    temp: Option<PathBuf>,
    /// A failed [`AtomicFile::commit`] leaves the temporary.
    keep_on_error: bool,
    /// [`AtomicFile::commit`] syncs the data to disk before the rename.
    sync: bool,
}

impl fmt::Debug for AtomicFile {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("AtomicFile")
            .field("dest", &self.dest)
            .field("temp", &self.temp)
            .finish_non_exhaustive()
    }
}

impl AtomicFile {
    /// Starts writing `dest` (see the type's docs). The error is one line:
    /// the OS error, or for a temporary in use what it is and how to clear it.
    pub fn create(dest: impl AsRef<Path>) -> io::Result<Self> {
        Self::create_at(dest.as_ref(), &partial_path(dest.as_ref()))
    }

    /// [`AtomicFile::create`] with the temporary at `temp` (which must be in
    /// `dest`'s directory for the rename to be atomic).
    pub fn create_at(dest: &Path, temp: &Path) -> io::Result<Self> {
        let in_place = std::fs::metadata(dest).is_ok_and(|m| !m.is_file() && !m.is_dir());
        if in_place {
            let file = OpenOptions::new().write(true).truncate(true).open(dest)?;
            return Ok(Self {
                file: Some(BufWriter::new(file)),
                dest: dest.to_path_buf(),
                temp: None,
                keep_on_error: false,
                sync: true,
            });
        }
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(temp)
            .map_err(|e| {
                if e.kind() == io::ErrorKind::AlreadyExists {
                    io::Error::new(
                        e.kind(),
                        format!(
                            "{} exists: another process is writing this path, or one was killed \
                             while writing it (an MCAP log: {} keeps its data; otherwise remove it)",
                            temp.display(),
                            recover_hint(temp, dest)
                        ),
                    )
                } else {
                    e
                }
            })?;
        Ok(Self {
            file: Some(BufWriter::new(file)),
            dest: dest.to_path_buf(),
            temp: Some(temp.to_path_buf()),
            keep_on_error: false,
            sync: true,
        })
    }

    /// Writes `bytes` to `dest` atomically (create, write, commit).
    pub fn write_all_to(dest: impl AsRef<Path>, bytes: &[u8]) -> io::Result<()> {
        let mut f = Self::create(dest)?;
        f.write_all(bytes)?;
        f.commit()
    }

    /// The destination.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// The temporary being written (`None`: the destination is written in place).
    pub fn temp(&self) -> Option<&Path> {
        self.temp.as_deref()
    }

    fn file(&mut self) -> io::Result<&mut BufWriter<File>> {
        self.file
            .as_mut()
            .ok_or_else(|| io::Error::other("the file was already committed"))
    }

    /// Flushes, syncs the data to disk (unless [`AtomicFile::sync_on_commit`]
    /// turned it off) and renames the temporary onto the destination. On error the destination is left as it was and the
    /// temporary removed (kept after [`AtomicFile::keep_on_error`]).
    pub fn commit(&mut self) -> io::Result<()> {
        let file = self
            .file
            .take()
            .ok_or_else(|| io::Error::other("the file was already committed"))?;
        let temp = self.temp.take();
        // the last buffered bytes, then (for a temporary) sync and rename; the
        // temporary is removed on any error, whichever step failed
        let r = file
            .into_inner()
            .map_err(io::IntoInnerError::into_error)
            .and_then(|file| match &temp {
                None => Ok(()),
                Some(temp) => {
                    if self.sync {
                        file.sync_all()?;
                    }
                    std::fs::rename(temp, &self.dest)
                }
            });
        if let (Err(_), Some(temp), false) = (&r, &temp, self.keep_on_error) {
            let _ = std::fs::remove_file(temp);
        }
        r
    }

    /// Whether [`AtomicFile::commit`] syncs the data to disk before it
    /// renames the temporary (default `true`). Without the sync the rename
    /// is still atomic for every reader and against a killed process; only
    /// a power loss or an OS crash soon after can leave the destination
    /// empty or short (the data was in the page cache). Worth it for a file
    /// that can be made again (a simulated run's log): the sync of a 3 MB
    /// log took 2.5 ms, a third of the run it logged.
    pub fn sync_on_commit(&mut self, sync: bool) {
        self.sync = sync;
    }

    /// Makes a failed [`AtomicFile::commit`] leave the temporary, with what
    /// was written, instead of removing it (a dropped file still removes it).
    pub fn keep_on_error(&mut self, keep: bool) {
        self.keep_on_error = keep;
    }
}

impl AtomicFile {
    /// Gives up on the destination but keeps what was written: flushes the
    /// buffered bytes (best effort) and leaves the temporary on disk, where
    /// the drop would have removed it. Returns the temporary's path (`None`
    /// when written in place). For a log whose write failed (a full disk):
    /// what it flushed before stays recoverable (`bsmc recover`).
    pub fn keep_temporary(&mut self) -> Option<PathBuf> {
        if let Some(mut f) = self.file.take() {
            let _ = f.flush();
        }
        self.temp.take()
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file()?.write(buf)
    }
    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.file()?.write_all(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.file()?.flush()
    }
}

impl Seek for AtomicFile {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        self.file()?.seek(pos)
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if let Some(temp) = self.temp.take() {
            drop(self.file.take());
            let _ = std::fs::remove_file(temp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("bsmc-atomic-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("dir");
        d
    }

    #[test]
    fn the_destination_changes_only_on_commit_and_a_second_writer_fails() {
        let d = dir("commit");
        let dest = d.join("out.txt");
        std::fs::write(&dest, "old").expect("old");
        let mut f = AtomicFile::create(&dest).expect("create");
        f.write_all(b"new").expect("write");
        assert_eq!(std::fs::read_to_string(&dest).expect("read"), "old");
        let second = AtomicFile::create(&dest).expect_err("in use");
        assert_eq!(second.kind(), io::ErrorKind::AlreadyExists);
        assert!(second.to_string().contains(".out.txt.partial"), "{second}");
        f.commit().expect("commit");
        assert_eq!(std::fs::read_to_string(&dest).expect("read"), "new");
        assert!(!partial_path(&dest).exists());
    }

    #[test]
    fn bounded_reads_refuse_devices_fifos_directories_and_large_files() {
        let d = dir("bounded");
        for special in ["/dev/zero", "/dev/null"] {
            let e = read_bounded(Path::new(special), 1 << 20).expect_err(special);
            assert_eq!(e.kind(), io::ErrorKind::InvalidInput, "{e}");
            assert!(e.to_string().contains("not a regular file"), "{e}");
        }
        assert!(read_bounded(&d, 1 << 20).is_err(), "a directory");
        let fifo = d.join("fifo");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if made.is_ok_and(|s| s.success()) {
            // refused at once, not blocked waiting for a writer
            let e = read_bounded(&fifo, 1 << 20).expect_err("fifo");
            assert!(e.to_string().contains("not a regular file"), "{e}");
        }
        let f = d.join("data.bin");
        std::fs::write(&f, [1u8; 1000]).expect("write");
        assert_eq!(read_bounded(&f, 1000).expect("at the limit").len(), 1000);
        let e = read_bounded(&f, 999).expect_err("over the limit");
        assert!(e.to_string().contains("limit of 999 bytes"), "{e}");
        assert!(read_bounded(&d.join("missing"), 10).is_err());
    }

    #[test]
    fn a_commit_without_sync_still_renames_the_whole_file_into_place() {
        let d = dir("nosync");
        let dest = d.join("out.bin");
        std::fs::write(&dest, b"old").expect("old");
        let mut f = AtomicFile::create(&dest).expect("create");
        f.sync_on_commit(false);
        f.write_all(&[5u8; 100_000]).expect("write");
        assert_eq!(std::fs::read(&dest).expect("read"), b"old");
        f.commit().expect("commit");
        assert_eq!(std::fs::read(&dest).expect("read"), vec![5u8; 100_000]);
        assert!(!partial_path(&dest).exists());
    }

    #[test]
    fn dropping_without_commit_keeps_the_old_file_and_removes_the_temporary() {
        let d = dir("drop");
        let dest = d.join("out.txt");
        std::fs::write(&dest, "old").expect("old");
        {
            let mut f = AtomicFile::create(&dest).expect("create");
            f.write_all(b"half").expect("write");
        }
        assert_eq!(std::fs::read_to_string(&dest).expect("read"), "old");
        assert!(!partial_path(&dest).exists());
    }

    #[test]
    fn a_kept_temporary_stays_with_its_bytes_and_the_destination_is_untouched() {
        let d = dir("keep");
        let dest = d.join("out.txt");
        std::fs::write(&dest, "old").expect("old");
        let mut f = AtomicFile::create(&dest).expect("create");
        f.write_all(b"flushed").expect("write");
        let kept = f.keep_temporary().expect("a temporary");
        drop(f);
        assert_eq!(kept, partial_path(&dest));
        assert_eq!(std::fs::read_to_string(&kept).expect("kept"), "flushed");
        assert_eq!(std::fs::read_to_string(&dest).expect("read"), "old");
    }

    #[test]
    fn a_failed_commit_keeps_the_temporary_when_asked() {
        for keep in [false, true] {
            let d = dir(&format!("commit-fails-{keep}"));
            // a destination that is a directory: the rename fails
            let dest = d.join("out");
            std::fs::create_dir(&dest).expect("a directory in the way");
            std::fs::write(dest.join("inside"), "x").expect("not empty");
            let mut f = AtomicFile::create(&dest).expect("create");
            f.keep_on_error(keep);
            f.write_all(b"data").expect("write");
            f.commit().expect_err("rename onto a non-empty directory");
            drop(f);
            assert_eq!(partial_path(&dest).exists(), keep, "keep = {keep}");
        }
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn a_device_is_written_in_place_and_its_errors_surface() {
        let e = AtomicFile::write_all_to("/dev/full", &[0u8; 100_000]).expect_err("full");
        assert_eq!(e.raw_os_error(), Some(28), "{e}"); // ENOSPC
        AtomicFile::write_all_to("/dev/null", b"x").expect("/dev/null");
    }
}
