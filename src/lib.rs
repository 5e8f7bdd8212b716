//! # bbr
//!
//! The repository's root package: it holds the integration tests (`tests/`),
//! the benchmarks (`benches/`) and the runnable examples (`examples/`), and
//! re-exports the product crates under one name for them.
//!
//! The product lives in `crates/`: `bbr-core` (control mathematics, no I/O),
//! `bbr-plant` (the robot's models), `bbr-io` (serial I/O) and `bbr-daemon`
//! (the `bbr` command).

pub use bbr_core as core;
pub use bbr_plant as plant;
