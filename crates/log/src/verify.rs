//! What a complete log says it holds, and whether a read got all of it.
//!
//! A complete MCAP file carries its own counts: the summary's statistics
//! (chunks, messages, messages per channel), the data section's CRC in its
//! data end record, and the writer's `bbr.log_stats` metadata (records,
//! messages per topic). [`FileCounts::read`] takes them from the file;
//! [`problems`] compares them with what [`super::LogFile::for_each_record`]
//! read, so that a log with a bad chunk, a cut file or a log without a tick
//! is never taken for a whole one.

use super::header::STATS_METADATA;
use mcap::records::op;
use std::collections::BTreeMap;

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
    /// Messages read per topic (every channel, the 3D view's too).
    pub messages_per_topic: BTreeMap<String, u64>,
    /// The chunks that did not read, skipped.
    pub bad_chunks: Vec<BadChunk>,
    /// What the file says it holds (a complete file with a summary).
    pub in_file: Option<FileCounts>,
    /// Why the summary of a complete file does not read.
    pub summary_error: Option<String>,
}

/// A chunk that did not read (its CRC, its compression or its records).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BadChunk {
    /// Its place among the file's chunks, from 0.
    pub index: u64,
    /// Where its record starts in the file \[bytes\] (known when read by
    /// the summary's index).
    pub offset: Option<u64>,
    /// What the reader said.
    pub reason: String,
}

/// The counts a complete log carries about itself.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct FileCounts {
    /// Chunks, from the summary's statistics.
    pub chunks: u64,
    /// Messages, from the summary's statistics.
    pub messages: u64,
    /// Messages per topic, from the summary's statistics.
    pub messages_per_topic: BTreeMap<String, u64>,
    /// Records (ticks), from `bbr.log_stats` (`None`: the metadata is
    /// missing or does not read).
    pub records: Option<u64>,
    /// Whether the data section's bytes match the CRC of its data end
    /// record (`None`: the file stores no CRC, or its data end record is
    /// not where the footer says).
    pub data_crc_ok: Option<bool>,
}

/// The data section's CRC check: the CRC-32 of every byte from the file's
/// start up to its data end record, against the one that record stores.
fn data_crc_ok(bytes: &[u8], summary_start: u64) -> Option<bool> {
    // The data end record (opcode, u64 length 4, u32 CRC) ends where the
    // summary starts.
    const DATA_END_LEN: usize = 1 + 8 + 4;
    let end = usize::try_from(summary_start).ok()?;
    let start = end.checked_sub(DATA_END_LEN)?;
    let record = bytes.get(start..end)?;
    if record[0] != op::DATA_END || record[1..9] != 4u64.to_le_bytes() {
        return None;
    }
    let stored = u32::from_le_bytes([record[9], record[10], record[11], record[12]]);
    (stored != 0).then(|| crc32fast::hash(&bytes[..start]) == stored)
}

impl FileCounts {
    /// The counts of the complete file `bytes` whose summary is `summary`.
    pub fn read(bytes: &[u8], summary: &mcap::Summary) -> Self {
        let stats = summary.stats.clone().unwrap_or_default();
        let messages_per_topic = stats
            .channel_message_counts
            .iter()
            .filter_map(|(id, n)| Some((summary.channels.get(id)?.topic.clone(), *n)))
            .collect();
        let records = summary
            .metadata_indexes
            .iter()
            .filter(|i| i.name == STATS_METADATA)
            .find_map(|i| mcap::read::metadata(bytes, i).ok())
            .and_then(|m| m.metadata.get("records")?.parse().ok());
        Self {
            chunks: u64::from(stats.chunk_count),
            messages: stats.message_count,
            messages_per_topic,
            records,
            data_crc_ok: mcap::read::footer(bytes)
                .ok()
                .and_then(|f| data_crc_ok(bytes, f.summary_start)),
        }
    }
}

/// Why what was read is not the whole log, one sentence each; empty when
/// the file is complete, every count it carries matches what was read, and
/// it holds at least one tick.
pub fn problems(rec: &Recovery) -> Vec<String> {
    let mut out = Vec::new();
    if !rec.complete {
        out.push(
            "the file is cut short (no footer): its own counts are lost, what it held cannot be checked"
                .to_string(),
        );
    }
    if let Some(e) = &rec.summary_error {
        out.push(format!("its summary does not read: {e}"));
    }
    for b in &rec.bad_chunks {
        let at = b
            .offset
            .map(|o| format!(" (at byte {o})"))
            .unwrap_or_default();
        out.push(format!(
            "chunk {}{at} does not read and was skipped: {}",
            b.index + 1,
            b.reason
        ));
    }
    if let Some(s) = &rec.stopped_by {
        out.push(format!("reading stopped before the data's end: {s}"));
    }
    if let Some(c) = &rec.in_file {
        if c.data_crc_ok == Some(false) {
            out.push("the data section does not match its CRC".to_string());
        }
        if c.chunks != rec.chunks {
            out.push(format!(
                "{} chunks read of the {} in the file",
                rec.chunks, c.chunks
            ));
        }
        match c.records {
            Some(n) if n != rec.records => out.push(format!(
                "{} ticks read of the {n} in the file (bbr.log_stats)",
                rec.records
            )),
            Some(_) => {}
            None => out.push("the file has no readable bbr.log_stats (its tick count)".to_string()),
        }
        if c.messages != rec.messages {
            out.push(format!(
                "{} messages read of the {} in the file",
                rec.messages, c.messages
            ));
        }
        for (topic, n) in &c.messages_per_topic {
            let read = rec.messages_per_topic.get(topic).copied().unwrap_or(0);
            if read != *n {
                out.push(format!(
                    "{read} {topic} messages read of the {n} in the file"
                ));
            }
        }
    } else if rec.complete && rec.summary_error.is_none() {
        out.push("the file has no summary: its counts cannot be checked".to_string());
    }
    if rec.records == 0 {
        out.push("no tick was read".to_string());
    }
    out
}
