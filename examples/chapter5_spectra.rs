//! The chapter 5 story in simulation: the wheel torque's spectrum in station
//! keeping with the `thesis` gyro noise, raw, with the gyro averaged, and
//! with the average and the FIR (`bbr_tools::chapter5`). Writes
//! docs/chapter5-torque-spectra.svg, which
//! `crates/daemon/tests/chapter5_figure.rs` checks against a fresh run.
//! `cargo run --release --example chapter5_spectra`

use bbr_daemon::config::Config;
use bbr_tools::chapter5::{torque_spectra, write_figure};

fn main() -> anyhow::Result<()> {
    let config = Config::load_or_embedded(None)?;
    let cases = torque_spectra(config.robot_params()?.model, &config.lqr)?;
    for c in &cases {
        println!(
            "{}: power above 20 Hz {:.3e} N^2 m^2, fell {}",
            c.name, c.power_above_20_hz, c.fell
        );
    }
    let out =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/chapter5-torque-spectra.svg");
    write_figure(&cases, &out)?;
    println!("wrote {}", out.display());
    Ok(())
}
