//! Writing a log: create with its header, append framed records, flush per frame, finish.
//!
//! The file appears under its final name only once its header is complete and synced: the header
//! is written to a temporary file in the same directory, which is then renamed over `path`. A
//! reader therefore never sees a log without a header, and an older log at `path` is replaced
//! whole, never half-overwritten.
use aeroloop_schemas::record::{encode_file_header, LogHeader};
use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// Size of the write buffer: a few frames' worth of records at 1 kHz.
const BUFFER: usize = 64 * 1024;

/// Why a log could not be created.
#[derive(Debug, thiserror::Error)]
pub enum LogCreateError {
    /// The parent directory could not be created.
    #[error("cannot create the log directory {path}")]
    CreateDir {
        /// The directory.
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
    /// The path has no file name (e.g. it ends in `..`).
    #[error("{path} is not a file path")]
    NotAFile {
        /// The path given.
        path: PathBuf,
    },
    /// The header could not be encoded (a programming error in the header's types).
    #[error("cannot encode the log header")]
    EncodeHeader(#[source] postcard::Error),
    /// The temporary file could not be created, written, synced or renamed into place.
    #[error("cannot write the log {path}")]
    Write {
        /// The file that failed (the temporary file or the final path).
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
}

/// Why the log of a run could not be kept: any of the writer's operations failed. The processes
/// that write a log (the logger, the in-process runner) report this, with the cause as its source.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The log could not be created.
    #[error(transparent)]
    Create(#[from] LogCreateError),
    /// Records could not be appended.
    #[error(transparent)]
    Append(#[from] LogAppendError),
    /// The log could not be flushed or synced.
    #[error(transparent)]
    Flush(#[from] LogFlushError),
}

/// Why records could not be appended.
#[derive(Debug, thiserror::Error)]
pub enum LogAppendError {
    /// The write failed (disk full, I/O error); the log may end in a torn record.
    #[error("cannot append to the log {path}")]
    Write {
        /// The log file.
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
}

/// Why buffered records could not be handed to the kernel or made durable.
#[derive(Debug, thiserror::Error)]
pub enum LogFlushError {
    /// Writing the buffered bytes to the file failed.
    #[error("cannot flush the log {path}")]
    Flush {
        /// The log file.
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
    /// `fsync` failed: the bytes may not survive a power loss.
    #[error("cannot sync the log {path} to disk")]
    Sync {
        /// The log file.
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
}

/// An open log being written. Records go through a buffer; [`LogWriter::flush`] hands them to the
/// kernel (enough to survive a SIGKILL of the writer), [`LogWriter::sync`] to the disk (enough to
/// survive a power loss).
///
/// Dropping a writer flushes its buffer but ignores errors; call [`LogWriter::finish`] to see them.
#[derive(Debug)]
pub struct LogWriter {
    out: BufWriter<File>,
    path: PathBuf,
    bytes: u64,
}

impl LogWriter {
    /// Creates the log at `path` (and its parent directories) with `header`, replacing any file
    /// already there. The header is synced to disk before this returns.
    pub fn create(path: &Path, header: &LogHeader) -> Result<LogWriter, LogCreateError> {
        let head = encode_file_header(header).map_err(LogCreateError::EncodeHeader)?;
        let name = path.file_name().ok_or_else(|| LogCreateError::NotAFile {
            path: path.to_path_buf(),
        })?;
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        fs::create_dir_all(&dir).map_err(|source| LogCreateError::CreateDir {
            path: dir.clone(),
            source,
        })?;
        let mut tmp_name = std::ffi::OsString::from(".");
        tmp_name.push(name);
        tmp_name.push(format!(".{}.tmp", std::process::id()));
        let tmp = dir.join(tmp_name);
        let write_err = |p: &Path| {
            let p = p.to_path_buf();
            move |source| LogCreateError::Write { path: p, source }
        };
        let mut file = OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .open(&tmp)
            .map_err(write_err(&tmp))?;
        let placed = file
            .write_all(&head)
            .and_then(|()| file.sync_all())
            .and_then(|()| fs::rename(&tmp, path));
        if let Err(source) = placed {
            // Best effort: do not leave the temporary file behind.
            let _ = fs::remove_file(&tmp);
            return Err(LogCreateError::Write { path: tmp, source });
        }
        // Make the rename itself durable; a directory that cannot be synced (some file systems)
        // costs only durability of the name across a power loss, not correctness.
        if let Ok(d) = File::open(&dir) {
            let _ = d.sync_all();
        }
        Ok(LogWriter {
            out: BufWriter::with_capacity(BUFFER, file),
            path: path.to_path_buf(),
            bytes: head.len() as u64,
        })
    }

    /// Appends already-framed record bytes (from [`RecordEncoder::bytes`]).
    ///
    /// [`RecordEncoder::bytes`]: aeroloop_schemas::record::RecordEncoder::bytes
    pub fn append(&mut self, framed: &[u8]) -> Result<(), LogAppendError> {
        self.out
            .write_all(framed)
            .map_err(|source| LogAppendError::Write {
                path: self.path.clone(),
                source,
            })?;
        self.bytes += framed.len() as u64;
        Ok(())
    }

    /// Hands the buffered records to the kernel: after this returns, a SIGKILL of this process
    /// loses nothing appended before the call.
    pub fn flush(&mut self) -> Result<(), LogFlushError> {
        self.out.flush().map_err(|source| LogFlushError::Flush {
            path: self.path.clone(),
            source,
        })
    }

    /// Flushes and `fsync`s the data: after this returns, a power loss loses nothing appended
    /// before the call. Costs a disk round trip; the logger calls it rarely, not per frame.
    pub fn sync(&mut self) -> Result<(), LogFlushError> {
        self.flush()?;
        self.out
            .get_ref()
            .sync_data()
            .map_err(|source| LogFlushError::Sync {
                path: self.path.clone(),
                source,
            })
    }

    /// Flushes, syncs and closes the log.
    pub fn finish(mut self) -> Result<(), LogFlushError> {
        self.sync()
    }

    /// The log's path.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Bytes written so far, header included (buffered bytes count).
    #[must_use]
    pub fn bytes_written(&self) -> u64 {
        self.bytes
    }
}
