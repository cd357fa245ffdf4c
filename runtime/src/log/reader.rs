//! Reading a log record by record, tolerating a torn tail.
//!
//! Damage policy (what a reader does with bytes that are not an intact record):
//! - **Damage in the middle**: bytes that are not an intact record (a checksum that fails, an
//!   impossible or wrong length field) are skipped up to the next place where an intact record
//!   starts *and is followed by another intact record or the end of the file* — the reader
//!   resynchronises, so a damaged byte loses only the records it touches. The skipped range is
//!   listed in [`LogReader::damaged`] with its offset, length and reason. Two intact records in a
//!   row (each a known kind, a plausible length and a CRC-32 that holds) do not occur by chance in
//!   payload bytes, so the reader never invents records.
//! - **Torn tail**: bad bytes after which no intact record can be found end the readable log —
//!   only ever the real end of the file. Everything before them is yielded; [`LogReader::tail`]
//!   reports [`TailState::Torn`] with the offset, the reason and how many bytes follow (a crash
//!   leaves less than one record).
//! - **Undecodable record**: a record whose checksum holds but whose kind or payload this reader
//!   does not understand (a newer writer) is skipped by [`LogReader::records`] and listed in
//!   [`LogReader::damaged`]; [`LogReader::next_raw`] still yields it.
//!
//! - **Segments**: a log restarted mid-run (its logger lost and restarted in real time) goes on
//!   in `<log>.seg1`, `<log>.seg2`, … ([`segment_path`]), each a log of its own with the run's
//!   header. The reader reads them after the log as one run: a segment's end (clean, or torn
//!   where its logger was lost) is listed in [`LogReader::segments`], a segment of another run
//!   is refused.
//!
//! Nothing is skipped silently: the summary and the export carry the tail state and the damage list.
use aeroloop_schemas::record::{
    decode_file_header, decode_record, split_record, LogHeader, RawRecord, Record, RecordError,
    MAGIC, MAX_RECORD_PAYLOAD, RECORD_PREFIX, WALL_CLOCK_KIND,
};
use serde::Serialize;
use std::fs::File;
use std::io::{self, BufReader, Read, Seek, SeekFrom};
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
    /// A segment after the log belongs to another run.
    #[error(
        "{path} is not a segment of the log {log}: it is of run {found}, the log of run {expected}"
    )]
    ForeignSegment {
        /// The segment file.
        path: PathBuf,
        /// The log.
        log: PathBuf,
        /// The segment's run.
        found: String,
        /// The log's run.
        expected: String,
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

/// The file of segment `n` of the log at `path`: the log itself for 0, `<path>.seg<n>` after it
/// (what a restarted logger writes).
#[must_use]
pub fn segment_path(path: &Path, n: u32) -> PathBuf {
    if n == 0 {
        return path.to_path_buf();
    }
    let mut name = path.as_os_str().to_owned();
    name.push(format!(".seg{n}"));
    PathBuf::from(name)
}

/// How one segment of a log ended (every segment but the last: see [`LogReader::segments`]).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct SegmentEnd {
    /// The segment's file.
    pub path: PathBuf,
    /// How it ends: torn where its logger was lost while writing, or clean.
    pub tail: TailState,
}

/// Bytes in the middle of the log that were skipped.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Damage {
    /// The segment they are in (0: the log itself, [`segment_path`]).
    pub segment: u32,
    /// Offset of the first skipped byte.
    pub offset: u64,
    /// How many bytes were skipped (up to the next intact record).
    pub skipped_bytes: u64,
    /// Why they were skipped.
    pub reason: String,
}

/// One decoded record and where it starts in the file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogEntry {
    /// The segment it is in (0: the log itself, [`segment_path`]).
    pub segment: u32,
    /// Offset of the record's frame in the segment's file.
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
    /// Not an intact record.
    Bad { error: RecordError },
}

/// How much is read at a time while looking for the next intact record after damage.
const RESYNC_CHUNK: usize = 1 << 20;

