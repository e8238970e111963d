//! One writer per folder: an exclusive advisory lock (`flock` on Unix, `LockFileEx` on
//! Windows, through `std::fs::File::try_lock`) on a `.lock` file that also holds the holder's
//! PID. The operating system releases the lock when the holder exits, however it exits
//! (`kill -9` included), so a stale file never blocks; only a live process does. Advisory:
//! it binds processes that take it (every `nav train` and experiment worker), not other
//! writers, and network filesystems may not honour it.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use crate::error::{AgentError, Result};

/// A held lock; released when dropped (or when the process ends).
#[derive(Debug)]
pub struct FolderLock {
    _file: File,
    path: PathBuf,
}

impl FolderLock {
    /// Takes the lock of `dir` (`<dir>/.lock`, the folder is created), or fails with
    /// [`AgentError::Locked`] naming the PID of the process that holds it.
    pub fn acquire(dir: &Path) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(|err| AgentError::Io {
            path: dir.into(),
            err,
        })?;
        Self::acquire_file(&dir.join(".lock"), dir)
    }

    /// Takes the lock held in the file `path` (created if missing); `what` names the locked
    /// thing in the error.
    pub fn acquire_file(path: &Path, what: &Path) -> Result<Self> {
        let io = |err| AgentError::Io {
            path: path.into(),
            err,
        };
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .map_err(io)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut text = String::new();
                // The holder writes its PID right after locking; an empty read is a holder
                // that has not written yet.
                let _ = file.read_to_string(&mut text);
                return Err(AgentError::Locked {
                    path: what.into(),
                    holder: text.trim().parse().ok(),
                });
            }
            Err(TryLockError::Error(err)) => return Err(io(err)),
        }
        file.set_len(0).map_err(io)?;
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        writeln!(file, "{}", std::process::id()).map_err(io)?;
        file.flush().map_err(io)?;
        Ok(Self {
            _file: file,
            path: path.into(),
        })
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn second_holder_is_refused_with_the_pid_and_drop_releases() {
        let dir = std::env::temp_dir().join(format!("nav-lock-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let a = FolderLock::acquire(&dir).unwrap();
        // A second handle in the same process conflicts like another process would (flock
        // locks belong to the open file description).
        let e = FolderLock::acquire(&dir).unwrap_err();
        let AgentError::Locked { holder, .. } = &e else {
            panic!("{e:?}")
        };
        assert_eq!(*holder, Some(std::process::id()));
        assert!(
            e.to_string().contains(&std::process::id().to_string()),
            "{e}"
        );
        drop(a);
        let b = FolderLock::acquire(&dir).unwrap();
        assert!(b.path().ends_with(".lock"));
        drop(b);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
