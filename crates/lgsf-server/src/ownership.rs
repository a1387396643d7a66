//! One owner per directory: a server holds an exclusive lock on `lgsf.lock` in its data
//! directory (and in a local store's directory, when that is elsewhere) for as long as it
//! runs, so a second `lgsf serve` on the same directory refuses to start instead of sharing
//! a SQLite file, a staging area and a results tree unknowingly. The lock is the operating
//! system's (`flock`): it ends with the process, however the process ends.

use std::fs::{File, TryLockError};
use std::io::{self, Read as _, Seek as _, Write as _};
use std::path::{Path, PathBuf};

/// Name of the lock file.
const LOCK_FILE: &str = "lgsf.lock";

/// A held directory lock (released on drop or process exit).
#[derive(Debug)]
pub struct DirLock {
    _file: File,
}

/// Why a directory could not be owned.
#[derive(Debug, thiserror::Error)]
pub enum OwnershipError {
    /// Another process holds the lock.
    #[error("{} is in use by another lgsf serve ({holder}); give each process a data directory of its own", dir.display())]
    InUse {
        /// The directory.
        dir: PathBuf,
        /// Who holds it, as that process recorded (`pid N`).
        holder: String,
    },
    /// The lock file could not be opened or locked.
    #[error("locking {}: {error}", dir.display())]
    Io {
        /// The directory.
        dir: PathBuf,
        /// The failure.
        error: io::Error,
    },
}

impl DirLock {
    /// Takes the lock of `dir` (which must exist) and records this process's id in it.
    pub fn acquire(dir: &Path) -> Result<Self, OwnershipError> {
        let io = |error| OwnershipError::Io { dir: dir.to_owned(), error };
        let mut file = File::options().read(true).write(true).create(true).truncate(false).open(dir.join(LOCK_FILE)).map_err(io)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                let holder = holder.trim();
                let holder = if holder.is_empty() { "pid unknown".to_owned() } else { holder.to_owned() };
                return Err(OwnershipError::InUse { dir: dir.to_owned(), holder });
            }
            Err(TryLockError::Error(error)) => return Err(io(error)),
        }
        file.set_len(0).map_err(io)?;
        file.rewind().map_err(io)?;
        write!(file, "pid {}", std::process::id()).map_err(io)?;
        Ok(Self { _file: file })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_owner_is_refused_until_the_first_lets_go() {
        let dir = tempfile::tempdir().unwrap();
        let first = DirLock::acquire(dir.path()).unwrap();
        let err = DirLock::acquire(dir.path()).unwrap_err();
        assert!(err.to_string().contains(&format!("pid {}", std::process::id())), "{err}");
        drop(first);
        DirLock::acquire(dir.path()).unwrap();
    }
}
