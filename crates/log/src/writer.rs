//! The MCAP file of the daemon's log: header metadata, the channels of
//! [`super::messages`] and the robot in 3D with its log entries
//! ([`bbr_foxglove`]: `/tf`, `/scene`, `/log`), zstd chunks ended on
//! [`LogWriter::flush`].

use super::LogError;
use super::header::{HEADER_METADATA, LogClock, LogHeader, STATS_METADATA};
use super::messages::{TOPICS, Xyz, encode, schemas};
use crate::json_schema::{MESSAGE_ENCODING, SCHEMA_ENCODING};
use bbr_robot::loop_record::LoopRecord;
use mcap::records::{MessageHeader, Metadata};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Counts and costs of a log writer.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WriterStats {
    /// Records written.
    pub records: u64,
    /// Messages written per topic (every topic listed).
    pub messages: BTreeMap<String, u64>,
    /// Chunks ended and flushed to the OS by [`LogWriter::flush`].
    pub flushes: u64,
    /// The longest flush (ending the chunk, compressing its tail, writing
    /// it to the OS) \[ns\].
    pub flush_max_ns: u64,
    /// All flushes together \[ns\].
    pub flush_total_ns: u64,
    /// The longest `sync_data` after a flush, when syncing \[ns\].
    pub sync_max_ns: u64,
    /// All syncs together \[ns\].
    pub sync_total_ns: u64,
}

/// Writes the daemon's log, one [`LoopRecord`] at a time (on the logging
/// thread; usable directly, e.g. by tests and tools).
pub struct LogWriter {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    /// A handle on the same file, for `sync_data` (the mcap writer owns
    /// the other).
    sync_file: Option<File>,
    channels: [u16; 8],
    counts: [u64; 8],
    /// The robot in 3D: its channels (in [`bbr_foxglove::TOPICS`]' order),
    /// their counts and the view's state; none when the header's config
    /// gives no dimensions (the ticks are logged all the same).
    view_channels: [u16; 3],
    view_counts: [u64; 3],
    view: Option<bbr_foxglove::View>,
    /// The last record's tick and log time, for the notes between records.
    last: (u64, u64, u64),
    stats: WriterStats,
    buf: Vec<u8>,
    gyro: Vec<Xyz>,
    /// Whether the run is on the machine's clock (its log times are UTC).
    wall_clock: bool,
    /// UTC at the loop's zero \[ns since 1970\], fixed at the first record
    /// of a wall-clock run.
    loop_zero_utc_ns: Option<u64>,
}

impl std::fmt::Debug for LogWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogWriter")
            .field("path", &self.path)
            .field("counts", &self.counts)
            .finish_non_exhaustive()
    }
}

