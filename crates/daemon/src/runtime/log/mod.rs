//! The daemon's MCAP log (issue 8): the loop pushes a [`LoopRecord`] per
//! tick into a lock-free queue ([`LogQueue`], never blocking, counting
//! what it drops); a best-effort thread ([`LogThread`]) writes them as JSON
//! messages with JSON schemas (they open in Foxglove, see [`messages`]),
//! ending a zstd chunk and flushing it to the OS at least every second, so
//! that a killed daemon loses at most the last second. The header metadata
//! ([`LogHeader`]) holds what `bbr replay` needs to rebuild the loop;
//! [`LogFile`] reads a log back, complete or cut short.
//!
//! Exactness: every f64 is written by serde_json as its shortest
//! round-trip decimal and read with the `float_roundtrip` parser, so a
//! value reads back bit for bit (−0.0 and subnormals included); a
//! non-finite value is written as `null` and read back as NaN.
//!
//! [`LoopRecord`]: crate::runtime::loop_record::LoopRecord

pub mod header;
pub mod messages;
pub mod read;
pub mod thread;
pub mod writer;

pub use crate::sim::mcap_log::LogError;
pub use header::LogHeader;
pub use read::{LogFile, ReadError, RecoverError, Recovery, write_recovered};
pub use thread::{LogQueue, LogThread, LogThreadStats};
pub use writer::{LogWriter, WriterStats};
