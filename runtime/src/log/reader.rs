//! Reading a log record by record, tolerating a torn tail.
//!
//! Damage policy (what a reader does with bytes that are not an intact record):
//! - **Torn tail**: a record that is truncated, whose length field is impossible, or whose
//!   checksum fails with no intact record right after it, ends the readable log. Everything before
//!   it is yielded; [`LogReader::tail`] reports [`TailState::Torn`] with its offset, the reason and
//!   how many bytes follow (a crash leaves less than one record; much more means corruption).
//! - **Damage in the middle**: a record whose checksum fails but whose length leads to an intact
//!   record is skipped, and listed in [`LogReader::damaged`]; reading goes on with the next one.
//!   Only one bad record is bridged this way: two in a row end the log as a torn tail, because a
//!   corrupt length field would otherwise make the reader invent records out of payload bytes.
//! - **Undecodable record**: a record whose checksum holds but whose kind or payload this reader
//!   does not understand (a newer writer) is skipped by [`LogReader::records`] and listed in
//!   [`LogReader::damaged`]; [`LogReader::next_raw`] still yields it.
//!
//! Nothing is skipped silently: the summary and the export carry the tail state and the damage list.
use aeroloop_schemas::record::{
    decode_file_header, decode_record, split_record, LogHeader, RawRecord, Record, RecordError,
    MAGIC, MAX_RECORD_PAYLOAD, RECORD_PREFIX,
};
use serde::Serialize;
use std::fs::File;
use std::io::{self, BufReader, Read};
use std::path::{Path, PathBuf};

/// Largest header this reader accepts (a scenario's text is a few kilobytes); bounds a corrupt
/// length field.
const MAX_HEADER_LEN: usize = 16 * 1024 * 1024;

/// Why a log could not be opened or read.
#[derive(Debug, thiserror::Error)]
pub enum LogReadError {
    /// The file could not be opened.
    #[error("cannot open the log {path}: {source}")]
    Open {
        /// The log file.
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
    /// The file does not start with the log magic: it is not an aeroloop log.
    #[error("{path} is not an aeroloop log (bad magic)")]
    BadMagic {
        /// The file.
        path: PathBuf,
    },
    /// The header is truncated, fails its checksum, does not decode or has an unknown version.
    #[error("the header of the log {path} is unreadable: {source}")]
    Header {
        /// The log file.
        path: PathBuf,
        /// What is wrong with it.
        source: RecordError,
    },
    /// Reading failed with an I/O error (not an end of file, which is a torn tail).
    #[error("cannot read the log {path} at byte {offset}: {source}")]
    Read {
        /// The log file.
        path: PathBuf,
        /// Offset of the record being read.
        offset: u64,
        /// The I/O error.
        source: io::Error,
    },
}

/// How the log ends.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case", tag = "state")]
pub enum TailState {
    /// The last record is intact and the file ends right after it.
    Clean,
    /// The log ends in bytes that are not an intact record (a crash while writing, or damage).
    Torn {
        /// Offset of the first byte not read as a record.
        offset: u64,
        /// Why those bytes are not a record.
        reason: String,
        /// Bytes from `offset` to the end of the file.
        trailing_bytes: u64,
    },
}

impl TailState {
    /// Whether the log ends cleanly.
    #[must_use]
    pub fn is_clean(&self) -> bool {
        matches!(self, TailState::Clean)
    }
}

impl core::fmt::Display for TailState {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            TailState::Clean => f.write_str("clean"),
            TailState::Torn {
                offset,
                reason,
                trailing_bytes,
            } => write!(
                f,
                "torn at byte {offset} ({trailing_bytes} bytes dropped): {reason}"
            ),
        }
    }
}

/// A record in the middle of the log that was skipped.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Damage {
    /// Offset of the skipped record.
    pub offset: u64,
    /// Why it was skipped.
    pub reason: String,
}

/// One decoded record and where it starts in the file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogEntry {
    /// Offset of the record's frame in the file.
    pub offset: u64,
    /// The record.
    pub record: Record,
}

/// One intact framed record, borrowed from the reader's buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RawEntry<'a> {
    /// Offset of the record's frame in the file.
    pub offset: u64,
    /// The record's kind and payload.
    pub raw: RawRecord<'a>,
    /// The whole framed record as stored (prefix and payload).
    pub framed: &'a [u8],
}

