//! Recording files that are never lost: each file is written under a
//! temporary name beside its destination and renamed into place only when it
//! is finished, under a lock that keeps a second writer out.
//!
//! For a destination `DIR/NAME.EXT`:
//! - `DIR/.NAME.EXT.lock` is locked (an advisory `flock`, released by the
//!   operating system when the process ends, however it ends) for the whole
//!   recording. A second recorder of the same destination fails at once with
//!   [`RecordError::Busy`], naming the file.
//! - The frames go to `DIR/NAME.EXT.<pid>.partial`. [`OutputFiles::commit`]
//!   renames it onto `DIR/NAME.EXT` (atomic on one file system), so an
//!   existing recording is replaced only by a finished one.
//! - A run that fails or is killed leaves its partial file (never
//!   overwritten: the process id is in its name); `handsim recover` turns it
//!   into a file the ordinary readers accept ([`super::recover`]).

use std::fs::{File, OpenOptions};
use std::path::{Path, PathBuf};

use super::RecordError;

/// The files of one recording while it is written.
#[derive(Debug)]
pub struct OutputFiles {
    /// Per file: the destination and the partial file written now.
    files: Vec<(PathBuf, PathBuf)>,
    /// The held locks (released when dropped).
    _locks: Vec<File>,
}

impl OutputFiles {
    /// Locks each destination and names its partial file. Fails, naming the
    /// file, when another recorder holds a lock or a lock cannot be made.
    pub fn acquire(destinations: &[&Path]) -> Result<Self, RecordError> {
        let mut files = Vec::with_capacity(destinations.len());
        let mut locks = Vec::with_capacity(destinations.len());
        for &dest in destinations {
            let lock_path = sibling(dest, ".", ".lock");
            let io = |source| RecordError::Io {
                path: lock_path.clone(),
                source,
            };
            let lock = OpenOptions::new()
                .create(true)
                .truncate(false)
                .write(true)
                .open(&lock_path)
                .map_err(io)?;
            match lock.try_lock() {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => {
                    return Err(RecordError::Busy {
                        path: dest.to_path_buf(),
                        lock: lock_path,
                    });
                }
                Err(std::fs::TryLockError::Error(e)) => return Err(io(e)),
            }
            locks.push(lock);
            let partial = sibling(dest, "", &format!(".{}.partial", std::process::id()));
            files.push((dest.to_path_buf(), partial));
        }
        Ok(Self { files, _locks: locks })
    }

    /// The partial file written for `destination` (`None` if it is not one of these files).
    pub fn partial(&self, destination: &Path) -> Option<&Path> {
        self.files
            .iter()
            .find(|(d, _)| d == destination)
            .map(|(_, p)| p.as_path())
    }

    /// Every partial file, in the order of the destinations.
    pub fn partials(&self) -> Vec<PathBuf> {
        self.files.iter().map(|(_, p)| p.clone()).collect()
    }

    /// Renames every partial file onto its destination (syncing each first),
    /// then releases the locks. Returns the destinations.
    pub fn commit(self) -> Result<Vec<PathBuf>, RecordError> {
        for (dest, partial) in &self.files {
            let io = |path: &Path| {
                let path = path.to_path_buf();
                move |source| RecordError::Io { path, source }
            };
            File::open(partial).and_then(|f| f.sync_all()).map_err(io(partial))?;
            std::fs::rename(partial, dest).map_err(io(dest))?;
        }
        Ok(self.files.into_iter().map(|(d, _)| d).collect())
    }
}

/// `DIR/<prefix>NAME<suffix>` for `path` = `DIR/NAME`.
fn sibling(path: &Path, prefix: &str, suffix: &str) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!("{prefix}{name}{suffix}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("handsim-files-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn a_second_writer_is_refused_and_the_first_commits() {
        let dir = temp_dir("lock");
        let dest = dir.join("demo.rrd");
        std::fs::write(&dest, b"old, complete").unwrap();
        let first = OutputFiles::acquire(&[&dest]).unwrap();
        match OutputFiles::acquire(&[&dest]) {
            Err(RecordError::Busy { path, lock }) => {
                assert_eq!(path, dest);
                assert_eq!(lock, dir.join(".demo.rrd.lock"));
            }
            other => panic!("expected Busy, got {other:?}"),
        }
        let partial = first.partial(&dest).unwrap().to_path_buf();
        assert!(partial.to_string_lossy().ends_with(".partial"));
        std::fs::write(&partial, b"new").unwrap();
        // until the commit the old file is untouched
        assert_eq!(std::fs::read(&dest).unwrap(), b"old, complete");
        assert_eq!(first.commit().unwrap(), vec![dest.clone()]);
        assert_eq!(std::fs::read(&dest).unwrap(), b"new");
        assert!(!partial.exists());
        // the lock is released with the commit
        drop(OutputFiles::acquire(&[&dest]).unwrap());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_dropped_recording_keeps_its_partial_and_the_old_file() {
        let dir = temp_dir("drop");
        let dest = dir.join("demo.mcap");
        std::fs::write(&dest, b"old").unwrap();
        let files = OutputFiles::acquire(&[&dest]).unwrap();
        let partial = files.partials()[0].clone();
        std::fs::write(&partial, b"half").unwrap();
        drop(files);
        assert_eq!(std::fs::read(&dest).unwrap(), b"old");
        assert_eq!(std::fs::read(&partial).unwrap(), b"half");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
