//! Commands from other processes (`bbr cmd`) to the 200 Hz loop.
//!
//! A best-effort thread owns the iceoryx2 [`CommandServer`] of
//! `bbr/<instance>/command` (receiving and answering requests allocates,
//! so the loop does neither). It polls the server every
//! [`POLL_PERIOD`], refuses invalid requests itself, and forwards valid
//! ones to the loop through a lock-free single-producer single-consumer
//! queue; the loop's verdicts come back through a second one, and the
//! thread answers the clients.
//!
//! The loop's side, [`LoopCommands`], is allocation-free, lock-free and
//! never blocks: each tick it calls [`LoopCommands::poll`] until `None`,
//! decides, and answers each command with [`LoopCommands::answer`] (at
//! once, in the same tick). A command thus reaches the loop within a
//! millisecond of its arrival and takes effect at the loop's next tick.

use std::fmt;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Result;

use super::port_thread::PortThread;
use bbr_telemetry::{
    Command, CommandResponse, CommandServer, IncomingCommand, IpcConfig, REASON_LEN,
};

/// How often the bridge thread looks for requests and verdicts.
pub const POLL_PERIOD: Duration = Duration::from_millis(1);

/// Commands that can wait for the loop at once (each queue's capacity).
pub const QUEUE_LEN: usize = 16;

/// A command the loop has not answered after this long is refused by the
/// bridge (the loop has stalled or forgot it); its late verdict is dropped.
pub const ANSWER_TIMEOUT: Duration = Duration::from_secs(2);

/// Identifies a command between [`LoopCommands::poll`] and
/// [`LoopCommands::answer`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CommandId(pub u64);

/// A command for the loop to decide on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PendingCommand {
    /// To answer it with.
    pub id: CommandId,
    /// The command, checked (kind, finite coordinates, waypoint count).
    pub command: Command,
}

/// A refusal's reason in a fixed buffer: written with `write!` (it
/// implements [`fmt::Write`], truncating on a character boundary at
/// [`REASON_LEN`] bytes) without allocating.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Reason {
    buf: [u8; REASON_LEN],
    len: usize,
}

impl Reason {
    /// An empty reason.
    pub const fn new() -> Self {
        Self {
            buf: [0; REASON_LEN],
            len: 0,
        }
    }

    /// The text.
    pub fn as_str(&self) -> &str {
        // Only whole characters are ever copied in.
        std::str::from_utf8(&self.buf[..self.len]).unwrap_or("")
    }
}

impl Default for Reason {
    fn default() -> Self {
        Self::new()
    }
}

impl fmt::Write for Reason {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let room = REASON_LEN - self.len;
        let mut take = s.len().min(room);
        while !s.is_char_boundary(take) {
            take -= 1;
        }
        self.buf[self.len..self.len + take].copy_from_slice(&s.as_bytes()[..take]);
        self.len += take;
        // Truncation is not an error: the reason is best effort.
        Ok(())
    }
}

impl fmt::Debug for Reason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.as_str(), f)
    }
}

/// The loop's decision on a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Accepted: it takes effect from this tick.
    Accepted,
    /// Refused, for a fixed reason (e.g. "not while in fault: reset first").
    Refused(&'static str),
    /// Refused, for a reason composed at run time (see [`Reason`]).
    RefusedWith(Reason),
}

impl Verdict {
    fn response(&self, tick: u64) -> CommandResponse {
        match self {
            Verdict::Accepted => CommandResponse::accepted(tick),
            Verdict::Refused(why) => CommandResponse::refused(tick, why),
            Verdict::RefusedWith(why) => CommandResponse::refused(tick, why.as_str()),
        }
    }
}

/// The loop's verdict could not be queued: the answer queue is full (more
/// answers than commands polled, i.e. an id answered twice or made up).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the command bridge's answer queue is full")]
pub struct AnswerQueueFull;