/// What the next bytes of the file are.
enum Frame {
    /// End of file exactly at a record boundary.
    End,
    /// An intact record of this framed length is in `buf`.
    Intact,
    /// Not an intact record; `skippable` is set when the length field is plausible and the whole
    /// frame was read (only its checksum fails).
    Bad { error: RecordError, skippable: bool },
}

/// A log opened for reading: the header is decoded, records follow on demand.
#[derive(Debug)]
pub struct LogReader {
    path: PathBuf,
    header: LogHeader,
    input: BufReader<File>,
    file_len: u64,
    /// Offset of the next unread byte.
    offset: u64,
    buf: Vec<u8>,
    tail: Option<TailState>,
    damaged: Vec<Damage>,
}

/// Reads up to `buf.len()` bytes; fewer only at end of file.
fn read_full(input: &mut impl Read, buf: &mut [u8]) -> io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match input.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(got)
}

impl LogReader {
    /// Opens the log at `path` and decodes its header.
    pub fn open(path: &Path) -> Result<LogReader, LogReadError> {
        let file = File::open(path).map_err(|source| LogReadError::Open {
            path: path.to_path_buf(),
            source,
        })?;
        let file_len = file.metadata().map(|m| m.len()).unwrap_or(0);
        let mut input = BufReader::with_capacity(64 * 1024, file);
        let read_err = |source| LogReadError::Read {
            path: path.to_path_buf(),
            offset: 0,
            source,
        };
        let mut head = vec![0u8; 16];
        let got = read_full(&mut input, &mut head).map_err(read_err)?;
        let n = got.min(MAGIC.len());
        if head[..n] != MAGIC[..n] || got == 0 {
            return Err(LogReadError::BadMagic {
                path: path.to_path_buf(),
            });
        }
        let header_err = |source| LogReadError::Header {
            path: path.to_path_buf(),
            source,
        };
        if got < 16 {
            return Err(header_err(RecordError::Truncated {
                needed: 16,
                available: got,
            }));
        }
        let len = u32::from_le_bytes([head[8], head[9], head[10], head[11]]) as usize;
        if len > MAX_HEADER_LEN {
            return Err(header_err(RecordError::TooLong(len)));
        }
        head.resize(16 + len, 0);
        let got = read_full(&mut input, &mut head[16..]).map_err(read_err)?;
        head.truncate(16 + got);
        let (header, used) = decode_file_header(&head).map_err(header_err)?;
        Ok(LogReader {
            path: path.to_path_buf(),
            header,
            input,
            file_len,
            offset: used as u64,
            buf: Vec::with_capacity(RECORD_PREFIX + MAX_RECORD_PAYLOAD),
            tail: None,
            damaged: Vec::new(),
        })
    }

    /// The log's header.
    #[must_use]
    pub fn header(&self) -> &LogHeader {
        &self.header
    }

    /// The log's path.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// How the log ends; `None` until reading has reached the end.
    #[must_use]
    pub fn tail(&self) -> Option<&TailState> {
        self.tail.as_ref()
    }

    /// Records skipped so far in the middle of the log (see the module's damage policy).
    #[must_use]
    pub fn damaged(&self) -> &[Damage] {
        &self.damaged
    }

    /// Reads the next frame into `buf`, starting at `self.offset` (not advanced here).
    fn read_frame(&mut self) -> Result<Frame, LogReadError> {
        let io_err = |this: &Self, source| LogReadError::Read {
            path: this.path.clone(),
            offset: this.offset,
            source,
        };
        self.buf.clear();
        self.buf.resize(RECORD_PREFIX, 0);
        let got = read_full(&mut self.input, &mut self.buf).map_err(|e| io_err(self, e))?;
        if got == 0 {
            return Ok(Frame::End);
        }
        if got < RECORD_PREFIX {
            self.buf.truncate(got);
            return Ok(Frame::Bad {
                error: RecordError::Truncated {
                    needed: RECORD_PREFIX,
                    available: got,
                },
                skippable: false,
            });
        }
        let len = u32::from_le_bytes([self.buf[0], self.buf[1], self.buf[2], self.buf[3]]) as usize;
        if len > MAX_RECORD_PAYLOAD {
            return Ok(Frame::Bad {
                error: RecordError::TooLong(len),
                skippable: false,
            });
        }
        self.buf.resize(RECORD_PREFIX + len, 0);
        let got = read_full(&mut self.input, &mut self.buf[RECORD_PREFIX..])
            .map_err(|e| io_err(self, e))?;
        self.buf.truncate(RECORD_PREFIX + got);
        Ok(match split_record(&self.buf) {
            Ok(_) => Frame::Intact,
            Err(error) => {
                let skippable = matches!(error, RecordError::Checksum { .. });
                Frame::Bad { error, skippable }
            }
        })
    }

