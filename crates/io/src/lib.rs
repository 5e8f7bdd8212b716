//! # bbr-io
//!
//! The daemon's link to the robot's hardware: serial framing and protocols for
//! the IMU board and the motor drivers, and the threads that move bytes.
//!
//! Belongs here: wire formats, serial ports, link-health counters, and the
//! lock-free hand-over of samples to the 200 Hz loop.
//! Does not belong here: any control law, estimator or model (those live in
//! `bbr-core` and `bbr-plant`); this crate moves data, it does not decide.
//!
//! Nothing is implemented here yet: the serial I/O is its own issue.
