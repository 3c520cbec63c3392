//! Files that appear whole or not at all: written to a temporary file beside
//! the destination and renamed into place when complete.

use std::fmt;
use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

mod replace;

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

/// Opens `path` (created if missing, not truncated) with `open` and takes
/// its exclusive lock: `Ok(None)` when another process holds it. The lock
/// is taken on the file the path named when it was opened; when the path
/// has been renamed or removed in between (a killed log set aside, another
/// writer's temporary replaced), it is opened again, so the lock held is
/// always on the file at `path`.
pub(crate) fn lock_at(path: &Path, open: &OpenOptions) -> io::Result<Option<File>> {
    for _ in 0..8 {
        let file = open.open(path)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => return Ok(None),
            Err(std::fs::TryLockError::Error(e)) => return Err(e),
        }
        if same_file(&file, path) {
            return Ok(Some(file));
        }
    }
    Err(io::Error::other(format!(
        "{}: kept changing while it was opened",
        path.display()
    )))
}

#[cfg(unix)]
pub(crate) fn same_file(file: &File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt as _;
    match (file.metadata(), std::fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
pub(crate) fn same_file(_: &File, path: &Path) -> bool {
    path.exists()
}

/// A file kept open (its lock held) until its temporary is dealt with.
#[allow(dead_code)] // held for its drop
enum Held {
    Buffered(BufWriter<File>),
    File(File),
}

/// The temporaries of this process's [`AtomicFile`]s being written (not
/// those kept on error): what [`remove_open_temporaries`] removes.
static OPEN: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

fn open_temporaries<R>(f: impl FnOnce(&mut Vec<PathBuf>) -> R) -> R {
    f(&mut OPEN
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner))
}

fn forget(temp: Option<&Path>) {
    if let Some(temp) = temp {
        open_temporaries(|open| open.retain(|p| p != temp));
    }
}

/// Removes the temporaries of every [`AtomicFile`] of this process still
/// being written (but those told to [`AtomicFile::keep_on_error`]) and
/// returns how many: for a process about to end without running its
/// destructors (`bsmc`'s exit at a signal), so that it leaves no
/// `.NAME.partial` behind. A writer whose temporary was removed fails at its
/// next commit; call it only on the way out.
pub fn remove_open_temporaries() -> usize {
    open_temporaries(|open| {
        let n = open.len();
        for temp in open.drain(..) {
            let _ = std::fs::remove_file(temp);
        }
        n
    })
}

/// Creates the temporary `temp`, or takes over one left by a killed writer
/// (no process holds its lock), holding its exclusive lock. A killed
/// writer's MCAP log is set aside first ([`set_aside_killed_log`]: its data
/// exists nowhere else); anything else left there is truncated. A symbolic
/// link, or a file with other hard links, is refused, not written through.
fn create_locked(temp: &Path) -> io::Result<File> {
    let refuse = |why: &str| {
        Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("{} {why}: refused as a temporary", temp.display()),
        ))
    };
    if std::fs::symlink_metadata(temp).is_ok_and(|m| m.file_type().is_symlink()) {
        return refuse("is a symbolic link");
    }
    set_aside(temp)?;
    let mut open = OpenOptions::new();
    open.write(true).create(true).truncate(false);
    let file = lock_at(temp, &open)?.ok_or(io::ErrorKind::AlreadyExists)?;
    if std::fs::symlink_metadata(temp).is_ok_and(|m| m.file_type().is_symlink()) {
        return refuse("is a symbolic link");
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt as _;
        if file.metadata()?.nlink() > 1 {
            return refuse("has other hard links");
        }
    }
    // only a file left with content is truncated: on ext4 (its default
    // `auto_da_alloc`) truncating a file to 0 makes its close start writing
    // the whole file out (under strace the close of a 5.5 MB log took 9 ms;
    // without it the CLI's timing moved within its noise)
    if file.metadata()?.len() > 0 {
        file.set_len(0)?;
    }
    Ok(file)
}

/// Whether a process is writing `path` through an [`AtomicFile`] (it holds
/// the file's exclusive lock). [`crate::recover`] refuses such an input.
pub fn is_being_written(path: &Path) -> bool {
    File::open(path)
        .is_ok_and(|f| matches!(f.try_lock_shared(), Err(std::fs::TryLockError::WouldBlock)))
}