    fn torn(&mut self, offset: u64, error: &RecordError) {
        self.tail = Some(TailState::Torn {
            offset,
            reason: error.to_string(),
            trailing_bytes: self.file_len.saturating_sub(offset),
        });
    }

    /// The next intact record, undecoded; `Ok(None)` at the end of the readable log (then
    /// [`LogReader::tail`] says how it ends).
    pub fn next_raw(&mut self) -> Result<Option<RawEntry<'_>>, LogReadError> {
        if self.tail.is_some() {
            return Ok(None);
        }
        match self.read_frame()? {
            Frame::End => {
                self.tail = Some(TailState::Clean);
                return Ok(None);
            }
            Frame::Intact => {}
            Frame::Bad { error, skippable } => {
                let bad_at = self.offset;
                if !skippable {
                    self.torn(bad_at, &error);
                    return Ok(None);
                }
                self.offset += self.buf.len() as u64;
                match self.read_frame()? {
                    Frame::Intact => self.damaged.push(Damage {
                        offset: bad_at,
                        reason: error.to_string(),
                    }),
                    Frame::End | Frame::Bad { .. } => {
                        self.torn(bad_at, &error);
                        return Ok(None);
                    }
                }
            }
        }
        let offset = self.offset;
        self.offset += self.buf.len() as u64;
        let framed = &self.buf[..];
        // read_frame checked this frame; split it again to borrow the payload.
        match split_record(framed) {
            Ok(raw) => Ok(Some(RawEntry {
                offset,
                raw,
                framed,
            })),
            Err(_) => Ok(None),
        }
    }

    /// Iterates over the decoded records from the current position to the end.
    pub fn records(&mut self) -> Records<'_> {
        Records {
            reader: self,
            failed: false,
        }
    }

    /// The framed bytes of every intact record that is not a wall-clock record, from the current
    /// position to the end, concatenated. Two lockstep runs of one scenario and seed give equal
    /// bytes; compare the headers' `seed` and `scenario_text` separately (the provenance differs).
    pub fn deterministic_bytes(&mut self) -> Result<Vec<u8>, LogReadError> {
        let mut out = Vec::new();
        while let Some(e) = self.next_raw()? {
            if !e.raw.is_wall_clock() {
                out.extend_from_slice(e.framed);
            }
        }
        Ok(out)
    }

    /// Reads to the end and returns how the log ends (records are decoded and dropped).
    pub fn read_to_end(&mut self) -> Result<TailState, LogReadError> {
        for e in self.records() {
            e?;
        }
        Ok(self.tail.clone().unwrap_or(TailState::Clean))
    }
}

/// Iterator over a log's decoded records; see [`LogReader::records`]. Records that pass their
/// checksum but do not decode are skipped and listed in [`LogReader::damaged`].
#[derive(Debug)]
pub struct Records<'r> {
    reader: &'r mut LogReader,
    failed: bool,
}

impl Iterator for Records<'_> {
    type Item = Result<LogEntry, LogReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        loop {
            let (offset, decoded) = match self.reader.next_raw() {
                Err(e) => {
                    // The position in the file is unknown after an I/O error: stop here.
                    self.failed = true;
                    return Some(Err(e));
                }
                Ok(None) => return None,
                Ok(Some(e)) => (e.offset, decode_record(&e.raw)),
            };
            match decoded {
                Ok(record) => return Some(Ok(LogEntry { offset, record })),
                Err(err) => self.reader.damaged.push(Damage {
                    offset,
                    reason: err.to_string(),
                }),
            }
        }
    }
}
