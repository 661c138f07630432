//! The one I/O error of the workspace: an operation on a named file, folder or port failed.
//!
//! Every crate's error enum that touches the file system carries this type (`ModelError::Io`,
//! `ParamError::Io`, `TraceError::Io`, ...) instead of a path and a message as strings, so a
//! caller can still ask what the OS said ([`std::error::Error::source`] is the
//! [`std::io::Error`], [`FileError::kind`] its kind) while the message keeps naming the file:
//!
//! ```text
//! assets/models/paper.toml: cannot read: No such file or directory (os error 2)
//! ```
//!
//! The source sits behind an [`Arc`] so that the enums that carry it stay `Clone`; equality
//! compares the path, the operation and the error's kind (an `io::Error` has no `PartialEq`).

use std::fmt;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// What was being done when the OS refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FileOp {
    /// Opening a file or a port for reading or writing.
    Open,
    /// Reading a file's content.
    Read,
    /// Creating (or truncating) a file.
    Create,
    /// Writing a file's content.
    Write,
    /// Flushing buffered writes to the file.
    Flush,
    /// Creating a folder (and its parents).
    CreateDir,
    /// Listing a folder.
    ReadDir,
    /// Making a path absolute with every link resolved (`canonicalize`).
    Resolve,
}

impl FileOp {
    /// The words that follow "cannot" in the message: `read`, `create the folder`, ...
    pub fn verb(self) -> &'static str {
        match self {
            FileOp::Open => "open",
            FileOp::Read => "read",
            FileOp::Create => "create",
            FileOp::Write => "write",
            FileOp::Flush => "flush",
            FileOp::CreateDir => "create the folder",
            FileOp::ReadDir => "list the folder",
            FileOp::Resolve => "resolve the path",
        }
    }
}

/// An I/O operation on `path` failed; the OS's error is the [`source`](std::error::Error::source).
///
/// Displayed as `PATH: cannot VERB: OS REASON`. The command line prints an error's chain without
/// repeating a cause its message already holds, so the reason appears once there too.
#[derive(Clone, Debug)]
pub struct FileError {
    path: PathBuf,
    op: FileOp,
    source: Arc<io::Error>,
}

impl FileError {
    /// The error of `op` on `path`.
    pub fn new(path: impl Into<PathBuf>, op: FileOp, source: io::Error) -> Self {
        Self {
            path: path.into(),
            op,
            source: Arc::new(source),
        }
    }

    /// A closure for `map_err`: `std::fs::read_to_string(p).map_err(FileError::at(p, FileOp::Read))`.
    pub fn at(path: &Path, op: FileOp) -> impl FnOnce(io::Error) -> FileError + '_ {
        move |source| FileError::new(path, op, source)
    }

    /// The file, folder or port.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// What was being done.
    pub fn op(&self) -> FileOp {
        self.op
    }

    /// The OS's error.
    pub fn io_error(&self) -> &io::Error {
        &self.source
    }

    /// The OS error's kind (`NotFound`, `PermissionDenied`, ...).
    pub fn kind(&self) -> io::ErrorKind {
        self.source.kind()
    }
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}: cannot {}: {}",
            self.path.display(),
            self.op.verb(),
            self.source
        )
    }
}

impl std::error::Error for FileError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(self.source.as_ref())
    }
}

impl PartialEq for FileError {
    /// Same path, same operation, same kind of OS error.
    fn eq(&self, other: &Self) -> bool {
        self.path == other.path && self.op == other.op && self.kind() == other.kind()
    }
}

/// Writes `text` to `path`, creating or truncating it.
pub fn write(path: &Path, text: impl AsRef<[u8]>) -> Result<(), FileError> {
    std::fs::write(path, text).map_err(FileError::at(path, FileOp::Write))
}

/// Reads the whole of `path` as UTF-8 text.
pub fn read_to_string(path: &Path) -> Result<String, FileError> {
    std::fs::read_to_string(path).map_err(FileError::at(path, FileOp::Read))
}

/// Creates the folder `path` and its parents.
pub fn create_dir_all(path: &Path) -> Result<(), FileError> {
    std::fs::create_dir_all(path).map_err(FileError::at(path, FileOp::CreateDir))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::error::Error as _;

    #[test]
    fn message_names_the_path_the_operation_and_the_os_reason() {
        let dir = std::env::temp_dir().join(format!("file_error_{}", std::process::id()));
        let missing = dir.join("no-such-model.toml");
        let e = read_to_string(&missing).unwrap_err();
        let text = e.to_string();
        assert!(text.contains("no-such-model.toml"), "{text}");
        assert!(text.contains("cannot read"), "{text}");
        // The OS's own words for ENOENT, not ours.
        let os = io::Error::from(io::ErrorKind::NotFound).kind().to_string();
        assert_eq!(e.kind(), io::ErrorKind::NotFound);
        assert!(
            text.contains("No such file or directory") || text.to_lowercase().contains(&os),
            "{text}"
        );
        let source = e.source().expect("a source");
        let io = source
            .downcast_ref::<io::Error>()
            .expect("the source is the io::Error");
        assert_eq!(io.kind(), io::ErrorKind::NotFound);
        assert_eq!(e.path(), missing.as_path());
        assert_eq!(e.op(), FileOp::Read);
    }

    #[test]
    fn clones_compare_equal_and_a_different_operation_does_not() {
        let a = FileError::new(
            "x.toml",
            FileOp::Write,
            io::ErrorKind::PermissionDenied.into(),
        );
        assert_eq!(a.clone(), a);
        let b = FileError::new(
            "x.toml",
            FileOp::Read,
            io::ErrorKind::PermissionDenied.into(),
        );
        assert_ne!(a, b);
        assert_eq!(
            a.to_string(),
            format!(
                "x.toml: cannot write: {}",
                io::Error::from(io::ErrorKind::PermissionDenied)
            )
        );
    }
}
