//! # bbr-tools
//!
//! The offline tools: the design checks and Bode plots ([`design`]), the
//! gains file, robustness sweeps and the thesis report ([`analyze`]), and
//! the pictures ([`plot`], [`spectrum`]). The heavy dependencies (plotters,
//! png, rayon, indicatif) live here, not in the daemon.
//!
//! Belongs here: work done before or after a run. Does not belong here: the
//! loop (`bbr-robot`), the simulated robot (`bbr-sim`).

pub mod analyze;
pub mod chapter5;
pub mod design;
pub mod plot;
pub mod progress;
pub mod scene_picture;
pub mod spectrum;
