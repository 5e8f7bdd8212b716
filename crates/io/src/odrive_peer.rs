//! The other end of the ODrive backend: an ODrive (firmware 0.5) as its
//! serial port shows it, for simulators and tests. It knows no physics: its
//! owner sets each axis's position and velocity, reads the torque the axis
//! applies, and moves the bytes (nothing here does I/O).
//!
//! It answers the lines [`crate::odrive`] sends as an ODrive does: one
//! command per line ended by `\n`, no echo, replies ended by `\r\n`, and a
//! line with a ` *N` checksum is checked (ignored when wrong) and answered
//! with `*N` appended.
//!
//! | line | effect | reply |
//! | --- | --- | --- |
//! | `c N <torque>` | torque setpoint of axis N, N·m; feeds its watchdog | none |
//! | `f N` | | `<pos> <vel>`: turns, turns/s, 6 decimals |
//! | `r vbus_voltage` | | the bus voltage, V |
//! | `r axisN.error`, `r axisN.active_errors` | | the axis's error word |
//! | `r axisN.current_state` | | 8 (closed loop) or 1 (idle) |
//! | `w axisN.requested_state 8` / `1` | closed loop (clears the error word) / idle | none |
//! | `w axisN.controller.config.control_mode M` | control mode (1 = torque) | none |
//! | anything else | | `unknown command`, `invalid property` or `invalid command format` |
//!
//! The watchdog: an axis in closed loop whose last `c` is older than the
//! watchdog time goes idle and sets [`AXIS_ERROR_WATCHDOG_TIMER_EXPIRED`]
//! in its error word, as an ODrive with `config.enable_watchdog` does; it
//! stays idle until the host requests closed loop again.

use crate::odrive::{AXIS_STATE_CLOSED_LOOP_CONTROL, AXIS_STATE_IDLE, CONTROL_MODE_TORQUE_CONTROL};
use std::fmt::Write as _;
use std::time::{Duration, Instant};

/// The axis error bit of an expired watchdog (ODrive 0.5 `AXIS_ERROR_WATCHDOG_TIMER_EXPIRED`).
pub const AXIS_ERROR_WATCHDOG_TIMER_EXPIRED: u32 = 0x800;

/// The longest line kept, bytes; a longer one is answered as a bad command.
const LINE_MAX: usize = 128;

/// One axis of the emulated ODrive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeerAxis {
    /// Whether the axis is in closed-loop control (else idle: no torque).
    pub closed_loop: bool,
    /// `controller.config.control_mode` (1 = torque control).
    pub control_mode: u8,
    /// The last torque setpoint, N·m.
    pub torque_setpoint_nm: f32,
    /// When the last `c` came.
    pub last_torque_at: Option<Instant>,
    /// The position the axis reports, turns (set by the owner).
    pub position_turns: f32,
    /// The velocity the axis reports, turns/s (set by the owner).
    pub velocity_turns_s: f32,
    /// The axis's error word.
    pub error: u32,
    /// Times its watchdog expired.
    pub watchdog_trips: u64,
}

impl Default for PeerAxis {
    fn default() -> Self {
        Self {
            closed_loop: false,
            control_mode: 0,
            torque_setpoint_nm: 0.0,
            last_torque_at: None,
            position_turns: 0.0,
            velocity_turns_s: 0.0,
            error: 0,
            watchdog_trips: 0,
        }
    }
}

/// What the peer has seen since it started.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PeerCounters {
    /// Lines received (checksum good or absent).
    pub lines: u64,
    /// Lines ignored for a wrong checksum.
    pub bad_checksums: u64,
    /// Lines answered with an error text.
    pub refused: u64,
    /// Torque commands taken.
    pub torque_commands: u64,
    /// Feedback requests answered.
    pub feedback_requests: u64,
}

/// An emulated two-axis ODrive behind one serial port.
#[derive(Debug, Clone)]
pub struct OdrivePeer {
    axes: [PeerAxis; 2],
    watchdog: Duration,
    vbus_voltage_v: f32,
    line: [u8; LINE_MAX],
    len: usize,
    overflow: bool,
    counters: PeerCounters,
}

impl OdrivePeer {
    /// An ODrive with both axes idle, at 24 V, whose axes' watchdog expires
    /// after `watchdog` without a `c`.
    pub fn new(watchdog: Duration) -> Self {
        Self {
            axes: [PeerAxis::default(); 2],
            watchdog,
            vbus_voltage_v: 24.0,
            line: [0; LINE_MAX],
            len: 0,
            overflow: false,
            counters: PeerCounters::default(),
        }
    }

    /// Axis `i` (0 or 1).
    pub fn axis(&self, i: usize) -> &PeerAxis {
        &self.axes[i.min(1)]
    }

    /// The counters.
    pub fn counters(&self) -> PeerCounters {
        self.counters
    }

