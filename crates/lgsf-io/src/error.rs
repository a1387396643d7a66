//! The crate's error type: every message starts with the file's display name and says where.

use std::fmt;
use std::io;
use std::path::Path;

/// Coarse classification of an [`IoError`], for callers that map errors to responses
/// (the HTTP server answers `415` for [`ErrorKind::UnknownFormat`] and `422` for
/// [`ErrorKind::Malformed`] and [`ErrorKind::Degenerate`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ErrorKind {
    /// Neither the extension nor the content identify a supported format.
    UnknownFormat,
    /// The file does not follow its format (bad header, bad number, truncated, ...).
    Malformed,
    /// The file is well formed but the cloud cannot be fitted (too few points, a line, ...).
    Degenerate,
    /// The operating system failed to read or write the file.
    Io,
}

/// Where in a file an error was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Location {
    /// The error concerns the file as a whole.
    File,
    /// A 1-based line number (text formats and PLY headers).
    Line(usize),
    /// A 0-based byte offset from the start of the file (binary PLY bodies).
    Byte(u64),
    /// A 0-based point record (binary formats whose decoder reports records, not bytes).
    Record(u64),
}

impl fmt::Display for Location {
    /// Writes `line 12: `, `byte 1036: ` or nothing, ready to be followed by the message.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::File => Ok(()),
            Location::Line(line) => write!(f, "line {line}: "),
            Location::Byte(byte) => write!(f, "byte {byte}: "),
            Location::Record(record) => write!(f, "point record {record}: "),
        }
    }
}

/// Why a point cloud or mesh could not be read. `Display` always starts with the display
/// name (`scan.ply: line 12: expected 3 numbers, found 2`).
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// Neither the extension nor the first bytes identify a supported format.
    #[error("{name}: unknown point-cloud format (expected PLY, XYZ text, LAS/LAZ, E57 or PCD)")]
    UnknownFormat {
        /// The file's display name.
        name: String,
    },
    /// The file does not follow its format.
    #[error("{name}: {location}{message}")]
    Malformed {
        /// The file's display name.
        name: String,
        /// Where the problem was found.
        location: Location,
        /// What is wrong, without the name and location.
        message: String,
    },
    /// The cloud was read but cannot be fitted.
    #[error("{name}: {message}")]
    Degenerate {
        /// The file's display name.
        name: String,
        /// What is wrong, without the name.
        message: String,
    },
    /// Reading failed at the operating-system level. The `io::Error` text is part of the
    /// message (it is not also reported as `source()`, so chains do not print it twice).
    #[error("{name}: {error}")]
    Io {
        /// The file's display name.
        name: String,
        /// The underlying error.
        error: io::Error,
    },
}

impl IoError {
    /// The error's classification.
    pub fn kind(&self) -> ErrorKind {
        match self {
            IoError::UnknownFormat { .. } => ErrorKind::UnknownFormat,
            IoError::Malformed { .. } => ErrorKind::Malformed,
            IoError::Degenerate { .. } => ErrorKind::Degenerate,
            IoError::Io { .. } => ErrorKind::Io,
        }
    }

    /// The display name the message starts with.
    pub fn display_name(&self) -> &str {
        match self {
            IoError::UnknownFormat { name }
            | IoError::Malformed { name, .. }
            | IoError::Degenerate { name, .. }
            | IoError::Io { name, .. } => name,
        }
    }

    pub(crate) fn malformed(name: &str, location: Location, message: impl Into<String>) -> Self {
        IoError::Malformed {
            name: name.to_owned(),
            location,
            message: message.into(),
        }
    }

    pub(crate) fn degenerate(name: &str, message: impl Into<String>) -> Self {
        IoError::Degenerate {
            name: name.to_owned(),
            message: message.into(),
        }
    }

    pub(crate) fn io(name: &str, error: io::Error) -> Self {
        IoError::Io {
            name: name.to_owned(),
            error,
        }
    }
}

/// Runs a third-party decoder so that a panic inside it (a bug it has on some corrupt
/// input) becomes a [`IoError::Malformed`] for the file instead of taking the caller down.
/// Our own checks run before the decoder, so this is a last line of defence, not the
/// validation.
pub(crate) fn catch_decoder_panic<T>(
    name: &str,
    decode: impl FnOnce() -> Result<T, IoError>,
) -> Result<T, IoError> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(decode)).unwrap_or_else(|panic| {
        let what = panic
            .downcast_ref::<&str>()
            .map(|s| (*s).to_owned())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "no message".to_owned());
        Err(IoError::malformed(name, Location::File, format!("the decoder gave up on this file ({what})")))
    })
}

/// The name used in messages for `path`: its file name, or the whole path when it has none.
pub(crate) fn display_name(path: &Path) -> String {
    match path.file_name() {
        Some(name) => name.to_string_lossy().into_owned(),
        None => path.display().to_string(),
    }
}

/// The `N` bytes at `at` of a seekable input (for header fields checked before a decoder
/// trusts them).
pub(crate) fn bytes_at<const N: usize, R: io::Read + io::Seek>(read: &mut R, at: io::SeekFrom) -> io::Result<[u8; N]> {
    let mut bytes = [0u8; N];
    read.seek(at)?;
    read.read_exact(&mut bytes)?;
    Ok(bytes)
}

/// Reads a whole file, mapping failures to [`IoError::Io`].
pub(crate) fn read_file(path: &Path, name: &str) -> Result<Vec<u8>, IoError> {
    std::fs::read(path).map_err(|e| IoError::io(name, e))
}