/// Before a log is written to `dest`: when its temporary `.NAME.partial` is
/// a killed writer's MCAP log (no process holds it, it starts with the MCAP
/// magic and holds more than that), renames it to the first free
/// `.NAME.killed-K.partial` (K = 1, 2, ...) and returns that path, so a new
/// run to `dest` can start without losing the killed run's data (`bsmc
/// recover` makes it whole). `None` when there is nothing to set aside.
pub fn set_aside_killed_log(dest: &Path) -> io::Result<Option<PathBuf>> {
    set_aside(&partial_path(dest))
}

/// [`set_aside_killed_log`] of the temporary `temp` itself.
fn set_aside(temp: &Path) -> io::Result<Option<PathBuf>> {
    use std::io::Read as _;
    let mut head = [0u8; 9];
    let holds_data = File::open(temp)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok_and(|()| head[..8] == *mcap::MAGIC);
    if !holds_data {
        return Ok(None);
    }
    // held while it is renamed: a writer starting meanwhile finds it locked
    let held = match lock_at(temp, OpenOptions::new().read(true)) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
        r => r?,
    };
    let Some(_held) = held else {
        return Ok(None); // a live writer's: left alone
    };
    let name = temp
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .and_then(|n| Some(n.strip_prefix('.')?.strip_suffix(".partial")?.to_string()))
        .unwrap_or_else(|| "log".into());
    for k in 1..=1000 {
        let aside = temp.with_file_name(format!(".{name}.killed-{k}.partial"));
        if std::fs::symlink_metadata(&aside).is_err() {
            std::fs::rename(temp, &aside)?;
            return Ok(Some(aside));
        }
    }
    Err(io::Error::new(
        io::ErrorKind::AlreadyExists,
        format!(
            "{}: 1000 killed logs are set aside beside it already",
            temp.display()
        ),
    ))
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
/// - The temporary is held with an exclusive lock ([`File::try_lock`],
///   released when the writer closes it or dies): while one writer has it,
///   a second writer to the same destination fails (`AlreadyExists`, with a
///   message naming the temporary), and [`crate::recover`] refuses to read
///   it. A temporary that no process holds was left by a killed writer and
///   is taken over, except that a killed MCAP log is first set aside as
///   `.NAME.killed-K.partial` ([`set_aside_killed_log`]); a symbolic link
///   or a hard-linked file there is refused.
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
        let file = create_locked(temp).map_err(|e| {
            if e.kind() == io::ErrorKind::AlreadyExists {
                io::Error::new(
                    e.kind(),
                    format!(
                        "{} is being written by another process (it holds the file's lock): \
                         wait for it to finish, or stop it; a killed writer's log is kept \
                         by {}",
                        temp.display(),
                        recover_hint(temp, dest)
                    ),
                )
            } else {
                e
            }
        })?;
        open_temporaries(|open| open.push(temp.to_path_buf()));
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
        // temporary is removed on any error, whichever step failed, while
        // the file (and its lock) is still held, so that no other writer can
        // have taken it over in between
        let (r, held) = match file.into_inner() {
            Err(e) => {
                let (e, w) = e.into_parts();
                (Err(e), Held::Buffered(w))
            }
            Ok(file) => {
                let r = match &temp {
                    None => Ok(()),
                    Some(temp) => (if self.sync { file.sync_all() } else { Ok(()) })
                        .and_then(|()| replace::rename_into_place(temp, &self.dest, self.sync)),
                };
                (r, Held::File(file))
            }
        };
        if let (Err(_), Some(temp), false) = (&r, &temp, self.keep_on_error) {
            let _ = std::fs::remove_file(temp);
        }
        drop(held);
        forget(temp.as_deref());
        r
    }

    /// Whether [`AtomicFile::commit`] syncs the data to disk before it
    /// renames the temporary (default `true`). Without the sync the rename
    /// is still atomic for every reader and against a killed process; only
    /// a power loss or an OS crash soon after can leave the destination
    /// empty or short (the data was in the page cache). Worth it for a file
    /// that can be made again (a simulated run's log): the sync of a 3 MB
    /// log took 2.5 ms, a third of the run it logged. Without it, on Linux,
    /// an existing destination is exchanged with the temporary
    /// (`renameat2(RENAME_EXCHANGE)`, atomic for readers as a rename is) and
    /// then removed: over an existing file ext4's plain rename writes the
    /// new file out (its replace-by-rename heuristic), 2.4 ms for a 3.3 MB
    /// log against 0.27 ms.
    pub fn sync_on_commit(&mut self, sync: bool) {
        self.sync = sync;
    }

    /// Makes a failed [`AtomicFile::commit`] leave the temporary, with what
    /// was written, instead of removing it (a dropped file still removes it),
    /// and [`remove_open_temporaries`] (a process ended by a signal) leave it.
    pub fn keep_on_error(&mut self, keep: bool) {
        self.keep_on_error = keep;
        if let Some(temp) = &self.temp {
            if keep {
                forget(Some(temp));
            } else {
                open_temporaries(|open| {
                    if !open.contains(temp) {
                        open.push(temp.clone());
                    }
                });
            }
        }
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
        forget(self.temp.as_deref());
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
            // removed while the file (its lock) is held, then closed
            let _ = std::fs::remove_file(&temp);
            drop(self.file.take());
            forget(Some(&temp));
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
    fn a_killed_writers_temporary_is_taken_over_a_live_ones_is_not() {
        let d = dir("stale");
        let dest = d.join("out.txt");
        let temp = partial_path(&dest);
        // left by a killed writer: no process holds it
        std::fs::write(&temp, "stale bytes").expect("stale");
        assert!(!is_being_written(&temp));
        let mut f = AtomicFile::create(&dest).expect("a stale temporary is taken over");
        assert!(is_being_written(&temp));
        f.write_all(b"new").expect("write");
        f.commit().expect("commit");
        assert_eq!(std::fs::read_to_string(&dest).expect("read"), "new");
        // one that another open file holds locked is refused, and kept
        std::fs::write(&temp, "live").expect("live");
        let holder = File::open(&temp).expect("open");
        holder.try_lock().expect("lock");
        let e = AtomicFile::create(&dest).expect_err("held");
        assert_eq!(e.kind(), io::ErrorKind::AlreadyExists);
        assert!(e.to_string().contains("another process"), "{e}");
        assert_eq!(std::fs::read_to_string(&temp).expect("kept"), "live");
        drop(holder);
    }

    #[test]
    fn a_writer_sets_a_killed_log_aside_and_refuses_a_link() {
        let d = dir("takeover");
        let dest = d.join("run.mcap");
        let temp = partial_path(&dest);
        let log = [mcap::MAGIC, b"killed data"].concat();
        std::fs::write(&temp, &log).expect("log");
        let mut f = AtomicFile::create(&dest).expect("create");
        f.write_all(b"new").expect("write");
        f.commit().expect("commit");
        let aside = d.join(".run.mcap.killed-1.partial");
        assert_eq!(std::fs::read(&aside).expect("kept"), log, "not truncated");
        #[cfg(unix)]
        {
            let target = d.join("elsewhere");
            std::fs::write(&target, "precious").expect("target");
            std::os::unix::fs::symlink(&target, &temp).expect("link");
            let e = AtomicFile::create(&dest).expect_err("a link");
            assert!(e.to_string().contains("symbolic link"), "{e}");
            std::fs::remove_file(&temp).expect("unlink");
            std::fs::hard_link(&target, &temp).expect("hard link");
            let e = AtomicFile::create(&dest).expect_err("a hard link");
            assert!(e.to_string().contains("hard links"), "{e}");
            assert_eq!(std::fs::read_to_string(&target).expect("kept"), "precious");
        }
    }

    #[test]
    fn a_killed_log_is_set_aside_a_live_one_or_other_data_is_not() {
        let d = dir("aside");
        let dest = d.join("run.mcap");
        let temp = partial_path(&dest);
        assert_eq!(set_aside_killed_log(&dest).expect("none"), None);
        std::fs::write(&temp, "not a log").expect("text");
        assert_eq!(set_aside_killed_log(&dest).expect("text"), None);
        let log = [mcap::MAGIC, b"data"].concat();
        std::fs::write(&temp, &log).expect("log");
        let holder = File::open(&temp).expect("open");
        holder.try_lock().expect("lock");
        assert_eq!(set_aside_killed_log(&dest).expect("held"), None);
        drop(holder);
        for k in 1..=2 {
            std::fs::write(&temp, &log).expect("log");
            let aside = set_aside_killed_log(&dest)
                .expect("aside")
                .expect("set aside");
            assert_eq!(aside, d.join(format!(".run.mcap.killed-{k}.partial")));
            assert_eq!(std::fs::read(&aside).expect("kept"), log);
            assert!(!temp.exists());
        }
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