    /// Sets what axis `i` reports: position (turns) and velocity (turns/s).
    pub fn set_feedback(&mut self, i: usize, position_turns: f32, velocity_turns_s: f32) {
        let a = &mut self.axes[i.min(1)];
        a.position_turns = position_turns;
        a.velocity_turns_s = velocity_turns_s;
    }

    /// The torque axis `i` applies at `now`, N·m: its setpoint in closed-loop
    /// torque control, else 0. Runs the watchdog first.
    pub fn torque_nm(&mut self, i: usize, now: Instant) -> f32 {
        self.check_watchdog(now);
        let a = &self.axes[i.min(1)];
        if a.closed_loop && a.control_mode == CONTROL_MODE_TORQUE_CONTROL {
            a.torque_setpoint_nm
        } else {
            0.0
        }
    }

    /// Idles every closed-loop axis whose last `c` is older than the
    /// watchdog time (or that never got one since entering closed loop).
    pub fn check_watchdog(&mut self, now: Instant) {
        for a in &mut self.axes {
            if !a.closed_loop {
                continue;
            }
            let fresh = a
                .last_torque_at
                .is_some_and(|t| now.saturating_duration_since(t) <= self.watchdog);
            if !fresh {
                a.closed_loop = false;
                a.error |= AXIS_ERROR_WATCHDOG_TIMER_EXPIRED;
                a.watchdog_trips += 1;
            }
        }
    }

    /// Takes bytes from the host received at `now`; appends the replies
    /// (each ended by `\r\n`) to `reply`.
    pub fn feed(&mut self, bytes: &[u8], now: Instant, reply: &mut String) {
        for &b in bytes {
            if b == b'\n' {
                let (len, overflow) = (self.len, self.overflow);
                self.len = 0;
                self.overflow = false;
                if overflow {
                    self.counters.refused += 1;
                    reply.push_str("invalid command format\r\n");
                    continue;
                }
                let line = self.line;
                self.on_line(&line[..len], now, reply);
            } else if self.len < LINE_MAX {
                self.line[self.len] = b;
                self.len += 1;
            } else {
                self.overflow = true;
            }
        }
    }

    fn on_line(&mut self, raw: &[u8], now: Instant, reply: &mut String) {
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        let Ok(text) = std::str::from_utf8(raw) else {
            self.counters.refused += 1;
            reply.push_str("invalid command format\r\n");
            return;
        };
        let (body, checksum) = match text.rsplit_once('*') {
            Some((body, sum)) => {
                if sum.trim().parse::<u8>().ok() != Some(crate::odrive::xor(body.as_bytes())) {
                    self.counters.bad_checksums += 1;
                    return;
                }
                (body.trim_end(), true)
            }
            None => (text.trim(), false),
        };
        if body.is_empty() {
            return;
        }
        self.counters.lines += 1;
        let mut out = String::new();
        self.answer(body, now, &mut out);
        if out.is_empty() {
            return;
        }
        if checksum {
            let sum = crate::odrive::xor(out.as_bytes());
            let _ = write!(out, "*{sum}");
        }
        reply.push_str(&out);
        reply.push_str("\r\n");
    }

    /// The axis number of `axisN.rest`, and `rest`.
    fn axis_property(prop: &str) -> Option<(usize, &str)> {
        let rest = prop.strip_prefix("axis")?;
        let (n, rest) = rest.split_once('.')?;
        let n: usize = n.parse().ok()?;
        (n < 2).then_some((n, rest))
    }

    fn answer(&mut self, body: &str, now: Instant, out: &mut String) {
        let words: Vec<&str> = body.split_ascii_whitespace().collect();
        let axis = |w: &str| w.parse::<usize>().ok().filter(|&n| n < 2);
        match words.as_slice() {
            ["c", n, torque] => match (axis(n), torque.parse::<f32>()) {
                (Some(n), Ok(t)) if t.is_finite() => {
                    self.check_watchdog(now);
                    let a = &mut self.axes[n];
                    a.torque_setpoint_nm = t;
                    a.last_torque_at = Some(now);
                    self.counters.torque_commands += 1;
                }
                _ => self.refuse(out, "invalid command format"),
            },
            ["f", n] => match axis(n) {
                Some(n) => {
                    let a = &self.axes[n];
                    let _ = write!(out, "{:.6} {:.6}", a.position_turns, a.velocity_turns_s);
                    self.counters.feedback_requests += 1;
                }
                None => self.refuse(out, "invalid command format"),
            },
            ["r", "vbus_voltage"] => {
                let _ = write!(out, "{:.6}", self.vbus_voltage_v);
            }
            ["r", prop] => match Self::axis_property(prop) {
                Some((n, "error" | "active_errors")) => {
                    let _ = write!(out, "{}", self.axes[n].error);
                }
                Some((n, "current_state")) => {
                    let s = if self.axes[n].closed_loop {
                        AXIS_STATE_CLOSED_LOOP_CONTROL
                    } else {
                        AXIS_STATE_IDLE
                    };
                    let _ = write!(out, "{s}");
                }
                _ => self.refuse(out, "invalid property"),
            },
            ["w", prop, value] => {
                let value: Option<u8> = value.parse().ok();
                match (Self::axis_property(prop), value) {
                    (Some((n, "requested_state")), Some(s)) if s == AXIS_STATE_IDLE => {
                        self.axes[n].closed_loop = false;
                    }
                    (Some((n, "requested_state")), Some(s))
                        if s == AXIS_STATE_CLOSED_LOOP_CONTROL =>
                    {
                        let a = &mut self.axes[n];
                        a.closed_loop = true;
                        a.error = 0;
                        // The watchdog runs from entering closed loop.
                        a.last_torque_at = Some(now);
                        a.torque_setpoint_nm = 0.0;
                    }
                    (Some((n, "controller.config.control_mode")), Some(m)) => {
                        self.axes[n].control_mode = m;
                    }
                    _ => self.refuse(out, "invalid property"),
                }
            }
            _ => self.refuse(out, "unknown command"),
        }
    }

