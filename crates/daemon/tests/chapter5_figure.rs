//! The committed `docs/chapter5-torque-spectra.svg` is the figure a fresh
//! run draws (issue 21: a committed generated file cannot go stale). Make
//! it again with `cargo run --release --example chapter5_spectra`.

use bbr_daemon::config::Config;
use bbr_tools::chapter5::{torque_spectra, write_figure};

#[test]
fn the_committed_chapter5_figure_is_the_one_a_fresh_run_draws() {
    let config = Config::load_or_embedded(None).unwrap();
    let cases = torque_spectra(config.robot_params().unwrap().model, &config.lqr).unwrap();
    // README's story: the robot balances in every case.
    assert!(cases.iter().all(|c| !c.fell));
    let path = std::env::temp_dir().join(format!("bbr-chapter5-{}.svg", std::process::id()));
    write_figure(&cases, &path).unwrap();
    let fresh = std::fs::read_to_string(&path).unwrap();
    std::fs::remove_file(&path).ok();
    let committed = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../docs/chapter5-torque-spectra.svg"),
    )
    .unwrap();
    assert!(
        fresh == committed,
        "docs/chapter5-torque-spectra.svg is stale: make it again with \
         `cargo run --release --example chapter5_spectra`"
    );
}
