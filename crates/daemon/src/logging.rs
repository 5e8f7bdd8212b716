//! Diagnostics to standard error: a `tracing` subscriber, so that the
//! events of the libraries (bbr-io's "serial port lost", reopening, a board
//! that restarted, …) reach the operator. The level comes from `--log-level`,
//! else from `RUST_LOG` (an `EnvFilter` directive such as `bbr_io=debug`),
//! else `warn`.

use clap::ValueEnum;
use tracing_subscriber::EnvFilter;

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
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(false)
        .try_init();
}