/// The loop's end: allocation-free, lock-free, non-blocking.
#[derive(Debug)]
pub struct LoopCommands {
    requests: rtrb::Consumer<PendingCommand>,
    answers: rtrb::Producer<(CommandId, CommandResponse)>,
}

impl LoopCommands {
    /// The next command, if any.
    pub fn poll(&mut self) -> Option<PendingCommand> {
        self.requests.pop().ok()
    }

    /// Answers command `id`, decided at loop tick `tick`.
    ///
    /// # Errors
    /// The answer queue is full (only if answers outnumber polled commands).
    pub fn answer(
        &mut self,
        id: CommandId,
        tick: u64,
        verdict: Verdict,
    ) -> Result<(), AnswerQueueFull> {
        self.answers
            .push((id, verdict.response(tick)))
            .map_err(|_| AnswerQueueFull)
    }
}

/// What the bridge thread did, returned by [`CommandBridge::stop`].
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct BridgeStats {
    /// Requests received.
    pub received: u64,
    /// Requests forwarded to the loop.
    pub forwarded: u64,
    /// Requests answered with the loop's verdict.
    pub answered: u64,
    /// Requests refused by the bridge (invalid, queue full, loop gone or
    /// silent).
    pub refused_by_bridge: u64,
    /// iceoryx2 errors (receiving, answering).
    pub errors: u64,
    /// The first of them.
    pub first_error: Option<String>,
}

/// The bridge thread: stops and joins it on [`CommandBridge::stop`] or drop.
#[derive(Debug)]
pub struct CommandBridge {
    thread: PortThread<BridgeStats>,
}

impl CommandBridge {
    /// Starts the bridge on `bbr/<instance>/command` in iceoryx2's global
    /// configuration. Returns once the server exists.
    ///
    /// # Errors
    /// The server could not be created (another daemon on this instance, or
    /// a crashed one's not yet removed: see
    /// [`bbr_telemetry::remove_stale_resources`]), or the thread not started.
    pub fn start(instance: &str) -> Result<(CommandBridge, LoopCommands)> {
        Self::start_with_config(instance, bbr_telemetry::global_config())
    }

    /// As [`CommandBridge::start`], in the given iceoryx2 configuration.
    ///
    /// # Errors
    /// As [`CommandBridge::start`].
    pub fn start_with_config(
        instance: &str,
        config: &IpcConfig,
    ) -> Result<(CommandBridge, LoopCommands)> {
        let (req_tx, req_rx) = rtrb::RingBuffer::new(QUEUE_LEN);
        let (ans_tx, ans_rx) = rtrb::RingBuffer::new(QUEUE_LEN);
        let instance = instance.to_owned();
        let config = config.clone();
        // The server is not `Send`: it is made on its thread.
        let open = move || {
            CommandServer::create_with_config(&instance, &config).map(|server| {
                let service = server.service().to_owned();
                (server, service)
            })
        };
        let run = move |server: CommandServer, stop: &AtomicBool| {
            Bridge {
                server,
                to_loop: req_tx,
                from_loop: ans_rx,
                waiting: Vec::with_capacity(QUEUE_LEN),
                next_id: 0,
                stats: BridgeStats::default(),
            }
            .run(stop)
        };
        let thread = PortThread::spawn("bbr-commands", "the command bridge", open, run)?;
        Ok((
            CommandBridge { thread },
            LoopCommands {
                requests: req_rx,
                answers: ans_tx,
            },
        ))
    }

    /// The service name.
    pub fn service(&self) -> &str {
        self.thread.service()
    }

    /// Stops the thread (commands still waiting are refused) and returns
    /// what it did.
    ///
    /// # Errors
    /// The thread panicked.
    pub fn stop(self) -> Result<BridgeStats> {
        self.thread.stop()
    }
}

