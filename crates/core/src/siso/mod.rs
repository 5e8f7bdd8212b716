//! The SISO loop-shaping controller design of Sec. 4.4 of the thesis: lead
//! compensators for pitch, roll and yaw (`lead`), the position loop around
//! the closed roll loop with its low-pass, lead and feedforward
//! (`position`), and the whole design with its requirement checks
//! (`design`).
//!
//! Everything here is offline design: it allocates freely. What runs in the
//! 200 Hz loop is the Tustin realization of the resulting transfer
//! functions ([`crate::lti::tustin::tustin_state_space`]).

pub mod design;
pub mod lead;
pub mod position;