    fn refuse(&mut self, out: &mut String, text: &str) {
        self.counters.refused += 1;
        out.push_str(text);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::odrive::{parse_feedback, reply_text};

    fn feed(p: &mut OdrivePeer, text: &str, now: Instant) -> String {
        let mut out = String::new();
        p.feed(text.as_bytes(), now, &mut out);
        out
    }

    #[test]
    fn answers_as_the_backend_expects() {
        let t0 = Instant::now();
        let mut p = OdrivePeer::new(Duration::from_millis(50));
        p.set_feedback(1, 1.25, -0.5);
        let out = feed(
            &mut p,
            "w axis1.controller.config.control_mode 1\nr vbus_voltage\nf 1\n",
            t0,
        );
        let lines: Vec<&str> = out.split_terminator('\n').collect();
        assert_eq!(lines, ["24.000000\r", "1.250000 -0.500000\r"]);
        assert_eq!(
            parse_feedback(reply_text(lines[1].as_bytes(), false).unwrap()),
            Some((1.25, -0.5))
        );
        // Idle: the setpoint is kept but no torque is applied.
        assert_eq!(feed(&mut p, "c 1 0.5\n", t0), "");
        assert_eq!(p.torque_nm(1, t0), 0.0);
        feed(&mut p, "w axis1.requested_state 8\nc 1 0.75\n", t0);
        assert_eq!(p.torque_nm(1, t0), 0.75);
        assert_eq!(p.torque_nm(0, t0), 0.0);
        // Checksums: a good one is answered with one, a bad one ignored.
        // (The host's sum covers the space before `*`, as the ODrive's does.)
        let mut line = crate::odrive::CommandLine::new();
        line.push(format_args!("f 1"), true).unwrap();
        let out = feed(&mut p, std::str::from_utf8(line.as_bytes()).unwrap(), t0);
        let text = reply_text(out.trim_end_matches('\n').as_bytes(), true).unwrap();
        assert_eq!(parse_feedback(text), Some((1.25, -0.5)));
        assert_eq!(feed(&mut p, "f 1 *0\n", t0), "");
        assert_eq!(p.counters().bad_checksums, 1);
        assert_eq!(feed(&mut p, "x\n", t0), "unknown command\r\n");
        assert_eq!(feed(&mut p, "r axis7.error\n", t0), "invalid property\r\n");
    }

    #[test]
    fn the_watchdog_idles_an_axis_without_torque_commands() {
        let t0 = Instant::now();
        let ms = Duration::from_millis;
        let mut p = OdrivePeer::new(ms(50));
        feed(
            &mut p,
            "w axis0.controller.config.control_mode 1\nw axis0.requested_state 8\nc 0 1.0\n",
            t0,
        );
        assert_eq!(p.torque_nm(0, t0 + ms(40)), 1.0);
        feed(&mut p, "c 0 -1.0\n", t0 + ms(40));
        assert_eq!(p.torque_nm(0, t0 + ms(90)), -1.0);
        assert_eq!(p.torque_nm(0, t0 + ms(91)), 0.0);
        assert!(!p.axis(0).closed_loop);
        assert_eq!(p.axis(0).watchdog_trips, 1);
        assert_eq!(
            feed(&mut p, "r axis0.error\n", t0 + ms(92)),
            format!("{AXIS_ERROR_WATCHDOG_TIMER_EXPIRED}\r\n")
        );
        // A new closed-loop request clears it.
        feed(&mut p, "w axis0.requested_state 8\nc 0 0.5\n", t0 + ms(100));
        assert_eq!(p.torque_nm(0, t0 + ms(101)), 0.5);
        assert_eq!(p.axis(0).error, 0);
    }
}