impl LogWriter {
    /// Creates (or truncates) the log at `path` and writes the MCAP header,
    /// the header metadata, the schemas and the channels. With `sync`, each
    /// [`LogWriter::flush`] also waits for the data to reach the disk
    /// (`fdatasync`); without, the data reaches the OS, which survives the
    /// process being killed but not a power cut.
    pub fn create(path: &Path, header: &LogHeader, sync: bool) -> Result<Self, LogError> {
        let file = File::create(path).map_err(|source| LogError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        let sync_file = if sync {
            Some(file.try_clone().map_err(|source| LogError::Create {
                path: path.to_path_buf(),
                source,
            })?)
        } else {
            None
        };
        let write_err = |source| LogError::Write {
            path: path.to_path_buf(),
            source,
        };
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            // Chunks end only on flush, between records: every chunk holds
            // whole ticks, and a killed daemon loses at most one flush
            // interval.
            .chunk_size(None)
            .profile("");
        let mut writer = options.create(BufWriter::new(file)).map_err(write_err)?;
        let metadata = header.to_metadata().map_err(|e| LogError::Setting {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        writer
            .write_metadata(&Metadata {
                name: HEADER_METADATA.to_string(),
                metadata,
            })
            .map_err(write_err)?;
        let mut channels = [0u16; 8];
        for (slot, (topic, (name, schema))) in channels.iter_mut().zip(TOPICS.iter().zip(schemas()))
        {
            let data = serde_json::to_vec(&schema).map_err(|source| LogError::Encode {
                path: path.to_path_buf(),
                source,
            })?;
            let schema_id = writer
                .add_schema(name, SCHEMA_ENCODING, &data)
                .map_err(write_err)?;
            *slot = writer
                .add_channel(schema_id, topic, MESSAGE_ENCODING, &BTreeMap::new())
                .map_err(write_err)?;
        }
        let geometry = geometry_of(header);
        let mut view_channels = [0u16; 3];
        for (slot, topic) in view_channels
            .iter_mut()
            .zip(bbr_foxglove::TOPICS)
            .filter(|_| geometry.is_some())
        {
            let schema = bbr_foxglove::schema_of(topic).ok_or_else(|| LogError::Setting {
                path: path.to_path_buf(),
                message: format!("no schema for {topic}"),
            })?;
            let schema_id = writer
                .add_schema(&schema.name, &schema.encoding, &schema.data)
                .map_err(write_err)?;
            *slot = writer
                .add_channel(
                    schema_id,
                    topic,
                    bbr_foxglove::MESSAGE_ENCODING,
                    &BTreeMap::new(),
                )
                .map_err(write_err)?;
        }
        // The header reaches the file at once: a log killed in its first
        // second still names its run.
        writer.flush().map_err(write_err)?;
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            sync_file,
            channels,
            counts: [0; 8],
            view_channels,
            view_counts: [0; 3],
            view: geometry.map(bbr_foxglove::View::new),
            last: (0, 0, 0),
            stats: WriterStats::default(),
            buf: Vec::with_capacity(4096),
            gyro: Vec::with_capacity(bbr_robot::frame::MAX_GYRO_SAMPLES),
            wall_clock: header.clock == LogClock::Wall,
            loop_zero_utc_ns: None,
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes one record's messages (sequence: the tick, modulo 2³²). The
    /// log and publish time is the tick's time: on a wall-clock run in UTC
    /// \[ns since 1970\] (the loop's zero taken at the first record, so the
    /// ticks keep their spacing), on a simulated run the loop's `t_ns`; the
    /// messages' `timestamp` is the loop's time either way.
    pub fn write(&mut self, rec: &LoopRecord) -> Result<(), LogError> {
        let log_time = if self.wall_clock {
            let zero = *self.loop_zero_utc_ns.get_or_insert_with(|| {
                let now = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
                now.saturating_sub(rec.t_ns)
            });
            zero.saturating_add(rec.t_ns)
        } else {
            rec.t_ns
        };
        let path = &self.path;
        let writer = &mut self.writer;
        let channels = &self.channels;
        let counts = &mut self.counts;
        encode(
            rec,
            &mut self.buf,
            &mut self.gyro,
            |index, data| {
                write_message(writer, path, channels[index], rec.tick, log_time, data)?;
                counts[index] += 1;
                Ok(())
            },
            |source| LogError::Encode {
                path: path.clone(),
                source,
            },
        )?;
        self.last = (rec.tick, rec.t_ns, log_time);
        if let Some(view) = &mut self.view {
            write_view(
                view,
                rec,
                log_time,
                &self.view_channels,
                &mut self.view_counts,
                writer,
                path,
            )?;
        }
        self.stats.records += 1;
        Ok(())
    }

    /// A `foxglove.Log` entry on `/log` at the last record's tick (a
    /// warning of the daemon's between two records); nothing without the
    /// 3D view's channels.
    pub fn write_note(
        &mut self,
        level: bbr_foxglove::Level,
        message: String,
    ) -> Result<(), LogError> {
        if self.view.is_none() {
            return Ok(());
        }
        let (tick, t_ns, log_time) = self.last;
        let entry = bbr_foxglove::log_entry(t_ns, level, message);
        write_message(
            &mut self.writer,
            &self.path,
            self.view_channels[2],
            tick,
            log_time,
            &prost::Message::encode_to_vec(&entry),
        )?;
        self.view_counts[2] += 1;
        Ok(())
    }

    /// Stamps a wall-clock log's ticks from `zero` \[UTC ns at the loop's
    /// zero\] (a recovered copy keeps the original's log times).
    pub fn set_loop_zero_utc_ns(&mut self, zero: u64) {
        self.loop_zero_utc_ns = Some(zero);
    }

    /// Ends the current chunk and hands the bytes to the OS (and to the
    /// disk when syncing): everything written so far survives a kill.
    pub fn flush(&mut self) -> Result<(), LogError> {
        let start = Instant::now();
        self.writer.flush().map_err(|source| LogError::Write {
            path: self.path.clone(),
            source,
        })?;
        let flushed = start.elapsed();
        let ns = |d: Duration| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
        self.stats.flushes += 1;
        self.stats.flush_max_ns = self.stats.flush_max_ns.max(ns(flushed));
        self.stats.flush_total_ns += ns(flushed);
        if let Some(f) = &self.sync_file {
            let start = Instant::now();
            f.sync_data().map_err(|source| LogError::Flush {
                path: self.path.clone(),
                source,
            })?;
            let synced = ns(start.elapsed());
            self.stats.sync_max_ns = self.stats.sync_max_ns.max(synced);
            self.stats.sync_total_ns += synced;
        }
        Ok(())
    }

    /// The counts so far.
    pub fn stats(&self) -> WriterStats {
        let mut s = self.stats.clone();
        s.messages = TOPICS
            .iter()
            .zip(self.counts)
            .chain(bbr_foxglove::TOPICS.iter().zip(self.view_counts))
            .map(|(t, n)| (t.to_string(), n))
            .collect();
        s
    }

    /// Writes the end metadata ([`STATS_METADATA`]: records, `dropped`,
    /// messages per topic), the last chunk, the summary and the footer,
    /// and syncs the file to disk.
    pub fn finish(mut self, dropped: u64) -> Result<WriterStats, LogError> {
        let stats = self.stats();
        let mut m: BTreeMap<String, String> = stats
            .messages
            .iter()
            .map(|(t, n)| (format!("messages {t}"), n.to_string()))
            .collect();
        m.insert("records".into(), stats.records.to_string());
        m.insert("dropped".into(), dropped.to_string());
        if let Some(zero) = self.loop_zero_utc_ns {
            m.insert("loop_zero_utc_ns".into(), zero.to_string());
        }
        let write_err = |source| LogError::Write {
            path: self.path.clone(),
            source,
        };
        self.writer
            .write_metadata(&Metadata {
                name: STATS_METADATA.to_string(),
                metadata: m,
            })
            .map_err(write_err)?;
        self.writer.finish().map_err(write_err)?;
        let flush_err = |source| LogError::Flush {
            path: self.path.clone(),
            source,
        };
        let mut buffered = self.writer.into_inner();
        buffered.flush().map_err(flush_err)?;
        let file = buffered
            .into_inner()
            .map_err(|e| flush_err(e.into_error()))?;
        file.sync_all().map_err(flush_err)?;
        Ok(stats)
    }
}

/// The robot's dimensions from the header's config (its `[robot]`; the
/// other keys are the config loader's to judge), if it gives them.
fn geometry_of(header: &LogHeader) -> Option<bbr_foxglove::Geometry> {
    #[derive(serde::Deserialize)]
    struct Dimensions {
        r_s_m: f64,
        h1_m: f64,
        h2_m: f64,
        w_b_m: f64,
        r_w_m: f64,
        alpha_deg: f64,
        beta_deg: f64,
    }
    #[derive(serde::Deserialize)]
    struct RobotOnly {
        robot: Dimensions,
    }
    let d = toml::from_str::<RobotOnly>(&header.config_toml).ok()?.robot;
    Some(bbr_foxglove::Geometry {
        r_s_m: d.r_s_m,
        h2_m: d.h2_m,
        h1_m: d.h1_m,
        w_b_m: d.w_b_m,
        r_w_m: d.r_w_m,
        alpha_rad: d.alpha_deg.to_radians(),
        beta_rad: d.beta_deg.to_radians(),
    })
}

/// The 3D view's messages of `rec` (`/tf`, `/scene`, `/log`), stamped as
/// the tick's own messages (sequence: the tick).
fn write_view(
    view: &mut bbr_foxglove::View,
    rec: &LoopRecord,
    log_time: u64,
    channels: &[u16; 3],
    counts: &mut [u64; 3],
    writer: &mut mcap::Writer<BufWriter<File>>,
    path: &Path,
) -> Result<(), LogError> {
    let estimate: [f64; 10] = rec.output.estimate.into();
    let truth: Option<[f64; 10]> = rec.frame.truth.as_ref().map(|t| t.state.into());
    let reference: [f64; 10] = rec.reference.state.into();
    let fault = rec.fault.as_ref().map(ToString::to_string);
    let slip = rec.slip.as_ref().map(ToString::to_string);
    let tick = bbr_foxglove::TickView {
        t_ns: rec.t_ns,
        estimate: &estimate,
        truth: truth.as_ref(),
        reference: &reference,
        mode: rec.mode.name(),
        fault: fault.as_deref(),
        controller: rec.controller.name(),
        command: rec.command.map(|c| (c.kind.name(), c.accepted)),
        slip: slip.as_deref(),
    };
    view.tick(&tick, |m| {
        let index = bbr_foxglove::TOPICS
            .iter()
            .position(|t| *t == m.topic())
            .unwrap_or(0);
        write_message(
            writer,
            path,
            channels[index],
            rec.tick,
            log_time,
            &m.encode_to_vec(),
        )?;
        counts[index] += 1;
        Ok(())
    })
}

/// One message of tick `tick` on `channel` (sequence: the tick, modulo 2³²).
fn write_message(
    writer: &mut mcap::Writer<BufWriter<File>>,
    path: &Path,
    channel: u16,
    tick: u64,
    log_time: u64,
    data: &[u8],
) -> Result<(), LogError> {
    let header = MessageHeader {
        channel_id: channel,
        sequence: tick as u32,
        log_time,
        publish_time: log_time,
    };
    writer
        .write_to_known_channel(&header, data)
        .map_err(|source| LogError::Write {
            path: path.to_path_buf(),
            source,
        })
}
