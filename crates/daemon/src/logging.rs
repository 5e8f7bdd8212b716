//! Diagnostics to standard error: a `tracing` subscriber, so that the
//! events of the libraries (bbr-io's "serial port lost", reopening, a board
//! that restarted, …) reach the operator. The level comes from `--log-level`,
//! else from `RUST_LOG` (an `EnvFilter` directive such as `bbr_io=debug`),
//! else `warn`.
//!
//! Warnings and errors also go to the MCAP log while one is written, as
//! `foxglove.Log` entries (`/log`): [`log_warnings_to`] hands the log
//! thread the receiving end of a bounded queue that a layer of the
//! subscriber fills (from the threads that warn: the serial links', not
//! the loop's; a full queue drops).

use clap::ValueEnum;
use std::sync::Mutex;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use tracing_subscriber::EnvFilter;
use tracing_subscriber::Layer;
use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;

/// A warning or an error, in words, for the log.
pub type Warning = (tracing::Level, String);

/// Where warnings go besides standard error, while a log is written.
static TO_LOG: Mutex<Option<SyncSender<Warning>>> = Mutex::new(None);

/// From now on, warnings and errors (up to `capacity` waiting) also go to
/// the returned queue, until [`stop_logging_warnings`].
pub fn log_warnings_to(capacity: usize) -> Receiver<Warning> {
    let (tx, rx) = sync_channel(capacity);
    if let Ok(mut g) = TO_LOG.lock() {
        *g = Some(tx);
    }
    rx
}

/// Warnings go to standard error only again.
pub fn stop_logging_warnings() {
    if let Ok(mut g) = TO_LOG.lock() {
        *g = None;
    }
}

/// The message and fields of an event as one line.
#[derive(Default)]
struct Line(String);

impl tracing::field::Visit for Line {
    fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
        use std::fmt::Write;
        if field.name() == "message" {
            let rest = std::mem::take(&mut self.0);
            self.0 = format!("{value:?}{rest}");
        } else {
            let _ = write!(self.0, " {}={value:?}", field.name());
        }
    }

    fn record_str(&mut self, field: &tracing::field::Field, value: &str) {
        if field.name() == "message" {
            let rest = std::mem::take(&mut self.0);
            self.0 = format!("{value}{rest}");
        } else {
            self.0.push_str(&format!(" {}={value}", field.name()));
        }
    }
}

/// The layer that copies warnings and errors to [`TO_LOG`].
struct ToLog;

impl<S: tracing::Subscriber> Layer<S> for ToLog {
    fn on_event(
        &self,
        event: &tracing::Event<'_>,
        _ctx: tracing_subscriber::layer::Context<'_, S>,
    ) {
        let level = *event.metadata().level();
        // ERROR and WARN (tracing orders the more verbose as greater).
        if level > tracing::Level::WARN {
            return;
        }
        let Ok(g) = TO_LOG.lock() else { return };
        if let Some(tx) = g.as_ref() {
            let mut line = Line::default();
            event.record(&mut line);
            let _ = tx.try_send((level, line.0));
        }
    }
}

/// How much the libraries report on standard error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LogLevel {
    /// Errors only.
    Error,
    /// Warnings and errors (the default).
    Warn,
    /// Also what happens (ports opened and reopened).
    Info,
    /// Also every dropped frame.
    Debug,
    /// Everything.
    Trace,
}

impl LogLevel {
    const fn directive(self) -> &'static str {
        match self {
            LogLevel::Error => "error",
            LogLevel::Warn => "warn",
            LogLevel::Info => "info",
            LogLevel::Debug => "debug",
            LogLevel::Trace => "trace",
        }
    }
}

/// Installs the subscriber (once, before any thread starts). A `RUST_LOG`
/// that does not parse is said on standard error and the default taken.
pub fn install(level: Option<LogLevel>) {
    let filter = match level {
        Some(l) => EnvFilter::new(l.directive()),
        None => match std::env::var("RUST_LOG") {
            Ok(s) if !s.trim().is_empty() => EnvFilter::try_new(&s).unwrap_or_else(|e| {
                eprintln!("bbr: RUST_LOG={s:?} does not parse ({e}); logging warnings");
                EnvFilter::new(LogLevel::Warn.directive())
            }),
            _ => EnvFilter::new(LogLevel::Warn.directive()),
        },
    };
    // A second subscriber (a test that calls this twice) is not an error
    // worth stopping for: the first stays.
    let stderr = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_ansi(false)
        .with_filter(filter);
    let _ = tracing_subscriber::registry()
        .with(stderr)
        .with(ToLog.with_filter(tracing_subscriber::filter::LevelFilter::WARN))
        .try_init();
}
