//! Reading the daemon's log back, complete or cut short.
//!
//! A daemon killed with SIGKILL leaves a file without its last chunk's end,
//! summary and footer. [`LogFile::for_each_record`] reads the records with
//! mcap's linear reader until the first record that does not read (the
//! truncation), keeps every complete chunk's messages and says how far it
//! got ([`Recovery`]); on a complete file it reads everything. This is the
//! recovery of the issue: `bbr replay` on a cut file replays what it
//! recovers and says so.

use super::header::{HEADER_METADATA, LogHeader, STATS_METADATA};
use super::messages::{DecodeError, Fields, TOPICS, TickParts};
use super::verify::{BadChunk, FileCounts, Recovery};
use bbr_robot::loop_record::LoopRecord;
use mcap::records::Record;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// A log that cannot be read; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file cannot be read.
    #[error("cannot read the log {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not an MCAP file, or its start is damaged.
    #[error("{path} is not a readable MCAP file: {message}")]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// What the reader said.
        message: String,
    },
    /// The file has no `bbr.header` metadata before its first chunk (not a
    /// daemon log, or cut before its header).
    #[error("{path} has no bbr.header metadata record (not a bbr daemon log?)")]
    NoHeader {
        /// The file.
        path: PathBuf,
    },
    /// The header metadata is incomplete or invalid.
    #[error("{path}: {source}")]
    Header {
        /// The file.
        path: PathBuf,
        /// The key and what is wrong.
        source: super::header::HeaderError,
    },
    /// A message does not decode.
    #[error("{path}: {source}")]
    Message {
        /// The file.
        path: PathBuf,
        /// The topic, tick and field.
        source: DecodeError,
    },
    /// A message is on a channel that was never defined, or a tick lacks
    /// one of its messages.
    #[error("{path}: {message}")]
    Structure {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

impl Recovery {
    /// Why this read is not the whole log (empty: it is): see
    /// [`super::verify::problems`].
    pub fn problems(&self) -> Vec<String> {
        super::verify::problems(self)
    }
}

/// A log file in memory, its header read.
#[derive(Debug)]
pub struct LogFile {
    path: PathBuf,
    bytes: Vec<u8>,
    header: LogHeader,
}

impl LogFile {
    /// Reads the file and its header.
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        let bytes = std::fs::read(path).map_err(|source| ReadError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_bytes(path, bytes)
    }

    /// A log from its bytes; `path` names it in errors.
    pub fn from_bytes(path: &Path, bytes: Vec<u8>) -> Result<Self, ReadError> {
        let path = path.to_path_buf();
        let reader = mcap::read::LinearReader::new_with_options(
            &bytes,
            mcap::read::Options::IgnoreEndMagic.into(),
        )
        .map_err(|e| ReadError::NotMcap {
            path: path.clone(),
            message: e.to_string(),
        })?;
        let mut header = None;
        for rec in reader {
            match rec {
                Ok(Record::Metadata(m)) if m.name == HEADER_METADATA => {
                    header = Some(LogHeader::from_metadata(&m.metadata).map_err(|source| {
                        ReadError::Header {
                            path: path.clone(),
                            source,
                        }
                    })?);
                    break;
                }
                Ok(Record::Header(_) | Record::Metadata(_)) => {}
                Ok(_) => break,
                Err(e) => {
                    // Not even the MCAP header reads: not an MCAP file.
                    if bytes.len() < 8 || !bytes.starts_with(mcap::MAGIC) {
                        return Err(ReadError::NotMcap {
                            path,
                            message: e.to_string(),
                        });
                    }
                    break;
                }
            }
        }
        let header = header.ok_or_else(|| ReadError::NoHeader { path: path.clone() })?;
        Ok(Self {
            path,
            bytes,
            header,
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The header.
    pub fn header(&self) -> &LogHeader {
        &self.header
    }

    /// UTC at the loop's zero \[ns since 1970\] of a wall-clock log: its
    /// first message's log time less the tick's time in it (none for a
    /// simulated run, or a log without messages).
    pub fn loop_zero_utc_ns(&self) -> Option<u64> {
        if self.header.clock != super::header::LogClock::Wall {
            return None;
        }
        let (log_time, data) = self.first_message()?;
        let v: serde_json::Value = serde_json::from_slice(&data).ok()?;
        let ts = v.get("timestamp")?;
        let t_ns = ts.get("sec")?.as_u64()? * 1_000_000_000 + ts.get("nsec")?.as_u64()?;
        log_time.checked_sub(t_ns)
    }

    /// The first message of the first chunk that reads: its log time and
    /// data (chunks read as in [`Self::for_each_record`], bounded).
    fn first_message(&self) -> Option<(u64, Vec<u8>)> {
        let reader = mcap::read::LinearReader::new_with_options(
            &self.bytes,
            mcap::read::Options::IgnoreEndMagic.into(),
        )
        .ok()?;
        for rec in reader {
            let Record::Chunk { header, data } = rec.ok()? else {
                continue;
            };
            let Ok(records) = super::chunk::records(&header, &data) else {
                continue;
            };
            let first = records.into_iter().find_map(|r| match r {
                Record::Message { header, data } => Some((header.log_time, data.into_owned())),
                _ => None,
            });
            if first.is_some() {
                return first;
            }
        }
        None
    }

    /// Calls `on_record` with every tick's record, in the file's order,
    /// from the chunks that read; says how far it got and what it skipped.
    ///
    /// A complete file is read by its summary's chunk index, so that a
    /// chunk that does not read (its CRC, its compression) is skipped and
    /// the chunks after it are still read; the file's own counts
    /// ([`FileCounts`]) are kept beside what was read for
    /// [`super::verify::problems`]. A file cut short (or whose summary does
    /// not read) is read record by record: a bad chunk is skipped, and the
    /// read stops at the first record that does not parse (the cut).
    pub fn for_each_record(
        &self,
        mut on_record: impl FnMut(&LoopRecord),
    ) -> Result<Recovery, ReadError> {
        let bytes = &self.bytes;
        let mut ticks = Ticks {
            path: &self.path,
            channels: HashMap::new(),
            current: None,
            rec: Recovery {
                complete: mcap::read::footer(bytes).is_ok() && bytes.ends_with(mcap::MAGIC),
                file_bytes: bytes.len() as u64,
                ..Recovery::default()
            },
            messages: Vec::new(),
        };
        let summary = if ticks.rec.complete {
            match mcap::Summary::read(bytes) {
                Ok(s) => s,
                Err(e) => {
                    ticks.rec.summary_error = Some(e.to_string());
                    None
                }
            }
        } else {
            None
        };
        match summary {
            Some(s) if !s.chunk_indexes.is_empty() => {
                ticks.rec.in_file = Some(FileCounts::read(bytes, &s));
                ticks.rec.end_stats = s
                    .metadata_indexes
                    .iter()
                    .filter(|i| i.name == STATS_METADATA)
                    .find_map(|i| mcap::read::metadata(bytes, i).ok())
                    .map(|m| m.metadata);
                for (id, c) in &s.channels {
                    ticks.define(*id, &c.topic);
                }
                let mut indexes = s.chunk_indexes.clone();
                indexes.sort_by_key(|i| i.chunk_start_offset);
                for (k, index) in indexes.iter().enumerate() {
                    let offset = Some(index.chunk_start_offset);
                    match chunk_at(bytes, index) {
                        Ok((header, data)) => {
                            ticks.chunk(k as u64, offset, header, data, &mut on_record)?;
                        }
                        Err(reason) => ticks.rec.bad_chunks.push(BadChunk {
                            index: k as u64,
                            offset,
                            reason,
                        }),
                    }
                }
            }
            other => {
                if let Some(s) = &other {
                    ticks.rec.in_file = Some(FileCounts::read(bytes, s));
                }
                self.read_linearly(&mut ticks, &mut on_record)?;
            }
        }
        Ok(ticks.rec)
    }

    /// Reads record by record, from the start, as far as the records parse.
    fn read_linearly(
        &self,
        ticks: &mut Ticks<'_>,
        on_record: &mut dyn FnMut(&LoopRecord),
    ) -> Result<(), ReadError> {
        let mut reader = mcap::read::LinearReader::new_with_options(
            &self.bytes,
            mcap::read::Options::IgnoreEndMagic.into(),
        )
        .map_err(|e| ReadError::NotMcap {
            path: self.path.clone(),
            message: e.to_string(),
        })?;
        let mut k = 0u64;
        loop {
            let record = match reader.next() {
                None => break,
                Some(Ok(r)) => r,
                Some(Err(e)) => {
                    ticks.rec.stopped_by = Some(e.to_string());
                    break;
                }
            };
            match record {
                Record::Channel(c) => ticks.define(c.id, &c.topic),
                Record::Metadata(m) if m.name == STATS_METADATA => {
                    ticks.rec.end_stats = Some(m.metadata);
                }
                Record::DataEnd(_) => break,
                Record::Chunk { header, data } => {
                    ticks.chunk(k, None, header, &data, on_record)?;
                    k += 1;
                }
                _ => {}
            }
        }
        Ok(())
    }
}

/// The chunk record that `index` points at, parsed (not decompressed).
fn chunk_at<'a>(
    bytes: &'a [u8],
    index: &mcap::records::ChunkIndex,
) -> Result<(mcap::records::ChunkHeader, &'a [u8]), String> {
    let start = usize::try_from(index.chunk_start_offset).map_err(|e| e.to_string())?;
    let end = usize::try_from(index.chunk_start_offset.saturating_add(index.chunk_length))
        .map_err(|e| e.to_string())?;
    // The opcode and the record's length come before its body.
    let body = bytes
        .get(start.saturating_add(9)..end)
        .filter(|_| bytes.get(start) == Some(&mcap::records::op::CHUNK))
        .ok_or_else(|| "the chunk index points outside the file or at no chunk".to_string())?;
    match mcap::parse_record(mcap::records::op::CHUNK, body) {
        Ok(Record::Chunk {
            header,
            data: std::borrow::Cow::Borrowed(data),
        }) => Ok((header, data)),
        Ok(_) => Err("the chunk index points at no chunk".to_string()),
        Err(e) => Err(e.to_string()),
    }
}

/// The records being rebuilt from a file's chunks.
struct Ticks<'a> {
    path: &'a Path,
    /// Channel id → index in TOPICS (None: a channel of another kind, such
    /// as the 3D view's) and its topic.
    channels: HashMap<u16, (Option<usize>, String)>,
    current: Option<(u64, TickParts)>,
    rec: Recovery,
    /// The messages of the chunk being read.
    messages: Vec<(mcap::records::MessageHeader, Vec<u8>)>,
}

impl Ticks<'_> {
    fn define(&mut self, id: u16, topic: &str) {
        self.channels.insert(
            id,
            (TOPICS.iter().position(|t| *t == topic), topic.to_string()),
        );
    }

    fn structure(&self, message: String) -> ReadError {
        ReadError::Structure {
            path: self.path.to_path_buf(),
            message,
        }
    }

    fn finish_tick(&mut self, on_record: &mut dyn FnMut(&LoopRecord)) -> Result<(), ReadError> {
        if let Some((tick, parts)) = self.current.take() {
            let r = parts.finish(tick).map_err(|missing| {
                self.structure(format!("tick {tick} has no {missing} message"))
            })?;
            self.rec.records += 1;
            self.rec.first_t_ns.get_or_insert(r.t_ns);
            self.rec.last_t_ns = Some(r.t_ns);
            on_record(&r);
        }
        Ok(())
    }

    /// Chunk `k` (at `offset`): its ticks whole, or, when it does not
    /// decompress or fails its CRC, none of them (counted as a bad chunk).
    fn chunk(
        &mut self,
        k: u64,
        offset: Option<u64>,
        header: mcap::records::ChunkHeader,
        data: &[u8],
        on_record: &mut dyn FnMut(&LoopRecord),
    ) -> Result<(), ReadError> {
        self.messages.clear();
        let bad = |reason: String, rec: &mut Recovery| {
            rec.bad_chunks.push(BadChunk {
                index: k,
                offset,
                reason,
            });
        };
        let records = match super::chunk::records(&header, data) {
            Ok(r) => r,
            Err(reason) => {
                bad(reason, &mut self.rec);
                return Ok(());
            }
        };
        for r in records {
            match r {
                Record::Channel(c) => self.define(c.id, &c.topic),
                Record::Message { header, data } => {
                    self.messages.push((header, data.into_owned()));
                }
                _ => {}
            }
        }
        self.rec.chunks += 1;
        let messages = std::mem::take(&mut self.messages);
        for (h, data) in &messages {
            self.rec.messages += 1;
            let (index, topic) = self.channels.get(&h.channel_id).ok_or_else(|| {
                self.structure(format!(
                    "a message (sequence {}) on channel {} that was never defined",
                    h.sequence, h.channel_id
                ))
            })?;
            *self
                .rec
                .messages_per_topic
                .entry(topic.clone())
                .or_default() += 1;
            // The 3D view's messages are not part of a tick's record.
            let Some(index) = *index else { continue };
            let topic = TOPICS[index];
            let value: serde_json::Value = serde_json::from_slice(data).map_err(|e| {
                self.structure(format!(
                    "a {topic} message (sequence {}) is not JSON: {e}",
                    h.sequence
                ))
            })?;
            let message = |source| ReadError::Message {
                path: self.path.to_path_buf(),
                source,
            };
            let fields = Fields::new(topic, u64::from(h.sequence), &value).map_err(message)?;
            let tick = fields.tick();
            if self.current.as_ref().is_some_and(|(t, _)| *t != tick) {
                self.finish_tick(on_record)?;
            }
            let (_, parts) = self
                .current
                .get_or_insert_with(|| (tick, TickParts::default()));
            parts
                .add(index, h.log_time, &fields)
                .map_err(|source| ReadError::Message {
                    path: self.path.to_path_buf(),
                    source,
                })?;
        }
        self.messages = messages;
        // Every chunk holds whole ticks (the writer ends chunks between
        // records only).
        self.finish_tick(on_record)
    }
}

/// What [`write_recovered`] can fail on.
#[derive(Debug, thiserror::Error)]
pub enum RecoverError {
    /// The input does not read.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// The output cannot be written.
    #[error(transparent)]
    Write(#[from] super::LogError),
    /// The output is the input (the same file, by its device and inode:
    /// the same path, a link or a symbolic link to it).
    #[error("refusing to write the recovered log to {output}: it is the log being read, {input}")]
    SameFile {
        /// The log read.
        input: PathBuf,
        /// The output asked for.
        output: PathBuf,
    },
}

/// Whether `a` and `b` are the same existing file (device and inode).
fn same_file(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

/// Writes what `log` holds (every record of the chunks that read, see
/// [`LogFile::for_each_record`]: a bad chunk is skipped, the chunks after
/// it kept) to a new, complete log at `out`: the same header, the same
/// messages (the encoding is deterministic), a summary and a footer, so
/// that indexed readers open it. The end metadata's `dropped` is the last
/// record's `log_dropped`. Refuses an `out` that is the log's own file.
pub fn write_recovered(log: &LogFile, out: &Path) -> Result<Recovery, RecoverError> {
    if same_file(log.path(), out) {
        return Err(RecoverError::SameFile {
            input: log.path().to_path_buf(),
            output: out.to_path_buf(),
        });
    }
    let mut writer = super::LogWriter::create(out, log.header(), false)?;
    if let Some(zero) = log.loop_zero_utc_ns() {
        writer.set_loop_zero_utc_ns(zero);
    }
    let mut error = None;
    let mut dropped = 0;
    let recovery = log.for_each_record(|r| {
        dropped = r.log_dropped;
        if error.is_none()
            && let Err(e) = writer.write(r)
        {
            error = Some(e);
        }
    })?;
    if let Some(e) = error {
        return Err(e.into());
    }
    writer.finish(dropped)?;
    Ok(recovery)
}
