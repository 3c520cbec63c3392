//! The rename that puts a finished temporary in place.
//!
//! Over an existing file, without a sync before it, a plain `rename` costs
//! more than it seems on ext4: its default `auto_da_alloc` makes a rename
//! that replaces a file start writing the new file out inside the rename
//! call (the replace-by-rename heuristic for programs that do not sync),
//! and the replaced file's pages, whose write-out that same heuristic
//! started at the previous run, are waited for when it is removed. On the
//! 2-core machine replacing a 3.3 MB log that way took 2.4 ms (median of
//! 12, each 20 ms after the temporary was written), a fifth of the 20 s
//! `paper-sim` run that wrote it. An atomic exchange of the two names
//! (`renameat2(RENAME_EXCHANGE)`) followed by the removal of the old file,
//! now at the temporary's name, took 0.27 ms: readers of the destination
//! still see the old file or the whole new one, never neither, and a file
//! that was synced first is no different either way.

use std::io;
use std::path::Path;

/// Puts `temp` in place of `dest` (same directory). `synced`: `temp`'s data
/// was synced to disk, so a plain rename has no write-out to start.
pub(super) fn rename_into_place(temp: &Path, dest: &Path, synced: bool) -> io::Result<()> {
    if !synced && exchange_and_remove(temp, dest) {
        return Ok(());
    }
    std::fs::rename(temp, dest)
}

/// Exchanges `temp` with an existing regular file `dest` and removes the
/// old file (now at `temp`). `false` (nothing changed; the caller renames)
/// when `dest` is not a regular file, its lock is held, or the filesystem
/// or the OS has no exchange.
#[cfg(target_os = "linux")]
fn exchange_and_remove(temp: &Path, dest: &Path) -> bool {
    use rustix::fs::{renameat_with, RenameFlags, CWD};
    // a symbolic link is replaced, not followed, by either rename: only a
    // regular file is opened here
    if !std::fs::symlink_metadata(dest).is_ok_and(|m| m.file_type().is_file()) {
        return false;
    }
    // The old file's lock, held until it is removed: once exchanged it
    // sits at the temporary's name with an MCAP log's magic, where a writer
    // starting meanwhile must find it taken (not set it aside as a killed
    // run's log, nor take it over). A file someone else holds is left to
    // the plain rename.
    let Ok(old) = std::fs::File::open(dest) else {
        return false;
    };
    if old.try_lock().is_err() || !super::same_file(&old, dest) {
        return false;
    }
    if renameat_with(CWD, temp, CWD, dest, RenameFlags::EXCHANGE).is_err() {
        // EINVAL: a filesystem without exchange (or an older kernel)
        return false;
    }
    // the exchange has put the new file in place; failing to remove the
    // old one (unlikely, in a directory just written to) leaves it at the
    // temporary's name, where the next run to this path sets it aside as a
    // killed run's log: kept, not lost
    let _ = std::fs::remove_file(temp);
    drop(old);
    true
}

#[cfg(not(target_os = "linux"))]
fn exchange_and_remove(_: &Path, _: &Path) -> bool {
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("bsmc-replace-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("dir");
        d
    }

    #[test]
    fn an_existing_file_is_replaced_and_the_temporary_name_is_free() {
        let d = dir("existing");
        let (temp, dest) = (d.join(".a.partial"), d.join("a"));
        for synced in [false, true] {
            std::fs::write(&dest, b"old").expect("old");
            std::fs::write(&temp, b"new").expect("new");
            rename_into_place(&temp, &dest, synced).expect("replace");
            assert_eq!(std::fs::read(&dest).expect("dest"), b"new");
            assert!(!temp.exists(), "the old file is removed (synced: {synced})");
        }
        // a destination that did not exist
        std::fs::remove_file(&dest).expect("rm");
        std::fs::write(&temp, b"first").expect("new");
        rename_into_place(&temp, &dest, false).expect("rename");
        assert_eq!(std::fs::read(&dest).expect("dest"), b"first");
        assert!(!temp.exists());
        let _ = std::fs::remove_dir_all(&d);
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn a_locked_destination_a_directory_or_a_link_is_left_to_the_rename() {
        let d = dir("kinds");
        let (temp, dest) = (d.join(".a.partial"), d.join("a"));
        // another holder of the old file's lock: no exchange
        std::fs::write(&dest, b"old").expect("old");
        std::fs::write(&temp, b"new").expect("new");
        let holder = std::fs::File::open(&dest).expect("open");
        holder.lock().expect("lock");
        assert!(!exchange_and_remove(&temp, &dest));
        assert_eq!(std::fs::read(&dest).expect("dest"), b"old");
        drop(holder);
        // a directory is never exchanged with the file
        std::fs::remove_file(&dest).expect("rm");
        std::fs::create_dir(&dest).expect("dir");
        assert!(!exchange_and_remove(&temp, &dest));
        assert!(dest.is_dir() && temp.is_file());
        std::fs::remove_dir(&dest).expect("rmdir");
        // a symbolic link is replaced by the file, its target left alone
        #[cfg(unix)]
        {
            let target = d.join("target");
            std::fs::write(&target, b"target").expect("target");
            std::os::unix::fs::symlink(&target, &dest).expect("link");
            assert!(!exchange_and_remove(&temp, &dest));
            rename_into_place(&temp, &dest, false).expect("rename");
            assert_eq!(std::fs::read(&dest).expect("dest"), b"new");
            assert_eq!(std::fs::read(&target).expect("target"), b"target");
        }
        let _ = std::fs::remove_dir_all(&d);
    }
}
