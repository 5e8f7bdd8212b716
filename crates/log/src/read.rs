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
use bbr_robot::loop_record::LoopRecord;
use mcap::records::Record;
use std::collections::{BTreeMap, HashMap};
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

/// How much of a log was read.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Recovery {
    /// Whether the file is complete (footer and end magic present).
    pub complete: bool,
    /// Chunks read whole.
    pub chunks: u64,
    /// Messages in them.
    pub messages: u64,
    /// Records (ticks) rebuilt.
    pub records: u64,
    /// The first and last record's time \[ns\].
    pub first_t_ns: Option<u64>,
    /// See `first_t_ns`.
    pub last_t_ns: Option<u64>,
    /// Why reading stopped before the data's end, on a cut file (the
    /// reader's error at the truncation).
    pub stopped_by: Option<String>,
    /// The file's size \[bytes\].
    pub file_bytes: u64,
    /// The end metadata (`bbr.log_stats`: records, dropped, messages per
    /// topic), on a complete file.
    pub end_stats: Option<BTreeMap<String, String>>,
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
        let m = mcap::MessageStream::new_with_options(
            &self.bytes,
            mcap::read::Options::IgnoreEndMagic.into(),
        )
        .ok()?
        .next()?
        .ok()?;
        let v: serde_json::Value = serde_json::from_slice(&m.data).ok()?;
        let ts = v.get("timestamp")?;
        let t_ns = ts.get("sec")?.as_u64()? * 1_000_000_000 + ts.get("nsec")?.as_u64()?;
        m.log_time.checked_sub(t_ns)
    }

    /// Calls `on_record` with every tick's record, in the file's order,
    /// from the complete chunks; stops at the first record that does not
    /// read (a cut file) and says how far it got.
    pub fn for_each_record(
        &self,
        mut on_record: impl FnMut(&LoopRecord),
    ) -> Result<Recovery, ReadError> {
        let path = &self.path;
        let bytes = &self.bytes;
        let mut rec = Recovery {
            complete: mcap::read::footer(bytes).is_ok() && bytes.ends_with(mcap::MAGIC),
            file_bytes: bytes.len() as u64,
            ..Recovery::default()
        };
        // Channel id → index in TOPICS (None: a channel of another kind).
        let mut channels: HashMap<u16, Option<usize>> = HashMap::new();
        let mut current: Option<(u64, TickParts)> = None;
        let reader = mcap::read::LinearReader::new_with_options(
            bytes,
            mcap::read::Options::IgnoreEndMagic.into(),
        )
        .map_err(|e| ReadError::NotMcap {
            path: path.clone(),
            message: e.to_string(),
        })?;
        let structure = |message: String| ReadError::Structure {
            path: path.clone(),
            message,
        };
        let finish_tick = |current: &mut Option<(u64, TickParts)>,
                           rec: &mut Recovery,
                           on_record: &mut dyn FnMut(&LoopRecord)|
         -> Result<(), ReadError> {
            if let Some((tick, parts)) = current.take() {
                let r = parts.finish(tick).map_err(|missing| ReadError::Structure {
                    path: path.clone(),
                    message: format!("tick {tick} has no {missing} message"),
                })?;
                rec.records += 1;
                rec.first_t_ns.get_or_insert(r.t_ns);
                rec.last_t_ns = Some(r.t_ns);
                on_record(&r);
            }
            Ok(())
        };
        let mut chunk_messages = Vec::new();
        let mut records_iter = reader;
        loop {
            let record = match records_iter.next() {
                None => break,
                Some(Ok(r)) => r,
                Some(Err(e)) => {
                    if !rec.complete {
                        rec.stopped_by = Some(e.to_string());
                    } else {
                        return Err(ReadError::NotMcap {
                            path: path.clone(),
                            message: e.to_string(),
                        });
                    }
                    break;
                }
            };
            match record {
                Record::Channel(c) => {
                    channels.insert(c.id, TOPICS.iter().position(|t| *t == c.topic));
                }
                Record::Metadata(m) if m.name == STATS_METADATA => {
                    rec.end_stats = Some(m.metadata);
                }
                Record::DataEnd(_) => break,
                Record::Chunk { header, data } => {
                    // A chunk counts whole or not at all.
                    chunk_messages.clear();
                    let inner = match mcap::read::ChunkReader::new(header, &data) {
                        Ok(r) => r,
                        Err(e) => {
                            rec.stopped_by = Some(format!("a chunk does not read: {e}"));
                            break;
                        }
                    };
                    let mut bad = None;
                    for r in inner {
                        match r {
                            Ok(Record::Channel(c)) => {
                                channels.insert(c.id, TOPICS.iter().position(|t| *t == c.topic));
                            }
                            Ok(Record::Message { header, data }) => {
                                chunk_messages.push((header, data.into_owned()));
                            }
                            Ok(_) => {}
                            Err(e) => {
                                bad = Some(e);
                                break;
                            }
                        }
                    }
                    if let Some(e) = bad {
                        rec.stopped_by = Some(format!("a chunk does not decompress: {e}"));
                        break;
                    }
                    rec.chunks += 1;
                    for (h, data) in &chunk_messages {
                        rec.messages += 1;
                        let index = channels.get(&h.channel_id).ok_or_else(|| {
                            structure(format!(
                                "a message (sequence {}) on channel {} that was never defined",
                                h.sequence, h.channel_id
                            ))
                        })?;
                        let Some(index) = *index else { continue };
                        let topic = TOPICS[index];
                        let value: serde_json::Value =
                            serde_json::from_slice(data).map_err(|e| {
                                structure(format!(
                                    "a {topic} message (sequence {}) is not JSON: {e}",
                                    h.sequence
                                ))
                            })?;
                        let fields = Fields::new(topic, u64::from(h.sequence), &value).map_err(
                            |source| ReadError::Message {
                                path: path.clone(),
                                source,
                            },
                        )?;
                        let tick = fields.tick();
                        if current.as_ref().is_some_and(|(t, _)| *t != tick) {
                            finish_tick(&mut current, &mut rec, &mut on_record)?;
                        }
                        let (_, parts) =
                            current.get_or_insert_with(|| (tick, TickParts::default()));
                        parts.add(index, h.log_time, &fields).map_err(|source| {
                            ReadError::Message {
                                path: path.clone(),
                                source,
                            }
                        })?;
                    }
                    // Every chunk holds whole ticks (the writer ends chunks
                    // between records only).
                    finish_tick(&mut current, &mut rec, &mut on_record)?;
                }
                _ => {}
            }
        }
        Ok(rec)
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
}

/// Writes what `log` holds (every record of its complete chunks, see
/// [`LogFile::for_each_record`]) to a new, complete log at `out`: the same
/// header, the same messages (the encoding is deterministic), a summary
/// and a footer, so that indexed readers open it. The end metadata's
/// `dropped` is the last record's `log_dropped`.
pub fn write_recovered(log: &LogFile, out: &Path) -> Result<Recovery, RecoverError> {
    let mut writer = super::LogWriter::create(out, log.header(), false)?;
    if let Some(zero) = log.loop_zero_utc_ns() {
        writer.set_loop_zero_utc_ns(zero);
    }
    let mut error = None;
    let mut dropped = 0;
    let recovery = log.for_each_record(|r| {
        dropped = r.log_dropped;
        if error.is_none() {
            if let Err(e) = writer.write(r) {
                error = Some(e);
            }
        }
    })?;
    if let Some(e) = error {
        return Err(e.into());
    }
    writer.finish(dropped)?;
    Ok(recovery)
}
