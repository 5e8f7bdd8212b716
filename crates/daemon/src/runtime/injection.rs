//! `bbr run --virtual --inject-stdin`: faults to inject into the virtual
//! robot, one a line on standard input ([`Injection::parse_line`]: e.g.
//! `stale_imu`, `motor_fault 32`, `clear`), for the soak test of issue 19
//! (`crates/daemon/tests/soak.rs`).
//!
//! A best-effort thread reads the lines and hands each injection to the
//! loop through a lock-free single-producer single-consumer queue; the
//! link takes what is queued at the start of its next tick's `sense`,
//! without locking, allocating or blocking. A line that names no injection
//! is a warning on standard error, and the loop goes on.

use anyhow::{Context, Result};
use bbr_robot::frame::SensorFrame;
use bbr_robot::link::RobotLink;
use bbr_robot::loop_record::LinkStatus;
use bbr_sim::virtual_link::{Injection, VirtualLink};
use nalgebra::Vector3;
use std::io::BufRead;

/// Injections that can wait for the loop at once.
pub const QUEUE_LEN: usize = 16;

/// The virtual robot, with the injections from standard input if any.
pub struct InjectableLink {
    link: VirtualLink,
    injections: Option<rtrb::Consumer<Option<Injection>>>,
}

impl InjectableLink {
    /// `link` without injections from outside.
    pub fn new(link: VirtualLink) -> Self {
        Self {
            link,
            injections: None,
        }
    }

    /// `link`, taking the injections that a thread reads from standard
    /// input ("bbr-inject"; it ends at the end of the input).
    pub fn from_stdin(link: VirtualLink) -> Result<Self> {
        let (mut tx, rx) = rtrb::RingBuffer::new(QUEUE_LEN);
        std::thread::Builder::new()
            .name("bbr-inject".into())
            .spawn(move || {
                for line in std::io::stdin().lock().lines() {
                    let Ok(line) = line else { break };
                    if line.trim().is_empty() {
                        continue;
                    }
                    match Injection::parse_line(&line) {
                        Ok(injection) => {
                            if tx.push(injection).is_err() {
                                eprintln!(
                                    "bbr run: warning: --inject-stdin: the loop did not take the injections (queue full); {line:?} dropped"
                                );
                            }
                        }
                        Err(e) => eprintln!("bbr run: warning: --inject-stdin: {e}"),
                    }
                }
            })
            .context("cannot start the thread reading --inject-stdin")?;
        Ok(Self {
            link,
            injections: Some(rx),
        })
    }

    /// The virtual robot.
    pub fn inner(&self) -> &VirtualLink {
        &self.link
    }
}

impl RobotLink for InjectableLink {
    fn sense(&mut self) -> SensorFrame {
        if let Some(rx) = self.injections.as_mut() {
            while let Ok(injection) = rx.pop() {
                self.link.inject(injection);
            }
        }
        self.link.sense()
    }

    fn actuate(&mut self, wheel_nm: &Vector3<f64>) {
        self.link.actuate(wheel_nm);
    }

    fn status(&mut self) -> LinkStatus {
        self.link.status()
    }

    fn newest_sample_monotonic_ns(&self) -> Option<u64> {
        self.link.newest_sample_monotonic_ns()
    }

    fn release(&mut self) {
        self.link.release();
    }
}