/// The framed length of an intact record starting at `at` in `buf`, if one does: a known kind, a
/// plausible length and a checksum that holds (the kind is checked first: it rules out almost
/// every offset before any checksum is computed).
fn intact_at(buf: &[u8], at: usize) -> Option<usize> {
    let b = buf.get(at..)?;
    if b.len() < RECORD_PREFIX {
        return None;
    }
    let kind = u16::from_le_bytes([b[8], b[9]]);
    if !((1..=8).contains(&kind) || kind == WALL_CLOCK_KIND) {
        return None;
    }
    let raw = split_record(b).ok()?;
    Some(RECORD_PREFIX + raw.payload.len())
}

/// A log opened for reading: the header is decoded, records follow on demand.
#[derive(Debug)]
pub struct LogReader {
    path: PathBuf,
    /// The segment being read ([`segment_path`]) and its file.
    segment: u32,
    current: PathBuf,
    /// How the segments before it ended.
    ended: Vec<SegmentEnd>,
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

/// Opens the log file at `path` and decodes its header: the header, the file positioned after
/// it, the file's length and the header's length.
fn open_file(path: &Path) -> Result<(LogHeader, BufReader<File>, u64, u64), LogReadError> {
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
    Ok((header, input, file_len, used as u64))
}

impl LogReader {
    /// Opens the log at `path` and decodes its header.
    pub fn open(path: &Path) -> Result<LogReader, LogReadError> {
        let (header, input, file_len, used) = open_file(path)?;
        Ok(LogReader {
            path: path.to_path_buf(),
            segment: 0,
            current: path.to_path_buf(),
            ended: Vec::new(),
            header,
            input,
            file_len,
            offset: used,
            buf: Vec::with_capacity(RECORD_PREFIX + MAX_RECORD_PAYLOAD),
            tail: None,
            damaged: Vec::new(),
        })
    }

    /// The segments read to their end before the one being read, with how each ended; empty for
    /// a log of one segment (as every lockstep log).
    #[must_use]
    pub fn segments(&self) -> &[SegmentEnd] {
        &self.ended
    }

    /// The segment being read (0: the log itself).
    #[must_use]
    pub fn segment(&self) -> u32 {
        self.segment
    }

