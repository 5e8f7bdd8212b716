//! `bbr telemetry`: a live view of a running daemon's telemetry, from
//! another process (iceoryx2 shared memory, `bbr/<instance>/telemetry`).
//!
//! Every sample is received (the subscriber's queue holds 20 s); with
//! `--json` or `--count` each is printed, as one JSON object or one short
//! human line per line, otherwise a human line at most every 100 ms. When
//! it joins a running daemon it starts at the newest sample (at most one
//! tick old). At the end a summary goes to stderr: how many samples, the
//! tick range, and any gaps in the tick numbers.

use std::io::Write;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use bbr_telemetry::{DEFAULT_INSTANCE, TelemetrySample, TelemetrySubscriber};
use clap::Args;

/// How often the queue is looked at.
const POLL_PERIOD: Duration = Duration::from_millis(2);
/// The least time between two human lines.
const PLAIN_PERIOD: Duration = Duration::from_millis(100);
/// With `--count`, give up after this long without a sample (unless
/// `--timeout-s` says otherwise) \[s\].
const COUNT_TIMEOUT_S: f64 = 5.0;

/// `bbr telemetry` arguments.
#[derive(Debug, Args)]
pub struct TelemetryArgs {
    /// Print this many samples, one line each, then stop.
    #[arg(long)]
    count: Option<u64>,
    /// One JSON object per sample per line (tick, t_ns, mode, fault,
    /// controller, estimate, reference, torques, timings).
    #[arg(long)]
    json: bool,
    /// The daemon's instance name (its `--ipc-instance`).
    #[arg(long, default_value = DEFAULT_INSTANCE)]
    instance: String,
    /// Stop when no sample came for this long [s] (an error if none came at
    /// all, or fewer than --count). Default: 5 s with --count, else wait
    /// forever.
    #[arg(long, value_parser = super::number::duration_s)]
    timeout_s: Option<f64>,
}

/// What was received, for the summary.
#[derive(Debug, Default)]
struct Tally {
    samples: u64,
    first_tick: Option<u64>,
    last_tick: Option<u64>,
    gaps: u64,
    missing: u64,
}

impl Tally {
    fn add(&mut self, tick: u64) {
        if let Some(last) = self.last_tick.filter(|&last| tick != last.wrapping_add(1)) {
            self.gaps += 1;
            self.missing += tick.saturating_sub(last + 1);
        }
        self.first_tick.get_or_insert(tick);
        self.last_tick = Some(tick);
        self.samples += 1;
    }

    fn summary(&self) -> String {
        match (self.first_tick, self.last_tick) {
            (Some(a), Some(b)) => format!(
                "{} samples, ticks {a}..={b}, {} gap(s), {} tick(s) missing",
                self.samples, self.gaps, self.missing
            ),
            _ => "no samples".to_owned(),
        }
    }
}

/// One human line.
fn plain_line(s: &TelemetrySample) -> String {
    let name = |r: Result<&'static str, bbr_telemetry::UnknownCode>| r.unwrap_or("unknown");
    let mode = name(s.mode().map(|m| m.name()));
    let controller = name(s.controller().map(|c| c.name()));
    let e = &s.estimate;
    let w = &s.wheel_command_nm;
    let mut line = format!(
        "tick {:>8}  t {:>9.3} s  {mode:<9} {controller:<4}  ball {:+.3} {:+.3} m  tilt {:+.2} {:+.2} deg  \
         wheels {:+.3} {:+.3} {:+.3} N·m  ramp {:.2}  wake {} µs  compute {} µs",
        s.tick,
        s.t_ns as f64 * 1e-9,
        e[0],
        e[1],
        e[2].to_degrees(),
        e[3].to_degrees(),
        w[0],
        w[1],
        w[2],
        s.ramp,
        s.wake_latency_ns / 1000,
        s.compute_ns / 1000,
    );
    if s.fault != 0 {
        let fault = name(s.fault().map(|f| f.name()));
        line.push_str(&format!("  FAULT {fault}: {}", s.fault_detail_str()));
    }
    line
}

/// Runs `bbr telemetry`.
///
/// # Errors
/// The subscriber could not be created, no sample came in time, or stdout
/// failed.
pub fn run(args: &TelemetryArgs) -> Result<ExitCode> {
    let timeout_s = args
        .timeout_s
        .or(args.count.map(|_| COUNT_TIMEOUT_S))
        .filter(|t| t.is_finite() && *t > 0.0);
    let timeout = timeout_s.map(Duration::from_secs_f64);
    let subscriber = TelemetrySubscriber::create(&args.instance)?;
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let mut tally = Tally::default();
    let mut last_sample_at = Instant::now();
    let mut last_plain: Option<Instant> = None;
    let mut newest: Option<TelemetrySample> = None;

    // Ok(()) when done (count reached, or stdout closed: `| head`),
    // Err(timeout) when no sample came for that long.
    let result = 'poll: loop {
        let mut got = false;
        while let Some(sample) = subscriber
            .receive()
            .with_context(|| format!("receiving on {}", subscriber.service()))?
        {
            got = true;
            tally.add(sample.tick);
            let done = args.count.is_some_and(|n| tally.samples >= n);
            if args.json {
                let line = serde_json::to_string(&sample.json_view())?;
                if writeln!(out, "{line}").is_err() {
                    break 'poll Ok(());
                }
            } else if args.count.is_some() {
                // `--count N` prints N lines: every sample, unthrottled.
                if writeln!(out, "{}", plain_line(&sample)).is_err() {
                    break 'poll Ok(());
                }
            } else {
                newest = Some(sample);
            }
            if done {
                break;
            }
        }
        let done = args.count.is_some_and(|n| tally.samples >= n);
        if let Some(s) = newest {
            let now = Instant::now();
            if done || last_plain.is_none_or(|t| now.duration_since(t) >= PLAIN_PERIOD) {
                last_plain = Some(now);
                newest = None;
                if writeln!(out, "{}", plain_line(&s)).is_err() {
                    break Ok(());
                }
            }
        }
        if done {
            break Ok(());
        }
        if got {
            last_sample_at = Instant::now();
        } else if let Some(t) = timeout.filter(|&t| last_sample_at.elapsed() >= t) {
            break Err(t);
        }
        std::thread::sleep(POLL_PERIOD);
    };
    let _ = out.flush();
    eprintln!(
        "bbr telemetry: {}: {}",
        subscriber.service(),
        tally.summary()
    );
    match result {
        Ok(()) => Ok(ExitCode::SUCCESS),
        Err(t) if tally.samples == 0 => bail!(
            "no telemetry sample on {} for {:.1} s: is `bbr run` running with this instance?",
            subscriber.service(),
            t.as_secs_f64()
        ),
        Err(t) => match args.count {
            Some(n) => bail!(
                "only {} of {n} samples: none for {:.1} s",
                tally.samples,
                t.as_secs_f64()
            ),
            None => Ok(ExitCode::SUCCESS),
        },
    }
}
