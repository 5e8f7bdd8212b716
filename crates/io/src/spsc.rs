//! The loop-side handles of the lock-free single-producer single-consumer
//! hand-overs, and the doorbell that wakes the writer:
//!
//! - IMU samples: a ring (`rtrb`) the serial thread fills and the loop
//!   drains, so that every sample since the last tick reaches the loop.
//! - Motor feedback and torque commands: triple buffers (`triple_buffer`),
//!   newest value wins: the loop reads the newest feedback however long it
//!   did not look, and the writer sends the newest command however many
//!   ticks it was busy (a full queue could hold back a stale one).
//!
//! Nothing here allocates, locks or blocks after construction: a push, pop
//! or buffer swap is a few atomic operations on memory allocated at start;
//! ringing the doorbell is one non-blocking `write(2)` of one byte to a
//! Unix socket whose other end the writer's tokio runtime polls (a full
//! socket means a wake-up is already pending, and the byte is not needed).

use crate::link::{LinkHealth, LinkShared};
use crate::traits::{
    ImuReading, ImuSource, LinkMonitor, MotorFeedbackSource, MotorReading, MotorSink, SendError,
    TorqueCommand,
};
use std::io::Write;
use std::os::unix::net::UnixStream;
use std::sync::Arc;
use std::time::Instant;

/// The loop's end of the IMU ring.
#[derive(Debug)]
pub struct ImuReceiver {
    rx: rtrb::Consumer<ImuReading>,
    shared: Arc<LinkShared>,
    overruns: u64,
}

impl ImuReceiver {
    pub(crate) fn new(rx: rtrb::Consumer<ImuReading>, shared: Arc<LinkShared>) -> Self {
        Self {
            rx,
            shared,
            overruns: 0,
        }
    }
}

impl LinkMonitor for ImuReceiver {
    fn health(&self, now: Instant) -> LinkHealth {
        self.shared.health(now, self.overruns)
    }
}

impl ImuSource for ImuReceiver {
    fn drain(&mut self, out: &mut [ImuReading]) -> usize {
        let available = self.rx.slots();
        let excess = available.saturating_sub(out.len());
        if excess > 0
            && let Ok(chunk) = self.rx.read_chunk(excess)
        {
            chunk.commit_all();
            self.overruns += excess as u64;
        }
        let (popped, _) = self.rx.pop_partial_slice(out);
        popped.len()
    }
}

/// The writer's end of the motor feedback buffer.
pub(crate) type FeedbackOutbox = triple_buffer::Input<Option<MotorReading>>;
/// The serial thread's end of the command buffer.
pub(crate) type CommandInbox = triple_buffer::Output<Option<TorqueCommand>>;

/// The feedback buffer's two ends.
pub(crate) fn feedback_buffer() -> (FeedbackOutbox, triple_buffer::Output<Option<MotorReading>>) {
    triple_buffer::triple_buffer(&None)
}

/// The command buffer's two ends.
pub(crate) fn command_buffer() -> (triple_buffer::Input<Option<TorqueCommand>>, CommandInbox) {
    triple_buffer::triple_buffer(&None)
}

/// The command sent since the inbox was last looked at, if any.
pub(crate) fn take_command(inbox: &mut CommandInbox) -> Option<TorqueCommand> {
    if inbox.update() {
        *inbox.peek_output_buffer()
    } else {
        None
    }
}

/// The loop's end of the motor feedback buffer.
#[derive(Debug)]
pub struct MotorReceiver {
    rx: triple_buffer::Output<Option<MotorReading>>,
    shared: Arc<LinkShared>,
}

impl MotorReceiver {
    pub(crate) fn new(
        rx: triple_buffer::Output<Option<MotorReading>>,
        shared: Arc<LinkShared>,
    ) -> Self {
        Self { rx, shared }
    }
}

impl LinkMonitor for MotorReceiver {
    fn health(&self, now: Instant) -> LinkHealth {
        self.shared.health(now, 0)
    }
}

impl MotorFeedbackSource for MotorReceiver {
    fn latest(&mut self) -> Option<MotorReading> {
        *self.rx.read()
    }
}

/// Rings the writer's doorbell from the loop (see the module's doc).
#[derive(Debug)]
pub(crate) struct Doorbell {
    tx: UnixStream,
}

impl Doorbell {
    /// A doorbell and the socket the writer listens on (to be turned into a
    /// [`DoorbellListener`] inside its runtime).
    pub(crate) fn pair() -> std::io::Result<(Self, UnixStream)> {
        let (tx, rx) = UnixStream::pair()?;
        tx.set_nonblocking(true)?;
        rx.set_nonblocking(true)?;
        Ok((Self { tx }, rx))
    }

    fn ring(&self) {
        // WouldBlock: a wake-up is pending anyway; EPIPE: the writer is gone
        // (and `send` reports that through the ring).
        let _ = (&self.tx).write(&[1]);
    }
}

/// The writer's side of the doorbell, in its tokio runtime.
#[derive(Debug)]
pub(crate) struct DoorbellListener {
    rx: tokio::net::UnixStream,
}

impl DoorbellListener {
    /// Must be called inside a tokio runtime.
    pub(crate) fn new(rx: UnixStream) -> std::io::Result<Self> {
        Ok(Self {
            rx: tokio::net::UnixStream::from_std(rx)?,
        })
    }

    /// Waits until the doorbell has rung since the last call (consumes all
    /// rings). If the loop's end is gone, waits forever.
    pub(crate) async fn wait(&self) {
        let mut buf = [0u8; 64];
        loop {
            if self.rx.readable().await.is_err() {
                return std::future::pending().await;
            }
            let mut rang = false;
            loop {
                match self.rx.try_read(&mut buf) {
                    Ok(0) => return std::future::pending().await,
                    Ok(_) => rang = true,
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                    Err(_) => return std::future::pending().await,
                }
            }
            if rang {
                return;
            }
        }
    }
}

/// The loop's end of the command buffer.
#[derive(Debug)]
pub struct CommandSender {
    tx: triple_buffer::Input<Option<TorqueCommand>>,
    bell: Doorbell,
    shared: Arc<LinkShared>,
}

impl CommandSender {
    pub(crate) fn new(
        tx: triple_buffer::Input<Option<TorqueCommand>>,
        bell: Doorbell,
        shared: Arc<LinkShared>,
    ) -> Self {
        Self { tx, bell, shared }
    }
}

impl MotorSink for CommandSender {
    fn send(&mut self, cmd: &TorqueCommand) -> Result<(), SendError> {
        if !self.shared.running() {
            return Err(SendError::Disconnected);
        }
        if let Some(i) = cmd.torque_nm.iter().position(|t| !t.is_finite()) {
            return Err(SendError::NotFinite { wheel: i + 1 });
        }
        self.tx.write(Some(*cmd));
        self.bell.ring();
        Ok(())
    }
}