    /// At the end of a segment (`self.tail` set): goes on with the next one, if there is one.
    fn next_segment(&mut self) -> Result<bool, LogReadError> {
        let next = segment_path(&self.path, self.segment + 1);
        if !next.exists() {
            return Ok(false);
        }
        let (header, input, file_len, used) = open_file(&next)?;
        if header.provenance.run_id != self.header.provenance.run_id {
            return Err(LogReadError::ForeignSegment {
                path: next,
                log: self.path.clone(),
                found: header.provenance.run_id,
                expected: self.header.provenance.run_id.clone(),
            });
        }
        let tail = self.tail.take().unwrap_or(TailState::Clean);
        self.ended.push(SegmentEnd {
            path: std::mem::replace(&mut self.current, next),
            tail,
        });
        self.segment += 1;
        self.input = input;
        self.file_len = file_len;
        self.offset = used;
        Ok(true)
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
            path: this.current.clone(),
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
            });
        }
        let len = u32::from_le_bytes([self.buf[0], self.buf[1], self.buf[2], self.buf[3]]) as usize;
        if len > MAX_RECORD_PAYLOAD {
            return Ok(Frame::Bad {
                error: RecordError::TooLong(len),
            });
        }
        self.buf.resize(RECORD_PREFIX + len, 0);
        let got = read_full(&mut self.input, &mut self.buf[RECORD_PREFIX..])
            .map_err(|e| io_err(self, e))?;
        self.buf.truncate(RECORD_PREFIX + got);
        Ok(match split_record(&self.buf) {
            Ok(_) => Frame::Intact,
            Err(error) => Frame::Bad { error },
        })
    }

    fn seek_to(&mut self, at: u64) -> Result<(), LogReadError> {
        self.input
            .seek(SeekFrom::Start(at))
            .map(|_| ())
            .map_err(|source| LogReadError::Read {
                path: self.current.clone(),
                offset: at,
                source,
            })
    }

    /// The first offset at or after `from` where an intact record starts that is followed by
    /// another intact record or by the end of the file; `None` when there is none.
    fn resync(&mut self, from: u64) -> Result<Option<u64>, LogReadError> {
        let frame = RECORD_PREFIX + MAX_RECORD_PAYLOAD;
        let mut chunk = Vec::new();
        let mut start = from;
        while start < self.file_len {
            self.seek_to(start)?;
            // Room for two whole records after the chunk's last candidate offset.
            chunk.resize(RESYNC_CHUNK + 2 * frame, 0);
            let got =
                read_full(&mut self.input, &mut chunk).map_err(|source| LogReadError::Read {
                    path: self.current.clone(),
                    offset: start,
                    source,
                })?;
            chunk.truncate(got);
            let at_eof = start + got as u64 >= self.file_len;
            for i in 0..got.min(RESYNC_CHUNK) {
                let Some(len) = intact_at(&chunk, i) else {
                    continue;
                };
                let next = i + len;
                let ends_file = at_eof && next == got;
                if ends_file || intact_at(&chunk, next).is_some() {
                    return Ok(Some(start + i as u64));
                }
            }
            start += RESYNC_CHUNK as u64;
        }
        Ok(None)
    }

    fn torn(&mut self, offset: u64, error: &RecordError) {
        self.tail = Some(TailState::Torn {
            offset,
            reason: error.to_string(),
            trailing_bytes: self.file_len.saturating_sub(offset),
        });
    }

    /// The next intact record, undecoded; `Ok(None)` at the end of the readable log (then
    /// [`LogReader::tail`] says how it ends). The end of a segment is not the end of the log
    /// when another segment follows.
    pub fn next_raw(&mut self) -> Result<Option<RawEntry<'_>>, LogReadError> {
        loop {
            if self.tail.is_some() {
                if self.next_segment()? {
                    continue;
                }
                return Ok(None);
            }
            match self.read_frame()? {
                Frame::End => {
                    self.tail = Some(TailState::Clean);
                    continue;
                }
                Frame::Intact => {}
                Frame::Bad { error } => {
                    let bad_at = self.offset;
                    let Some(at) = self.resync(bad_at + 1)? else {
                        self.torn(bad_at, &error);
                        continue;
                    };
                    self.damaged.push(Damage {
                        segment: self.segment,
                        offset: bad_at,
                        skipped_bytes: at - bad_at,
                        reason: format!("{error}; the next intact record is at byte {at}"),
                    });
                    self.offset = at;
                    self.seek_to(at)?;
                    if !matches!(self.read_frame()?, Frame::Intact) {
                        // resync checked this record; reading it again cannot fail but by I/O.
                        self.torn(at, &error);
                        continue;
                    }
                }
            }
            let offset = self.offset;
            self.offset += self.buf.len() as u64;
            let framed = &self.buf[..];
            // read_frame checked this frame; split it again to borrow the payload.
            return match split_record(framed) {
                Ok(raw) => Ok(Some(RawEntry {
                    offset,
                    raw,
                    framed,
                })),
                Err(_) => Ok(None),
            };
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
            let (offset, framed_len, decoded) = match self.reader.next_raw() {
                Err(e) => {
                    // The position in the file is unknown after an I/O error: stop here.
                    self.failed = true;
                    return Some(Err(e));
                }
                Ok(None) => return None,
                Ok(Some(e)) => (e.offset, e.framed.len() as u64, decode_record(&e.raw)),
            };
            match decoded {
                Ok(record) => {
                    return Some(Ok(LogEntry {
                        segment: self.reader.segment,
                        offset,
                        record,
                    }))
                }
                Err(err) => self.reader.damaged.push(Damage {
                    segment: self.reader.segment,
                    offset,
                    skipped_bytes: framed_len,
                    reason: err.to_string(),
                }),
            }
        }
    }
}