/// The thread's state.
struct Bridge {
    server: CommandServer,
    to_loop: rtrb::Producer<PendingCommand>,
    from_loop: rtrb::Consumer<(CommandId, CommandResponse)>,
    /// Requests forwarded and not yet answered, with when they were.
    waiting: Vec<(CommandId, IncomingCommand, Instant)>,
    next_id: u64,
    stats: BridgeStats,
}

impl Bridge {
    fn run(mut self, stop: &AtomicBool) -> BridgeStats {
        while !stop.load(Ordering::Acquire) {
            self.step();
            std::thread::sleep(POLL_PERIOD);
        }
        // Answer what the loop answered, refuse the rest.
        self.take_answers();
        for (_, incoming, _) in std::mem::take(&mut self.waiting) {
            self.refuse(incoming, "the daemon is stopping");
        }
        self.stats
    }

    fn step(&mut self) {
        loop {
            match self.server.receive() {
                Ok(Some(incoming)) => self.forward(incoming),
                Ok(None) => break,
                Err(e) => {
                    self.error(&e);
                    break;
                }
            }
        }
        self.take_answers();
        let now = Instant::now();
        let mut i = 0;
        while i < self.waiting.len() {
            if now.duration_since(self.waiting[i].2) > ANSWER_TIMEOUT {
                let (_, incoming, _) = self.waiting.swap_remove(i);
                self.refuse(incoming, "the loop did not answer in time");
            } else {
                i += 1;
            }
        }
    }

    fn forward(&mut self, incoming: IncomingCommand) {
        self.stats.received += 1;
        let command = match incoming.command() {
            Ok(command) => command,
            Err(e) => return self.refuse(incoming, &e.to_string()),
        };
        if self.to_loop.is_abandoned() {
            return self.refuse(incoming, "the loop has stopped");
        }
        let id = CommandId(self.next_id);
        self.next_id += 1;
        match self.to_loop.push(PendingCommand { id, command }) {
            Ok(()) => {
                self.stats.forwarded += 1;
                self.waiting.push((id, incoming, Instant::now()));
            }
            Err(_) => self.refuse(incoming, "too many commands waiting for the loop"),
        }
    }

    fn take_answers(&mut self) {
        while let Ok((id, response)) = self.from_loop.pop() {
            // An answer to an id no longer waiting (timed out) is dropped.
            if let Some(i) = self.waiting.iter().position(|w| w.0 == id) {
                let (_, incoming, _) = self.waiting.swap_remove(i);
                match incoming.respond(&response) {
                    Ok(()) => self.stats.answered += 1,
                    Err(e) => self.error(&e),
                }
            }
        }
    }

    fn refuse(&mut self, incoming: IncomingCommand, why: &str) {
        self.stats.refused_by_bridge += 1;
        let response = CommandResponse::refused(CommandResponse::NOT_DECIDED_BY_LOOP, why);
        if let Err(e) = incoming.respond(&response) {
            self.error(&e);
        }
    }

    fn error(&mut self, e: &dyn std::error::Error) {
        self.stats.errors += 1;
        if self.stats.first_error.is_none() {
            let text = e.to_string();
            eprintln!("bbr: command bridge: {text}");
            self.stats.first_error = Some(text);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fmt::Write;

    #[test]
    fn a_reason_is_written_without_allocating_and_truncated_on_a_char_boundary() {
        let mut r = Reason::new();
        write!(r, "not possible in mode {:?}", "Fault").unwrap();
        assert_eq!(r.as_str(), "not possible in mode \"Fault\"");
        let mut r = Reason::new();
        for _ in 0..60 {
            r.write_str("é").unwrap();
        }
        assert_eq!(r.as_str(), "é".repeat(REASON_LEN / 2));
        let v = Verdict::RefusedWith(r).response(5);
        assert_eq!(v.tick, 5);
        assert_eq!(v.reason_str(), r.as_str());
        assert!(Verdict::Accepted.response(1).is_accepted());
        assert_eq!(Verdict::Refused("no").response(2).reason_str(), "no");
    }
}
