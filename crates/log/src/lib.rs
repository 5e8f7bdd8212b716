//! # bbr-log
//!
//! The robot's MCAP log: the records of the loop ([`LoopRecord`]) as JSON
//! messages with JSON schemas (they open in Foxglove, see [`messages`]) in
//! zstd chunks, the header metadata ([`LogHeader`]) that `bbr replay` needs
//! to rebuild the loop, the writer ([`LogWriter`]) and the reader
//! ([`LogFile`], complete or cut short). The daemon writes it from a
//! best-effort thread; `bbr sim` writes the same file from its own loop.
//!
//! Exactness: every f64 is written by serde_json as its shortest
//! round-trip decimal and read with the `float_roundtrip` parser, so a
//! value reads back bit for bit (−0.0 and subnormals included); a
//! non-finite value is written as `null` and read back as NaN.
//!
//! Belongs here: the file format. Does not belong here: threads (the
//! daemon's log thread), the loop (in `bbr-robot`).
//!
//! [`LoopRecord`]: bbr_robot::loop_record::LoopRecord

pub mod chunk;
pub mod header;
pub mod json_schema;
pub mod messages;
pub mod read;
pub mod verify;
pub mod writer;

pub use crate::json_schema::LogError;
pub use header::LogHeader;
pub use read::{LogFile, ReadError, RecoverError, write_recovered};
pub use verify::{BadChunk, FileCounts, Recovery};
pub use writer::{LogWriter, WriterStats};
